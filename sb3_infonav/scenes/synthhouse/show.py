"""``sb3-infonav show SCENE``: a PNG of what the agent sees in a scene.

Left, the top-down map (walls, the reachable grid, objects with their names, the agent and the
target view); right, the four views of one state, the target image of a goal object, and the
front view's depth and semantic images when the scene has them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sb3_infonav.scenes.scene_graph import SceneGraph


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("show", help="draw a scene: top-down map, the 4 views and a target image (PNG)")
    parser.add_argument("scene", help="a SynthHouse scene name (e.g. SynthHouse1) or a scene cache directory")
    parser.add_argument("--out", type=Path, default=None, help="PNG to write (default: <scene>.png)")
    parser.add_argument("--state", type=int, default=None, help="the state to show (default: the one seeing most objects)")
    parser.add_argument("--goal", default=None, help="goal class of the target image (default: a goal class of the scene)")
    parser.add_argument("--data-dir", type=Path, default=None, help="SynthHouse dataset directory (default: the cache)")
    parser.set_defaults(func=_main)
    return parser


def open_scene(scene: str, data_dir: Path | None = None) -> SceneGraph:
    """A scene by cache directory, or by name in the SynthHouse dataset."""
    path = Path(scene)
    if (path / "meta.json").is_file():
        return SceneGraph.load(path)
    from sb3_infonav.scenes.synthhouse.dataset import default_dataset_dir, generate_dataset

    root = Path(data_dir) if data_dir is not None else default_dataset_dir()
    generate_dataset(root)
    if not (root / scene / "meta.json").is_file():
        names = sorted(p.name for p in root.iterdir() if (p / "meta.json").is_file())
        raise SystemExit(f"no scene {scene!r}: not a scene cache directory, nor a scene of {root} ({', '.join(names)})")
    return SceneGraph.load(root / scene)


def _default_state(scene: SceneGraph) -> int:
    views = np.asarray(scene.views)
    counts = [
        len({int(i) for k in range(4) for i in scene.visible_objects(int(views[s, k]))}) for s in range(scene.num_states)
    ]
    return int(np.argmax(counts))


def _target(scene: SceneGraph, state: int, goal: str | None) -> tuple[int, int] | None:
    """(object id, target view) of a goal object, preferring one not seen from ``state``; of its target
    views the one nearest to 1 m from the object (close enough to fill the image, far enough to show it whole)."""
    from sb3_infonav._data import env_definition

    classes = [goal] if goal else []
    if not classes and scene.meta.get("dataset") == "synthhouse":
        entry = env_definition("synthhouse")["goal_classes"].get(scene.category, {})
        classes = sorted(entry.get("known", [])) + sorted(entry.get("novel", []))
    classes = classes or scene.object_classes()
    seen = {int(i) for k in range(4) for i in scene.visible_objects(int(scene.views[state, k]))}
    candidates = [o for c in classes for o in scene.objects if o.name == c and len(scene.target_views(o.id))]
    if goal and not candidates:
        raise SystemExit(f"scene {scene.name!r} has no target view of class {goal!r}; its classes: {scene.object_classes()}")
    if not candidates:
        return None
    candidates.sort(key=lambda o: o.id in seen)
    obj = candidates[0]
    tvs = scene.target_views(obj.id)
    pos = np.asarray(scene.positions)[np.asarray(scene.location)[tvs]]
    if obj.position is not None:
        tv = int(tvs[np.argmin(np.abs(np.linalg.norm(pos - np.asarray(obj.position), axis=1) - 1.0))])
    else:
        tv = int(tvs[len(tvs) // 2])
    return obj.id, tv


def render_png(scene: SceneGraph, out: Path, state: int | None = None, goal: str | None = None) -> Path:
    """Write the picture of ``scene`` at ``state`` to ``out``.

    :param state: the state shown; the one whose four views see most objects when None
    :param goal: goal class of the target image; a goal class of the scene when None
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    state = _default_state(scene) if state is None else int(state)
    if not 0 <= state < scene.num_states:
        raise SystemExit(f"state must be in 0..{scene.num_states - 1}, got {state}")
    step = scene.grid_step
    fig = plt.figure(figsize=(14, 6.2))
    grid = fig.add_gridspec(2, 5, width_ratios=[1.4, 1.4, 1, 1, 1])
    ax = fig.add_subplot(grid[:, :2])
    pos = np.asarray(scene.positions)
    if "map" in scene.meta:
        rows = scene.meta["map"]
        walls = np.array([[ch == "#" for ch in row] for row in rows])
        img = np.where(walls[..., None], [0.25, 0.25, 0.28], [0.97, 0.97, 0.95])
        ax.imshow(img, extent=(-0.5 * step, (walls.shape[1] - 0.5) * step, (walls.shape[0] - 0.5) * step, -0.5 * step))
    ax.scatter(pos[:, 0], pos[:, 1], s=2, c="#9bb7d4", label="reachable")
    rects = scene.meta.get("object_rects", {})
    cmap = plt.get_cmap("tab20")
    classes = scene.object_classes()
    labels: dict[tuple[float, float], list[str]] = {}  # an appliance on a counter shares its cell: one label
    for obj in scene.objects:
        colour = cmap(classes.index(obj.name) % 20)
        if str(obj.id) in rects:
            r0, r1, c0, c1 = rects[str(obj.id)]
            xy = ((c0 - 0.5) * step, (r0 - 0.5) * step)
            ax.add_patch(Rectangle(xy, (c1 - c0) * step, (r1 - r0) * step, fc=colour, ec="k", lw=0.5, alpha=0.85))
        if obj.position is not None:
            labels.setdefault(tuple(obj.position), []).append(obj.name)
    box = {"boxstyle": "round,pad=0.1", "fc": "white", "alpha": 0.7, "lw": 0}
    for xy, names in labels.items():
        ax.annotate("\n".join(names), xy, fontsize=6.5, ha="center", va="center", bbox=box)
    here = pos[int(scene.location[state])]
    h = np.deg2rad(float(scene.heading[state]))
    ax.annotate(
        "",
        xy=(here[0] + 0.35 * np.sin(h), here[1] - 0.35 * np.cos(h)),
        xytext=tuple(here),
        arrowprops={"arrowstyle": "-|>", "color": "red", "lw": 2},
    )
    target = _target(scene, state, goal)
    if target is not None:
        tpos = pos[int(scene.location[target[1]])]
        ax.plot(*tpos, marker="*", ms=14, color="gold", mec="k", label="target view")
    ax.set_title(f"{scene.name} ({scene.category}, {scene.split}); state {state}", fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower right", fontsize=7)

    def tile(k: int, image: np.ndarray, title: str, cmap_name: str | None = None) -> None:
        a = fig.add_subplot(grid[k // 3, 2 + k % 3])
        a.imshow(image if image.shape[-1] == 3 else image[..., 0], cmap=cmap_name, interpolation="nearest")
        a.set_title(title, fontsize=9)
        a.axis("off")

    rgb = scene.images["rgb"]
    v = scene.views[state]
    tile(0, rgb[v[0]], "view_0 (front)")
    tile(1, rgb[v[1]], "view_1 (+90, right)")
    tile(3, rgb[v[2]], "view_2 (behind)")
    tile(4, rgb[v[3]], "view_3 (+270, left)")
    if target is not None:
        tile(2, rgb[target[1]], f"target: {scene.object(target[0]).name}")
    if "semantic" in scene.images:
        tile(5, scene.images["semantic"][v[0]], "view_0 semantic", "tab20")
    elif "depth" in scene.images:
        tile(5, scene.images["depth"][v[0]], "view_0 depth", "gray")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _main(args: argparse.Namespace) -> int:
    scene = open_scene(args.scene, args.data_dir)
    out = render_png(scene, args.out or Path(f"{scene.name}.png"), args.state, args.goal)
    print(f"wrote {out}")
    return 0
