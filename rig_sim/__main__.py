import sys

from canrig.rig_sim.cli import main

sys.exit(main())
