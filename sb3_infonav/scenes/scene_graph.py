"""The scene graph: a pre-rendered navigation graph with one image per state.

A state is a (location, heading) pair. Each state has the six move/rotate transitions of the
paper's action set (``-1`` where the move is blocked), a front-view image per modality and the
set of objects visible in that view. The four views of an observation are states of the same
location, so ``view_k`` is a table lookup (:attr:`SceneGraph.views`).

On disk a scene is a directory of ``.npy`` arrays plus ``meta.json``. Arrays are opened
memory-mapped and read-only, so every worker process shares one copy through the page cache.
A cache is written under a temporary name and renamed when complete, and records a format
version that is checked on open.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Bump when the on-disk layout changes; an older cache is refused with a rebuild hint.
FORMAT_VERSION = 1

#: The paper's action set, in its order (Mousavian et al. 2019). Index = action id.
ACTIONS = ("forward", "back", "left", "right", "rotate_ccw", "rotate_cw", "stop")
FORWARD, BACK, LEFT, RIGHT, ROTATE_CCW, ROTATE_CW, STOP = range(7)
MOVE_ACTIONS = (FORWARD, BACK, LEFT, RIGHT)
NUM_TRANSITIONS = 6  # every action but stop moves along an edge of the graph

MODALITIES = ("rgb", "depth", "semantic")

#: ``goal_object`` of an image-goal task: the goal is the target view's place, not an object (0 is background).
#: The authors evaluate AVD this way: a stop within the success distance of the goal image's location and
#: within ``meta["goal_heading_tolerance"]`` degrees of its heading succeeds.
IMAGE_GOAL = 0

_REQUIRED_ARRAYS = ("transitions", "location", "heading", "positions", "views", "visible_ptr", "visible_ids")


class SceneCacheError(RuntimeError):
    """A scene cache on disk is missing, incomplete, stale or from another program."""


@dataclass
class SceneObject:
    """One object instance of a scene.

    :param id: instance id, unique within the scene, ``>= 1`` (0 is background)
    :param name: class name, e.g. ``"Fridge"``
    :param position: (x, y) in metres on the floor plane, or None when unknown
    """

    id: int
    name: str
    position: tuple[float, float] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "position": None if self.position is None else list(self.position)}


@dataclass
class SceneGraph:
    """A navigation graph over (location, heading) states with pre-rendered views.

    :param name: scene name, unique within its dataset (e.g. ``"FloorPlan1"``, ``"Home_011_1"``)
    :param transitions: int32 (S, 6): the state reached by actions 0..5 from each state, -1 if blocked
    :param location: int32 (S,): the location index of each state
    :param heading: float32 (S,): the heading of each state in degrees, clockwise from north
    :param positions: float32 (L, 2): the (x, y) position of each location in metres
    :param views: int32 (S, 4): the states of ``view_0..view_3`` (front, +90 deg cw, behind, +270 deg)
    :param images: modality name -> uint8 (S, H, W, C) front-view image of each state
    :param visible_ptr: int64 (S+1,) CSR row pointers into ``visible_ids``
    :param visible_ids: int32 (nnz,) ids of the objects visible in each state's front view
    :param objects: the object catalogue
    :param meta: dataset, category, split, grid step, success distance and anything a reader records
    """

    name: str
    transitions: np.ndarray
    location: np.ndarray
    heading: np.ndarray
    positions: np.ndarray
    views: np.ndarray
    images: dict[str, np.ndarray]
    visible_ptr: np.ndarray
    visible_ids: np.ndarray
    objects: list[SceneObject] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._objects_by_id = {o.id: o for o in self.objects}
        self.validate()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        name: str,
        transitions: np.ndarray,
        location: np.ndarray,
        heading: np.ndarray,
        positions: np.ndarray,
        images: dict[str, np.ndarray],
        visible: list[list[int]] | list[np.ndarray],
        objects: list[SceneObject],
        view_stride: int = 1,
        meta: dict[str, Any] | None = None,
    ) -> SceneGraph:
        """Build a scene from per-state arrays, deriving the view table and the CSR visibility.

        :param view_stride: number of ``rotate_cw`` steps per 90 degrees (1 on a 90-degree grid, 3 for AVD's 30 degrees)
        :param visible: per state, the ids of the objects visible in its front view
        """
        transitions = np.asarray(transitions, dtype=np.int32)
        if transitions.size and (transitions.min() < -1 or transitions.max() >= len(transitions)):
            raise ValueError(f"scene {name!r}: transitions hold state ids outside -1..{len(transitions) - 1}")
        views = views_from_rotations(transitions, view_stride)
        counts = np.array([len(v) for v in visible], dtype=np.int64)
        visible_ptr = np.zeros(len(visible) + 1, dtype=np.int64)
        np.cumsum(counts, out=visible_ptr[1:])
        visible_ids = (
            np.concatenate([np.asarray(v, dtype=np.int32) for v in visible]) if counts.sum() else np.zeros(0, np.int32)
        )
        return cls(
            name=name,
            transitions=transitions,
            location=np.asarray(location, dtype=np.int32),
            heading=np.asarray(heading, dtype=np.float32),
            positions=np.asarray(positions, dtype=np.float32),
            views=views,
            images={k: np.ascontiguousarray(v, dtype=np.uint8) for k, v in images.items()},
            visible_ptr=visible_ptr,
            visible_ids=visible_ids,
            objects=list(objects),
            meta=dict(meta or {}),
        )

    def validate(self) -> None:
        """Check shapes and index ranges; raise ValueError naming the array at fault."""
        s = len(self.transitions)
        if self.transitions.ndim != 2 or self.transitions.shape[1] != NUM_TRANSITIONS:
            raise ValueError(f"scene {self.name!r}: transitions must be (S, 6), got {self.transitions.shape}")
        if self.transitions.min(initial=-1) < -1 or self.transitions.max(initial=-1) >= s:
            raise ValueError(f"scene {self.name!r}: transitions hold state ids outside -1..{s - 1}")
        for key in ("location", "heading"):
            if getattr(self, key).shape != (s,):
                raise ValueError(f"scene {self.name!r}: {key} must have shape ({s},), got {getattr(self, key).shape}")
        if self.positions.ndim != 2 or self.positions.shape[1] != 2:
            raise ValueError(f"scene {self.name!r}: positions must be (L, 2), got {self.positions.shape}")
        if s and (self.location.min() < 0 or self.location.max() >= len(self.positions)):
            raise ValueError(f"scene {self.name!r}: location indices outside 0..{len(self.positions) - 1}")
        if self.views.shape != (s, 4):
            raise ValueError(f"scene {self.name!r}: views must be ({s}, 4), got {self.views.shape}")
        if self.visible_ptr.shape != (s + 1,) or int(self.visible_ptr[-1]) != len(self.visible_ids):
            raise ValueError(f"scene {self.name!r}: visible_ptr must be ({s + 1},) ending at len(visible_ids)")
        if "rgb" not in self.images:
            raise ValueError(f"scene {self.name!r}: an 'rgb' image array is required, got {sorted(self.images)}")
        for mod, img in self.images.items():
            if mod not in MODALITIES:
                raise ValueError(f"scene {self.name!r}: unknown modality {mod!r}, expected one of {MODALITIES}")
            if img.dtype != np.uint8 or img.ndim != 4 or len(img) != s:
                raise ValueError(
                    f"scene {self.name!r}: images[{mod!r}] must be uint8 (S, H, W, C), got {img.dtype} {img.shape}"
                )

    # ------------------------------------------------------------------ queries
    @property
    def num_states(self) -> int:
        return len(self.transitions)

    @property
    def num_locations(self) -> int:
        return len(self.positions)

    @property
    def resolution(self) -> int:
        return int(self.images["rgb"].shape[1])

    @property
    def category(self) -> str:
        return str(self.meta.get("category", "unknown"))

    @property
    def split(self) -> str | None:
        return self.meta.get("split")

    @property
    def grid_step(self) -> float:
        return float(self.meta.get("grid_step", 0.25))

    @property
    def success_distance(self) -> float:
        return float(self.meta.get("success_distance", 0.5))

    def object(self, object_id: int) -> SceneObject:
        try:
            return self._objects_by_id[object_id]
        except KeyError:
            raise KeyError(f"scene {self.name!r} has no object with id {object_id}") from None

    def visible_objects(self, state: int) -> np.ndarray:
        """Ids of the objects visible in the front view of ``state``."""
        return self.visible_ids[self.visible_ptr[state] : self.visible_ptr[state + 1]]

    def visibility_matrix(self) -> dict[int, np.ndarray]:
        """Object id -> sorted states whose front view shows it (the object's target views)."""
        counts = np.diff(self.visible_ptr)
        state_of = np.repeat(np.arange(self.num_states, dtype=np.int32), counts)
        order = np.lexsort((state_of, self.visible_ids))
        ids, states = self.visible_ids[order], state_of[order]
        bounds = np.flatnonzero(np.diff(ids)) + 1
        return {int(g[0]): s for g, s in zip(np.split(ids, bounds), np.split(states, bounds)) if len(g)}

    def target_views(self, object_id: int) -> np.ndarray:
        """States from which ``object_id`` is visible: the candidate target images of that object."""
        if not hasattr(self, "_target_views"):
            self._target_views = self.visibility_matrix()
        return self._target_views.get(int(object_id), np.zeros(0, np.int32))

    def object_classes(self) -> list[str]:
        return sorted({o.name for o in self.objects})

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str], source: str = "") -> Path:
        """Write the scene as a cache directory, atomically (temporary name, then rename).

        :param path: the scene directory to create; an existing one is replaced
        :param source: a free-form description of where the scene came from, kept in ``meta.json``
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
        try:
            arrays = {k: getattr(self, k) for k in _REQUIRED_ARRAYS}
            arrays.update({f"images_{m}": img for m, img in self.images.items()})
            for key, arr in arrays.items():
                np.save(tmp / f"{key}.npy", np.ascontiguousarray(arr))
            meta = {
                "format_version": FORMAT_VERSION,
                "writer": "sb3_infonav",
                "name": self.name,
                "source": source,
                "modalities": sorted(self.images),
                "arrays": sorted(arrays),
                "objects": [o.to_json() for o in self.objects],
                "meta": self.meta,
            }
            (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
            replace_directory(tmp, path)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str], mmap: bool = True) -> SceneGraph:
        """Open a scene cache directory written by :meth:`save`.

        :param mmap: memory-map the arrays read-only (default) instead of reading them into memory
        :raises SceneCacheError: when the directory is not a complete cache of this format version
        """
        path = Path(path)
        hint = "delete the directory and rebuild it (e.g. `sb3-infonav synth generate` or `sb3-infonav convert`)"
        meta_file = path / "meta.json"
        if not meta_file.is_file():
            raise SceneCacheError(f"{path} is not a scene cache: no meta.json; {hint}")
        try:
            meta = json.loads(meta_file.read_text())
        except json.JSONDecodeError as e:
            raise SceneCacheError(f"{meta_file} is not valid JSON ({e}); {hint}") from None
        if meta.get("writer") != "sb3_infonav":
            raise SceneCacheError(f"{path} was not written by sb3_infonav (writer={meta.get('writer')!r}); {hint}")
        version = meta.get("format_version")
        if version != FORMAT_VERSION:
            raise SceneCacheError(
                f"{path} has cache format version {version!r}, this sb3_infonav reads version {FORMAT_VERSION}; {hint}"
            )
        arrays: dict[str, np.ndarray] = {}
        for key in list(_REQUIRED_ARRAYS) + [f"images_{m}" for m in meta.get("modalities", [])]:
            f = path / f"{key}.npy"
            if not f.is_file():
                raise SceneCacheError(f"{path} is incomplete: {f.name} is missing; {hint}")
            try:
                # np.asarray drops the memmap subclass: slices are plain read-only views of the mapping
                arrays[key] = np.asarray(np.load(f, mmap_mode="r" if mmap else None, allow_pickle=False))
            except ValueError as e:
                raise SceneCacheError(f"{f} cannot be read as a numpy array ({e}); {hint}") from None
        images = {m: arrays.pop(f"images_{m}") for m in meta.get("modalities", [])}
        objects = [
            SceneObject(int(o["id"]), str(o["name"]), None if o.get("position") is None else tuple(o["position"]))
            for o in meta.get("objects", [])
        ]
        try:
            scene = cls(name=meta["name"], images=images, objects=objects, meta=meta.get("meta", {}), **arrays)
        except ValueError as e:
            raise SceneCacheError(f"{path}: {e}; {hint}") from None
        scene.meta.setdefault("source", meta.get("source", ""))
        return scene


def save_scenes(out_dir: str | os.PathLike[str], builds: Iterable[tuple[str, Callable[[], SceneGraph], str]]) -> list[Path]:
    """Build and save several scenes so that ``out_dir`` only ever holds complete old or new ones.

    Every scene is built and written to a staging folder beside ``out_dir`` first; only when all
    succeeded are they moved into ``out_dir``, each by one rename. A bad input (an exception in a
    build) leaves ``out_dir`` as it was, and a conversion killed midway leaves each scene old or new.

    :param builds: (scene directory name, a function that reads the scene, source recorded in meta.json)
    :return: the scene directories written
    """
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
    try:
        names = []
        for name, build, source in builds:
            build().save(staging / name, source=source)
            names.append(name)
        out.mkdir(exist_ok=True)
        for name in names:
            replace_directory(staging / name, out / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / n for n in names]


def replace_directory(complete: Path, dest: Path) -> None:
    """Move the finished directory ``complete`` to ``dest``, replacing an existing one; readers never see a partial one."""
    if dest.exists():
        old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
        dest.rename(old)
        complete.rename(dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        complete.rename(dest)


def views_from_rotations(transitions: np.ndarray, view_stride: int = 1) -> np.ndarray:
    """The states of view_0..view_3 of every state: itself and ``view_stride`` rotate_cw steps apart.

    A location whose rotation chain is broken (a reader's bug) raises instead of producing
    silently wrong observations.
    """
    s = len(transitions)
    views = np.empty((s, 4), dtype=np.int32)
    views[:, 0] = np.arange(s)
    cur = views[:, 0].copy()
    for k in range(1, 4):
        for _ in range(view_stride):
            cur = transitions[cur, ROTATE_CW]
            if (cur < 0).any():
                bad = int(np.flatnonzero(cur < 0)[0])
                raise ValueError(f"state {bad}: rotate_cw chain is broken, cannot form the 4 views")
        views[:, k] = cur
    return views


def grid_scene_arrays(reachable: np.ndarray, step: float) -> dict[str, np.ndarray]:
    """States and transitions of a grid world with 90-degree headings.

    Location (row, col) sits at x = col * step, y = row * step; heading 0 faces north (-row), 90 east (+col).
    Moves go one cell along (forward/back) or across (left/right) the heading; a move into an
    unreachable cell is blocked (-1). States are numbered ``4 * location + heading_index``.

    :param reachable: bool (rows, cols) of cells the agent can stand on
    :param step: cell size in metres
    :return: ``transitions``, ``location``, ``heading``, ``positions`` and ``cells`` (L, 2) as (row, col)
    """
    reachable = np.asarray(reachable, dtype=bool)
    cells = np.argwhere(reachable)
    index = -np.ones(reachable.shape, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    n = len(cells)
    # direction (drow, dcol) of headings 0, 90, 180, 270
    dirs = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])
    transitions = -np.ones((4 * n, NUM_TRANSITIONS), dtype=np.int32)
    loc = np.repeat(np.arange(n), 4)
    h = np.tile(np.arange(4), n)
    rows, cols = reachable.shape
    # forward = heading, back = heading + 180, left = heading - 90, right = heading + 90
    for action, offset in ((FORWARD, 0), (BACK, 2), (LEFT, 3), (RIGHT, 1)):
        d = dirs[(h + offset) % 4]
        r, c = cells[loc, 0] + d[:, 0], cells[loc, 1] + d[:, 1]
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        target = np.full(len(loc), -1, dtype=np.int64)
        target[inside] = index[r[inside], c[inside]]
        ok = target >= 0
        transitions[ok, action] = 4 * target[ok] + h[ok]
    transitions[:, ROTATE_CCW] = 4 * loc + (h + 3) % 4
    transitions[:, ROTATE_CW] = 4 * loc + (h + 1) % 4
    return {
        "transitions": transitions,
        "location": loc.astype(np.int32),
        "heading": (90.0 * h).astype(np.float32),
        "positions": (cells[:, ::-1] * step).astype(np.float32),
        "cells": cells.astype(np.int32),
    }
