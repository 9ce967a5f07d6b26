"""The live page as a Starlette app: the page, the run's state as JSON, a server-sent event stream, frame pictures.

Read-only by construction: every route is GET (HEAD), nothing a request says reaches a file path (a frame is
asked for by its index in the run's state), and only 127.0.0.1 / localhost Host headers are served (a page on
another site cannot reach the run through DNS rebinding). The stream starts with the whole state, then sends
the events that followed, batched every TICK_S; a client that fell behind the state's log gets the whole state
again. The generator ends when the page closes, so the server can stop with a browser still attached.
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections import OrderedDict
from pathlib import Path

from jinja2 import Environment, FileSystemLoader
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from suregrip.report.live.frame import frame_png
from suregrip.report.live.state import RunState

STATIC = Path(__file__).with_name("static")
TEMPLATES = Path(__file__).parent.parent / "templates"
TICK_S = 0.1                  # how often a stream sends what arrived (eyes need no more)
PING_S = 5.0                  # a comment line on a quiet stream, so a closed browser is noticed
CSP = ("default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self'; "
       "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


def _json(value: object) -> str:
    """JSON that is safe inside a <script type="application/json"> element (no '</script>' can close it)."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _sse(kind: str, data: object) -> str:
    return f"event: {kind}\ndata: {json.dumps(data, separators=(',', ':'), allow_nan=False)}\n\n"


def build_app(state: RunState, closing: threading.Event) -> Starlette:
    """The page's routes over `state`; `closing` set ends every open stream."""
    env = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=True)
    page = env.get_template("live.html.j2")
    pictures: OrderedDict[int, bytes] = OrderedDict()       # the last few frames drawn
    drawing = threading.Lock()                               # frame() runs in starlette's thread pool

    async def index(request: Request) -> Response:
        snap = state.snapshot()
        html = page.render(snap=snap, state_json=_json(snap))
        return HTMLResponse(html, headers={"Content-Security-Policy": CSP, "Cache-Control": "no-store"})

    async def state_json(request: Request) -> Response:
        return JSONResponse(state.snapshot(), headers={"Cache-Control": "no-store"})

    async def events(request: Request) -> Response:
        async def stream():
            snap = state.snapshot()
            seq = snap["seq"]
            yield _sse("state", snap)
            quiet = 0.0
            while not closing.is_set():
                await asyncio.sleep(TICK_S)
                got = state.since(seq)
                if got is None:
                    snap = state.snapshot()
                    seq = snap["seq"]
                    yield _sse("state", snap)
                    quiet = 0.0
                elif got[1]:
                    seq = got[0]
                    yield _sse("events", {"seq": seq, "events": got[1]})
                    quiet = 0.0
                else:
                    quiet += TICK_S
                    if quiet >= PING_S:
                        yield ": ping\n\n"
                        quiet = 0.0

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})

    def frame(request: Request) -> Response:          # sync: starlette draws it in its thread pool
        index = int(request.path_params["index"])
        with drawing:
            png = pictures.get(index)
            if png is None:
                paths = state.frame_paths(index)
                if paths is None:
                    return Response("no such frame (the page keeps the last 64)", status_code=404)
                try:
                    png = pictures[index] = frame_png(*paths)
                except (OSError, ValueError) as exc:
                    return Response(f"frame {index} cannot be drawn: {exc}", status_code=404)
                while len(pictures) > 8:
                    pictures.popitem(last=False)
        return Response(png, media_type="image/png", headers={"Cache-Control": "max-age=3600"})

    routes = [
        Route("/", index, methods=["GET"]),
        Route("/state", state_json, methods=["GET"]),
        Route("/events", events, methods=["GET"]),
        Route("/frame/{index:int}.png", frame, methods=["GET"]),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    hosts = Middleware(TrustedHostMiddleware, allowed_hosts=["127.0.0.1", "localhost"])
    return Starlette(routes=routes, middleware=[hosts])
