import sys

from canrig.firmware_py.cli import main

sys.exit(main())
