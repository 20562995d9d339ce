"""Training callbacks: the paper's scene curriculum, validation with best-model selection, checkpoints on the step grid.

Configured in a zoo YAML file like any rl-zoo callback::

    callback:
      - sb3_infonav.callbacks.SceneCurriculum:
          categories: [kitchen, living_room, bedroom, bathroom]
          stage_timesteps: 50000
"""

from __future__ import annotations

import json
import signal
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback


class SceneCurriculum(BaseCallback):
    """Train on one scene category first and add one category per stage (paper, Appendix "Implementation Details").

    Stage ``k`` (0-based) samples training tasks from the scenes of ``categories[: k + 1]``;
    after the last stage every category stays in.

    :param categories: scene categories in the order they are added
    :param stage_timesteps: environment steps per stage (one number, or one per stage but the last)
    :param verbose: 1 prints each stage change
    """

    def __init__(self, categories: Sequence[str], stage_timesteps: int | Sequence[int], verbose: int = 1) -> None:
        super().__init__(verbose)
        if not categories:
            raise ValueError("SceneCurriculum needs at least one category")
        self.categories = list(categories)
        n = len(self.categories) - 1
        steps = [int(stage_timesteps)] * n if isinstance(stage_timesteps, (int, float)) else [int(s) for s in stage_timesteps]
        if len(steps) != n or any(s <= 0 for s in steps):
            raise ValueError(f"stage_timesteps must be one positive number or {n} of them, got {stage_timesteps!r}")
        # the timestep at which each stage after the first begins
        self.boundaries = [sum(steps[: i + 1]) for i in range(n)]
        self.stage = -1

    def stage_at(self, timesteps: int) -> int:
        return sum(timesteps >= b for b in self.boundaries)

    def _set_stage(self, stage: int) -> None:
        self.stage = stage
        active = self.categories[: stage + 1]
        self.training_env.env_method("set_scene_categories", active)
        self.logger.record("curriculum/stage", stage)
        if self.verbose:
            print(f"Scene curriculum: stage {stage + 1}/{len(self.categories)} at {self.num_timesteps} steps: {active}")

    def _on_training_start(self) -> None:
        self._set_stage(self.stage_at(self.num_timesteps))

    def _on_step(self) -> bool:
        stage = self.stage_at(self.num_timesteps)
        if stage != self.stage:
            self._set_stage(stage)
        return True


def count_calls_from_the_step_count(callback: BaseCallback) -> None:
    """Count ``n_calls`` from the model's env steps: a callback that acts every N calls then acts at the steps of
    an uninterrupted run after ``--resume`` too (SB3 counts from 0 at each ``learn()``), so a resumed run's
    validations and checkpoints stay on the same 50k-step grid as every other run's."""
    callback.n_calls = callback.model.num_timesteps // callback.training_env.num_envs


class StepGridCheckpoint(CheckpointCallback):
    """SB3's CheckpointCallback, saving at the same env steps in a resumed run as in an uninterrupted one."""

    def _on_training_start(self) -> None:
        count_calls_from_the_step_count(self)


#: validation tasks drawn from the env's sampler when it replays no task list and no count is given
SAMPLED_TASKS = 100


class NavEvalCallback(BaseCallback):
    """Evaluate on a fixed validation task list, log SR/SPL and keep the best model by SR.

    The paper selects "the model which performs best on the validation set"; SR decides, SPL breaks ties.
    The task list is drawn once (from ``seed``) so every evaluation runs the same tasks.

    :param env_id: env id of the validation env
    :param env_kwargs: its kwargs (e.g. ``split="val"``)
    :param n_episodes: validation tasks; None takes the validation env's whole task list (SynthHouse's 250
        known-target tasks), or 100 tasks from its sampler when it has none. Model selection is only as good as
        this estimate: 50 tasks have a standard error of about 7 SR points at 40%
    :param eval_freq: evaluate every this many calls (env steps / n_envs)
    :param run_dir: where ``best_model.zip`` and ``evaluations.json`` go
    :param deterministic: act with the most likely action (and z at the posterior mean); False samples both,
        as the paper and the authors evaluate, and as the policy is trained to act
    :param seed: seed of the task list and of the evaluation
    :param train_env_kwargs: when given, also evaluate on a fixed task list of the training houses with these env
        kwargs (``eval/train_success_rate``), for the train/validation gap of the learning curves
    :param train_episodes: tasks of that list (None: as many as ``n_episodes``, 100 when that is None)
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: Mapping[str, Any] | None,
        n_episodes: int | None = 100,
        eval_freq: int = 10_000,
        run_dir: str | Path = ".",
        deterministic: bool = False,
        seed: int = 0,
        verbose: int = 1,
        train_env_kwargs: Mapping[str, Any] | None = None,
        train_episodes: int | None = None,
    ) -> None:
        super().__init__(verbose)
        for name, n in (("n_episodes", n_episodes), ("train_episodes", train_episodes)):
            if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n <= 0):
                raise ValueError(f"NavEvalCallback {name} must be a positive number of tasks or None, got {n!r}")
        self.env_id, self.env_kwargs = env_id, dict(env_kwargs or {})
        self.train_env_kwargs = None if train_env_kwargs is None else dict(train_env_kwargs)
        self._train_tasks: list[Any] | None = None
        self.n_episodes, self.eval_freq, self.deterministic, self.seed = n_episodes, eval_freq, deterministic, seed
        self.train_episodes = train_episodes
        self.run_dir = Path(run_dir)
        self.best_success_rate = -1.0
        self.best_spl = -1.0
        self.history: list[dict[str, Any]] = []
        self._tasks: list[Any] | None = None

    def _on_training_start(self) -> None:
        from sb3_infonav.evaluation import make_env, sample_tasks

        count_calls_from_the_step_count(self)
        env = make_env(self.env_id, self.env_kwargs)
        n = self.n_episodes or (len(env.task_list) if env.task_list is not None else SAMPLED_TASKS)
        self._tasks = sample_tasks(env, n, seed=self.seed)
        env.close()
        if self.train_env_kwargs is not None:
            env = make_env(self.env_id, self.train_env_kwargs)
            self._train_tasks = sample_tasks(env, self.train_episodes or self.n_episodes or SAMPLED_TASKS, seed=self.seed)
            env.close()
        log = self.run_dir / "evaluations.json"
        if log.is_file():  # a resumed run keeps its history and its best score
            self.history = json.loads(log.read_text())
            for h in self.history:
                self._is_best(h["success_rate"], h["spl"])

    def _is_best(self, sr: float, spl: float) -> bool:
        if (sr, spl) > (self.best_success_rate, self.best_spl):
            self.best_success_rate, self.best_spl = sr, spl
            return True
        return False

    def evaluate_now(self) -> dict[str, Any]:
        from sb3_infonav.evaluation import ModelPolicy, evaluate

        result = evaluate(
            self.env_id,
            self._tasks,  # type: ignore[arg-type]
            ModelPolicy(self.model, deterministic=self.deterministic, seed=self.seed),
            env_kwargs=self.env_kwargs,
            seed=self.seed,
            progress=False,
        )
        s = result.summary
        row = {"timesteps": int(self.num_timesteps), "success_rate": s["sr"], "spl": s["spl"]}
        for key, name in (("sr", "success_rate"), ("spl", "spl"), ("sr_long", "success_rate_long"), ("spl_long", "spl_long")):
            if s.get(key) is not None:
                self.logger.record(f"eval/{name}", s[key])
        if self._train_tasks is not None:
            train = evaluate(
                self.env_id,
                self._train_tasks,
                ModelPolicy(self.model, deterministic=self.deterministic, seed=self.seed),
                env_kwargs=self.train_env_kwargs,
                seed=self.seed,
                progress=False,
            ).summary
            row.update(train_success_rate=train["sr"], train_spl=train["spl"])
            self.logger.record("eval/train_success_rate", train["sr"])
            self.logger.record("eval/train_spl", train["spl"])
        if self._is_best(row["success_rate"], row["spl"]):
            self.model.save(self.run_dir / "best_model.zip")
            row["best"] = True
        self.history.append(row)
        (self.run_dir / "evaluations.json").write_text(json.dumps(self.history, indent=1))
        if self.verbose:
            train = f"; train houses SR {row['train_success_rate']:.3f}" if "train_success_rate" in row else ""
            print(f"Eval at {self.num_timesteps} steps: SR {row['success_rate']:.3f} SPL {row['spl']:.3f}{train}")
        return row

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq == 0:
            self.evaluate_now()
        return True

    def _on_training_end(self) -> None:
        # the final model, unless an evaluation saw it already (within the last rollout) or training stopped short
        # of its budget (a signal, a callback): a stop then adds no candidate at an odd step to the model selection,
        # and a batch scheduler's SIGTERM is not kept waiting for a whole validation
        if self.num_timesteps < getattr(self.model, "_total_timesteps", 0):
            return
        rollout = getattr(self.model, "n_steps", 1) * self.training_env.num_envs
        if not self.history or self.num_timesteps - self.history[-1]["timesteps"] >= rollout:
            self.evaluate_now()


class StopOnSignal(BaseCallback):
    """Stop ``learn()`` at the next environment step after SIGTERM or SIGINT, never inside an update.

    A batch scheduler stops a job with SIGTERM, a user with Ctrl-C. Raising at once could cut an optimizer step in
    half (some parameters and Adam moments updated, others not) and then save that model; here the update that runs
    when the signal arrives completes, and the rollout in progress is dropped. A second signal stops at once
    (KeyboardInterrupt). Only the main thread can take signals; elsewhere this callback does nothing.

    :param signals: the signals that stop training
    :param verbose: 1 says on stderr that training stops
    """

    def __init__(self, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM), verbose: int = 1) -> None:
        super().__init__(verbose)
        self.signals = tuple(signals)
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signum
        if self.verbose:
            print(
                f"{signal.Signals(signum).name}: training stops after the current update (again to stop at once)",
                file=sys.stderr,
                flush=True,
            )

    def _on_training_start(self) -> None:
        try:
            self._previous = {s: signal.signal(s, self._handle) for s in self.signals}
        except ValueError:  # not the main thread
            self._previous = {}

    def _on_step(self) -> bool:
        return self.received is None

    def restore(self) -> None:
        """Give the signals back to their previous handlers (also after learn() raised)."""
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def _on_training_end(self) -> None:
        self.restore()
