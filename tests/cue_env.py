"""A tiny env with GraphNavEnv's observation and info layout whose correct action is drawn in the front view.

Every step draws a new cue k in 0..6, i.i.d., and paints column block k of ``view_0``; the oracle labels of the
state acted in are ``oracle_action = k`` and ``oracle_next_view = view_0``. With ``label_shift=1`` the info
reports the next state's cue instead (a misaligned label), which no policy can learn from.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

N_ACTIONS = 7
SMALL_TDA3C = dict(state_dim=32, controller_arch=(64, 32))
SMALL_POLICY = dict(SMALL_TDA3C, latent_dim=16)


def cue_of(view: np.ndarray) -> int:
    """The cue painted in a view (channel-last or channel-first)."""
    v = view if view.shape[-1] == 3 else view.transpose(1, 2, 0)
    return int(np.argmax(v[..., 0].mean(axis=0).reshape(N_ACTIONS, -1).mean(axis=1)))


class CueEnv(gym.Env):
    """See the module docstring.

    :param size: image side (a multiple of 7 plus nothing: columns 2k..2k+1 of a 14-wide band carry the cue)
    :param label_shift: 0 labels the state acted in (correct), 1 the state reached (misaligned)
    :param p_end: probability that an episode terminates after a step
    :param max_steps: truncation limit
    :param cue_once: the cue is drawn only in an episode's first observation and labels every step of the episode,
        and ``prev_action`` always reads "none" (a policy right at the first step could otherwise repeat its action):
        after the first step only a policy with memory can know the label
    """

    def __init__(
        self, size: int = 14, label_shift: int = 0, p_end: float = 0.15, max_steps: int = 12, cue_once: bool = False
    ) -> None:
        super().__init__()
        image = spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.observation_space = spaces.Dict(
            {**{f"view_{k}": image for k in range(4)}, "target": image, "prev_action": spaces.Discrete(N_ACTIONS + 1)}
        )
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.size, self.label_shift, self.p_end, self.max_steps = size, label_shift, p_end, max_steps
        self.cue_once = cue_once

    def _draw(self) -> None:
        views = self.np_random.integers(0, 60, (4, self.size, self.size, 3), dtype=np.uint8)
        if not self.cue_once or self._t == 0:  # cue_once: the first view's cue labels the whole episode, unseen after
            self._cue = int(self.np_random.integers(N_ACTIONS))
            width = self.size // N_ACTIONS
            views[0, :, width * self._cue : width * (self._cue + 1), 0] = 255
        self._views = views

    def _obs(self) -> dict[str, Any]:
        return {**{f"view_{k}": self._views[k] for k in range(4)}, "target": self._target, "prev_action": self._prev}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
        super().reset(seed=seed)
        self._target = self.np_random.integers(0, 255, (self.size, self.size, 3), dtype=np.uint8)
        self._prev, self._t = N_ACTIONS, 0
        self._draw()
        return self._obs(), {}

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        a = int(action)
        label, next_view = self._cue, self._views[0].copy()
        reward = 1.0 if a == label else 0.0
        self._prev, self._t = N_ACTIONS if self.cue_once else a, self._t + 1
        self._draw()
        if self.label_shift:
            label = self._cue
        terminated = bool(self.np_random.random() < self.p_end)
        truncated = not terminated and self._t >= self.max_steps
        info = {"oracle_action": label, "oracle_next_view": next_view, "is_success": reward > 0}
        return self._obs(), reward, terminated, truncated, info


class DropInfo(gym.Wrapper):
    """A wrapper that rebuilds the info dict and so loses the oracle labels."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, _ = self.env.step(action)
        return obs, reward, terminated, truncated, {}


def cue_accuracy(model, n: int = 300, size: int = 14) -> float:
    """Share of ``n`` fresh CueEnv states where the model's most likely action is the painted cue."""
    env = CueEnv(size=size)
    obs, _ = env.reset(seed=123)
    correct = 0
    for _ in range(n):
        action, _ = model.predict(obs, deterministic=True)
        correct += int(action) == cue_of(obs["view_0"])
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return correct / n
