"""SynthHouse: the generator, the renderer, the dataset cache, its task lists and commands (issue 3).

Houses here are rendered at 24 pixels to stay fast; the default dataset itself is built only by
the slow tests.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sb3_infonav  # noqa: F401  (registers the env ids)
from sb3_infonav._data import split_of
from sb3_infonav.cli import main as cli_main
from sb3_infonav.envs.graph_nav_env import GraphNavEnv
from sb3_infonav.scenes.oracle import SceneOracle
from sb3_infonav.scenes.scene_graph import ROTATE_CW, SceneGraph
from sb3_infonav.scenes.synthhouse.catalogue import CATALOGUE, CLASSES, ROOM_PLANS, semantic_ids
from sb3_infonav.scenes.synthhouse.dataset import (
    EVAL_SPLITS,
    TARGETS,
    HouseSpec,
    dataset_version,
    definition,
    generate_dataset,
    house_specs,
    load_dataset,
    load_default_tasks,
    make_default_task_lists,
    read_manifest,
    sample_eval_tasks,
    task_list_path,
)
from sb3_infonav.scenes.synthhouse.generator import (
    CATEGORIES,
    GENERATOR_VERSION,
    SynthHouseConfig,
    generate_house,
    house_geometry,
    make_house_scene,
)
from sb3_infonav.scenes.synthhouse.renderer import render_views, visible_sets

TINY = SynthHouseConfig(resolution=24, modalities=("rgb", "depth", "semantic"))
GOALS = definition()["goal_classes"]


@pytest.fixture(scope="module", params=CATEGORIES)
def house(request):
    """A two-room house of each category, and its scene."""
    category = request.param
    h = generate_house(7, category, n_rooms=2, config=TINY)
    return h, make_house_scene(7, category, name=f"tiny_{category}", split="train", n_rooms=2, config=TINY)


def _scene_bytes(scene: SceneGraph, path: Path) -> dict[str, bytes]:
    scene.save(path)
    return {f.name: f.read_bytes() for f in sorted(path.iterdir())}


def test_catalogue_has_twenty_distinct_classes():
    assert len(CATALOGUE) >= 20
    looks = {(c.footprint, tuple((p.z, p.material.colour, p.material.texture) for p in c.parts)) for c in CATALOGUE}
    assert len(looks) == len(CATALOGUE), "two classes are drawn alike"
    for plan in ROOM_PLANS.values():
        for name, _ in plan:
            assert name in CLASSES
    for entry in GOALS.values():
        for name in entry["known"] + entry["novel"]:
            assert name in CLASSES, f"goal class {name} is not in the catalogue"


def test_same_seed_gives_byte_identical_scenes(tmp_path):
    a = make_house_scene(3, "kitchen", name="h", config=TINY)
    b = make_house_scene(3, "kitchen", name="h", config=TINY)
    assert _scene_bytes(a, tmp_path / "a") == _scene_bytes(b, tmp_path / "b")


def test_different_seeds_give_different_layouts():
    maps = {tuple(generate_house(seed, "bedroom", config=TINY).ascii_map()) for seed in range(6)}
    assert len(maps) == 6
    objects = {tuple((o.name, o.rect) for o in generate_house(seed, "bedroom", n_rooms=1).objects) for seed in range(6)}
    assert len(objects) == 6


def test_house_structure(house):
    h, scene = house
    assert 1 <= len(h.rooms) <= 4 and h.category == scene.category
    assert {r.category for r in h.rooms} <= set(CATEGORIES) and len({r.category for r in h.rooms}) == len(h.rooms)
    # every free cell is reachable from every other: the grid is one connected component
    oracle = SceneOracle(scene)
    field = oracle.compute_field(np.arange(scene.num_states) == 0)
    assert (field.action_distance >= 0).all()
    # objects block their cells; the camera is never inside one
    occupied = h.occupied
    cells = np.asarray(scene.positions) / scene.grid_step
    assert not occupied[np.round(cells[:, 1]).astype(int), np.round(cells[:, 0]).astype(int)].any()


def test_every_goal_object_has_a_target_view_and_is_reachable(house):
    _, scene = house
    entry = GOALS[scene.category]
    goal_objects = [o for o in scene.objects if o.name in entry["known"] + entry["novel"]]
    assert goal_objects, f"{scene.name} has no goal object"
    oracle = SceneOracle(scene)
    for obj in scene.objects:
        views = scene.target_views(obj.id)
        assert len(views), f"{obj.name} has no target view"
        field = oracle.field(obj.id, int(views[0]))
        assert field.goal.any() and (field.action_distance >= 0).all(), f"{obj.name} is not reachable from every state"


def test_visible_sets_agree_with_the_id_buffer(house):
    h, scene = house
    geom = house_geometry(h, TINY)
    rng = np.random.default_rng(0)
    states = rng.choice(scene.num_states, size=min(200, scene.num_states), replace=False)
    cells = np.round(np.asarray(scene.positions)[np.asarray(scene.location)[states]][:, ::-1] / scene.grid_step)
    out = render_views(geom, cells.astype(int), np.asarray(scene.heading)[states] // 90, TINY.resolution)
    assert np.array_equal(out.rgb, np.asarray(scene.images["rgb"])[states]), "stored images differ from a re-render"
    min_pixels = round(TINY.min_visible_fraction * TINY.resolution**2)
    ids = {o.id: o for o in h.objects}
    sem = semantic_ids()
    for k, s in enumerate(states.tolist()):
        stored = set(scene.visible_objects(s).tolist())
        buffer_ids, counts = np.unique(out.instance[k][out.instance[k] > 0], return_counts=True)
        for oid, n in zip(buffer_ids.tolist(), counts.tolist()):
            near = out.distance[k][out.instance[k] == oid].min() <= TINY.visibility_distance + 1e-6
            assert (oid in stored) == (n >= min_pixels and near), (s, oid, n)
            # the semantic buffer names the class of the instance buffer's object
            assert (out.semantic[k][out.instance[k] == oid] == sem[ids[oid].name]).all()
        # independently of the buffers: a visible object has a cell within reach and in front
        here = np.asarray(scene.positions)[scene.location[s]] / scene.grid_step + 0.5
        fwd = np.array([(0, -1), (1, 0), (0, 1), (-1, 0)][int(scene.heading[s] // 90)])
        for oid in stored:
            r0, r1, c0, c1 = ids[oid].rect
            corners = np.array([(x, y) for x in np.linspace(c0, c1, 5) for y in np.linspace(r0, r1, 5)]) - here
            ahead = corners @ fwd
            assert (ahead > 0).any() and np.linalg.norm(corners, axis=1).min() * scene.grid_step <= 1.5 + 0.2


def test_views_rotate_consistently(house):
    h, scene = house
    views = np.asarray(scene.views)
    heading, location = np.asarray(scene.heading), np.asarray(scene.location)
    for k in range(1, 4):
        assert (location[views[:, k]] == location).all()
        assert np.allclose(heading[views[:, k]], (heading + 90 * k) % 360)
    assert (views[:, 1] == np.asarray(scene.transitions)[:, ROTATE_CW]).all()
    assert (views[views[:, 1], 0] == views[:, 1]).all()  # view_1 of heading h is view_0 of heading h + 90
    # the right edge of a view meets the left edge of the view 90 degrees clockwise (a seamless panorama)
    rgb = np.asarray(scene.images["rgb"]).astype(np.float32)
    seam = np.abs(rgb[:, :, -1] - rgb[views[:, 1]][:, :, 0]).mean()
    wrong = np.abs(rgb[:, :, 0] - rgb[views[:, 1]][:, :, -1]).mean()
    assert seam < 0.5 * wrong, (seam, wrong)
    # and a direct render at heading h + 90 is the stored view_1
    s = np.arange(0, scene.num_states, 37)
    cells = np.round(np.asarray(scene.positions)[location[s]][:, ::-1] / scene.grid_step).astype(int)
    out = render_views(house_geometry(h, TINY), cells, ((heading[s] // 90 + 1) % 4).astype(int), TINY.resolution)
    assert np.array_equal(out.rgb, np.asarray(scene.images["rgb"])[views[s, 1]])


def test_modalities_and_depth(house):
    _, scene = house
    n, res = scene.num_states, TINY.resolution
    for m in ("rgb", "depth", "semantic"):
        assert scene.images[m].dtype == np.uint8 and scene.images[m].shape[:3] == (n, res, res)
    assert scene.images["depth"].shape[-1] == 1 and scene.images["semantic"].shape[-1] == 1
    # the centre pixel of a view facing an adjacent wall or object is near
    front_blocked = np.asarray(scene.transitions)[:, 0] < 0
    depth = np.asarray(scene.images["depth"])[:, res // 2, res // 2, 0]
    assert depth[front_blocked].mean() < depth[~front_blocked].mean()
    env = GraphNavEnv([scene], goal_classes=GOALS, modality="depth")
    assert env.reset(seed=0)[0]["view_0"].shape == (res, res, 1)


def test_splits_are_disjoint():
    specs = house_specs()
    defn = definition()
    by_split = {s: {h.name for h in specs if h.split == s} for s in ("train", "val", "test")}
    assert not (by_split["train"] & by_split["val"]) and not (by_split["train"] & by_split["test"])
    assert not (by_split["val"] & by_split["test"])
    assert len({h.seed for h in specs}) == len(specs)
    for h in specs:
        assert split_of(defn, h.name) == h.split
    for category in CATEGORIES:
        counts = [sum(h.category == category and h.split == s for h in specs) for s in ("train", "val", "test")]
        assert counts[0] > counts[1] > 0 and counts[1] == counts[2]


def test_novel_classes_are_never_training_targets():
    known = {c for e in GOALS.values() for c in e["known"]}
    novel = {c for e in GOALS.values() for c in e["novel"]}
    assert novel and not known & novel
    scenes = [make_house_scene(11 + i, c, name=f"t{i}", split="train", config=TINY) for i, c in enumerate(CATEGORIES)]
    env = GraphNavEnv(scenes, split="train", goal_classes=GOALS, targets="known")
    seen = {env.reset(seed=i)[1]["task"]["goal_class"] for i in range(300)}
    assert seen <= known and len(seen) > 4
    env_novel = GraphNavEnv(scenes, split="train", goal_classes=GOALS, targets="novel")
    assert {env_novel.reset(seed=i)[1]["task"]["goal_class"] for i in range(100)} <= novel


def test_committed_task_lists_match_the_generator():
    names = {s: {h.name for h in house_specs() if h.split == s} for s in EVAL_SPLITS}
    for split in EVAL_SPLITS:
        for targets in TARGETS:
            data = json.loads(task_list_path(split, targets).read_text())
            assert data["generator_version"] == GENERATOR_VERSION and data["dataset_version"] == dataset_version()
            tasks = load_default_tasks(split, targets)
            assert len(tasks) == definition()["tasks"]["per_list"]
            assert {t.scene for t in tasks} == names[split]
            category = {h.name: h.category for h in house_specs()}
            assert all(t.goal_class in GOALS[category[t.scene]][targets] for t in tasks)


def test_task_lists_of_another_generator_are_refused(tmp_path, monkeypatch):
    import sb3_infonav.scenes.synthhouse.dataset as ds

    monkeypatch.setattr(ds, "GENERATOR_VERSION", "0")
    with pytest.raises(ValueError, match="generator version"):
        ds.load_default_tasks("val", "known")


def _tiny_specs() -> list[HouseSpec]:
    return [HouseSpec("SynthHouse1", "kitchen", "train", 5), HouseSpec("SynthHouse9", "kitchen", "val", 6)]


def _generate_in_child(out: str) -> str:
    # workers=2 in a daemonic pool worker (as in a SubprocVecEnv): it renders in subprocesses of the package's own module
    return str(generate_dataset(out, specs=_tiny_specs(), config=TINY, workers=2, progress=False))


def test_concurrent_generation_builds_once(tmp_path):
    out = tmp_path / "synth"
    with mp.get_context("spawn").Pool(2) as pool:
        paths = pool.map(_generate_in_child, [str(out), str(out)])
    assert paths == [str(out), str(out)]
    manifest = read_manifest(out)
    assert [h["name"] for h in manifest["houses"]] == ["SynthHouse1", "SynthHouse9"]
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == ["synth"]
    # reused, not rebuilt
    stamp = (out / "manifest.json").stat().st_mtime_ns
    generate_dataset(out, specs=_tiny_specs(), config=TINY, progress=False)
    assert (out / "manifest.json").stat().st_mtime_ns == stamp


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "data"
    return generate_dataset(out, specs=_tiny_specs(), config=TINY, workers=1, progress=False)


def test_registered_env_uses_synthhouse(tiny_dataset):
    env = gym.make("InfoNav/SynthHouse-v0", data_dir=tiny_dataset, split="train")
    obs, info = env.reset(seed=0)
    assert info["task"]["scene"] == "SynthHouse1" and obs["view_0"].shape == (24, 24, 3)
    assert info["task"]["goal_class"] in GOALS["kitchen"]["known"]
    obs, _, _, _, info = env.step(int(info.get("oracle_action", 0)))
    assert "oracle_action" in info
    env = gym.make("InfoNav/SynthHouse-v0", data_dir=tiny_dataset, split="val", tasks=None, targets="novel", modality="depth")
    assert env.reset(seed=0)[0]["target"].shape == (24, 24, 1)
    # the committed lists name the default houses, not these
    with pytest.raises(ValueError, match="made for dataset"):
        gym.make("InfoNav/SynthHouse-v0", data_dir=tiny_dataset, split="val")
    with pytest.raises(ValueError, match="no house of split 'test'"):
        load_dataset(tiny_dataset, split="test")


def test_show_and_synth_commands(tiny_dataset, tmp_path, capsys):
    png = tmp_path / "house.png"
    assert cli_main(["show", str(tiny_dataset / "SynthHouse1"), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli_main(["show", "SynthHouse9", "--data-dir", str(tiny_dataset), "--out", str(png), "--state", "3"]) == 0
    assert cli_main(["synth", "list", "--data-dir", str(tiny_dataset)]) == 0
    assert cli_main(["synth", "stats", "--data-dir", str(tiny_dataset), "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "SynthHouse1" in out and "SynthHouse9" in out
    assert json.loads((tmp_path / "s.json").read_text())["splits"]["val"]["houses"] == 1


def test_visible_sets_thresholds():
    class Out:  # two states, one object of 3 pixels at 1 m and one of 1 pixel at 2 m
        instance = np.zeros((2, 2, 2), np.int32)
        distance = np.ones((2, 2, 2), np.float32)

    Out.instance[0] = [[1, 1], [1, 2]]
    Out.distance[0, 1, 1] = 2.0
    assert visible_sets(Out, min_pixels=1, max_distance=1.5) == [[1], []]
    assert visible_sets(Out, min_pixels=1, max_distance=2.5) == [[1, 2], []]
    assert visible_sets(Out, min_pixels=4, max_distance=2.5) == [[], []]


def test_eval_task_sampler_band_and_short_share(house):
    _, scene = house
    tasks = sample_eval_tasks([scene], GOALS, "known", 40, seed=0, max_geodesic=3.0, short_share=0.25)
    env = GraphNavEnv([scene], goal_classes=GOALS, tasks=tasks)
    lengths, geo = [], []
    for i in range(len(tasks)):
        info = env.reset(options={"task_index": i})[1]
        lengths.append(info["shortest_path_length"])
        geo.append(info["geodesic_distance"])
    assert sum(n < 5 for n in lengths) == 10 and max(geo) <= 3.0 + 1e-6
    assert {t.goal_class for t in tasks} <= set(GOALS[scene.category]["known"])
    assert tasks == sample_eval_tasks([scene], GOALS, "known", 40, seed=0, max_geodesic=3.0, short_share=0.25)


def _oracle_succeeds(env) -> bool:
    """Run the oracle from the env's current state to the episode's end: did it succeed?"""
    done = False
    while not done:
        _, _, term, trunc, info = env.step(env.oracle_action())
        done = term or trunc
    return bool(info["is_success"])


@pytest.mark.slow
def test_default_dataset_and_its_task_lists():
    scenes = load_dataset()
    assert len(scenes) == len(house_specs())
    for scene in scenes:
        entry = GOALS[scene.category]
        for obj in scene.objects:
            if obj.name in entry["known"] + entry["novel"]:
                assert len(scene.target_views(obj.id)), (scene.name, obj.name)
    lists = make_default_task_lists(scenes)
    for (split, targets), tasks in lists.items():
        assert tasks == load_default_tasks(split, targets), f"{split}/{targets}: the committed list is stale"
        # at least as hard as the authors' AI2-THOR lists, and the oracle solves every task
        env = gym.make("InfoNav/SynthHouse-v0", split=split, targets=targets).unwrapped
        lengths, dist, success = [], [], []
        for i in range(len(tasks)):
            info = env.reset(options={"task_index": i})[1]
            scene, task = env.scene, env.task
            pos, loc = np.asarray(scene.positions), np.asarray(scene.location)
            dist.append(np.linalg.norm(pos[loc[task.start]] - pos[loc[task.target_view]]))
            lengths.append(info["shortest_path_length"])
            success.append(_oracle_succeeds(env))
        assert np.mean(dist) >= 1.75 and np.mean(lengths) >= 10 and np.mean(np.array(lengths) >= 5) >= 0.81
        assert all(success)


@pytest.mark.slow
def test_added_test_houses_get_tasks_as_hard_as_the_committed_ones():
    for targets in ("known", "novel"):
        env = gym.make("InfoNav/SynthHouse-v0", split="test", targets=targets, test_houses=3).unwrapped
        tasks = env.task_list
        assert tasks[:250] == load_default_tasks("test", targets) and len(tasks) == 250 + 125
        lengths, success = [], []
        for i in range(250, len(tasks)):
            info = env.reset(options={"task_index": i})[1]
            assert env.scene.name.startswith("SynthHouseT")
            lengths.append(info["shortest_path_length"])
            success.append(_oracle_succeeds(env))
        # the committed lists' recipe: 15% short tasks; the mean length is the houses' (9.8-10.4 where the
        # committed lists' is 10.3-10.4)
        assert np.mean(lengths) >= 9.5 and np.mean(np.array(lengths) >= 5) >= 0.81 and all(success)
