"""``steradian explore [SCENE.xml] [--port P] [--no-browser]``: the models live in a browser.

Starts the explorer's web server (:mod:`steradian.compare.explore.server`) on 127.0.0.1 only, on a
free port unless ``--port``, prints its URL, opens the browser unless ``--no-browser``; Ctrl-C (or
SIGTERM) stops it cleanly with exit 0. docs/explore.md describes the page and its API.
"""

from __future__ import annotations

import signal
import socket
import sys
import threading
import webbrowser
from pathlib import Path

from ..errors import SteradianError

__all__ = ["register", "run_explore"]


def _port(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not a port number") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"{v}: outside the allowed range [0, 65535] (0: a free port)")
    return v


def register(sub) -> None:
    p = sub.add_parser("explore", help="the models, lights and shading methods live in the browser",
                       description="Serve a page on 127.0.0.1 where each lighting model's lobe, albedo, sampling "
                                   "density, a lit sphere, flat/Gouraud/Phong shading and the spot light's "
                                   "irradiance are computed live by the plugins and Mitsuba. Ctrl-C stops it.")
    p.add_argument("scene", nargs="?", type=Path, default=None,
                   help="a scene rendered in its own panel (it may read files in its own folder only)")
    p.add_argument("--port", type=_port, default=0, help="TCP port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL, do not open a browser")
    p.add_argument("--atlas", type=Path, default=None, metavar="RESULTS.json",
                   help="a stability atlas's results.json (steradian stability -o DIR): its chi-square "
                        "verdict is shown beside the lobe where it has the cell")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.set_defaults(func=run_explore)


def _listen(port: int) -> socket.socket:
    from ..compare.explore.server import HOST

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((HOST, port))
    except OSError as e:
        sock.close()
        raise SteradianError(f"--port {port}: cannot listen on {HOST}:{port} ({e.strerror})") from None
    sock.listen(64)
    return sock


#: Ctrl-C and SIGTERM: blocked in every thread and taken by the main thread with sigwait. Mitsuba's
#: render installs its own SIGINT handler (to stop that render) and keeps it afterwards, so a signal
#: delivered to a handler could be swallowed; a blocked signal is never delivered to one.
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _serve(app, sock: socket.socket) -> None:
    """Serve until Ctrl-C or SIGTERM: uvicorn on a thread (it installs no handlers there)."""
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, name="steradian-explore-http")
    thread.start()
    try:
        while thread.is_alive() and signal.sigtimedwait(STOP_SIGNALS, 0.5) is None:
            pass
    finally:
        server.should_exit = True
        thread.join()


def run_explore(args) -> int:
    from .. import backend
    from ..compare.explore.server import Explorer, create_app, load_atlas

    atlas = load_atlas(args.atlas) if args.atlas is not None else []
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)  # before any other thread starts
    explorer = Explorer(variant=args.variant or backend.DEFAULT_VARIANT, scene_path=args.scene, atlas=atlas)
    try:
        explorer.start()  # the variant and the scene: errors here are one line before any port is opened
        sock = _listen(args.port)
        url = f"http://{sock.getsockname()[0]}:{sock.getsockname()[1]}/"
        print(f"steradian explore: {url}  (Ctrl-C stops)", flush=True)
        if not args.no_browser:
            threading.Thread(target=webbrowser.open, args=(url,), daemon=True).start()
        try:
            _serve(create_app(explorer), sock)
        finally:
            sock.close()
    finally:
        explorer.executor.shutdown(wait=True, cancel_futures=True)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    print("steradian explore: stopped", file=sys.stderr)
    return 0
