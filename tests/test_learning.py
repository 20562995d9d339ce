"""Learning checks at the default model sizes: the model must fit what it is shown.

Both for the class defaults (``InfoNavA2C("MultiInputPolicy", env)``, at learning rates 1e-4 and 1e-3)
and for the shipped SynthHouse configuration (``zoo_configs/infonav_a2c.yml``), with every loss term on:

- a cue env (the oracle action is painted in the front view) learned to >= 95% in <= 100 updates;
- a fixed set of labelled SynthHouse samples fitted to >= 90% oracle accuracy ("the argmax is one of
  the shortest actions") in <= 500 updates.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch as th
from conftest import TORCH_THREADS
from cue_env import CueEnv, cue_accuracy
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.cli.train import ZOO_KEYS, load_section, parse_policy_kwargs, resolve_config_path
from sb3_infonav.diagnostics import collect_labelled_samples, fit_labelled_samples


def default_config() -> dict:
    """The InfoNavA2C kwargs of the shipped SynthHouse configuration (its pretrain stage shortened to one epoch)."""
    section = load_section(resolve_config_path(None), "InfoNav/SynthHouse-v0")
    kwargs = {k: v for k, v in section.items() if k not in ZOO_KEYS}
    kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs.get("policy_kwargs"))
    if section.get("pretrain_encoder") is not None:
        kwargs["encoder_weights"] = _pretrained_for_the_default_config(kwargs["policy_kwargs"])
    return kwargs


@functools.cache
def _pretrained(state_dim: int):
    from sb3_infonav.pretrain import pretrain_encoder, scene_images

    return pretrain_encoder(scene_images("InfoNav/SynthHouse-v0", "train"), state_dim=state_dim, epochs=1, progress=False)


def _pretrained_for_the_default_config(policy_kwargs: dict):
    return _pretrained(int(policy_kwargs.get("state_dim", 512)))


CONFIGS = {
    "class defaults, lr 1e-4": dict(learning_rate=1e-4),
    "class defaults, lr 1e-3": dict(learning_rate=1e-3),
    "default config": "default",
}


def make(env, config, pretrained: bool = True) -> InfoNavA2C:
    kwargs = default_config() if config == "default" else dict(config)
    if not pretrained:  # f's pretrained weights are for SynthHouse images: elsewhere f stays frozen at its init
        kwargs.pop("encoder_weights", None)
    return InfoNavA2C("MultiInputPolicy", env, seed=0, device="cpu", **kwargs)


class CueAccuracyStop(BaseCallback):
    """Stops learning once the cue accuracy, checked every ``check_every`` updates, reaches 0.95.

    Only saves time: until it stops, the run is the one a plain ``learn`` makes.
    """

    def __init__(self, check_every: int) -> None:
        super().__init__()
        self.check_every, self.accuracy = check_every, {}

    def _on_rollout_start(self) -> None:
        n = self.model._n_updates
        if n and n % self.check_every == 0:
            self.accuracy[n] = cue_accuracy(self.model, size=28)

    def _on_step(self) -> bool:
        return max(self.accuracy.values(), default=0.0) < 0.95


@pytest.mark.parametrize("config", list(CONFIGS))
def test_cue_env_is_learned_in_100_updates(config):
    th.set_num_threads(min(2, TORCH_THREADS))
    env = make_vec_env(lambda: CueEnv(size=28), n_envs=6, seed=0)
    model = make(env, CONFIGS[config], pretrained=False)
    stop = CueAccuracyStop(check_every=10)
    model.learn(100 * model.n_steps * model.n_envs, callback=stop)
    accuracy = stop.accuracy
    if model._n_updates not in accuracy:  # ran all 100 updates: the last one is not checked yet
        accuracy[model._n_updates] = cue_accuracy(model, size=28)
    assert model._n_updates <= 100
    assert max(accuracy.values()) >= 0.95, accuracy


@pytest.fixture(scope="module")
def synthhouse_env():
    return make_vec_env("InfoNav/SynthHouse-v0", n_envs=6, seed=0, env_kwargs=dict(split="train"))


@pytest.mark.parametrize("config", list(CONFIGS))
def test_fixed_synthhouse_samples_are_fitted_in_500_updates(config, synthhouse_env):
    th.set_num_threads(min(2, TORCH_THREADS))
    model = make(synthhouse_env, CONFIGS[config])
    samples = collect_labelled_samples(model, n_rollouts=5)
    assert len(samples.actions) == 300
    labels = samples.oracle_actions
    majority = float((labels == labels.mode().values).float().mean())
    # checked every 5 updates: the criterion is 90% at any update, and at lr 1e-3 the accuracy swings by up to 0.08
    # between checks once it climbs (0.88, 0.82, 0.90 at 450, 475, 500 on one machine); it also stops sooner
    curve = fit_labelled_samples(model, samples, updates=500, eval_every=5, stop_at=0.9)
    assert curve[0] < 0.7 and majority < 0.7  # not already fitted, nor fittable by one constant action
    assert max(curve.values()) >= 0.9, curve
    assert np.isfinite(list(curve.values())).all()
