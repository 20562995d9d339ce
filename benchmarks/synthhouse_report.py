"""SynthHouse report (issue 3): is the default dataset cheap to build, visual, and as hard as AI2-THOR's?

Prints, and writes as JSON with ``--json``:

1. generation: the whole default dataset generated from scratch into a temporary directory
   (time, states, disk size);
2. visual distinctness of target images: distances between pairs of target images of the same
   object, of the same class in other houses, and of other classes, over the evaluation houses;
3. difficulty of the default val/test task lists, as the authors' AI2-THOR lists are described
   (mean start-target distance, mean shortest path in actions with the stop, share with L >= 5),
   with the distribution of shortest paths and P (geodesic/Euclidean in [1, 1.1], PROTOCOL.md);
4. success of the oracle (shortest-path policy) and of a uniformly random policy on those tasks.

Usage: ``python benchmarks/synthhouse_report.py [--skip-generation] [--json report.json]``
"""

from __future__ import annotations

import argparse
import glob
import json
import shutil
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sb3_infonav  # noqa: F401  (registers the env ids)
from sb3_infonav._data import data_root
from sb3_infonav.scenes.scene_graph import grid_scene_arrays
from sb3_infonav.scenes.synthhouse.dataset import (
    EVAL_SPLITS,
    TARGETS,
    dataset_version,
    definition,
    directory_size,
    generate_dataset,
    house_specs,
    read_manifest,
)
from sb3_infonav.scenes.synthhouse.generator import SynthHouseConfig, generate_house, house_geometry
from sb3_infonav.scenes.synthhouse.renderer import render_views

TASKS_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "tasks"
L_BINS = (1, 5, 10, 15, 20, 30, 101)


def generation(workers: int | None) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="synthhouse-report-", dir=data_root()))
    try:
        start = time.perf_counter()
        out = generate_dataset(tmp / "data", workers=workers, progress=True)
        seconds = time.perf_counter() - start
        manifest = read_manifest(out)
        return {
            "seconds": round(seconds, 1),
            "houses": len(manifest["houses"]),
            "states": sum(h["num_states"] for h in manifest["houses"]),
            "bytes": directory_size(out),
            "dataset_version": manifest["dataset_version"],
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _histograms(images: np.ndarray, masks: np.ndarray | None = None) -> np.ndarray:
    """Colour histograms (8 levels per channel) of whole images, or of the masked pixels."""
    q = (images // 32).astype(np.int64)
    code = q[..., 0] * 64 + q[..., 1] * 8 + q[..., 2]
    if masks is None:
        h = np.stack([np.bincount(c.ravel(), minlength=512) for c in code])
    else:
        h = np.stack([np.bincount(c[m].ravel(), minlength=512) for c, m in zip(code, masks)])
    h = h.astype(np.float64)
    return h / np.maximum(h.sum(1, keepdims=True), 1)


def distinctness(pairs: int = 200_000, seed: int = 0) -> dict:
    """Distances between target images over the val and test houses, re-rendered for their object masks."""
    config = SynthHouseConfig()
    goals = definition()["goal_classes"]
    house, obj, cls, images, masks = [], [], [], [], []
    min_pixels = round(config.min_visible_fraction * config.resolution**2)
    specs = [s for s in house_specs() if s.split in EVAL_SPLITS]
    for i, spec in enumerate(specs):
        h = generate_house(spec.seed, spec.category, config=config)
        g = grid_scene_arrays(h.reachable, config.grid_step)
        out = render_views(house_geometry(h, config), g["cells"][g["location"]], (g["heading"] // 90).astype(int))
        names = {o.id: o.name for o in h.objects}
        wanted = set(goals[spec.category]["known"] + goals[spec.category]["novel"])
        for s in range(len(out.rgb)):
            ids, counts = np.unique(out.instance[s][out.instance[s] > 0], return_counts=True)
            for oid, n in zip(ids.tolist(), counts.tolist()):
                m = out.instance[s] == oid
                # a target view: the goal object visible as the dataset defines it
                if names[oid] in wanted and n >= min_pixels and out.distance[s][m].min() <= config.visibility_distance:
                    house.append(i)
                    obj.append(oid)
                    cls.append(names[oid])
                    images.append(out.rgb[s])
                    masks.append(m)
    house_a, obj_a, cls_a = np.array(house), np.array(obj), np.array(cls)
    imgs, msk = np.stack(images), np.stack(masks)
    whole, objects = _histograms(imgs), _histograms(imgs, msk)
    pixels = imgs.astype(np.float32)
    rng = np.random.default_rng(seed)
    a, b = rng.integers(len(imgs), size=pairs), rng.integers(len(imgs), size=pairs)
    keep = a != b
    a, b = a[keep], b[keep]
    same_house, same_class = house_a[a] == house_a[b], cls_a[a] == cls_a[b]
    groups = {
        "same object": same_house & (obj_a[a] == obj_a[b]),
        "same class, other house": same_class & ~same_house,
        "other class, same house": ~same_class & same_house,
        "other class, other house": ~same_class & ~same_house,
    }
    d_obj = 0.5 * np.abs(objects[a] - objects[b]).sum(1)
    d_whole = 0.5 * np.abs(whole[a] - whole[b]).sum(1)
    sub = np.arange(min(len(a), 20_000))
    d_pix = np.abs(pixels[a[sub]] - pixels[b[sub]]).mean((1, 2, 3))
    result = {"target_views": len(imgs), "houses": len(specs), "groups": {}}
    for name, m in groups.items():
        result["groups"][name] = {
            "pairs": int(m.sum()),
            "object_histogram_distance": round(float(d_obj[m].mean()), 3),
            "image_histogram_distance": round(float(d_whole[m].mean()), 3),
            "mean_abs_pixel_difference": round(float(d_pix[m[sub]].mean()), 1),
        }
    # recognition: the class of a test-house target image by its nearest val-house target image (object colours)
    split_of = {i: s.split for i, s in enumerate(specs)}
    cat_of = {i: s.category for i, s in enumerate(specs)}
    test = np.flatnonzero([split_of[h] == "test" for h in house])
    val = np.flatnonzero([split_of[h] == "val" for h in house])
    correct, chance = [], []
    for q in rng.choice(test, size=min(2000, len(test)), replace=False):
        g = val[[cat_of[house_a[v]] == cat_of[house_a[q]] for v in val]]
        d = 0.5 * np.abs(objects[g] - objects[q]).sum(1)
        correct.append(cls_a[g[np.argmin(d)]] == cls_a[q])
        chance.append(1.0 / len(set(cls_a[g])))
    result["nearest_neighbour_class_accuracy"] = round(float(np.mean(correct)), 3)
    result["chance"] = round(float(np.mean(chance)), 3)
    return result


def difficulty_and_policies(random_episodes: int, seed: int = 0) -> dict:
    results = {}
    for split in EVAL_SPLITS:
        for targets in TARGETS:
            env = gym.make("InfoNav/SynthHouse-v0", split=split, targets=targets).unwrapped
            n = len(env.task_list)
            euclid_target, geo, euclid, lengths = [], [], [], []
            oracle_success, oracle_spl = [], []
            for i in range(n):
                _, info = env.reset(options={"task_index": i})
                task, scene = env.task, env.scene
                pos, loc = np.asarray(scene.positions), np.asarray(scene.location)
                euclid_target.append(float(np.linalg.norm(pos[loc[task.start]] - pos[loc[task.target_view]])))
                geo.append(info["geodesic_distance"])
                euclid.append(info["euclidean_distance"])
                lengths.append(info["shortest_path_length"])
                done = False
                while not done:
                    _, _, term, trunc, step_info = env.step(env.oracle_action())
                    done = term or trunc
                oracle_success.append(step_info["is_success"])
                oracle_spl.append(step_info["spl"])
            rng = np.random.default_rng(seed)
            rand_success, rand_spl = [], []
            for i in range(n):
                for _ in range(random_episodes):
                    env.reset(options={"task_index": i})
                    done = False
                    while not done:
                        _, _, term, trunc, step_info = env.step(int(rng.integers(7)))
                        done = term or trunc
                    rand_success.append(step_info["is_success"])
                    rand_spl.append(step_info["spl"])
            lengths_a, ratio = np.array(lengths), np.array(geo) / np.maximum(np.array(euclid), 1e-9)
            hist = np.histogram(lengths_a, bins=L_BINS)[0]
            results[f"{split}/{targets}"] = {
                "tasks": n,
                "mean_start_target_distance_m": round(float(np.mean(euclid_target)), 2),
                "mean_geodesic_to_goal_m": round(float(np.mean(geo)), 2),
                "mean_shortest_path_actions": round(float(lengths_a.mean()), 2),
                "share_L_ge_5": round(float((lengths_a >= 5).mean()), 3),
                "P": round(float(((ratio >= 1.0) & (ratio <= 1.1)).mean()), 3),
                "shortest_path_histogram": {f"{lo}-{hi - 1}": int(c) for lo, hi, c in zip(L_BINS[:-1], L_BINS[1:], hist)},
                "shortest_path_percentiles_10_50_90": [int(v) for v in np.percentile(lengths_a, [10, 50, 90])],
                "oracle_sr": round(float(np.mean(oracle_success)), 4),
                "oracle_spl": round(float(np.mean(oracle_spl)), 4),
                "random_sr": round(float(np.mean(rand_success)), 4),
                "random_spl": round(float(np.mean(rand_spl)), 4),
                "random_episodes": len(rand_success),
            }
    return results


def authors_thor_distance() -> float | None:
    """Mean start-target Euclidean distance of the authors' AI2-THOR lists (shared data), if present."""
    files = sorted(glob.glob(str(TASKS_DIR / "thor_*.json")))
    if not files:
        return None
    d = [
        np.hypot(t["st_position"]["x"] - t["ed_position"]["x"], t["st_position"]["z"] - t["ed_position"]["z"])
        for f in files
        for t in json.loads(Path(f).read_text())
    ]
    return round(float(np.mean(d)), 2)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--skip-generation", action="store_true", help="do not time a fresh generation")
    p.add_argument("--workers", type=int, default=None, help="generation processes (default: min(4, CPUs))")
    p.add_argument("--random-episodes", type=int, default=4, help="random-policy episodes per task")
    p.add_argument("--json", type=Path, default=None, help="write the report here")
    args = p.parse_args()
    report: dict = {"dataset_version": dataset_version()}
    if not args.skip_generation:
        g = generation(args.workers)
        report["generation"] = g
        print(f"generation: {g['houses']} houses, {g['states']} states in {g['seconds']} s, {g['bytes'] / 1e6:.0f} MB on disk")
    # the rest runs on the cached default dataset (generated here if missing)
    t = time.perf_counter()
    report["distinctness"] = dist = distinctness()
    print(
        f"\nvisual distinctness over {dist['target_views']} target views of {dist['houses']} val/test houses "
        f"({time.perf_counter() - t:.0f} s): total-variation distance of colour histograms, mean |pixel difference|"
    )
    print(f"{'pair of target images':<28}{'pairs':>8}{'goal object':>13}{'whole image':>13}{'|pixels|':>10}")
    for name, g in dist["groups"].items():
        print(
            f"{name:<28}{g['pairs']:>8}{g['object_histogram_distance']:>13}{g['image_histogram_distance']:>13}"
            f"{g['mean_abs_pixel_difference']:>10}"
        )
    print(
        f"class of a test-house target image by its nearest val-house one (goal object colours): "
        f"{dist['nearest_neighbour_class_accuracy']:.1%} (chance {dist['chance']:.1%})"
    )
    report["tasks"] = tasks = difficulty_and_policies(args.random_episodes)
    thor = authors_thor_distance()
    report["authors_thor_mean_start_target_distance_m"] = thor
    print(f"\ntask difficulty (authors' AI2-THOR lists: mean start-target distance {thor} m, about 10 actions, 81-85% L>=5)")
    print(
        f"{'list':<12}{'tasks':>6}{'dist m':>8}{'geo m':>7}{'L mean':>8}{'L>=5':>7}{'P':>7}{'oracle SR':>11}"
        f"{'random SR':>11}{'random SPL':>12}  L histogram"
    )
    for name, r in tasks.items():
        print(
            f"{name:<12}{r['tasks']:>6}{r['mean_start_target_distance_m']:>8}{r['mean_geodesic_to_goal_m']:>7}"
            f"{r['mean_shortest_path_actions']:>8}{r['share_L_ge_5']:>7.1%}{r['P']:>7.1%}{r['oracle_sr']:>11.1%}"
            f"{r['random_sr']:>11.1%}{r['random_spl']:>12.3f}  {r['shortest_path_histogram']}"
        )
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
