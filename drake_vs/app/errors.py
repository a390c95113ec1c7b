"""The application's error for input a user gave."""


class ScenarioError(ValueError):
    """A scenario that cannot be built; the message names the offending key."""
