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
