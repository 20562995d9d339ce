"""Scene graphs, their on-disk cache, the readers that build them, the shortest-path oracle and the task lists."""

from sb3_infonav.scenes.oracle import GoalField, SceneOracle
from sb3_infonav.scenes.scene_graph import (
    ACTIONS,
    FORMAT_VERSION,
    IMAGE_GOAL,
    SceneCacheError,
    SceneGraph,
    SceneObject,
    grid_scene_arrays,
)
from sb3_infonav.scenes.tasks import NavTask, load_tasks, save_tasks, task_from_entry
from sb3_infonav.scenes.testing import make_test_scene

__all__ = [
    "ACTIONS",
    "FORMAT_VERSION",
    "IMAGE_GOAL",
    "GoalField",
    "NavTask",
    "SceneCacheError",
    "SceneGraph",
    "SceneObject",
    "SceneOracle",
    "grid_scene_arrays",
    "load_tasks",
    "make_test_scene",
    "save_tasks",
    "task_from_entry",
]
