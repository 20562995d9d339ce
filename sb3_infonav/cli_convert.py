"""``sb3-infonav convert avd``: turn a dataset on disk into scene caches that ``InfoNav/AVD-v0`` reads."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def convert(args: argparse.Namespace) -> int:
    from sb3_infonav._data import data_root
    from sb3_infonav.envs.graph_nav_env import save_tasks
    from sb3_infonav.envs.registration import load_scenes
    from sb3_infonav.scenes.avd import convert_avd, convert_avd_tasks

    out = Path(args.out) if args.out else data_root() / args.dataset
    written = convert_avd(args.root, out, scans=args.scans, resolution=args.resolution, max_difficulty=args.max_difficulty)
    print(f"wrote {len(written)} scene caches to {out}")
    if args.tasks:
        from sb3_infonav.envs.graph_nav_env import load_tasks

        scenes = {s.name: s for s in load_scenes(args.dataset, out)}
        for path in args.tasks:
            raw = json.loads(Path(path).read_text())
            ours = [t for t in raw if t.get("scene") in scenes]
            tasks, dropped = convert_avd_tasks(ours, scenes)
            dest = save_tasks(
                load_tasks(tasks),
                out / "tasks" / Path(path).name,
                source=str(path),
                dropped=dropped,
                other_scenes=len(raw) - len(ours),
            )
            print(
                f"{path}: {len(tasks)} tasks -> {dest} ({dropped} dropped: goal image without an instance or unreachable; "
                f"{len(raw) - len(ours)} on scenes not converted)"
            )
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("convert", help="convert a dataset on disk into scene caches", description=__doc__)
    p.add_argument("dataset", choices=["avd"], help="dataset format (AI2-THOR offline dumps are not supported yet)")
    p.add_argument("root", help="the dataset folder (AVD: holds Home_* scans and instance_id_map.txt)")
    p.add_argument("--out", default=None, help="output folder (default $SB3_INFONAV_DATA/<dataset>)")
    p.add_argument("--scans", nargs="*", default=None, help="scan names (default: all)")
    p.add_argument("--resolution", type=int, default=64, help="image side of the stored views (default 64)")
    p.add_argument("--max-difficulty", type=int, default=5, help="AVD boxes above this difficulty are not visible")
    p.add_argument("--tasks", nargs="*", default=None, help="the authors' task lists to convert (e.g. avd_test_one.json)")
    p.set_defaults(func=convert)
