"""benchmarks/imagination_probe.py: episodes with z from the prior instead of the posterior."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import InfoNavA2C
from sb3_infonav.evaluation import ModelPolicy, evaluate, make_env, sample_tasks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from imagination_probe import ImaginedPolicy  # noqa: E402

ENV, KW = "InfoNav/TestHouse-v0", {"resolution": 16}
SMALL = dict(state_dim=16, latent_dim=8, controller_arch=(16,))


@pytest.fixture(scope="module")
def model_and_tasks():
    env = make_vec_env(ENV, n_envs=2, seed=0, env_kwargs=KW)
    model = InfoNavA2C("MultiInputPolicy", env, n_steps=5, seed=0, device="cpu", policy_kwargs=SMALL)
    model.learn(100)
    return model, sample_tasks(make_env(ENV, KW), 6, seed=1)


def episodes(model, tasks, policy, n_envs=1):
    return [e.to_dict() for e in evaluate(ENV, tasks, policy, KW, n_envs=n_envs, seed=5, progress=False).episodes]


@pytest.mark.parametrize("n_envs", [1, 2])
def test_the_posterior_source_is_the_evaluated_model_episode_for_episode(model_and_tasks, n_envs):
    model, tasks = model_and_tasks
    assert episodes(model, tasks, ImaginedPolicy(model, "posterior", seed=5), n_envs) == episodes(
        model, tasks, ModelPolicy(model, seed=5), n_envs
    )


def test_the_prior_sources_act_on_the_prior_s_next_state(model_and_tasks, monkeypatch):
    model, tasks = model_and_tasks
    module = model.policy.mlp_extractor
    read, controller = [], module.controller.forward

    def spy(front, next_state, prev):  # which next state the acting controller reads
        read.append(next_state)
        return controller(front, next_state, prev)

    given = []
    imagine = module.imagine

    def spy_imagine(features, oracle_actions=None, deterministic=False):
        imagination = imagine(features, oracle_actions=oracle_actions, deterministic=deterministic)
        given.append((oracle_actions, imagination))
        return imagination

    monkeypatch.setattr(module.controller, "forward", spy)
    monkeypatch.setattr(module, "imagine", spy_imagine)
    oracle = ImaginedPolicy(model, "prior-oracle", seed=5)
    run = evaluate(ENV, tasks, oracle, KW, seed=5, progress=False)
    # per step: imagine's own controller pass on the posterior's state, then the one the action is sampled from
    assert len(run.episodes) == len(tasks) and len(read) == 2 * len(given) > 2 * len(tasks)
    for (actions, imagination), next_state in zip(given, read[1::2]):
        assert actions is not None and next_state is imagination.prior_next_state


def test_the_prior_is_fed_the_oracle_action_or_a_random_one(model_and_tasks, monkeypatch):
    model, _ = model_and_tasks
    fed, imagine = [], model.policy.mlp_extractor.imagine

    def spy_imagine(features, oracle_actions=None, deterministic=False):
        fed.append(int(oracle_actions[0]))
        return imagine(features, oracle_actions=oracle_actions, deterministic=deterministic)

    monkeypatch.setattr(model.policy.mlp_extractor, "imagine", spy_imagine)
    vec = make_vec_env(ENV, n_envs=3, seed=2, env_kwargs=KW)
    obs, oracle_fed, random_fed = vec.reset(), [], []
    with_oracle, with_random = ImaginedPolicy(model, "prior-oracle", seed=5), ImaginedPolicy(model, "prior-random", seed=5)
    for _ in range(10):
        oracle = vec.env_method("oracle_action")
        fed.clear()
        actions = with_oracle.act(obs, vec, np.zeros(3, dtype=bool))
        assert fed == oracle
        oracle_fed += oracle
        fed.clear()
        with_random.act(obs, vec, np.zeros(3, dtype=bool))
        random_fed += fed
        obs, *_ = vec.step(actions)
    assert random_fed != oracle_fed and len(set(random_fed)) > 3 and set(random_fed) <= set(range(7))


def test_a_policy_without_the_conditional_prior_is_refused():
    env = make_vec_env(ENV, n_envs=1, seed=0, env_kwargs=KW)
    td = InfoNavA2C("TDA3CPolicy", env, n_steps=5, device="cpu", policy_kwargs=dict(state_dim=16, controller_arch=(16,)))
    with pytest.raises(ValueError, match="prior-oracle.*conditional prior"):
        ImaginedPolicy(td, "prior-oracle")
    with pytest.raises(ValueError, match="source must be one of"):
        ImaginedPolicy(td, "prior")
