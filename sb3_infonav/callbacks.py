"""Training callbacks: the paper's scene curriculum.

Configured in a zoo YAML file like any rl-zoo callback::

    callback:
      - sb3_infonav.callbacks.SceneCurriculum:
          categories: [kitchen, living_room, bedroom, bathroom]
          stage_timesteps: 50000
"""

from __future__ import annotations

from collections.abc import Sequence

from stable_baselines3.common.callbacks import BaseCallback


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
