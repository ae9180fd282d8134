"""The package's exceptions: one root, a few subclasses.

Every error that rodplan raises on purpose is a :class:`RodplanError`, so a caller (and the CLI)
can tell bad input and planning failures from bugs.
"""


class RodplanError(Exception):
    """Root of every exception rodplan raises on purpose."""


class InvalidInputError(RodplanError, ValueError):
    """An argument has the wrong shape, type or value (the message names it)."""


class ProblemError(InvalidInputError):
    """A problem file is malformed: the message names the key and the value found."""


class IntegrationError(RodplanError, RuntimeError):
    """The rod's equations could not be integrated (step limit reached, non-finite state)."""


class PlanningError(RodplanError, RuntimeError):
    """The planner could not be set up or failed while planning."""


class Terminated(BaseException):
    """SIGTERM arrived: ``rodplan.cli`` turns the signal into this exception, so that the
    ``finally`` blocks on the way out remove temporary files (not a RodplanError: nothing
    should catch it as an error)."""


def raise_terminated(signum, frame) -> None:
    """A SIGTERM handler: raise :class:`Terminated` in the main thread."""
    raise Terminated
