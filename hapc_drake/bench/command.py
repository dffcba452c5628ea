"""`hapc bench`: run the speed cases, print the table, write the JSON."""

import argparse
import os
from pathlib import Path

from hapc_drake.cli.common import check_out_file
from hapc_drake.config.data_files import REFERENCE_BESIDE, REFERENCE_ENV, reference_dir


def peer_model(osim: Path | None) -> Path:
    """The OpenSim peer's model: --osim, else gait10dof18musc.osim in `reference_dir()`."""
    from hapc_drake.bench.opensim_peer import MODEL_FILE

    return osim if osim is not None else reference_dir() / MODEL_FILE


def missing_model(osim: Path, given: bool) -> str:
    """One line saying the peer's model is absent, where to put it, and that the Drake cases
    run without it."""
    from hapc_drake.bench.opensim_peer import MODEL_FILE, MOTION_FILE

    if given:
        where = f"--osim {osim}: no such file; give the path of {MODEL_FILE}"
    elif os.environ.get(REFERENCE_ENV):
        where = (f"no OpenSim model at {osim} (from ${REFERENCE_ENV}): put {MODEL_FILE} and "
                 f"{MOTION_FILE} there, or pass --osim")
    else:
        where = (f"no OpenSim model at {osim}: put {MODEL_FILE} and {MOTION_FILE} in "
                 f"{osim.parent} ({REFERENCE_BESIDE} from the checkout, as the README says), "
                 f"set {REFERENCE_ENV} to their folder, or pass --osim")
    return f"hapc bench: {where}; the Drake cases run, the OpenSim peer is skipped"


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark cases, print the table and write the JSON."""
    import json

    from hapc_drake.bench.suite import run_bench, table

    if args.out is not None:  # checked before the minutes of benchmarks, not after
        check_out_file(args.out, "--out", confined=True)
        if args.out.exists():
            raise FileExistsError(f"--out {args.out}: exists; choose a new file name")
    osim = peer_model(args.osim)
    if not osim.is_file():
        print(missing_model(osim, args.osim is not None), flush=True)
    result = run_bench(args.quick, osim)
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
    bench.add_argument("--osim", type=Path, default=None,
                       help="OpenSim model for the peer case (default: gait10dof18musc.osim "
                       f"in ${REFERENCE_ENV} if set, else in {REFERENCE_BESIDE} from the "
                       "working folder, else beside the source checkout; skipped, and said "
                       "so, when absent)")
    bench.set_defaults(run=cmd_bench)
