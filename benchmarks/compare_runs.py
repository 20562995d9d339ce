"""The margin of one model over another, run by run on the same seeds: paired differences, a paired t-test and a
bootstrap interval over seeds and test tasks (not a test; reads committed records).

    python benchmarks/compare_runs.py --a "Ours=docs/results/runs/houses40_s{seed}" \\
        --b "TD-A3C(BC)=docs/results/runs/td40_s{seed}" --seeds 0 1 2 3 --json docs/results/margin_160houses.json

Each side is ``NAME=DIR`` with ``{seed}`` standing for the seed: a record directory as committed under
``docs/results/runs/`` (``test_known_metrics.json`` and ``test_novel_metrics.json``, the ``metrics.json`` of
``sb3-infonav evaluate RUN/best_model.zip --split test --targets known|novel``, and the run's
``train_summary.json``). The two runs of a seed are paired; so are their test episodes, which must be the same
tasks in the same order (the test lists are fixed, so a mismatch means a wrong directory, and is refused with the
task named).

Two spreads answer two questions. The paired t over seeds (n - 1 degrees of freedom) asks whether the margin
would survive another training seed. The bootstrap resamples seeds, then the tasks of each seed (one draw of
task indices for both models, as they ran the same tasks), so its interval holds the spread of training and of
the finite test list together. With few seeds both are wide.

``--metrics`` may name several evaluations of each record, such as the same runs evaluated with other sampling
seeds (``sb3-infonav evaluate --seed S``): each task's value is then its mean over them (all must run the same
tasks), which narrows the spread that sampling the actions adds to each run's score.

``--episodes goal_visible`` (or ``goal_hidden``) compares on the tasks whose goal is visible (or not) in one of the
4 start views only (each episode's ``goal_visible_at_start``): a property of the task, so both models are measured
on the same subset of each seed's tasks. ``--scenes REGEX`` keeps the tasks whose scene name matches REGEX
(for example ``"SynthHouseT.*"``, the test houses that the env kwarg ``test_houses`` adds, or ``"SynthHouse\\d+"``,
the dataset's own), alone or with ``--episodes``.

``--spread`` splits the seed-to-seed spread of the margin: the part that a seed's finite test list alone would give
it (its standard error clustered by house: the variance over houses of the per-house margins, over the number of
houses, averaged over seeds; it holds the spread of the tasks, of the houses and of the sampled actions) and the
rest, training's. Only the first shrinks with a longer test list (the env kwarg ``test_houses``). With it the
printout says how many paired seeds a true margin of ``--power`` points (default 2) would need for a paired t of 2,
on this list, on one ``--longer`` times as long (default 3) and on an endless one: n = (2 sigma / margin)^2, sigma the
margin's seed-to-seed std, of which a k-times longer list keeps training's part and 1/k of the list's variance.

``--plot PNG`` draws the pairs: per target split and metric, each seed's two values joined by a line, the means, and
the mean margin with its bootstrap interval.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

TARGETS = ("known", "novel")
METRICS = ("sr", "spl")


METRICS_FILE = "test_{targets}_metrics.json"
#: which test tasks a comparison reads: all, or those whose goal is (not) visible in one of the 4 start views
EPISODES = ("all", "goal_visible", "goal_hidden")


def load_record(directory: Path, targets: str, metrics_file: str = METRICS_FILE) -> dict[str, Any]:
    """The test metrics of one record directory for one target split (its ``test_{targets}_metrics.json``, or
    another evaluation of the same run named by ``metrics_file``)."""
    path = directory / metrics_file.format(targets=targets)
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: a record directory (docs/results/runs/RUN) holds test_known_metrics.json and "
            "test_novel_metrics.json, the metrics.json of `sb3-infonav evaluate --split test --targets known|novel`"
        )
    doc = json.loads(path.read_text())
    if "episodes" not in doc:
        raise ValueError(f"{path} has no 'episodes': the comparison pairs test tasks, so it needs the per-episode results")
    return doc


def episode_values(doc: dict[str, Any], metric: str) -> np.ndarray:
    """Per-episode values of a metric: success (0/1) for ``sr``, the episode's SPL for ``spl``."""
    key = {"sr": "success", "spl": "spl"}[metric]
    return np.array([float(e[key]) for e in doc["episodes"]])


def episode_mask(doc: dict[str, Any], episodes: str) -> np.ndarray:
    """The episodes of an evaluation that ``episodes`` selects (one of :data:`EPISODES`), as a boolean mask."""
    if episodes not in EPISODES:
        raise ValueError(f"episodes must be one of {EPISODES}, got {episodes!r}")
    if episodes == "all":
        return np.ones(len(doc["episodes"]), dtype=bool)
    if any("goal_visible_at_start" not in e for e in doc["episodes"]):
        raise ValueError(
            f"episodes={episodes!r} needs 'goal_visible_at_start' in every episode (sb3-infonav evaluate writes it)"
        )
    visible = np.array([bool(e["goal_visible_at_start"]) for e in doc["episodes"]])
    return visible if episodes == "goal_visible" else ~visible


def scene_mask(doc: dict[str, Any], scenes: str | None) -> np.ndarray:
    """The episodes of an evaluation whose scene name matches the regular expression ``scenes`` in full."""
    if scenes is None:
        return np.ones(len(doc["episodes"]), dtype=bool)
    try:
        pattern = re.compile(scenes)
    except re.error as e:
        raise ValueError(f"scenes must be a regular expression, got {scenes!r} ({e})") from e
    return np.array([pattern.fullmatch(e["task"]["scene"]) is not None for e in doc["episodes"]])


def check_same_tasks(a: dict[str, Any], b: dict[str, Any], where: str) -> None:
    """Raise ValueError unless the two evaluations ran the same tasks in the same order."""
    ta, tb = [e["task"] for e in a["episodes"]], [e["task"] for e in b["episodes"]]
    if len(ta) != len(tb):
        raise ValueError(f"{where}: {len(ta)} episodes against {len(tb)}; both evaluations must run the same test list")
    for i, (x, y) in enumerate(zip(ta, tb)):
        if x != y:
            raise ValueError(f"{where}: episode {i} ran task {x} in one record and {y} in the other")


def _round(x: float, digits: int) -> float:
    """round(x, digits), a tie's -0.0 (float sums of equal means can land a hair below 0) written as 0.0."""
    return round(x, digits) + 0.0


def paired_t(diffs: np.ndarray) -> tuple[float, float]:
    """The paired t statistic of per-seed differences and its two-sided p (n - 1 degrees of freedom)."""
    if len(diffs) < 2:
        return math.nan, math.nan
    # no spread, to float rounding (validation SR 46 - 40.4 and 50 - 44.4 points, made from fractions, differ by 7e-15):
    # scipy would divide by about zero
    if np.ptp(diffs) <= 1e-9 * max(1.0, float(np.max(np.abs(diffs)))):
        return (math.copysign(math.inf, diffs[0]), 0.0) if abs(diffs[0]) > 1e-9 else (math.nan, math.nan)
    result = stats.ttest_1samp(diffs, 0.0)
    return float(result.statistic), float(result.pvalue)


def bootstrap_interval(
    a: list[np.ndarray], b: list[np.ndarray], n_resamples: int = 10000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """A percentile interval of the mean margin, resampling seeds and then the tasks of each resampled seed.

    :param a: per seed, the per-task values of model a
    :param b: the same of model b (same tasks, same order)
    """
    rng = np.random.default_rng(seed)
    diffs = [x - y for x, y in zip(a, b)]
    n_seeds = len(diffs)
    means = np.empty(n_resamples)
    for r in range(n_resamples):
        picked = rng.integers(n_seeds, size=n_seeds)
        means[r] = np.mean([diffs[s][rng.integers(len(diffs[s]), size=len(diffs[s]))].mean() for s in picked])
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def load_evaluations(directory: Path, targets: str, metrics_files: Sequence[str]) -> list[dict[str, Any]]:
    """The evaluations of one record named by ``metrics_files``, refused unless they ran the same tasks."""
    docs = [load_record(directory, targets, f) for f in metrics_files]
    for f, doc in zip(metrics_files[1:], docs[1:]):
        check_same_tasks(docs[0], doc, f"{directory}: {metrics_files[0]} and {f}, {targets} targets")
    return docs


def mean_episode_values(docs: list[dict[str, Any]], metric: str) -> np.ndarray:
    """Per task, the metric's mean over several evaluations of one run (the same tasks in the same order)."""
    return np.mean([episode_values(d, metric) for d in docs], axis=0)


def house_spread(va: list[np.ndarray], vb: list[np.ndarray], scenes: list[list[str]]) -> dict[str, Any]:
    """How much of the seed-to-seed spread of the margin the finite test list explains (points): the house-clustered
    standard error of a seed's margin, and what is left of the spread beyond it.

    :param va: per seed, model a's value on each task (0-1); ``vb`` model b's on the same tasks
    :param scenes: per seed, each task's scene name
    """
    margins, houses = [], []
    within: dict[str, list[float]] = {"margin": [], "a": [], "b": []}
    for a, b, names in zip(va, vb, scenes):
        names = np.asarray(names)
        margins.append(100 * (a - b).mean())
        houses.append(len(np.unique(names)))
        for key, v in (("margin", a - b), ("a", a), ("b", b)):
            per_house = np.array([100 * v[names == h].mean() for h in np.unique(names)])
            within[key].append(per_house.var(ddof=1) / len(per_house) if len(per_house) > 1 else float("nan"))
    seed_var = float(np.var(margins, ddof=1)) if len(margins) > 1 else float("nan")
    house_var = float(np.mean(within["margin"]))
    a_var, b_var = float(np.mean(within["a"])), float(np.mean(within["b"]))
    known = not (math.isnan(seed_var) or math.isnan(house_var))
    return {
        "houses": houses,
        "seed_std": round(math.sqrt(seed_var), 2) if seed_var == seed_var else None,
        "list_se": round(math.sqrt(house_var), 2) if house_var == house_var else None,
        # None, not 0, where either part is unknown (one seed, or one house a seed)
        "training_std": round(math.sqrt(max(0.0, seed_var - house_var)), 2) if known else None,
        # each model's own value: its house-clustered SE on the list, averaged over seeds
        "a_list_se": round(math.sqrt(a_var), 2) if a_var == a_var else None,
        "b_list_se": round(math.sqrt(b_var), 2) if b_var == b_var else None,
    }


def seeds_for_margin(spread: dict[str, Any], margin: float, longer: float = 3.0, t: float = 2.0) -> dict[str, Any]:
    """Paired seeds that a true margin of ``margin`` points needs for a paired t of ``t``: n = (t sigma / margin)^2,
    sigma the margin's seed-to-seed std on this test list, on one ``longer`` times as long (the list's variance over
    ``longer``, training's kept) and on an endless one (training's alone). None where the spread is unknown."""
    if margin <= 0 or longer < 1:
        raise ValueError(f"power: expected a margin > 0 points and a list factor >= 1, got {margin} and {longer}")
    seed_std, list_se, training_std = (spread[k] for k in ("seed_std", "list_se", "training_std"))

    def n(var: float | None) -> int | None:
        return None if var is None else max(2, math.ceil(t * t * var / (margin * margin)))

    longer_var = None if training_std is None or list_se is None else training_std**2 + list_se**2 / longer
    return {
        "margin": margin,
        "t": t,
        "longer": longer,
        "this_list": n(None if seed_std is None else seed_std**2),
        "longer_list": n(longer_var),
        "endless_list": n(None if training_std is None else training_std**2),
    }


def compare(
    a_dirs: list[Path],
    b_dirs: list[Path],
    seeds: list[int],
    n_resamples: int = 10000,
    metrics_file: str | Sequence[str] = METRICS_FILE,
    metrics_file_b: str | Sequence[str] | None = None,
    episodes: str = "all",
    scenes: str | None = None,
) -> dict[str, Any]:
    """Per target split and metric: each seed's values and margin (points), their mean and std, the paired t and p,
    and the bootstrap interval; and the best validation SR of each run from ``train_summary.json`` when present.

    :param metrics_file: the evaluation file of each record, or several (each task's value is their mean)
    :param metrics_file_b: model b's, when they differ from a's (None: the same): the same runs evaluated under two
        decoding rules, for example
    :param episodes: the tasks compared (:data:`EPISODES`): all, or only those whose goal is visible, or not, in one
        of the start views. The split is the task's, the same for both models, so the pairing holds
    :param scenes: a regular expression: only the tasks whose scene name matches it in full (None: every scene)
    """
    if len(a_dirs) != len(b_dirs) or len(a_dirs) != len(seeds):
        raise ValueError("one directory of each model per seed")

    def as_list(f: str | Sequence[str]) -> list[str]:
        return [f] if isinstance(f, str) else list(f)

    files = as_list(metrics_file)
    files_b = files if metrics_file_b is None else as_list(metrics_file_b)
    out: dict[str, Any] = {"seeds": seeds, "a": [str(d) for d in a_dirs], "b": [str(d) for d in b_dirs], "metrics": files}
    if files_b != files:
        out["metrics_b"] = files_b
    if episodes != "all":
        out["episodes"] = episodes
    if scenes is not None:
        out["scenes"] = scenes
    for targets in TARGETS:
        docs = [(load_evaluations(x, targets, files), load_evaluations(y, targets, files_b)) for x, y in zip(a_dirs, b_dirs)]
        for (da, db), x, y in zip(docs, a_dirs, b_dirs):
            check_same_tasks(da[0], db[0], f"{x} and {y}, {targets} targets")
        masks = [episode_mask(da[0], episodes) & scene_mask(da[0], scenes) for da, _ in docs]
        for m, x in zip(masks, a_dirs):
            if not m.any():
                raise ValueError(f"{x}, {targets} targets: no test task is left with episodes={episodes!r}, scenes={scenes!r}")
        if episodes != "all" or scenes is not None:
            out[f"{targets}_n_episodes"] = [int(m.sum()) for m in masks]
        for metric in METRICS:
            va = [mean_episode_values(da, metric)[m] for (da, _), m in zip(docs, masks)]
            vb = [mean_episode_values(db, metric)[m] for (_, db), m in zip(docs, masks)]
            per_a = np.array([100 * v.mean() for v in va])
            per_b = np.array([100 * v.mean() for v in vb])
            diffs = per_a - per_b
            t, p = paired_t(diffs)
            lo, hi = bootstrap_interval(va, vb, n_resamples)
            names = [[e["task"]["scene"] for e, keep in zip(da[0]["episodes"], m) if keep] for (da, _), m in zip(docs, masks)]
            out[f"{targets}_{metric}"] = {
                "a": per_a.round(2).tolist(),
                "b": per_b.round(2).tolist(),
                "margin": diffs.round(2).tolist(),
                "mean_a": round(float(per_a.mean()), 2),
                "mean_b": round(float(per_b.mean()), 2),
                "mean_margin": _round(float(diffs.mean()), 2),
                "std_margin": round(float(np.std(diffs, ddof=1)), 2) if len(diffs) > 1 else None,
                "seeds_ahead": int((diffs > 0).sum()),
                "paired_t": _round(t, 3),
                "p_two_sided": round(p, 4),
                "bootstrap_95": [round(100 * lo, 2), round(100 * hi, 2)],
                "spread": house_spread(va, vb, names),
            }
    val = []
    # two evaluations of the same runs (--b-metrics) share one validation: no margin to show there
    same_runs = all(Path(x).resolve() == Path(y).resolve() for x, y in zip(a_dirs, b_dirs))
    for x, y in [] if same_runs else zip(a_dirs, b_dirs):
        files = [d / "train_summary.json" for d in (x, y)]
        if not all(f.is_file() for f in files):
            val = []
            break
        val.append([json.loads(f.read_text())["best_val_success_rate"] * 100 for f in files])
    if val:
        v = np.array(val)
        t, p = paired_t(v[:, 0] - v[:, 1])
        out["best_val_sr"] = {
            "a": v[:, 0].round(2).tolist(),
            "b": v[:, 1].round(2).tolist(),
            "margin": (v[:, 0] - v[:, 1]).round(2).tolist(),
            "mean_margin": _round(float((v[:, 0] - v[:, 1]).mean()), 2),
            "paired_t": _round(t, 3),
            "p_two_sided": round(p, 4),
        }
    return out


def markdown(result: dict[str, Any], name_a: str, name_b: str) -> str:
    """The comparison as a Markdown table, one row per target split and metric."""
    lines = [
        f"| targets | metric | {name_a} | {name_b} | margin per seed | mean margin | seeds ahead | paired t (p) "
        "| 95% bootstrap |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    if f"{TARGETS[0]}_n_episodes" in result:  # a subset of the tasks: say which, and how many a seed, above the table
        counts = "; ".join(f"{t} {'/'.join(map(str, result[f'{t}_n_episodes']))}" for t in TARGETS)
        which = [result["episodes"]] if "episodes" in result else []
        which += [f"scenes {result['scenes']}"] if "scenes" in result else []
        lines.insert(0, f"Tasks: {', '.join(which)} only ({counts} a seed)\n")
    n = len(result["seeds"])
    for targets in TARGETS:
        for metric in METRICS:
            r = result[f"{targets}_{metric}"]
            per_seed = " / ".join(f"{m:+.1f}" for m in r["margin"])
            lo, hi = r["bootstrap_95"]
            lines.append(
                f"| {targets} | {metric.upper()} | {r['mean_a']:.1f} | {r['mean_b']:.1f} | {per_seed} | "
                f"{r['mean_margin']:+.1f} | {r['seeds_ahead']} of {n} | {r['paired_t']:.2f} ({r['p_two_sided']:.3f}) | "
                f"{lo:+.1f} to {hi:+.1f} |"
            )
    if "best_val_sr" in result:
        r = result["best_val_sr"]
        per_seed = " / ".join(f"{m:+.1f}" for m in r["margin"])
        lines.append(
            f"| validation | best SR | {np.mean(r['a']):.1f} | {np.mean(r['b']):.1f} | {per_seed} | {r['mean_margin']:+.1f} | "
            f"{sum(m > 0 for m in r['margin'])} of {n} | {r['paired_t']:.2f} ({r['p_two_sided']:.3f}) | - |"
        )
    return "\n".join(lines)


def spread_markdown(result: dict[str, Any]) -> str:
    """The margin's seed-to-seed spread and the part of it that each seed's test list gives, as a Markdown table,
    with the seeds a margin needs where :func:`seeds_for_margin` was recorded (``spread["seeds_for_margin"]``)."""
    first = result[f"{TARGETS[0]}_{METRICS[0]}"]["spread"].get("seeds_for_margin")
    head = (
        "| targets | metric | houses a seed | seed-to-seed std of the margin | from the test list (SE by house) "
        "| the rest (training) |"
    )
    rule = "|---|---|---|---|---|---|"
    if first:
        head += (
            f" seeds for t = {first['t']:g} at a {first['margin']:g}-point margin: this list / {first['longer']:g}x "
            "as long / endless |"
        )
        rule += "---|"
    lines = [head, rule]
    for targets in TARGETS:
        for metric in METRICS:
            r = result[f"{targets}_{metric}"]["spread"]
            cells = [f"{r[k]:.1f}" if r[k] is not None else "-" for k in ("seed_std", "list_se", "training_std")]
            if first:
                need = r["seeds_for_margin"]
                cells.append(
                    " / ".join(
                        str(need[k]) if need[k] is not None else "-" for k in ("this_list", "longer_list", "endless_list")
                    )
                )
            houses = "/".join(map(str, sorted(set(r["houses"]))))
            lines.append(f"| {targets} | {metric.upper()} | {houses} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_pairs(result: dict[str, Any], name_a: str, name_b: str, out: Path, title: str | None = None) -> None:
    """Each seed's value of both models joined by a line, per target split and metric, with the mean margin and its
    95% bootstrap interval above each panel: a tie reads as crossing lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [(t, m) for m in METRICS for t in TARGETS]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.8), layout="constrained")
    for ax, (targets, metric) in zip(axes, keys):
        r = result[f"{targets}_{metric}"]
        for seed, a, b in zip(result["seeds"], r["a"], r["b"]):
            colour = "tab:blue" if a > b else "tab:orange" if b > a else "grey"
            ax.plot([0, 1], [a, b], color=colour, alpha=0.6, marker="o")
            ax.annotate(str(seed), (0, a), xytext=(-12, 0), textcoords="offset points", fontsize=7, va="center")
        ax.plot([0, 1], [r["mean_a"], r["mean_b"]], color="black", linewidth=3, marker="s")
        lo, hi = r["bootstrap_95"]
        ax.set_title(
            f"{targets} targets, {metric.upper()}\nmargin {r['mean_margin']:+.1f} ({lo:+.1f} to {hi:+.1f})", fontsize=9
        )
        ax.set_xticks([0, 1], [name_a, name_b])
        ax.set_xlim(-0.3, 1.3)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("%")
    n = len(result["seeds"])
    fig.suptitle(
        title
        or f"{name_a} against {name_b}, {n} paired seeds: a line per seed, blue where {name_a} leads; "
        "mean margin (95% bootstrap interval)",
        fontsize=10,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--a", required=True, help="NAME=DIR with {seed}: the model whose margin is measured")
    p.add_argument("--b", required=True, help="NAME=DIR with {seed}: the model it is measured against")
    p.add_argument("--seeds", type=int, nargs="+", required=True)
    p.add_argument("--resamples", type=int, default=10000)
    p.add_argument(
        "--metrics",
        nargs="+",
        default=[METRICS_FILE],
        help="the evaluation file of each record, {targets} standing for known|novel (default %(default)s); several: "
        "each task's value is their mean",
    )
    p.add_argument(
        "--b-metrics",
        nargs="+",
        default=None,
        help="model b's evaluation files, when they differ from --metrics (the same runs under another decoding rule)",
    )
    p.add_argument(
        "--episodes",
        choices=EPISODES,
        default="all",
        help="compare on all test tasks (default), or only on those whose goal is visible (goal_visible) or not "
        "(goal_hidden) in one of the 4 start views",
    )
    p.add_argument(
        "--scenes",
        default=None,
        metavar="REGEX",
        help='only the test tasks whose scene name matches REGEX, e.g. "SynthHouseT.*" (the added test houses)',
    )
    p.add_argument(
        "--spread",
        action="store_true",
        help="also print how much of the margin's seed-to-seed spread the finite test list of each seed explains",
    )
    p.add_argument(
        "--power",
        type=float,
        default=2.0,
        metavar="POINTS",
        help="with --spread: the true margin (points) whose paired seeds the printout counts (default %(default)s)",
    )
    p.add_argument(
        "--longer",
        type=float,
        default=3.0,
        metavar="K",
        help="with --spread: the seeds also for a test list K times as long (default %(default)s: test_houses 6)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the comparison to this file")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="also draw each seed's pair of values")
    p.add_argument("--title", default=None, help="the plot's title (default: the two names and the seeds)")
    args = p.parse_args()
    sides = []
    for spec in (args.a, args.b):
        if "=" not in spec or "{seed}" not in spec:
            raise SystemExit(f"expected NAME=DIR with {{seed}} in DIR, got {spec!r}")
        name, pattern = spec.split("=", 1)
        sides.append((name, [Path(pattern.format(seed=s)) for s in args.seeds]))
    (name_a, dirs_a), (name_b, dirs_b) = sides
    for pattern in [*args.metrics, *(args.b_metrics or [])]:
        if "{targets}" not in pattern:
            raise SystemExit(f"--metrics and --b-metrics must contain {{targets}}, got {pattern!r}")
    if args.power <= 0 or args.longer < 1:
        raise SystemExit(f"--power must be > 0 points and --longer >= 1, got {args.power} and {args.longer}")
    result = compare(dirs_a, dirs_b, args.seeds, args.resamples, args.metrics, args.b_metrics, args.episodes, args.scenes)
    result["names"] = [name_a, name_b]
    print(markdown(result, name_a, name_b))
    if args.spread:
        for targets in TARGETS:
            for metric in METRICS:
                spread = result[f"{targets}_{metric}"]["spread"]
                spread["seeds_for_margin"] = seeds_for_margin(spread, args.power, args.longer)
        print("\n" + spread_markdown(result))
    if args.plot:
        plot_pairs(result, name_a, name_b, args.plot, args.title)
    if args.json:
        result["command"] = "python " + shlex.join(["benchmarks/compare_runs.py", *sys.argv[1:]])
        args.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
