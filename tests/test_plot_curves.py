"""benchmarks/plot_curves.py: the learning-curve figure and its JSON, from run directories of `sb3-infonav train`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "plot_curves.py"


def _run_dir(root: Path, name: str, val: list[float], train: list[float]) -> Path:
    run = root / name
    run.mkdir()
    history = [
        {"timesteps": 50_000 * (i + 1), "success_rate": v, "spl": v / 2, "train_success_rate": t}
        for i, (v, t) in enumerate(zip(val, train))
    ]
    (run / "evaluations.json").write_text(json.dumps(history))
    (run / "config.yml").write_text(f"config_file: default.yml\nseed: {len(name)}\n")
    return run


def _plot(tmp_path: Path, runs: list[Path], labels: list[str]) -> list[dict]:
    out = tmp_path / "curves.png"
    cmd = [sys.executable, str(SCRIPT), *map(str, runs), "--labels", *labels, "--group-by-label", "--out", str(out)]
    proc = subprocess.run([*cmd, "--json", str(tmp_path / "curves.json")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 10_000  # a drawn figure, not an empty canvas
    return json.loads((tmp_path / "curves.json").read_text())


def test_train_validation_gap_at_the_last_evaluation(tmp_path):
    a0 = _run_dir(tmp_path, "a0", [0.2, 0.4], [0.3, 0.6])
    a1 = _run_dir(tmp_path, "a1", [0.3, 0.5], [0.3, 0.5])
    b0 = _run_dir(tmp_path, "b0", [0.1, 0.2], [0.1, 0.5])
    summary = _plot(tmp_path, [a0, a1, b0], ["A, seed 0", "A, seed 1", "B, seed 0"])
    gaps = {r["label"]: r["train_minus_val_sr_points"] for r in summary}
    assert gaps == {"A, seed 0": 20.0, "A, seed 1": 0.0, "B, seed 0": 30.0}


def test_many_runs_put_the_legend_beside_the_plots(tmp_path):
    # 16 runs (eight seeds of two models, as the README's figure): the legend leaves the axes, the figure widens
    runs = [_run_dir(tmp_path, f"r{i}", [0.1 + 0.01 * i, 0.3], [0.2, 0.5]) for i in range(16)]
    labels = [f"{m}, seed {s}" for m in ("Ours", "TD") for s in range(8)]
    _plot(tmp_path, runs, labels)
    from PIL import Image

    wide = Image.open(tmp_path / "curves.png").size[0]
    _plot(tmp_path, runs[:2], labels[:2])
    assert wide > Image.open(tmp_path / "curves.png").size[0]
