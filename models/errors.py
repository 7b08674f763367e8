"""The one exception family of larynx-sim.

Every error a user can cause with bad input derives from :class:`LarynxSimError`; the
CLI prints its message as one line and exits with code 2. Messages name the offending
value and what is allowed.
"""


class LarynxSimError(Exception):
    """Base class of every error caused by bad input or an impossible request."""


class ParameterError(LarynxSimError, ValueError):
    """A parameter is missing, non-finite, of the wrong type or out of its allowed range."""


class InputFileError(LarynxSimError):
    """An input file is missing, unreadable or malformed."""


class StartCollision(ParameterError):
    """The anatomy's start configuration puts the robot into the tissue: the entry pose
    is bad input (a start is never searched around)."""
