"""The live view's Bokeh server: one Bokeh application served from a background thread with
its own tornado IOLoop, on a local port, behind a gate that refuses (403) every request — the
page, BokehJS's static files, the websocket — that lacks the session's random token or names
another host than this machine (a page elsewhere cannot reach it by DNS rebinding)."""

from __future__ import annotations

import asyncio
import hmac
import logging
import mimetypes
import secrets
import socket
import threading
from collections.abc import Callable
from urllib.parse import quote

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.resources import Resources
from bokeh.server.server import BaseServer
from bokeh.server.tornado import BokehTornado
from bokeh.server.util import bind_sockets
from bokeh.server.views.static_handler import StaticHandler
from tornado.httpserver import HTTPServer
from tornado.ioloop import IOLoop
from tornado.web import HTTPError, RequestHandler

from hapc_drake.rig.realtime import hold_fifo

FIRST_PORT = 7100  # with no port given: the first free one from here
PORT_TRIES = 100  # ... up to FIRST_PORT + PORT_TRIES − 1
TOKEN_PARAMETER = "token"  # the URL's query parameter holding the session token
LOCAL_NAMES = ("127.0.0.1", "localhost")  # Host headers always accepted (with the port)
START_TIMEOUT_S = 30.0  # the server thread must be listening within this
# The server's thread runs at the lowest real-time priority where it may, so that while it holds
# the GIL no normal process (the browser rendering the page) preempts it, which would hold up
# every thread waiting for the GIL (the control loop, the devices' threads) for a whole time
# slice: a page load then tripped the exo link's 30 ms 1 time in 2, measured. The loop's
# priority is higher.
SERVER_PRIORITY = 1

log = logging.getLogger(__name__)


class ViewServerError(RuntimeError):
    """The view's server could not start (no free port, the port taken, a failed start)."""


def bind_port(host: str, port: int | None) -> tuple[list[socket.socket], int]:
    """Listening sockets on `host`: on `port`, any free port for 0, or the first free one from
    FIRST_PORT for None; ViewServerError naming the port(s) tried otherwise."""
    if port is not None:
        try:
            return bind_sockets(host, port)
        except OSError as err:
            raise ViewServerError(f"the live view cannot listen on {host}:{port} "
                                  f"({err.strerror or err}); give another port, or 0 for any "
                                  "free one") from None
    for candidate in range(FIRST_PORT, FIRST_PORT + PORT_TRIES):
        try:
            return bind_sockets(host, candidate)
        except OSError:
            continue
    raise ViewServerError(f"the live view found no free port on {host} in {FIRST_PORT}–"
                          f"{FIRST_PORT + PORT_TRIES - 1}; give one, or 0 for any free one")


class RefusedHandler(RequestHandler):
    """Answers any request with 403 and why (no or wrong token, a foreign Host)."""

    def initialize(self, reason: str) -> None:
        """Say `reason` in the answer."""
        self.reason = reason

    def prepare(self) -> None:
        """Refuse before any method runs (GET, POST, a websocket upgrade alike)."""
        raise HTTPError(403, reason="Forbidden")

    def write_error(self, status_code: int, **kwargs) -> None:
        """A one-line plain-text answer."""
        self.set_header("Content-Type", "text/plain; charset=utf-8")
        self.finish(f"{status_code} refused: {self.reason}\n")


class GuardedTornado(BokehTornado):
    """Bokeh's tornado application behind the token and Host gate (see the module docstring).
    BokehJS is loaded from this server with the token in its URLs, so the page's own requests
    pass the gate too."""

    def __init__(self, applications: dict[str, Application], *, token: str,
                 hosts: set[str], **kwargs) -> None:
        """Serve `applications` to requests with `token` whose Host header is in `hosts`."""
        self._token = token.encode()
        self._hosts = {h.lower() for h in hosts}
        super().__init__(applications, extra_websocket_origins=sorted(self._hosts),
                         ico_path="none", **kwargs)

    def refusal(self, request) -> str | None:
        """Why `request` is refused, or None to serve it."""
        if request.host.lower() not in self._hosts:
            return f"host {request.host!r} is not this machine's view ({', '.join(self._hosts)})"
        given = request.query_arguments.get(TOKEN_PARAMETER, [])
        if len(given) != 1 or not hmac.compare_digest(given[0], self._token):
            return ("the URL needs the session's token: open the whole URL hapc printed "
                    f"(…/?{TOKEN_PARAMETER}=…)")
        return None

    def find_handler(self, request, **kwargs):
        """Route a request, or to the refusal when the gate says so."""
        reason = self.refusal(request)
        if reason is not None:
            log.warning("live view: refused %s %s from %s: %s", request.method, request.path,
                        request.remote_ip, reason)
            return self.get_handler_delegate(request, RefusedHandler, {"reason": reason})
        return super().find_handler(request, **kwargs)

    def resources(self, absolute_url: str | bool | None = None) -> Resources:
        """BokehJS from this server (never a CDN: the rig may be offline), token in its URLs."""
        token = quote(self._token.decode(), safe="")

        def versioned(path: str) -> str:
            path = StaticHandler.append_version(path)
            return f"{path}{'&' if '?' in path else '?'}{TOKEN_PARAMETER}={token}"

        return Resources(mode="server", root_url="/", path_versioner=versioned)

    def log_request(self, handler: RequestHandler) -> None:
        """No line per request (the refusals are logged by the gate, without the token)."""


class ViewServer:
    """One Bokeh application (a `make_document(doc)` per browser page) served from a thread of
    its own; `start` returns once it listens, `close` stops it."""

    def __init__(self, make_document: Callable[[Document], None], *, host: str = "127.0.0.1",
                 port: int | None = None, title: str = "live view",
                 warm_up: Callable[[], None] | None = None) -> None:
        """Serve on `host`, on `port` (see `bind_port`); the thread is named after `title`;
        `warm_up` runs before `start` returns (the application's own first-use costs)."""
        self._make_document, self._warm_up = make_document, warm_up
        self._host, self._port_asked, self._title = host, port, title
        self.token = secrets.token_urlsafe(24)
        self.port: int | None = None
        self._thread: threading.Thread | None = None
        self._loop: IOLoop | None = None
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self.scheduling = "not started"  # the server thread's (see SERVER_PRIORITY)

    @property
    def url(self) -> str:
        """The whole URL to open (token included); ViewServerError before `start`."""
        if self.port is None:
            raise ViewServerError("the live view has no URL before start()")
        return f"http://{self._url_host()}:{self.port}/?{TOKEN_PARAMETER}={self.token}"

    def _url_host(self) -> str:
        """The host as a URL names it (an IPv6 address in brackets)."""
        return f"[{self._host}]" if ":" in self._host else self._host

    def start(self) -> None:
        """Listen (in the caller, so a taken port is said here) and serve from a new thread;
        returns once the server is up; ViewServerError if it fails."""
        if self._thread is not None:
            raise ViewServerError("the live view is already started")
        sockets, self.port = bind_port(self._host, self._port_asked)
        hosts = {f"{name}:{self.port}" for name in (*LOCAL_NAMES, self._url_host())}
        self._thread = threading.Thread(target=self._serve, args=(sockets, hosts),
                                        name=f"hapc {self._title}", daemon=True)
        self._thread.start()
        if not self._ready.wait(START_TIMEOUT_S):
            raise ViewServerError(f"the live view did not start within {START_TIMEOUT_S:g} s")
        if self._failure is not None:
            raise ViewServerError(f"the live view failed to start: {self._failure}") \
                from self._failure

    def _serve(self, sockets: list[socket.socket], hosts: set[str]) -> None:
        """The thread: a new event loop, the Bokeh server on it, run until `close`."""
        self.scheduling = hold_fifo(SERVER_PRIORITY)
        asyncio.set_event_loop(asyncio.new_event_loop())
        loop = IOLoop.current()
        try:
            app = GuardedTornado({"/": Application(FunctionHandler(self._make_document))},
                                 token=self.token, hosts=hosts)
            http = HTTPServer(app)
            http.add_sockets(sockets)
            server = BaseServer(loop, app, http)
            server.start()
            self._first_use(app)
        except BaseException as err:  # said by start() in the caller's thread
            self._failure = err
            for s in sockets:
                s.close()
            self._ready.set()
            loop.close(all_fds=True)
            return
        self._loop = loop
        self._ready.set()
        try:
            loop.start()
        finally:
            server.stop(wait=False)
            loop.close(all_fds=True)

    def _first_use(self, app: GuardedTornado) -> None:
        """Pay now, before the session's loop runs, what the first page would otherwise cost
        this thread while holding the GIL: the MIME table, BokehJS's file hashes (its URLs'
        versions), the application's own warm-up."""
        mimetypes.init()
        resources = app.resources()
        _ = resources.js_files, resources.css_files
        if self._warm_up is not None:
            self._warm_up()

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop serving and join the thread (idempotent)."""
        thread, loop = self._thread, self._loop
        if thread is None:
            return
        if loop is not None:
            loop.add_callback(loop.stop)
        thread.join(timeout_s)
        self._loop = None
