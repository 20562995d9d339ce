"""``sb3-infonav synth``: generate, list and summarise the SynthHouse dataset, remake its task lists."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from sb3_infonav.scenes.synthhouse.dataset import (
    default_dataset_dir,
    definition,
    directory_size,
    generate_dataset,
    load_dataset,
    read_manifest,
    write_default_task_lists,
)
from sb3_infonav.scenes.synthhouse.generator import SynthHouseConfig


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("synth", help="generate and inspect the embedded SynthHouse dataset")
    sub = parser.add_subparsers(dest="synth_command", metavar="ACTION", required=True)
    gen = sub.add_parser("generate", help="generate the dataset (reused when complete)")
    gen.add_argument(
        "--out",
        type=Path,
        default=None,
        help="dataset directory (default: the cache under SB3_INFONAV_DATA or ~/.cache/sb3_infonav)",
    )
    gen.add_argument("--workers", type=int, default=None, help="rendering processes (default: min(4, CPUs))")
    gen.add_argument("--force", action="store_true", help="regenerate even if complete")
    gen.add_argument(
        "--modalities",
        nargs="+",
        default=["rgb"],
        choices=["rgb", "depth", "semantic"],
        help="image modalities to store (default: rgb)",
    )
    gen.add_argument("--quiet", action="store_true", help="no progress bar")
    gen.set_defaults(func=_generate)
    for name, func, text in (("list", _list, "one line per house"), ("stats", _stats, "totals per split, disk size")):
        p = sub.add_parser(name, help=text)
        p.add_argument("--data-dir", type=Path, default=None, help="dataset directory (default: the cache)")
        p.add_argument("--json", type=Path, default=None, help="also write the result as JSON here")
        p.set_defaults(func=func)
    tasks = sub.add_parser("tasks", help="remake the default val/test task lists (envs/synthhouse_tasks_*.json)")
    tasks.add_argument("--data-dir", type=Path, default=None, help="dataset directory (default: the cache)")
    tasks.add_argument("--out", type=Path, default=None, help="write the lists here instead of envs/")
    tasks.set_defaults(func=_tasks)
    return parser


def _generate(args: argparse.Namespace) -> int:
    modalities = tuple(["rgb"] + [m for m in args.modalities if m != "rgb"])
    config = SynthHouseConfig(modalities=modalities)
    out = args.out or default_dataset_dir(config)
    start = time.perf_counter()
    path = generate_dataset(out, config=config, workers=args.workers, progress=not args.quiet, force=args.force)
    manifest = read_manifest(path) or {}
    took = time.perf_counter() - start
    print(f"SynthHouse dataset {manifest.get('dataset_version')} at {path}")
    print(
        f"  {len(manifest.get('houses', []))} houses, {sum(h['num_states'] for h in manifest.get('houses', []))} states, "
        f"{directory_size(path) / 1e6:.0f} MB; generated in {manifest.get('generation_seconds')} s"
        + ("" if took > 1 else " (reused)")
    )
    return 0


def _house_rows(data_dir: Path | None) -> list[dict]:
    goal_classes = definition()["goal_classes"]
    rows = []
    for scene in load_dataset(data_dir):
        classes = set(scene.object_classes())
        entry = goal_classes.get(scene.category, {})
        rows.append(
            {
                "name": scene.name,
                "category": scene.category,
                "split": scene.split,
                "rooms": len(scene.meta.get("rooms", [])),
                "locations": scene.num_locations,
                "states": scene.num_states,
                "objects": len(scene.objects),
                "known": sorted(classes & set(entry.get("known", []))),
                "novel": sorted(classes & set(entry.get("novel", []))),
            }
        )
    return rows


def _list(args: argparse.Namespace) -> int:
    rows = _house_rows(args.data_dir)
    print(f"{'scene':<15}{'category':<13}{'split':<7}{'rooms':>6}{'locs':>6}{'states':>7}{'objs':>6}  goals: known | novel")
    for r in rows:
        print(
            f"{r['name']:<15}{r['category']:<13}{r['split']:<7}{r['rooms']:>6}{r['locations']:>6}{r['states']:>7}{r['objects']:>6}"
            f"  {', '.join(r['known'])} | {', '.join(r['novel'])}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


def _stats(args: argparse.Namespace) -> int:
    root = args.data_dir or default_dataset_dir()
    rows = _house_rows(root)
    manifest = read_manifest(root) or {}
    stats = {
        "dataset_version": manifest.get("dataset_version"),
        "path": str(root),
        "bytes": directory_size(root),
        "generation_seconds": manifest.get("generation_seconds"),
        "splits": {},
    }
    print(
        f"SynthHouse {stats['dataset_version']} at {root}: {stats['bytes'] / 1e6:.0f} MB, "
        f"generated in {stats['generation_seconds']} s"
    )
    print(f"{'split':<7}{'houses':>7}{'rooms':>7}{'states':>8}{'objects':>8}{'goal classes/house':>20}")
    for split in ("train", "val", "test"):
        sel = [r for r in rows if r["split"] == split]
        if not sel:
            continue
        s = {
            "houses": len(sel),
            "rooms": sum(r["rooms"] for r in sel),
            "states": sum(r["states"] for r in sel),
            "objects": sum(r["objects"] for r in sel),
            "goal_classes_per_house": round(sum(len(r["known"]) + len(r["novel"]) for r in sel) / len(sel), 2),
        }
        stats["splits"][split] = s
        print(f"{split:<7}{s['houses']:>7}{s['rooms']:>7}{s['states']:>8}{s['objects']:>8}{s['goal_classes_per_house']:>20}")
    if args.json:
        args.json.write_text(json.dumps(stats, indent=1))
    return 0


def _tasks(args: argparse.Namespace) -> int:
    scenes = load_dataset(args.data_dir)
    for path in write_default_task_lists(scenes, args.out):
        print(f"wrote {path}")
    return 0
