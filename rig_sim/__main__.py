import sys

from rig_sim.cli import main

sys.exit(main())
