"""Readers of AI2-THOR offline dumps into scene graphs: the SAVN offline data and Zhu et al. 2017 ``.h5`` files.

An AI2-THOR agent stands on a grid of reachable positions and faces 0, 90, 180 or 270 degrees
(rotation 0 faces +z, 90 faces +x; RotateRight adds 90). A state here is (x, z, rotation) at camera
horizon 0, the paper's setting; SAVN's 45-degree rotations and tilted horizons are left out. The
positions are stored as (x, z) in metres and the heading is AI2-THOR's rotation.

**SAVN offline data** (Wortsman et al. 2019), one folder per scene (``FloorPlan1/``, ...):

- ``graph.json``: a networkx node-link DiGraph; nodes are the states ``"x|z|rotation|horizon"``, edges the
  actions that succeed in the simulator (MoveAhead, RotateLeft/Right, LookUp/Down). ``forward`` is the
  state's MoveAhead edge.
- ``grid.json``: the reachable positions ``[{"x", "y", "z"}, ...]``. The dump has no edges for back, left
  and right; they move one grid step to a reachable position, keeping the rotation.
- ``images.hdf5``: one uint8 (H, W, 3) RGB frame per state key: the views. ``resnet18_featuremap.hdf5``
  holds ResNet-18 features of the same frames, which are not read: the paper's encoder f learns from
  pixels, so a scene needs the frames.
- ``visible_object_map.json`` (or ``visible_object_map_1.5.json``): ``{objectId: [state keys]}``, objectId
  ``"Type|x|y|z"``; or ``metadata.json``: ``{state key: event metadata}`` whose ``objects`` carry
  ``visible`` and ``distance``.

**Zhu et al. 2017** scene dumps (``bedroom_04.h5``, ...): ``observation`` (N, 300, 400, 3) uint8,
``location`` (N, 2) x and z, ``rotation`` (N,) degrees, ``graph`` (N, 4) the state reached by MoveForward,
RotateRight, RotateLeft and MoveBackward (-1: blocked), ``resnet_feature`` (N, 10, 2048) and
``shortest_path_distance`` (N, N). The features are not read and the distances are recomputed; left and
right move one step (the forward step) to the state of the same rotation. An ``object_visibility`` dataset
(per state a JSON list of objectIds, as later dumps add) gives the visible objects; without it a scene has
no objects and serves image goals only (Zhu's own targets are images).

Visibility follows the paper: AI2-THOR's ``visible`` flag, which is set for an object in the viewport,
within the visibility distance (1.5 m) and not occluded. The SAVN map and ``object_visibility`` record
that flag; from ``metadata.json`` an object counts when ``visible`` and ``distance <= 1.5``. Success is
within 0.5 m. Every damaged input is a :class:`THORFormatError` naming the file and the entry.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_infonav.scenes.scene_graph import (
    BACK,
    FORWARD,
    LEFT,
    NUM_TRANSITIONS,
    RIGHT,
    ROTATE_CCW,
    ROTATE_CW,
    SceneGraph,
    SceneObject,
    save_scenes,
)

THOR_SUCCESS_DISTANCE = 0.5
THOR_GRID_STEP = 0.25
#: AI2-THOR's default visibilityDistance, the paper's 1.5 m
THOR_VISIBILITY_DISTANCE = 1.5
ROTATIONS = (0, 90, 180, 270)
#: Zhu et al.'s ``graph`` columns
ZHU_ACTIONS = ("MoveForward", "RotateRight", "RotateLeft", "MoveBackward")
#: Zhu's scene names (``living_room_08``) and AI2-THOR FloorPlan hundreds -> the paper's categories
ZHU_CATEGORIES = ("kitchen", "living_room", "bedroom", "bathroom")


class THORFormatError(ValueError):
    """An AI2-THOR dump is missing, damaged or inconsistent; the message names the file and the entry."""


def _h5py():
    try:
        import h5py
    except ImportError:
        raise ImportError("reading AI2-THOR dumps needs h5py: pip install 'sb3-infonav[thor]'") from None
    return h5py


def _cm(v: float) -> int:
    """Positions as integer centimetres: dumps round to 2 decimals, so equal positions compare equal."""
    return int(round(float(v) * 100))


def scene_category(name: str) -> str:
    """The paper's room category of an AI2-THOR scene: FloorPlan1-30 kitchens, 201-230 living rooms, ..."""
    from sb3_infonav._data import env_definition

    m = re.match(r"FloorPlan(\d+)$", name)
    if m:
        offsets = env_definition("thor")["categories"]
        hundreds = int(m.group(1)) // 100 * 100
        return next((c for c, off in offsets.items() if off == hundreds), "unknown")
    return next((c for c in ZHU_CATEGORIES if name.startswith(c)), "unknown")


def grid_scene(
    name: str,
    poses: np.ndarray,
    images: dict[str, np.ndarray],
    visible: list[list[int]],
    objects: list[SceneObject],
    step: float,
    forward: np.ndarray | None,
    back: np.ndarray | None,
    reachable: set[tuple[int, int]] | None,
    meta: dict[str, Any],
    source: str,
) -> SceneGraph:
    """A scene graph over AI2-THOR grid states.

    :param poses: (S, 3) x, z (metres) and rotation (degrees, a multiple of 90) of each state
    :param step: grid step in metres; a move goes one step along (forward/back) or across (left/right) the rotation
    :param forward: (S,) the state reached by MoveAhead as the dump records it (-1: blocked); derived when None
    :param back: (S,) the same for MoveBack; derived when None
    :param reachable: positions (cm) a derived move may enter; any position of a state when None
    :param source: the file named in errors
    """
    cx = np.array([_cm(v) for v in poses[:, 0]])
    cz = np.array([_cm(v) for v in poses[:, 1]])
    rot = np.rint(poses[:, 2]).astype(int) % 360
    # states in the order 4 * location + rotation / 90, so that a location's headings are adjacent
    cells = sorted(set(zip(cx.tolist(), cz.tolist())))
    loc_of = {c: i for i, c in enumerate(cells)}
    index = {(x, z, r): i for i, (x, z, r) in enumerate(zip(cx.tolist(), cz.tolist(), rot.tolist()))}
    order = np.empty(4 * len(cells), dtype=np.int64)
    for (x, z), li in loc_of.items():
        for k, r in enumerate(ROTATIONS):
            i = index.get((x, z, r))
            if i is None:
                have = sorted(rr for rr in ROTATIONS if (x, z, rr) in index)
                raise THORFormatError(
                    f"{source}: position x={x / 100:.2f} z={z / 100:.2f} has rotations {have}, expected {list(ROTATIONS)}"
                )
            order[4 * li + k] = i
    new_of = np.empty(len(poses), dtype=np.int64)
    new_of[order] = np.arange(len(order))
    reachable = set(cells) if reachable is None else reachable
    s_cm = _cm(step)
    transitions = np.full((len(order), NUM_TRANSITIONS), -1, dtype=np.int32)
    for new, old in enumerate(order.tolist()):
        x, z, r = cx[old], cz[old], rot[old]
        li, k = divmod(new, 4)
        transitions[new, ROTATE_CW] = 4 * li + (k + 1) % 4
        transitions[new, ROTATE_CCW] = 4 * li + (k + 3) % 4
        for action, turn in ((FORWARD, 0), (BACK, 180), (LEFT, 270), (RIGHT, 90)):
            recorded = forward if action == FORWARD else back if action == BACK else None
            if recorded is not None:
                t = int(recorded[old])
                transitions[new, action] = -1 if t < 0 else new_of[t]
                continue
            a = np.radians(r + turn)
            target = (x + int(round(s_cm * np.sin(a))), z + int(round(s_cm * np.cos(a))))
            if target in reachable and target in loc_of:
                transitions[new, action] = 4 * loc_of[target] + k
    positions = np.array(cells, dtype=np.float64) / 100.0
    return SceneGraph.from_arrays(
        name,
        transitions,
        np.repeat(np.arange(len(cells)), 4),
        np.tile(np.array(ROTATIONS, dtype=np.float32), len(cells)),
        positions,
        {m: img[order] for m, img in images.items()},
        [visible[i] for i in order.tolist()],
        objects,
        view_stride=1,
        meta={
            "dataset": "thor",
            "category": scene_category(name),
            "grid_step": step,
            "success_distance": THOR_SUCCESS_DISTANCE,
            "visibility_distance": THOR_VISIBILITY_DISTANCE,
            **meta,
        },
    )


def _objects(object_ids: Sequence[str], source: str) -> tuple[list[SceneObject], dict[str, int]]:
    """AI2-THOR objectIds ``"Type|x|y|z"`` as scene objects, ids 1.. in sorted order."""
    objects, ids = [], {}
    for i, oid in enumerate(sorted(set(object_ids)), 1):
        parts = oid.split("|")
        if not parts[0]:
            raise THORFormatError(f"{source}: object id {oid!r} is not 'Type|x|y|z'")
        position = None
        if len(parts) >= 4:
            try:
                position = (float(parts[1]), float(parts[3]))
            except ValueError:
                position = None
        objects.append(SceneObject(i, parts[0], position))
        ids[oid] = i
    return objects, ids


def _resize(frame: np.ndarray, resolution: int, source: str, key: str) -> np.ndarray:
    import cv2

    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise THORFormatError(f"{source}: {key}: expected a uint8 (H, W, 3) frame, got {frame.dtype} {frame.shape}")
    # the whole field of view is kept (Zhu's 400x300 frames are squeezed to a square)
    return cv2.resize(frame, (resolution, resolution), interpolation=cv2.INTER_AREA)


# ---------------------------------------------------------------------------------------------- SAVN
def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise THORFormatError(f"{path}: not valid JSON ({e}); the file may be truncated") from None


def _parse_state(key: str, source: str) -> tuple[float, float, float, float]:
    parts = key.split("|")
    try:
        if len(parts) != 4:
            raise ValueError
        x, z, r, h = (float(p) for p in parts)
    except ValueError:
        raise THORFormatError(f"{source}: node {key!r} is not a state 'x|z|rotation|horizon'") from None
    return x, z, r, h


def read_savn_scene(scene_dir: str | os.PathLike[str], resolution: int = 64, grid_size: float = THOR_GRID_STEP) -> SceneGraph:
    """Build the scene graph of one SAVN offline-data scene folder (see the module docstring for the files).

    :param scene_dir: e.g. ``offline_data/FloorPlan1``
    :param resolution: image side of the stored views
    :param grid_size: the dump's grid step in metres (SAVN: 0.25)
    """
    h5py = _h5py()
    folder = Path(scene_dir)
    name = folder.name.removesuffix("_physics")
    graph_path = folder / "graph.json"
    graph = _read_json(graph_path)
    if not isinstance(graph, dict) or "nodes" not in graph:
        raise THORFormatError(f"{graph_path}: expected a networkx node-link graph with 'nodes' and 'links'")
    links = graph.get("links", graph.get("edges"))
    if links is None:
        raise THORFormatError(f"{graph_path}: expected a networkx node-link graph with 'nodes' and 'links'")
    keys, poses = [], []
    for node in graph["nodes"]:
        key = str(node.get("id")) if isinstance(node, dict) else str(node)
        x, z, r, h = _parse_state(key, str(graph_path))
        # the paper's states: 90-degree rotations at horizon 0
        if abs(h) < 1e-6 and round(r) % 90 == 0:
            keys.append(key)
            poses.append((x, z, round(r) % 360))
    if not keys:
        raise THORFormatError(f"{graph_path}: no state at horizon 0 with a rotation of 0, 90, 180 or 270 degrees")
    index = {k: i for i, k in enumerate(keys)}
    succ: dict[str, set[str]] = {}
    for e in links:
        if not isinstance(e, dict) or "source" not in e or "target" not in e:
            raise THORFormatError(f"{graph_path}: link {e!r} has no source and target")
        succ.setdefault(str(e["source"]), set()).add(str(e["target"]))
    poses_arr = np.array(poses, dtype=np.float64)
    # forward is the MoveAhead edge of the dump: to the state one step ahead, same rotation and horizon
    forward = np.full(len(keys), -1, dtype=np.int64)
    for i, (x, z, r) in enumerate(poses):
        a = np.radians(r)
        ahead = (_cm(x) + int(round(_cm(grid_size) * np.sin(a))), _cm(z) + int(round(_cm(grid_size) * np.cos(a))), int(r))
        for t in succ.get(keys[i], ()):
            j = index.get(t)
            if j is not None and (_cm(poses[j][0]), _cm(poses[j][1]), int(poses[j][2])) == ahead:
                forward[i] = j
    grid_path = folder / "grid.json"
    grid = _read_json(grid_path)
    if not isinstance(grid, list):
        raise THORFormatError(f"{grid_path}: expected a list of reachable positions {{'x', 'y', 'z'}}")
    try:
        reachable = {(_cm(p["x"]), _cm(p["z"])) for p in grid}
    except (KeyError, TypeError):
        raise THORFormatError(f"{grid_path}: every entry must be a position {{'x', 'y', 'z'}}") from None

    images_path = folder / "images.hdf5"
    if not images_path.is_file():
        features = " (resnet18_featuremap.hdf5 holds ResNet-18 features, not frames: the encoder f needs the frames)"
        hint = features if (folder / "resnet18_featuremap.hdf5").is_file() else ""
        raise FileNotFoundError(f"{folder}: images.hdf5 is missing{hint}")
    rgb = np.empty((len(keys), resolution, resolution, 3), dtype=np.uint8)
    try:
        with h5py.File(images_path, "r") as f:
            for i, key in enumerate(keys):
                if key not in f:
                    raise THORFormatError(f"{images_path}: no frame for state {key!r} of graph.json")
                rgb[i] = _resize(f[key][()], resolution, str(images_path), key)
    except OSError as e:
        raise THORFormatError(f"{images_path}: not a readable HDF5 file ({e}); it may be truncated") from None

    visible: list[list[int]] = [[] for _ in keys]
    vis_path = next(
        (folder / n for n in ("visible_object_map.json", "visible_object_map_1.5.json") if (folder / n).is_file()), None
    )
    if vis_path is not None:
        vis = _read_json(vis_path)
        if not isinstance(vis, dict) or not all(isinstance(v, list) for v in vis.values()):
            raise THORFormatError(f"{vis_path}: expected {{objectId: [state keys]}}")
        objects, ids = _objects(list(vis), str(vis_path))
        for oid, states in vis.items():
            for key in states:
                if key in index:
                    visible[index[key]].append(ids[oid])
        visibility = f"{vis_path.name}: AI2-THOR's visible flag (viewport, 1.5 m, not occluded)"
    elif (folder / "metadata.json").is_file():
        meta_path = folder / "metadata.json"
        metadata = _read_json(meta_path)
        seen: dict[int, list[str]] = {}
        for i, key in enumerate(keys):
            entry = metadata.get(key) if isinstance(metadata, dict) else None
            if entry is None:
                raise THORFormatError(f"{meta_path}: no metadata for state {key!r} of graph.json")
            try:
                seen[i] = [
                    o["objectId"]
                    for o in entry["objects"]
                    if o["visible"] and float(o.get("distance", 0.0)) <= THOR_VISIBILITY_DISTANCE + 1e-6
                ]
            except (KeyError, TypeError):
                raise THORFormatError(f"{meta_path}: state {key!r}: expected objects with objectId and visible") from None
        objects, ids = _objects([o for v in seen.values() for o in v], str(meta_path))
        for i, v in seen.items():
            visible[i] = [ids[o] for o in v]
        visibility = "metadata.json: visible and distance <= 1.5 m"
    else:
        raise FileNotFoundError(f"{folder}: visible_object_map.json (or metadata.json) is missing")
    visible = [sorted(set(v)) for v in visible]
    return grid_scene(
        name,
        poses_arr,
        {"rgb": rgb},
        visible,
        objects,
        grid_size,
        forward,
        None,
        reachable,
        {"format": "savn", "visibility": visibility},
        str(graph_path),
    )


# ---------------------------------------------------------------------------------------------- Zhu et al. 2017
def read_zhu_scene(h5_path: str | os.PathLike[str], resolution: int = 64, name: str | None = None) -> SceneGraph:
    """Build the scene graph of one Zhu et al. 2017 ``.h5`` scene dump (see the module docstring for the keys).

    :param h5_path: e.g. ``data/bedroom_04.h5``
    :param name: scene name (default: the file name without ``.h5``)
    """
    h5py = _h5py()
    path = Path(h5_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise THORFormatError(f"{path}: not a readable HDF5 file ({e}); it may be truncated") from None
    with f:
        missing = [k for k in ("observation", "location", "rotation", "graph") if k not in f]
        if missing:
            raise THORFormatError(f"{path}: datasets {missing} are missing (a Zhu et al. dump has {sorted(f.keys())})")
        location = np.asarray(f["location"][()], dtype=np.float64)
        rotation = np.asarray(f["rotation"][()], dtype=np.float64).reshape(-1)
        graph = np.asarray(f["graph"][()], dtype=np.int64)
        n = len(location)
        if location.shape != (n, 2) or rotation.shape != (n,) or graph.shape != (n, len(ZHU_ACTIONS)):
            raise THORFormatError(
                f"{path}: expected location (N, 2), rotation (N,) and graph (N, 4) {ZHU_ACTIONS}, "
                f"got {location.shape}, {rotation.shape}, {graph.shape}"
            )
        if graph.min() < -1 or graph.max() >= n:
            raise THORFormatError(f"{path}: graph holds state ids outside -1..{n - 1}")
        obs = f["observation"]
        if obs.shape[0] != n:
            raise THORFormatError(f"{path}: observation has {obs.shape[0]} frames for {n} states")
        rgb = np.stack([_resize(obs[i], resolution, str(path), f"observation[{i}]") for i in range(n)])
        labels: list[list[str]] = [[] for _ in range(n)]
        if "object_visibility" in f:
            raw = f["object_visibility"][()]
            for i in range(n):
                try:
                    item = raw[i].decode() if isinstance(raw[i], bytes) else str(raw[i])
                    labels[i] = list(json.loads(item))
                except (json.JSONDecodeError, TypeError):
                    raise THORFormatError(f"{path}: object_visibility[{i}] is not a JSON list of objectIds") from None
    bad = np.flatnonzero(np.rint(rotation) % 90 != 0)
    if len(bad):
        raise THORFormatError(f"{path}: rotation[{bad[0]}] = {rotation[bad[0]]}, expected a multiple of 90 degrees")
    ahead = graph[:, 0]
    moved = ahead >= 0
    if not moved.any():
        raise THORFormatError(f"{path}: no MoveForward edge in graph: cannot tell the grid step")
    # the dump's grid step (0.5 m in Zhu et al.) is the length of a forward move
    step = float(np.round(np.median(np.linalg.norm(location[ahead[moved]] - location[moved], axis=1)), 2))
    objects, ids = _objects([o for v in labels for o in v], str(path))
    visible = [sorted({ids[o] for o in v}) for v in labels]
    poses = np.column_stack([location, np.rint(rotation) % 360])
    return grid_scene(
        name or path.name.removesuffix(".h5"),
        poses,
        {"rgb": rgb},
        visible,
        objects,
        step,
        graph[:, 0],
        graph[:, 3],
        None,
        {"format": "zhu2017", "visibility": "object_visibility" if ids else "none (image goals only)"},
        str(path),
    )


# ---------------------------------------------------------------------------------------------- conversion
def find_thor_scenes(root: str | os.PathLike[str]) -> list[tuple[str, Path, str]]:
    """(scene name, path, format) of every dump under ``root``: SAVN scene folders or Zhu ``.h5`` files."""
    root = Path(root)
    if root.is_file() and root.suffix in (".h5", ".hdf5"):
        return [(root.name.removesuffix(root.suffix), root, "zhu2017")]
    if not root.is_dir():
        raise FileNotFoundError(f"AI2-THOR root {root} does not exist")
    if (root / "graph.json").is_file():
        return [(root.name.removesuffix("_physics"), root, "savn")]
    found = [(p.name.removesuffix("_physics"), p, "savn") for p in sorted(root.iterdir()) if (p / "graph.json").is_file()]
    found += [(p.stem, p, "zhu2017") for p in sorted(root.glob("*.h5"))]
    if not found:
        raise FileNotFoundError(f"{root} holds no AI2-THOR dump (no */graph.json of the SAVN data, no *.h5 of Zhu et al.)")
    return found


def convert_thor(
    root: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    scenes: Sequence[str] | None = None,
    resolution: int = 64,
    grid_size: float = THOR_GRID_STEP,
) -> list[Path]:
    """Convert AI2-THOR offline dumps into scene caches under ``out_dir`` (one directory per scene).

    A bad input leaves ``out_dir`` as it was; a conversion killed midway leaves each scene old or new
    (:func:`~sb3_infonav.scenes.scene_graph.save_scenes`).

    :param root: a folder of SAVN scene folders or of Zhu ``.h5`` files (or one of either)
    :param scenes: scene names (default: all found)
    :param grid_size: the SAVN grid step (Zhu's is read from its dump)
    """
    from sb3_infonav._data import env_definition, split_of

    found = find_thor_scenes(root)
    if scenes:
        names = {n for n, _, _ in found}
        unknown = [s for s in scenes if s not in names]
        if unknown:
            raise FileNotFoundError(f"{root}: no dump of scenes {unknown} (found {sorted(names)})")
        found = [f for f in found if f[0] in set(scenes)]
    definition = env_definition("thor")

    def build(name: str, path: Path, fmt: str):
        def read() -> SceneGraph:
            scene = read_savn_scene(path, resolution, grid_size) if fmt == "savn" else read_zhu_scene(path, resolution, name)
            scene.meta["split"] = split_of(definition, name)
            return scene

        return read

    return save_scenes(out_dir, ((n, build(n, p, fmt), f"AI2-THOR {fmt} {p}") for n, p, fmt in found))


# ---------------------------------------------------------------------------------------------- the authors' tasks
def _pose_index(scene: SceneGraph) -> dict[tuple[int, int, int], int]:
    index = scene.__dict__.get("_pose_index")
    if index is None:
        pos = np.asarray(scene.positions, dtype=np.float64)[np.asarray(scene.location)]
        rot = np.rint(np.asarray(scene.heading)).astype(int) % 360
        index = {(_cm(x), _cm(z), int(r)): i for i, ((x, z), r) in enumerate(zip(pos.tolist(), rot.tolist()))}
        scene.__dict__["_pose_index"] = index
    return index


def thor_task(entry: Mapping[str, Any], scene: SceneGraph) -> dict[str, Any]:
    """One task of the authors' AI2-THOR lists (``thor_cross_scene_*``, ``thor_cross_target_*``) as NavTask fields.

    The start is the state at ``st_position`` facing ``st_rotation``; the target view is the state at
    ``ed_position`` facing ``ed_rotation["y"]``, and the goal object the instance of ``goalname`` visible
    there (the nearest to it when several are).

    :param entry: ``{"world", "st_position", "st_rotation", "ed_position", "ed_rotation", "goalname"}``
    :param scene: the converted scene the entry names
    """
    missing = [k for k in ("st_position", "st_rotation", "ed_position", "ed_rotation", "goalname") if k not in entry]
    if missing:
        raise ValueError(f"task {dict(entry)} has no {missing} (expected world, st_position, st_rotation, ...)")
    index = _pose_index(scene)
    states = []
    for pos_key, rot_key in (("st_position", "st_rotation"), ("ed_position", "ed_rotation")):
        p, r = entry[pos_key], entry[rot_key]
        try:
            r = float(r["y"] if isinstance(r, Mapping) else r)
            key = (_cm(p["x"]), _cm(p["z"]), int(round(r)) % 360)
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"task {dict(entry)}: {pos_key} must be {{x, y, z}} and {rot_key} degrees") from None
        if key not in index:
            raise ValueError(
                f"task {dict(entry)}: {pos_key} x={p['x']} z={p['z']} facing {r:g} matches no state of {scene.name} "
                "(not a reachable grid position at a 90-degree rotation)"
            )
        states.append(index[key])
    start, end = states
    goal = str(entry["goalname"])
    candidates = [int(o) for o in scene.visible_objects(end) if scene.object(int(o)).name == goal]
    if not candidates:
        raise ValueError(f"task {dict(entry)}: no {goal} is visible from its end pose in {scene.name}")
    here = np.asarray(scene.positions, dtype=np.float64)[scene.location[end]]

    def distance(o: int) -> float:
        p = scene.object(o).position
        return 0.0 if p is None else float(np.linalg.norm(np.asarray(p) - here))

    obj = min(candidates, key=lambda o: (distance(o), o))
    return {"scene": scene.name, "start": start, "goal_object": obj, "goal_class": goal, "target_view": end}
