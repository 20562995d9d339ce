"""The SynthHouse generator: seeded procedural houses, pre-rendered into scene graphs.

A house is a rectangle of 0.25 m cells (AI2-THOR's grid: with a 0.5 m success radius a task
then needs a few moves, not one, and furniture can be drawn at a believable scale) split by
walls into 1-4 rooms (binary space partition, one doorway per wall, so the rooms form a
tree and every cell is reachable). The largest room gives the house its category, the others
take the remaining AI2-THOR categories. Each room is furnished from its category's plan
(:data:`~sb3_infonav.scenes.synthhouse.catalogue.ROOM_PLANS`): furniture with its back to a
wall, kitchen units in a run, appliances on counters, small things in corners, tables in the
middle with chairs facing them. An object is never allowed to cut the free space in two,
and the cells in front of it are kept free so that it can be seen from close by.

Everything is drawn from one ``numpy.random.Generator`` seeded by the house seed, so the
same seed gives a byte-identical scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from sb3_infonav.scenes.scene_graph import SceneGraph, SceneObject, grid_scene_arrays
from sb3_infonav.scenes.synthhouse.catalogue import (
    CEILING,
    CLASSES,
    DOOR_FRAME,
    FLOORS,
    ROOM_PLANS,
    WALLS,
    Material,
    ObjectClass,
    semantic_ids,
)
from sb3_infonav.scenes.synthhouse.renderer import DEPTH_MAX, HouseGeometry, render_views, visible_sets

#: Bump whenever the output of the generator or renderer changes for a given seed: it names the
#: dataset cache directory and is recorded in (and checked against) the committed task lists.
GENERATOR_VERSION = "2"

CATEGORIES = ("kitchen", "living_room", "bedroom", "bathroom")
#: (dr, dc) of the four facings, in heading order (0 north, 1 east, 2 south, 3 west).
FACING = ((-1, 0), (0, 1), (1, 0), (0, -1))
#: Units that line up along a wall into a counter.
_COUNTER = {"Cabinet", "Sink", "StoveBurner"}
_DOOR_WIDTH = 3
_MIN_ROOM = 8


@dataclass(frozen=True)
class SynthHouseConfig:
    """Constants of the generator and renderer.

    :param grid_step: cell size in metres
    :param resolution: image side in pixels
    :param camera_height: metres above the floor
    :param wall_height: metres (the ceiling)
    :param visibility_distance: an object is visible within this many metres (AI2-THOR: 1.5)
    :param min_visible_fraction: and when it covers at least this share of the image
    :param success_distance: metres from the target view (AI2-THOR: 0.5)
    :param keep_probability: chance that each planned item of a room is placed at all
    :param modalities: the image modalities stored; ``rgb`` alone by default, since depth and semantic
        images add two thirds to the disk size and only the modality ablations read them
    """

    grid_step: float = 0.25
    resolution: int = 64
    camera_height: float = 1.0
    wall_height: float = 2.5
    visibility_distance: float = 1.5
    min_visible_fraction: float = 0.015
    success_distance: float = 0.5
    keep_probability: float = 0.85
    modalities: tuple[str, ...] = ("rgb",)


@dataclass
class Room:
    """A room of a house: its category and its interior cells [r0, r1) x [c0, c1)."""

    category: str
    bounds: tuple[int, int, int, int]


@dataclass
class PlacedObject:
    """An object instance placed in a house.

    :param id: instance id (1, 2, ...)
    :param name: class name
    :param rect: cells [r0, r1) x [c0, c1) it covers
    :param facing: heading index its front faces
    :param room: index of its room
    :param parts: (x0, x1, y0, y1) in cells, z0, z1 in metres and its material, per box
    """

    id: int
    name: str
    rect: tuple[int, int, int, int]
    facing: int
    room: int
    parts: list[tuple[tuple[float, float, float, float, float, float], Material]] = field(default_factory=list)


@dataclass
class House:
    """A generated house before rendering.

    :param walls: bool (rows, cols)
    :param room_of: int (rows, cols): room index per cell, -1 for walls
    :param rooms: the rooms; ``rooms[0]`` is the largest and gives the house its category
    :param doors: door cells (row, col)
    :param objects: the placed objects
    :param floor: per room, its floor material
    :param wall: per room, its wall material
    """

    walls: np.ndarray
    room_of: np.ndarray
    rooms: list[Room]
    doors: list[tuple[int, int]]
    objects: list[PlacedObject]
    floor: list[Material]
    wall: list[Material]

    @property
    def category(self) -> str:
        return self.rooms[0].category

    @property
    def occupied(self) -> np.ndarray:
        occ = np.zeros(self.walls.shape, bool)
        for o in self.objects:
            r0, r1, c0, c1 = o.rect
            occ[r0:r1, c0:c1] = True
        return occ

    @property
    def reachable(self) -> np.ndarray:
        return ~self.walls & ~self.occupied

    def ascii_map(self) -> list[str]:
        """Rows of the map: ``#`` wall, ``.`` free, ``o`` object."""
        grid = np.where(self.walls, "#", np.where(self.occupied, "o", "."))
        return ["".join(row) for row in grid]


# ---------------------------------------------------------------------- layout
_SIZES = {1: ((11, 16), (11, 16)), 2: ((18, 24), (10, 14)), 3: ((18, 23), (17, 21)), 4: ((19, 24), (18, 22))}
_ROOM_COUNT_P = (0.3, 0.35, 0.2, 0.15)


def _layout(rng: np.random.Generator, category: str, n_rooms: int) -> tuple[np.ndarray, list[Room], list[tuple[int, int]]]:
    (a0, a1), (b0, b1) = _SIZES[n_rooms]
    long_side, short_side = int(rng.integers(a0, a1 + 1)), int(rng.integers(b0, b1 + 1))
    h, w = (long_side, short_side) if rng.random() < 0.5 else (short_side, long_side)
    walls = np.ones((h + 2, w + 2), bool)
    walls[1:-1, 1:-1] = False
    regions = [(1, h + 1, 1, w + 1)]
    doors: list[tuple[int, int]] = []
    for _ in range(n_rooms - 1):
        regions.sort(key=lambda b: (b[1] - b[0]) * (b[3] - b[2]), reverse=True)
        r0, r1, c0, c1 = regions.pop(0)
        vertical = (c1 - c0) >= (r1 - r0)  # split the longer side
        length = (c1 - c0) if vertical else (r1 - r0)
        if length < 2 * _MIN_ROOM + 1:
            regions.append((r0, r1, c0, c1))
            break
        cut = int(rng.integers(_MIN_ROOM, length - _MIN_ROOM)) + (c0 if vertical else r0)
        span = (r0, r1) if vertical else (c0, c1)
        d0 = int(rng.integers(span[0] + 1, span[1] - _DOOR_WIDTH))
        if vertical:
            walls[r0:r1, cut] = True
            walls[d0 : d0 + _DOOR_WIDTH, cut] = False
            doors += [(r, cut) for r in range(d0, d0 + _DOOR_WIDTH)]
            regions += [(r0, r1, c0, cut), (r0, r1, cut + 1, c1)]
        else:
            walls[cut, c0:c1] = True
            walls[cut, d0 : d0 + _DOOR_WIDTH] = False
            doors += [(cut, c) for c in range(d0, d0 + _DOOR_WIDTH)]
            regions += [(r0, cut, c0, c1), (cut + 1, r1, c0, c1)]
    regions.sort(key=lambda b: (b[1] - b[0]) * (b[3] - b[2]), reverse=True)
    others = [c for c in CATEGORIES if c != category]
    rng.shuffle(others)
    rooms = [Room(category if i == 0 else others[i - 1], b) for i, b in enumerate(regions)]
    return walls, rooms, doors


# ---------------------------------------------------------------------- furnishing
def _resolve(a: float, b: float, full: float) -> tuple[float, float]:
    lo = a if a >= 0 else full + a
    hi = b if b > 0 else full + b
    return lo, hi


def _object_parts(
    cls: ObjectClass, category: str, rect: tuple[int, int, int, int], facing: int, step: float, rng: np.random.Generator
) -> list[tuple[tuple[float, float, float, float, float, float], Material]]:
    """World boxes of an instance, with its own small colour and height variation."""
    r0, r1, c0, c1 = rect
    lateral_m = cls.footprint[0] * step
    depth_m = cls.footprint[1] * step
    scale = float(rng.uniform(0.92, 1.08))
    # a brighter or darker instance, hardly a different hue: the class stays recognisable by colour
    tint = rng.uniform(0.88, 1.12) * rng.uniform(0.97, 1.03, size=3)
    parts = cls.parts_for(category)
    base = min(p.z[0] for p in parts)
    boxes = []
    for p in parts:
        l0, l1 = (x / step for x in _resolve(*p.lateral, lateral_m))
        e0, e1 = (x / step for x in _resolve(*p.depth, depth_m))
        if facing == 2:  # front to +row: back at r0
            x0, x1, y0, y1 = c0 + l0, c0 + l1, r0 + e0, r0 + e1
        elif facing == 0:
            x0, x1, y0, y1 = c1 - l1, c1 - l0, r1 - e1, r1 - e0
        elif facing == 1:  # front to +col: back at c0
            x0, x1, y0, y1 = c0 + e0, c0 + e1, r1 - l1, r1 - l0
        else:
            x0, x1, y0, y1 = c1 - e1, c1 - e0, r0 + l0, r0 + l1
        z0, z1 = base + (p.z[0] - base) * scale, base + (p.z[1] - base) * scale
        m = p.material
        material = Material(
            tuple(int(v) for v in np.clip(np.array(m.colour) * tint, 0, 255)),
            tuple(int(v) for v in np.clip(np.array(m.colour2) * tint, 0, 255)),
            m.texture,
            m.scale,
        )
        boxes.append(((x0, x1, y0, y1, z0, z1), material))
    return boxes


class _Furnisher:
    """Places the objects of every room, keeping the free space connected."""

    def __init__(
        self, rng: np.random.Generator, walls: np.ndarray, rooms: list[Room], doors: list[tuple[int, int]], step: float
    ):
        self.rng, self.walls, self.rooms, self.step = rng, walls, rooms, step
        self.occ = np.zeros(walls.shape, np.int32)  # object id per cell
        self.reserved = np.zeros(walls.shape, bool)  # kept free: doorways and the space in front of objects
        self.doorways = np.zeros(walls.shape, bool)
        for r, c in doors:
            self.doorways[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3] = True
        self.reserved |= self.doorways
        self.objects: list[PlacedObject] = []

    def _free(self, r0: int, r1: int, c0: int, c1: int, room: Room, doorways_only: bool = False) -> bool:
        """The cells are inside the room, empty and not kept free (only doorways are kept when ``doorways_only``)."""
        b = room.bounds
        if r0 < b[0] or c0 < b[2] or r1 > b[1] or c1 > b[3]:
            return False
        keep = self.doorways if doorways_only else self.reserved
        return not (self.occ[r0:r1, c0:c1].any() or keep[r0:r1, c0:c1].any())

    def _connected_without(self, rect: tuple[int, int, int, int]) -> bool:
        free = ~self.walls & (self.occ == 0)
        r0, r1, c0, c1 = rect
        free[r0:r1, c0:c1] = False
        _, n = ndimage.label(free)
        return n == 1

    @staticmethod
    def _front(rect: tuple[int, int, int, int], facing: int, depth: int = 1) -> tuple[int, int, int, int]:
        r0, r1, c0, c1 = rect
        return {
            0: (r0 - depth, r0, c0, c1),
            2: (r1, r1 + depth, c0, c1),
            1: (r0, r1, c1, c1 + depth),
            3: (r0, r1, c0 - depth, c0),
        }[facing]

    def _wall_candidates(self, cls: ObjectClass, room: Room, corner_only: bool) -> list[tuple[tuple[int, int, int, int], int]]:
        r0, r1, c0, c1 = room.bounds
        w, d = cls.footprint
        out = []
        for facing in range(4):
            lw, dd = (w, d) if facing in (0, 2) else (d, w)  # (cols, rows) covered
            if facing == 2:  # back to the north wall
                spots = [(r0, c) for c in range(c0, c1 - lw + 1)]
            elif facing == 0:
                spots = [(r1 - dd, c) for c in range(c0, c1 - lw + 1)]
            elif facing == 1:  # back to the west wall
                spots = [(r, c0) for r in range(r0, r1 - dd + 1)]
            else:
                spots = [(r, c1 - lw) for r in range(r0, r1 - dd + 1)]
            for rr, cc in spots:
                rect = (rr, rr + dd, cc, cc + lw)
                if corner_only and not ((rect[0] == r0 or rect[1] == r1) and (rect[2] == c0 or rect[3] == c1)):
                    continue
                out.append((rect, facing))
        return out

    def _table_candidates(self, cls: ObjectClass, room_index: int) -> list[tuple[tuple[int, int, int, int], int]]:
        w, d = cls.footprint
        out = []
        for t in self.objects:
            if t.room != room_index or t.name not in ("DiningTable", "Desk"):
                continue
            r0, r1, c0, c1 = t.rect
            # facing points from the chair to the table
            for facing in range(4):
                lw, dd = (w, d) if facing in (0, 2) else (d, w)
                if facing == 2:  # north of the table
                    spots = [(r0 - dd, c) for c in range(c0, c1 - lw + 1)]
                elif facing == 0:
                    spots = [(r1, c) for c in range(c0, c1 - lw + 1)]
                elif facing == 1:
                    spots = [(r, c0 - lw) for r in range(r0, r1 - dd + 1)]
                else:
                    spots = [(r, c1) for r in range(r0, r1 - dd + 1)]
                out += [((rr, rr + dd, cc, cc + lw), facing) for rr, cc in spots]
        return out

    def _center_candidates(self, cls: ObjectClass, room: Room) -> list[tuple[tuple[int, int, int, int], int]]:
        r0, r1, c0, c1 = room.bounds
        w, d = cls.footprint
        out = []
        for facing in range(4):
            lw, dd = (w, d) if facing in (0, 2) else (d, w)
            for rr in range(r0 + 2, r1 - dd - 1):
                for cc in range(c0 + 2, c1 - lw - 1):
                    out.append(((rr, rr + dd, cc, cc + lw), facing))
        return out

    def place(self, name: str, room_index: int) -> PlacedObject | None:
        cls = CLASSES[name]
        room = self.rooms[room_index]
        rng = self.rng
        if cls.place == "on":
            supports = [
                o
                for o in self.objects
                if o.room == room_index and o.name == cls.on and not any(p.rect == o.rect and p is not o for p in self.objects)
            ]
            if not supports:
                return None
            s = supports[int(rng.integers(len(supports)))]
            return self._add(cls, room_index, s.rect, s.facing)
        if cls.place in ("wall", "corner"):
            cands = self._wall_candidates(cls, room, cls.place == "corner")
        elif cls.place == "table":
            cands = self._table_candidates(cls, room_index)
        else:
            cands = self._center_candidates(cls, room)
        order = rng.permutation(len(cands)).tolist()
        if name in _COUNTER:
            # a kitchen's units line up: positions that continue a run along the same wall first
            order.sort(key=lambda i: not self._continues_counter(*cands[i], room_index))
        for i in order:
            rect, facing = cands[i]
            r0, r1, c0, c1 = rect
            # a chair faces its table: it may take the space in front of the table, and its own front is the table
            at_table = cls.place == "table"
            if not self._free(r0, r1, c0, c1, room, doorways_only=at_table):
                continue
            fr = self._front(rect, facing)
            front_blocked = self.walls[fr[0] : fr[1], fr[2] : fr[3]].any() or self.occ[fr[0] : fr[1], fr[2] : fr[3]].any()
            if front_blocked and not at_table:
                continue
            if cls.place == "center":
                ring = self.occ[r0 - 1 : r1 + 1, c0 - 1 : c1 + 1]
                if ring.any():
                    continue
            if not self._connected_without(rect):
                continue
            return self._add(cls, room_index, rect, facing)
        return None

    def _continues_counter(self, rect: tuple[int, int, int, int], facing: int, room_index: int) -> bool:
        r0, r1, c0, c1 = rect
        for o in self.objects:
            if o.room == room_index and o.name in _COUNTER and o.facing == facing:
                a0, a1, b0, b1 = o.rect
                if facing in (0, 2) and (a0, a1) == (r0, r1) and (b1 == c0 or b0 == c1):
                    return True
                if facing in (1, 3) and (b0, b1) == (c0, c1) and (a1 == r0 or a0 == r1):
                    return True
        return False

    def _add(self, cls: ObjectClass, room_index: int, rect: tuple[int, int, int, int], facing: int) -> PlacedObject:
        obj = PlacedObject(len(self.objects) + 1, cls.name, rect, facing, room_index)
        obj.parts = _object_parts(cls, self.rooms[room_index].category, rect, facing, self.step, self.rng)
        r0, r1, c0, c1 = rect
        if cls.place != "on":
            self.occ[r0:r1, c0:c1] = obj.id
            fr = self._front(rect, facing)
            self.reserved[max(fr[0], 0) : fr[1], max(fr[2], 0) : fr[3]] = True
        self.objects.append(obj)
        return obj


def generate_house(seed: int, category: str, n_rooms: int | None = None, config: SynthHouseConfig | None = None) -> House:
    """Lay out and furnish one house.

    :param seed: the house seed; the same seed gives the same house
    :param category: the category of its largest room (one of :data:`CATEGORIES`)
    :param n_rooms: 1-4 rooms; drawn from the seed when None
    """
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {CATEGORIES}, got {category!r}")
    config = config or SynthHouseConfig()
    rng = np.random.default_rng(seed)
    if n_rooms is None:
        n_rooms = int(rng.choice(4, p=_ROOM_COUNT_P)) + 1
    if not 1 <= n_rooms <= 4:
        raise ValueError(f"n_rooms must be 1..4, got {n_rooms}")
    walls, rooms, doors = _layout(rng, category, n_rooms)
    furnisher = _Furnisher(rng, walls, rooms, doors, config.grid_step)
    for i, room in enumerate(rooms):
        for name, count in ROOM_PLANS[room.category]:
            for _ in range(count):
                if rng.random() < config.keep_probability:
                    furnisher.place(name, i)
    room_of = -np.ones(walls.shape, np.int64)
    for i, room in enumerate(rooms):
        r0, r1, c0, c1 = room.bounds
        room_of[r0:r1, c0:c1] = i
    for r, c in doors:
        # a doorway shows the floor of the room on its lower-index side
        room_of[r, c] = room_of[r - 1, c] if room_of[r - 1, c] >= 0 else room_of[r, c - 1]
    floor = [FLOORS[r.category][int(rng.integers(len(FLOORS[r.category])))] for r in rooms]
    wall = [WALLS[r.category][int(rng.integers(len(WALLS[r.category])))] for r in rooms]
    return House(walls, room_of, rooms, doors, furnisher.objects, floor, wall)


# ---------------------------------------------------------------------- rendering
def house_geometry(house: House, config: SynthHouseConfig) -> HouseGeometry:
    """The renderer's view of a house: material table, boxes with instance and semantic ids."""
    materials: list[Material] = []
    index: dict[Material, int] = {}

    def mat(m: Material) -> int:
        if m not in index:
            index[m] = len(materials)
            materials.append(m)
        return index[m]

    sem = semantic_ids()
    boxes, box_mat, box_inst, box_sem = [], [], [], []
    for o in house.objects:
        for b, m in o.parts:
            boxes.append(b)
            box_mat.append(mat(m))
            box_inst.append(o.id)
            box_sem.append(sem[o.name])
    # door frames: a lintel over every doorway cell, so that a doorway reads as one
    lintel = min(2.05, config.wall_height)
    for r, c in house.doors:
        boxes.append((c, c + 1, r, r + 1, lintel, config.wall_height))
        box_mat.append(mat(DOOR_FRAME))
        box_inst.append(0)
        box_sem.append(sem["wall"])
    floor = [mat(m) for m in house.floor]
    wall = [mat(m) for m in house.wall]
    ceiling = mat(CEILING)
    return HouseGeometry(
        walls=house.walls,
        room_of=house.room_of,
        floor_material=floor,
        wall_material=wall,
        materials=materials,
        ceiling_material=ceiling,
        boxes=np.array(boxes, np.float64).reshape(-1, 6),
        box_material=np.array(box_mat, np.int64),
        box_instance=np.array(box_inst, np.int64),
        box_semantic=np.array(box_sem, np.int64),
        step=config.grid_step,
        camera_height=config.camera_height,
        wall_height=config.wall_height,
        semantic_structure=(sem["ceiling"], sem["floor"], sem["wall"]),
    )


def render_house(
    house: House, name: str, config: SynthHouseConfig | None = None, split: str | None = None, seed: int | None = None
) -> SceneGraph:
    """Pre-render every state of a house into a :class:`SceneGraph`.

    :param name: the scene name
    :param split: recorded in ``meta["split"]``
    :param seed: recorded in ``meta["seed"]``
    """
    config = config or SynthHouseConfig()
    g = grid_scene_arrays(house.reachable, config.grid_step)
    cells = g["cells"][g["location"]]
    heading_index = (g["heading"] // 90).astype(np.int64)
    out = render_views(house_geometry(house, config), cells, heading_index, config.resolution)
    min_pixels = max(1, round(config.min_visible_fraction * config.resolution**2))
    visible = visible_sets(out, min_pixels, config.visibility_distance)
    images: dict[str, np.ndarray] = {"rgb": out.rgb}
    if "depth" in config.modalities:
        images["depth"] = np.round(np.clip(out.depth / DEPTH_MAX, 0.0, 1.0) * 255).astype(np.uint8)[..., None]
    if "semantic" in config.modalities:
        images["semantic"] = out.semantic[..., None]
    step = config.grid_step
    objects = [
        SceneObject(
            o.id,
            o.name,
            (round(((o.rect[2] + o.rect[3]) / 2 - 0.5) * step, 4), round(((o.rect[0] + o.rect[1]) / 2 - 0.5) * step, 4)),
        )
        for o in house.objects
    ]
    meta: dict[str, Any] = {
        "dataset": "synthhouse",
        "category": house.category,
        "split": split,
        "seed": seed,
        "generator_version": GENERATOR_VERSION,
        "grid_step": step,
        "success_distance": config.success_distance,
        "visibility_distance": config.visibility_distance,
        "camera_height": config.camera_height,
        "depth_max": DEPTH_MAX,
        "grid_shape": list(house.walls.shape),
        "map": house.ascii_map(),
        "rooms": [{"category": r.category, "bounds": list(r.bounds)} for r in house.rooms],
        "object_rects": {str(o.id): list(o.rect) for o in house.objects},
        "semantic_ids": semantic_ids(),
    }
    return SceneGraph.from_arrays(
        name=name,
        transitions=g["transitions"],
        location=g["location"],
        heading=g["heading"],
        positions=g["positions"],
        images=images,
        visible=visible,
        objects=objects,
        meta=meta,
    )


def make_house_scene(
    seed: int,
    category: str,
    name: str | None = None,
    split: str | None = None,
    n_rooms: int | None = None,
    config: SynthHouseConfig | None = None,
    attempts: int = 8,
) -> SceneGraph:
    """Generate and render one house whose every object has a target view.

    A layout in which some object cannot be seen from any state (rare: hidden behind another one)
    is redrawn from the next sub-seed, deterministically.

    :param seed: the house seed
    :param category: the category of its largest room
    :param attempts: layouts tried before giving up
    """
    config = config or SynthHouseConfig()
    name = name or f"synthhouse_{category}_{seed}"
    for attempt in range(attempts):
        house = generate_house(seed if attempt == 0 else seed * 1000 + attempt, category, n_rooms, config)
        scene = render_house(house, name, config, split, seed)
        if all(len(scene.target_views(o.id)) for o in scene.objects):
            scene.meta["attempt"] = attempt
            return scene
    missing = [o.name for o in scene.objects if not len(scene.target_views(o.id))]
    raise RuntimeError(f"house {name!r} (seed {seed}): objects {missing} have no target view after {attempts} layouts")
