"""The application's error for input a user gave, and the process exit codes of the commands."""

#: Process exit codes of ``drake-vs run`` (``compare`` and ``analyze`` use the same ones; here,
#: not in :mod:`drake_vs.app.runner`, so that the CLI reads them without importing a run).
EXIT_CONVERGED = 0
EXIT_NOT_CONVERGED = 1
EXIT_BAD_SCENARIO = 2
EXIT_DIVERGED = 3
EXIT_NOT_DETECTED = 4
EXIT_WALL_TIME = 5
EXIT_INTERNAL_ERROR = 6
EXIT_LIMITS_EXCEEDED = 7


class ScenarioError(ValueError):
    """A scenario that cannot be built; the message names the offending key."""
