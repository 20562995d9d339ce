"""Navigation environments over scene graphs."""

from sb3_infonav.envs.graph_nav_env import NO_ACTION, GraphNavEnv, NavTask, load_tasks, save_tasks
from sb3_infonav.envs.oracle import GoalField, SceneOracle
from sb3_infonav.envs.registration import ENV_IDS, make_dataset_env, make_test_env, register_envs

__all__ = [
    "ENV_IDS",
    "NO_ACTION",
    "GoalField",
    "GraphNavEnv",
    "NavTask",
    "SceneOracle",
    "load_tasks",
    "make_dataset_env",
    "make_test_env",
    "register_envs",
    "save_tasks",
]
