"""The AVD reader on the real scene structure in ../shared/data/avd, with stand-in images."""

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from sb3_infonav.envs import GraphNavEnv
from sb3_infonav.scenes import SceneGraph
from sb3_infonav.scenes.avd import convert_avd, convert_avd_tasks, read_avd_scan, read_instance_names
from sb3_infonav.scenes.scene_graph import FORWARD, ROTATE_CW

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
SCAN = "Home_016_1"
pytestmark = pytest.mark.skipif(not (DATA / "avd" / SCAN).is_dir(), reason=f"real AVD structure not found under {DATA}")


def stand_in_colour(i: int) -> tuple[int, int, int]:
    return (i % 256, (i // 256) * 40 % 256, 128)


@pytest.fixture(scope="module")
def avd_root(tmp_path_factory):
    """A copy of one real scan with a small stand-in JPEG per image (colour = image index)."""
    root = tmp_path_factory.mktemp("avd")
    shutil.copy(DATA / "avd" / "instance_id_map.txt", root)
    scan = root / SCAN
    shutil.copytree(DATA / "avd" / SCAN, scan)
    (scan / "jpg_rgb").mkdir()
    for i, name in enumerate(sorted(json.loads((scan / "annotations.json").read_text()))):
        img = np.zeros((9, 16, 3), np.uint8)
        img[:] = stand_in_colour(i)[::-1]  # written as BGR
        cv2.imwrite(str(scan / "jpg_rgb" / name), img, [cv2.IMWRITE_JPEG_QUALITY, 100])
    return root


@pytest.fixture(scope="module")
def scene(avd_root):
    return read_avd_scan(avd_root / SCAN, read_instance_names(avd_root / "instance_id_map.txt"), resolution=8, progress=False)


def test_structure(scene):
    ann = json.loads((DATA / "avd" / SCAN / "annotations.json").read_text())
    assert scene.num_states == len(ann) and scene.num_locations * 12 == scene.num_states
    names = scene.meta["image_names"]
    i = 0
    assert names[scene.transitions[i, ROTATE_CW]] == ann[names[i]]["rotate_cw"]


def test_views_are_90_degrees_apart(scene):
    # view_k is 3k rotate_cw steps of 30 degrees: the camera directions of the real data must agree
    diff = (scene.heading[scene.views[:, 1]] - scene.heading[scene.views[:, 0]]) % 360
    assert np.median(np.abs(diff - 90)) < 10
    assert (scene.location[scene.views] == scene.location[:, None]).all()


def test_positions_are_metres(scene):
    t = scene.transitions[:, FORWARD]
    ok = t >= 0
    step = np.linalg.norm(scene.positions[scene.location[t[ok]]] - scene.positions[scene.location[ok]], axis=1)
    assert 0.1 < np.median(step) < 1.0  # AVD moves are about 30 cm


def test_images_are_the_named_files(scene):
    for i in (0, 17, scene.num_states - 1):
        np.testing.assert_allclose(scene.images["rgb"][i, 4, 4], stand_in_colour(i), atol=3)


def test_convert_and_replay_the_authors_tasks(avd_root, tmp_path):
    (path,) = convert_avd(avd_root, tmp_path, resolution=8, progress=False)
    scene = SceneGraph.load(path)
    assert scene.split == "test"
    authors = [t for t in json.loads((DATA / "tasks" / "avd_test_one.json").read_text()) if t["scene"] == SCAN]
    tasks, dropped = convert_avd_tasks(authors, {SCAN: scene})
    assert len(tasks) + dropped == len(authors) and len(tasks) > 0.5 * len(authors)
    env = GraphNavEnv([scene], tasks=tasks)
    for _ in range(min(50, len(tasks))):
        _, info = env.reset()
        for _ in range(100):
            _, _, term, trunc, step_info = env.step(env.oracle_action())
            if term or trunc:
                break
        assert step_info["is_success"] and step_info["path_length"] == info["shortest_path_length"]


def test_missing_images_are_a_clear_error(tmp_path):
    scan = tmp_path / SCAN
    shutil.copytree(DATA / "avd" / SCAN, scan)
    with pytest.raises(FileNotFoundError, match="jpg_rgb/ is missing"):
        read_avd_scan(scan, {}, progress=False)
    with pytest.raises(FileNotFoundError, match="instance_id_map.txt is missing"):
        convert_avd(tmp_path, tmp_path / "out")


def test_convert_cli(avd_root, tmp_path):
    from sb3_infonav.cli import main

    tasks = DATA / "tasks" / "avd_test_one.json"
    assert main(["convert", "avd", str(avd_root), "--out", str(tmp_path), "--resolution", "8", "--tasks", str(tasks)]) == 0
    out = json.loads((tmp_path / "tasks" / "avd_test_one.json").read_text())
    assert {t["scene"] for t in out["tasks"]} == {SCAN}
    authors = json.loads(tasks.read_text())
    assert len(out["tasks"]) + out["dropped"] == sum(t["scene"] == SCAN for t in authors)
    assert out["other_scenes"] == sum(t["scene"] != SCAN for t in authors) > 0
