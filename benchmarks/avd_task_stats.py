"""The authors' five AVD test lists on the real AVD structure: P, path lengths and the oracle's SR.

The scans' structure (``annotations.json``, ``image_structs.mat``) is the real one in
``../shared/data/avd``; the images are 1-pixel stand-ins, which no number here depends on. Each list
is replayed as published (``tasks=avd_test_*.json``, image goals: a stop within 1.0 m and 60 degrees
of the goal image) by the shortest-path oracle.

    python benchmarks/avd_task_stats.py [--data ../shared/data] [--json docs/results/avd_task_stats.json]

P is the paper's difficulty measure: the share of tasks whose geodesic / Euclidean start-goal distance
lies in [1, 1.1] (Savva et al. 2019); the paper states P = 15.0% for its AVD tasks. ``P`` measures to
the nearest place where a stop succeeds (as the evaluation does), ``P img`` to the goal image's own
location. L is the shortest path in actions, the stop included.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

LISTS = ("one", "two", "three", "four", "five")
ROOT = Path(__file__).resolve().parents[1]


def stand_in_dataset(data: Path, dest: Path, scans: list[str]) -> Path:
    """A copy of the real scan structure with a 1-pixel JPEG per annotated image."""
    dest.mkdir(parents=True)
    shutil.copy(data / "avd" / "instance_id_map.txt", dest)
    pixel = np.full((1, 1, 3), 128, np.uint8)
    ok, jpg = cv2.imencode(".jpg", pixel)
    assert ok
    for scan in scans:
        (dest / scan / "jpg_rgb").mkdir(parents=True)
        for f in ("annotations.json", "image_structs.mat"):
            shutil.copy(data / "avd" / scan / f, dest / scan / f)
        for name in json.loads((data / "avd" / scan / "annotations.json").read_text()):
            (dest / scan / "jpg_rgb" / name).write_bytes(jpg.tobytes())
    return dest


def to_goal_image_ratio(env, task) -> float:
    """Geodesic / Euclidean distance from the start's location to the goal image's own location."""
    from sb3_infonav.scenes.oracle import SceneOracle

    scene = env.scene_graph(task.scene)
    loc = np.asarray(scene.location)
    target = loc == loc[task.target_view]
    geo = float(SceneOracle(scene).compute_field(target).geodesic[loc[task.start]])
    pos = np.asarray(scene.positions, dtype=np.float64)
    euclid = float(np.linalg.norm(pos[loc[task.start]] - pos[loc[task.target_view]]))
    return 1.0 if euclid < 1e-9 else geo / euclid


def main(argv: list[str] | None = None) -> dict:
    from sb3_infonav import evaluation as ev
    from sb3_infonav.scenes.avd import convert_avd

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="holds avd/ and tasks/")
    p.add_argument("--json", type=Path, default=None, help="write the numbers here")
    args = p.parse_args(argv)

    paths = [args.data / "tasks" / f"avd_test_{k}.json" for k in LISTS]
    scans = sorted({t["scene"] for path in paths for t in json.loads(path.read_text())})
    report: dict = {"scans": scans, "success": "stop within 1.0 m of the goal image and within 60 degrees of its heading"}
    with tempfile.TemporaryDirectory() as tmp:
        root = stand_in_dataset(args.data, Path(tmp) / "avd", scans)
        out = Path(tmp) / "scenes"
        convert_avd(root, out, scans=scans, resolution=8, progress=False)
        kwargs = {"data_dir": str(out), "split": "test", "targets": "all"}
        env = ev.make_env("InfoNav/AVD-v0", kwargs)
        for k, path in zip(LISTS, paths):
            tasks = ev.read_tasks(path, env)
            result = ev.evaluate("InfoNav/AVD-v0", tasks, ev.OraclePolicy(), kwargs, progress=False)
            s = result.summary
            lengths = np.array([e.shortest_path_length for e in result.episodes])
            ratios = [to_goal_image_ratio(env, t) for t in tasks]
            report[f"avd_test_{k}"] = {
                "n_tasks": len(tasks),
                "p": s["p"],
                "mean_shortest_path_actions": s["mean_shortest_path_length"],
                "median_shortest_path_actions": float(np.median(lengths)),
                "share_shortest_path_at_least_5": float(np.mean(lengths >= 5)),
                "mean_geodesic_distance_m": s["mean_geodesic_distance"],
                "p_to_goal_image": float(np.mean([1.0 - 1e-6 <= r <= 1.1 + 1e-6 for r in ratios])),
                "share_start_in_goal_set": float(np.mean(lengths == 1)),
                "oracle_sr": s["sr"],
                "oracle_spl": s["spl"],
                "tasks_per_scan": {n: sum(t.scene == n for t in tasks) for n in scans},
            }
    head = ("tasks", 6), ("P %", 7), ("P img %", 9), ("mean L", 8), ("median L", 10), ("L>=5 %", 8), ("geo m", 7)
    print(f"{'list':<16}" + "".join(f"{h:>{w}}" for h, w in head) + f"{'oracle SR %':>12}")
    for k in LISTS:
        r = report[f"avd_test_{k}"]
        print(
            f"{'avd_test_' + k:<16}{r['n_tasks']:>6}{100 * r['p']:>7.1f}{100 * r['p_to_goal_image']:>9.1f}"
            f"{r['mean_shortest_path_actions']:>8.2f}"
            f"{r['median_shortest_path_actions']:>10.0f}{100 * r['share_shortest_path_at_least_5']:>8.1f}"
            f"{r['mean_geodesic_distance_m']:>7.2f}{100 * r['oracle_sr']:>12.1f}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
