"""benchmarks/compare_runs.py: paired margins of two models over seeds, on records as docs/results/runs/ holds them."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "compare_runs.py"


def _module():
    spec = importlib.util.spec_from_file_location("compare_runs", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _record(directory: Path, successes: dict[str, list[int]], best_val: float, tasks_offset: int = 0, houses: int = 1) -> Path:
    directory.mkdir(parents=True)
    for targets, s in successes.items():
        episodes = [
            {"task": {"scene": f"SynthHouse{11 + i % houses}", "start": i + tasks_offset}, "success": bool(x), "spl": 0.5 * x}
            for i, x in enumerate(s)
        ]
        (directory / f"test_{targets}_metrics.json").write_text(json.dumps({"summary": {}, "episodes": episodes}))
    (directory / "train_summary.json").write_text(json.dumps({"best_val_success_rate": best_val}))
    return directory


def test_margins_t_and_interval_match_their_definitions(tmp_path):
    rng = np.random.default_rng(0)
    a_dirs, b_dirs, sr_a, sr_b = [], [], [], []
    for seed in range(4):
        sa = {t: rng.binomial(1, 0.5, size=40).tolist() for t in ("known", "novel")}
        sb = {t: rng.binomial(1, 0.4, size=40).tolist() for t in ("known", "novel")}
        a_dirs.append(_record(tmp_path / f"a{seed}", sa, 0.4 + 0.01 * seed))
        b_dirs.append(_record(tmp_path / f"b{seed}", sb, 0.5))
        sr_a.append(100 * np.mean(sa["known"]))
        sr_b.append(100 * np.mean(sb["known"]))
    result = _module().compare(a_dirs, b_dirs, [0, 1, 2, 3], n_resamples=500)
    known = result["known_sr"]
    assert known["margin"] == pytest.approx(np.round(np.array(sr_a) - np.array(sr_b), 2))
    t, p = stats.ttest_rel(sr_a, sr_b)
    assert known["paired_t"] == pytest.approx(t, abs=1e-3)
    assert known["p_two_sided"] == pytest.approx(p, abs=1e-4)
    lo, hi = known["bootstrap_95"]
    assert lo < known["mean_margin"] < hi
    assert result["known_spl"]["mean_margin"] == pytest.approx(known["mean_margin"] / 2, abs=0.02)
    assert result["best_val_sr"]["margin"] == pytest.approx([-10.0, -9.0, -8.0, -7.0])


def test_records_of_different_tasks_are_refused_with_the_task_named(tmp_path):
    a = _record(tmp_path / "a0", {"known": [1, 0], "novel": [1, 1]}, 0.5)
    b = _record(tmp_path / "b0", {"known": [1, 0], "novel": [0, 1]}, 0.5, tasks_offset=1)
    with pytest.raises(ValueError, match="episode 0 ran task"):
        _module().compare([a], [b], [0])


def test_a_record_without_episodes_is_refused(tmp_path):
    a = _record(tmp_path / "a0", {"known": [1], "novel": [1]}, 0.5)
    b = tmp_path / "b0"
    b.mkdir()
    for t in ("known", "novel"):
        (b / f"test_{t}_metrics.json").write_text(json.dumps({"summary": {"sr": 1.0}}))
    with pytest.raises(ValueError, match="no 'episodes'"):
        _module().compare([a], [b], [0])


def test_the_command_line_prints_a_table_and_writes_the_json_with_its_command(tmp_path):
    for seed in range(2):
        _record(tmp_path / f"a{seed}", {"known": [1, 1, 0], "novel": [1, 0, 0]}, 0.5)
        _record(tmp_path / f"b{seed}", {"known": [1, 0, 0], "novel": [1, 0, 0]}, 0.5)
    out = tmp_path / "margin.json"
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--a", f"A={tmp_path}/a{{seed}}", "--b", f"B={tmp_path}/b{{seed}}", "--seeds", "0", "1",
         "--resamples", "100", "--json", str(out)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "| known | SR | 66.7 | 33.3 | +33.3 / +33.3 | +33.3 | 2 of 2 |" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["names"] == ["A", "B"] and "--seeds 0 1" in doc["command"]


def test_another_evaluation_of_the_same_runs_is_read_by_its_file_name(tmp_path):
    a = _record(tmp_path / "a0", {"known": [1, 0], "novel": [1, 1]}, 0.5)
    b = _record(tmp_path / "b0", {"known": [1, 0], "novel": [0, 1]}, 0.5)
    for d, known in ((a, [1, 1]), (b, [0, 0])):  # the same runs under another decoding rule
        for t in ("known", "novel"):
            episodes = [
                {"task": {"scene": "SynthHouse11", "start": i}, "success": bool(x), "spl": 0.5 * x}
                for i, x in enumerate(known)
            ]
            (d / f"test_{t}_stop_metrics.json").write_text(json.dumps({"episodes": episodes}))
    module = _module()
    assert module.compare([a], [b], [0])["known_sr"]["mean_margin"] == pytest.approx(0.0)
    stop = module.compare([a], [b], [0], 100, "test_{targets}_stop_metrics.json")
    assert stop["known_sr"]["mean_margin"] == pytest.approx(100.0)
    with pytest.raises(FileNotFoundError, match="test_known_other_metrics.json not found"):
        module.compare([a], [b], [0], 100, "test_{targets}_other_metrics.json")
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--a", f"A={tmp_path}/a{{seed}}", "--b", f"B={tmp_path}/b{{seed}}", "--seeds", "0",
         "--metrics", "test_stop_metrics.json"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode != 0 and "must contain {targets}" in proc.stderr


def _evaluation(directory: Path, name: str, successes: dict[str, list[int]], tasks_offset: int = 0) -> None:
    for t, xs in successes.items():
        episodes = [
            {"task": {"scene": "SynthHouse11", "start": i + tasks_offset}, "success": bool(x), "spl": 0.5 * x}
            for i, x in enumerate(xs)
        ]
        (directory / f"test_{t}_{name}_metrics.json").write_text(json.dumps({"episodes": episodes}))


def test_several_evaluations_of_each_run_are_averaged_task_by_task(tmp_path):
    a = _record(tmp_path / "a0", {"known": [1, 0, 0, 0], "novel": [1, 1, 0, 0]}, 0.5)
    b = _record(tmp_path / "b0", {"known": [0, 0, 0, 0], "novel": [1, 1, 0, 0]}, 0.5)
    _evaluation(a, "seed1", {"known": [1, 1, 1, 0], "novel": [1, 1, 0, 0]})
    _evaluation(b, "seed1", {"known": [0, 0, 0, 0], "novel": [1, 1, 1, 1]})
    module = _module()
    files = ["test_{targets}_metrics.json", "test_{targets}_seed1_metrics.json"]
    result = module.compare([a], [b], [0], 100, files)
    assert result["known_sr"]["mean_a"] == pytest.approx(50.0)  # (25 + 75) / 2
    assert result["novel_sr"]["mean_margin"] == pytest.approx(-25.0)  # 50 against (50 + 100) / 2
    assert result["metrics"] == files
    _evaluation(a, "seed2", {"known": [1, 0, 0, 0], "novel": [1, 1, 0, 0]}, tasks_offset=1)
    _evaluation(b, "seed2", {"known": [1, 0, 0, 0], "novel": [1, 1, 0, 0]}, tasks_offset=1)
    with pytest.raises(ValueError, match="test_{targets}_seed2_metrics.json, known targets: episode 0 ran task"):
        module.compare([a], [b], [0], 100, [files[0], "test_{targets}_seed2_metrics.json"])
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--a", f"A={tmp_path}/a{{seed}}", "--b", f"B={tmp_path}/b{{seed}}", "--seeds", "0",
         "--resamples", "100", "--metrics", *files],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "| known | SR | 50.0 | 0.0 |" in proc.stdout


def test_b_metrics_compare_two_evaluations_of_the_same_runs(tmp_path):
    """--b-metrics: the same record under two decoding rules, each task paired with itself."""
    d = _record(tmp_path / "r0", {"known": [1, 0, 0, 1], "novel": [0, 0, 1, 1]}, 0.5)
    for t, s in (("known", [1, 1, 1, 1]), ("novel", [1, 0, 1, 1])):
        episodes = [
            {"task": {"scene": "SynthHouse11", "start": i}, "success": bool(x), "spl": 0.5 * x} for i, x in enumerate(s)
        ]
        (d / f"test_{t}_rule_metrics.json").write_text(json.dumps({"summary": {}, "episodes": episodes}))
    result = _module().compare([d], [d], [0], n_resamples=200, metrics_file="test_{targets}_rule_metrics.json",
                               metrics_file_b="test_{targets}_metrics.json")  # fmt: skip
    assert result["known_sr"]["margin"] == [50.0] and result["novel_sr"]["margin"] == [25.0]
    assert result["metrics_b"] == ["test_{targets}_metrics.json"]
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--a", f"rule={tmp_path}/r{{seed}}", "--b", f"plain={tmp_path}/r{{seed}}",
         "--seeds", "0", "--metrics", "test_{targets}_rule_metrics.json", "--b-metrics", "test_{targets}_metrics.json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "| known | SR | 100.0 | 50.0 | +50.0 |" in out.stdout
    assert "best_val_sr" not in result and "| validation |" not in out.stdout  # one run, one validation


def test_no_difference_at_all_has_no_t_and_no_p():
    t, p = _module().paired_t(np.zeros(4))
    assert math.isnan(t) and math.isnan(p)
    t, p = _module().paired_t(np.full(3, -1.5))
    assert t == -math.inf and p == 0.0
    t, p = _module().paired_t(np.array([0.46, 0.5]) * 100 - np.array([0.404, 0.444]) * 100)  # equal up to rounding
    assert t == math.inf and p == 0.0


def test_a_margin_on_the_tasks_whose_goal_is_visible_reads_only_those(tmp_path):
    rng = np.random.default_rng(1)
    dirs, sr = {"a": [], "b": []}, {"a": [], "b": []}
    for seed in range(3):
        visible = rng.binomial(1, 0.4, size=50).astype(bool)
        for side, p in (("a", 0.6), ("b", 0.3)):
            s = {t: rng.binomial(1, p, size=50).tolist() for t in ("known", "novel")}
            d = _record(tmp_path / f"{side}{seed}", s, 0.5)
            for t in ("known", "novel"):  # the flag is the task's: the same in both records
                f = d / f"test_{t}_metrics.json"
                doc = json.loads(f.read_text())
                for e, v in zip(doc["episodes"], visible):
                    e["goal_visible_at_start"] = bool(v)
                f.write_text(json.dumps(doc))
            dirs[side].append(d)
            sr[side].append(100 * np.mean(np.array(s["known"])[visible]))
    result = _module().compare(dirs["a"], dirs["b"], [0, 1, 2], n_resamples=200, episodes="goal_visible")
    assert result["known_sr"]["margin"] == pytest.approx(np.round(np.array(sr["a"]) - np.array(sr["b"]), 2))
    hidden = _module().compare(dirs["a"], dirs["b"], [0, 1, 2], n_resamples=200, episodes="goal_hidden")
    assert [v + h for v, h in zip(result["known_n_episodes"], hidden["known_n_episodes"])] == [50, 50, 50]
    assert (
        _module()
        .markdown(result, "A", "B")
        .startswith(f"Tasks: goal_visible only (known {'/'.join(map(str, result['known_n_episodes']))}")
    )


def test_a_subset_of_records_without_the_visibility_flag_is_refused(tmp_path):
    a = _record(tmp_path / "a0", {"known": [1, 0], "novel": [1, 1]}, 0.5)
    b = _record(tmp_path / "b0", {"known": [1, 0], "novel": [0, 1]}, 0.5)
    with pytest.raises(ValueError, match="goal_visible_at_start"):
        _module().compare([a], [b], [0], episodes="goal_visible")


def test_a_margin_on_some_scenes_reads_only_their_tasks(tmp_path):
    def record(directory, known, scenes):
        directory.mkdir(parents=True)
        for targets in ("known", "novel"):
            episodes = [
                {"task": {"scene": sc, "start": i}, "success": bool(x), "spl": 0.5 * x}
                for i, (x, sc) in enumerate(zip(known, scenes))
            ]
            (directory / f"test_{targets}_metrics.json").write_text(json.dumps({"summary": {}, "episodes": episodes}))
        return directory

    scenes = ["SynthHouse11", "SynthHouseT1", "SynthHouseT201", "SynthHouse211"]
    a = record(tmp_path / "a0", [1, 1, 1, 0], scenes)
    b = record(tmp_path / "b0", [1, 0, 0, 1], scenes)
    added = _module().compare([a], [b], [0], n_resamples=50, scenes="SynthHouseT.*")
    assert added["known_sr"]["margin"] == [100.0] and added["known_n_episodes"] == [2]
    own = _module().compare([a], [b], [0], n_resamples=50, scenes=r"SynthHouse\d+")
    assert own["known_sr"]["margin"] == [-50.0] and own["known_n_episodes"] == [2]
    assert _module().markdown(added, "A", "B").startswith("Tasks: scenes SynthHouseT.* only (known 2; novel 2 a seed)")
    with pytest.raises(ValueError, match="no test task is left"):
        _module().compare([a], [b], [0], scenes="FloorPlan.*")
    with pytest.raises(ValueError, match="scenes must be a regular expression"):
        _module().compare([a], [b], [0], scenes="(")


def test_the_spread_splits_into_the_test_lists_share_and_the_rest():
    module = _module()
    # two seeds, two houses of two tasks each: per-house margins (points) 100, 0 (seed 0) and 50, 0 (seed 1)
    va = [np.array([1.0, 1.0, 0.0, 0.0]), np.array([1.0, 0.0, 1.0, 0.0])]
    vb = [np.array([0.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])]
    names = [["h1", "h1", "h2", "h2"]] * 2
    r = module.house_spread(va, vb, names)
    margins = [50.0, 25.0]
    within = [np.var([100.0, 0.0], ddof=1) / 2, np.var([50.0, 0.0], ddof=1) / 2]
    assert r["houses"] == [2, 2]
    assert r["seed_std"] == pytest.approx(np.std(margins, ddof=1), abs=0.01)
    assert r["list_se"] == pytest.approx(np.sqrt(np.mean(within)), abs=0.01)
    # model a alone: houses 100, 0 (seed 0) and 50, 50 (seed 1)
    assert r["a_list_se"] == pytest.approx(np.sqrt(np.mean([np.var([100.0, 0.0], ddof=1) / 2, 0.0])), abs=0.01)
    assert r["training_std"] == 0.0  # the list explains more than the seeds' spread: nothing is left for training
    table = module.spread_markdown({f"{t}_{m}": {"spread": r} for t in ("known", "novel") for m in ("sr", "spl")})
    assert "| known | SR | 2 | 17.7 | 39.5 | 0.0 |" in table
    # one house a seed: the list's part is unknown, and so is training's (not 0)
    one = module.house_spread([np.array([1.0, 0.0]), np.array([0.0, 0.0])], [np.zeros(2)] * 2, [["h1", "h1"]] * 2)
    assert one["list_se"] is None and one["training_std"] is None and one["seed_std"] == pytest.approx(35.36, abs=0.01)


def test_the_seeds_a_margin_needs_follow_from_the_spread():
    module = _module()
    # sigma^2 = 25 on this list, of it 9 the list's and 16 training's: n = (2 sigma / margin)^2 at margin 2
    need = module.seeds_for_margin({"seed_std": 5.0, "list_se": 3.0, "training_std": 4.0}, margin=2.0, longer=3.0)
    assert (need["this_list"], need["longer_list"], need["endless_list"]) == (25, 19, 16)
    # a margin twice as large needs a quarter of the seeds; never fewer than the 2 a paired t needs
    need = module.seeds_for_margin({"seed_std": 5.0, "list_se": 3.0, "training_std": 4.0}, margin=4.0)
    assert (need["this_list"], need["endless_list"]) == (7, 4)
    assert module.seeds_for_margin({"seed_std": 0.1, "list_se": 0.1, "training_std": 0.0}, 2.0)["this_list"] == 2
    assert module.seeds_for_margin({"seed_std": None, "list_se": 1.0, "training_std": None}, 2.0)["this_list"] is None
    with pytest.raises(ValueError, match="margin > 0"):
        module.seeds_for_margin({"seed_std": 5.0, "list_se": 3.0, "training_std": 4.0}, margin=0.0)


def test_spread_on_the_command_line_prints_the_seeds_a_margin_needs(tmp_path):
    for seed, (ka, kb) in enumerate(
        [([1, 1, 0, 0], [0, 1, 0, 0]), ([1, 1, 1, 0], [1, 0, 0, 0]), ([1, 0, 0, 0], [1, 0, 0, 0])]
    ):
        _record(tmp_path / f"a{seed}", {"known": ka, "novel": ka}, 0.5, houses=2)
        _record(tmp_path / f"b{seed}", {"known": kb, "novel": kb}, 0.5, houses=2)
    cmd = [sys.executable, str(SCRIPT), "--a", f"A={tmp_path}/a{{seed}}", "--b", f"B={tmp_path}/b{{seed}}",
           "--seeds", "0", "1", "2", "--resamples", "50", "--spread", "--power", "10",
           "--json", str(tmp_path / "m.json")]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert "seeds for t = 2 at a 10-point margin: this list / 3x as long / endless" in proc.stdout
    spread = json.loads((tmp_path / "m.json").read_text())["known_sr"]["spread"]
    # margins 25, 50, 0 points: sigma 25, so (2 * 25 / 10)^2 = 25 seeds on this list
    assert spread["seeds_for_margin"]["this_list"] == 25
    need = spread["seeds_for_margin"]
    assert None not in need.values() and need["this_list"] >= need["longer_list"] >= need["endless_list"] >= 2
    assert f"| 25 / {need['longer_list']} / {need['endless_list']} |" in proc.stdout
    bad = subprocess.run([*cmd[:-2], "--power", "-1"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--power must be > 0" in bad.stderr


def test_the_pairs_are_drawn_on_request(tmp_path):
    pytest.importorskip("matplotlib")
    for seed in range(2):
        _record(tmp_path / f"a{seed}", {"known": [1, 1, 0], "novel": [1, 0, 0]}, 0.5)
        _record(tmp_path / f"b{seed}", {"known": [1, 0, seed], "novel": [1, 0, 0]}, 0.5)
    png = tmp_path / "figs" / "pairs.png"
    subprocess.run(
        [sys.executable, str(SCRIPT), "--a", f"A={tmp_path}/a{{seed}}", "--b", f"B={tmp_path}/b{{seed}}", "--seeds", "0", "1",
         "--resamples", "50", "--plot", str(png)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_a_tie_reads_as_zero_not_minus_zero(tmp_path):
    # SRs 0/6/1 of 7 against 6/1/0 of 7: equal means, whose float differences average to -2e-15
    a_dirs, b_dirs = [], []
    for seed, (x, y) in enumerate(zip((0, 6, 1), (6, 1, 0))):
        a_dirs.append(_record(tmp_path / f"a{seed}", {t: [1] * x + [0] * (7 - x) for t in ("known", "novel")}, 0.5))
        b_dirs.append(_record(tmp_path / f"b{seed}", {t: [1] * y + [0] * (7 - y) for t in ("known", "novel")}, 0.5))
    module = _module()
    result = module.compare(a_dirs, b_dirs, [0, 1, 2], n_resamples=100)
    known = result["known_sr"]
    assert known["mean_margin"] == 0.0 and math.copysign(1.0, known["mean_margin"]) == 1.0
    assert math.copysign(1.0, known["paired_t"]) == 1.0
    row = next(line for line in module.markdown(result, "A", "B").splitlines() if line.startswith("| known | SR"))
    assert "| +0.0 | 2 of 3 | 0.00 (1.000) |" in row
