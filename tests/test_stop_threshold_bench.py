"""benchmarks/stop_threshold.py: its grid of evaluations reused from disk, the group means and the chosen threshold."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "stop_threshold.py"


def _metrics(path: Path, sr: float) -> None:
    path.mkdir(parents=True)
    summary = {"sr": sr, "spl": sr / 2, "end_wrong_stop": 1 - sr, "end_wrong_stop_near": 0.1, "end_step_limit": 0.0}
    (path / "metrics.json").write_text(json.dumps({"summary": summary}))


def test_reuses_written_evaluations_and_picks_the_best_mean(tmp_path):
    srs = {  # (name, tau, targets) -> SR; model b is best at 0.3, a at 0; their mean is best at 0.3
        ("a", "0", "known"): 0.40, ("a", "0", "novel"): 0.30, ("a", "0.3", "known"): 0.38, ("a", "0.3", "novel"): 0.30,
        ("b", "0", "known"): 0.20, ("b", "0", "novel"): 0.20, ("b", "0.3", "known"): 0.30, ("b", "0.3", "novel"): 0.26,
    }  # fmt: skip
    for (name, tau, targets), sr in srs.items():
        _metrics(tmp_path / "grid" / name / f"val_{targets}_{tau}", sr)
        (tmp_path / f"{name}.zip").write_bytes(b"")
    out = tmp_path / "grid.json"
    models = [f"G/{n}={tmp_path / n}.zip" for n in ("a", "b")]
    cmd = [sys.executable, str(SCRIPT), "--taus", "0", "0.3", "--root", str(tmp_path / "grid"), "--json", str(out)]
    done = subprocess.run([*cmd, "--models", *models], capture_output=True, text=True, check=True)
    assert "| G (2) | 0.3 (best) | 34.0 | 17.0 | 28.0 | 14.0 |" in done.stdout
    doc = json.loads(out.read_text())
    group = doc["groups"]["G"]
    assert group["best_tau"] == 0.3 and group["models"] == ["a", "b"]
    assert group["by_tau"]["0"]["mean_sr"] == pytest.approx((0.30 + 0.25) / 2)
    assert doc["models"]["b"]["0.3"]["known"]["sr"] == 0.30
    assert doc["command"].startswith("python benchmarks/stop_threshold.py")


def test_refuses_a_malformed_model_and_a_missing_file(tmp_path):
    for spec, words in (("nogroup=x.zip", "GROUP/NAME=MODEL.zip"), (f"G/a={tmp_path}/none.zip", "is not a file")):
        done = subprocess.run(
            [sys.executable, str(SCRIPT), "--taus", "0", "--root", str(tmp_path), "--models", spec],
            capture_output=True,
            text=True,
        )
        assert done.returncode != 0 and words in done.stderr


def test_a_move_temperature_reads_its_own_evaluations(tmp_path):
    for suffix, sr in (("", 0.2), ("_T1.5", 0.4)):
        _metrics(tmp_path / "grid" / "a" / f"val_known_0.8{suffix}", sr)
    (tmp_path / "a.zip").write_bytes(b"")
    cmd = [sys.executable, str(SCRIPT), "--taus", "0.8", "--targets", "known", "--root", str(tmp_path / "grid")]
    cmd += ["--models", f"G/a={tmp_path / 'a'}.zip", "--json", str(tmp_path / "t.json")]
    for extra, sr in (([], 0.2), (["--move-temperature", "1.5"], 0.4)):
        subprocess.run([*cmd, *extra], capture_output=True, text=True, check=True)
        doc = json.loads((tmp_path / "t.json").read_text())
        assert doc["models"]["a"]["0.8"]["known"]["sr"] == sr
    assert doc["move_temperature"] == 1.5
    done = subprocess.run([*cmd, "--move-temperature", "0"], capture_output=True, text=True)
    assert done.returncode != 0 and "--move-temperature must be a finite number > 0" in done.stderr
