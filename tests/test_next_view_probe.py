"""benchmarks/next_view_probe.py: the imagined next state against the views each action leads to."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import InfoNavA2C
from sb3_infonav.evaluation import make_env, sample_tasks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from next_view_probe import STOP, collect, nearest, probe  # noqa: E402

ENV, KW = "InfoNav/TestHouse-v0", {"resolution": 16}


def small_model():
    env = make_vec_env(ENV, n_envs=2, seed=0, env_kwargs=KW)
    policy_kwargs = dict(state_dim=16, latent_dim=8, controller_arch=(16,))
    return InfoNavA2C("MultiInputPolicy", env, n_steps=5, seed=0, device="cpu", policy_kwargs=policy_kwargs)


@pytest.fixture(scope="module")
def model_env_data():
    model = small_model()
    model.learn(50)
    env = make_env(ENV, KW)
    tasks = sample_tasks(env, 4, seed=1)
    return model, env, tasks, collect(model, env, tasks, seed=3)


def test_the_candidate_of_the_oracle_action_is_the_next_view_the_env_labels(model_env_data):
    model, env, tasks, data = model_env_data
    first = 0  # the first task's start state, unless the oracle stops there
    obs, _ = env.reset(seed=3, options={"task": tasks[0]})
    if env.unwrapped.oracle_action() == STOP:
        pytest.skip("the first task starts at its goal")
    np.testing.assert_array_equal(data["obs"]["view_0"][first], obs["view_0"])
    _, _, _, _, info = env.step(0)
    np.testing.assert_array_equal(data["candidates"][first, data["oracle"][first]], info["oracle_next_view"])
    assert data["valid"][first, data["oracle"][first]]
    assert all(STOP > a >= 0 for a in data["oracle"])  # goal states, whose label is the stop, are left out


def test_nearest_skips_blocked_candidates():
    cand = th.tensor([[[0.0, 0.0], [5.0, 5.0], [1.0, 1.0]]])
    state = th.tensor([[0.1, 0.0]])
    assert nearest(state, cand, th.tensor([[True, True, True]])).item() == 0
    assert nearest(state, cand, th.tensor([[False, True, True]])).item() == 2


def test_the_probe_reports_shares_of_the_visited_states(model_env_data):
    model, _, _, data = model_env_data
    out = probe(model, data, seed=0)
    assert out["n_states"] == len(data["oracle"]) > 0
    shares = [v for k, v in out.items() if "r2" not in k and k != "n_states"]
    assert all(0.0 <= v <= 1.0 for v in shares)
    assert 0.0 < out["chance_nearest_is_given"] <= 0.5  # at least two unblocked moves in a house
    assert out["front_copy_gt_r2"] <= 1.0


def test_a_prior_fitted_on_every_movement_forecasts_the_views_it_was_fitted_on():
    from forecast_fit import fit
    from next_view_probe import encode, prior_forecasts

    # an untrained model: its f keeps the views apart (the fixture's, trained briefly, has shrunk its states)
    model = small_model()
    env = make_env(ENV, KW)
    batch = encode(model.policy, collect(model, env, sample_tasks(env, 4, seed=1), seed=3))
    chance = float((1.0 / batch["valid"].sum(1).float()).mean())
    for prior_input in ("front", "views"):
        module, curve = fit(model, batch, prior_input, "all", steps=1000, batch_size=64, lr=3e-3, seed=0)
        assert curve[-1][1] < 0.5 * curve[0][1]
        assert prior_forecasts(module, batch)["forecasts_its_action"] > 2 * chance
    assert module.prior.trunk[0].in_features == 5 * model.policy.features_extractor.state_dim


def test_the_imagination_fit_routes_the_cross_entropy_as_each_variant_says(model_env_data):
    from imagination_fit import build, terms
    from next_view_probe import encode

    model, _, _, data = model_env_data
    batch = encode(model.policy, data)
    reached = {}
    for variant in ("agent", "generator_by_recon", "ce_detached"):
        module, head = build(model, seed=0, prior_input=None)
        ce, recon, kl, logits = terms(module, head, batch, variant)
        assert logits.shape == (len(batch["a_gt"]), STOP + 1) and th.isfinite(ce + recon + kl)
        ce.backward()
        reached[variant] = {
            name: any(p.grad is not None and p.grad.abs().sum() > 0 for p in part.parameters())
            for name, part in (("posterior", module.posterior), ("generator", module.generator), ("head", head))
        }
    assert reached["agent"] == {"posterior": True, "generator": True, "head": True}
    # E_1 reaches z through the generator without changing it
    assert reached["generator_by_recon"] == {"posterior": True, "generator": False, "head": True}
    assert reached["ce_detached"] == {"posterior": False, "generator": False, "head": True}


def test_the_look_ahead_variants_read_the_next_views_and_fit_the_forecaster_by_reconstruction_alone(model_env_data):
    from imagination_fit import build, terms
    from next_view_probe import encode

    model, _, _, data = model_env_data
    batch = encode(model.policy, data)
    module, head = build(model, seed=0, prior_input=None, variant="bc")
    ce, recon, _, logits = terms(module, head, batch, "bc")
    assert logits.shape == (len(batch["a_gt"]), STOP + 1) and float(recon) == 0.0 and th.isfinite(ce)

    module, head = build(model, seed=0, prior_input=None, variant="bc_next_views")
    module.eval()  # no state dropout: the same batch gives the same logits
    _, _, _, logits = terms(module, head, batch, "bc_next_views")
    moved = dict(batch, cand=batch["cand"].flip(1))  # every movement scored on another movement's view
    _, _, _, moved_logits = terms(module, head, moved, "bc_next_views")
    assert not th.allclose(logits[:, :STOP], moved_logits[:, :STOP])
    th.testing.assert_close(logits[:, STOP], moved_logits[:, STOP])  # the stop has no next view to score

    module, head = build(model, seed=0, prior_input=None, variant="bc_forecast")
    ce, recon, _, _ = terms(module, head, batch, "bc_forecast")
    assert recon.item() > 0.0
    ce.backward(retain_graph=True)
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in module.forecaster.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.score.parameters())
    recon.backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in module.forecaster.parameters())


def test_the_imagination_fit_reuses_its_states_only_for_the_arguments_that_collected_them(tmp_path, monkeypatch):
    import imagination_fit

    model = small_model()
    model.save(tmp_path / "model.zip")
    states = tmp_path / "states.pt"
    argv = ["imagination_fit.py", str(tmp_path / "model.zip"), "--env", ENV, "--train-episodes", "2", "--steps", "10"]
    argv += ["--variants", "bc", "--kl", "1e-4", "--states", str(states), "--json", str(tmp_path / "fit.json")]
    monkeypatch.setattr(sys, "argv", [*argv, "--test-episodes", "2"])
    imagination_fit.main()
    first = json.loads((tmp_path / "fit.json").read_text())["result"]
    assert states.exists() and first["n_states"]["test"] > 0
    monkeypatch.setattr(sys, "argv", [*argv, "--test-episodes", "2", "--seed", "5"])
    imagination_fit.main()  # the same states, another fit
    assert json.loads((tmp_path / "fit.json").read_text())["result"]["n_states"] == first["n_states"]
    monkeypatch.setattr(sys, "argv", [*argv, "--test-episodes", "3"])
    with pytest.raises(ValueError, match="collected for other arguments"):
        imagination_fit.main()
