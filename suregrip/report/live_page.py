"""`labrun PROTOCOL --live`: a read-only page on 127.0.0.1 that shows the run as it happens.

A run event observer (suregrip/runner/events.py), wired by suregrip/cli/run_cmds.py::_watched. The runner calls the page
from its own thread for every event; the page only folds the event into its state (a bounded, in-memory picture
of the run: suregrip/report/live/state.py) and returns, so a slow, stuck or closed browser can never hold the run
up. Browsers are served by uvicorn in a daemon thread (Starlette routes: suregrip/report/live/app.py), which
reads that state. The journal stays the record; the page is for eyes.
"""

from __future__ import annotations

import socket
import threading
import time

import uvicorn

from suregrip.errors import InputError
from suregrip.report.live.app import build_app
from suregrip.report.live.state import RunState

HOST = "127.0.0.1"           # this machine only (design §3: every server binds 127.0.0.1)
START_TIMEOUT_S = 30.0       # a bound on a hang while uvicorn starts, not a speed requirement


class LivePage:
    """The live page of one run: `start()` serves it, `page(event)` feeds it, `close()` stops it."""

    def __init__(self, port: int = 0) -> None:
        self.port = port
        self.state = RunState()
        self.dropped = 0                       # events the page could not take (never raised to the runner)
        self._closing = threading.Event()
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def start(self) -> str:
        """Listen on 127.0.0.1 (port 0: any free one) and serve from a daemon thread; the page's URL."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((HOST, self.port))
            sock.listen(64)
        except OSError as exc:
            sock.close()
            raise InputError(f"--live-port {self.port}: cannot listen on {HOST}:{self.port} ({exc.strerror}); "
                             "give another port, or 0 for any free one") from None
        self._socket = sock
        self.port = sock.getsockname()[1]
        config = uvicorn.Config(build_app(self.state, self._closing), log_level="warning", access_log=False,
                                lifespan="off", timeout_graceful_shutdown=2)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]}, daemon=True,
                                        name="labrun-live-page")
        self._thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.close()
                raise InputError(f"live page: the server on {self.url} did not start; run without --live")
            time.sleep(0.01)
        return self.url

    def __call__(self, event: dict) -> None:
        """Take one run event; never blocks on a browser and never raises (the run must not notice the page)."""
        try:
            self.state.apply(event)
        except Exception:  # noqa: BLE001 - an odd event costs the page that event, never the run
            self.dropped += 1

    def close(self) -> None:
        """End every stream and stop the server; the state stays readable (`state.snapshot()`)."""
        self._closing.set()
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        if self._socket is not None:
            self._socket.close()
            self._socket = None
