"""Sanity checks of learning: can a model fit a small fixed set of labelled samples with its full loss?

A model that cannot fit a few hundred labelled transitions has a bug (of scale, range, optimizer or
label) whatever the objective says; these functions make that check one call, for tests and for
``benchmarks/fit_check.py``.

    samples = collect_labelled_samples(model, n_rollouts=10)   # 10 rollouts of n_envs x n_steps
    curve = fit_labelled_samples(model, samples, updates=500)  # {update: oracle accuracy on the set}
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from stable_baselines3.common.logger import Logger

from sb3_infonav.buffers import InfoNavRolloutBufferSamples
from sb3_infonav.infonav_a2c import InfoNavA2C


def _cat(parts: Sequence[InfoNavRolloutBufferSamples]) -> InfoNavRolloutBufferSamples:
    fields = {}
    for name in InfoNavRolloutBufferSamples._fields:
        values = [getattr(p, name) for p in parts]
        if isinstance(values[0], dict):
            fields[name] = {k: th.cat([v[k] for v in values]) for k in values[0]}
        elif values[0] is None:  # a field the buffer does not fill (the features of a trained f)
            fields[name] = None
        else:
            fields[name] = th.cat(values)
    return InfoNavRolloutBufferSamples(**fields)


def _index(samples: InfoNavRolloutBufferSamples, idx: th.Tensor) -> InfoNavRolloutBufferSamples:
    fields = {}
    for name in InfoNavRolloutBufferSamples._fields:
        value = getattr(samples, name)
        if isinstance(value, dict):
            fields[name] = {k: v[idx] for k, v in value.items()}
        else:
            fields[name] = None if value is None else value[idx]
    return InfoNavRolloutBufferSamples(**fields)


def collect_labelled_samples(model: InfoNavA2C, n_rollouts: int = 10) -> InfoNavRolloutBufferSamples:
    """``n_rollouts`` rollouts of the model's own policy (n_envs x n_steps samples each), with their labels."""
    _, callback = model._setup_learn(n_rollouts * model.n_steps * model.n_envs, None, reset_num_timesteps=True)
    parts = []
    for _ in range(n_rollouts):
        if not model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps):  # type: ignore[arg-type]
            raise RuntimeError("a callback stopped the rollout")
        parts.extend(model.rollout_buffer.get(batch_size=None))
    return _cat(parts)


@th.no_grad()
def oracle_accuracy(model: InfoNavA2C, samples: InfoNavRolloutBufferSamples) -> float:
    """Share of the labelled samples whose most likely action is a shortest one (the policy in eval mode)."""
    model.policy.set_training_mode(False)
    return float(model.loss_terms(samples).oracle_accuracy)


def fit_labelled_samples(
    model: InfoNavA2C,
    samples: InfoNavRolloutBufferSamples,
    updates: int = 500,
    batch_size: int | None = None,
    eval_every: int = 50,
    seed: int = 0,
    stop_at: float | None = None,
) -> dict[int, float]:
    """Train on a fixed set with the model's full loss (every weighted term) and return the accuracy curve.

    Each update is one :meth:`InfoNavA2C.gradient_step` on a minibatch of ``batch_size`` samples drawn
    from the set (the model's rollout batch, n_envs x n_steps, by default), as training makes them.

    :param stop_at: stop once the accuracy on the set reaches this
    :return: ``{update: oracle accuracy on the whole set}`` at 0 and every ``eval_every`` updates
    """
    batch_size = batch_size or model.n_steps * model.n_envs
    if getattr(model, "_logger", None) is None:  # a model that never learned has no logger yet
        model.set_logger(Logger(folder=None, output_formats=[]))
    n = len(samples.actions)
    rng = np.random.default_rng(seed)
    curve = {0: oracle_accuracy(model, samples)}
    for update in range(1, updates + 1):
        model.policy.set_training_mode(True)
        idx = th.as_tensor(rng.choice(n, size=min(batch_size, n), replace=False))
        model.gradient_step(_index(samples, idx))
        model._n_updates += 1
        if update % eval_every == 0 or update == updates:
            curve[update] = oracle_accuracy(model, samples)
            if stop_at is not None and curve[update] >= stop_at:
                break
    return curve


__all__ = ["collect_labelled_samples", "fit_labelled_samples", "oracle_accuracy"]
