"""The AVD reader on the real scene structure in ../shared/data/avd, with stand-in images."""

import json
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from sb3_infonav.envs import GraphNavEnv
from sb3_infonav.scenes import SceneGraph, SceneOracle
from sb3_infonav.scenes.avd import convert_avd, convert_avd_tasks, read_avd_scan, read_instance_names
from sb3_infonav.scenes.scene_graph import FORWARD, IMAGE_GOAL, ROTATE_CW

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


# ---------------------------------------------------------------------------------------------- the authors' lists
def authors_tasks(scans=(SCAN,), name="avd_test_one.json"):
    return [t for t in json.loads((DATA / "tasks" / name).read_text()) if t["scene"] in scans]


def test_tasks_accepts_the_authors_list_as_published(scene, tmp_path):
    published = authors_tasks()
    path = tmp_path / "avd_test_one_home16.json"
    path.write_text(json.dumps(published))  # the entries unchanged: scene, start_image, goal_image
    env = GraphNavEnv([scene], tasks=path)
    assert len(env.task_list) == len(published)  # none dropped
    names = scene.meta["image_names"]
    for t, raw in zip(env.task_list, published):
        assert (names[t.start], names[t.target_view], t.goal_object) == (raw["start_image"], raw["goal_image"], IMAGE_GOAL)
    for _ in range(len(published)):
        _, info = env.reset()
        for _ in range(100):
            _, _, term, trunc, step_info = env.step(env.oracle_action())
            if term or trunc:
                break
        assert step_info["is_success"] and step_info["path_length"] == info["shortest_path_length"]


def test_image_goal_is_one_metre_and_sixty_degrees_of_the_goal_image(scene):
    oracle = SceneOracle(scene)
    pos, loc = scene.positions.astype(np.float64), scene.location
    for raw in authors_tasks()[:40]:
        goal_view = scene.meta["image_names"].index(raw["goal_image"])
        goal = oracle.goal_set(IMAGE_GOAL, goal_view)
        dist = np.linalg.norm(pos[loc] - pos[loc[goal_view]], axis=1)
        turn = np.abs((scene.heading.astype(np.float64) - scene.heading[goal_view] + 180) % 360 - 180)
        np.testing.assert_array_equal(goal, (dist <= 1.0 + 1e-6) & (turn < 61.0))
        assert goal[goal_view] and goal.sum() > 1
        # the image 90 degrees away at the goal image's own location is not a goal
        assert not goal[scene.views[goal_view, 1]]


def test_object_goals_stay_for_goal_classes(scene):
    tasks, dropped = convert_avd_tasks(authors_tasks(), {SCAN: scene}, goal="object")
    assert len(tasks) + dropped == len(authors_tasks()) and tasks
    assert all(t["goal_object"] != IMAGE_GOAL and scene.object(t["goal_object"]).name == t["goal_class"] for t in tasks)
    image_tasks, none = convert_avd_tasks(authors_tasks(), {SCAN: scene})
    assert none == 0 and len(image_tasks) == len(authors_tasks())
    # training samples object goals of the dataset's goal classes (envs/avd.json: the annotated instances)
    from sb3_infonav._data import env_definition

    env = GraphNavEnv([scene], goal_classes=env_definition("avd")["goal_classes"])
    _, info = env.reset(seed=0)
    assert info["task"]["goal_object"] != IMAGE_GOAL and info["task"]["goal_class"] in scene.object_classes()


def test_an_unknown_image_in_a_task_is_named(scene):
    bad = dict(authors_tasks()[0], goal_image="009999999990101.jpg")
    with pytest.raises(ValueError, match=r"entry 0: .*goal_image '009999999990101.jpg' is not an image of Home_016_1"):
        GraphNavEnv([scene], tasks=[bad])


# ---------------------------------------------------------------------------------------------- depth
def test_depth_is_read_from_high_res_depth(avd_root, tmp_path):
    scan = tmp_path / SCAN
    shutil.copytree(avd_root / SCAN, scan)
    (scan / "high_res_depth").mkdir()
    names = sorted(json.loads((scan / "annotations.json").read_text()))
    for i, name in enumerate(names):
        depth_mm = np.full((9, 16), 40 * (i % 200) + 8, np.uint16)  # stand-in: millimetres, one value per image
        depth_mm[0, 0] = 0  # "no reading" stays 0 (nearest-neighbour resize keeps it out of the others)
        assert cv2.imwrite(str(scan / "high_res_depth" / (name[:-6] + "03.png")), depth_mm)
    graph = read_avd_scan(scan, {}, resolution=8, progress=False)
    assert graph.images["depth"].shape == (graph.num_states, 8, 8, 1)
    for i in (0, 5, graph.num_states - 1):
        assert graph.images["depth"][i, 4, 4, 0] == i % 200  # 4 cm steps
    # a depth env shows depth views and a depth target: the goal image's depth view
    raw = authors_tasks()[0]
    env = GraphNavEnv([graph], tasks=[raw], modality="depth")
    obs, info = env.reset()
    goal = names.index(raw["goal_image"])
    np.testing.assert_array_equal(obs["target"], graph.images["depth"][goal])
    assert obs["view_0"].shape == (8, 8, 1)
    # a missing depth image is named
    (scan / "high_res_depth" / (names[3][:-6] + "03.png")).unlink()
    missing = rf"high_res_depth/{names[3][:-6]}03.png is missing: the depth image of .* {names[3]}"
    with pytest.raises(ValueError, match=missing):
        read_avd_scan(scan, {}, resolution=8, progress=False)


# ---------------------------------------------------------------------------------------------- bad input
def damage_annotations_truncated(scan):
    text = (scan / "annotations.json").read_text()
    (scan / "annotations.json").write_text(text[: len(text) // 2])
    return "annotations.json: not valid JSON"


def damage_annotations_not_json(scan):
    (scan / "annotations.json").write_text("<html>404 Not Found</html>")
    return "annotations.json: not valid JSON"


def damage_missing_image(scan):
    name = sorted(json.loads((scan / "annotations.json").read_text()))[7]
    (scan / "jpg_rgb" / name).unlink()
    return rf"jpg_rgb/{name} is missing: annotations.json names {name}"


def damage_unknown_image(scan):
    ann = json.loads((scan / "annotations.json").read_text())
    first = sorted(ann)[0]
    ann[first]["forward"] = "001699999990101.jpg"
    (scan / "annotations.json").write_text(json.dumps(ann))
    return rf"entry '{first}': forward names '001699999990101.jpg', which is not an annotated image"


def damage_truncated_mat(scan):
    data = (scan / "image_structs.mat").read_bytes()
    (scan / "image_structs.mat").write_bytes(data[: len(data) // 3])
    return "image_structs.mat: not a readable MATLAB file"


def damage_instance_id_map(scan):
    (scan.parent / "instance_id_map.txt").unlink()
    return "instance_id_map.txt is missing"


@pytest.mark.parametrize(
    "damage",
    [
        damage_annotations_truncated,
        damage_annotations_not_json,
        damage_missing_image,
        damage_unknown_image,
        damage_truncated_mat,
        damage_instance_id_map,
    ],
)
def test_bad_input_is_one_clear_line_and_leaves_out_untouched(avd_root, tmp_path, damage):
    from sb3_infonav.cli import main

    root = tmp_path / "avd"
    shutil.copytree(avd_root, root)
    expected = damage(root / SCAN)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        main(["convert", "avd", str(root), "--out", str(out), "--resolution", "8"])
    msg = str(e.value)
    assert msg.startswith("sb3-infonav convert: error: ") and "\n" not in msg
    assert re.search(expected, msg), msg
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["avd"]  # nothing left behind


def test_a_failed_or_killed_conversion_keeps_the_old_scene(avd_root, tmp_path, monkeypatch):
    out = tmp_path / "out"
    convert_avd(avd_root, out, resolution=8, progress=False)
    before = SceneGraph.load(out / SCAN)
    root = tmp_path / "avd"
    shutil.copytree(avd_root, root)
    damage_missing_image(root / SCAN)
    with pytest.raises(ValueError, match="is missing"):
        convert_avd(root, out, resolution=8, progress=False)

    def killed(self, path, source=""):
        Path(path).mkdir(parents=True)
        (Path(path) / "transitions.npy").write_bytes(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(SceneGraph, "save", killed)
    with pytest.raises(KeyboardInterrupt):
        convert_avd(avd_root, out, resolution=8, progress=False)
    monkeypatch.undo()
    after = SceneGraph.load(out / SCAN)
    np.testing.assert_array_equal(after.transitions, before.transitions)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["avd", "out"] and sorted(p.name for p in out.iterdir()) == [SCAN]


# ---------------------------------------------------------------------------------------------- acceptance
@pytest.fixture(scope="module")
def avd_test_scans(tmp_path_factory):
    """The three test scans of the authors' lists, converted from the real structure with 1-pixel stand-in images."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avd_task_stats import stand_in_dataset

    tmp = tmp_path_factory.mktemp("avd3")
    scans = ["Home_011_1", "Home_013_1", "Home_016_1"]
    root = stand_in_dataset(DATA, tmp / "avd", scans)
    convert_avd(root, tmp / "scenes", scans=scans, resolution=8, progress=False)
    return tmp / "scenes"


def test_evaluate_oracle_on_the_authors_list_succeeds_everywhere(avd_test_scans, tmp_path, capsys):
    from sb3_infonav.cli import main

    tasks = DATA / "tasks" / "avd_test_one.json"
    kwargs = json.dumps({"data_dir": str(avd_test_scans)})
    out = tmp_path / "eval"
    args = ["evaluate", "--env", "InfoNav/AVD-v0", "--policy", "oracle", "--tasks", str(tasks), "--split", "test"]
    assert main([*args, "--targets", "all", "--env-kwargs", kwargs, "--out", str(out), "--maps", "1"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["summary"]["n_episodes"] == 1000 and metrics["summary"]["sr"] == 1.0 and metrics["summary"]["spl"] == 1.0


def test_a_bad_task_list_names_the_file_and_entry(avd_root, tmp_path):
    from sb3_infonav.cli import main

    base = ["convert", "avd", str(avd_root), "--out", str(tmp_path / "out"), "--resolution", "8", "--tasks"]
    thor_list = DATA / "tasks" / "thor_cross_scene_testpath1.json"
    with pytest.raises(SystemExit, match=r"thor_cross_scene_testpath1.json: entry 0 is not one of the authors' avd tasks"):
        main([*base, str(thor_list)])
    assert not (tmp_path / "out").exists()  # checked before any scene is written
    tasks = authors_tasks()
    tasks[5] = dict(tasks[5], start_image="001600000000101.jpg")
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(tasks))
    unknown = r"mine.json: entry 5: .*start_image '001600000000101.jpg' is not an image of Home_016_1"
    with pytest.raises(SystemExit, match=unknown):
        main([*base, str(path)])


@pytest.mark.slow
def test_the_committed_task_statistics_are_current():
    """docs/results/avd_task_stats.json (the README's P and path lengths) is what the script computes today."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import avd_task_stats

    committed = json.loads((Path(__file__).resolve().parents[1] / "docs" / "results" / "avd_task_stats.json").read_text())
    assert avd_task_stats.main(["--data", str(DATA)]) == committed
