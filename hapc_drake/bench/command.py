"""`hapc bench`: run the speed cases, print the table, write the JSON."""

import argparse
from pathlib import Path

from hapc_drake.cli.common import check_out_file
from hapc_drake.config.data_files import SHARED_REFERENCE


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark cases, print the table and write the JSON."""
    import json

    from hapc_drake.bench.suite import run_bench, table

    if args.out is not None:  # checked before the minutes of benchmarks, not after
        check_out_file(args.out, "--out", confined=True)
        if args.out.exists():
            raise FileExistsError(f"--out {args.out}: exists; choose a new file name")
    result = run_bench(args.quick, args.osim)
    print(table(result))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out.resolve()}")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare the command on the `hapc` parser."""
    bench = sub.add_parser("bench", help="speed benchmarks (and the OpenSim peer)",
                           description="Time the 64-cycle HAPC scenario (with its deviation "
                           "from a 1 ms reference run), a 10-minute pilot run, the controller "
                           "per 100 Hz tick, the parallel four-variant comparison, and the "
                           "same simulation in OpenSim (needs `pip install .[peer]`; skipped "
                           "otherwise). Takes a few minutes; --quick a shorter version.")
    bench.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    bench.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    osim = SHARED_REFERENCE / "gait10dof18musc.osim"
    bench.add_argument("--osim", type=Path, default=osim,
                       help=f"OpenSim model for the peer case (default {osim})")
    bench.set_defaults(run=cmd_bench)
