"""Navigation environments over scene graphs."""

from sb3_infonav.envs.graph_nav_env import COLLIDED, NO_ACTION, GraphNavEnv
from sb3_infonav.envs.registration import ENV_IDS, make_dataset_env, make_test_env, register_envs

__all__ = [
    "COLLIDED",
    "ENV_IDS",
    "NO_ACTION",
    "GraphNavEnv",
    "make_dataset_env",
    "make_test_env",
    "register_envs",
]
