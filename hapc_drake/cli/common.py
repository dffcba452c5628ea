"""What every `hapc` command shares: the usage error, the results folder (new, or kept aside,
never overwritten; claimed by one run and marked INCOMPLETE until its files are all written),
the checks of output paths before the long work (their name lengths, and no symbolic link out
of a folder written into), file names quoted into a file's text, its arguments, and the
progress on stderr."""

import argparse
import contextlib
import os
import re
import socket
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import TextIO

from hapc_drake.config.typed_yaml import cut

INCOMPLETE = "INCOMPLETE"  # in a results folder whose run has not written all its files


class UsageError(ValueError):
    """A command-line argument outside what is allowed."""


class CommandError(RuntimeError):
    """Something the command needs is not there (a device, a port); said in one line."""


NAME_MAX = 255  # bytes in one component of a path (Linux, macOS)
PATH_MAX = 4096  # bytes in a whole path (Linux)
FILES_ROOM = 128  # bytes a results folder's path leaves for the files and folders inside it
SHOWN_PATH = 300  # at most this much of a path goes into a message (a deep tmp path fits)


def quoted_name(name: Path | str) -> str:
    """A file name as a file's one-line text (a header comment) may hold it: as it is when
    every character is printable, else quoted with its control characters escaped, so that a
    newline in a name cannot start a line of its own (nor an undecodable byte break UTF-8)."""
    text = str(name)
    return text if text.isprintable() else repr(text)


def one_line(text: str) -> str:
    """`text` with every character that is not printable (a newline, a control character, an
    undecodable byte) escaped, so that it stays one line of the file it goes into."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def shown(path: Path | str) -> str:
    """A path as a one-line message shows it: whole, or its start, `…` and its length when
    long; quoted with its control characters escaped if it has any (`quoted_name`)."""
    return cut(quoted_name(path), SHOWN_PATH)


def check_name_lengths(path: Path, option: str, room: int = 0) -> None:
    """Refuse `path` before anything is made when a component is longer than the system takes
    (NAME_MAX bytes) or the whole path, with `room` bytes for what goes inside it, is longer
    than PATH_MAX: the system would refuse it part way (ENAMETOOLONG)."""
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            raise UsageError(f"{option} {shown(path)}: the name {shown(part)} is {size} bytes "
                             f"long; a file or folder name takes at most {NAME_MAX}")
    size = len(os.fsencode(os.path.abspath(path)))
    if size + room > PATH_MAX:
        raise UsageError(f"{option} {shown(path)}: the path is {size} bytes long; at most "
                         f"{PATH_MAX - room} (the system's {PATH_MAX}"
                         + (f", less {room} for the files in it)" if room else ")"))


def confined_path(folder: Path, name: Path | str, doing: str) -> Path:
    """`folder`/`name`, checked before anything is read or written there: refused (UsageError
    naming the link) when it, or a folder on its way, is a symbolic link — or a `..` — that
    leads out of `folder`, or a link loop; the command would otherwise write through it to a
    file elsewhere. A link that stays inside `folder` is allowed. `doing` says what the
    command was about to do (e.g. "hapc plot: redrawing"). Returns the path, unresolved."""
    path = folder / name
    root = Path(os.path.realpath(folder))
    real = Path(os.path.realpath(path))
    if real.is_relative_to(root) and not real.is_symlink():
        return path
    steps = [p for p in (*reversed(path.parents), path) if p != folder and p.is_relative_to(folder)]
    for step in steps:  # the first step that leaves the folder is the one to name
        where = Path(os.path.realpath(step))
        if where.is_symlink():
            raise UsageError(f"{doing} {shown(path)}: {shown(step)} is a symbolic link loop; "
                             "remove the link")
        if not where.is_relative_to(root):
            break
    else:
        step, where = path, real
    if not step.is_symlink():  # a `..` in the name
        raise UsageError(f"{doing} {shown(path)}: leads out of {shown(folder)} (to "
                         f"{shown(where)}); give a path inside it")
    raise UsageError(f"{doing} {shown(path)}: {shown(step)} is a symbolic link that leads out "
                     f"of {shown(folder)} (to {shown(where)}); hapc does not write or serve "
                     "through it: remove the link (or copy its target in)")


def confined_paths(folder: Path, names: Iterable[Path | str], doing: str) -> list[Path]:
    """`confined_path` of each name: all checked before the first is written."""
    return [confined_path(folder, name, doing) for name in names]


@contextlib.contextmanager
def while_doing(what: str) -> Iterator[None]:
    """Say an OSError (a full disk, a permission, a name too long, a file vanished) raised
    while `what` as one CommandError line naming it and the file, not a traceback; one of
    hapc's own (a message, no file name) goes on as it is."""
    try:
        yield
    except OSError as err:
        if err.filename is None and err.strerror is None:
            raise
        name = f": {shown(err.filename)}" if err.filename else ""
        raise CommandError(f"{what}: {err.strerror or err}{name}") from None


class ProgressLine:
    """Progress on `stream`, the one policy of every command: one redrawn line on a terminal;
    elsewhere (a pipe, a log file, where `\r` updates pile up into one huge line) a plain
    line each 10 % of the work; nothing when quiet."""

    def __init__(self, stream: TextIO, quiet: bool = False) -> None:
        """Write to `stream` (a terminal or not)."""
        self.stream, self.quiet, self.terminal = stream, quiet, stream.isatty()
        self._next_tenth = 1  # off a terminal: the next tenth of the work to report
        self._drawn = False  # on a terminal: a line is drawn and not yet ended

    def show(self, fraction: float, text: str) -> None:
        """Report `text` with `fraction` of the work done (the line ends at 1)."""
        if self.quiet:
            return
        if self.terminal:
            self.stream.write(f"\r  {text}")
            self._drawn = True
            if fraction >= 1.0:
                self.end()
        elif fraction * 10 >= self._next_tenth - 1e-9:
            self._next_tenth = int(fraction * 10 + 1e-9) + 1
            self.stream.write(f"  {text}\n")
        self.stream.flush()

    def end(self) -> None:
        """End a redrawn line, so what follows starts on its own."""
        if self._drawn:
            self.stream.write("\n")
            self._drawn = False


def progress_bar(stream: TextIO) -> Callable[[float, float], None]:
    """A simulation's progress callback (fraction done, elapsed s) on a `ProgressLine`."""
    line = ProgressLine(stream)

    def show(fraction: float, elapsed: float) -> None:
        if line.terminal:
            done = int(30 * fraction)
            line.show(fraction, f"simulating [{'#' * done}{'.' * (30 - done)}] "
                      f"{100 * fraction:5.1f}% {elapsed:5.1f} s")
        else:
            line.show(fraction, f"simulating {100 * fraction:3.0f}% {elapsed:6.1f} s")
    return show


def _writable(path: Path) -> bool:
    """Whether `path` may be written: the system allows it and its mode says so (as root the
    system allows everything, but a read-only mode is still what the owner meant)."""
    return os.access(path, os.W_OK) and bool(path.stat().st_mode & 0o222)


def _check_confined(path: Path, option: str) -> None:
    """Refuse a relative `path` whose `..` leads out of the current folder (an absolute path
    says plainly where it goes)."""
    if path.is_absolute() or ".." not in path.parts:
        return
    here = Path.cwd().resolve()
    target = (here / path).resolve()
    if not target.is_relative_to(here):
        raise UsageError(f"{option} {path}: '..' leads out of the current folder (to {target}); "
                         "give an absolute path to write there")


def _check_parent(folder: Path, path: Path, option: str) -> None:
    """Refuse `path` when `folder`, where it goes, cannot be made or written: the nearest of
    it and its parents that exists must be a writable folder."""
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir():
        raise UsageError(f"{option} {path}: {existing} is a file, not a folder")
    if not _writable(existing):
        raise UsageError(f"{option} {path}: cannot write there: {existing} is read-only")


def check_out_file(path: Path, option: str, *, confined: bool = False) -> None:
    """Refuse, before the long work, a file output that cannot be written: a folder, a
    read-only file, one under a file or in a read-only folder, and with `confined` (--out) a
    `..` out of the current folder. A symlink is checked (and written) through to its file."""
    check_name_lengths(path, option)
    if confined:
        _check_confined(path, option)
    real = Path(os.path.realpath(path))
    if real.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name")
    if real.exists() and not _writable(real):
        raise UsageError(f"{option} {path}: is read-only; make it writable or choose another "
                         "file")
    _check_parent(real.parent, path, option)


def folder_name(name: str) -> str:
    """`name` (a scenario's) made safe as a folder name: letters, digits and `-_.` kept, the
    rest (`/`, spaces, ...) and leading dots replaced by `_`, so that it can neither steer the
    folder out of results/ nor hide it."""
    return re.sub(r"[^A-Za-z0-9._-]|^\.+", "_", name)


def _cut(name: str, limit: int) -> str:
    """A `folder_name` (ASCII: a byte a character) cut to `limit` characters, its last one `_`
    where it was cut."""
    return name if len(name) <= limit else name[:limit - 1] + "_"


@dataclass(frozen=True)
class Claim:
    """Who claimed a results folder, as its INCOMPLETE marker says."""

    command: str
    pid: int | None
    host: str
    started: str

    def __str__(self) -> str:
        return f"{self.command}, pid {self.pid} on {self.host}, started {self.started}"

    def running(self) -> bool:
        """Whether the claiming process is alive on this host (another process than ours); a
        claim without its pid is being written this instant. On another host: cannot tell."""
        if self.pid is None:
            return True
        if self.pid == os.getpid() or self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)  # signal 0: only asks whether the process exists
        except ProcessLookupError:
            return False
        except PermissionError:  # it exists, and is another user's
            pass
        return True


def read_claim(folder: Path) -> Claim | None:
    """The claim of `folder`'s INCOMPLETE marker, or None if it has none (a finished run)."""
    marker = folder / INCOMPLETE
    if not marker.is_file():
        return None
    fields = dict(line.partition(": ")[::2] for line in
                  marker.read_text(encoding="utf-8", errors="replace").splitlines())
    pid = fields.get("pid", "")
    return Claim(fields.get("command", "unknown command"),
                 int(pid) if pid.isdigit() and int(pid) > 0 else None,
                 fields.get("host", "unknown host"), fields.get("started", "unknown"))


def _refuse_unfinished(out: Path, force: bool) -> None:
    """Refuse `out` if it holds an unfinished run: always while it runs, else unless --force."""
    claim = read_claim(out)
    if claim is None:
        if not force:
            raise FileExistsError(
                f"--out {out}: folder exists and is not empty; choose another --out, or pass "
                "--force to move the old folder aside (it is renamed, not deleted)")
    elif claim.running():
        raise FileExistsError(f"--out {out}: another run is writing it now ({claim}); choose "
                              f"another --out (if that process is not hapc, delete "
                              f"{out / INCOMPLETE})")
    elif not force:
        raise FileExistsError(
            f"--out {out}: holds an unfinished run ({claim}; see {out / INCOMPLETE}): it was "
            "interrupted and its files may be partial; choose another --out, or pass --force "
            "to move it aside (it is renamed, not deleted)")


def prepare_out(out: Path | None, name: str, force: bool) -> Path:
    """The results folder: new, or empty; an existing non-empty one is kept aside (--force)
    or refused — never overwritten; one being written by a live run is always refused. Not
    claimed: `claim_out` also marks it for this run."""
    if out is None:
        stamp = f"-{datetime.now():%Y%m%d-%H%M%S}"
        out = Path("results") / f"{_cut(folder_name(name), NAME_MAX - len(stamp))}{stamp}"
    check_name_lengths(out, "--out", FILES_ROOM)
    _check_confined(out, "--out")
    real = Path(os.path.realpath(out))
    if real.exists() and not real.is_dir():
        raise FileExistsError(f"--out {out}: exists and is not a folder")
    if not real.is_dir():
        _check_parent(real.parent, out, "--out")
    elif not _writable(real):
        raise UsageError(f"--out {out}: is read-only")
    aside = None
    if real.is_dir() and any(out.iterdir()):
        here = Path.cwd().resolve()
        if here.is_relative_to(real):  # not empty, and --force would move it from under us
            what = "the current folder" if here == real else "a folder holding the current one"
            raise UsageError(f"--out {shown(out)}: is {what} ({shown(real)}) and not empty; "
                             "it cannot be moved aside (--force) from under this command: give "
                             "a new folder")
        _refuse_unfinished(out, force)
        if not _writable(real.parent):
            raise UsageError(f"--out {out}: cannot move it aside: {real.parent} is read-only")
        aside = out.with_name(f"{out.name}.old-{datetime.now():%Y%m%d-%H%M%S-%f}")
        if len(os.fsencode(aside.name)) > NAME_MAX:
            raise UsageError(f"--out {shown(out)}: cannot move it aside: its name with "
                             f"'.old-<date-time>' would be longer than {NAME_MAX} bytes")
    try:
        if aside is not None:
            out.rename(aside)
            print(f"moved the existing {out} to {aside}")
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:  # what the checks above cannot foresee: a read-only disk, a race
        raise UsageError(f"--out {out}: {err.strerror or err}") from None
    return out


def claim_out(out: Path | None, name: str, force: bool, command: str) -> Path:
    """The results folder of `prepare_out`, claimed for this run: an INCOMPLETE marker (saying
    `command`, pid, host and start time) made atomically, so a second run into it is refused;
    `mark_complete` removes it once every file is written, so a run cut short stays marked."""
    out = prepare_out(out, name, force)
    _write_claim(out, command)
    return out


def reclaim_out(out: Path, command: str) -> Path:
    """An interrupted run's folder, claimed again to finish it (`hapc sweep --resume`): refused
    while its claiming process still runs; its old INCOMPLETE marker is replaced by ours."""
    claim = read_claim(out)
    if claim is not None and claim.running():
        raise FileExistsError(f"--out {out}: another run is writing it now ({claim})")
    (out / INCOMPLETE).unlink(missing_ok=True)
    _write_claim(out, command)
    return out


def _write_claim(out: Path, command: str) -> None:
    """Create `out`/INCOMPLETE atomically, saying who claimed the folder and when."""
    marker = out / INCOMPLETE
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        raise FileExistsError(f"--out {out}: another run claimed it just now; choose another "
                              "--out") from None
    except OSError as err:
        raise UsageError(f"--out {out}: cannot mark it: {err.strerror or err}") from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write("This folder holds an unfinished run: it is being written, or it was interrupted "
                "(Ctrl-C, SIGTERM, a crash)\nand its files may be partial. The run deletes this "
                "file once every one of its files is written.\n"
                f"command: {command}\npid: {os.getpid()}\nhost: {socket.gethostname()}\n"
                f"started: {datetime.now():%Y-%m-%d %H:%M:%S}\n")


def mark_complete(folder: Path) -> None:
    """Remove the claim of `claim_out`: every file of the run is written."""
    (folder / INCOMPLETE).unlink(missing_ok=True)


def release_out(folder: Path) -> None:
    """Undo the claim of a run that wrote nothing (refused before it started, e.g. a device
    that did not open): the folder is left empty, as it was, for a rerun."""
    if [p.name for p in folder.iterdir()] == [INCOMPLETE]:
        mark_complete(folder)


def subject_argument(parser: argparse.ArgumentParser) -> None:
    """--subject, shared by the commands that run a scenario."""
    parser.add_argument("--subject", default=None,
                        help="subject file (or bundled name) to use instead of the scenario's, "
                        "e.g. one `hapc identify` wrote; a simulated subject's true muscles "
                        "stay the scenario's true_muscle_overrides")


def animation_argument(parser: argparse.ArgumentParser) -> None:
    """--no-animation (args.animation False), shared by every command that writes a results
    folder's animation.html."""
    parser.add_argument("--no-animation", dest="animation", action="store_false",
                        help="do not write animation.html (the run in the browser, ~1 MB and "
                        "~0.1 s per 10 s of run)")


def results_folder_arguments(parser: argparse.ArgumentParser, default: str) -> None:
    """--out, --force, --quiet and --no-animation, shared by the commands that write a results
    folder."""
    parser.add_argument("--out", type=Path, default=None,
                        help=f"results folder (default: {default}); must be new or empty")
    parser.add_argument("--force", action="store_true",
                        help="if --out exists and is not empty, rename it aside and continue")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    animation_argument(parser)


def overrides_argument(parser: argparse.ArgumentParser) -> None:
    """--set PATH=VALUE (repeatable), shared by the commands that run a scenario."""
    from hapc_drake.cli.numbers import setting

    parser.add_argument("--set", dest="overrides", action="append", default=[], type=setting,
                        metavar="PATH=VALUE",
                        help="set a numeric scenario field by its dotted path, as sweep files "
                        "do (repeatable), e.g. --set controller.phi_e=0.5 --set "
                        "human.behaviours[0].cycles=8")


def overrides_of(args: argparse.Namespace) -> dict[str, float]:
    """The --set values by path; a path given twice is refused (UsageError)."""
    values: dict[str, float] = {}
    for path, value in args.overrides:
        if path in values:
            raise UsageError(f"--set {path}: given twice; set each path once")
        values[path] = value
    return values
