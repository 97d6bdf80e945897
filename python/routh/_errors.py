"""routh's exceptions (raised by the native module and by the package)."""

from typing import Optional


class RouthError(Exception):
    """Every error routh raises."""


class ModelError(RouthError):
    """A model file that does not check or cannot be reduced.

    The message is the rendered diagnostic, as the command line prints it
    (``file:line:col`` and the caret under the cause); ``line``, ``column``
    (from 1) and ``file`` say where, or are None for a problem of no one
    place (a derivation beyond the size budget).
    """

    line: Optional[int] = None
    column: Optional[int] = None
    file: Optional[str] = None


class SettingError(RouthError, ValueError):
    """A bad setting: an unknown parameter, initial condition, input, point
    or option, or one the model refuses (initial velocities that violate a
    constraint)."""


class SimulationError(RouthError, RuntimeError):
    """A run that failed: an input law that is not finite, a solver
    failure, a trajectory reaching a declared fiber basis's singular set."""
