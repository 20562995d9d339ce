"""Bad input: each mistake gets one message naming the input and what was expected, never a traceback from numpy or
torch; NaN in a loss term stops training with a checkpoint; the same seed gives the same run; evaluation does not
depend on --n-envs."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_infonav import InfoNavA2C
from sb3_infonav.cli import main
from sb3_infonav.evaluation import ModelPolicy, RandomPolicy, evaluate, make_env, sample_tasks
from sb3_infonav.validation import NonFiniteLossError

ENV = "InfoNav/TestHouse-v0"
SMALL = dict(state_dim=16, latent_dim=8, controller_arch=(16,))
TINY = ["--env", ENV, "--n-envs", "2", "--no-progress", "--eval-freq", "0"]
#: subprocesses train tiny models too (see one_torch_thread)
SUB_ENV = dict(os.environ, OMP_NUM_THREADS="1")
SMALL_CONFIG = """
n_steps: 10
policy_kwargs: "dict(state_dim=16, latent_dim=8, controller_arch=(16,))"
env_kwargs: {resolution: 16}
"""


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def small_model(n_envs: int = 2, seed: int = 0, **kwargs) -> InfoNavA2C:
    env = make_vec_env(ENV, n_envs=n_envs, seed=seed, env_kwargs=dict(resolution=16))
    kwargs.setdefault("policy_kwargs", SMALL)
    return InfoNavA2C("MultiInputPolicy", env, n_steps=5, seed=seed, device="cpu", **kwargs)


def cli_error(args: list[str]) -> str:
    """The message the command line prints for bad input (in-process: the SystemExit it raises)."""
    with pytest.raises(SystemExit) as e:
        main(args)
    message = str(e.value.code)
    assert message.startswith(f"sb3-infonav {args[0]}: error: ") and "\n" not in message, message
    return message


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sb3_infonav.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300, env=SUB_ENV
    )


def write_config(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "config.yml"
    path.write_text(f"{ENV}:\n" + "".join(f"  {line}\n" for line in body.strip().splitlines()))
    return path


# ---------------------------------------------------------------------------------------------- predict
def test_predict_names_a_wrong_observation():
    model = small_model()
    obs = make_vec_env(ENV, n_envs=2, env_kwargs=dict(resolution=16)).reset()  # channel-last, as the env returns it
    model.predict(obs)
    model.predict({k: v[0] for k, v in obs.items()})  # one observation without a batch dimension
    model.predict(model.env.reset())  # channel-first, as the policy stores it
    cases = [
        ({k: v for k, v in obs.items() if k != "target"}, ValueError, r"keys .*missing \['target'\]"),
        ({**obs, "depth": obs["view_0"]}, ValueError, r"unexpected \['depth'\]"),
        ({**obs, "view_1": obs["view_1"][:, :8]}, ValueError, r"observation\['view_1'\] has shape \(2, 8, 16, 3\); expected"),
        ({**obs, "view_2": obs["view_2"] / 255.0}, TypeError, r"observation\['view_2'\] has dtype float64; expected uint8"),
        (
            {**obs, "prev_action": np.array([3, 9])},
            ValueError,
            r"observation\['prev_action'\] holds \[3, 9\]; expected .* 0..7",
        ),
        ({**obs, "prev_action": np.array([1.0, 2.0])}, TypeError, r"prev_action'\] has dtype float64"),
        ({**obs, "target": obs["target"][:1]}, ValueError, "different batch sizes"),
        (obs["view_0"], TypeError, "must be a dict with keys"),
    ]
    for bad, error, pattern in cases:
        with pytest.raises(error, match=pattern):
            model.predict(bad)


# ---------------------------------------------------------------------------------------------- configs
@pytest.mark.parametrize(
    "body, expected",
    [
        ("n_stepz: 10", r"unknown key 'n_stepz' \(did you mean 'n_steps'\?\)"),
        # rl-zoo keys that `sb3-infonav train` does not apply: training without them would not be what the file says
        ("frame_stack: 4", r"frame_stack: 4 is an rl-zoo key that sb3-infonav train does not apply.*sb3-infonav zoo train"),
        ("normalize: true", r"normalize: True is an rl-zoo key that sb3-infonav train does not apply"),
        ("env_wrapper: gymnasium.wrappers.TimeLimit", r"env_wrapper: 'gymnasium.wrappers.TimeLimit' is an rl-zoo key"),
        ("learning_rate: fast", r"learning_rate must be a number or lin_<number>, got 'fast' \(str\)"),
        ("use_rms_prop: 1", "use_rms_prop must be true or false, got 1"),
        (
            "n_steps: 10\nbatch_size: 60\nn_epochs: 1",
            r"'batch_size' is not a hyperparameter of infonav_a2c .*--algo (ppo|recurrent_ppo)",
        ),
        (
            "policy: MultiInputLstmPolicy",
            r"policy 'MultiInputLstmPolicy' is not one of infonav_a2c's policies .*--algo recurrent_ppo",
        ),
        ('policy_kwargs: "dict(state_dimm=8)"', r"policy_kwargs has unknown key 'state_dimm' \(did you mean 'state_dim'\?\)"),
        (
            "env_kwargs: {resolutoin: 16}",
            r"env kwarg 'resolutoin' \(did you mean 'resolution'\?\) is not one that InfoNav/TestHouse-v0 takes",
        ),
    ],
)
def test_a_bad_config_names_the_file_and_key_and_leaves_no_run(tmp_path, body, expected):
    path = write_config(tmp_path, body)
    out = tmp_path / "run"
    message = cli_error(["train", *TINY, "--config", str(path), "--out", str(out)])
    assert str(path) in message
    assert __import__("re").search(expected, message), message
    assert not out.exists()


def test_rl_zoo_keys_that_ask_for_nothing_are_accepted(tmp_path):
    # rl-zoo's own files spell the defaults out: normalize: false trains as without it
    path = write_config(tmp_path, SMALL_CONFIG + "normalize: false\nframe_stack: null\nmonitor_kwargs: {}\nn_timesteps: 20")
    assert main(["train", *TINY, "--config", str(path), "--out", str(tmp_path / "run")]) == 0
    assert InfoNavA2C.load(tmp_path / "run" / "final_model.zip").num_timesteps == 20


def test_a_linear_schedule_in_a_config_decays_the_learning_rate(tmp_path):
    # rl-zoo's lin_<x>, which users' YAML files carry: x at the start, falling linearly to 0
    path = write_config(tmp_path, SMALL_CONFIG + "learning_rate: lin_0.001\nn_timesteps: 100")
    out = tmp_path / "run"
    assert main(["train", *TINY, "--config", str(path), "--out", str(out)]) == 0
    model = InfoNavA2C.load(out / "final_model.zip")
    assert [model.lr_schedule(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([1e-3, 5e-4, 0.0])
    # the optimizer followed it: SB3 sets the rate of each update from the progress remaining after its rollout (0 last)
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.0


def test_another_algorithms_config_from_the_command_line(tmp_path):
    # the example, as a user types it: a RecurrentPPO file given to infonav_a2c
    pytest.importorskip("rl_zoo3")
    conf = Path(__file__).resolve().parents[1] / "zoo_configs" / "gated_lstm_a3c.yml"
    proc = run_cli(
        ["zoo", "train", "--algo", "infonav_a2c", "--env", ENV, "--conf-file", str(conf), "-f", str(tmp_path)], tmp_path
    )
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "'batch_size' is not a hyperparameter of infonav_a2c" in line and "--algo ppo_lstm" in line, line


def test_an_unregistered_env_id(tmp_path):
    message = cli_error(["train", "--env", "InfoNav/TestHose-v0", "--out", str(tmp_path / "r")])
    assert "env id 'InfoNav/TestHose-v0' is not registered (did you mean 'InfoNav/TestHouse-v0'?)" in message
    assert "InfoNav/SynthHouse-v0" in message
    message = cli_error(["evaluate", "--policy", "random", "--env", "Nope-v9", "--out", str(tmp_path / "e")])
    assert "'Nope-v9'" in message and "InfoNav/TestHouse-v0" in message


# ---------------------------------------------------------------------------------------------- model files
def _rewrite_zip(src: Path, dst: Path, edit_data=None, edit_member=None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            content = zin.read(name)
            if name == "data" and edit_data:
                data = json.loads(content)
                edit_data(data)
                content = json.dumps(data).encode()
            if edit_member and name == edit_member[0]:
                content = edit_member[1](content)
            zout.writestr(name, content)
    return dst


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    model = small_model()
    model.save(root / "model.zip")
    A2C("MultiInputPolicy", make_vec_env(ENV, n_envs=1), n_steps=5).save(root / "a2c.zip")  # NatureCNN needs 36x36
    return root


def test_a_truncated_model_file(saved, tmp_path):
    whole = (saved / "model.zip").read_bytes()
    for cut in (len(whole) // 2, len(whole) - 30):
        bad = tmp_path / f"cut{cut}.zip"
        bad.write_bytes(whole[:cut])
        with pytest.raises(ValueError, match=f"model file {bad} is not a complete .*truncated"):
            InfoNavA2C.load(bad)
        assert f"model file {bad} is not a complete" in cli_error(["evaluate", str(bad), "--env", ENV])
    flipped = bytearray(whole)
    # a bit flipped inside a stored member (the archive still opens): its CRC says so
    with zipfile.ZipFile(saved / "model.zip") as zf:
        info = zf.getinfo("policy.pth")
    name_len, extra_len = struct.unpack("<HH", whole[info.header_offset + 26 : info.header_offset + 30])
    offset = info.header_offset + 30 + name_len + extra_len + 10
    flipped[offset] ^= 0xFF
    bad = tmp_path / "flipped.zip"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="is damaged: policy.pth fails its CRC check"):
        InfoNavA2C.load(bad)


def test_a_model_of_another_algorithm(saved):
    with pytest.raises(
        ValueError, match=r"holds a stable_baselines3\.common\.policies\.MultiInputActorCriticPolicy policy.*--algo a2c"
    ):
        InfoNavA2C.load(saved / "a2c.zip")
    message = cli_error(["evaluate", str(saved / "a2c.zip"), "--algo", "infonav_a2c", "--env", ENV])
    assert "MultiInputActorCriticPolicy" in message and "saved by another algorithm" in message
    not_a_model = saved / "not_a_model.zip"
    with zipfile.ZipFile(not_a_model, "w") as zf:
        zf.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match=r"is not a complete model saved by model.save: .* \(it holds \['readme.txt'\]"):
        InfoNavA2C.load(not_a_model)


def test_a_model_saved_by_an_incompatible_version(saved, tmp_path):
    data = json.loads(zipfile.ZipFile(saved / "model.zip").read("data"))
    assert data["sb3_infonav_format"] == 1 and data["sb3_infonav_version"]  # recorded by every save
    newer = _rewrite_zip(
        saved / "model.zip", tmp_path / "newer.zip", lambda d: d.update(sb3_infonav_format=2, sb3_infonav_version="9.0.0")
    )
    with pytest.raises(
        ValueError, match=r"saved by sb3-infonav 9\.0\.0 \(model format 2\); this sb3-infonav .* reads format 1"
    ):
        InfoNavA2C.load(newer)
    old_sb3 = _rewrite_zip(
        saved / "model.zip", tmp_path / "sb3v1.zip", edit_member=("_stable_baselines3_version", lambda b: b"1.8.0")
    )
    with pytest.raises(ValueError, match="saved by stable-baselines3 1.8.0"):
        InfoNavA2C.load(old_sb3)

    # an older network: the same kwargs build other shapes (here: another state_dim recorded in the file)
    def other_network(d):
        d["policy_kwargs"] = dict(SMALL, state_dim=12)
        d["sb3_infonav_version"] = "0.0.9"

    old = _rewrite_zip(saved / "model.zip", tmp_path / "old.zip", other_network)
    with pytest.raises(ValueError, match=r"saved by sb3-infonav 0\.0\.9, and its network does not fit this sb3-infonav"):
        InfoNavA2C.load(old)


# ---------------------------------------------------------------------------------------------- tasks, resolution
def test_task_files_that_do_not_parse_or_name_unknown_scenes_or_objects(tmp_path):
    env = make_env(ENV, {"resolution": 16})
    good = sample_tasks(env, 1, seed=0)[0].to_dict()
    cases = {
        "broken.json": ("[{'scene': 1,", "is not valid JSON"),
        "dict.json": (json.dumps({"task": []}), "must hold a list of tasks"),
        "scene.json": (json.dumps([{**good, "scene": "Nowhere"}]), "scene 'Nowhere' is not among this env's scenes"),
        "object.json": (json.dumps([{**good, "goal_object": 999}]), "has no object with id 999"),
        "start.json": (json.dumps([{**good, "start": 10**6}]), "start 1000000 is not a state of 'testhouse'"),
        "keys.json": (json.dumps([{"scene": good["scene"]}]), "a task needs keys scene, start, goal_object, target_view"),
    }
    for name, (text, expected) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        message = cli_error(
            ["evaluate", "--policy", "random", "--env", ENV, "--tasks", str(path), "--out", str(tmp_path / "e")]
        )
        assert str(path) in message and expected in message, message
    # the same files as the env's tasks kwarg
    for name, expected in [
        ("broken.json", "is not valid JSON"),
        ("object.json", "has no object with id 999"),
        ("scene.json", "names scene 'Nowhere'"),
    ]:
        with pytest.raises(ValueError, match=expected):
            gym.make(ENV, tasks=str(tmp_path / name))
    wrong_class = [{**good, "goal_class": "Toaster"}]
    with pytest.raises(ValueError, match=f"is a {good['goal_class']}, not a Toaster"):
        gym.make(ENV, tasks=wrong_class)


def test_a_resolution_the_encoder_cannot_take():
    env = make_vec_env(ENV, n_envs=1, env_kwargs=dict(resolution=16))
    with pytest.raises(ValueError, match=r"images of 16x16 are too small for the 'paper' encoder f .* at least \d+x\d+"):
        InfoNavA2C("MultiInputPolicy", env, policy_kwargs=dict(encoder="paper"))
    for bad in (0, -3, 2.5):
        with pytest.raises(ValueError, match=f"resolution must be a positive integer .*got {bad}"):
            gym.make(ENV, resolution=bad)


# ---------------------------------------------------------------------------------------------- NaN
def test_nan_in_a_loss_term_stops_naming_step_and_term_after_a_checkpoint(tmp_path, monkeypatch):
    model = small_model()
    model.set_logger(configure(str(tmp_path / "log"), []))
    model.nonfinite_checkpoint_dir = tmp_path / "checkpoints"
    real_terms, real_step = InfoNavA2C.loss_terms, InfoNavA2C.gradient_step
    before: dict[str, th.Tensor] = {}  # the parameters as the update that goes wrong finds them

    def loss_terms(self, batch):
        terms = real_terms(self, batch)
        if self._n_updates == 3:
            terms.kl_loss = terms.kl_loss * float("nan")
        return terms

    def gradient_step(self, batch):
        before.update({k: v.detach().clone() for k, v in self.policy.named_parameters()})
        return real_step(self, batch)

    monkeypatch.setattr(InfoNavA2C, "loss_terms", loss_terms)
    monkeypatch.setattr(InfoNavA2C, "gradient_step", gradient_step)
    with pytest.raises(
        NonFiniteLossError, match=r"kl_loss is nan at step 40 \(update 4\); the model before this update is saved"
    ) as e:
        model.learn(200)
    assert e.value.term == "kl_loss" and e.value.num_timesteps == 40
    saved = InfoNavA2C.load(e.value.checkpoint)
    assert e.value.checkpoint == tmp_path / "checkpoints" / "nonfinite_40_steps.zip" and saved.num_timesteps == 40
    # the update was not applied: the parameters are those it found, the optimizer has taken 3 steps
    for k, v in saved.policy.named_parameters():
        assert th.isfinite(v).all() and th.equal(v, before[k]), k
    steps = {int(st["step"]) for st in saved.policy.optimizer.state_dict()["state"].values()}
    assert steps == {3}


def test_nan_from_the_command_line(tmp_path, monkeypatch):
    real = InfoNavA2C.loss_terms

    def loss_terms(self, batch):
        terms = real(self, batch)
        if self._n_updates == 2:
            terms.recon_loss = terms.recon_loss + float("inf")
        return terms

    monkeypatch.setattr(InfoNavA2C, "loss_terms", loss_terms)
    out = tmp_path / "run"
    config = write_config(tmp_path, SMALL_CONFIG)
    message = cli_error(["train", *TINY, "--config", str(config), "--timesteps", "100", "--out", str(out)])
    assert (
        "recon_loss is inf at step 60 (update 3)" in message and str(out / "checkpoints" / "nonfinite_60_steps.zip") in message
    )
    assert InfoNavA2C.load(out / "checkpoints" / "nonfinite_60_steps.zip").num_timesteps == 60


# ---------------------------------------------------------------------------------------------- determinism
def _train_log(tmp_path: Path, seed: int) -> tuple[list[dict[str, str]], dict[str, th.Tensor], dict]:
    import csv

    model = small_model(seed=seed, learning_rate=1e-3)
    folder = tmp_path / f"log{seed}_{len(list(tmp_path.iterdir()))}"
    model.set_logger(configure(str(folder), ["csv"]))
    model.learn(200, log_interval=1)
    with open(folder / "progress.csv") as f:  # every logged loss term of every update; wall-clock columns aside
        curve = [{k: v for k, v in row.items() if k not in ("time/fps", "time/time_elapsed")} for row in csv.DictReader(f)]
    tasks = sample_tasks(make_env(ENV, {"resolution": 16}), 6, seed=0)
    metrics = evaluate(ENV, tasks, ModelPolicy(model, seed=0), {"resolution": 16}, seed=0, progress=False).summary
    return curve, model.policy.state_dict(), metrics


def test_the_same_seed_gives_bit_identical_curves_and_evaluations(tmp_path):
    curve_a, params_a, eval_a = _train_log(tmp_path, seed=3)
    curve_b, params_b, eval_b = _train_log(tmp_path, seed=3)
    assert len(curve_a) > 5 and "train/kl_loss" in curve_a[0]
    assert curve_a == curve_b  # to the last printed digit
    assert all(th.equal(params_a[k], params_b[k]) for k in params_a)
    assert eval_a == eval_b
    curve_c, params_c, _ = _train_log(tmp_path, seed=4)
    assert curve_c != curve_a and not all(th.equal(params_a[k], params_c[k]) for k in params_a)


@pytest.mark.parametrize("deterministic", [False, True])
def test_evaluation_on_a_task_list_does_not_depend_on_n_envs(deterministic):
    model = small_model()
    model.learn(100)
    tasks = sample_tasks(make_env(ENV, {"resolution": 16}), 7, seed=1)
    runs = {}
    for n_envs in (1, 3):
        policy = ModelPolicy(model, deterministic=deterministic, seed=5)
        runs[n_envs] = evaluate(ENV, tasks, policy, {"resolution": 16}, n_envs=n_envs, seed=5, progress=False)
    one, three = ([e.to_dict() for e in runs[n].episodes] for n in (1, 3))
    assert one == three and runs[1].summary == runs[3].summary
    if not deterministic:  # the random row as well (its own per-task generators)
        r1, r3 = (evaluate(ENV, tasks, RandomPolicy(5), {"resolution": 16}, n_envs=n, progress=False) for n in (1, 3))
        assert [e.to_dict() for e in r1.episodes] == [e.to_dict() for e in r3.episodes]


def test_the_command_line_prints_no_traceback_and_no_plot_warnings(tmp_path):
    proc = run_cli(["evaluate", "--policy", "random", "--env", ENV, "--episodes", "6", "--out", str(tmp_path / "e")], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stderr and "Ignoring fixed" not in proc.stderr, proc.stderr
    assert (tmp_path / "e" / "trajectories.png").is_file()
    proc = run_cli(["evaluate", str(tmp_path / "missing.zip"), "--env", ENV], tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert (
        proc.stderr.strip() == f"sb3-infonav evaluate: error: model file {tmp_path / 'missing.zip'} does not exist "
        "(expected a .zip saved by model.save)"
    )
    env = dict(SUB_ENV, SB3_INFONAV_TRACEBACK="1")
    full = subprocess.run(
        [sys.executable, "-m", "sb3_infonav.cli", "train", "--env", "Nope-v0", "--out", str(tmp_path / "r")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert "Traceback" in full.stderr and "is not registered" in full.stderr
