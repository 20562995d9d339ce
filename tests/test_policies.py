"""InfoNavPolicy, its ablations and the TD-A3C policy: gradient routing of each loss term, ablation switches,
acting, and save/load round trips."""

import copy

import numpy as np
import pytest
import torch as th
from cue_env import SMALL_POLICY, SMALL_TDA3C, CueEnv
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import InfoNavA2C, InfoNavPolicy, TDA3CPolicy
from sb3_infonav.infonav_a2c import TABLE_I
from sb3_infonav.policies import ABLATIONS

GROUPS = {
    "encoder": "features_extractor.",
    "fusion": "mlp_extractor.fusion.",
    "posterior": "mlp_extractor.posterior.",
    "prior": "mlp_extractor.prior.",
    "generator": "mlp_extractor.generator.",
    "controller": "mlp_extractor.controller.",
    "action_net": "action_net.",
    "value_net": "value_net.",
}


def make_model(policy_kwargs=None, policy="MultiInputPolicy", n_envs=2, **kwargs):
    env = make_vec_env(CueEnv, n_envs=n_envs, seed=0)
    small = SMALL_TDA3C if policy in ("TDA3CPolicy", "GatedLSTMPolicy") else SMALL_POLICY
    return InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", policy_kwargs={**small, **(policy_kwargs or {})}, **kwargs)


def labelled_batch(model):
    _, callback = model._setup_learn(model.n_steps * model.n_envs, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    return next(model.rollout_buffer.get(batch_size=None))


def reached_groups(model, loss):
    """The parameter groups that receive a non-zero gradient from ``loss``."""
    named = [(n, p) for n, p in model.policy.named_parameters() if p.requires_grad]
    grads = th.autograd.grad(loss, [p for _, p in named], retain_graph=True, allow_unused=True)
    reached = set()
    for (name, _), grad in zip(named, grads):
        if grad is not None and grad.abs().sum() > 0:
            reached |= {g for g, prefix in GROUPS.items() if name.startswith(prefix)}
    return reached


@pytest.fixture(scope="module")
def full_model_terms():
    model = make_model()
    model.policy.set_training_mode(False)  # no spectral-norm power iteration: repeatable passes
    batch = labelled_batch(model)
    return model, batch, model.loss_terms(batch)


EVERYTHING = set(GROUPS)


@pytest.mark.parametrize(
    "term, reaches",
    [
        # E_3 reaches the posterior, the prior and what feeds them, never the generator or the heads
        ("kl_loss", {"encoder", "fusion", "posterior", "prior"}),
        # E_1 reaches the controller and, through s_{t+1}, the generator and the posterior; not the prior
        ("ce_loss", {"encoder", "fusion", "posterior", "generator", "controller", "action_net"}),
        # E_2 trains the generator from posterior and prior samples; the controller and heads are not involved
        ("recon_loss", {"encoder", "fusion", "posterior", "prior", "generator"}),
        ("value_loss", {"encoder", "fusion", "posterior", "generator", "controller", "value_net"}),
        ("policy_loss", {"encoder", "fusion", "posterior", "generator", "controller", "action_net"}),
    ],
)
def test_each_loss_term_reaches_exactly_its_modules(full_model_terms, term, reaches):
    model, _, terms = full_model_terms
    assert reached_groups(model, getattr(terms, term)) == reaches
    assert EVERYTHING - reaches  # every term leaves some module alone


def test_reconstruction_target_is_a_stop_gradient_by_default(full_model_terms):
    model, batch, _ = full_model_terms
    grads = {}
    for detach in (True, False):
        model.detach_recon_target = detach
        th.manual_seed(1)
        recon = model.loss_terms(batch).recon_loss
        grads[detach] = dict(
            zip(
                [n for n, _ in model.policy.named_parameters()],
                th.autograd.grad(recon, list(model.policy.parameters()), allow_unused=True),
            )
        )
    model.detach_recon_target = True
    for name, g in grads[True].items():
        other = grads[False][name]
        if name.startswith(GROUPS["generator"]):
            th.testing.assert_close(g, other)  # the generator sees the same target either way
    encoder = [n for n in grads[True] if n.startswith(GROUPS["encoder"])]
    # only without the stop-gradient does f also move towards the generated state
    assert any(not th.allclose(grads[True][n], grads[False][n]) for n in encoder)


def test_labels_of_unreachable_states_are_masked(full_model_terms):
    model, batch, terms = full_model_terms
    unlabelled = batch._replace(oracle_actions=th.full_like(batch.oracle_actions, -1))
    th.manual_seed(0)
    masked = model.loss_terms(unlabelled)
    assert masked.ce_loss.item() == masked.recon_loss.item() == masked.kl_loss.item() == 0.0
    assert masked.value_loss.item() > 0


@pytest.mark.parametrize(
    "row, changed",
    [
        ("Ours-FroView", {"mlp_extractor.posterior."}),
        (
            "Ours-NoGen",
            {
                "mlp_extractor.posterior.",
                "mlp_extractor.prior.",
                "mlp_extractor.prior_action_embedding.",
                "mlp_extractor.generator.",
            },
        ),
        ("Ours-VallinaGen", {"mlp_extractor.prior.", "mlp_extractor.prior_action_embedding."}),
    ],
)
def test_ablation_switches_change_only_the_modules_they_name(row, changed):
    env = make_vec_env(CueEnv, n_envs=1)
    shapes = {}
    for name in ("Ours", row):
        policy = InfoNavA2C("MultiInputPolicy", env, policy_kwargs={**SMALL_POLICY, **ABLATIONS[name]}, device="cpu").policy
        shapes[name] = {k: tuple(v.shape) for k, v in policy.state_dict().items()}
    differing = {k for k in shapes["Ours"].keys() | shapes[row].keys() if shapes["Ours"].get(k) != shapes[row].get(k)}
    assert differing
    assert {prefix for prefix in changed if any(k.startswith(prefix) for k in differing)} == changed
    assert all(any(k.startswith(prefix) for prefix in changed) for k in differing)


def _obs_batch(n=6, seed=0):
    env = CueEnv()
    env.reset(seed=seed)
    samples = [env.observation_space.sample() for _ in range(n)]
    return {k: np.stack([s[k] for s in samples]) for k in samples[0]}


@pytest.mark.parametrize("row, invariant", [("Ours-FroView", True), ("Ours", False)])
def test_front_view_posterior_ignores_the_other_views(row, invariant):
    model = make_model(ABLATIONS[row])
    model.policy.set_training_mode(False)
    obs = _obs_batch()
    other = {**obs, **{f"view_{k}": _obs_batch(seed=1)[f"view_{k}"] for k in (1, 2, 3)}}
    with th.no_grad():
        outs = [model.policy(model.policy.obs_to_tensor(o)[0], deterministic=True)[1] for o in (obs, other)]
    assert th.equal(outs[0], outs[1]) == invariant


def test_nogen_is_deterministic_and_has_no_kl():
    model = make_model(ABLATIONS["Ours-NoGen"])
    batch = labelled_batch(model)
    terms = model.loss_terms(batch)
    assert terms.kl_loss.item() == 0.0 and terms.recon_loss.item() > 0
    model.policy.set_training_mode(False)
    obs = model.policy.obs_to_tensor(_obs_batch())[0]
    with th.no_grad():
        values = [model.policy(obs, deterministic=False)[1] for _ in range(2)]
    th.testing.assert_close(values[0], values[1])


def test_vallinagen_prior_is_standard_normal():
    model = make_model(ABLATIONS["Ours-VallinaGen"])
    batch = labelled_batch(model)
    out = model.policy.evaluate_labelled(
        batch.observations, batch.actions.long().flatten(), batch.oracle_actions, batch.oracle_next_views
    )
    mean, log_var = out.imagination.prior
    assert th.equal(mean, th.zeros_like(mean)) and th.equal(log_var, th.zeros_like(log_var))
    assert out.imagination.prior_next_state is None
    assert model.policy.mlp_extractor.prior is None


def test_predict_needs_only_the_observation_and_the_mean_latent_is_deterministic():
    model = make_model()
    obs = _obs_batch(16)
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    # sampled z: the value differs between passes
    model.policy.set_training_mode(False)
    t = model.policy.obs_to_tensor(obs)[0]
    with th.no_grad():
        v1, v2 = (model.policy(t)[1] for _ in range(2))
    assert not th.equal(v1, v2)


SAVE_LOAD_ROWS = ["Ours", "Ours-FroView", "Ours-NoGen", "Ours-VallinaGen", "TD-A3C(BC)", "Gated-LSTM-A3C(BC)"]


@pytest.mark.parametrize("row", SAVE_LOAD_ROWS)
def test_save_load_round_trip_gives_identical_deterministic_actions(tmp_path, row):
    config = copy.deepcopy(TABLE_I[row])
    policy = config.pop("policy")
    policy_kwargs = config.pop("policy_kwargs", {})
    model = make_model(policy_kwargs, policy=policy, learning_rate=1e-3, **config)
    model.learn(64)
    obs = _obs_batch(32)
    actions, _ = model.predict(obs, deterministic=True)
    with th.no_grad():
        values = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0]) if row == "TD-A3C(BC)" else None
    model.save(tmp_path / "model.zip")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded.policy) is type(model.policy)
    for key, value in policy_kwargs.items():
        assert getattr(loaded.policy, key) == value
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    if values is not None:
        with th.no_grad():
            th.testing.assert_close(loaded.policy.predict_values(loaded.policy.obs_to_tensor(obs)[0]), values)
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(loaded.policy.state_dict()[key], value)
    assert (loaded.ce_coef, loaded.recon_coef, loaded.kl_coef, loaded.pg_coef) == (
        model.ce_coef,
        model.recon_coef,
        model.kl_coef,
        model.pg_coef,
    )


def test_tda3c_policy_is_a_plain_sb3_policy():
    env = make_vec_env(CueEnv, n_envs=2, seed=0)
    model = A2C(TDA3CPolicy, env, n_steps=4, policy_kwargs=SMALL_TDA3C, device="cpu", seed=0)
    model.learn(16)
    assert not hasattr(model.policy.mlp_extractor, "generator")
    assert InfoNavA2C.policy_aliases["MultiInputPolicy"] is InfoNavPolicy


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
@pytest.mark.parametrize("freeze", [False, True])
def test_thumbnail_states_end_in_the_pooled_image_and_match_fusion_reads_the_difference(tmp_path, policy, freeze):
    model = make_model(dict(thumbnail=4, fusion="match", freeze_encoder=freeze), policy=policy, learning_rate=1e-3)
    extractor = model.policy.features_extractor
    assert extractor.state_dim == 32 + 3 * 4 * 4
    obs = _obs_batch(8)
    model.policy.set_training_mode(False)  # no spectral-norm power iteration between the passes
    t = model.policy.obs_to_tensor(obs)[0]
    with th.no_grad():
        features = model.policy.extract_features(t)
    views = features[:, : 4 * extractor.state_dim].reshape(8, 4, -1)
    image = model.policy.preprocess(t)["view_0"].float()
    image = image / 255.0 if image.max() > 1 else image
    # the state of view_0: f(x), then x average-pooled to 4 x 4
    th.testing.assert_close(views[:, 0, 32:], th.nn.functional.adaptive_avg_pool2d(image, 4).flatten(1))
    with th.no_grad():
        th.testing.assert_close(views[:, 0, :32], extractor.f(image))
    fusion = model.policy.mlp_extractor.fusion
    assert fusion.match and fusion.net[0].in_features == 4 * extractor.state_dim
    model.learn(32)
    model.save(tmp_path / "model.zip")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", device="cpu")
    assert (loaded.policy.thumbnail, loaded.policy.fusion) == (4, "match")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_unknown_fusion_and_negative_thumbnail_are_clear_errors():
    with pytest.raises(ValueError, match="fusion must be one of"):
        make_model(dict(fusion="sum"))
    with pytest.raises(ValueError, match="thumbnail must be >= 0"):
        make_model(dict(thumbnail=-1))


def test_adam_is_fused_with_sb3s_eps_and_takes_the_same_steps_as_the_per_tensor_adam():
    model = make_model(use_rms_prop=False)
    opt = model.policy.optimizer
    assert isinstance(opt, th.optim.Adam) and opt.defaults["fused"] and opt.defaults["eps"] == 1e-5
    # a caller's choice of implementation is kept, and RMSprop (the paper's) is left alone
    chosen = make_model(dict(optimizer_kwargs=dict(foreach=True)), use_rms_prop=False).policy.optimizer
    assert chosen.defaults["foreach"] and not chosen.defaults.get("fused")
    assert isinstance(make_model().policy.optimizer, th.optim.RMSprop)

    per_tensor = make_model(use_rms_prop=False)  # the same seed: the same initial parameters
    start = [p.detach().clone() for p in model.policy.parameters()]
    assert all(th.equal(a, b) for a, b in zip(start, per_tensor.policy.parameters()))
    per_tensor.policy.optimizer = th.optim.Adam(per_tensor.policy.parameters(), lr=1e-3, eps=1e-5, foreach=False)
    batch = labelled_batch(model)
    for m in (model, per_tensor):
        m.policy.optimizer.param_groups[0]["lr"] = 1e-3
        m.policy.set_training_mode(False)  # no spectral-norm power iteration: the same passes in both
        th.manual_seed(1)  # the same samples of z
        for _ in range(3):
            m._optimize(m.weighted_terms(m.loss_terms(batch)))
    for (name, a), b in zip(model.policy.named_parameters(), per_tensor.policy.parameters()):
        assert th.allclose(a, b, atol=1e-6), name
    assert any(not th.equal(a, b) for a, b in zip(start, model.policy.parameters()))  # the steps were taken


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_state_dropout_hides_the_same_dimensions_of_views_and_goal_and_only_in_training(tmp_path, policy):
    model = make_model(dict(thumbnail=4, fusion="match", freeze_encoder=True, state_dropout=0.5), policy=policy)
    plain = make_model(dict(thumbnail=4, fusion="match", freeze_encoder=True), policy=policy)  # same seed, same weights
    module = model.policy.mlp_extractor
    # one mask per sample, shared by its views and its goal: where all four views are the goal, |v - g| stays 0
    goal = th.rand(64, 16) + 0.5
    module.train()
    views, dropped_goal = module.state_dropout(goal.unsqueeze(1).expand(64, 4, 16), goal)
    assert th.equal(views, dropped_goal.unsqueeze(1).expand_as(views))
    hidden = dropped_goal == 0
    assert 0.3 < hidden.float().mean() < 0.7 and th.allclose(dropped_goal[~hidden], 2 * goal[~hidden])
    # acting and evaluation (eval mode) see the whole state: the same outputs as without dropout
    obs = model.policy.obs_to_tensor(_obs_batch(8))[0]
    for m in (model, plain):
        m.policy.set_training_mode(False)
    with th.no_grad():
        logits = []
        for m in (model, plain):
            th.manual_seed(0)  # the same samples of z
            logits.append(m.policy.get_distribution(obs).distribution.logits)
        th.testing.assert_close(*logits)
        model.policy.set_training_mode(True)
        plain.policy.set_training_mode(True)
        th.manual_seed(0)
        a = model.policy.evaluate_actions(obs, th.zeros(8))[0]
        th.manual_seed(0)
        b = plain.policy.evaluate_actions(obs, th.zeros(8))[0]
    assert not th.allclose(a, b)  # training passes do drop
    model.save(tmp_path / "model.zip")
    assert InfoNavA2C.load(tmp_path / "model.zip", device="cpu").policy.mlp_extractor.state_dropout.p == 0.5


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_set_training_mode_puts_every_module_in_the_mode_even_one_switched_alone(policy):
    # set_training_mode skips nn.Module.train when nothing would change: a module switched on its own must still follow
    model = make_model(dict(thumbnail=4, fusion="match", freeze_encoder=True, state_dropout=0.5), policy=policy)
    p = model.policy
    p.set_training_mode(False)
    assert not any(m.training for m in p.modules())
    p.mlp_extractor.state_dropout.train()  # e.g. a user's hook, or a module left in training by other code
    p.set_training_mode(False)
    assert not any(m.training for m in p.modules())
    p.set_training_mode(True)
    # all in training but the frozen f, which its extractor keeps in eval mode (its cached states stay valid)
    f_modules = {id(m) for m in p.features_extractor.f.modules()}
    assert all(m.training for m in p.modules() if id(m) not in f_modules)
    assert not any(m.training for m in p.features_extractor.f.modules())
    p.set_training_mode(False)
    p.mlp_extractor.train()
    model.predict(_obs_batch(1))  # predict() sets the eval mode itself
    assert not any(m.training for m in p.modules())


def test_state_dropout_outside_0_1_is_a_clear_error():
    with pytest.raises(ValueError, match=r"state_dropout must be in \[0, 1\), got 1.0"):
        make_model(dict(state_dropout=1.0))


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_rollout_forward_draws_what_sb3s_distribution_draws(policy):
    """forward() samples without a torch Distribution; the same seed gives the same actions and log-probabilities
    as SB3's CategoricalDistribution on the same latent, and the argmax with deterministic=True."""
    model = make_model(policy=policy, n_envs=4)
    model.policy.set_training_mode(False)
    with th.no_grad():
        model.policy.action_net.bias.copy_(th.linspace(-1.0, 1.0, 7))  # a spread-out distribution
    obs = model.policy.obs_to_tensor(model.env.reset())[0]
    obs = {k: v.repeat(50, *[1] * (v.dim() - 1)) for k, v in obs.items()}  # 200 rows
    with th.no_grad():
        for deterministic in (False, True):
            th.manual_seed(1)
            actions, values, log_prob = model.policy(obs, deterministic=deterministic)
            th.manual_seed(1)
            features = model.policy.extract_features(obs)
            if policy == "MultiInputPolicy":
                latent = model.policy.mlp_extractor.forward_actor(features, deterministic=deterministic)
            else:
                latent = model.policy.mlp_extractor.forward_actor(features)
            distribution = model.policy._get_action_dist_from_latent(latent)
            expected = distribution.get_actions(deterministic=deterministic)
            assert th.equal(actions, expected)
            assert th.allclose(log_prob, distribution.log_prob(expected))
            assert th.allclose(values, model.policy.value_net(latent))
            assert actions.shape == (200,) and actions.dtype == th.int64
        assert len(th.unique(model.policy(obs)[0])) > 3  # sampled: several actions over the 200 rows
