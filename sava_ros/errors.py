"""One error hierarchy for the whole package.

Every error a user can cause is a :class:`SavaError`; each subclass also derives from the matching
built-in so that callers who catch ``ValueError`` or ``OSError`` keep working. Messages say what was
wrong and what to do. The CLI turns a ``SavaError`` into one line and a non-zero exit.
"""

from __future__ import annotations


class SavaError(Exception):
    """Base of every error the package raises on purpose."""


class ParameterError(SavaError, ValueError):
    """A parameter value is out of range, of the wrong type, or unknown."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class ConfigFileError(SavaError, ValueError):
    """A parameter or configuration file cannot be read or does not match the schema."""


class RoadError(SavaError, ValueError):
    """A road profile cannot be built (bad spec, bad CSV row, speed out of range)."""


class SimulationError(SavaError, RuntimeError):
    """The integration failed (non-finite state, step too large for the hydraulic stiffness)."""


class ControlError(SavaError, ValueError):
    """A controller cannot be built or was given an input it cannot use."""


class CommandRejectedError(SavaError, ValueError):
    """A valve command failed the safety checks; ``reason`` is the counter it is reported under."""

    def __init__(self, message: str, *, reason: str = "invalid") -> None:
        self.reason = reason
        super().__init__(message)


class BagError(SavaError, OSError):
    """A bag cannot be written or read (missing, truncated, corrupt, not a bag)."""


class GraphError(SavaError, RuntimeError):
    """The node graph could not start, lost a node, or did not finish."""


class StudyError(SavaError, ValueError):
    """A sweep spec is invalid (unknown axis, bad value or range), or an output directory holds another study."""
