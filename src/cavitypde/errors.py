"""Exceptions shared by every solver and the command line.

:class:`CavityInputError` is bad input: the CLI prints its one-line message and exits with status 2.
:class:`SolverFailure` is a solver that broke down (NaN, step-size collapse); it carries what was
computed up to that point in ``partial``.
"""


class CavityInputError(ValueError):
    """Invalid user input: the message is one line naming the field and the accepted range."""


class SolverFailure(RuntimeError):
    """A solver stopped before the requested end.

    Attributes
    ----------
    where : str
        Which solver and which stage failed.
    t : float
        Time [s] at which it failed.
    partial : object
        The result computed up to the failure (same type the solver returns on success).
    """

    def __init__(self, message, *, where="", t=float("nan"), partial=None):
        super().__init__(message)
        self.where = where
        self.t = t
        self.partial = partial
