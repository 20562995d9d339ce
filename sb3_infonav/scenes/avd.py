"""Reader of the Active Vision Dataset (Ammirato et al., ICRA 2017) into scene graphs.

A scan folder holds ``annotations.json`` (per image: the six moves and the bounding boxes),
``image_structs.mat`` (camera positions), ``jpg_rgb/`` and optionally ``high_res_depth/``.
Each location has 12 images 30 degrees apart, so the four views of a state are 0, 3, 6 and 9
``rotate_cw`` steps away (``view_stride=3``). Locations are the rotation cycles of the graph.

The authors' AVD task lists (``{"scene", "start_image", "goal_image"}``) give a goal *image*, and the
authors evaluate reaching its place: a stop within 1.0 m of the goal image's location and within
60 degrees of its heading (:func:`avd_task`, ``IMAGE_GOAL``). Object goals (the goal image's most
prominent instance) remain for training on goal classes (:func:`convert_avd_tasks` with ``goal="object"``).

Every damaged input is a :class:`AVDFormatError` (a ``ValueError``) naming the file and the entry.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_infonav.scenes.scene_graph import IMAGE_GOAL, SceneGraph, SceneObject, save_scenes

#: annotations.json key of each transition, in the paper's action order (0..5)
AVD_MOVES = ("forward", "backward", "left", "right", "rotate_ccw", "rotate_cw")
#: the four views are 0, 90, 180 and 270 degrees clockwise: 3 rotate_cw steps of 30 degrees apart
AVD_VIEW_STRIDE = 3
AVD_SUCCESS_DISTANCE = 1.0
#: an image goal is reached facing within this many degrees of the goal image's heading (the authors' evaluation)
AVD_GOAL_HEADING_TOLERANCE = 60.0
#: depth PNGs are 16-bit millimetres; stored as uint8 in steps of this many millimetres (255 -> 10.2 m)
AVD_DEPTH_STEP_MM = 40.0


class AVDFormatError(ValueError):
    """An AVD file is missing, damaged or inconsistent; the message names the file and the entry."""


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise AVDFormatError(f"{path}: not valid JSON ({e}); the file may be truncated, copy it again") from None


def read_instance_names(path: str | os.PathLike[str]) -> dict[int, str]:
    """``instance_id_map.txt``: ``name id`` per line -> {id: name}."""
    out = {}
    for i, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            raise AVDFormatError(f"{path}:{i}: expected 'name id', got {line!r}")
        out[int(parts[1])] = parts[0]
    return out


def read_positions(mat_path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Camera position (x, z) in metres and viewing direction (x, z) of every image in ``image_structs.mat``."""
    from scipy.io import loadmat

    try:
        mat = loadmat(str(mat_path))
    except Exception as e:  # scipy raises ValueError, TypeError or OSError on a truncated file
        raise AVDFormatError(f"{mat_path}: not a readable MATLAB file ({type(e).__name__}: {e}); truncated?") from None
    if "image_structs" not in mat or "scale" not in mat:
        raise AVDFormatError(f"{mat_path}: expected keys image_structs and scale, got {sorted(k for k in mat if k[0] != '_')}")
    scale = float(np.asarray(mat["scale"]).ravel()[0])
    pos, direction = {}, {}
    structs = mat["image_structs"]
    for field in ("image_name", "world_pos", "direction"):
        if structs.dtype.names is None or field not in structs.dtype.names:
            raise AVDFormatError(f"{mat_path}: image_structs has no field {field!r} ({structs.dtype.names})")
    for i, s in enumerate(structs.ravel()):
        name = str(np.asarray(s["image_name"]).ravel()[0])
        wp = np.asarray(s["world_pos"], dtype=np.float64).ravel()
        d = np.asarray(s["direction"], dtype=np.float64).ravel()
        if wp.size != 3 or d.size != 3:
            raise AVDFormatError(f"{mat_path}: image_structs[{i}] ({name}): world_pos and direction must be 3x1")
        # the floor plane is x-z; world_pos is in reconstruction units, scale converts to millimetres
        pos[name] = wp[[0, 2]] * scale / 1000.0
        direction[name] = d[[0, 2]]
    return pos, direction


def _load_image(path: Path, resolution: int, entry: str, depth: bool = False) -> np.ndarray:
    import cv2

    if not path.is_file():
        what = f"the depth image of annotations.json entry {entry}" if depth else f"annotations.json names {entry}"
        raise AVDFormatError(f"{path} is missing: {what}; download the scan's images again")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR)
    if img is None:
        raise AVDFormatError(f"{path}: not a readable image (truncated or not a {'PNG' if depth else 'JPEG'})")
    if depth and (img.ndim != 2 or img.dtype != np.uint16):
        raise AVDFormatError(f"{path}: expected a 16-bit single-channel depth PNG (millimetres), got {img.dtype} {img.shape}")
    # the whole field of view is kept: a 16:9 frame is squeezed to a square, as the authors resize;
    # depth is resized by nearest neighbour so that "no reading" (0) never blends into a depth
    img = cv2.resize(img, (resolution, resolution), interpolation=cv2.INTER_NEAREST if depth else cv2.INTER_AREA)
    if depth:
        # millimetres -> uint8 in 4 cm steps up to 10.2 m; 0 stays "no reading"
        return np.clip(np.rint(img.astype(np.float32) / AVD_DEPTH_STEP_MM), 0, 255).astype(np.uint8)[..., None]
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
    :param depth: also read ``high_res_depth/`` (16-bit millimetre PNGs) as the ``depth`` modality
        (default: when the folder exists); the target of a depth env is a depth view too
    :param max_difficulty: boxes of difficulty above this (1 largest .. 5 smallest) do not count as visible
    :param split: split recorded in the scene's meta
    """
    scan = Path(scan_dir)
    ann_path = scan / "annotations.json"
    if not ann_path.is_file():
        raise FileNotFoundError(f"{scan} is not an AVD scan folder: no annotations.json")
    ann = _read_json(ann_path)
    if not isinstance(ann, dict) or not ann:
        raise AVDFormatError(f"{ann_path}: expected a non-empty object {{image_name: {{moves, bounding_boxes}}}}")
    names = sorted(ann)
    index = {n: i for i, n in enumerate(names)}
    transitions = np.full((len(names), 6), -1, dtype=np.int32)
    for i, n in enumerate(names):
        entry = ann[n]
        if not isinstance(entry, dict):
            raise AVDFormatError(f"{ann_path}: entry {n!r} must be an object with the six moves, got {type(entry).__name__}")
        for a, key in enumerate(AVD_MOVES):
            target = entry.get(key, "")
            if target:
                if target not in index:
                    raise AVDFormatError(f"{ann_path}: entry {n!r}: {key} names {target!r}, which is not an annotated image")
                transitions[i, a] = index[target]
        for b in entry.get("bounding_boxes", []):
            if not isinstance(b, list) or len(b) != 6:
                raise AVDFormatError(
                    f"{ann_path}: entry {n!r}: a bounding box is [xmin, ymin, xmax, ymax, instance_id, difficulty], got {b!r}"
                )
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
                raise AVDFormatError(f"{ann_path}: entry {names[i]!r}: the rotate_cw chain is broken (an empty rotate_cw)")
        n_loc += 1
    mat = scan / "image_structs.mat"
    if not mat.is_file():
        raise FileNotFoundError(f"{scan}: image_structs.mat is missing")
    pos, direction = read_positions(mat)
    missing = [n for n in names if n not in pos]
    if missing:
        raise AVDFormatError(f"{mat}: {len(missing)} annotated images have no entry, e.g. {missing[:3]}")
    positions = np.zeros((n_loc, 2), dtype=np.float64)
    np.add.at(positions, location, np.stack([pos[n] for n in names]))
    positions /= np.bincount(location, minlength=n_loc)[:, None]
    d = np.stack([direction[n] for n in names])
    heading = (np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0).astype(np.float32)

    rgb_dir, depth_dir = scan / "jpg_rgb", scan / "high_res_depth"
    if not rgb_dir.is_dir():
        raise FileNotFoundError(f"{scan}: jpg_rgb/ is missing (download the AVD images of this scan)")
    use_depth = depth_dir.is_dir() if depth is None else depth
    if use_depth and not depth_dir.is_dir():
        raise FileNotFoundError(f"{scan}: high_res_depth/ is missing (download the AVD depth images or convert without)")
    from tqdm.auto import tqdm

    rgb = np.empty((len(names), resolution, resolution, 3), dtype=np.uint8)
    dep = np.empty((len(names), resolution, resolution, 1), dtype=np.uint8) if use_depth else None
    for i, n in enumerate(tqdm(names, desc=scan.name, disable=not progress, unit="img")):
        rgb[i] = _load_image(rgb_dir / n, resolution, n)
        if dep is not None:
            dep[i] = _load_image(depth_dir / (n[:-6] + "03.png"), resolution, n, depth=True)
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
            "goal_heading_tolerance": AVD_GOAL_HEADING_TOLERANCE,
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
    depth: bool | None = None,
    progress: bool = True,
) -> list[Path]:
    """Convert AVD scan folders into scene caches under ``out_dir`` (one directory per scan).

    A bad input leaves ``out_dir`` as it was; a conversion killed midway leaves each scene old or new
    (:func:`~sb3_infonav.scenes.scene_graph.save_scenes`).

    :param avd_root: the folder holding ``Home_*`` scans and ``instance_id_map.txt``
    :param scans: scan names (default: every folder with an ``annotations.json``)
    :param depth: read ``high_res_depth/`` (default: where the folder exists)
    """
    from sb3_infonav._data import env_definition, split_of

    root = Path(avd_root)
    if not root.is_dir():
        raise FileNotFoundError(f"AVD root {root} does not exist")
    id_map = root / "instance_id_map.txt"
    if not id_map.is_file():
        raise FileNotFoundError(f"{root}: instance_id_map.txt is missing (is this the AVD root folder?)")
    names = read_instance_names(id_map)
    chosen = list(scans) if scans else sorted(p.name for p in root.iterdir() if (p / "annotations.json").is_file())
    if not chosen:
        raise FileNotFoundError(f"{root} holds no AVD scan (no */annotations.json)")
    for scan in chosen:
        if not (root / scan).is_dir():
            raise FileNotFoundError(f"{root}: no scan folder {scan}")
    definition = env_definition("avd")

    def build(scan: str):
        split = split_of(definition, scan)
        return lambda: read_avd_scan(
            root / scan, names, resolution, depth=depth, max_difficulty=max_difficulty, split=split, progress=progress
        )

    return save_scenes(out_dir, ((scan, build(scan), f"AVD {root / scan}") for scan in chosen))


def _image_index(scene: SceneGraph) -> dict[str, int]:
    index = scene.__dict__.get("_image_index")
    if index is None:
        names = scene.meta.get("image_names")
        if names is None:
            raise ValueError(f"scene {scene.name!r} is not an AVD scan (its meta has no image_names)")
        index = scene.__dict__["_image_index"] = {n: i for i, n in enumerate(names)}
    return index


def avd_task(entry: dict[str, Any], scene: SceneGraph) -> dict[str, Any]:
    """One task of the authors' AVD lists as an image-goal task (NavTask fields).

    The goal is the goal image's place (``IMAGE_GOAL``): success, as in the authors' evaluation, is a
    stop within the scene's success distance (1.0 m) of the goal image's location and within
    ``AVD_GOAL_HEADING_TOLERANCE`` degrees of its heading; the goal image is the target view.

    :param entry: ``{"scene", "start_image", "goal_image"}``
    :param scene: the converted scan the entry names
    """
    index = _image_index(scene)
    states = {}
    for key in ("start_image", "goal_image"):
        if key not in entry:
            raise ValueError(f"task {dict(entry)} has no {key!r} (expected scene, start_image, goal_image)")
        if entry[key] not in index:
            raise ValueError(f"task {dict(entry)}: {key} {entry[key]!r} is not an image of {scene.name}")
        states[key] = index[entry[key]]
    return {
        "scene": scene.name,
        "start": states["start_image"],
        "goal_object": IMAGE_GOAL,
        "goal_class": "",
        "target_view": states["goal_image"],
    }


def convert_avd_tasks(
    tasks: Iterable[dict[str, Any]], scenes: dict[str, SceneGraph], goal: str = "image"
) -> tuple[list[dict[str, Any]], int]:
    """The authors' AVD tasks (start image, goal image) as NavTask dicts.

    :param goal: ``"image"`` (the authors' evaluation, Table II): reach the goal image's place; no task is
        dropped. ``"object"``: the goal is the most prominent instance of the goal image, for training and
        evaluating on goal classes; tasks whose goal image shows no instance, or whose goal set cannot be
        reached from the start, are dropped.
    :return: the converted tasks and the number dropped
    """
    from sb3_infonav.scenes.oracle import SceneOracle

    if goal not in ("image", "object"):
        raise ValueError(f"goal must be 'image' or 'object', got {goal!r}")
    oracles = {name: SceneOracle(s) for name, s in scenes.items()}
    out, dropped = [], 0
    for t in tasks:
        scene = scenes.get(t["scene"])
        if scene is None:
            raise ValueError(f"task names scene {t['scene']!r}, which is not converted ({sorted(scenes)})")
        task = avd_task(t, scene)
        if goal == "image":
            out.append(task)
            continue
        start, target = task["start"], task["target_view"]
        obj = int(scene.meta["prominent_object"][target])
        if obj == 0 or oracles[scene.name].field(obj, target).action_distance[start] < 0:
            dropped += 1
            continue
        out.append(task | {"goal_object": obj, "goal_class": scene.object(obj).name})
    return out, dropped
