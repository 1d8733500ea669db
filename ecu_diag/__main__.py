import sys

from ecu_diag.cli import main

sys.exit(main())
