"""``sb3-infonav convert avd|thor``: turn a dataset on disk into the scene caches that ``InfoNav/AVD-v0``
and ``InfoNav/THOR-v0`` read.

- ``avd ROOT``: Active Vision Dataset scans (``annotations.json``, ``image_structs.mat``, ``jpg_rgb/``,
  optionally ``high_res_depth/``) under ROOT with its ``instance_id_map.txt``.
- ``thor ROOT``: AI2-THOR offline dumps under ROOT: SAVN-style scene folders (``FloorPlan*/graph.json``,
  ``grid.json``, ``images.hdf5``, ``visible_object_map.json`` or ``metadata.json``) or Zhu et al. 2017
  ``*.h5`` files. Needs h5py (``pip install sb3-infonav[thor]``).

A bad input stops the conversion with one message naming the file and the entry, and leaves the
output folder as it was.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: the fields of the authors' published task lists, per dataset
AUTHORS_FIELDS = {
    "avd": ("scene", "start_image", "goal_image"),
    "thor": ("world", "st_position", "st_rotation", "ed_position", "ed_rotation", "goalname"),
}


def _fail(msg: str) -> SystemExit:
    return SystemExit(f"sb3-infonav convert: error: {msg}")


def convert(args: argparse.Namespace) -> int:
    from sb3_infonav._data import data_root
    from sb3_infonav.scenes.scene_graph import SceneCacheError

    out = Path(args.out) if args.out else data_root() / args.dataset
    # the task lists are read first: a damaged one is reported before any scene is written
    lists = []
    for path in args.tasks or []:
        try:
            raw = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise _fail(f"task list {path} does not exist") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise _fail(f"task list {path} is not valid JSON ({e})") from None
        if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
            raise _fail(f"task list {path}: expected a list of task objects, as the authors publish them")
        fields = AUTHORS_FIELDS[args.dataset]
        for i, t in enumerate(raw):
            if any(k not in t for k in fields):
                raise _fail(f"task list {path}: entry {i} is not one of the authors' {args.dataset} tasks {fields}: {t}")
        lists.append((Path(path), raw))
    try:
        if args.dataset == "avd":
            from sb3_infonav.scenes.avd import convert_avd

            written = convert_avd(
                args.root,
                out,
                scans=args.scans,
                resolution=args.resolution,
                max_difficulty=args.max_difficulty,
                depth=args.depth,
            )
        else:
            from sb3_infonav.scenes.thor import convert_thor

            written = convert_thor(args.root, out, scenes=args.scans, resolution=args.resolution)
        print(f"wrote {len(written)} scene caches to {out}")
        for path, raw in lists:
            _convert_tasks(args, out, path, raw)
    except (FileNotFoundError, ValueError, SceneCacheError, ImportError, OSError) as e:
        raise _fail(str(e)) from None
    return 0


def _convert_tasks(args: argparse.Namespace, out: Path, path: Path, raw: list) -> None:
    """One of the authors' task lists as NavTask dicts under ``out/tasks/``, for the converted scenes."""
    from sb3_infonav.envs.registration import load_scenes
    from sb3_infonav.scenes.tasks import load_tasks, save_tasks, task_from_entry

    scenes = {s.name: s for s in load_scenes(args.dataset, out)}
    key = AUTHORS_FIELDS[args.dataset][0]
    ours = []
    for i, t in enumerate(raw):
        if t[key] in scenes:
            try:
                ours.append((t, task_from_entry(t, scenes)))
            except (ValueError, KeyError, TypeError) as e:
                raise ValueError(f"task list {path}: entry {i}: {e}") from None
    if args.dataset == "avd":
        from sb3_infonav.scenes.avd import convert_avd_tasks

        tasks, dropped = convert_avd_tasks([t for t, _ in ours], scenes, goal=args.task_goal)
    else:
        tasks, dropped = [task.to_dict() for _, task in ours], 0
    dest = save_tasks(
        load_tasks(tasks),
        out / "tasks" / f"{path.stem}.json",
        source=str(path),
        goal=args.task_goal if args.dataset == "avd" else "object",
        dropped=dropped,
        other_scenes=len(raw) - len(ours),
    )
    why = " (goal image without an instance, or unreachable)" if dropped else ""
    print(f"{path}: {len(tasks)} tasks -> {dest}; {dropped} dropped{why}; {len(raw) - len(ours)} on scenes not converted")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "convert",
        help="convert a dataset on disk into scene caches",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", choices=["avd", "thor"], help="dataset format")
    p.add_argument("root", help="the dataset folder (AVD: Home_* scans and instance_id_map.txt; THOR: FloorPlan* or *.h5)")
    p.add_argument("--out", default=None, help="output folder (default $SB3_INFONAV_DATA/<dataset>)")
    p.add_argument("--scans", nargs="*", default=None, help="scan or scene names (default: all)")
    p.add_argument("--resolution", type=int, default=64, help="image side of the stored views (default 64)")
    p.add_argument("--max-difficulty", type=int, default=5, help="AVD boxes above this difficulty are not visible")
    p.add_argument(
        "--depth",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="AVD: read high_res_depth/ as the depth modality (default: where the folder exists)",
    )
    p.add_argument(
        "--tasks",
        nargs="*",
        default=None,
        help="the authors' task lists to convert (avd_test_one.json, thor_cross_scene_testpath1.json, ...); "
        "`tasks=` also reads them as they are",
    )
    p.add_argument(
        "--task-goal",
        choices=["image", "object"],
        default="image",
        help="AVD tasks: reach the goal image's place (the authors' evaluation, default) or its most prominent object",
    )
    p.set_defaults(func=convert)
