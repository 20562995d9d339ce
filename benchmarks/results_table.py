"""The results tables (README "Results", docs/RESULTS.md) from ``sb3-infonav evaluate`` outputs: mean ± std over seeds
per row and target split.

    python benchmarks/results_table.py --row "Ours=runs/eval/default_s*/test_{targets}" \\
        --row "TD-A3C(BC)=runs/eval/td_a3c_bc_s*/test_{targets}" --json docs/results/synthhouse_results.json

Each ``--row NAME=PATTERN[,PATTERN...]`` names globs of evaluation directories (their ``metrics.json``) or of
metrics files (the committed ``docs/results/runs/RUN/test_{targets}_metrics.json``), with ``{targets}`` standing
for known / novel. Values are % over the 250 tasks of each list; ``±`` is the standard deviation over
seeds (population, ddof 0), absent with one seed. A summary key that a record predates is computed from its
episodes; a value that some of a row's records cannot give (older ones kept no episodes) is left out as "-".
"""

from __future__ import annotations

import argparse
import glob
import json
from pathlib import Path

import numpy as np

from sb3_infonav.metrics import EpisodeResult, summarize

METRICS = [
    ("sr", "SR"),
    ("spl", "SPL"),
    ("sr_long", "SR L>=5"),
    ("spl_long", "SPL L>=5"),
    ("cr", "CR"),
    ("sr_goal_visible_at_start", "SR, goal in a start view"),
    ("sr_goal_not_visible_at_start", "SR, goal in no start view"),
    ("end_wrong_stop", "ends: wrong stop"),
    ("end_wrong_stop_near", "of which within 0.5 m"),
    ("end_step_limit", "ends: step limit"),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--row", action="append", required=True, help="NAME=GLOB[,GLOB...] with {targets}")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    out: dict = {}
    header = "| targets | model | seeds | " + " | ".join(name for _, name in METRICS) + " |"
    lines = [header, "|" + "---|" * (3 + len(METRICS))]
    for targets in ("known", "novel"):
        for spec in args.row:
            name, pattern = spec.split("=", 1)
            found = sorted(p for part in pattern.split(",") for p in glob.glob(part.format(targets=targets)))
            # an evaluation directory (its metrics.json) or a metrics file itself (docs/results/runs/*/test_*_metrics.json)
            docs = [json.loads((Path(f) if f.endswith(".json") else Path(f) / "metrics.json").read_text()) for f in found]
            for d in docs:  # a record written before a summary key existed: the key from its episodes
                if "episodes" in d and any(key not in d["summary"] for key, _ in METRICS):
                    d["summary"] = {**summarize([EpisodeResult.from_dict(e) for e in d["episodes"]]), **d["summary"]}
            if not docs:
                continue
            cells, values = [], {}
            for key, _ in METRICS:
                xs = np.array([100 * d["summary"][key] for d in docs if d["summary"].get(key) is not None])
                if len(xs) < len(docs):  # a mean over some of the row's seeds would read as one over all of them
                    xs = xs[:0]
                values[key] = {"mean": float(xs.mean()), "std": float(xs.std()), "per_seed": xs.tolist()} if len(xs) else None
                cells.append("-" if not len(xs) else f"{xs.mean():.1f}" + (f" ± {xs.std():.1f}" if len(xs) > 1 else ""))
            models = [d["config"]["model"] for d in docs]
            out.setdefault(targets, {})[name] = {"models": models, "metrics": values}
            lines.append(f"| {targets} | {name} | {len(docs)} | " + " | ".join(cells) + " |")
            if name == args.row[0].split("=", 1)[0] and docs[0].get("baselines"):
                for base, summary in docs[0]["baselines"].items():
                    s = summary.get("summary", summary)
                    row = ["-" if s.get(k) is None else f"{100 * s[k]:.1f}" for k, _ in METRICS]
                    lines.append(f"| {targets} | {base.capitalize()} | - | " + " | ".join(row) + " |")
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
