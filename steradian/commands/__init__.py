"""The ``steradian`` command line (also ``python -m steradian``): the top layer.

Every argparse definition, terminal message and exit code lives in this
package, one module per command; the library below (:mod:`steradian`,
:mod:`steradian.compare`, :mod:`steradian.plugins`) never imports it.

Each module in :data:`COMMAND_MODULES` has ``register(subparsers)``, which
adds its parser and sets ``func``. Shared options come from
:mod:`steradian.commands.options`, so every command spells them the same way.

Errors: a :class:`~steradian.errors.SteradianError` prints one line
``steradian: error: ...`` and exits with its ``exit_code`` (2);
``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from ..errors import SteradianError, warning_line
from ..outputs import interrupts_raise, raise_if_interrupted
from .options import EXIT_INTERRUPTED

__all__ = ["COMMANDS", "COMMAND_MODULES", "EXIT_INTERRUPTED", "EXIT_USAGE", "build_parser", "main"]

#: Each command and the module that adds it (``register(subparsers)``), in ``--help`` order.
COMMANDS = {
    "render": "steradian.commands.render",
    "measure": "steradian.commands.measure",  # measure irradiance|intensity|flux
    "shading": "steradian.commands.shading",  # flat, Gouraud, Phong study
    "validate": "steradian.commands.validate",
    "compare": "steradian.commands.compare",
    "gallery": "steradian.commands.gallery",  # every bundled scene, small, on one page
    "stability": "steradian.commands.stability",  # where each BSDF and light fails
    "spectral": "steradian.commands.spectral",  # colour under real illuminants: spectral against RGB
    "plan": "steradian.commands.plan",  # the model a scene needs, and why
    "fit": "steradian.commands.fit",  # the simplest BSDF model a material needs
    "falsecolor": "steradian.commands.falsecolor",  # one EXR layer in false colour
    "explore": "steradian.commands.explore",  # the models live in the browser
    "cluster": "steradian.commands.cluster",  # the Dask cluster --scheduler names
}
#: The modules that add subcommands, in ``--help`` order.
COMMAND_MODULES = tuple(dict.fromkeys(COMMANDS.values()))

EXIT_USAGE = 2


def _version() -> str:
    from .. import __version__

    return __version__


class _Parser(argparse.ArgumentParser):
    """argparse that names the program consistently and exits 2 on bad usage."""

    def error(self, message):  # noqa: D401 - argparse API
        if "expected one argument" in message or "expected at least one argument" in message:
            # argparse reads a value that starts with '-' and is not a plain number (-3,-3,0) as an option
            message += ("; a value starting with '-' is read as an option: quote it with a leading space, "
                        "e.g. --grid ' -3,-3,0' 6,0,0 0,6,0 4x4")
        self.exit(EXIT_USAGE, f"steradian: error: {message}\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of ``command`` alone (a name in :data:`COMMANDS`): a command
    line that names its command imports only that command's module, not every other one's."""
    parser = _Parser(prog="steradian", description="A physically grounded reference renderer built on Mitsuba 3.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--version", action="version", version=f"steradian {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in ([COMMANDS[command]] if command is not None else COMMAND_MODULES):
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # accepted anywhere on the line
    argv = [a for a in argv if a != "--debug"]
    # From the first line, SIGTERM cleans up like Ctrl-C (no temporary file is left), and both are
    # remembered: one that native code swallowed still ends the command (steradian.outputs).
    with interrupts_raise():
        try:  # from the start: Ctrl-C while the command modules are imported is one line too, not a traceback
            try:
                # The first word names the command (options of steradian itself come before it: all commands then).
                parser = build_parser(argv[0]) if argv and argv[0] in COMMANDS else build_parser()
                args = parser.parse_args(argv)
                args.debug = debug
                warnings.formatwarning = warning_line
                return args.func(args) or 0
            except Exception:
                raise_if_interrupted()  # an error an interrupt caused (a plugin constructor cut short) is the interrupt
                raise
        except SteradianError as e:
            if debug:
                raise
            print(f"steradian: error: {e}", file=sys.stderr)
            return e.exit_code
        except OSError as e:  # a late write error (disk full, file-size limit) in a writer that did not name it
            if debug:
                raise
            where = f"{e.filename}: " if e.filename else ""
            print(f"steradian: error: {where}{e.strerror or e}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt:
            if debug:
                raise
            print("steradian: interrupted; nothing was written", file=sys.stderr)
            return EXIT_INTERRUPTED
