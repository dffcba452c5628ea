"""OpenSim in a child process: `hapc model import` reads the model with `read_osim` in a
separate Python (`python -m hapc_drake.model_import.reader_process`), so that a crash inside
OpenSim (a segmentation fault on a pathological file, an abort) becomes one error line instead
of a dead command, and OpenSim's log file (opensim.log, which it writes into its working folder)
stays in a temporary folder that is removed afterwards. The child sends its progress and then
the model (the reader's plain dataclasses) or its one-line error back through a pipe."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING

from hapc_drake.cli.common import CommandError

if TYPE_CHECKING:
    from hapc_drake.model_import.osim_reader import OsimModel

LOG_NAME = "reader.log"  # the child's stdout and stderr, in its temporary folder
READ_TIMEOUT_S = 300.0  # a model reads in about a second; a reader that hangs is stopped
LOG_LINE_CHARS = 200  # at most this much of the child's last words goes into a message


def _package_root() -> str:
    """The folder holding the hapc_drake package, for the child's import path."""
    return str(Path(__file__).resolve().parents[2])


def _last_line(log: Path) -> str:
    """The last non-empty line the child wrote (a Python error's last line), cut short."""
    try:
        lines = [x.strip() for x in log.read_text(errors="replace").splitlines() if x.strip()]
    except OSError:
        return ""
    return lines[-1][:LOG_LINE_CHARS] if lines else ""


def _died(code: int) -> str:
    """What an exit code says: a signal's number and name, or the code."""
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = "unknown"
        return f"signal {-code}, {name}"
    return f"exit code {code}"


def read_osim_isolated(path: Path, on_progress: Callable[[float, str], None] | None = None
                       ) -> OsimModel:
    """`read_osim(path)` run in a child process whose working folder is a temporary one; its
    CommandError comes back as this process's, and a child that dies (a signal, an error
    the reader did not catch) as a CommandError naming the file and how it died. Without the
    opensim package it says how to install it, as `read_osim` does, without starting one."""
    shown = str(path)
    if importlib.util.find_spec("opensim") is None:
        from hapc_drake.model_import.osim_reader import import_opensim

        import_opensim()  # raises the CommandError saying how to install it
    target = str(Path(path).resolve())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (_package_root(), os.environ.get("PYTHONPATH", "")) if p)}
    with tempfile.TemporaryDirectory(prefix="hapc-osim-") as tmp:
        log_path = Path(tmp) / LOG_NAME
        read_end, write_end = os.pipe()
        try:
            with open(log_path, "wb") as log:
                child = subprocess.Popen(
                    [sys.executable, "-m", __name__, str(write_end), target, shown], cwd=tmp,
                    env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                    pass_fds=(write_end,))
        except BaseException:
            os.close(read_end)
            raise
        finally:
            os.close(write_end)
        answer = None
        deadline = time.monotonic() + READ_TIMEOUT_S
        with Connection(read_end, writable=False) as pipe:
            try:
                while True:
                    if not pipe.poll(max(deadline - time.monotonic(), 0.0)):
                        child.kill()
                        child.wait()
                        raise CommandError(f"{shown}: OpenSim did not finish reading it within "
                                           f"{READ_TIMEOUT_S:g} s (the reader process was "
                                           "stopped)")
                    try:
                        message = pipe.recv()
                    except EOFError:  # the child is done, or dead
                        break
                    if message[0] == "progress":
                        if on_progress is not None:
                            on_progress(*message[1:])
                    else:
                        answer = message
            except BaseException:  # Ctrl-C, or an answer that cannot be unpickled
                child.kill()
                child.wait()
                raise
        code = child.wait()
        if answer is not None and answer[0] == "model":
            return answer[1]
        if answer is not None and answer[0] == "error":
            raise CommandError(answer[1])
        said = _last_line(log_path)
        raise CommandError(f"{shown}: OpenSim could not read it (the reader process died: "
                           f"{_died(code)}{'; it said: ' + said if said and code > 0 else ''})")


def _child(argv: list[str]) -> int:
    """The child's side: read the model, send it (or the error) through the pipe fd."""
    fd, target, shown = int(argv[0]), Path(argv[1]), argv[2]
    with Connection(fd, readable=False) as pipe:
        def progress(fraction: float, text: str) -> None:
            pipe.send(("progress", fraction, text))

        from hapc_drake.model_import.osim_reader import read_osim

        try:
            model = read_osim(target, progress, shown)
        except CommandError as err:
            pipe.send(("error", str(err)))
            return 0
        except Exception as err:  # OpenSim raising where the reader did not expect it
            said = " ".join(str(err).split())[:LOG_LINE_CHARS]
            pipe.send(("error", f"{shown}: OpenSim could not read it ({type(err).__name__}: "
                       f"{said})"))
            return 0
        pipe.send(("model", model))
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
