"""Exceptions of the core: each names what was wrong, so callers can map it to a code."""


class ManipDesignError(ValueError):
    """Base of every error the core raises on bad input."""


class InputError(ManipDesignError):
    """An array has the wrong shape, or holds NaN, inf or a non-number."""


class ParameterError(ManipDesignError):
    """A parameter is missing, not a finite number, or out of its range."""


class AssemblyError(ParameterError):
    """The design's links cannot be assembled into the parallelogram mechanism."""


class UnreachableError(ManipDesignError):
    """An end-effector position lies outside the arm's reach."""


class SingularityError(ManipDesignError):
    """The configuration is singular where a regular one is needed (J_man not invertible)."""


class ConvergenceError(ManipDesignError):
    """A numerical method (loop closure, integration) failed to converge."""


class PathSegmentError(ManipDesignError):
    """A segment of a planned path cannot be followed; says which.

    Attributes
    ----------
    segment : int
        The segment, counted from 1 (segment k runs from point k to point k + 1).
    """

    def __init__(self, message: str, segment: int) -> None:
        # Both arguments in args: a copy or a pickle (a Dask worker's error) rebuilds it.
        super().__init__(message, int(segment))
        self.segment = int(segment)

    def __str__(self) -> str:
        return str(self.args[0])


class SegmentUnreachableError(PathSegmentError, UnreachableError):
    """A segment of the path leaves the arm's reach (or meets its singular boundary)."""


class AngleLimitError(PathSegmentError):
    """A segment of the path leaves the parallelogram angle limits (gamma_min)."""


class ClusterError(ManipDesignError):
    """A compute cluster cannot be started or reached, or it failed during a run."""


class MechanismFileError(ParameterError):
    """A mechanism file is missing a field, names something unknown or cannot be assembled.

    The message is one line naming the file and the field.
    """
