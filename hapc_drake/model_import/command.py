"""`hapc model import MODEL.osim --out DIR`: a user's (scaled) OpenSim model as the subject's
plant and FES muscles; a subject file then says `model: DIR`."""

import argparse
import sys
from pathlib import Path

from hapc_drake.cli.common import (
    ProgressLine,
    UsageError,
    claim_out,
    mark_complete,
)

ASYMMETRY_M = 1e-5  # left and right sweeps further apart than this are worth a warning


def cmd_model_import(args: argparse.Namespace) -> int:
    """Read the model with OpenSim in a child process, check every value and the files it
    would write (nothing is written before), then write its folder."""
    # deferred: keeps --help fast
    from hapc_drake.config.model_folder import SIDES
    from hapc_drake.config.model_plausibility import refuse_deep_xml
    from hapc_drake.model_import.importer import checked_texts, write_model_folder
    from hapc_drake.model_import.leg import leg
    from hapc_drake.model_import.muscle_file import left_right_difference
    from hapc_drake.model_import.plausibility import check_osim_model
    from hapc_drake.model_import.reader_process import read_osim_isolated

    osim: Path = args.model
    if not osim.is_file():
        raise UsageError(f"MODEL {osim}: {'is a folder' if osim.is_dir() else 'no such file'}; "
                         "give an OpenSim model file (.osim)")
    refuse_deep_xml(osim)  # OpenSim's reader recurses: a pathological nesting would kill it
    progress = ProgressLine(sys.stderr, args.quiet)
    model = read_osim_isolated(osim, progress.show)  # a crash inside OpenSim: an error line
    check_osim_model(model, osim)  # every value inside its plausible range
    texts = checked_texts(model, osim)  # and the folder as loading it will check it
    out = claim_out(args.out, f"model-{osim.stem}", args.force, "hapc model import")
    paths = write_model_folder(model, out, texts)
    mark_complete(out)
    print(f"model {model.source.model_name} ({osim}): total mass {model.total_mass_kg:.2f} kg, "
          f"OpenSim {model.source.opensim_version}")
    for g in (leg(model, side) for side in SIDES):
        print(f"  leg {g.side}: thigh {g.femur.mass_kg:.3f} kg, shank {g.tibia.mass_kg:.3f} kg, "
              f"foot {g.foot.mass_kg:.3f} kg; knee {-1e3 * g.knee_in_femur_m[1]:.1f} mm below "
              f"the hip, ankle {-1e3 * g.ankle_in_tibia_m[1]:.1f} mm below the knee")
    gap, where = left_right_difference(model)
    if gap > ASYMMETRY_M:
        print(f"hapc: warning: {osim}: the left leg's muscles differ from the right's by up to "
              f"{1e3 * gap:.2f} mm ({where}); the FES muscles use the right leg's for both legs "
              "(the plant's legs are each the model's own)", file=sys.stderr)
    print(f"wrote {out.resolve()}")
    for path in paths:
        print(f"  {path.name}")
    print(f"a subject file uses it with `model: {out.resolve()}` (or the path relative to "
          "the subject file)")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare `hapc model import` on the `hapc` parser."""
    model = sub.add_parser("model", help="import a user's OpenSim model as the subject",
                           description="Work with the subject's multibody model.")
    kinds = model.add_subparsers(dest="model_command", required=True)
    imp = kinds.add_parser(
        "import", help="a (scaled) gait10dof18musc-family OpenSim model as the subject",
        description="Read a (scaled) OpenSim model of the gait10dof18musc family with OpenSim "
        "(pip install 'hapc-drake[opensim]') and write the plant's SDFormat leg with the H3 "
        "links (leg_h3.sdf), the FES muscles' parameters and sweeps (muscles.yaml), the "
        "plant's segments (segments.yaml) and a report (model.json) into --out. A subject "
        "file then says `model: DIR`.")
    imp.add_argument("model", type=Path, metavar="MODEL.osim", help="the OpenSim model file")
    imp.add_argument("--out", type=Path, default=None,
                     help="the model folder (default: results/model-<model>-<date-time>); must "
                     "be new or empty, as a results folder")
    imp.add_argument("--force", action="store_true",
                     help="if --out exists and is not empty, rename it aside and continue")
    imp.add_argument("--quiet", action="store_true", help="no progress display")
    imp.set_defaults(run=cmd_model_import)
