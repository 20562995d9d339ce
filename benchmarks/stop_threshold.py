"""The stop threshold of ``sb3-infonav evaluate --stop-threshold``: SR, SPL and how episodes end, per model and threshold
(not a test; runs the evaluations, or reuses those already written under ``--root``).

Choose the threshold on validation houses, then read it once on the test houses:

    python benchmarks/stop_threshold.py --split val --taus 0 0.2 0.35 0.5 \\
        --models "Ours/houses40_s3=runs/houses40_s3/best_model.zip" "TD-A3C(BC)/td40_s3=runs/td40_s3/best_model.zip" \\
        --json docs/results/stop_threshold_val.json

Each model is ``GROUP/NAME=MODEL.zip``; a group's row is the mean over its models. Evaluations run as
``sb3-infonav evaluate MODEL --split S --targets T --seed 0 --stop-threshold TAU`` in ``--lanes`` processes of one
torch thread each, into ``ROOT/NAME/S_T_TAU/``. A stop ends the episode, so a stop sampled at a small probability
far from the goal costs the whole episode; the threshold trades those for more episodes that run to the step limit.

``--move-temperature T`` adds ``--move-temperature T`` to every evaluation (into ``ROOT/NAME/S_T_TAU_T{T}/``): the
movement actions sampled at temperature T, stop's probability kept.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from sb3_infonav.validation import check_move_temperature, check_stop_threshold

KEYS = ("sr", "spl", "end_wrong_stop", "end_wrong_stop_near", "end_step_limit")


def parse_model(spec: str) -> tuple[str, str, Path]:
    if "=" not in spec or "/" not in spec.split("=", 1)[0]:
        raise SystemExit(f"--models: expected GROUP/NAME=MODEL.zip, got {spec!r}")
    label, path = spec.split("=", 1)
    group, name = label.rsplit("/", 1)
    if not Path(path).is_file():
        raise SystemExit(f"--models: {path} (of {label}) is not a file")
    return group, name, Path(path)


def out_dir(root: Path, name: str, split: str, targets: str, tau: float, temperature: float = 1.0) -> Path:
    return root / name / (f"{split}_{targets}_{tau:g}" + (f"_T{temperature:g}" if temperature != 1.0 else ""))


def run_one(model: Path, out: Path, split: str, targets: str, tau: float, temperature: float = 1.0) -> Path:
    metrics = out / "metrics.json"
    if metrics.is_file():
        return metrics
    cmd = ["sb3-infonav", "evaluate", str(model), "--split", split, "--targets", targets, "--seed", "0"]
    cmd += ["--maps", "0", "--stop-threshold", f"{tau:g}", "--out", str(out)]
    if temperature != 1.0:
        cmd += ["--move-temperature", f"{temperature:g}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)} failed:\n{done.stderr[-2000:]}")
    return metrics


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--models", nargs="+", required=True, help="GROUP/NAME=MODEL.zip")
    p.add_argument("--taus", type=float, nargs="+", required=True)
    p.add_argument("--split", default="val")
    p.add_argument("--targets", nargs="+", default=["known", "novel"])
    p.add_argument("--root", type=Path, default=Path("runs/stopgrid"))
    p.add_argument("--lanes", type=int, default=2, help="evaluations at once, one torch thread each")
    p.add_argument("--move-temperature", type=float, default=1.0, help="of the movement actions, in every evaluation")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    try:
        for tau in args.taus:
            check_stop_threshold(tau, "--taus")
        check_move_temperature(args.move_temperature, "--move-temperature")
    except ValueError as e:
        raise SystemExit(str(e)) from None
    models = [parse_model(m) for m in args.models]
    jobs = [(m, t, tau) for tau in args.taus for m in models for t in args.targets]

    def run(job: tuple[tuple[str, str, Path], str, float]) -> Path:
        (_, name, path), targets, tau = job
        out = out_dir(args.root, name, args.split, targets, tau, args.move_temperature)
        return run_one(path, out, args.split, targets, tau, args.move_temperature)

    with ThreadPoolExecutor(max(1, args.lanes)) as pool:
        files = list(pool.map(run, jobs))
    per_model: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for (model, targets, tau), f in zip(jobs, files):
        s = json.loads(f.read_text())["summary"]
        per_model.setdefault(model[1], {}).setdefault(f"{tau:g}", {})[targets] = {k: s[k] for k in KEYS}
    groups: dict[str, dict] = {}
    for group in dict.fromkeys(g for g, _, _ in models):
        names = [n for g, n, _ in models if g == group]
        rows = {}
        for tau in args.taus:
            key = f"{tau:g}"
            rows[key] = {t: {k: float(np.mean([per_model[n][key][t][k] for n in names])) for k in KEYS} for t in args.targets}
            rows[key]["mean_sr"] = float(np.mean([rows[key][t]["sr"] for t in args.targets]))
        best = max(rows, key=lambda k: rows[k]["mean_sr"])
        groups[group] = {"models": names, "by_tau": rows, "best_tau": float(best)}
    head = " | ".join(f"SR {t} | SPL {t}" for t in args.targets)
    print(f"| group | tau | {head} | wrong stop | of which within 0.5 m | step limit |")
    print("|---|---|" + "---|" * (2 * len(args.targets) + 3))
    for group, g in groups.items():
        for key, r in g["by_tau"].items():
            ends = [100 * float(np.mean([r[t][k] for t in args.targets])) for k in KEYS[2:]]
            mark = " (best)" if float(key) == g["best_tau"] else ""
            srs = " | ".join(f"{100 * r[t]['sr']:.1f} | {100 * r[t]['spl']:.1f}" for t in args.targets)
            print(f"| {group} ({len(g['models'])}) | {key}{mark} | {srs} | " + " | ".join(f"{e:.1f}" for e in ends) + " |")
    if args.json:
        doc = {
            "split": args.split,
            "targets": args.targets,
            "taus": args.taus,
            "move_temperature": args.move_temperature,
            "groups": groups,
            "models": per_model,
            "command": "python " + shlex.join(["benchmarks/stop_threshold.py", *sys.argv[1:]]),
        }
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
