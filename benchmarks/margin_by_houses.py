"""Two models' test SR and SPL against the number of training houses, with the margin at each count (not a test;
reads committed records).

    python benchmarks/margin_by_houses.py --names Ours "TD-A3C(BC)" \\
        --group 32 "docs/results/runs/ours8_s{seed}" "docs/results/runs/td8_s{seed}" 0,1,2,3 \\
        --group 80 "docs/results/runs/houses20_s{seed}_val250" "docs/results/runs/td20_s{seed}_val250" 0,1,2 \\
        --group 160 "docs/results/runs/houses40_s{seed}" "docs/results/runs/td40_s{seed}" 0,1,2,3,4,5,6,7,8,9,10,11 \\
        --json docs/results/margin_by_houses.json --plot docs/results/margin_by_houses.png

Each ``--group HOUSES A B SEEDS`` is one training-house count: the record directories of the two models (``{seed}``
standing for the seed, as in ``benchmarks/compare_runs.py``) and the paired seeds, comma-separated. Each group is
compared as ``compare_runs.py`` compares two models (paired per seed and per test task); the plot puts the groups
side by side, so whether more houses lift one model more than the other reads off two lines.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import compare_runs  # benchmarks/compare_runs.py (the script's folder)
import numpy as np

#: what each group keeps of compare_runs.compare's result per target split and metric
KEPT = (
    "a",
    "b",
    "margin",
    "mean_a",
    "mean_b",
    "mean_margin",
    "std_margin",
    "seeds_ahead",
    "paired_t",
    "p_two_sided",
    "bootstrap_95",
)


def parse_group(houses: str, a: str, b: str, seeds: str) -> tuple[int, str, str, list[int]]:
    """One ``--group``: (houses, a's pattern, b's pattern, seeds), or SystemExit naming what is wrong."""
    try:
        n = int(houses)
        seed_list = [int(s) for s in seeds.split(",")]
    except ValueError:
        raise SystemExit(
            f"--group expects HOUSES A B SEEDS with HOUSES an integer and SEEDS comma-separated integers, got "
            f"{houses!r} ... {seeds!r}"
        ) from None
    if n <= 0:
        raise SystemExit(f"--group HOUSES must be > 0, got {n}")
    for pattern in (a, b):
        if "{seed}" not in pattern:
            raise SystemExit(f"--group's record directories must contain {{seed}}, got {pattern!r}")
    return n, a, b, seed_list


def by_houses(groups: list[tuple[int, str, str, list[int]]], n_resamples: int = 10000) -> list[dict[str, Any]]:
    """Per group, sorted by house count: the seeds and, per target split and metric, what :data:`KEPT` names."""
    out = []
    for houses, a, b, seeds in sorted(groups):
        result = compare_runs.compare(
            [Path(a.format(seed=s)) for s in seeds], [Path(b.format(seed=s)) for s in seeds], seeds, n_resamples
        )
        group: dict[str, Any] = {"train_houses": houses, "seeds": seeds, "a": result["a"], "b": result["b"]}
        for targets in compare_runs.TARGETS:
            for metric in compare_runs.METRICS:
                r = result[f"{targets}_{metric}"]
                group[f"{targets}_{metric}"] = {k: r[k] for k in KEPT}
        out.append(group)
    return out


def plot(groups: list[dict[str, Any]], names: tuple[str, str], out: Path) -> None:
    """Per target split and metric: each model's seeds (dots), mean and std (line and bars) against the house count,
    and the mean margin with its 95% bootstrap interval under each count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    houses = np.array([g["train_houses"] for g in groups], dtype=float)
    fig, axes = plt.subplots(2, 2, figsize=(9, 7), layout="constrained", sharex=True)
    for row, metric in enumerate(compare_runs.METRICS):
        for col, targets in enumerate(compare_runs.TARGETS):
            ax = axes[row, col]
            for side, name, colour, shift in (("a", names[0], "tab:blue", 0.97), ("b", names[1], "tab:orange", 1.03)):
                values = [np.array(g[f"{targets}_{metric}"][side]) for g in groups]
                for h, v in zip(houses, values):
                    ax.scatter(np.full(len(v), h * shift), v, color=colour, alpha=0.35, s=14)
                means = [v.mean() for v in values]
                stds = [v.std(ddof=1) if len(v) > 1 else 0.0 for v in values]
                ax.errorbar(houses * shift, means, yerr=stds, color=colour, marker="s", capsize=3, label=name)
            for h, g in zip(houses, groups):
                r = g[f"{targets}_{metric}"]
                lo, hi = r["bootstrap_95"]
                ax.annotate(
                    f"{r['mean_margin']:+.1f}\n({lo:+.1f}, {hi:+.1f})\n{len(g['seeds'])} seeds",
                    (h, 0),
                    xycoords=("data", "axes fraction"),
                    xytext=(0, 4),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
            ax.set_xscale("log")
            ax.set_xlim(houses.min() / 1.4, houses.max() * 1.4)  # room for the margins' labels at the ends
            ax.set_xticks(houses, [str(int(h)) for h in houses])
            ax.minorticks_off()
            lo_y = min(min(g[f"{targets}_{metric}"]["a"] + g[f"{targets}_{metric}"]["b"]) for g in groups)
            ax.set_ylim(lo_y - 12, None)
            ax.set_title(f"{targets} targets, test {metric.upper()} (%)", fontsize=9)
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("training houses")
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle(
        f"{names[0]} and {names[1]} against the training houses: seeds (dots), mean ± std; at the foot, "
        f"the mean margin of {names[0]} (95% bootstrap interval)",
        fontsize=9,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--names", nargs=2, default=["Ours", "TD-A3C(BC)"], metavar=("A", "B"))
    p.add_argument(
        "--group",
        nargs=4,
        action="append",
        required=True,
        metavar=("HOUSES", "A", "B", "SEEDS"),
        help="a training-house count, the two models' record directories with {seed}, and the seeds (0,1,2)",
    )
    p.add_argument("--resamples", type=int, default=10000)
    p.add_argument("--json", type=Path, default=None, help="also write the groups' comparisons to this file")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="also draw SR and SPL against the houses")
    args = p.parse_args()
    groups = [parse_group(*g) for g in args.group]
    if len({g[0] for g in groups}) != len(groups):
        raise SystemExit(f"each --group needs its own HOUSES, got {[g[0] for g in groups]}")
    result = by_houses(groups, args.resamples)
    a, b = args.names
    print(f"| training houses | seeds | targets | metric | {a} | {b} | mean margin | 95% bootstrap | paired t (p) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for g in result:
        for targets in compare_runs.TARGETS:
            for metric in compare_runs.METRICS:
                r = g[f"{targets}_{metric}"]
                lo, hi = r["bootstrap_95"]
                print(
                    f"| {g['train_houses']} | {len(g['seeds'])} | {targets} | {metric.upper()} | {r['mean_a']:.1f} | "
                    f"{r['mean_b']:.1f} | {r['mean_margin']:+.1f} | {lo:+.1f} to {hi:+.1f} | "
                    f"{r['paired_t']:+.2f} ({r['p_two_sided']:.3f}) |"
                )
    if args.plot:
        plot(result, (a, b), args.plot)
    if args.json:
        doc = {
            "names": [a, b],
            "groups": result,
            "command": "python " + shlex.join(["benchmarks/margin_by_houses.py", *sys.argv[1:]]),
        }
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
