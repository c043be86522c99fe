"""tb3rl: deep-Q mapless navigation for a TurtleBot3 Burger (DQN vs Double DQN), TorchRL + Hydra.

Importing the package registers the Gymnasium environment ``tb3rl/TurtleBot3Nav-v0`` (the
standard Gymnasium plugin convention; the entry point is a string, so nothing heavy loads).
"""

import gymnasium

from tb3rl.envs.config import EnvConfig
from tb3rl.envs.nav_env import NavEnv, make_env
from tb3rl.worlds import World, WorldError, load_world

GYM_ID = "tb3rl/TurtleBot3Nav-v0"

if GYM_ID not in gymnasium.registry:
    gymnasium.register(
        id=GYM_ID,
        entry_point="tb3rl.envs.gym_env:TurtleBot3NavEnv",
        vector_entry_point="tb3rl.envs.gym_vector:TurtleBot3NavVectorEnv",
        max_episode_steps=EnvConfig.max_steps,  # the paper's idle limit, the task's own truncation too
    )

__all__ = ["GYM_ID", "EnvConfig", "NavEnv", "World", "WorldError", "load_world", "make_env"]
