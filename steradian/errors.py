"""The error types the command line turns into a one-line message and exit code 2."""

__all__ = ["MeasureError", "SceneError", "SteradianError", "warning_line"]


class SteradianError(Exception):
    """Bad input or an unusable backend: the message is one line that names the
    file, the parameter and the allowed range where there is one."""

    exit_code = 2


class MeasureError(SteradianError):
    """Bad input to a measurement (points, ids, scene without emitters)."""


class SceneError(SteradianError):
    """The scene file or its parameters cannot be loaded (``steradian.render`` and
    ``steradian.scenecheck`` raise it; it lives here so neither imports the other)."""


def warning_line(message, category=None, *args, **kwargs) -> str:
    """``warnings.formatwarning`` of the command line and of its worker processes: one line."""
    return f"steradian: warning: {message}\n"
