"""tb3rl: deep-Q mapless navigation for a TurtleBot3 Burger (DQN vs Double DQN), TorchRL + Hydra.

Importing the package registers the Gymnasium environment ``tb3rl/TurtleBot3Nav-v0`` (the
standard Gymnasium plugin convention; the entry point is a string, so nothing heavy loads).
"""

from typing import Any

import gymnasium

from tb3rl.envs.config import EnvConfig
from tb3rl.worlds import World, WorldError, load_world

GYM_ID = "tb3rl/TurtleBot3Nav-v0"

if GYM_ID not in gymnasium.registry:
    gymnasium.register(
        id=GYM_ID,
        entry_point="tb3rl.envs.gym_env:TurtleBot3NavEnv",
        vector_entry_point="tb3rl.envs.gym_vector:TurtleBot3NavVectorEnv",
        max_episode_steps=EnvConfig.max_steps,  # the paper's idle limit, the task's own truncation too
        # Gymnasium's passive checker is unusable after a reset that raised (its first-call flag is set
        # before the call); the suite runs its full check_env instead
        disable_env_checker=True,
    )


def __getattr__(name: str) -> Any:
    """``NavEnv`` and ``make_env`` load torch on first use, not at ``import tb3rl``: a program pins its
    numerics (tb3rl.numerics) before torch loads."""
    if name in ("NavEnv", "make_env"):
        from tb3rl.envs import nav_env

        return getattr(nav_env, name)
    raise AttributeError(f"module 'tb3rl' has no attribute {name!r}")


__all__ = ["GYM_ID", "EnvConfig", "NavEnv", "World", "WorldError", "load_world", "make_env"]
