"""What every `hapc` command shares: the usage error, the results folder (new, or kept aside,
never overwritten), its arguments, and the progress line on stderr."""

import argparse
from datetime import datetime
from pathlib import Path


class UsageError(ValueError):
    """A command-line argument outside what is allowed."""


class CommandError(RuntimeError):
    """Something the command needs is not there (a device, a port); said in one line."""


def progress_bar(stream):
    """A progress callback drawing one updating line on `stream` (a terminal)."""
    def show(fraction: float, elapsed: float) -> None:
        width = 30
        done = int(width * fraction)
        stream.write(f"\r  simulating [{'#' * done}{'.' * (width - done)}] {100 * fraction:5.1f}%"
                     f" {elapsed:5.1f} s")
        if fraction >= 1.0:
            stream.write("\n")
        stream.flush()
    return show


def prepare_out(out: Path | None, name: str, force: bool) -> Path:
    """The results folder: new, or empty; an existing non-empty one is kept aside (--force)
    or refused — never overwritten."""
    if out is None:
        out = Path("results") / f"{name}-{datetime.now():%Y%m%d-%H%M%S}"
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise FileExistsError(
                f"--out {out}: folder exists and is not empty; choose another --out, or pass "
                "--force to move the old folder aside (it is renamed, not deleted)")
        aside = out.with_name(f"{out.name}.old-{datetime.now():%Y%m%d-%H%M%S-%f}")
        out.rename(aside)
        print(f"moved the existing {out} to {aside}")
    out.mkdir(parents=True, exist_ok=True)
    return out


def subject_argument(parser: argparse.ArgumentParser) -> None:
    """--subject, shared by the commands that run a scenario."""
    parser.add_argument("--subject", default=None,
                        help="subject file (or bundled name) to use instead of the scenario's, "
                        "e.g. one `hapc identify` wrote; a simulated subject's true muscles "
                        "stay the scenario's true_muscle_overrides")


def results_folder_arguments(parser: argparse.ArgumentParser, default: str) -> None:
    """--out, --force and --quiet, shared by the commands that write a results folder."""
    parser.add_argument("--out", type=Path, default=None,
                        help=f"results folder (default: {default}); must be new or empty")
    parser.add_argument("--force", action="store_true",
                        help="if --out exists and is not empty, rename it aside and continue")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
