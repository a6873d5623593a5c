"""``python -m steradian``: the command line (:func:`steradian.commands.main`).

Ctrl-C or SIGTERM while the command line is imported ends with one line and
exit code 130, as they do later inside :func:`~steradian.commands.main` (the
``steradian`` script starts here too).
"""

import signal
import sys

__all__ = ["run"]


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run() -> int:
    signal.signal(signal.SIGTERM, _interrupt)  # until main() installs its own, as Python does for SIGINT
    try:
        from steradian.commands import main
    except KeyboardInterrupt:
        print("steradian: interrupted; nothing was written", file=sys.stderr)
        return 130
    return main()


if __name__ == "__main__":
    raise SystemExit(run())
