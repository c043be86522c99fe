"""Errors caused by what a user asked for (a bad config, world or checkpoint), not by a bug.

The launchers print these as one line and exit non-zero; anything else keeps its traceback.
"""

import math
import re


class UserInputError(ValueError):
    """Base class: the message names the bad key or value and what was expected."""


class ConfigError(UserInputError):
    """A configuration value is out of range or names something that does not exist."""


class UnknownSettingError(ConfigError, TypeError):
    """A keyword that is not a setting: also the standard ``TypeError`` for an unexpected keyword
    argument, which wrappers that probe optional keywords (TorchRL's ``GymEnv``) catch and retry without."""


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,39}")


def shown(value: object) -> str:
    """A value read from a file, as an error may quote it: a short identifier or a finite number as
    itself, anything else by its type only, so an error never echoes the lines of a file that is not ours
    (``/etc/shadow`` parses as YAML too)."""
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, int | float) and math.isfinite(value):
        return repr(value)
    if isinstance(value, str) and _IDENTIFIER.fullmatch(value):
        return repr(value)
    if isinstance(value, str):
        return f"a string of {len(value)} characters"
    if isinstance(value, list | tuple | dict):
        return f"a {type(value).__name__} of {len(value)} items"
    return f"a {type(value).__name__}"
