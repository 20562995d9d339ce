"""A small hand-made scene for tests, examples and smoke runs.

Three rooms joined by doorways on a 0.5 m grid, walls that block moves, two goal objects
(``Fridge``, ``Television``) and a distractor (``Chair``). Images are simple drawings: the upper
half is coloured by heading, the lower half by location, and each visible object is a coloured
box whose size and place follow its distance and bearing, so every state looks different and the
target image tells the goal object.
"""

from __future__ import annotations

import colorsys

import numpy as np

from sb3_infonav.scenes.scene_graph import SceneGraph, SceneObject, grid_scene_arrays

TEST_MAP = (
    "...#.....",
    ".A.#.....",
    ".........",
    "...#...B.",
    "##.###.##",
    ".........",
    "..C......",
)
TEST_OBJECTS = {"A": (1, "Fridge", (230, 40, 40)), "B": (2, "Television", (40, 40, 230)), "C": (3, "Chair", (40, 200, 40))}


def _line_of_sight(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """No blocked cell strictly between cells ``a`` and ``b`` (sampled along the segment)."""
    n = 4 * max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    for t in np.linspace(0.0, 1.0, n + 1)[1:-1]:
        r, c = round(a[0] + t * (b[0] - a[0])), round(a[1] + t * (b[1] - a[1]))
        if (r, c) not in (a, b) and blocked[r, c]:
            return False
    return True


def make_test_scene(
    resolution: int = 64,
    name: str = "testhouse",
    split: str = "train",
    category: str = "kitchen",
    grid_step: float = 0.5,
    visibility_distance: float = 1.5,
    success_distance: float = 0.5,
    layout: tuple[str, ...] = TEST_MAP,
) -> SceneGraph:
    """Build the test scene in memory.

    :param resolution: image side in pixels
    :param layout: rows of the map: ``.`` free, ``#`` wall, a letter of :data:`TEST_OBJECTS` an object (blocks its cell)
    """
    grid = np.array([list(row) for row in layout])
    blocked = grid != "."
    g = grid_scene_arrays(~blocked, grid_step)
    cells, heading = g["cells"], g["heading"]
    objects, obj_cells, colours = [], {}, {}
    for letter, (oid, cls, colour) in TEST_OBJECTS.items():
        where = np.argwhere(grid == letter)
        if len(where):
            r, c = (int(v) for v in where[0])
            objects.append(SceneObject(oid, cls, (c * grid_step, r * grid_step)))
            obj_cells[oid], colours[oid] = (r, c), colour
    n_states = len(heading)
    images = np.empty((n_states, resolution, resolution, 3), dtype=np.uint8)
    visible: list[list[int]] = []
    half = resolution // 2
    for s in range(n_states):
        loc = s // 4
        r0, c0 = (int(v) for v in cells[loc])
        hi = int(heading[s] // 90)
        sky = np.array(colorsys.hsv_to_rgb(hi / 4.0, 0.35, 0.9)) * 255
        floor = np.array(colorsys.hsv_to_rgb((loc * 0.618034) % 1.0, 0.6, 0.55)) * 255
        img = images[s]
        img[:half] = sky.astype(np.uint8)
        img[half:] = floor.astype(np.uint8)
        img[half:, :: max(1, resolution // (2 + loc % 7))] //= 2  # location texture
        fwd = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)][hi], dtype=float)
        right = np.array([fwd[1], -fwd[0]]) * -1.0  # 90 deg clockwise of forward, (drow, dcol)
        seen = []
        for oid, (r, c) in obj_cells.items():
            v = np.array([r - r0, c - c0], dtype=float)
            depth, lateral = float(v @ fwd), float(v @ right)
            dist = float(np.hypot(*v)) * grid_step
            # 90-degree field of view: |lateral| <= depth; AI2-THOR-style visibility distance
            if depth <= 0 or abs(lateral) > depth or dist > visibility_distance + 1e-6:
                continue
            if not _line_of_sight(blocked, (r0, c0), (r, c)):
                continue
            seen.append(oid)
            size = int(resolution * 0.45 / depth)
            cx = int(half + lateral / depth * half)
            x0, x1 = max(0, cx - size // 2), min(resolution, cx + size // 2 + 1)
            y0, y1 = max(0, half - size // 2), min(resolution, half + size)
            img[y0:y1, x0:x1] = colours[oid]
        visible.append(seen)
    return SceneGraph.from_arrays(
        name=name,
        transitions=g["transitions"],
        location=g["location"],
        heading=heading,
        positions=g["positions"],
        images={"rgb": images},
        visible=visible,
        objects=objects,
        meta={
            "dataset": "test",
            "category": category,
            "split": split,
            "grid_step": grid_step,
            "success_distance": success_distance,
            "visibility_distance": visibility_distance,
            "grid_shape": list(grid.shape),
        },
    )
