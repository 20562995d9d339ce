"""The paper's Fig. 3 over seeds: each model's SR and SPL against the start's geodesic distance, the mean over its
seeds' test evaluations, with the oracle and random rows (not a test; reads committed records).

    R=docs/results/runs
    python benchmarks/fig3.py --row "Ours=$R/houses40_s*/test_{targets}_metrics.json" \\
        --row "TD-A3C(BC)=$R/td40_s*/test_{targets}_metrics.json" \\
        --baselines "$R/dropout_s0/test_{targets}_metrics.json" --targets known \\
        --plot docs/results/fig3_known.png --json docs/results/fig3_known.json

Each ``--row NAME=GLOB`` names a model's records (``sb3-infonav evaluate``'s ``metrics.json``, or the committed
``docs/results/runs/RUN/test_{targets}_metrics.json``; ``{targets}`` stands for ``--targets``), one a seed. Every
record must hold its episodes and all must have run the same task list (as ``benchmarks/compare_runs.py`` requires),
so that a bin holds the same tasks for every seed and the mean over seeds is the pooled rate. ``--baselines`` takes
the oracle and random rows from a record written with ``sb3-infonav evaluate --baselines`` on that list. The JSON
keeps each bin's mean and standard deviation over seeds (population, ddof 0).
"""

from __future__ import annotations

import argparse
import glob
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import compare_runs  # benchmarks/compare_runs.py (the script's folder)
import numpy as np

from sb3_infonav import viz
from sb3_infonav.metrics import EpisodeResult, per_distance


def _load(path: str) -> dict[str, Any]:
    doc = json.loads(Path(path).read_text())
    if not doc.get("episodes"):
        raise ValueError(f"{path}: expected a record with its episodes (sb3-infonav evaluate's metrics.json)")
    return doc


def check_same_tasks(docs: list[dict[str, Any]], names: list[str]) -> None:
    """Refuse records that did not run one task list, naming the first that differs and where."""
    for doc, name in zip(docs[1:], names[1:]):
        compare_runs.check_same_tasks(docs[0], doc, f"{name}: its task list differs from {names[0]}'s")


def mean_over_seeds(docs: list[dict[str, Any]], names: list[str], bin_width: float) -> list[dict[str, Any]]:
    """Per distance bin, the mean and std over records of SR and SPL; the records must share one task list."""
    check_same_tasks(docs, names)
    seeds = [per_distance([EpisodeResult.from_dict(e) for e in d["episodes"]], bin_width) for d in docs]
    bins = []
    for k, first in enumerate(seeds[0]):
        row: dict[str, Any] = {"lo": first["lo"], "hi": first["hi"], "n": first["n"]}
        for key in ("sr", "spl"):
            xs = [s[k][key] for s in seeds if s[k][key] is not None]
            row[key] = float(np.mean(xs)) if xs else None
            row[f"{key}_std"] = float(np.std(xs)) if xs else None
        bins.append(row)
    return bins


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--row", action="append", required=True, help="NAME=GLOB with {targets}, one record a seed")
    p.add_argument("--baselines", default=None, help="a record with the oracle and random rows ({targets} allowed)")
    p.add_argument("--targets", default="known", choices=("known", "novel"))
    p.add_argument("--bin-width", type=float, default=1.0, help="metres")
    p.add_argument("--title", default=None)
    p.add_argument("--plot", type=Path, required=True)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    curves: dict[str, list[dict[str, Any]]] = {}
    out: dict[str, Any] = {"command": " ".join(shlex.quote(a) for a in sys.argv), "targets": args.targets, "rows": {}}
    ref: tuple[dict[str, Any], str] | None = None  # the first row's first record: every row runs its list
    for spec in args.row:
        if "=" not in spec:
            p.error(f"--row {spec!r}: expected NAME=GLOB")
        name, pattern = spec.split("=", 1)
        files = sorted(glob.glob(pattern.format(targets=args.targets)))
        if not files:
            p.error(f"--row {name}: no file matches {pattern.format(targets=args.targets)!r}")
        try:
            docs = [_load(f) for f in files]
            if ref is not None:
                check_same_tasks([ref[0], docs[0]], [ref[1], files[0]])
            bins = mean_over_seeds(docs, files, args.bin_width)
        except ValueError as e:
            p.error(str(e))
        ref = ref or (docs[0], files[0])
        label = f"{name} ({len(docs)} seeds)" if len(docs) > 1 else name
        curves[label] = bins
        out["rows"][name] = {"records": files, "bins": bins}
    if args.baselines:
        path = args.baselines.format(targets=args.targets)
        doc = json.loads(Path(path).read_text())
        if "baselines" not in doc:
            p.error(f"--baselines {path}: expected a record written with sb3-infonav evaluate --baselines")
        try:
            check_same_tasks([ref[0], doc], [ref[1], path])
        except ValueError as e:
            p.error(str(e))
        for label, row in doc["baselines"].items():
            curves[label] = row["per_distance"]
            out["rows"][label] = {"records": [path], "bins": row["per_distance"]}
    title = args.title or f"SR and SPL against the start's geodesic distance, test houses, {args.targets} targets"
    viz.plot_distance_curves(curves, args.plot, title=title)
    for name, row in out["rows"].items():
        cells = " ".join(
            f"{b['lo']:g}-{b['hi']:g} m: {100 * b['sr']:.1f}" if b["sr"] is not None else f"{b['lo']:g}-{b['hi']:g} m: -"
            for b in row["bins"]
        )
        print(f"{name}: SR by distance, %: {cells}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
