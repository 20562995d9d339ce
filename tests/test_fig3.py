"""benchmarks/fig3.py: Fig. 3 as the mean over seeds of each model's SR and SPL per start-distance bin."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "fig3.py"


def _episode(i: int, distance: float, success: bool, start_offset: int = 0) -> dict:
    return {
        "index": i,
        "task": {"scene": "SynthHouse11", "start": i + start_offset, "target_view": 7},
        "scene_category": "kitchen",
        "shortest_path_length": 4,
        "geodesic_distance": distance,
        "euclidean_distance": distance,
        "success": success,
        "spl": 0.5 if success else 0.0,
        "path_length": 8,
        "collisions": 0,
        "distance_to_goal": 0.0 if success else 1.0,
    }


def _record(path: Path, successes: list[int], start_offset: int = 0, baselines: bool = False) -> Path:
    distances = [0.5, 0.5, 1.5, 1.5]  # two tasks in each of the bins [0, 1) and [1, 2)
    doc: dict = {"episodes": [_episode(i, d, bool(s), start_offset) for i, (d, s) in enumerate(zip(distances, successes))]}
    if baselines:
        doc["baselines"] = {"oracle": {"per_distance": [{"lo": 0.0, "hi": 1.0, "n": 2, "sr": 1.0, "spl": 1.0}]}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    return path


def _rows(tmp_path: Path) -> list[str]:
    return [f"--row=A={tmp_path}/a_s*/test_{{targets}}_metrics.json", f"--row=B={tmp_path}/b_s*/test_{{targets}}_metrics.json"]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_each_bin_is_the_mean_over_seeds_with_its_spread(tmp_path):
    _record(tmp_path / "a_s0" / "test_known_metrics.json", [1, 1, 0, 0])
    _record(tmp_path / "a_s1" / "test_known_metrics.json", [1, 0, 1, 1], baselines=True)
    _record(tmp_path / "b_s0" / "test_known_metrics.json", [0, 0, 0, 1])
    out, png = tmp_path / "f.json", tmp_path / "f.png"
    baselines = f"{tmp_path}/a_s1/test_{{targets}}_metrics.json"
    proc = _run(*_rows(tmp_path), "--baselines", baselines, "--plot", str(png), "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["rows"]
    a = rows["A"]["bins"]
    # seed 0: 2 of 2 near, 0 of 2 far; seed 1: 1 of 2 near, 2 of 2 far
    assert [b["n"] for b in a] == [2, 2]
    assert [b["sr"] for b in a] == pytest.approx([0.75, 0.5])
    assert [b["sr_std"] for b in a] == pytest.approx([0.25, 0.5])
    assert [b["spl"] for b in a] == pytest.approx([0.375, 0.25])
    assert [b["sr"] for b in rows["B"]["bins"]] == pytest.approx([0.0, 0.5])
    assert rows["oracle"]["bins"][0]["sr"] == 1.0
    assert "A: SR by distance, %: 0-1 m: 75.0 1-2 m: 50.0" in proc.stdout
    assert png.stat().st_size > 10_000


def test_records_of_another_task_list_are_refused_by_name(tmp_path):
    _record(tmp_path / "a_s0" / "test_known_metrics.json", [1, 1, 0, 0])
    _record(tmp_path / "b_s0" / "test_known_metrics.json", [1, 1, 0, 0], start_offset=1)
    proc = _run(*_rows(tmp_path), "--plot", str(tmp_path / "f.png"))
    assert proc.returncode != 0 and "b_s0" in proc.stderr and "differs" in proc.stderr and "episode 0" in proc.stderr
    assert not (tmp_path / "f.png").exists()


def test_a_row_without_records_or_episodes_is_refused(tmp_path):
    proc = _run("--row", f"A={tmp_path}/none_*.json", "--plot", str(tmp_path / "f.png"))
    assert proc.returncode != 0 and "no file matches" in proc.stderr
    (tmp_path / "bare.json").write_text(json.dumps({"summary": {}}))
    proc = _run("--row", f"A={tmp_path}/bare.json", "--plot", str(tmp_path / "f.png"))
    assert proc.returncode != 0 and "expected a record with its episodes" in proc.stderr
