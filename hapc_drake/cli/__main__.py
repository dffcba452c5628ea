"""`python -m hapc_drake.cli`: the same as the `hapc` command."""

import sys

from hapc_drake.cli.main import main

sys.exit(main())
