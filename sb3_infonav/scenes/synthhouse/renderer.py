"""A numpy ray caster for SynthHouse: first-person views of a grid house, no GPU, no OpenGL.

Every image column is one horizontal ray, marched through the grid (Amanatides and Woo's
traversal) until it meets a wall; every object box in a cell the ray crosses is intersected
exactly in 3D per pixel row, and a z-buffer keeps the nearest surface. All rays of a batch of
states advance together, so the cost is a few dozen vectorised steps per batch, not a Python
loop per pixel. The camera is a pinhole with a 90-degree field of view horizontally and
vertically (AI2-THOR's), looking level.

Units inside: horizontal coordinates in grid cells (cell (row, col) spans x in [col, col + 1],
y in [row, row + 1]; the agent stands at the cell centre), heights converted to cells too, so
a pixel's ray height is ``camera + tan * t`` for horizontal depth ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_infonav.scenes.synthhouse.catalogue import Material

#: (dx, dy) of headings 0 (north, -row), 90 (east, +col), 180, 270, as in ``grid_scene_arrays``.
HEADING_DIRS = np.array([(0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0)])
#: Depth is stored as uint8 over this range of metres (paper Appendix, "Input modality").
DEPTH_MAX = 5.0
_BOOK_COLOURS = np.array([(180, 40, 40), (40, 90, 170), (230, 190, 60), (60, 140, 70), (120, 60, 130), (220, 220, 210)])
_SHADE = {"floor": 0.9, "ceiling": 0.97, "x_face": 0.8, "y_face": 1.0, "top": 1.1, "bottom": 0.65}


@dataclass
class HouseGeometry:
    """What the renderer draws, in grid-cell units.

    :param walls: bool (rows, cols): wall cells (opaque, floor to ceiling)
    :param room_of: int (rows, cols): room index of every cell, -1 outside the house
    :param floor_material: per room, an index into ``materials``
    :param wall_material: per room, an index into ``materials`` (a wall shows the colour of the room it faces)
    :param materials: the material table
    :param ceiling_material: index into ``materials`` of the ceiling
    :param boxes: float (N, 6): x0, x1, y0, y1 in cells and z0, z1 in metres
    :param box_material: int (N,): material index of each box
    :param box_instance: int (N,): object instance id of each box, 0 for structure (door frames)
    :param box_semantic: int (N,): value of each box in the semantic modality
    :param step: cell size in metres
    :param camera_height: metres
    :param wall_height: metres (the ceiling)
    :param semantic_structure: semantic values of (ceiling, floor, wall)
    """

    walls: np.ndarray
    room_of: np.ndarray
    floor_material: list[int]
    wall_material: list[int]
    materials: list[Material]
    ceiling_material: int
    boxes: np.ndarray
    box_material: np.ndarray
    box_instance: np.ndarray
    box_semantic: np.ndarray
    step: float
    camera_height: float
    wall_height: float
    semantic_structure: tuple[int, int, int] = (1, 2, 3)


@dataclass
class RenderOutput:
    """Per-pixel buffers of rendered views, (S, H, W, ...) with rows top to bottom.

    :param rgb: uint8 (S, H, W, 3)
    :param depth: float32 (S, H, W): depth along the view axis in metres
    :param distance: float32 (S, H, W): horizontal distance from the camera to the surface seen, metres
    :param instance: int32 (S, H, W): object instance id, 0 for structure
    :param semantic: uint8 (S, H, W): class value (see :func:`~sb3_infonav.scenes.synthhouse.catalogue.semantic_ids`)
    """

    rgb: np.ndarray
    depth: np.ndarray
    distance: np.ndarray
    instance: np.ndarray
    semantic: np.ndarray


def _hash(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.modf(np.abs(np.sin(i * 12.9898 + j * 78.233) * 43758.5453))[0]


def texture_mix(material: Material, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The weight of ``colour2`` at face coordinates (u, v) in metres, in [0, 1]."""
    su, sv = material.scale
    fu, fv = u / su, v / sv
    kind = material.texture
    if kind == "solid":
        return np.zeros_like(u)
    if kind == "stripes_u":
        return np.floor(fu) % 2
    if kind == "stripes_v":
        return np.floor(fv) % 2
    if kind == "checker":
        return (np.floor(fu) + np.floor(fv)) % 2
    if kind == "dots":
        return (((fu % 1.0) - 0.5) ** 2 + ((fv % 1.0) - 0.5) ** 2 < 0.1).astype(u.dtype)
    if kind == "grid":
        return (((fu % 1.0) < 0.08) | ((fv % 1.0) < 0.08)).astype(u.dtype)
    if kind == "grain":
        return 0.5 + 0.5 * np.sin(2 * np.pi * fu + 1.5 * np.sin(2 * np.pi * fv))
    if kind == "noise":
        return _hash(np.floor(fu), np.floor(fv))
    if kind == "gradient":
        return fv % 1.0
    if kind == "books":  # shelf boards; the book colours are drawn by :func:`_shade_pixels`
        return ((fv % 1.0) < 0.1).astype(u.dtype)
    raise ValueError(f"unknown texture {kind!r}")


def _shade_pixels(materials: list[Material], mat: np.ndarray, u: np.ndarray, v: np.ndarray, shade: np.ndarray) -> np.ndarray:
    """Final colours of pixels given their material, face coordinates and shading (all 1-D)."""
    out = np.empty((len(mat), 3), dtype=np.float32)
    for m in np.unique(mat).tolist():
        sel = np.flatnonzero(mat == m)
        material = materials[m]
        w = texture_mix(material, u[sel], v[sel])[:, None]
        c1, c2 = np.array(material.colour, np.float32), np.array(material.colour2, np.float32)
        colour = c1 + (c2 - c1) * w
        if material.texture == "books":
            book = _BOOK_COLOURS[
                (_hash(np.floor(u[sel] / material.scale[0]), np.floor(v[sel] / material.scale[1])) * 6).astype(int)
            ]
            colour = np.where(w > 0, c1, book)
        out[sel] = colour * shade[sel, None]
    return np.clip(out, 0, 255)


def render_views(
    geom: HouseGeometry, cells: np.ndarray, headings: np.ndarray, resolution: int = 64, batch: int = 96
) -> RenderOutput:
    """Render the front view of agents standing at grid cells with 90-degree headings.

    :param geom: the house
    :param cells: int (S, 2): (row, col) of each camera
    :param headings: int (S,): heading index 0..3 (0 north, 1 east, 2 south, 3 west)
    :param resolution: image side in pixels (width = height)
    :param batch: states rendered together (bounds memory: about 2 MB per state at 64 pixels)
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    headings = np.asarray(headings, dtype=np.int64).reshape(-1)
    if len(cells) != len(headings):
        raise ValueError(f"cells ({len(cells)}) and headings ({len(headings)}) must have the same length")
    n, res = len(cells), int(resolution)
    out = RenderOutput(
        rgb=np.empty((n, res, res, 3), np.uint8),
        depth=np.empty((n, res, res), np.float32),
        distance=np.empty((n, res, res), np.float32),
        instance=np.empty((n, res, res), np.int32),
        semantic=np.empty((n, res, res), np.uint8),
    )
    for lo in range(0, n, batch):
        hi = min(n, lo + batch)
        part = _render_batch(geom, cells[lo:hi], headings[lo:hi], res)
        for key, value in part.items():
            getattr(out, key)[lo:hi] = value
    return out


def _render_batch(geom: HouseGeometry, cells: np.ndarray, headings: np.ndarray, res: int) -> dict[str, np.ndarray]:
    rows, cols = geom.walls.shape
    step = geom.step
    cam = geom.camera_height / step
    ceiling = geom.wall_height / step
    s = len(cells)
    # one ray per (state, column): origin at the cell centre, direction forward + a * right
    a = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    fwd = HEADING_DIRS[headings]
    right = np.stack([-fwd[:, 1], fwd[:, 0]], axis=1)
    dx = (fwd[:, None, 0] + a[None, :] * right[:, None, 0]).reshape(-1)
    dy = (fwd[:, None, 1] + a[None, :] * right[:, None, 1]).reshape(-1)
    ox = np.repeat(cells[:, 1] + 0.5, res).astype(np.float64)
    oy = np.repeat(cells[:, 0] + 0.5, res).astype(np.float64)
    lateral = np.tile(np.sqrt(1.0 + a * a), s)  # horizontal distance per unit of depth
    r = len(dx)
    # per-row tangent of the vertical angle, top row first
    tv = (res / 2.0 - (np.arange(res) + 0.5)) / (res / 2.0)

    # ---------------------------------------------------------------- grid traversal
    cx, cy = np.floor(ox).astype(np.int64), np.floor(oy).astype(np.int64)
    sx, sy = np.sign(dx).astype(np.int64), np.sign(dy).astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        tdx = np.where(dx != 0, np.abs(1.0 / dx), np.inf)
        tdy = np.where(dy != 0, np.abs(1.0 / dy), np.inf)
        tmx = np.where(dx != 0, (cx + (sx > 0) - ox) / dx, np.inf)
        tmy = np.where(dy != 0, (cy + (sy > 0) - oy) / dy, np.inf)
    t_in = np.zeros(r)
    t_wall = np.full(r, np.inf)
    wall_xface = np.zeros(r, bool)
    wall_room = np.zeros(r, np.int64)
    has_box = np.zeros(rows * cols, bool)
    cell_ptr, cell_box = _cell_boxes(geom)
    has_box[:] = np.diff(cell_ptr) > 0
    hit_ray, hit_cell, hit_in, hit_out = [], [], [], []
    active = np.arange(r)
    for _ in range(rows + cols + 2):
        if not len(active):
            break
        i = active
        cell = cy[i] * cols + cx[i]
        xstep = tmx[i] <= tmy[i]
        t_out = np.where(xstep, tmx[i], tmy[i])
        boxed = has_box[cell]
        if boxed.any():
            hit_ray.append(i[boxed])
            hit_cell.append(cell[boxed])
            hit_in.append(t_in[i][boxed])
            hit_out.append(t_out[boxed])
        prev_room = geom.room_of[cy[i], cx[i]]
        cx[i] += np.where(xstep, sx[i], 0)
        cy[i] += np.where(xstep, 0, sy[i])
        tmx[i] += np.where(xstep, tdx[i], 0.0)
        tmy[i] += np.where(xstep, 0.0, tdy[i])
        t_in[i] = t_out
        outside = (cx[i] < 0) | (cx[i] >= cols) | (cy[i] < 0) | (cy[i] >= rows)
        blocked = outside | geom.walls[np.clip(cy[i], 0, rows - 1), np.clip(cx[i], 0, cols - 1)]
        done = i[blocked]
        t_wall[done] = t_out[blocked]
        wall_xface[done] = xstep[blocked]
        wall_room[done] = prev_room[blocked]
        active = i[~blocked]

    # ---------------------------------------------------------------- floor, ceiling and walls
    with np.errstate(divide="ignore"):
        t_plane = np.where(tv < 0, -cam / tv, (ceiling - cam) / tv)  # (H,)
    t_plane = np.broadcast_to(t_plane, (r, res))
    tw = t_wall[:, None]
    height_at_wall = cam + tv[None, :] * tw
    is_wall = (height_at_wall >= 0) & (height_at_wall <= ceiling)
    depth = np.where(is_wall, tw, t_plane)
    px = ox[:, None] + dx[:, None] * depth
    py = oy[:, None] + dy[:, None] * depth
    room = geom.room_of[
        np.clip(np.floor(py).astype(np.int64), 0, rows - 1), np.clip(np.floor(px).astype(np.int64), 0, cols - 1)
    ]
    room = np.where(room < 0, wall_room[:, None], room)
    floor_mat = np.asarray(geom.floor_material, np.int64)[np.maximum(room, 0)]
    wall_mat = np.asarray(geom.wall_material, np.int64)[np.maximum(wall_room, 0)]
    ceiling_mat = geom.ceiling_material
    up = np.broadcast_to(tv > 0, (r, res))
    mat = np.where(is_wall, wall_mat[:, None], np.where(up, ceiling_mat, floor_mat))
    wall_u = np.where(wall_xface[:, None], py, px)
    u = np.where(is_wall, wall_u, px) * step
    v = np.where(is_wall, height_at_wall, py) * step
    shade = np.where(
        is_wall,
        np.where(wall_xface[:, None], _SHADE["x_face"], _SHADE["y_face"]),
        np.where(up, _SHADE["ceiling"], _SHADE["floor"]),
    )
    ids = np.zeros((r, res), np.int32)
    c_sem, f_sem, w_sem = geom.semantic_structure
    sem = np.where(is_wall, w_sem, np.where(up, c_sem, f_sem)).astype(np.uint8)
    depth = depth.copy()

    # ---------------------------------------------------------------- object boxes, z-buffered
    if hit_ray:
        h_ray, h_cell = np.concatenate(hit_ray), np.concatenate(hit_cell)
        h_in, h_out = np.concatenate(hit_in), np.concatenate(hit_out)
        counts = cell_ptr[h_cell + 1] - cell_ptr[h_cell]
        rep = np.repeat(np.arange(len(h_ray)), counts)
        first = np.repeat(cell_ptr[h_cell] - np.cumsum(counts) + counts, counts)
        box = cell_box[first + np.arange(len(rep))]
        ray = h_ray[rep]
        b = geom.boxes[box]
        tn, tf, xface = _slab(ox[ray], oy[ray], dx[ray], dy[ray], b[:, 0], b[:, 1], b[:, 2], b[:, 3])
        tn0 = np.maximum(tn, 0.0)
        ok = (tf > tn0) & (tn0 >= h_in[rep] - 1e-9) & (tn0 <= h_out[rep] + 1e-9) & (tn0 < t_wall[ray])
        ray, box, tn0, tf, xface = ray[ok], box[ok], tn0[ok], tf[ok], xface[ok]
        # one ray at most once per pass, so that the z-test of a pass has no write conflicts
        order = np.argsort(ray, kind="stable")
        ray, box, tn0, tf, xface = ray[order], box[order], tn0[order], tf[order], xface[order]
        start = np.flatnonzero(np.r_[True, ray[1:] != ray[:-1]])
        rank = np.arange(len(ray)) - np.repeat(start, np.diff(np.r_[start, len(ray)]))
        z0 = geom.boxes[box, 4] / step
        z1 = geom.boxes[box, 5] / step
        for k in range(int(rank.max()) + 1 if len(rank) else 0):
            sel = np.flatnonzero(rank == k)
            rr = ray[sel]
            lo, hi = _height_interval(tv, z0[sel], z1[sel], cam)
            t_enter = np.maximum(tn0[sel, None], lo)
            t_exit = np.minimum(tf[sel, None], hi)
            cur = depth[rr]
            hit = (t_enter <= t_exit) & (t_enter > 1e-6) & (t_enter < cur)
            if not hit.any():
                continue
            vertical = t_enter <= tn0[sel, None] + 1e-9
            hx = ox[rr, None] + dx[rr, None] * t_enter
            hy = oy[rr, None] + dy[rr, None] * t_enter
            hz = cam + tv[None, :] * t_enter
            xf = xface[sel, None]
            bu = np.where(vertical, np.where(xf, hy, hx), hx) * step
            bv = np.where(vertical, hz, hy) * step
            bshade = np.where(
                vertical,
                np.where(xf, _SHADE["x_face"], _SHADE["y_face"]),
                np.where(tv[None, :] < 0, _SHADE["top"], _SHADE["bottom"]),
            )
            bm = geom.box_material[box[sel]][:, None]
            depth[rr] = np.where(hit, t_enter, cur)
            mat[rr] = np.where(hit, bm, mat[rr])
            u[rr] = np.where(hit, bu, u[rr])
            v[rr] = np.where(hit, bv, v[rr])
            shade[rr] = np.where(hit, bshade, shade[rr])
            ids[rr] = np.where(hit, geom.box_instance[box[sel]][:, None], ids[rr])
            sem[rr] = np.where(hit, geom.box_semantic[box[sel]][:, None], sem[rr])

    distance = depth * lateral[:, None] * step
    shade = shade * (1.0 - 0.06 * np.minimum(distance, 6.0))
    colour = _shade_pixels(geom.materials, mat.reshape(-1), u.reshape(-1), v.reshape(-1), shade.reshape(-1))

    # (state * W + column, row) -> (state, row, column)
    def image(x: np.ndarray) -> np.ndarray:
        return np.swapaxes(x.reshape(s, res, res, *x.shape[2:]), 1, 2)

    return {
        "rgb": image(colour.reshape(r, res, 3)).astype(np.uint8),
        "depth": image(depth * step).astype(np.float32),
        "distance": image(distance).astype(np.float32),
        "instance": image(ids),
        "semantic": image(sem),
    }


def _cell_boxes(geom: HouseGeometry) -> tuple[np.ndarray, np.ndarray]:
    """CSR table: flat cell index -> ids of the boxes whose footprint overlaps that cell."""
    rows, cols = geom.walls.shape
    pairs = []
    for i, (x0, x1, y0, y1, _, _) in enumerate(geom.boxes.tolist()):
        c0, c1 = int(np.floor(x0 + 1e-9)), int(np.ceil(x1 - 1e-9))
        r0, r1 = int(np.floor(y0 + 1e-9)), int(np.ceil(y1 - 1e-9))
        for rr in range(max(r0, 0), min(r1, rows)):
            for cc in range(max(c0, 0), min(c1, cols)):
                pairs.append((rr * cols + cc, i))
    pairs_arr = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    ptr = np.zeros(rows * cols + 1, np.int64)
    np.add.at(ptr, pairs_arr[:, 0] + 1, 1)
    return np.cumsum(ptr), pairs_arr[:, 1]


def _slab(ox, oy, dx, dy, x0, x1, y0, y1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray/rectangle intersection: entry and exit depth, and whether the entry is through an x-face."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = np.where(dx != 0, 1.0 / dx, np.inf)
        inv_y = np.where(dy != 0, 1.0 / dy, np.inf)
        ax, bx = (x0 - ox) * inv_x, (x1 - ox) * inv_x
        ay, by = (y0 - oy) * inv_y, (y1 - oy) * inv_y
    # a ray parallel to a slab is inside it for all t or for none
    inside_x = (ox >= x0) & (ox <= x1)
    inside_y = (oy >= y0) & (oy <= y1)
    txn = np.where(dx != 0, np.minimum(ax, bx), np.where(inside_x, -np.inf, np.inf))
    txf = np.where(dx != 0, np.maximum(ax, bx), np.where(inside_x, np.inf, -np.inf))
    tyn = np.where(dy != 0, np.minimum(ay, by), np.where(inside_y, -np.inf, np.inf))
    tyf = np.where(dy != 0, np.maximum(ay, by), np.where(inside_y, np.inf, -np.inf))
    return np.maximum(txn, tyn), np.minimum(txf, tyf), txn >= tyn


def _height_interval(tv: np.ndarray, z0: np.ndarray, z1: np.ndarray, cam: float) -> tuple[np.ndarray, np.ndarray]:
    """Per (box, row): the horizontal depths at which the pixel ray is between the box's bottom and top."""
    t = tv[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (z0[:, None] - cam) / t, (z1[:, None] - cam) / t
    lo = np.where(t > 0, a, np.where(t < 0, b, -np.inf))
    hi = np.where(t > 0, b, np.where(t < 0, a, np.inf))
    level = (z0[:, None] <= cam) & (z1[:, None] >= cam)
    lo = np.where(t == 0, np.where(level, -np.inf, np.inf), lo)
    hi = np.where(t == 0, np.where(level, np.inf, -np.inf), hi)
    return lo, hi


def visible_sets(out: RenderOutput, min_pixels: int, max_distance: float) -> list[list[int]]:
    """Per state, the ids of the objects in its front view: at least ``min_pixels`` pixels of the object
    in the id buffer, the nearest of them within ``max_distance`` metres (AI2-THOR's visibility distance).
    """
    s = len(out.instance)
    ids = out.instance.reshape(s, -1)
    dist = out.distance.reshape(s, -1)
    state, pix = np.nonzero(ids > 0)
    if not len(state):
        return [[] for _ in range(s)]
    obj = ids[state, pix].astype(np.int64)
    d = dist[state, pix]
    key = state * (int(obj.max()) + 1) + obj
    order = np.lexsort((d, key))
    key, d = key[order], d[order]
    first = np.r_[True, key[1:] != key[:-1]]
    uniq, counts = np.unique(key, return_counts=True)
    nearest = d[first]
    keep = (counts >= min_pixels) & (nearest <= max_distance + 1e-6)
    visible: list[list[int]] = [[] for _ in range(s)]
    m = int(obj.max()) + 1
    for k in uniq[keep].tolist():
        visible[k // m].append(k % m)
    return visible
