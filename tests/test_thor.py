"""The AI2-THOR readers on small files written in each exact format: SAVN offline data and Zhu et al. 2017 ``.h5``."""

import json
from pathlib import Path

import numpy as np
import pytest

h5py = pytest.importorskip("h5py", reason="the thor extra (h5py) is not installed")

from sb3_infonav._data import env_definition, split_of  # noqa: E402
from sb3_infonav.envs import GraphNavEnv  # noqa: E402
from sb3_infonav.scenes import SceneGraph  # noqa: E402
from sb3_infonav.scenes.scene_graph import BACK, FORWARD, LEFT, RIGHT, ROTATE_CCW, ROTATE_CW  # noqa: E402
from sb3_infonav.scenes.thor import read_savn_scene, read_zhu_scene, scene_category  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
STEP = 0.25
X0, Z0 = -0.5, 1.0
# a 3 x 2 room (columns along +x, rows along +z); cell (2, 1) is a wall
CELLS = [(c, r) for r in range(2) for c in range(3) if (c, r) != (2, 1)]
# the simulator refuses MoveAhead from cell (0, 0) facing +x (a chair leg): the grid alone would allow it
REFUSED_AHEAD = ((0, 0), 90)
MICROWAVE = "Microwave|0.10|0.90|1.40"
FRIDGE = "Fridge|-1.00|0.00|1.20"
# direction (dcol, drow) of a rotation: 0 faces +z, 90 faces +x
DIRS = {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}


def pos(cell):
    return X0 + STEP * cell[0], Z0 + STEP * cell[1]


def key(cell, rot, horizon=0):
    x, z = pos(cell)
    return f"{x:0.2f}|{z:0.2f}|{rot:d}|{horizon:d}"


def colour(cell, rot):
    return (40 * cell[0] + 10, 60 * cell[1] + 10, rot // 90 * 50 + 10)


def visible_from(cell, rot):
    """The objects the stand-in dump records as visible: the microwave from (1, 1) facing +x and (1, 0) facing +z."""
    out = []
    if (cell, rot) in (((1, 1), 90), ((1, 0), 0)):
        out.append(MICROWAVE)
    if rot == 270 and cell[0] == 0:
        out.append(FRIDGE)
    return out


def expected_move(cell, rot, action):
    """The state a move reaches by the format's rules: forward by the dump's MoveAhead edges, the rest by the grid."""
    turn = {FORWARD: 0, BACK: 180, LEFT: 270, RIGHT: 90}[action]
    dc, dr = DIRS[(rot + turn) % 360]
    target = (cell[0] + dc, cell[1] + dr)
    if target not in CELLS or (action == FORWARD and (cell, rot) == REFUSED_AHEAD):
        return None
    return target, rot


def write_savn(folder: Path, visibility: str = "map") -> Path:
    folder.mkdir(parents=True)
    nodes, links = [], []
    for cell in CELLS:
        for rot in range(0, 360, 45):
            for horizon in (0, 30):
                nodes.append({"id": key(cell, rot, horizon)})
                links.append({"source": key(cell, rot, horizon), "target": key(cell, (rot + 45) % 360, horizon)})
                links.append({"source": key(cell, rot, horizon), "target": key(cell, (rot - 45) % 360, horizon)})
                links.append({"source": key(cell, rot, horizon), "target": key(cell, rot, 30 - horizon)})
                if rot % 90 == 0:
                    move = expected_move(cell, rot, FORWARD)
                    if move is not None:
                        links.append({"source": key(cell, rot, horizon), "target": key(move[0], rot, horizon)})
    graph = {"directed": True, "multigraph": False, "graph": {}, "nodes": nodes, "links": links}
    (folder / "graph.json").write_text(json.dumps(graph))
    (folder / "grid.json").write_text(json.dumps([{"x": pos(c)[0], "y": 0.9, "z": pos(c)[1]} for c in CELLS]))
    with h5py.File(folder / "images.hdf5", "w") as f:
        for node in nodes:
            x, z, rot, horizon = node["id"].split("|")
            cell = next(c for c in CELLS if key(c, int(rot), int(horizon)) == node["id"])
            f.create_dataset(node["id"], data=np.full((6, 6, 3), colour(cell, int(rot)), np.uint8))
    states = [(c, r) for c in CELLS for r in range(0, 360, 45)]
    if visibility == "map":
        vis: dict[str, list[str]] = {}
        for cell, rot in states:
            for oid in visible_from(cell, rot):
                vis.setdefault(oid, []).append(key(cell, rot))
        (folder / "visible_object_map.json").write_text(json.dumps(vis))
    else:
        meta = {}
        for cell, rot in states:
            for horizon in (0, 30):
                seen = visible_from(cell, rot) if horizon == 0 else []
                objects = [{"objectId": o, "objectType": o.split("|")[0], "visible": True, "distance": 1.0} for o in seen]
                # visible by the flag but 2 m away: the paper's 1.5 m leaves it out
                objects.append(
                    {"objectId": "Toaster|3.00|0.90|3.00", "objectType": "Toaster", "visible": True, "distance": 2.0}
                )
                meta[key(cell, rot, horizon)] = {"objects": objects}
        (folder / "metadata.json").write_text(json.dumps(meta))
    return folder


def state_of(scene, cell, rot):
    x, z = pos(cell)
    loc = int(np.flatnonzero(np.all(np.abs(scene.positions - [x, z]) < 1e-4, axis=1))[0])
    return int(np.flatnonzero((scene.location == loc) & (scene.heading == rot))[0])


@pytest.fixture(scope="module")
def savn_dir(tmp_path_factory):
    return write_savn(tmp_path_factory.mktemp("savn") / "FloorPlan27")


@pytest.fixture(scope="module")
def savn(savn_dir):
    return read_savn_scene(savn_dir, resolution=4)


def test_savn_states_and_rotations(savn):
    assert savn.num_states == 4 * len(CELLS) == 20 and savn.num_locations == 5
    for cell in CELLS:
        for rot in DIRS:
            s = state_of(savn, cell, rot)
            assert savn.transitions[s, ROTATE_CW] == state_of(savn, cell, (rot + 90) % 360)
            assert savn.transitions[s, ROTATE_CCW] == state_of(savn, cell, (rot - 90) % 360)
    assert (savn.location[savn.views] == savn.location[:, None]).all()
    np.testing.assert_allclose((savn.heading[savn.views[:, 1]] - savn.heading) % 360, 90)


def test_savn_every_edge(savn):
    checked = 0
    for cell in CELLS:
        for rot in DIRS:
            s = state_of(savn, cell, rot)
            for action in (FORWARD, BACK, LEFT, RIGHT):
                move = expected_move(cell, rot, action)
                want = -1 if move is None else state_of(savn, *move)
                assert savn.transitions[s, action] == want, (cell, rot, action)
                checked += 1
    assert checked == 80
    # the refused MoveAhead: the grid has the cell ahead, the dump has no edge
    assert savn.transitions[state_of(savn, *REFUSED_AHEAD), FORWARD] == -1
    assert savn.transitions[state_of(savn, (0, 0), 90), RIGHT] == -1  # right of +x is -z: outside the room


def test_savn_images_and_visible_objects(savn):
    for cell in CELLS:
        for rot in DIRS:
            s = state_of(savn, cell, rot)
            np.testing.assert_array_equal(savn.images["rgb"][s, 2, 2], colour(cell, rot))
            names = sorted(savn.object(int(o)).name for o in savn.visible_objects(s))
            assert names == sorted(o.split("|")[0] for o in visible_from(cell, rot))
    microwave = next(o for o in savn.objects if o.name == "Microwave")
    assert microwave.position == (0.10, 1.40)
    assert savn.category == "kitchen" and savn.success_distance == 0.5 and savn.grid_step == 0.25


def test_savn_metadata_visibility_keeps_within_1_5_m(tmp_path, savn):
    scene = read_savn_scene(write_savn(tmp_path / "FloorPlan27", visibility="metadata"), resolution=4)
    assert "Toaster" not in scene.object_classes()
    for s in range(scene.num_states):
        assert [scene.object(int(o)).name for o in scene.visible_objects(s)] == [
            savn.object(int(o)).name for o in savn.visible_objects(s)
        ]


def authors_entry(start, start_rot, end, end_rot, goal="Microwave", world="FloorPlan27"):
    (sx, sz), (ex, ez) = pos(start), pos(end)
    return {
        "world": world,
        "st_position": {"x": sx, "y": 0.9009992, "z": sz},
        "ed_position": {"x": ex, "y": 0.9009992, "z": ez},
        "st_rotation": float(start_rot),
        "ed_rotation": {"x": 0.0, "y": float(end_rot), "z": 0.0},
        "goalname": goal,
    }


def test_an_authors_task_replays_in_its_shortest_length(savn):
    # from (0, 0) facing -x to the microwave seen from (1, 1) facing +x. The goal set: the microwave in view
    # within 0.5 m of (1, 1): (1, 1) facing +x and (1, 0) facing +z.
    entry = authors_entry((0, 0), 270, (1, 1), 90)
    env = GraphNavEnv([savn], tasks=[entry], goal_classes=None, targets="all")
    _, info = env.reset()
    assert info["task"]["start"] == state_of(savn, (0, 0), 270)
    assert info["task"]["target_view"] == state_of(savn, (1, 1), 90)
    assert savn.object(info["task"]["goal_object"]).name == "Microwave"
    # by hand: no single action reaches the goal set; back to (1, 0) then rotate_cw to face +z, or rotate_cw
    # then right, reach (1, 0) facing +z in two: 3 actions with the stop. Ties go to the lowest action id (back).
    assert info["shortest_path_length"] == 3
    actions = []
    for _ in range(10):
        a = env.oracle_action()
        actions.append(a)
        _, _, term, trunc, step = env.step(a)
        if term or trunc:
            break
    assert step["is_success"] and step["path_length"] == 3 and actions == [BACK, ROTATE_CW, 6]


def test_an_authors_task_that_matches_no_state_is_named(savn):
    off_grid = authors_entry((0, 0), 270, (1, 1), 90)
    off_grid["st_position"]["x"] = 3.0
    with pytest.raises(ValueError, match=r"entry 0: .*st_position x=3.0 z=1.0 facing 270 matches no state of FloorPlan27"):
        GraphNavEnv([savn], tasks=[off_grid], goal_classes=None)
    with pytest.raises(ValueError, match="no Fridge is visible from its end pose"):
        GraphNavEnv([savn], tasks=[authors_entry((0, 0), 270, (1, 1), 90, goal="Fridge")], goal_classes=None)


@pytest.mark.skipif(
    not (DATA / "tasks" / "thor_cross_scene_testpath1.json").is_file(),
    reason=f"the authors' task lists not found under {DATA}",
)
def test_the_published_thor_lists_are_read_and_checked(savn, tmp_path):
    # FloorPlan22's published poses are not states of this stand-in scene: the first entry is named
    published = json.loads((DATA / "tasks" / "thor_cross_scene_testpath1.json").read_text())
    stand_in = SceneGraph.from_arrays(
        "FloorPlan22", savn.transitions, savn.location, savn.heading, savn.positions, savn.images,
        [savn.visible_objects(s) for s in range(savn.num_states)], savn.objects, meta=savn.meta,
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"thor_cross_scene_testpath1.json: entry 0: .* matches no state of FloorPlan22"):
        GraphNavEnv([stand_in], tasks=DATA / "tasks" / "thor_cross_scene_testpath1.json", goal_classes=None)
    assert {t["world"] for t in published} <= {f"FloorPlan{n}" for n in range(21, 31)}


def test_splits_categories_and_goal_classes():
    defn = env_definition("thor")
    assert [split_of(defn, f"FloorPlan{n}") for n in (1, 20, 21, 25, 26, 30)] == ["train"] * 2 + ["val"] * 2 + ["test"] * 2
    assert [split_of(defn, f"FloorPlan{n}") for n in (201, 322, 430)] == ["train", "val", "test"]
    assert split_of(defn, "bedroom_04") is None  # Zhu's scene names are not FloorPlan numbers
    assert [scene_category(n) for n in ("FloorPlan7", "FloorPlan227", "FloorPlan301", "FloorPlan430", "living_room_08")] == [
        "kitchen",
        "living_room",
        "bedroom",
        "bathroom",
        "living_room",
    ]
    # the curriculum (kitchens first, one category a stage) names the categories the reader assigns
    import yaml

    from sb3_infonav._data import zoo_configs_dir

    zoo = yaml.safe_load((zoo_configs_dir() / "infonav_a2c.yml").read_text())["InfoNav/THOR-v0"]
    assert zoo["callback"][0]["sb3_infonav.callbacks.SceneCurriculum"]["categories"] == list(defn["categories"])
    # the paper's Appendix: known and novel classes per category; the cross-target lists use novel ones
    assert defn["goal_classes"]["kitchen"]["novel"] == ["StoveBurner", "Cabinet", "HousePlant"]
    novel = {c for g in defn["goal_classes"].values() for c in g["novel"]}
    for path in sorted((DATA / "tasks").glob("thor_cross_target_*.json")):
        assert {t["goalname"] for t in json.loads(path.read_text())} <= novel
    for path in sorted((DATA / "tasks").glob("thor_cross_scene_*.json")):
        assert {t["goalname"] for t in json.loads(path.read_text())} <= {
            c for g in defn["goal_classes"].values() for c in g["known"]
        }


# ---------------------------------------------------------------------------------------------- Zhu et al. 2017
ZHU_STEP = 0.5
ZHU_CELLS = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1)]  # (2, 0) is a wall


def zhu_pose(cell, rot):
    return (1.0 + ZHU_STEP * cell[0], -2.0 + ZHU_STEP * cell[1]), rot


def write_zhu(path: Path, with_visibility: bool = True) -> list[tuple[tuple[int, int], int]]:
    states = [(c, r) for c in ZHU_CELLS for r in (90, 0, 270, 180)]  # not sorted: ids are the dump's own
    ids = {s: i for i, s in enumerate(states)}
    graph = np.full((len(states), 4), -1, np.int64)
    for (cell, rot), i in ids.items():
        for col, turn in ((0, 0), (3, 180)):  # MoveForward, MoveBackward
            dc, dr = DIRS[(rot + turn) % 360]
            target = (cell[0] + dc, cell[1] + dr)
            if target in ZHU_CELLS:
                graph[i, col] = ids[(target, rot)]
        graph[i, 1] = ids[(cell, (rot + 90) % 360)]  # RotateRight
        graph[i, 2] = ids[(cell, (rot - 90) % 360)]  # RotateLeft
    with h5py.File(path, "w") as f:
        f.attrs["scene_name"] = "THOR_BEDROOM_04"
        f.create_dataset("observation", data=np.stack([np.full((6, 8, 3), colour(c, r), np.uint8) for c, r in states]))
        f.create_dataset("location", data=np.array([zhu_pose(c, r)[0] for c, r in states], np.float64))
        f.create_dataset("rotation", data=np.array([r for _, r in states], np.uint64))
        f.create_dataset("graph", data=graph)
        f.create_dataset("resnet_feature", data=np.zeros((len(states), 10, 2048), np.float32))
        f.create_dataset("shortest_path_distance", data=np.zeros((len(states), len(states)), np.int64))
        if with_visibility:
            vis = [json.dumps(["Bed|1.50|0.30|-1.00"] if r == 0 and c[1] == 1 else []) for c, r in states]
            f.create_dataset("object_visibility", data=[v.encode("ascii") for v in vis])
    return states


def test_zhu_states_edges_rotations_and_visibility(tmp_path):
    path = tmp_path / "bedroom_04.h5"
    write_zhu(path)
    scene = read_zhu_scene(path, resolution=4)
    assert scene.num_states == 20 and scene.name == "bedroom_04" and scene.category == "bedroom"
    assert scene.grid_step == ZHU_STEP and scene.split is None

    def s(cell, rot):
        (x, z), _ = zhu_pose(cell, rot)
        loc = int(np.flatnonzero(np.all(np.abs(scene.positions - [x, z]) < 1e-4, axis=1))[0])
        return int(np.flatnonzero((scene.location == loc) & (scene.heading == rot))[0])

    for cell in ZHU_CELLS:
        for rot in DIRS:
            i = s(cell, rot)
            assert scene.transitions[i, ROTATE_CW] == s(cell, (rot + 90) % 360)  # RotateRight
            assert scene.transitions[i, ROTATE_CCW] == s(cell, (rot - 90) % 360)
            for action, turn in ((FORWARD, 0), (BACK, 180), (LEFT, 270), (RIGHT, 90)):
                dc, dr = DIRS[(rot + turn) % 360]
                target = (cell[0] + dc, cell[1] + dr)
                assert scene.transitions[i, action] == (s(target, rot) if target in ZHU_CELLS else -1), (cell, rot, action)
            np.testing.assert_array_equal(scene.images["rgb"][i, 1, 1], colour(cell, rot))
            want = ["Bed"] if rot == 0 and cell[1] == 1 else []
            assert [scene.object(int(o)).name for o in scene.visible_objects(i)] == want


def test_zhu_without_visibility_serves_image_goals(tmp_path):
    path = tmp_path / "kitchen_02.h5"
    write_zhu(path, with_visibility=False)
    scene = read_zhu_scene(path, resolution=4)
    assert scene.objects == [] and scene.meta["visibility"].startswith("none")
    # Zhu's own target: an image; the goal is its place at its rotation
    env = GraphNavEnv([scene], tasks=[{"scene": "kitchen_02", "start": 0, "goal_object": 0, "target_view": 13}])
    _, info = env.reset()
    for _ in range(20):
        _, _, term, trunc, step = env.step(env.oracle_action())
        if term or trunc:
            break
    assert step["is_success"] and step["path_length"] == info["shortest_path_length"]


# ---------------------------------------------------------------------------------------------- convert thor
def test_convert_thor_both_formats(savn_dir, tmp_path):
    root = tmp_path / "dumps"
    root.mkdir()
    (root / "FloorPlan27").symlink_to(savn_dir)
    write_zhu(root / "bedroom_04.h5")
    from sb3_infonav.cli import main

    out = tmp_path / "out"
    tasks = tmp_path / "thor_cross_scene_mine.json"
    tasks.write_text(
        json.dumps([authors_entry((0, 0), 270, (1, 1), 90), authors_entry((1, 0), 0, (1, 1), 90, world="FloorPlan30")])
    )
    args = ["convert", "thor", str(root), "--out", str(out), "--resolution", "4", "--tasks", str(tasks)]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == ["FloorPlan27", "bedroom_04", "tasks"]
    kitchen = SceneGraph.load(out / "FloorPlan27")
    assert kitchen.split == "test" and kitchen.meta["format"] == "savn" and kitchen.num_states == 20
    assert SceneGraph.load(out / "bedroom_04").meta["format"] == "zhu2017"
    converted = json.loads((out / "tasks" / "thor_cross_scene_mine.json").read_text())
    assert converted["other_scenes"] == 1 and len(converted["tasks"]) == 1
    assert (
        converted["tasks"][0]["start"] == state_of(kitchen, (0, 0), 270) and converted["tasks"][0]["goal_class"] == "Microwave"
    )


def _no_images(folder):
    (folder / "images.hdf5").rename(folder / "resnet18_featuremap.hdf5")
    return r"images.hdf5 is missing \(resnet18_featuremap.hdf5 holds ResNet-18 features, not frames"


def _bad_node(folder):
    graph = json.loads((folder / "graph.json").read_text())
    graph["nodes"][3]["id"] = "0.25|1.00|90"
    (folder / "graph.json").write_text(json.dumps(graph))
    return r"graph.json: node '0.25\|1.00\|90' is not a state 'x\|z\|rotation\|horizon'"


def _truncated_images(folder):
    data = (folder / "images.hdf5").read_bytes()
    (folder / "images.hdf5").write_bytes(data[: len(data) // 2])
    return "images.hdf5: not a readable HDF5 file"


def _truncated_grid(folder):
    text = (folder / "grid.json").read_text()
    (folder / "grid.json").write_text(text[:-7])
    return "grid.json: not valid JSON"


def _missing_frame(folder):
    with h5py.File(folder / "images.hdf5", "a") as f:
        del f[key((1, 0), 180)]
    return rf"images.hdf5: no frame for state '{key((1, 0), 180)}'"


@pytest.mark.parametrize("damage", [_no_images, _bad_node, _truncated_images, _truncated_grid, _missing_frame])
def test_convert_thor_bad_input_is_one_line_and_leaves_out_untouched(tmp_path, damage):
    import re

    from sb3_infonav.cli import main

    folder = write_savn(tmp_path / "dumps" / "FloorPlan1")
    expected = damage(folder)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        main(["convert", "thor", str(tmp_path / "dumps"), "--out", str(out), "--resolution", "4"])
    msg = str(e.value)
    assert msg.startswith("sb3-infonav convert: error: ") and "\n" not in msg and re.search(expected, msg), msg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dumps"]
