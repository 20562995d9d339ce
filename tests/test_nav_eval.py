"""NavEvalCallback's task lists: the validation list it selects best_model.zip on, and the training-house list."""

from types import SimpleNamespace

import pytest
from stable_baselines3 import A2C
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_infonav  # noqa: F401  (registers the env ids)
from sb3_infonav.callbacks import NavEvalCallback, StepGridCheckpoint
from sb3_infonav.cli import build_parser
from sb3_infonav.envs import make_test_env
from sb3_infonav.scenes.tasks import NavTask, save_tasks

ENV = "InfoNav/TestHouse-v0"


@pytest.fixture
def task_file(tmp_path):
    sampler = make_test_env(resolution=16)
    tasks = [NavTask(**sampler.reset(seed=i)[1]["task"]) for i in range(7)]
    return save_tasks(tasks, tmp_path / "val.json", dataset="test"), tasks


def _started(callback, tmp_path):
    callback.run_dir = tmp_path
    callback.model = SimpleNamespace(num_timesteps=0, get_env=lambda: SimpleNamespace(num_envs=1))  # a fresh run
    callback._on_training_start()
    return callback


def test_by_default_validation_takes_the_whole_task_list(task_file, tmp_path):
    path, tasks = task_file
    train = dict(resolution=16)
    cb = _started(
        NavEvalCallback(ENV, dict(resolution=16, tasks=str(path)), n_episodes=None, train_env_kwargs=train), tmp_path
    )
    assert cb._tasks == tasks  # all 7, in the list's order
    assert len(cb._train_tasks) == 100  # the sampler has no list: 100 tasks
    cb = _started(
        NavEvalCallback(ENV, dict(resolution=16, tasks=str(path)), n_episodes=3, train_env_kwargs=train, train_episodes=5),
        tmp_path,
    )
    assert cb._tasks == tasks[:3] and len(cb._train_tasks) == 5
    cb = _started(NavEvalCallback(ENV, dict(resolution=16), n_episodes=None), tmp_path)
    assert len(cb._tasks) == 100  # no list: 100 from the sampler


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "50"])
def test_a_bad_number_of_tasks_is_refused(bad):
    with pytest.raises(ValueError, match="n_episodes must be a positive number of tasks or None"):
        NavEvalCallback(ENV, None, n_episodes=bad)
    with pytest.raises(ValueError, match="train_episodes"):
        NavEvalCallback(ENV, None, train_episodes=bad)


def test_the_command_line_validates_on_the_whole_list_and_50_training_house_tasks(capsys):
    args = build_parser("train").parse_args(["train"])
    assert args.eval_episodes is None and args.eval_train_episodes == 50
    with pytest.raises(SystemExit):
        build_parser("train").parse_args(["train", "--eval-episodes", "0"])
    assert "expected a positive whole number of tasks, got '0'" in capsys.readouterr().err


class StopAt(BaseCallback):
    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        return self.num_timesteps < self.at


@pytest.mark.parametrize("stop_at", [None, 10])
def test_the_final_model_is_validated_only_when_training_reached_its_budget(tmp_path, stop_at):
    # a stop (SIGTERM, Ctrl-C, a callback) must not add a candidate at an odd step, nor keep the stop waiting
    env = DummyVecEnv([lambda: make_test_env(resolution=36)] * 2)  # NatureCNN's smallest input
    model = A2C("MultiInputPolicy", env, n_steps=5, seed=0)
    cb = NavEvalCallback(ENV, dict(resolution=36), n_episodes=2, eval_freq=1000, run_dir=tmp_path, verbose=0)
    model.learn(30, callback=[cb] + ([StopAt(stop_at)] if stop_at else []))
    if stop_at is None:
        assert [h["timesteps"] for h in cb.history] == [30] and (tmp_path / "best_model.zip").is_file()
    else:
        assert model.num_timesteps < 30 and cb.history == [] and not (tmp_path / "best_model.zip").exists()


def test_a_resumed_run_validates_and_saves_at_the_steps_of_an_uninterrupted_one(tmp_path):
    # SB3 counts a callback's calls from 0 at each learn(): resumed at 16 steps, every 10 steps would fall on 26, 36
    env = DummyVecEnv([lambda: make_test_env(resolution=36)] * 2)
    model = A2C("MultiInputPolicy", env, n_steps=2, seed=0)
    model.learn(14)  # stops after its 4th rollout, at 16 steps
    assert model.num_timesteps == 16
    cb = NavEvalCallback(ENV, dict(resolution=36), n_episodes=1, eval_freq=5, run_dir=tmp_path, verbose=0)
    save = StepGridCheckpoint(5, str(tmp_path / "checkpoints"), name_prefix="model")
    model.learn(24, callback=[cb, save], reset_num_timesteps=False)
    assert [h["timesteps"] for h in cb.history] == [20, 30, 40]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [f"model_{n}_steps.zip" for n in (20, 30, 40)]
