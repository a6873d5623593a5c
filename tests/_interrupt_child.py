"""Child process for tests/test_robustness_render.py: ``steradian`` with a signal sent from inside a
plugin's constructor, which Mitsuba's scene loader (native code) calls.

    python _interrupt_child.py SIGNUM raise|swallow|after=SECONDS STERADIAN-ARGS...

``raise``: the handler's exception travels back through the loader (which turns it into a load
error); ``swallow``: the constructor catches it, as native code that drops a Python error would.
Measured with random SIGTERMs during a slow load (400 Phong spheres): 2 of 8 runs finished with
exit 0 and replaced the output, 1 ended with a SystemError traceback, 1 with a wrong one-line error.
``after=SECONDS``: the signal comes from a timer thread that many seconds after the first scene load
began, inside Mitsuba's loader (no plugin is patched).
"""

import signal
import sys

import steradian.plugins.phong as phong
from steradian.commands import main

_make = phong.make_plugin


def make_plugin():
    cls = _make()

    class Interrupted(cls):
        def __init__(self, props):
            try:
                signal.raise_signal(int(sys.argv[1]))  # runs the Python handler before it returns
            except KeyboardInterrupt:
                if sys.argv[2] != "swallow":
                    raise
            super().__init__(props)

    return Interrupted


def signal_during_load(signum: int, delay: float) -> None:
    """The signal from a timer thread ``delay`` seconds after the first scene load began (so it
    lands inside Mitsuba's loader, in native code, wherever that is then)."""
    import os
    import threading

    import steradian.render as render

    load = render.load_scene

    def timed(*args, **kwargs):
        if not getattr(timed, "started", False):
            timed.started = True
            threading.Timer(delay, os.kill, (os.getpid(), signum)).start()
        return load(*args, **kwargs)

    render.load_scene = timed


if sys.argv[2].startswith("after="):  # python _interrupt_child.py SIGNUM after=SECONDS ARGS...
    signal_during_load(int(sys.argv[1]), float(sys.argv[2][6:]))
else:
    phong.make_plugin = make_plugin
sys.exit(main(sys.argv[3:]))
