"""The state adapter (policy_kwargs state_adapter=True): a trained layer over a frozen f's cached states."""

import importlib.util
from pathlib import Path

import pytest
import torch as th
from cue_env import SMALL_POLICY, SMALL_TDA3C, CueEnv
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_infonav import InfoNavA2C
from sb3_infonav.torch_layers import StateAdapter, adapt_states

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_model(policy="MultiInputPolicy", **kwargs):
    env = make_vec_env(CueEnv, n_envs=2, seed=0)
    small = SMALL_TDA3C if policy == "TDA3CPolicy" else SMALL_POLICY
    policy_kwargs = {**small, "freeze_encoder": True, "state_adapter": True}
    return InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", use_rms_prop=False, policy_kwargs=policy_kwargs, **kwargs)


def test_the_adapter_starts_as_the_identity_and_adapts_views_and_goal_alike():
    adapter = StateAdapter(6)
    views, goal = th.randn(3, 4, 6), th.randn(3, 6)
    same_views, same_goal = adapt_states(adapter, views, goal)
    assert th.equal(same_views, views) and th.equal(same_goal, goal)
    with th.no_grad():
        adapter.out.weight.normal_()
    new_views, new_goal = adapt_states(adapter, views, goal)
    assert not th.allclose(new_views, views)
    assert th.allclose(new_views[1, 2], adapter(views[1, 2])) and th.allclose(new_goal[2], adapter(goal[2]))


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_the_adapter_survives_the_orthogonal_init_trains_and_saves(policy, tmp_path):
    model = make_model(policy, replay_size=200, replay_steps=1, replay_batch_size=16)
    adapter = model.policy.mlp_extractor.adapter
    assert isinstance(adapter, StateAdapter)
    assert not adapter.out.weight.any() and not adapter.out.bias.any()  # SB3's init of the mlp_extractor undone
    f_before = [p.clone() for p in model.policy.features_extractor.f.parameters()]
    model.learn(4 * 16)
    assert adapter.out.weight.abs().sum() > 0  # the loss terms reach it
    assert all(th.equal(a, b) for a, b in zip(f_before, model.policy.features_extractor.f.parameters()))
    model.save(tmp_path / "m.zip")
    loaded = InfoNavA2C.load(tmp_path / "m.zip", device="cpu")
    assert loaded.policy.state_adapter is True
    assert th.equal(loaded.policy.mlp_extractor.adapter.out.weight, adapter.out.weight)


def test_the_reconstruction_shapes_the_adapter_through_its_inputs_not_its_target():
    model = make_model(ce_coef=0.0, kl_coef=0.0, recon_coef=1.0, visibility_coef=0.0)
    policy = model.policy
    adapter = policy.mlp_extractor.adapter
    with th.no_grad():
        adapter.out.weight.normal_(std=0.1)
    model.learn(16)  # fill a rollout buffer
    batch = next(model.rollout_buffer.get(batch_size=None))
    features, target = policy.encode_labelled(batch.observations, batch.oracle_next_views, batch.features)
    out = policy.evaluate_features(features, batch.actions.long().flatten(), batch.oracle_actions.long(), target)
    assert not out.target_state.requires_grad  # held fixed: the adapter cannot meet the generated state there
    assert th.allclose(out.target_state, adapter(target))
    recon = model.supervised_terms(out, batch)["recon_loss"]
    policy.zero_grad()
    recon.backward()
    assert adapter.hidden.weight.grad is not None and adapter.hidden.weight.grad.abs().sum() > 0


def test_with_f_frozen_the_gradient_shares_are_taken_on_the_adapter():
    model = make_model(grad_share_interval=1)
    model.set_logger(configure(None, []))
    logged = {}
    record = model.logger.record
    model.logger.record = lambda key, value, *a, **k: (logged.__setitem__(key, value), record(key, value, *a, **k))
    model.learn(16)
    shares = {k: v for k, v in logged.items() if k.startswith("train/grad_share_")}
    assert {"train/grad_share_ce", "train/grad_share_recon", "train/grad_share_kl"} <= set(shares)
    assert abs(sum(shares.values()) - 1.0) < 1e-6 and "train/grad_norm_adapter_recon" in logged


def test_the_grad_shares_benchmark_averages_the_logged_shares_on_the_adapter():
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "grad_shares.py"
    spec = importlib.util.spec_from_file_location("grad_shares", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    grad_shares = module.grad_shares

    shares = grad_shares(make_model(), 32)
    assert abs(sum(v for k, v in shares.items() if k.startswith("train/grad_share_")) - 1.0) < 1e-6
    assert shares["train/grad_norm_adapter_ce"] > 0
    frozen = InfoNavA2C(
        "MultiInputPolicy", make_vec_env(CueEnv, n_envs=2, seed=0), n_steps=8, device="cpu",
        policy_kwargs={**SMALL_POLICY, "freeze_encoder": True},
    )  # fmt: skip
    with pytest.raises(ValueError, match="neither a trained f nor a state adapter"):
        grad_shares(frozen, 16)
