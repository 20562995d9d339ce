"""Learning curves of training runs: SR on training houses and on validation houses against env steps.

    python benchmarks/plot_curves.py RUN_DIR [RUN_DIR ...] [--labels A B ...] --out docs/results/curves.png
        [--json docs/results/curves.json]

Each run directory is one of ``sb3-infonav train`` (its ``evaluations.json``: validation SR/SPL and, when
measured, training-house SR at every evaluation). The JSON gets the curves, each run's command (from
``config.yml``) and the train/validation gap at the last evaluation.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402


def load(run: Path) -> dict:
    history = json.loads((run / "evaluations.json").read_text())
    config = yaml.safe_load((run / "config.yml").read_text()) if (run / "config.yml").is_file() else {}
    return {"run": str(run), "config": config, "history": history}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--labels", nargs="*", default=None)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--title", default="SynthHouse: success rate during training (sampled actions)")
    args = p.parse_args()
    labels = args.labels or [r.name for r in args.runs]
    if len(labels) != len(args.runs):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(args.runs)} runs")
    runs = [load(r) for r in args.runs]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True, constrained_layout=True)
    summary = []
    for label, run in zip(labels, runs):
        h = run["history"]
        steps = [r["timesteps"] for r in h]
        val = [100 * r["success_rate"] for r in h]
        line = axes[1].plot(steps, val, marker="o", label=label)[0]
        train = [(r["timesteps"], 100 * r["train_success_rate"]) for r in h if "train_success_rate" in r]
        if train:
            axes[0].plot(*zip(*train), marker="o", color=line.get_color(), label=label)
        last = h[-1]
        gap = 100 * (last.get("train_success_rate", float("nan")) - last["success_rate"])
        summary.append(
            {
                "label": label,
                "run": run["run"],
                "config": run["config"].get("config_file") if isinstance(run["config"], dict) else None,
                "seed": run["config"].get("seed") if isinstance(run["config"], dict) else None,
                "curve": h,
                "last": {
                    "timesteps": last["timesteps"],
                    "val_sr": last["success_rate"],
                    "train_sr": last.get("train_success_rate"),
                },
                "train_minus_val_sr_points": round(gap, 1),
            }
        )
    for ax, title in zip(axes, ("training houses", "validation houses (unseen)")):
        ax.set_title(title)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("SR (%)")
    axes[1].legend(fontsize=8)
    fig.suptitle(args.title)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    for s in summary:
        print(
            f"{s['label']:30s} last at {s['last']['timesteps']} steps: val SR {100 * s['last']['val_sr']:.1f}%, "
            f"train SR {100 * (s['last']['train_sr'] or float('nan')):.1f}%, gap {s['train_minus_val_sr_points']} points"
        )
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
