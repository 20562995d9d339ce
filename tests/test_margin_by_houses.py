"""benchmarks/margin_by_houses.py: two models' test scores and margins side by side over training-house counts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_compare_runs import _module, _record

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "margin_by_houses.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_each_group_is_compared_as_compare_runs_compares_it_and_the_groups_come_sorted(tmp_path):
    for seed in range(2):
        _record(tmp_path / f"a32_{seed}", {"known": [1, 1, 0, 0], "novel": [1, 0, 0, 0]}, 0.5)
        _record(tmp_path / f"b32_{seed}", {"known": [1, 0, 0, 0], "novel": [1, 1, seed, 0]}, 0.5)
    for seed in (3, 4, 5):
        _record(tmp_path / f"a160_{seed}", {"known": [1, 1, 1, seed % 2], "novel": [0, 1, 0, 0]}, 0.5)
        _record(tmp_path / f"b160_{seed}", {"known": [1, 1, 0, 0], "novel": [1, 1, 0, 0]}, 0.5)
    out, png = tmp_path / "m.json", tmp_path / "m.png"
    proc = _run(
        "--group", "160", f"{tmp_path}/a160_{{seed}}", f"{tmp_path}/b160_{{seed}}", "3,4,5",
        "--group", "32", f"{tmp_path}/a32_{{seed}}", f"{tmp_path}/b32_{{seed}}", "0,1",
        "--resamples", "200", "--json", str(out), "--plot", str(png),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert [g["train_houses"] for g in doc["groups"]] == [32, 160]
    assert doc["names"] == ["Ours", "TD-A3C(BC)"] and "--group 160" in doc["command"]
    for group, pattern in zip(doc["groups"], ("32_{seed}", "160_{seed}")):
        seeds = group["seeds"]
        expected = _module().compare(
            [tmp_path / ("a" + pattern.format(seed=s)) for s in seeds],
            [tmp_path / ("b" + pattern.format(seed=s)) for s in seeds],
            seeds,
            n_resamples=200,
        )
        for key in ("known_sr", "novel_sr", "known_spl", "novel_spl"):
            for field in ("a", "b", "margin", "mean_margin", "paired_t", "bootstrap_95"):
                assert group[key][field] == pytest.approx(expected[key][field], nan_ok=True), (key, field)
    assert doc["groups"][0]["known_sr"]["mean_margin"] == pytest.approx(25.0)  # 50% against 25% on both seeds
    assert "| 32 | 2 | known | SR | 50.0 | 25.0 | +25.0 |" in proc.stdout
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("group", "message"),
    [
        (["32", "runs/a", "runs/b{seed}", "0,1"], "must contain {seed}"),
        (["many", "runs/a{seed}", "runs/b{seed}", "0,1"], "HOUSES an integer"),
        (["32", "runs/a{seed}", "runs/b{seed}", "0;1"], "SEEDS comma-separated"),
        (["0", "runs/a{seed}", "runs/b{seed}", "0"], "HOUSES must be > 0"),
    ],
)
def test_a_malformed_group_is_refused_by_name(group, message):
    proc = _run("--group", *group)
    assert proc.returncode != 0 and message in proc.stderr


def test_two_groups_of_one_house_count_are_refused(tmp_path):
    proc = _run("--group", "32", "a{seed}", "b{seed}", "0", "--group", "32", "c{seed}", "d{seed}", "1")
    assert proc.returncode != 0 and "its own HOUSES" in proc.stderr
