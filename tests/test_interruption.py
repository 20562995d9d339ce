"""Interruption: a signal in the middle of an update, then --resume; a dataset build killed midway.

Two processes that start on the same empty data directory (one builds, the other waits and says for whom) are
tested in test_first_use.py (test_a_second_process_waits_saying_for_whom, test_a_killed_builder_blocks_no_one).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_infonav import InfoNavA2C
from sb3_infonav.callbacks import SceneCurriculum, StopOnSignal
from sb3_infonav.envs import GraphNavEnv
from sb3_infonav.scenes import make_test_scene
from sb3_infonav.scenes.synthhouse.dataset import DEFINITION_ENV, read_manifest

ENV = "InfoNav/TestHouse-v0"
CONFIG = f"""\
{ENV}:
  n_envs: 2
  n_timesteps: 200
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0007
  use_rms_prop: false
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  policy_kwargs: "dict(state_dim=16, latent_dim=8, controller_arch=(16,))"
  env_kwargs: {{resolution: 16}}
"""

# `sb3-infonav train` with a signal sent to itself from inside the 4th update (after 4 rollouts of 2 x 10 steps):
# the handler runs there, in the middle of the update, as a scheduler's SIGTERM or a Ctrl-C would
SIGNAL_IN_UPDATE = """\
import os, signal, sys
import sb3_infonav.infonav_a2c as algo
real = algo.InfoNavA2C.gradient_step
def gradient_step(self, batch):
    if self._n_updates == 3:
        os.kill(os.getpid(), signal.{sig})
    return real(self, batch)
algo.InfoNavA2C.gradient_step = gradient_step
from sb3_infonav.cli import main
sys.exit(main(sys.argv[1:]))
"""


#: subprocesses train tiny models too (see one_torch_thread)
SUB_ENV = dict(os.environ, OMP_NUM_THREADS="1")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _cli(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m sb3_infonav.cli ARGS`` in ``cwd``, its output captured."""
    cmd = [sys.executable, "-m", "sb3_infonav.cli", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300, env=SUB_ENV)


def _optimizer_steps(model: InfoNavA2C) -> set[int]:
    return {int(s["step"]) for s in model.policy.optimizer.state_dict()["state"].values()}


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_mid_update_then_resume_continues_the_same_run(tmp_path, sig):
    config, out = tmp_path / "c.yml", tmp_path / "run"
    config.write_text(CONFIG)
    script = tmp_path / "train.py"
    script.write_text(SIGNAL_IN_UPDATE.format(sig=sig))
    args = ["train", "--env", ENV, "--config", str(config), "--out", str(out), "--no-progress", "--eval-freq", "0"]
    proc = subprocess.run(
        [sys.executable, str(script), *args], cwd=tmp_path, capture_output=True, text=True, timeout=300, env=SUB_ENV
    )
    assert proc.returncode == 130, proc.stderr
    assert f"{sig}: training stops after the current update" in proc.stderr and "Traceback" not in proc.stderr
    assert f"Resume with: sb3-infonav train --resume {out}" in proc.stdout
    stopped = InfoNavA2C.load(out / "final_model.zip")
    # the 4th update ran to its end (every parameter's optimizer state has 4 steps); the rollout after it was dropped
    assert stopped._n_updates == 4 and _optimizer_steps(stopped) == {4}
    assert stopped.num_timesteps == 82  # 4 rollouts of 20 steps and the step that saw the signal
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary.keys() == {"num_timesteps", "interrupted", "wall_time_s"}
    assert (summary["num_timesteps"], summary["interrupted"]) == (82, True) and summary["wall_time_s"] > 0
    if sig == "SIGINT":
        return  # the same stopped run as SIGTERM's, checked above; resuming it is checked once, below

    # the run's wall-clock time adds up over the invocations: say the first had taken an hour
    (out / "train_summary.json").write_text(json.dumps({**summary, "wall_time_s": 3600.0}))
    resumed = _cli(tmp_path, "train", "--resume", str(out), "--no-progress")
    assert resumed.returncode == 0, resumed.stderr
    final = InfoNavA2C.load(out / "final_model.zip")
    assert 3600 < json.loads((out / "train_summary.json").read_text())["wall_time_s"] < 3600 + 300
    assert final.num_timesteps == 82 + 6 * 20  # the same step count, carried on to n_timesteps (200)
    assert final._n_updates == 10 and _optimizer_steps(final) == {10}  # the optimizer state carried on too
    hp = yaml.safe_load(config.read_text())[ENV]
    for key in ("learning_rate", "ce_coef", "recon_coef", "kl_coef", "vf_coef", "n_steps"):
        assert getattr(final, key) == getattr(stopped, key) == hp[key], key
    assert final.policy.state_dim == 16 and type(final.policy.optimizer).__name__ == "Adam"  # use_rms_prop: false


def test_an_interrupted_run_keeps_its_replay_for_resume_and_a_finished_one_removes_it(tmp_path):
    config, out = tmp_path / "c.yml", tmp_path / "run"
    replay = "  replay_size: 500\n  replay_steps: 1\n  replay_batch_size: 8\n"
    config.write_text(CONFIG.replace("controller_arch=(16,))", "controller_arch=(16,), freeze_encoder=True)") + replay)
    script = tmp_path / "train.py"
    script.write_text(SIGNAL_IN_UPDATE.format(sig="SIGTERM"))
    args = ["train", "--env", ENV, "--config", str(config), "--out", str(out), "--no-progress", "--eval-freq", "0"]
    proc = subprocess.run(
        [sys.executable, str(script), *args], cwd=tmp_path, capture_output=True, text=True, timeout=300, env=SUB_ENV
    )
    assert proc.returncode == 130, proc.stderr
    kept = InfoNavA2C.load(out / "final_model.zip")
    kept.load_replay_buffer(out / "replay_buffer.pt")
    assert len(kept.replay) == 80  # the 4 rollouts of 2 x 10 steps that were trained on

    resumed = _cli(tmp_path, "train", "--resume", str(out), "--no-progress")
    assert resumed.returncode == 0, resumed.stderr
    assert "restored 80 labelled transitions to replay from replay_buffer.pt" in resumed.stdout
    assert not (out / "replay_buffer.pt").exists()  # finished: nothing left to resume


def test_keep_replay_lets_a_finished_run_be_extended_with_its_replay(tmp_path):
    # without it an extension's replay starts empty, unlike the longer run it stands for
    config, out = tmp_path / "c.yml", tmp_path / "run"
    replay = "  replay_size: 500\n  replay_steps: 1\n  replay_batch_size: 8\n"
    config.write_text(CONFIG.replace("controller_arch=(16,))", "controller_arch=(16,), freeze_encoder=True)") + replay)
    args = ["--env", ENV, "--config", str(config), "--out", str(out), "--eval-freq", "0", "--timesteps", "60"]
    first = _cli(tmp_path, "train", "--no-progress", "--keep-replay", *args)
    assert first.returncode == 0, first.stderr
    assert (out / "replay_buffer.pt").is_file()
    extended = _cli(tmp_path, "train", "--no-progress", "--resume", str(out), "--timesteps", "100")
    assert extended.returncode == 0, extended.stderr
    assert "restored 60 labelled transitions to replay from replay_buffer.pt" in extended.stdout
    assert (out / "replay_buffer.pt").is_file()  # the run's config keeps saying so
    kept = InfoNavA2C.load(out / "final_model.zip")
    kept.load_replay_buffer(out / "replay_buffer.pt")
    assert kept.num_timesteps == 100 and len(kept.replay) == 100


def test_a_killed_run_resumes_from_its_newest_checkpoint(tmp_path):
    # SIGKILL (a lost machine) leaves no final_model.zip: the run continues from checkpoints/, not from step 0
    config, out = tmp_path / "c.yml", tmp_path / "run"
    config.write_text(CONFIG)
    args = ["--env", ENV, "--config", str(config), "--out", str(out), "--eval-freq", "0", "--checkpoint-freq", "40"]
    first = _cli(tmp_path, "train", "--no-progress", *args)
    assert first.returncode == 0, first.stderr
    (out / "final_model.zip").unlink()
    newest = max(out.glob("checkpoints/model_*_steps.zip"), key=lambda f: int(f.name.split("_")[1]))
    assert newest.name == "model_200_steps.zip"
    resumed = _cli(tmp_path, "train", "--no-progress", "--resume", str(out), "--timesteps", "240")
    assert resumed.returncode == 0, resumed.stderr
    assert "continuing from the checkpoint model_200_steps.zip" in resumed.stdout
    assert InfoNavA2C.load(out / "final_model.zip").num_timesteps == 240
    assert yaml.safe_load((out / "config.yml").read_text())["n_timesteps"] == 240  # the run says its new total


def test_resume_without_a_model_names_what_it_looked_for(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.yml").write_text(yaml.safe_dump({"env": ENV}))
    proc = _cli(tmp_path, "train", "--resume", str(out))
    assert proc.returncode != 0 and "no final_model.zip and no checkpoints/model_*_steps.zip" in proc.stderr


def test_the_curriculum_stage_survives_a_stop_and_resume(tmp_path):
    categories = ["kitchen", "living_room", "bedroom"]
    scenes = [make_test_scene(8, name=c, category=c) for c in categories]
    goals = {c: {"known": ["Fridge"], "novel": []} for c in categories}

    def make_env():
        return DummyVecEnv([lambda: GraphNavEnv(scenes, goal_classes=goals)] * 2)

    class SignalAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 50:
                os.kill(os.getpid(), signal.SIGINT)
            return True

    class Record(BaseCallback):
        def __init__(self):
            super().__init__()
            self.first: int | None = None

        def _on_step(self) -> bool:
            if self.first is None:
                self.first = len(self.training_env.envs[0].unwrapped._sampled_scenes)
            return True

    model = InfoNavA2C("MultiInputPolicy", make_env(), n_steps=5, policy_kwargs=dict(state_dim=16, latent_dim=8))
    stop = StopOnSignal(verbose=0)
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN in a job started in the background by a shell
    model.learn(200, callback=[stop, SceneCurriculum(categories, stage_timesteps=[20, 20], verbose=0), SignalAt()])
    assert stop.received == signal.SIGINT and model.num_timesteps == 52
    assert signal.getsignal(signal.SIGINT) is before  # given back
    model.save(tmp_path / "m.zip")

    resumed = InfoNavA2C.load(tmp_path / "m.zip", env=make_env())
    record, curriculum = Record(), SceneCurriculum(categories, stage_timesteps=[20, 20], verbose=0)
    resumed.learn(200 - resumed.num_timesteps, callback=[curriculum, record], reset_num_timesteps=False)
    assert curriculum.stage == 2 and record.first == 3  # stage 3 of 3 from its first step, not stage 1 again


# ---------------------------------------------------------------------------------------------- synth generate
TINY_DEFINITION = {
    "seed": 11,
    "categories": {"kitchen": 0},
    "houses_per_category": 3,
    "splits": {"train": [1, 2], "val": [3, 3]},
    "goal_classes": {"kitchen": {"known": ["Fridge", "Microwave"], "novel": ["Cabinet"]}},
}


def _env(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "tiny.json").write_text(json.dumps(TINY_DEFINITION))
    return dict(SUB_ENV, SB3_INFONAV_DATA=str(tmp_path / "data"), **{DEFINITION_ENV: str(tmp_path / "tiny.json")})


def _generate(tmp_path: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    env = _env(tmp_path)
    return subprocess.Popen(
        [sys.executable, "-m", "sb3_infonav.cli", "synth", "generate", "--out", str(out), "--workers", "1", "--quiet", *extra],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _kill_midway(tmp_path: Path, out: Path, *extra: str) -> None:
    """Start ``synth generate`` and SIGKILL it once it has written a house into its temporary directory."""
    proc = _generate(tmp_path, out, *extra)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        tmp = [p for p in out.parent.glob(f".{out.name}.tmp-*") if any(p.iterdir())]
        if tmp:
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    else:
        pytest.fail("synth generate never started writing")
    proc.kill()
    proc.communicate()
    assert tmp[0].exists(), "killed before it could clean up"


def test_a_killed_synth_generate_leaves_the_old_data_or_none(tmp_path):
    out = tmp_path / "synth"
    _kill_midway(tmp_path, out)
    assert not out.exists()  # none, never a half-written one

    done = _generate(tmp_path, out)
    assert done.wait(timeout=300) == 0, done.communicate()
    manifest = read_manifest(out)
    assert manifest is not None and len(manifest["houses"]) == 3
    files = {p.relative_to(out): p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}

    _kill_midway(tmp_path, out, "--force")  # a rebuild over complete data, killed
    assert read_manifest(out) == manifest
    assert {p.relative_to(out): p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == files  # untouched

    again = _generate(tmp_path, out)  # the next run finds the old data whole and reuses it
    stdout, stderr = again.communicate(timeout=300)
    assert again.returncode == 0, stderr
    assert "(reused)" in stdout
    script = textwrap.dedent(
        f"""\
        import gymnasium as gym, sb3_infonav
        env = gym.make("InfoNav/SynthHouse-v0", split="train", data_dir={str(out)!r})
        print("OK", env.reset(seed=0)[1]["task"]["scene"])
        """
    )
    check = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=_env(tmp_path), capture_output=True, text=True, timeout=300
    )
    assert check.returncode == 0 and "OK SynthHouse" in check.stdout, check.stderr
