"""Exceptions with a meaning for the user interface."""


class MartaInputError(ValueError):
    """Bad user input: a one-line message naming the field and its allowed range.

    The CLI turns it into ``error: <message>`` on stderr and exit code 2.
    """


class SimulationDivergedError(RuntimeError):
    """The physics produced NaN/Inf or MuJoCo raised a warning (one evaluation is lost)."""
