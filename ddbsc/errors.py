"""Exception types raised by ddbsc.

Every error a user can cause derives from :class:`DDBSCError`, so an application (or the
command-line tool) can catch the project's errors without hiding programming mistakes.
"""

from __future__ import annotations


class DDBSCError(Exception):
    """Base class of every error raised deliberately by ddbsc."""


class ParameterError(DDBSCError, ValueError):
    """A bad argument to the Python API: a time step, scheme, grid, force vector or count.

    The message names the argument and the value given. It is a ``ValueError`` too, so
    code that catches ``ValueError`` catches it.
    """


class CurveError(DDBSCError, ValueError):
    """A disk B-spline curve that cannot exist: bad shapes, radii, knots or envelope."""


class MaterialError(DDBSCError, ValueError):
    """Material densities of the wrong shape, sign or type."""


class ConstraintError(DDBSCError, ValueError):
    """Linear constraints that contradict each other, repeat each other or fix everything."""


class SimulationError(DDBSCError, RuntimeError):
    """A simulation that cannot go on: non-finite state, lost region or non-positive radius.

    Attributes
    ----------
    step : int or None
        Index of the step that failed.
    time : float or None
        Simulated time of the failed step.
    """

    def __init__(self, message: str, *, step: int | None = None, time: float | None = None):
        super().__init__(message)
        self.step = step
        self.time = time


class SceneError(DDBSCError, ValueError):
    """A scene file that cannot be loaded: syntax, unknown keys, wrong types or values."""


class CheckpointError(DDBSCError, ValueError):
    """A run that cannot be resumed: no checkpoint, a damaged one, or one of another scene."""


class AccuracyWarning(UserWarning):
    """A result less accurate than asked for, computed anyway: for example a default grid
    whose estimated error of K is above its tolerance at the cap on points
    (:func:`ddbsc.assembly.default_grid`). The ``ddbsc`` command prints it as
    ``ddbsc: warning: ...``.
    """


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised by the ``ddbsc`` command's handler: a run ends as after Ctrl-C.

    A :class:`KeyboardInterrupt`, so that everything that keeps a run's output valid on
    Ctrl-C (the collections, the summary, the checkpoint) does the same for SIGTERM; the
    command exits with 143 instead of 130.
    """
