import json

import numpy as np
import pytest

from sb3_infonav.scenes import FORMAT_VERSION, SceneCacheError, SceneGraph, make_test_scene
from sb3_infonav.scenes.scene_graph import BACK, FORWARD, LEFT, RIGHT, ROTATE_CCW, ROTATE_CW, grid_scene_arrays


@pytest.fixture(scope="module")
def scene():
    return make_test_scene(resolution=32)


def test_grid_moves_follow_heading():
    g = grid_scene_arrays(np.ones((3, 3), bool), step=0.25)
    centre = 4  # (1, 1)
    loc_of = {tuple(c): i for i, c in enumerate(g["cells"].tolist())}
    t = g["transitions"]
    north = 4 * centre + 0
    assert t[north, FORWARD] // 4 == loc_of[(0, 1)]
    assert t[north, BACK] // 4 == loc_of[(2, 1)]
    assert t[north, LEFT] // 4 == loc_of[(1, 0)]
    assert t[north, RIGHT] // 4 == loc_of[(1, 2)]
    east = 4 * centre + 1
    assert t[east, FORWARD] // 4 == loc_of[(1, 2)]
    assert t[east, LEFT] // 4 == loc_of[(0, 1)]
    # moves keep the heading, rotations keep the location
    moves = t[:, :4]
    heading_of_state = np.broadcast_to(np.arange(36)[:, None] % 4, moves.shape)
    assert (moves[moves >= 0] % 4 == heading_of_state[moves >= 0]).all()
    assert (t[:, ROTATE_CW] // 4 == np.arange(36) // 4).all()
    assert (t[north, ROTATE_CW], t[north, ROTATE_CCW]) == (east, 4 * centre + 3)
    np.testing.assert_allclose(g["positions"][centre], [0.25, 0.25])


def test_corner_moves_are_blocked():
    g = grid_scene_arrays(np.ones((2, 2), bool), step=0.5)
    north_at_top_left = 0
    assert g["transitions"][north_at_top_left, FORWARD] == -1
    assert g["transitions"][north_at_top_left, LEFT] == -1
    assert g["transitions"][north_at_top_left, BACK] >= 0


def test_views_are_rotations_of_one_location(scene):
    v = scene.views
    assert (scene.location[v] == scene.location[:, None]).all()
    assert (v[:, 0] == np.arange(scene.num_states)).all()
    # view_1 of heading h is view_0 of heading h+90
    assert (v[v[:, 1], 0] == v[:, 1]).all()
    assert (v[v[:, 1]][:, 0] == scene.transitions[:, ROTATE_CW]).all()
    np.testing.assert_allclose((scene.heading[v[:, 1]] - scene.heading) % 360, 90)


def test_images_are_distinct_per_state(scene):
    flat = scene.images["rgb"].reshape(scene.num_states, -1)
    assert len(np.unique(flat, axis=0)) == scene.num_states


def test_visibility_and_target_views(scene):
    fridge = next(o for o in scene.objects if o.name == "Fridge")
    tv = scene.target_views(fridge.id)
    assert len(tv) > 0
    for s in tv:
        assert fridge.id in scene.visible_objects(int(s))
    others = np.setdiff1d(np.arange(scene.num_states), tv)
    assert all(fridge.id not in scene.visible_objects(int(s)) for s in others)


def test_save_load_roundtrip_memory_mapped(scene, tmp_path):
    path = scene.save(tmp_path / "testhouse", source="unit test")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary directory left behind"
    loaded = SceneGraph.load(path)
    for key in ("transitions", "location", "heading", "positions", "views", "visible_ptr", "visible_ids"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(scene, key))
    np.testing.assert_array_equal(loaded.images["rgb"], scene.images["rgb"])
    assert isinstance(loaded.images["rgb"].base, np.memmap) or not loaded.images["rgb"].flags.owndata
    assert not loaded.images["rgb"].flags.writeable
    assert [o.to_json() for o in loaded.objects] == [o.to_json() for o in scene.objects]
    assert loaded.meta["split"] == "train" and loaded.meta["source"] == "unit test"
    # saving again replaces the cache atomically
    scene.save(path)
    assert SceneGraph.load(path).num_states == scene.num_states


def test_cache_with_missing_array_is_a_clear_error(scene, tmp_path):
    path = scene.save(tmp_path / "s")
    (path / "views.npy").unlink()
    with pytest.raises(SceneCacheError, match=r"views\.npy is missing.*rebuild"):
        SceneGraph.load(path)


def test_cache_with_wrong_version_is_a_clear_error(scene, tmp_path):
    path = scene.save(tmp_path / "s")
    meta = json.loads((path / "meta.json").read_text())
    meta["format_version"] = FORMAT_VERSION + 1
    (path / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(SceneCacheError, match=r"format version .* reads version"):
        SceneGraph.load(path)


def test_foreign_or_missing_cache_is_a_clear_error(scene, tmp_path):
    with pytest.raises(SceneCacheError, match="no meta.json"):
        SceneGraph.load(tmp_path)
    path = scene.save(tmp_path / "s")
    (path / "meta.json").write_text(json.dumps({"format_version": FORMAT_VERSION, "writer": "someone-else"}))
    with pytest.raises(SceneCacheError, match="not written by sb3_infonav"):
        SceneGraph.load(path)


def test_corrupt_array_is_a_clear_error(scene, tmp_path):
    path = scene.save(tmp_path / "s")
    (path / "location.npy").write_bytes(b"not numpy")
    with pytest.raises(SceneCacheError, match=r"location\.npy cannot be read"):
        SceneGraph.load(path)


def test_inconsistent_arrays_are_rejected(scene):
    with pytest.raises(ValueError, match="transitions hold state ids"):
        SceneGraph.from_arrays(
            "bad",
            np.full((4, 6), 7, np.int32),
            np.zeros(4),
            np.zeros(4),
            np.zeros((1, 2)),
            {"rgb": np.zeros((4, 8, 8, 3), np.uint8)},
            [[]] * 4,
            [],
        )
