"""Learning curves of training runs: SR on training houses and on validation houses against env steps.

    python benchmarks/plot_curves.py RUN_DIR [RUN_DIR ...] [--labels A B ...] [--group-by-label]
        [--scalar train/oracle_accuracy] --out docs/results/curves.png [--json docs/results/curves.json]

Each run directory is one of ``sb3-infonav train`` (its ``evaluations.json``: validation SR/SPL and, when
measured, training-house SR at every evaluation). The JSON gets the curves, each run's command (from
``config.yml``) and the train/validation gap at the last evaluation. ``--group-by-label`` groups the runs by the
part of their label before the first comma (a model, with ", seed N" after it): one colour family and line style
per group, and each group's mean over its runs as a thick line. ``--scalar TAG`` also averages a logged training
scalar (from the run's tensorboard files) over each interval between evaluations, for the JSON and the printout.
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


def scalar_means(run: Path, tag: str, until: list[int]) -> list[dict]:
    """Mean of a tensorboard scalar of the run over each interval of env steps ending at ``until``."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = []
    for path in sorted(run.glob("tb/**/events.out.tfevents.*")):
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags()["scalars"]:
            events += [(e.step, e.value) for e in acc.Scalars(tag)]
    if not events:
        raise SystemExit(f"--scalar {tag}: not logged in {run}/tb")
    out, start = [], 0
    for end in until:
        values = [v for step, v in events if start < step <= end]
        out.append({"from": start, "until": end, "mean": sum(values) / len(values) if values else None, "n": len(values)})
        start = end
    return out


# per group: the colour map of its runs and the colour of its mean
GROUP_COLOURS = (("Blues", "navy"), ("Oranges", "saddlebrown"), ("Greens", "darkgreen"), ("Purples", "indigo"))
GROUP_LINES = ("-", "--")


def _group_styles(labels: list[str], groups: list[str]) -> list[dict]:
    """Matplotlib kwargs per run: none without groups, else a shade of its group's colour map and its line style."""
    if not groups:
        return [{} for _ in labels]
    styles = []
    for label in labels:
        g = groups.index(label.split(",")[0])
        n = sum(other.split(",")[0] == groups[g] for other in labels)
        k = sum(other.split(",")[0] == groups[g] for other in labels[: len(styles)])
        cmap = plt.get_cmap(GROUP_COLOURS[g % len(GROUP_COLOURS)][0])
        styles.append({"color": cmap(0.35 + 0.45 * k / max(n - 1, 1)), "linestyle": GROUP_LINES[g % 2], "alpha": 0.8})
    return styles


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--labels", nargs="*", default=None)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--title", default="SynthHouse: success rate during training (sampled actions)")
    p.add_argument("--scalar", default=None, help="a logged training scalar to average between evaluations")
    p.add_argument(
        "--group-by-label", action="store_true", help="a colour family per label prefix (before the first comma), and its mean"
    )
    args = p.parse_args()
    labels = args.labels or [r.name for r in args.runs]
    if len(labels) != len(args.runs):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(args.runs)} runs")
    runs = [load(r) for r in args.runs]
    crowded = len(labels) > 8  # a legend this long goes beside the plots, not over the curves
    fig, axes = plt.subplots(1, 2, figsize=(13.5 if crowded else 11, 4), sharey=True, layout="constrained")
    groups = list(dict.fromkeys(label.split(",")[0] for label in labels)) if args.group_by_label else []
    styles = _group_styles(labels, groups)
    summary = []
    for label, run, style in zip(labels, runs, styles):
        h = run["history"]
        steps = [r["timesteps"] for r in h]
        val = [100 * r["success_rate"] for r in h]
        axes[1].plot(steps, val, marker="o", label=label, **style)
        train = [(r["timesteps"], 100 * r["train_success_rate"]) for r in h if "train_success_rate" in r]
        if train:
            axes[0].plot(*zip(*train), marker="o", label=label, **style)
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
        if args.scalar:
            summary[-1][args.scalar] = scalar_means(Path(run["run"]), args.scalar, steps)
    for i, group in enumerate(groups):  # each group's mean where all its runs have a value
        members = [s for s in summary if s["label"].split(",")[0] == group]
        for ax, key in ((axes[0], "train_success_rate"), (axes[1], "success_rate")):
            curves = [{r["timesteps"]: r[key] for r in s["curve"] if key in r} for s in members]
            common = sorted(set.intersection(*(set(c) for c in curves)))
            if common:
                mean = [100 * sum(c[t] for c in curves) / len(curves) for t in common]
                colour, line = GROUP_COLOURS[i % len(GROUP_COLOURS)][1], GROUP_LINES[i % 2]
                label = f"{group}, mean of {len(members)}" if key == "success_rate" else None
                ax.plot(common, mean, color=colour, linewidth=3, linestyle=line, label=label)
    for ax, title in zip(axes, ("training houses", "validation houses (unseen)")):
        ax.set_title(title)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("SR (%)")
    if crowded:
        fig.legend(*axes[1].get_legend_handles_labels(), loc="outside right upper", fontsize=7)
    else:
        axes[1].legend(fontsize=8)
    fig.suptitle(args.title)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    for s in summary:
        print(
            f"{s['label']:30s} last at {s['last']['timesteps']} steps: val SR {100 * s['last']['val_sr']:.1f}%, "
            f"train SR {100 * (float('nan') if s['last']['train_sr'] is None else s['last']['train_sr']):.1f}%, "
            f"gap {s['train_minus_val_sr_points']} points"
        )
        if args.scalar:
            means = ", ".join(f"{m['mean']:.3f}" if m["mean"] is not None else "-" for m in s[args.scalar])
            print(f"{'':30s} {args.scalar} between evaluations: {means}")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
