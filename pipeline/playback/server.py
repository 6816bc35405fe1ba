"""The live viewer: a meshcat server bound to 127.0.0.1 only, and the trial shown in it.

:func:`serve` starts the server (:func:`start_server`), sends the scene
(:func:`pipeline.playback.scene.animate`), prints the URL and blocks until Ctrl-C.
Meshcat's own ``meshcat-server`` serves its web page on every interface (tornado's
``listen(port)``); this one binds both the page and the ZMQ socket to localhost, and serves
meshcat's page with the view panel of :mod:`pipeline.playback.page` added.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time as _time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from pipeline.playback import scene
from pipeline.playback.page import view_controls
from pipeline.playback.scene import meshcat

LOCALHOST = "127.0.0.1"


def start_server(port: int | None = None, controls: str = "") -> tuple[subprocess.Popen, str, str]:
    """Start a meshcat server listening on 127.0.0.1 only; (process, zmq_url, web_url).

    Meshcat's own ``meshcat-server`` serves its web page on every interface (tornado's
    ``listen(port)``); this one binds both the page and the ZMQ socket to localhost.
    ``controls`` (a ``<script>``, :func:`pipeline.playback.page.view_controls`) is added to
    the viewer page it serves. Stop it with ``process.terminate()``.
    """
    command = [sys.executable, "-u", "-m", "pipeline.playback.server", "--bridge"]
    if port is not None:
        command += ["--port", str(port)]
    if controls:
        command += ["--controls", controls]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    urls = {}
    while len(urls) < 2:
        line = process.stdout.readline()
        if not line:
            process.wait(timeout=5)
            raise RuntimeError(f"the meshcat server exited with status {process.returncode} before it started")
        key, _, value = line.strip().partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    threading.Thread(target=process.stdout.read, daemon=True).start()  # keep its pipe from filling
    return process, urls["zmq_url"], urls["web_url"]


def serve(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    time: np.ndarray,
    q: np.ndarray,
    *,
    arrows: Mapping | None = None,
    fps: float = 30,
    port: int | None = None,
    block: bool = True,
    views: Mapping[str, str] | None = None,
    legend: Sequence[tuple[str, int]] = (),
    **options,
) -> tuple[meshcat.Visualizer, subprocess.Popen]:
    """Show the animation in a live meshcat viewer at http://127.0.0.1:PORT/static/.

    Prints the URL, then blocks until Ctrl-C and stops the server. ``block=False``
    returns (visualizer, server process) at once; the caller terminates the process.
    Arguments as :func:`pipeline.playback.scene.animate`; ``views`` and ``legend`` as
    :func:`pipeline.playback.page.view_controls` (the live page gets the same panel).

    Example
    -------
    >>> # serve(model, visual, time, q)   # open the printed URL; Ctrl-C to stop
    """
    def build(vis):
        scene.animate(model, visual_model, time, q, arrows=arrows, fps=fps, vis=vis, **options)

    return serve_scene(build, port=port, block=block, views=views, legend=legend)


def serve_scene(
    build: Callable[[meshcat.Visualizer], object],
    *,
    port: int | None = None,
    block: bool = True,
    views: Mapping[str, str] | None = None,
    legend: Sequence[tuple[str, int]] = (),
) -> tuple[meshcat.Visualizer, subprocess.Popen]:
    """Start the localhost server, let ``build(vis)`` send the scene, print the URL and block
    until Ctrl-C (``block=False``: return (visualizer, server process) at once)."""
    process, zmq_url, web_url = start_server(port, controls=view_controls(views, legend))
    try:
        vis = meshcat.Visualizer(zmq_url=zmq_url)
        build(vis)
    except BaseException:
        process.terminate()
        raise
    print(f"unloader: viewer at {web_url} (Ctrl-C to stop)", flush=True)
    if not block:
        return vis, process
    previous = _stop_on_sigterm()
    try:
        while process.poll() is None:
            _time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        process.terminate()
        process.wait(timeout=5)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return vis, process


def _stop_on_sigterm():
    """SIGTERM (``kill``) stops the viewer as Ctrl-C does, so the server process goes with it;
    the previous handler, or None off the main thread (where handlers cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    if callable(signal.getsignal(signal.SIGTERM)):  # a caller's own handler (the CLI's: exit 143) stays
        return None

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, interrupt)


def _bridge_main(argv: list[str]) -> None:
    """The server process of :func:`start_server`: meshcat's bridge, bound to localhost."""
    import argparse

    import tornado.web

    zmqserver = scene.zmqserver()

    class LocalApplication(tornado.web.Application):
        def listen(self, port, address=None, **kwargs):
            return super().listen(port, address=LOCALHOST, **kwargs)

    parser = argparse.ArgumentParser(prog="python -m pipeline.playback.server --bridge")
    parser.add_argument("--bridge", action="store_true")
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--controls", default="")
    args = parser.parse_args(argv)
    index = (Path(zmqserver.VIEWER_ROOT) / zmqserver.VIEWER_HTML).read_text()
    index = index.replace("</body>", args.controls + "</body>", 1)

    class ViewerPage(tornado.web.RequestHandler):  # meshcat's index.html with the view panel
        def get(self):
            self.set_header("Cache-Control", "no-store")
            self.write(index)

    class LocalBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            return LocalApplication(
                [
                    (r"/static/(?:index\.html)?", ViewerPage),
                    (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache, {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )
    bridge = LocalBridge(host=LOCALHOST, port=args.port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    if "--bridge" in sys.argv[1:]:
        _bridge_main(sys.argv[1:])
    else:
        sys.exit("usage: python -m pipeline.playback.server --bridge [--port N]   (use `unloader view` to play a results file)")
