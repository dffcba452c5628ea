"""`hapc replay DIR`: serve a results folder's animation.html on a local HTTP port and print
its URL, until Ctrl-C; `hapc replay DIR --view`: play a rig session's ticks.csv through the
operator's live view (hapc_drake.rig.view.replay) instead."""

import argparse
import functools
import os
import stat
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from hapc_drake.animation import ANIMATION_FILE
from hapc_drake.cli.common import CommandError, UsageError, confined_path
from hapc_drake.cli.numbers import number

HOST = "127.0.0.1"  # this machine only
SERVED_PATHS = ("/", f"/{ANIMATION_FILE}")


def served_bytes(folder: Path, name: str) -> bytes | None:
    """The bytes of `folder`/`name` if it is a regular file inside `folder` (a symbolic link
    is followed only while it stays inside; a FIFO, a device or a folder is not read), else
    None. Checked afresh at each request: the file may have been swapped since."""
    try:
        real = Path(os.path.realpath(confined_path(folder, name, "serving")))
        fd = os.open(real, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except (UsageError, OSError):
        return None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            return None
        return f.read()


def allowed_hosts(port: int) -> set[str]:
    """The Host headers a request to this server may carry: its own address, by number or as
    localhost (a page of another name resolving to 127.0.0.1 — DNS rebinding — is refused)."""
    names = (HOST, "localhost")
    return {f"{n}:{port}" for n in names} | (set(names) if port == 80 else set())


class AnimationHandler(BaseHTTPRequestHandler):
    """Answers GET / and /animation.html with the file (read afresh each time, only while it
    is a regular file inside the folder: 403 otherwise), 404 for any other path, 421 for a
    request whose Host header is not this server's own address; logs nothing."""

    def __init__(self, *args, folder: Path, **kwargs) -> None:
        """Serve `folder`'s animation.html."""
        self.folder = folder
        super().__init__(*args, **kwargs)

    def do_GET(self) -> None:  # noqa: N802 - the name http.server calls
        """Send the animation, or refuse."""
        host = (self.headers.get("Host") or "").strip().lower()
        if host not in allowed_hosts(self.server.server_address[1]):
            self.send_error(HTTPStatus.MISDIRECTED_REQUEST,
                            f"only {HOST}:{self.server.server_address[1]} is served here")
            return
        if self.path.split("?", 1)[0].split("#", 1)[0] not in SERVED_PATHS:
            self.send_error(HTTPStatus.NOT_FOUND, f"only /{ANIMATION_FILE} is served here")
            return
        body = served_bytes(self.folder, ANIMATION_FILE)
        if body is None:
            self.send_error(HTTPStatus.FORBIDDEN, f"{ANIMATION_FILE} is no longer a file of "
                            "the folder")
            return
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - http.server's signature
        """No line per request."""


def animation_of(folder: Path) -> Path:
    """The folder's animation.html; a clear error when the folder or the file is not there."""
    if not folder.is_dir():
        raise UsageError(f"{folder}: not a folder; give a results folder (hapc simulate, "
                         "compare (a variant's folder), sweep --keep-results, rig)")
    file = confined_path(folder, ANIMATION_FILE, "hapc replay: serving")
    if not file.is_file():
        raise CommandError(f"{folder}: has no {ANIMATION_FILE} (written with --no-animation, "
                           "or not a results folder); make one by running it again "
                           f"(hapc simulate {folder / 'scenario.yaml'}), or for a rig session "
                           f"with hapc report {folder}")
    return file


# `hapc replay --view`'s player, set by the rig (hapc_drake.rig.command), which draws on this
# module and not the other way round: (folder, speed=, port=) → exit code.
VIEW_REPLAY: Callable[..., int] | None = None


def cmd_replay(args: argparse.Namespace) -> int:
    """Serve the folder's animation.html (or, with --view, its live view) until Ctrl-C."""
    if args.view:
        if VIEW_REPLAY is None:
            raise UsageError("--view: the rig's live view is not available in this build")
        return VIEW_REPLAY(args.folder, speed=args.speed, port=args.port)
    if args.speed != 1.0:
        raise UsageError("--speed: only with --view (animation.html has its own playback "
                         "controls)")
    file = animation_of(args.folder)
    handler = functools.partial(AnimationHandler, folder=args.folder.resolve())
    port = 0 if args.port is None else args.port
    try:
        server = ThreadingHTTPServer((HOST, port), handler)
    except OSError as err:
        raise UsageError(f"--port {args.port}: cannot listen there ({err.strerror or err}); "
                         "choose another, or 0 for any free port") from None
    with server:
        print(f"serving {file} at http://{HOST}:{server.server_port}/{ANIMATION_FILE} "
              "(open it in a browser; Ctrl-C stops)", flush=True)
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            print("stopped serving")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare `hapc replay` on the `hapc` parser."""
    replay = sub.add_parser(
        "replay", help="serve a results folder's animation.html (or a rig session's live "
        "view, --view) in the browser",
        description="Serve DIR/animation.html (the run as a self-contained page, written "
        "by simulate, compare, sweep --keep-results, rig and report) on a local HTTP port and "
        "print its URL; Ctrl-C stops. The file also opens offline, straight from disk. With "
        "--view, play DIR/ticks.csv (a rig session's) through the operator's live view "
        "instead, at real time × --speed: playback starts when the page opens and stops at "
        "the last tick, which stays shown until Ctrl-C.")
    replay.add_argument("folder", type=Path, help="a results folder holding animation.html "
                        "(with --view: ticks.csv and scenario.yaml)")
    replay.add_argument("--view", action="store_true",
                        help="play ticks.csv through the rig's live view (a Bokeh page whose "
                        "URL carries a session token)")
    replay.add_argument("--speed", type=number(0.01, 100.0), default=1.0,
                        help="with --view: the playback speed, × real time (default 1)")
    replay.add_argument("--port", type=number(0, 65535, integer=True), default=None,
                        help="the port to listen on, on 127.0.0.1 (0: any free port; default: "
                        "any free port, with --view the first free one from 7100)")
    replay.set_defaults(run=cmd_replay)
