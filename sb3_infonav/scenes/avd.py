"""Reader of the Active Vision Dataset (Ammirato et al., ICRA 2017) into scene graphs.

A scan folder holds ``annotations.json`` (per image: the six moves and the bounding boxes),
``image_structs.mat`` (camera positions), ``jpg_rgb/`` and optionally ``high_res_depth/``.
Each location has 12 images 30 degrees apart, so the four views of a state are 0, 3, 6 and 9
``rotate_cw`` steps away (``view_stride=3``). Locations are the rotation cycles of the graph.

The authors' AVD task lists (``{"scene", "start_image", "goal_image"}``) give a goal *image*; a task
here needs a goal object, so :func:`convert_avd_tasks` takes the most prominent instance of the
goal image (lowest difficulty, then largest box) and the goal image as its target view.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_infonav.scenes.scene_graph import SceneGraph, SceneObject

#: annotations.json key of each transition, in the paper's action order (0..5)
AVD_MOVES = ("forward", "backward", "left", "right", "rotate_ccw", "rotate_cw")
#: the four views are 0, 90, 180 and 270 degrees clockwise: 3 rotate_cw steps of 30 degrees apart
AVD_VIEW_STRIDE = 3
AVD_SUCCESS_DISTANCE = 1.0


def read_instance_names(path: str | os.PathLike[str]) -> dict[int, str]:
    """``instance_id_map.txt``: ``name id`` per line -> {id: name}."""
    out = {}
    for i, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            raise ValueError(f"{path}:{i}: expected 'name id', got {line!r}")
        out[int(parts[1])] = parts[0]
    return out


def read_positions(mat_path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Camera position (x, z) in metres and viewing direction (x, z) of every image in ``image_structs.mat``."""
    from scipy.io import loadmat

    mat = loadmat(str(mat_path))
    if "image_structs" not in mat or "scale" not in mat:
        raise ValueError(f"{mat_path}: expected keys image_structs and scale, got {sorted(k for k in mat if k[0] != '_')}")
    scale = float(np.asarray(mat["scale"]).ravel()[0])
    pos, direction = {}, {}
    for s in mat["image_structs"].ravel():
        name = str(np.asarray(s["image_name"]).ravel()[0])
        wp = np.asarray(s["world_pos"], dtype=np.float64).ravel()
        d = np.asarray(s["direction"], dtype=np.float64).ravel()
        # the floor plane is x-z; world_pos is in reconstruction units, scale converts to millimetres
        pos[name] = wp[[0, 2]] * scale / 1000.0
        direction[name] = d[[0, 2]]
    return pos, direction


def _load_image(path: Path, resolution: int, depth: bool = False) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR)
    if img is None:
        raise FileNotFoundError(f"cannot read image {path}")
    # the whole field of view is kept: a 16:9 frame is squeezed to a square, as the authors resize
    img = cv2.resize(img, (resolution, resolution), interpolation=cv2.INTER_AREA)
    if depth:
        # millimetres -> uint8 in 4 cm steps up to 10.2 m; 0 stays "no reading"
        return np.clip(img.astype(np.float32) / 40.0, 0, 255).astype(np.uint8)[..., None]
    return img[..., ::-1]  # BGR -> RGB


def read_avd_scan(
    scan_dir: str | os.PathLike[str],
    instance_names: dict[int, str],
    resolution: int = 64,
    depth: bool | None = None,
    max_difficulty: int = 5,
    split: str | None = None,
    progress: bool = True,
) -> SceneGraph:
    """Build the scene graph of one AVD scan folder.

    :param scan_dir: e.g. ``ActiveVisionDataset/Home_011_1``
    :param instance_names: instance id -> name (``instance_id_map.txt``)
    :param resolution: image side of the stored views
    :param depth: also read ``high_res_depth/`` (default: when the folder exists)
    :param max_difficulty: boxes of difficulty above this (1 largest .. 5 smallest) do not count as visible
    :param split: split recorded in the scene's meta
    """
    scan = Path(scan_dir)
    ann_path = scan / "annotations.json"
    if not ann_path.is_file():
        raise FileNotFoundError(f"{scan} is not an AVD scan folder: no annotations.json")
    ann: dict[str, Any] = json.loads(ann_path.read_text())
    names = sorted(ann)
    index = {n: i for i, n in enumerate(names)}
    transitions = np.full((len(names), 6), -1, dtype=np.int32)
    for i, n in enumerate(names):
        for a, key in enumerate(AVD_MOVES):
            target = ann[n].get(key, "")
            if target:
                if target not in index:
                    raise ValueError(f"{ann_path}: {n} -> {key} names {target!r}, which has no annotation")
                transitions[i, a] = index[target]
    # a location is a rotation cycle
    location = np.full(len(names), -1, dtype=np.int32)
    n_loc = 0
    for i in range(len(names)):
        if location[i] >= 0:
            continue
        j = i
        while location[j] < 0:
            location[j] = n_loc
            j = transitions[j, 5]
            if j < 0:
                raise ValueError(f"{ann_path}: the rotate_cw chain from {names[i]} is broken")
        n_loc += 1
    mat = scan / "image_structs.mat"
    if not mat.is_file():
        raise FileNotFoundError(f"{scan}: image_structs.mat is missing")
    pos, direction = read_positions(mat)
    missing = [n for n in names if n not in pos]
    if missing:
        raise ValueError(f"{mat}: {len(missing)} annotated images have no entry, e.g. {missing[:3]}")
    positions = np.zeros((n_loc, 2), dtype=np.float64)
    np.add.at(positions, location, np.stack([pos[n] for n in names]))
    positions /= np.bincount(location, minlength=n_loc)[:, None]
    d = np.stack([direction[n] for n in names])
    heading = (np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0).astype(np.float32)

    rgb_dir, depth_dir = scan / "jpg_rgb", scan / "high_res_depth"
    if not rgb_dir.is_dir():
        raise FileNotFoundError(f"{scan}: jpg_rgb/ is missing (download the AVD images of this scan)")
    use_depth = depth_dir.is_dir() if depth is None else depth
    from tqdm.auto import tqdm

    rgb = np.empty((len(names), resolution, resolution, 3), dtype=np.uint8)
    dep = np.empty((len(names), resolution, resolution, 1), dtype=np.uint8) if use_depth else None
    for i, n in enumerate(tqdm(names, desc=scan.name, disable=not progress, unit="img")):
        rgb[i] = _load_image(rgb_dir / n, resolution)
        if dep is not None:
            dep[i] = _load_image(depth_dir / (n[:-6] + "03.png"), resolution, depth=True)
    visible, prominent = [], []
    for n in names:
        boxes = [b for b in ann[n].get("bounding_boxes", []) if int(b[5]) <= max_difficulty and int(b[4]) > 0]
        visible.append(sorted({int(b[4]) for b in boxes}))
        # the instance a goal image is "of": lowest difficulty, then largest box
        best = min(boxes, key=lambda b: (int(b[5]), -(b[2] - b[0]) * (b[3] - b[1])), default=None)
        prominent.append(0 if best is None else int(best[4]))
    present = sorted({i for v in visible for i in v})
    objects = [SceneObject(i, instance_names.get(i, f"instance_{i}")) for i in present]
    images = {"rgb": rgb} | ({"depth": dep} if dep is not None else {})
    return SceneGraph.from_arrays(
        scan.name,
        transitions,
        location,
        heading,
        positions,
        images,
        visible,
        objects,
        view_stride=AVD_VIEW_STRIDE,
        meta={
            "dataset": "avd",
            "category": "home",
            "split": split,
            "success_distance": AVD_SUCCESS_DISTANCE,
            "image_names": names,
            "prominent_object": prominent,
            "max_difficulty": max_difficulty,
        },
    )


def convert_avd(
    avd_root: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    scans: Sequence[str] | None = None,
    resolution: int = 64,
    max_difficulty: int = 5,
    progress: bool = True,
) -> list[Path]:
    """Convert AVD scan folders into scene caches under ``out_dir`` (one directory per scan).

    :param avd_root: the folder holding ``Home_*`` scans and ``instance_id_map.txt``
    :param scans: scan names (default: every folder with an ``annotations.json``)
    """
    from sb3_infonav._data import env_definition
    from sb3_infonav.envs.registration import split_of

    root = Path(avd_root)
    id_map = root / "instance_id_map.txt"
    if not id_map.is_file():
        raise FileNotFoundError(f"{root}: instance_id_map.txt is missing (is this the AVD root folder?)")
    names = read_instance_names(id_map)
    chosen = list(scans) if scans else sorted(p.name for p in root.iterdir() if (p / "annotations.json").is_file())
    if not chosen:
        raise FileNotFoundError(f"{root} holds no AVD scan (no */annotations.json)")
    definition = env_definition("avd")
    written = []
    for scan in chosen:
        graph = read_avd_scan(
            root / scan, names, resolution, max_difficulty=max_difficulty, split=split_of(definition, scan), progress=progress
        )
        written.append(graph.save(Path(out_dir) / scan, source=f"AVD {root / scan}"))
    return written


def convert_avd_tasks(tasks: Iterable[dict[str, Any]], scenes: dict[str, SceneGraph]) -> tuple[list[dict[str, Any]], int]:
    """The authors' AVD tasks (start image, goal image) as NavTask dicts.

    The goal object is the most prominent instance of the goal image; tasks whose goal image shows
    no instance, or whose goal set cannot be reached from the start, are dropped.

    :return: the converted tasks and the number dropped
    """
    from sb3_infonav.envs.oracle import SceneOracle

    oracles = {name: SceneOracle(s) for name, s in scenes.items()}
    indices = {name: {n: i for i, n in enumerate(s.meta["image_names"])} for name, s in scenes.items()}
    out, dropped = [], 0
    for t in tasks:
        scene = scenes.get(t["scene"])
        if scene is None:
            raise ValueError(f"task names scene {t['scene']!r}, which is not converted ({sorted(scenes)})")
        index = indices[scene.name]
        for key in ("start_image", "goal_image"):
            if t[key] not in index:
                raise ValueError(f"task {t}: {key} {t[key]!r} is not an image of {scene.name}")
        start, goal = index[t["start_image"]], index[t["goal_image"]]
        obj = int(scene.meta["prominent_object"][goal])
        if obj == 0 or oracles[scene.name].field(obj, goal).action_distance[start] < 0:
            dropped += 1
            continue
        out.append(
            {
                "scene": scene.name,
                "start": start,
                "goal_object": obj,
                "goal_class": scene.object(obj).name,
                "target_view": goal,
            }
        )
    return out, dropped
