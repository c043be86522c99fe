"""Errors caused by what a user asked for (a bad config, world or checkpoint), not by a bug.

The launchers print these as one line and exit non-zero; anything else keeps its traceback.
"""


class UserInputError(ValueError):
    """Base class: the message names the bad key or value and what was expected."""


class ConfigError(UserInputError):
    """A configuration value is out of range or names something that does not exist."""


class UnknownSettingError(ConfigError, TypeError):
    """A keyword that is not a setting: also the standard ``TypeError`` for an unexpected keyword
    argument, which wrappers that probe optional keywords (TorchRL's ``GymEnv``) catch and retry without."""
