"""Run the benchmark suite from a checkout: the same as `hapc bench` (see its --help).

    python benchmarks/run.py [--out FILE.json] [--quick] [--osim PATH]
"""

import sys

from hapc_drake.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
