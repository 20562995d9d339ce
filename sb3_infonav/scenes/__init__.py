"""Scene graphs, their on-disk cache, and the readers that build them."""

from sb3_infonav.scenes.scene_graph import (
    ACTIONS,
    FORMAT_VERSION,
    SceneCacheError,
    SceneGraph,
    SceneObject,
    grid_scene_arrays,
)
from sb3_infonav.scenes.testing import make_test_scene

__all__ = [
    "ACTIONS",
    "FORMAT_VERSION",
    "SceneCacheError",
    "SceneGraph",
    "SceneObject",
    "grid_scene_arrays",
    "make_test_scene",
]
