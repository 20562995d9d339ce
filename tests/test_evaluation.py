"""Evaluation: metric math, the reference policies, the episode loop, `sb3-infonav evaluate` and its files."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
import pytest

import sb3_infonav  # noqa: F401  (registers the env ids)
from sb3_infonav import viz
from sb3_infonav.cli import main
from sb3_infonav.evaluation import (
    EvalPolicy,
    ModelPolicy,
    OraclePolicy,
    RandomPolicy,
    assign_tasks,
    evaluate,
    make_env,
    replay_states,
    sample_tasks,
)
from sb3_infonav.metrics import SPL, EpisodeRecorder, EpisodeResult, PathLength, Success, per_category, per_distance, summarize
from sb3_infonav.scenes.scene_graph import FORWARD, ROTATE_CW, STOP
from sb3_infonav.scenes.tasks import save_tasks

ENV = "InfoNav/TestHouse-v0"
RES = 36  # the smallest side SB3's NatureCNN accepts: keeps the test model fast


def episode(
    index: int = 0,
    success: bool = True,
    shortest: int = 5,
    path: int = 5,
    collisions: int = 0,
    geo: float = 2.0,
    euc: float = 2.0,
    category: str = "kitchen",
) -> EpisodeResult:
    """A hand-made episode record; SPL computed the way the env and SPL measure do."""
    spl = shortest / max(path, shortest) if success else 0.0
    task = {"scene": "s", "start": 0, "goal_object": 1, "goal_class": "Fridge", "target_view": 1}
    return EpisodeResult(index, task, category, shortest, geo, euc, success, spl, path, collisions, 0.0)


def reset_info(shortest: int, geo: float = 1.0) -> dict:
    task = {"scene": "s", "start": 0, "goal_object": 1, "goal_class": "Fridge", "target_view": 1}
    return {
        "task": task,
        "scene_category": "kitchen",
        "shortest_path_length": shortest,
        "geodesic_distance": geo,
        "euclidean_distance": geo,
    }


def step_info(geo: float, collided: bool = False, end: dict | None = None) -> dict:
    return {"geodesic_distance": geo, "collided": collided, **(end or {})}


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread():
    """Tiny models on shared cores: more torch threads only contend."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


# ---------------------------------------------------------------------------------------------- metric math
def test_spl_counts_the_stop():
    # l = 3 (two moves and the stop): stopping after exactly three actions is a perfect episode
    rec = EpisodeRecorder(0, reset_info(3))
    rec.step(FORWARD, 0.0, step_info(0.5))
    rec.step(FORWARD, 0.0, step_info(0.0))
    rec.step(STOP, 10.0, step_info(0.0, end={"is_success": True}))
    r = rec.finish()
    assert (r.success, r.path_length, r.spl) == (True, 3, 1.0)
    # two extra actions (one into a wall): SPL = 3 / 5, one collision
    rec = EpisodeRecorder(1, reset_info(3))
    for geo, collided in ((1.0, True), (0.5, False), (0.5, False), (0.0, False)):
        rec.step(FORWARD, 0.0, step_info(geo, collided))
    rec.step(STOP, 10.0, step_info(0.0, end={"is_success": True}))
    r = rec.finish()
    assert (r.path_length, r.collisions) == (5, 1)
    assert r.spl == pytest.approx(3 / 5)
    # a wrong stop scores 0 whatever its length
    rec = EpisodeRecorder(2, reset_info(3))
    rec.step(STOP, 0.0, step_info(1.0, end={"is_success": False}))
    r = rec.finish()
    assert (r.success, r.spl, r.path_length, r.distance_to_goal) == (False, 0.0, 1, 1.0)


def test_measures_are_named_objects():
    assert {m.uuid for m in (Success, SPL, PathLength)} == {"success", "spl", "path_length"}
    m = SPL()
    m.reset_metric(reset_info(4))
    for _ in range(7):
        m.update_metric(FORWARD, step_info(0.0))
    m.update_metric(STOP, step_info(0.0, end={"is_success": True}))
    assert m.get_metric() == pytest.approx(4 / 8)


def test_summary_long_subset_p_and_cr():
    eps = [
        episode(0, success=True, shortest=3, path=3, geo=1.0, euc=1.0),  # short, ratio 1 -> P
        episode(1, success=True, shortest=5, path=10, geo=2.1, euc=2.0, collisions=2),  # long, ratio 1.05 -> P
        episode(2, success=False, shortest=8, path=100, geo=2.2, euc=2.0, collisions=1),  # long, ratio 1.1 -> P (closed)
        episode(3, success=False, shortest=4, path=2, geo=3.0, euc=2.0),  # short, ratio 1.5
        episode(4, success=True, shortest=2, path=2, geo=0.0, euc=0.0),  # rotate-only task: 0/0 counts as straight
    ]
    s = summarize(eps)
    assert s["n_episodes"] == 5 and s["n_long"] == 2
    assert s["sr"] == pytest.approx(3 / 5)
    assert s["spl"] == pytest.approx((1 + 0.5 + 0 + 0 + 1) / 5)
    assert s["sr_long"] == pytest.approx(1 / 2)
    assert s["spl_long"] == pytest.approx(0.5 / 2)
    assert s["p"] == pytest.approx(4 / 5)
    assert s["cr"] == pytest.approx(2 / 5)
    assert math.isinf(episode(geo=1.0, euc=0.0).geodesic_ratio)
    # no long task: its rates are None (null in JSON, "-" in the table), never 0
    assert summarize(eps[:1])["sr_long"] is None


def test_per_category_and_distance_bins():
    eps = [
        episode(0, success=True, geo=0.5, category="kitchen"),
        episode(1, success=False, geo=0.9, category="bedroom"),
        episode(2, success=True, shortest=5, path=10, geo=2.0, category="kitchen"),
    ]
    cats = per_category(eps)
    assert list(cats) == ["bedroom", "kitchen"]
    assert cats["kitchen"]["sr"] == 1.0 and cats["bedroom"]["sr"] == 0.0
    bins = per_distance(eps, bin_width=1.0)
    assert [(b["lo"], b["hi"], b["n"]) for b in bins] == [(0.0, 1.0, 2), (1.0, 2.0, 0), (2.0, 3.0, 1)]
    assert bins[0]["sr"] == 0.5 and bins[1]["sr"] is None and bins[2]["spl"] == 0.5
    with pytest.raises(ValueError, match="bin_width"):
        per_distance(eps, 0.0)


def test_table_has_a_row_per_category_and_records_round_trip(capsys):
    from sb3_infonav.cli.evaluate import print_table
    from sb3_infonav.metrics import EvaluationResult

    eps = [episode(0, category="kitchen"), episode(1, success=False, category="bedroom", shortest=7, path=100)]
    print_table([EvaluationResult("ours", {}, eps), EvaluationResult("random", {}, eps[1:])], "title")
    out = capsys.readouterr().out
    rows = {line.split("│")[1].strip(): line for line in out.splitlines() if line.count("│") > 5}
    assert set(rows) >= {"ours", "kitchen", "bedroom", "random"}
    assert "50.0" in rows["ours"] and "100.0" in rows["kitchen"]
    assert [EpisodeResult.from_dict(e.to_dict()) for e in eps] == eps


def test_assign_tasks_is_a_fixed_partition():
    parts = assign_tasks(7, 3)
    assert parts == [[0, 3, 6], [1, 4], [2, 5]]
    assert assign_tasks(2, 4) == [[0], [1]]  # never an idle worker


# ---------------------------------------------------------------------------------------------- episode loop
@pytest.fixture(scope="module")
def test_env():
    return make_env(ENV, {"targets": "all"})


@pytest.fixture(scope="module")
def tasks(test_env):
    return sample_tasks(test_env, 16, seed=3)


def test_recorded_metrics_match_the_env_and_replay(test_env, tasks):
    """The measures agree with the env's own end-of-episode info; replaying the actions finds the same collisions."""
    env = gym.make(ENV, targets="all")
    rng = np.random.default_rng(0)
    for task in tasks[:8]:
        _, info = env.reset(options={"task": task})
        rec = EpisodeRecorder(0, info)
        done = False
        while not done:
            a = int(rng.integers(7))
            _, reward, term, trunc, info = env.step(a)
            rec.step(a, reward, info)
            done = term or trunc
        r = rec.finish()
        assert (r.success, r.path_length, r.collisions) == (info["is_success"], info["path_length"], info["collisions"])
        assert r.spl == pytest.approx(info["spl"])
        scene = test_env.scene_graph(task.scene)
        states = replay_states(scene, task.start, r.actions)
        moves = [a != STOP for a in r.actions]
        stuck = sum(m and s0 == s1 for m, s0, s1 in zip(moves, states[:-1], states[1:]))
        assert stuck == r.collisions
        assert env.unwrapped._state == states[-1]


def test_oracle_scores_one(tasks):
    res = evaluate(ENV, tasks, OraclePolicy(), {"targets": "all"}, progress=False)
    s = res.summary
    assert s["n_episodes"] == len(tasks)
    assert s["sr"] == 1.0 and s["spl"] == 1.0 and s["cr"] == 0.0
    assert s["n_long"] > 0 and s["sr_long"] == 1.0 and s["spl_long"] == 1.0
    assert [e.index for e in res.episodes] == list(range(len(tasks)))
    assert all(e.task == t.to_dict() for e, t in zip(res.episodes, tasks))


class _CountingRecurrentModel:
    """Stands in for a recurrent SB3 model: its state counts steps and must be reset by episode_start."""

    def __init__(self) -> None:
        self.calls = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        n = len(episode_start)
        count = np.zeros(n, dtype=np.int64) if state is None else state.copy()
        count[np.asarray(episode_start, dtype=bool)] = 0
        count += 1
        self.calls += 1
        return np.where(count == 3, STOP, ROTATE_CW), count


def test_model_loop_passes_state_and_episode_start(tasks):
    model = _CountingRecurrentModel()
    res = evaluate(ENV, tasks[:5], ModelPolicy(model), {"targets": "all"}, progress=False)
    # without the episode_start reset every episode after the first would stop after one or two actions
    assert [e.path_length for e in res.episodes] == [3] * 5
    assert model.calls >= 3


def test_random_policy_is_independent_of_worker_layout(tasks):
    one = evaluate(ENV, tasks, RandomPolicy(seed=5), {"targets": "all"}, n_envs=1, progress=False)
    two = evaluate(ENV, tasks, RandomPolicy(seed=5), {"targets": "all"}, n_envs=2, progress=False)
    assert [e.to_dict() for e in one.episodes] == [e.to_dict() for e in two.episodes]
    assert one.summary["sr"] < 0.5  # the floor row
    other = evaluate(ENV, tasks, RandomPolicy(seed=6), {"targets": "all"}, progress=False)
    assert [e.actions for e in other.episodes] != [e.actions for e in one.episodes]


def test_policy_interface_is_abstract():
    with pytest.raises(NotImplementedError):
        EvalPolicy().act(None, None, np.ones(1, bool))


# ---------------------------------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory) -> Path:
    """A plain SB3 A2C MultiInputPolicy trained for a few hundred steps on TestHouse at 36 px."""
    from stable_baselines3 import A2C

    env = gym.make(ENV, resolution=RES, targets="all")
    model = A2C(
        "MultiInputPolicy",
        env,
        n_steps=8,
        seed=0,
        device="cpu",
        policy_kwargs={"features_extractor_kwargs": {"cnn_output_dim": 16}, "net_arch": [32]},
    )
    model.learn(200)
    path = tmp_path_factory.mktemp("model") / "tiny.zip"
    model.save(path)
    return path


@pytest.fixture(scope="module")
def task_file(tmp_path_factory, test_env) -> Path:
    return save_tasks(sample_tasks(test_env, 10, seed=11), tmp_path_factory.mktemp("tasks") / "tasks.json")


def _png(path: str | Path) -> tuple[int, int]:
    img = cv2.imread(str(path))
    assert img is not None, f"{path} does not decode"
    return img.shape[1], img.shape[0]


def test_cli_oracle_writes_json_pngs_and_video(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(
        [
            "evaluate",
            "--policy",
            "oracle",
            "--env",
            ENV,
            "--targets",
            "all",
            "--episodes",
            "12",
            "--out",
            str(out),
            "--video",
            "1",
            "--maps",
            "2",
            "--baselines",
            "--seed",
            "1",
        ]
    )
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["schema"] == "sb3-infonav/evaluation/v1" and doc["label"] == "oracle"
    assert set(doc["summary"]) >= {"sr", "spl", "sr_long", "spl_long", "p", "cr", "n_episodes"}
    assert doc["summary"]["sr"] == 1.0 and doc["summary"]["spl"] == 1.0
    assert list(doc["per_category"]) == ["kitchen"]
    assert sum(b["n"] for b in doc["per_distance"]) == 12
    assert len(doc["episodes"]) == 12 and doc["config"]["n_tasks"] == 12
    assert doc["baselines"]["random"]["summary"]["n_episodes"] == 12
    assert doc["baselines"]["random"]["config"]["policy"] == "random" and doc["config"]["policy"] == "oracle"
    printed = capsys.readouterr().out
    assert "SR L≥5" in printed and "oracle" in printed and "random" in printed

    assert _png(doc["files"]["distance_plot"]) == viz.DISTANCE_PLOT_SIZE
    assert len(doc["files"]["maps"]) == 2  # the oracle never fails: two successes
    for p in doc["files"]["maps"]:
        assert _png(p) == viz.MAP_PANEL_SIZE
    assert _png(doc["files"]["trajectories"]) == viz.trajectory_grid_size(2, 0)
    (video,) = doc["files"]["videos"]
    cap = cv2.VideoCapture(video)
    ok, frame = cap.read()
    assert ok and (frame.shape[1], frame.shape[0]) == viz.video_frame_size()
    # one frame per state plus the held last frame
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == doc["episodes"][0]["path_length"] + 1 + 4
    # the written task list replays the same episodes
    again = tmp_path / "again"
    main(
        [
            "evaluate",
            "--policy",
            "oracle",
            "--env",
            ENV,
            "--targets",
            "all",
            "--tasks",
            doc["files"]["tasks"],
            "--out",
            str(again),
            "--maps",
            "0",
        ]
    )
    assert json.loads((again / "metrics.json").read_text())["episodes"] == doc["episodes"]


def test_cli_split_all_opens_every_scene(tmp_path, monkeypatch):
    from sb3_infonav import evaluation as ev

    seen = []
    real = ev.make_env
    monkeypatch.setattr(ev, "make_env", lambda env_id, kwargs: seen.append(dict(kwargs)) or real(env_id, kwargs))
    args = ["evaluate", "--policy", "oracle", "--env", ENV, "--targets", "all", "--episodes", "2", "--maps", "0"]
    assert main([*args, "--split", "all", "--out", str(tmp_path / "all")]) == 0
    assert seen and all(kw["split"] is None for kw in seen)
    seen.clear()
    assert main([*args, "--split", "val", "--out", str(tmp_path / "val")]) == 0
    assert seen and all(kw["split"] == "val" for kw in seen)


def test_cli_random_has_failures_on_the_map(tmp_path):
    out = tmp_path / "eval"
    main(
        [
            "evaluate",
            "--policy",
            "random",
            "--env",
            ENV,
            "--targets",
            "all",
            "--episodes",
            "8",
            "--out",
            str(out),
            "--maps",
            "1",
        ]
    )
    doc = json.loads((out / "metrics.json").read_text())
    n_succ = sum(e["success"] for e in doc["episodes"])
    assert n_succ < 8
    assert _png(doc["files"]["trajectories"]) == viz.trajectory_grid_size(min(n_succ, 1), 1)


def test_cli_model_is_deterministic_on_a_task_list(tiny_model, task_file, tmp_path):
    """Same model and tasks give the same numbers twice, with one process and with two (sampled actions, seeded)."""
    runs = {}
    for name, n_envs in (("a", 1), ("b", 1), ("c", 2), ("d", 2)):
        out = tmp_path / name
        assert (
            main(
                [
                    "evaluate",
                    str(tiny_model),
                    "--env",
                    ENV,
                    "--targets",
                    "all",
                    "--tasks",
                    str(task_file),
                    "--n-envs",
                    str(n_envs),
                    "--out",
                    str(out),
                    "--maps",
                    "1",
                    "--device",
                    "cpu",
                ]
            )
            == 0
        )
        runs[name] = json.loads((out / "metrics.json").read_text())
    a = runs["a"]
    assert a["label"] == "tiny" and a["config"]["algo"] == "a2c" and a["config"]["env_kwargs"]["resolution"] == RES
    assert a["summary"]["n_episodes"] == 10
    for x, y in (("a", "b"), ("c", "d")):
        assert runs[x]["summary"] == runs[y]["summary"]
        assert runs[x]["episodes"] == runs[y]["episodes"]
    assert _png(a["files"]["distance_plot"]) == viz.DISTANCE_PLOT_SIZE


def test_cli_deterministic_model_matches_across_workers(tiny_model, task_file, tmp_path):
    docs = []
    for n_envs in (1, 2):
        out = tmp_path / f"n{n_envs}"
        main(
            [
                "evaluate",
                str(tiny_model),
                "--env",
                ENV,
                "--targets",
                "all",
                "--tasks",
                str(task_file),
                "--deterministic",
                "--n-envs",
                str(n_envs),
                "--out",
                str(out),
                "--maps",
                "0",
                "--algo",
                "a2c",
            ]
        )
        docs.append(json.loads((out / "metrics.json").read_text()))
    assert docs[0]["episodes"] == docs[1]["episodes"]


def test_cli_reads_prev_collision_from_the_model(tmp_path, tiny_model, task_file):
    """A model trained with prev_collision=True is evaluated with it, unasked; a mismatch is named."""
    from stable_baselines3 import A2C

    env = gym.make(ENV, resolution=RES, targets="all", prev_collision=True)
    model = A2C("MultiInputPolicy", env, n_steps=8, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    model.save(tmp_path / "bump.zip")
    argv = ["--env", ENV, "--targets", "all", "--tasks", str(task_file), "--maps", "0"]
    assert main(["evaluate", str(tmp_path / "bump.zip"), *argv, "--out", str(tmp_path / "a")]) == 0
    doc = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert doc["config"]["env_kwargs"]["prev_collision"] is True and doc["summary"]["n_episodes"] == 10
    with pytest.raises(SystemExit) as e:
        main(["evaluate", str(tiny_model), *argv, "--env-kwargs", '{"prev_collision": true}', "--out", str(tmp_path / "b")])
    assert "'prev_action'" in str(e.value) and "Discrete(8)" in str(e.value) and "Discrete(15)" in str(e.value)


# ---------------------------------------------------------------------------------------------- errors
def test_cli_errors_name_the_input(tmp_path, tiny_model):
    def error(*argv: str) -> str:
        with pytest.raises(SystemExit) as e:
            main(["evaluate", *argv, "--out", str(tmp_path / "x")])
        return str(e.value)

    assert "MODEL.zip" in error("--env", ENV)
    missing = tmp_path / "nope.zip"
    assert str(missing) in error(str(missing), "--env", ENV)
    assert "InfoNav/NoSuchHouse-v0" in error("--policy", "oracle", "--env", "InfoNav/NoSuchHouse-v0")
    assert "--resolution" in error(str(tiny_model), "--env", ENV, "--resolution", "40")
    bad = tmp_path / "bad.json"
    good = {"scene": "testhouse", "start": 0, "goal_object": 1, "goal_class": "Fridge", "target_view": 5}
    bad.write_text(json.dumps([{**good, "scene": "attic"}, {**good, "start": 10**6}, {"scene": "testhouse"}]))
    msg = error("--policy", "oracle", "--env", ENV, "--tasks", str(bad))
    assert str(bad) in msg and "3 bad entries" in msg
    assert "entry 0" in msg and "attic" in msg and "entry 1" in msg and "entry 2" in msg
    (tmp_path / "broken.json").write_text("{not json")
    assert "not valid JSON" in error("--policy", "oracle", "--env", ENV, "--tasks", str(tmp_path / "broken.json"))


def test_evaluate_leaves_the_callers_random_streams_alone(tasks):
    """A validation run inside training must not rewind the training's generators."""
    import random

    import torch

    def draws() -> tuple:
        return random.random(), np.random.rand(), float(torch.rand(1))  # noqa: NPY002

    torch.manual_seed(123), np.random.seed(123), random.seed(123)  # noqa: NPY002
    expected = draws()
    torch.manual_seed(123), np.random.seed(123), random.seed(123)  # noqa: NPY002
    evaluate(ENV, tasks[:2], RandomPolicy(), {"targets": "all"}, seed=7, progress=False)
    assert draws() == expected


def _tiny(algo: str, env: gym.Env):
    """A tiny model of each loadable class, trained for a few updates."""
    if algo == "infonav_a2c":
        mod = pytest.importorskip("sb3_infonav.infonav_a2c")
        kwargs = {"state_dim": 32, "latent_dim": 16, "controller_arch": [32]}
        return mod.InfoNavA2C("MultiInputPolicy", env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs)
    if algo == "gated_lstm":  # InfoNavA2C with the recurrent Gated-LSTM-A3C(BC) policy
        mod = pytest.importorskip("sb3_infonav.infonav_a2c")
        kwargs = {"state_dim": 32, "controller_arch": [32], "lstm_hidden_size": 16}
        return mod.InfoNavA2C("GatedLSTMPolicy", env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs)
    contrib = pytest.importorskip("sb3_contrib")
    kwargs = {"features_extractor_kwargs": {"cnn_output_dim": 16}, "lstm_hidden_size": 16, "net_arch": [16]}
    return contrib.RecurrentPPO(
        "MultiInputLstmPolicy", env, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu", policy_kwargs=kwargs
    )


@pytest.mark.parametrize("algo", ["infonav_a2c", "recurrent_ppo", "gated_lstm"])
def test_cli_loads_other_algorithms(algo, tmp_path, task_file):
    """--algo auto finds the class from the saved policy; a recurrent policy repeats itself on a task list."""
    model = _tiny(algo, gym.make(ENV, resolution=RES, targets="all"))
    model.learn(32)
    model.save(tmp_path / "m.zip")

    def evaluate(out: Path, n_envs: int) -> dict:
        argv = ["evaluate", str(tmp_path / "m.zip"), "--env", ENV, "--targets", "all", "--tasks", str(task_file)]
        argv += ["--episodes", "4", "--out", str(out), "--maps", "0", "--device", "cpu", "--n-envs", str(n_envs)]
        assert main(argv) == 0
        return json.loads((out / "metrics.json").read_text())

    docs = [evaluate(tmp_path / f"out{k}", n_envs=k + 1) for k in range(2)]
    assert docs[0]["config"]["algo"] == ("infonav_a2c" if algo == "gated_lstm" else algo)
    assert docs[0]["summary"]["n_episodes"] == 4
    if algo != "infonav_a2c":  # recurrent, sampled actions: the same layout (n_envs) gives the same numbers
        assert evaluate(tmp_path / "again", n_envs=2)["episodes"] == docs[1]["episodes"]


def test_sample_tasks_takes_an_env_task_list_as_is(tasks):
    env = make_env(ENV, {"targets": "all", "tasks": [t.to_dict() for t in tasks[:3]]})
    assert sample_tasks(env, 10) == tasks[:3]  # never wraps around into repeats
    assert sample_tasks(env, 2) == tasks[:2]


def test_episode_ends_and_start_visibility(tasks):
    oracle = evaluate(ENV, tasks, OraclePolicy(), {"targets": "all"}, progress=False).summary
    assert oracle["end_success"] == 1.0 and oracle["end_wrong_stop"] == oracle["end_step_limit"] == 0.0
    rnd = evaluate(ENV, tasks, RandomPolicy(seed=5), {"targets": "all"}, progress=False)
    s = rnd.summary
    assert s["end_success"] + s["end_wrong_stop"] + s["end_step_limit"] == pytest.approx(1.0)
    for e in rnd.episodes:
        assert e.end == ("success" if e.success else "wrong_stop" if e.actions[-1] == STOP else "step_limit")
        assert e.end != "step_limit" or e.path_length == 100
    # the reset info says whether a start view shows the goal, and the split adds up
    n_seen = s["n_goal_visible_at_start"]
    assert all(e.goal_visible_at_start is not None for e in rnd.episodes)
    seen = [e for e in rnd.episodes if e.goal_visible_at_start]
    assert n_seen == len(seen)
    if seen:
        assert s["sr_goal_visible_at_start"] == pytest.approx(np.mean([e.success for e in seen]))


def test_near_miss_share_counts_wrong_stops_close_to_the_goal_only():
    def ending(last: int, distance: float, success: bool = False) -> EpisodeResult:
        e = episode(success=success, path=3)
        return dataclasses.replace(e, actions=[FORWARD, FORWARD, last], distance_to_goal=distance)

    episodes = [
        ending(STOP, 0.0, success=True),  # success: not a miss
        ending(STOP, 0.0),  # at a goal place, facing away
        ending(STOP, 0.5000001),  # float32 geodesic of two 0.25 m moves
        ending(STOP, 0.75),  # a wrong stop, but not near
        ending(FORWARD, 0.25),  # near, but the step limit ended it
    ]
    s = summarize(episodes)
    assert s["end_wrong_stop"] == pytest.approx(3 / 5)
    assert s["end_wrong_stop_near"] == pytest.approx(2 / 5)


# ---------------------------------------------------------------------------------------------- stop threshold
@pytest.mark.parametrize("algo", ["a2c", "infonav_a2c"])
def test_stop_threshold_masks_unlikely_stops_only(algo, tasks, tiny_model):
    """Stops sampled below the threshold never happen; a threshold under every stop probability changes nothing
    of the stop's chances, and the episodes do not depend on the worker layout."""
    import torch
    from stable_baselines3 import A2C

    if algo == "a2c":
        model = A2C.load(tiny_model, device="cpu")
    else:
        model = _tiny(algo, gym.make(ENV, resolution=RES, targets="all"))
    env_kwargs = {"targets": "all", "resolution": RES}
    probs = []
    env = gym.make(ENV, **env_kwargs)
    for task in tasks[:4]:
        obs, _ = env.reset(options={"task": task})
        obs_t, _ = model.policy.obs_to_tensor(obs)
        with torch.no_grad():
            probs.append(float(model.policy.get_distribution(obs_t).distribution.probs[0, STOP]))
    # a young policy is close to uniform: its stop probability is near 1/7 everywhere
    assert 0.05 < min(probs) and max(probs) < 0.4
    masked = evaluate(ENV, tasks[:4], ModelPolicy(model, stop_threshold=0.5), env_kwargs, progress=False)
    assert all(STOP not in e.actions for e in masked.episodes)
    assert all(e.end == "step_limit" and e.path_length == 100 for e in masked.episodes)
    low = [
        evaluate(ENV, tasks[:4], ModelPolicy(model, stop_threshold=0.01), env_kwargs, n_envs=n, progress=False) for n in (1, 2)
    ]
    assert [e.to_dict() for e in low[0].episodes] == [e.to_dict() for e in low[1].episodes]
    assert sum(e.actions[-1] == STOP for e in low[0].episodes) >= 3  # a stop of ~1/7 a step ends most in 100 steps


def test_stop_threshold_errors_name_the_conflict(tiny_model, task_file, tmp_path):
    from stable_baselines3 import A2C

    model = A2C.load(tiny_model, device="cpu")
    with pytest.raises(ValueError, match=r"stop_threshold must be in \[0, 1\), got 1.0"):
        ModelPolicy(model, stop_threshold=1.0)
    with pytest.raises(ValueError, match="deterministic=True"):
        ModelPolicy(model, deterministic=True, stop_threshold=0.3)
    recurrent = _tiny("recurrent_ppo", gym.make(ENV, resolution=RES, targets="all"))
    with pytest.raises(ValueError, match="feed-forward"):
        ModelPolicy(recurrent, stop_threshold=0.3)
    with pytest.raises(ValueError, match="feed-forward"):
        ModelPolicy(_tiny("gated_lstm", gym.make(ENV, resolution=RES, targets="all")), move_temperature=2.0)
    argv = ["evaluate", "--env", ENV, "--targets", "all", "--tasks", str(task_file), "--out", str(tmp_path / "x")]
    for extra, words in (
        ([str(tiny_model), "--stop-threshold", "-0.1"], "--stop-threshold must be in [0, 1), got -0.1"),
        ([str(tiny_model), "--stop-threshold", "0.3", "--deterministic"], "--deterministic"),
        (["--policy", "oracle", "--stop-threshold", "0.3"], "--policy oracle"),
    ):
        with pytest.raises(SystemExit) as e:
            main([*argv, *extra])
        assert words in str(e.value)
    assert main([*argv, str(tiny_model), "--stop-threshold", "0.3", "--maps", "0"]) == 0
    doc = json.loads((tmp_path / "x" / "metrics.json").read_text())
    assert doc["config"]["stop_threshold"] == 0.3


def test_temper_moves_flattens_the_movements_and_keeps_stop():
    import torch

    from sb3_infonav.policies import temper_moves

    assert STOP == 6  # stop is the last column below
    probs = torch.tensor([[0.5, 0.2, 0.1, 0.1, 0.05, 0.05, 0.0], [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.7]])
    assert torch.equal(temper_moves(probs, 1.0), probs)
    for t in (0.5, 2.0, 1e6):
        out = temper_moves(probs, t)
        assert torch.allclose(out[:, STOP], probs[:, STOP]) and torch.allclose(out.sum(1), torch.ones(2))
        moves = [a for a in range(7) if a != STOP]
        expected = probs[0, moves].pow(1 / t)
        expected = expected / expected.sum() * probs[0, moves].sum()
        assert torch.allclose(out[0, moves], expected, atol=1e-6)
    flat = temper_moves(probs, 1e6)[0, [a for a in range(7) if a != STOP]]
    assert torch.allclose(flat, flat[0].expand_as(flat), atol=1e-4)  # a very high temperature: uniform movements


def test_move_temperature_errors_and_record(tiny_model, task_file, tmp_path):
    from stable_baselines3 import A2C

    model = A2C.load(tiny_model, device="cpu")
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="move_temperature must be a finite number > 0"):
            ModelPolicy(model, move_temperature=bad)
    with pytest.raises(ValueError, match="move_temperature applies to sampled actions"):
        ModelPolicy(model, deterministic=True, move_temperature=2.0)
    argv = ["evaluate", "--env", ENV, "--targets", "all", "--tasks", str(task_file), "--maps", "0"]
    for extra, words in (
        ([str(tiny_model), "--move-temperature", "0"], "--move-temperature must be a finite number > 0, got 0.0"),
        ([str(tiny_model), "--move-temperature", "2", "--deterministic"], "--deterministic"),
        (["--policy", "random", "--move-temperature", "2"], "--policy oracle|random"),
    ):
        with pytest.raises(SystemExit) as e:
            main([*argv, "--out", str(tmp_path / "bad"), *extra])
        assert words in str(e.value)
    runs = {}
    for t in (1.0, 50.0):
        out = tmp_path / f"t{t:g}"
        assert (
            main([*argv, str(tiny_model), "--move-temperature", f"{t:g}", "--stop-threshold", "0.5", "--out", str(out)]) == 0
        )
        runs[t] = json.loads((out / "metrics.json").read_text())
        assert runs[t]["config"]["move_temperature"] == t
    # the same seeds and stop rule; only the movements' temperature differs, and it changes the walks
    assert [e["task"] for e in runs[1.0]["episodes"]] == [e["task"] for e in runs[50.0]["episodes"]]
    assert any(a["path_length"] != b["path_length"] or a["collisions"] != b["collisions"]
               for a, b in zip(runs[1.0]["episodes"], runs[50.0]["episodes"]))  # fmt: skip


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_policy_stop_threshold_acts_in_predict_only(tasks, policy):
    """InfoNav and TD-A3C policies take the same rule in predict(); rollouts and the argmax are left alone."""
    import torch

    from sb3_infonav import InfoNavA2C

    kwargs = {"state_dim": 32, "controller_arch": [32], **({"latent_dim": 16} if policy == "MultiInputPolicy" else {})}
    env = gym.make(ENV, resolution=RES, targets="all")
    model = InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs)
    obs, _ = env.reset(options={"task": tasks[0]})
    batch = {k: np.repeat(np.asarray(v)[None], 200, axis=0) for k, v in obs.items()}
    torch.manual_seed(0)
    assert (model.predict(batch)[0] == STOP).sum() > 5  # ~1/7 of 200
    model.policy.stop_threshold = 0.5
    torch.manual_seed(0)
    assert not (model.predict(batch)[0] == STOP).any()
    obs_t, _ = model.policy.obs_to_tensor(batch)
    with torch.no_grad():
        actions, _, _ = model.policy(obs_t)  # what a rollout draws
        greedy = model.predict(batch, deterministic=True)[0]
    assert (actions == STOP).any()
    model.policy.stop_threshold = 0.0
    assert (model.predict(batch, deterministic=True)[0] == greedy).all()
    with pytest.raises(ValueError, match=r"stop_threshold must be in \[0, 1\), got 1.5"):
        model.policy.stop_threshold = 1.5


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_policy_move_temperature_flattens_the_moves_in_predict_only(tasks, policy):
    """A high temperature spreads predict()'s sampled moves out; stop, rollouts and the argmax are left alone."""
    import torch

    from sb3_infonav import InfoNavA2C

    kwargs = {"state_dim": 32, "controller_arch": [32], **({"latent_dim": 16} if policy == "MultiInputPolicy" else {})}
    env = gym.make(ENV, resolution=RES, targets="all")
    model = InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs)
    with torch.no_grad():  # a peaked policy, so that the temperature has something to flatten
        model.policy.action_net.bias.copy_(torch.tensor([4.0, 0, 0, 0, 0, 0, 0]))
    obs, _ = env.reset(options={"task": tasks[0]})
    batch = {k: np.repeat(np.asarray(v)[None], 1000, axis=0) for k, v in obs.items()}

    def shares(**kw):
        torch.manual_seed(0)
        actions = model.predict(batch, **kw)[0]
        return np.bincount(actions, minlength=7) / len(actions)

    plain = shares()
    greedy = model.predict(batch, deterministic=True)[0]
    model.policy.move_temperature = 20.0
    hot = shares()
    moves = [a for a in range(7) if a != STOP]
    assert plain[0] > 0.8 and hot[0] < 0.5  # action 0 held most of the moves' mass; at T 20 they are nearly even
    assert abs(hot[STOP] - plain[STOP]) < 0.03  # stop keeps its probability (about 0.017; 5 SD of the difference)
    assert min(hot[moves]) > 0.08
    assert (model.predict(batch, deterministic=True)[0] == greedy).all()
    obs_t, _ = model.policy.obs_to_tensor(batch)
    torch.manual_seed(0)
    with torch.no_grad():
        rollout = model.policy(obs_t)[0].numpy()  # what a rollout draws: the policy's own distribution
    assert np.mean(rollout == 0) > 0.8
    model.policy.move_temperature = 1.0
    assert np.allclose(shares(), plain)
    # with ema_decay, predict() acts with the averaged parameters and the rules set on model.policy
    averaged = InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs, ema_decay=0.99)
    with torch.no_grad():
        averaged.ema_policy.action_net.bias.copy_(torch.tensor([4.0, 0, 0, 0, 0, 0, 0]))
    averaged.policy.move_temperature = 20.0
    torch.manual_seed(0)
    assert np.mean(averaged.predict(batch)[0] == 0) < 0.5
    with pytest.raises(ValueError, match=r"move_temperature must be a finite number > 0, got 0"):
        model.policy.move_temperature = 0


# ---------------------------------------------------------------------------------------------- latent mean
def test_latent_mean_acts_on_the_posterior_mean_in_predict_only(tasks):
    """With latent_mean, predict() samples actions from the distribution at z = the posterior mean (the same
    probabilities on every call); without it z is drawn each call. Rollouts draw z either way."""
    import torch

    from sb3_infonav import InfoNavA2C

    kwargs = {"state_dim": 32, "latent_dim": 16, "controller_arch": [32]}
    env = gym.make(ENV, resolution=RES, targets="all")
    model = InfoNavA2C("MultiInputPolicy", env, n_steps=8, seed=0, device="cpu", policy_kwargs=kwargs)
    model.learn(64)
    policy = model.policy
    policy.set_training_mode(False)
    obs, _ = env.reset(options={"task": tasks[0]})
    obs_t, _ = policy.obs_to_tensor({k: np.repeat(np.asarray(v)[None], 4, axis=0) for k, v in obs.items()})

    def probs() -> torch.Tensor:
        with torch.no_grad():
            return policy.get_distribution(obs_t).distribution.probs

    with torch.no_grad():
        at_mean = policy._get_action_dist_from_latent(
            policy.mlp_extractor.forward_actor(policy.extract_features(obs_t), deterministic=True)
        ).distribution.probs
    assert not torch.allclose(probs(), probs())  # z is sampled: every call moves the probabilities
    policy.latent_mean = True
    torch.testing.assert_close(probs(), at_mean)
    torch.testing.assert_close(probs(), at_mean)
    # predict() draws its actions from those probabilities: a seed gives the same actions as a draw from them
    batch = {k: np.repeat(np.asarray(v)[None], 4, axis=0) for k, v in obs.items()}
    torch.manual_seed(5)
    drawn = model.predict(batch)[0]
    torch.manual_seed(5)
    assert np.array_equal(drawn, torch.multinomial(at_mean, 1)[:, 0].numpy())
    with torch.no_grad():
        rollout_latents = [policy.mlp_extractor(policy.extract_features(obs_t))[0] for _ in range(2)]
    assert not torch.allclose(*rollout_latents)  # the rollouts' pass still samples z
    with pytest.raises(TypeError, match="latent_mean must be True or False, got 1"):
        policy.latent_mean = 1
    nogen = InfoNavA2C("MultiInputPolicy", env, seed=0, device="cpu", policy_kwargs={**kwargs, "generator": "deterministic"})
    with pytest.raises(ValueError, match="Ours-NoGen"):
        nogen.policy.latent_mean = True


def test_latent_mean_errors_and_record(tiny_model, task_file, tmp_path):
    from stable_baselines3 import A2C

    from sb3_infonav import InfoNavA2C

    with pytest.raises(ValueError, match="needs a policy with a latent z"):
        ModelPolicy(A2C.load(tiny_model, device="cpu"), latent_mean=True)
    model = _tiny("infonav_a2c", gym.make(ENV, resolution=RES, targets="all"))
    with pytest.raises(ValueError, match="deterministic=True takes the posterior mean anyway"):
        ModelPolicy(model, deterministic=True, latent_mean=True)
    model.save(tmp_path / "ours.zip")
    tda3c = InfoNavA2C("TDA3CPolicy", gym.make(ENV, resolution=RES, targets="all"), seed=0, device="cpu",
                       policy_kwargs={"state_dim": 32, "controller_arch": [32]})  # fmt: skip
    tda3c.save(tmp_path / "tda3c.zip")
    argv = ["evaluate", "--env", ENV, "--targets", "all", "--tasks", str(task_file), "--maps", "0"]
    for extra, words in (
        ([str(tmp_path / "tda3c.zip"), "--latent-mean"], "--latent-mean needs a model with a latent z (InfoNavPolicy)"),
        ([str(tmp_path / "ours.zip"), "--latent-mean", "--deterministic"], "--deterministic"),
        (["--policy", "oracle", "--latent-mean"], "--policy oracle"),
    ):
        with pytest.raises(SystemExit) as e:
            main([*argv, "--out", str(tmp_path / "bad"), *extra])
        assert words in str(e.value)
    docs = {}
    for rule in (False, True):
        out = tmp_path / f"mean{int(rule)}"
        assert main([*argv, str(tmp_path / "ours.zip"), "--out", str(out), *(["--latent-mean"] if rule else [])]) == 0
        docs[rule] = json.loads((out / "metrics.json").read_text())
        assert docs[rule]["config"]["latent_mean"] is rule
    assert [e["task"] for e in docs[False]["episodes"]] == [e["task"] for e in docs[True]["episodes"]]
