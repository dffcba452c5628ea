"""`hapc plot DIR`: redraw a results folder's figures from its files, in place (only the PNG
figures are replaced, never through a symbolic link out of DIR) or into a new folder."""

import argparse
import functools
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from hapc_drake.cli.common import (
    CommandError,
    UsageError,
    check_out_file,
    claim_out,
    confined_path,
    mark_complete,
    read_claim,
    while_doing,
)
from hapc_drake.results.folder_kinds import FolderKind

DRAW_ERRORS = (ValueError, KeyError, IndexError, TypeError)  # data a figure cannot take


def _check_apart(out: Path, folder: Path) -> None:
    """Refuse an --out that is DIR, lies inside it or holds it (--force would move DIR)."""
    real_out, real_dir = Path(os.path.realpath(out)), Path(os.path.realpath(folder))
    if real_out.is_relative_to(real_dir) or real_dir.is_relative_to(real_out):
        raise UsageError(f"--out {out}: must be a folder outside {folder} (without --out the "
                         "figures are replaced in place)")


def cmd_plot(args: argparse.Namespace, folder_kinds: Sequence[FolderKind] = ()) -> int:
    """Find what the folder can draw (a run's or a rig session's, else one of `folder_kinds`:
    those the concerns above results declare), then draw it (into --out, or in place) and say
    what."""
    from hapc_drake.results.replot import NotResultsFolderError, folder_figures

    folder: Path = args.folder
    if not folder.is_dir():
        raise CommandError(f"{folder}: {'is a file' if folder.exists() else 'no such folder'}; "
                           "give a results folder")
    claim = read_claim(folder)
    if claim is not None and claim.running():
        raise CommandError(f"{folder}: a run is writing it now ({claim}); plot it once it has "
                           "ended")
    try:
        with while_doing(f"hapc plot: reading {folder}"):
            found = folder_figures(folder, folder_kinds)
    except NotResultsFolderError as err:
        raise CommandError(str(err)) from None
    if claim is not None:
        found.notes.insert(0, f"holds an unfinished run ({claim}): figures of what it wrote")
    folders = found.all()
    for part in folders[1:]:
        busy = read_claim(part.folder)
        if busy is not None and busy.running():
            part.draws, part.notes = [], [f"being written now ({busy}): not drawn"]
        elif busy is not None:
            part.notes.insert(0, f"holds an unfinished run ({busy}): figures of what it wrote")
    if not any(f.draws for f in folders):
        notes = [n for f in folders for n in f.notes]
        raise CommandError(f"{folder}: nothing can be drawn: {'; '.join(notes)}")
    out = None
    if args.out is not None:
        _check_apart(args.out, folder)
        out = claim_out(args.out, "plot", args.force, "hapc plot")
    else:  # in place: every figure file must be writable, and in DIR, before one is drawn
        try:
            for f in folders:
                for name in (name for names, _ in f.draws for name in names):
                    check_out_file(confined_path(folder, f.where / name, "hapc plot: redrawing"),
                                   "redrawing")
        except UsageError as err:
            raise UsageError(f"{err} (or draw the figures elsewhere with --out)") from None
    drawn = 0
    for f in folders:
        target = f.folder if out is None else out / f.where
        names = []
        with while_doing(f"hapc plot: drawing into {target}"):
            target.mkdir(parents=True, exist_ok=True)
            for files, draw in f.draws:
                try:
                    names += [p.name for p in draw(target)]
                except DRAW_ERRORS as err:
                    f.notes.append(f"{', '.join(files)} not drawn: {type(err).__name__}: {err}")
        drawn += len(names)
        if not args.quiet:
            print(f"{target} ({f.kind}): {', '.join(names) or 'no figure'}")
        for note in f.notes:
            print(f"hapc: note: {f.folder}: {note}", file=sys.stderr)
    if out is not None:
        mark_complete(out)  # every figure that could be drawn is written
    if drawn == 0:
        raise CommandError(f"{folder}: no figure could be drawn (see the notes above)")
    print(f"drew {drawn} figure(s) {'in place' if out is None else f'into {out}'}")
    return 0


def add_command(sub: argparse._SubParsersAction, folder_kinds: Sequence[FolderKind] = ()) -> None:
    """Declare `hapc plot` on the `hapc` parser; besides a run's and a rig session's folders it
    redraws those of `folder_kinds` (declared by the concerns that write them: the command line
    passes hapc compare's and hapc sweep's)."""
    plot = sub.add_parser(
        "plot", help="redraw a results folder's figures from its files",
        description="Redraw the figures of a results folder (hapc simulate, compare, sweep, or "
        "a rig session; also one from another machine or version) from its data files, with "
        "the functions that drew them. Columns and fields it does not know are ignored; a "
        "figure whose data is missing is skipped with a note. Without --out only the folder's "
        "PNG figures are replaced; its data files are never touched.")
    plot.add_argument("folder", type=Path, help="the results folder (DIR)")
    # not results_folder_arguments: no animation here, and --out/--quiet mean other things
    plot.add_argument("--out", type=Path, default=None,
                      help="draw the figures into this new or empty folder, in DIR's layout "
                      "(default: replace DIR's own PNG figures)")
    plot.add_argument("--force", action="store_true",
                      help="if --out exists and is not empty, rename it aside and continue")
    plot.add_argument("--quiet", action="store_true",
                      help="do not list the figures drawn per folder (notes still show)")
    plot.set_defaults(run=functools.partial(cmd_plot, folder_kinds=tuple(folder_kinds)))
