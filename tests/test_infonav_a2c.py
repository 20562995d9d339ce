"""InfoNavA2C: oracle labels from the step infos, the loss weights, VecEnvs, callbacks and evaluation."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from cue_env import SMALL_POLICY, SMALL_TDA3C, CueEnv, DropInfo, cue_accuracy, cue_of
from stable_baselines3 import A2C
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecTransposeImage

from sb3_infonav import InfoNavA2C, TDA3CPolicy
from sb3_infonav.buffers import InfoNavRolloutBuffer
from sb3_infonav.torch_layers import split_features

SMOKE_STEPS = 90_000  # about 7 minutes on one core


def make_model(env=None, n_envs=2, **kwargs):
    env = env if env is not None else make_vec_env(CueEnv, n_envs=n_envs, seed=0)
    kwargs.setdefault("policy_kwargs", SMALL_POLICY)
    return InfoNavA2C("MultiInputPolicy", env, seed=0, device="cpu", **kwargs)


def collect(model):
    _, callback = model._setup_learn(model.n_steps * model.n_envs, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    return model.rollout_buffer


def assert_term_moves(model, loss, moved, still):
    """``loss``'s gradients reach every part in ``moved`` and none in ``still``."""
    model.policy.optimizer.zero_grad()
    loss.backward()
    for part in still:
        assert all(p.grad is None or not p.grad.any() for p in part.parameters())
    for part in moved:
        assert any(p.grad is not None and p.grad.any() for p in part.parameters())


def assert_term_falls(model, batch, name, updates):
    """``updates`` optimizer steps on the term ``name`` alone bring it below 70% of where it started."""
    model.policy.set_training_mode(False)
    before = getattr(model.loss_terms(batch), name).item()
    for _ in range(updates):
        model.policy.set_training_mode(True)
        model._optimize({name: getattr(model.loss_terms(batch), name)})
    model.policy.set_training_mode(False)
    assert getattr(model.loss_terms(batch), name).item() < 0.7 * before


def test_labels_are_stored_with_the_observation_they_label():
    model = make_model(n_envs=3, n_steps=40)
    assert isinstance(model.env, VecTransposeImage)  # images reach the buffer channel-first, infos stay channel-last
    buffer = collect(model)
    assert buffer.episode_starts[1:].any()  # the rollout crosses episode ends
    # CueEnv's oracle_next_view is the front view of the state acted in, its label the cue drawn in it
    np.testing.assert_array_equal(buffer.oracle_next_views, buffer.observations["view_0"])
    cues = np.array([[cue_of(v) for v in step] for step in buffer.observations["view_0"]])
    np.testing.assert_array_equal(buffer.oracle_actions, cues)


def test_graph_nav_env_labels_predict_the_next_observation():
    """On the real env: where the agent happened to take the oracle action, the stored x^gt_{t+1} is the next front view."""
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=8, seed=0, env_kwargs=dict(resolution=32))
    buffer = collect(make_model(env, n_steps=40))
    acted = buffer.actions[:-1, :, 0] == buffer.oracle_actions[:-1]
    same_episode = buffer.episode_starts[1:] == 0
    checked = np.argwhere(acted & same_episode & (buffer.oracle_actions[:-1] != 6))
    assert len(checked) > 10
    for t, i in checked:
        np.testing.assert_array_equal(buffer.oracle_next_views[t, i], buffer.observations["view_0"][t + 1, i])
    stops = np.argwhere(buffer.oracle_actions == 6)
    for t, i in stops:  # stop: the next view is the current one
        np.testing.assert_array_equal(buffer.oracle_next_views[t, i], buffer.observations["view_0"][t, i])


def test_buffer_stores_images_as_uint8_and_reports_its_size():
    model = make_model(n_steps=4)
    buffer = model.rollout_buffer
    assert isinstance(buffer, InfoNavRolloutBuffer)
    assert all(buffer.observations[k].dtype == np.uint8 for k in ("view_0", "view_1", "view_2", "view_3", "target"))
    assert buffer.oracle_next_views.dtype == np.uint8
    image_bytes = 6 * 14 * 14 * 3  # 4 views, target, oracle next view
    assert image_bytes <= buffer.bytes_per_transition < image_bytes + 100


@pytest.mark.parametrize("label_shift", [0, 1])
def test_label_alignment_behaviour_cloning(label_shift):
    """BC (ce only) learns the cue from aligned labels; a label shifted by one step carries no information."""
    env = make_vec_env(CueEnv, n_envs=8, seed=0, env_kwargs=dict(label_shift=label_shift))
    model = make_model(env, n_steps=4, learning_rate=1e-3, ce_coef=1.0, recon_coef=0.0, kl_coef=0.0, vf_coef=0.0)
    model.learn(3000)
    accuracy = cue_accuracy(model)
    if label_shift == 0:
        assert accuracy >= 0.95
    else:
        assert accuracy < 0.4


def test_missing_labels_raise_naming_the_key_and_the_wrapper():
    env = DummyVecEnv([lambda: DropInfo(CueEnv())])
    model = make_model(env, n_steps=4)
    with pytest.raises(KeyError, match=r"oracle_action.*DropInfo"):
        model.learn(8)
    # without supervised terms the labels are not needed
    make_model(
        DummyVecEnv([lambda: DropInfo(CueEnv())]), n_steps=4, ce_coef=0.0, recon_coef=0.0, kl_coef=0.0, pg_coef=1.0
    ).learn(8)


def _update_after_changing_advantages(pg_coef, scale):
    model = make_model(n_steps=8, pg_coef=pg_coef)
    buffer = collect(model)
    buffer.advantages[:] = scale * np.random.default_rng(0).standard_normal(buffer.advantages.shape)
    th.manual_seed(0)
    np.random.seed(0)  # noqa: NPY002 (the buffer shuffles with the legacy global generator)
    model.train()
    return th.cat([p.detach().flatten() for p in model.policy.parameters()])


def test_advantages_do_not_enter_with_pg_coef_zero():
    th.testing.assert_close(_update_after_changing_advantages(0.0, 0.0), _update_after_changing_advantages(0.0, 1e6))
    assert not th.allclose(_update_after_changing_advantages(1.0, 0.0), _update_after_changing_advantages(1.0, 1e6))


def test_pg_only_with_the_plain_policy_is_sb3_a2c():
    """ce = recon = kl = 0, pg = 1 with TDA3CPolicy takes exactly SB3 A2C's update."""
    params = []
    for algo in ("sb3", "infonav"):
        env = make_vec_env(CueEnv, n_envs=2, seed=0)
        kwargs = dict(
            n_steps=5,
            learning_rate=1e-3,
            ent_coef=0.01,
            seed=0,
            device="cpu",
            policy_kwargs=dict(state_dim=32, controller_arch=(64, 32)),
        )
        if algo == "sb3":
            model = A2C(TDA3CPolicy, env, **kwargs)
        else:
            model = InfoNavA2C(TDA3CPolicy, env, ce_coef=0.0, recon_coef=0.0, kl_coef=0.0, pg_coef=1.0, **kwargs)
        model.learn(30)
        params.append(th.cat([p.detach().flatten() for p in model.policy.parameters()]))
    th.testing.assert_close(params[0], params[1])


def test_policy_kwargs_of_the_caller_are_not_modified():
    policy_kwargs = dict(SMALL_POLICY)
    make_model(policy_kwargs=policy_kwargs)
    assert policy_kwargs == SMALL_POLICY  # A2C would add its RMSprop settings to the dict it is given


def test_losses_are_logged():
    model = make_model(n_steps=4)
    model.learn(8)
    logged = model.logger.name_to_value
    for name in ("ce_loss", "recon_loss", "kl_loss", "value_loss", "policy_loss", "oracle_accuracy"):
        assert f"train/{name}" in logged and np.isfinite(logged[f"train/{name}"])


def test_subproc_vec_env_callbacks_evaluate_and_load(tmp_path):
    env = make_vec_env(CueEnv, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        model = make_model(env, n_steps=4)
        eval_env = VecTransposeImage(make_vec_env(CueEnv, n_envs=1, seed=1))
        callbacks = [
            CheckpointCallback(save_freq=4, save_path=str(tmp_path / "ckpt")),
            EvalCallback(eval_env, eval_freq=4, n_eval_episodes=2, best_model_save_path=str(tmp_path / "best")),
        ]
        model.learn(24, callback=callbacks)
    finally:
        env.close()
    assert list((tmp_path / "ckpt").glob("*.zip")) and (tmp_path / "best" / "best_model.zip").is_file()
    loaded = InfoNavA2C.load(tmp_path / "best" / "best_model.zip", env=eval_env, device="cpu")
    mean_reward, _ = evaluate_policy(loaded, eval_env, n_eval_episodes=3)
    assert np.isfinite(mean_reward)
    loaded.learn(8)  # a loaded model trains on


@pytest.mark.skipif(not th.cuda.is_available(), reason="needs a CUDA device")
def test_cuda(tmp_path):
    model = make_model(n_steps=4, device="cuda")
    model.learn(16)
    model.save(tmp_path / "m.zip")
    assert InfoNavA2C.load(tmp_path / "m.zip", device="cuda").policy.device.type == "cuda"


def _test_house_scores(model, env_kwargs, deterministic, n_episodes=30):
    """Oracle accuracy per step and success rate of ``model`` on fixed InfoNav/TestHouse-v0 tasks."""
    env = gym.make("InfoNav/TestHouse-v0", **env_kwargs)
    agree = steps = successes = 0
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=1000 + episode)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=deterministic)
            agree += int(action) == env.unwrapped.oracle_action()
            steps += 1
            obs, _, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
        successes += bool(info["is_success"])
    return agree / steps, successes / n_episodes


@pytest.mark.slow
def test_learning_smoke_on_the_test_house():
    """A short run of the paper's objective on the test scene beats the untrained policy by a margin.

    The policy acts by sampling: this early in training the argmax policy still gets caught in loops.
    Measured on the reference machine: oracle accuracy 0.14 -> 0.5-0.57, success rate 0.0 -> 0.23-0.37.
    """
    env_kwargs = dict(resolution=32, targets="known")
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=8, seed=0, env_kwargs=env_kwargs)
    model = InfoNavA2C(
        "MultiInputPolicy",
        env,
        learning_rate=1e-3,
        n_steps=5,
        seed=0,
        device="cpu",
        policy_kwargs=dict(state_dim=64, latent_dim=32, controller_arch=(128, 64)),
    )
    accuracy_before, success_before = _test_house_scores(model, env_kwargs, deterministic=False)
    model.learn(SMOKE_STEPS)
    accuracy_after, success_after = _test_house_scores(model, env_kwargs, deterministic=False)
    assert accuracy_after >= accuracy_before + 0.2
    assert success_after >= success_before + 0.15


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_the_goal_set_term_reads_the_envs_goal_set_bits_and_trains_its_head(policy, tmp_path):
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=4, seed=0, env_kwargs=dict(resolution=16))
    small = SMALL_TDA3C if policy == "TDA3CPolicy" else SMALL_POLICY
    with pytest.raises(ValueError, match=r"goal_set_head=True"):
        InfoNavA2C(policy, env, seed=0, device="cpu", goal_set_coef=1.0, policy_kwargs=small)
    model = InfoNavA2C(
        policy,
        env,
        n_steps=50,
        seed=0,
        device="cpu",
        goal_set_coef=1.0,
        use_rms_prop=False,
        learning_rate=1e-3,
        policy_kwargs={**small, "goal_set_head": True},
    )
    buffer = collect(model)
    # bit 0 is the front view's: a stop there succeeds exactly where the oracle says stop
    stored = buffer.goal_set_in_views
    assert (stored >= 0).all() and np.array_equal(stored & 1, (buffer.oracle_actions == 6).astype(int))
    batch = next(buffer.get(batch_size=None))
    model.policy.set_training_mode(False)
    before = model.loss_terms(batch).goal_set_loss.item()
    assert before > 0
    for _ in range(40):
        model.policy.set_training_mode(True)
        model._optimize({"goal_set_loss": model.loss_terms(batch).goal_set_loss})
    model.policy.set_training_mode(False)
    assert model.loss_terms(batch).goal_set_loss.item() < 0.5 * before
    # a model saved with the head loads with it
    model.save(tmp_path / "model.zip")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.policy.goal_set_head and loaded.goal_set_coef == 1.0
    for (name, a), b in zip(model.policy.state_dict().items(), loaded.policy.state_dict().values()):
        assert th.equal(a, b), name
    # without the head the term is 0
    plain = make_model()
    assert plain.loss_terms(next(collect(plain).get(batch_size=None))).goal_set_loss.item() == 0.0


def test_ema_decay_averages_every_step_acts_with_the_average_and_survives_save_and_export(tmp_path):
    from sb3_infonav.export import export_policy, load_policy

    model = make_model(ema_decay=0.9)
    assert model.ema_policy is not None and not any(p.requires_grad for p in model.ema_policy.parameters())
    # the average is w_avg <- 0.9 w_avg + 0.1 w after every optimizer step: check it against the trained weights
    expected = {n: p.detach().clone() for n, p in model.policy.named_parameters()}
    original_step = model.policy.optimizer.step

    def step_and_track(*args, **kwargs):
        out = original_step(*args, **kwargs)
        for n, p in model.policy.named_parameters():
            if p.requires_grad:
                expected[n] = 0.9 * expected[n] + 0.1 * p.detach()
        return out

    model.policy.optimizer.step = step_and_track
    model.learn(3 * model.n_steps * model.n_envs)
    averaged = dict(model.ema_policy.named_parameters())
    moved = 0
    for n, p in model.policy.named_parameters():
        th.testing.assert_close(averaged[n], expected[n], rtol=1e-5, atol=1e-6)
        moved += not th.equal(averaged[n], p.detach())
    assert moved  # the average lags the trained weights

    obs = model.env.reset()
    with th.no_grad():
        dist = model.ema_policy.get_distribution(model.ema_policy.obs_to_tensor(obs)[0])
    th.testing.assert_close(th.as_tensor(model.predict(obs, deterministic=True)[0]), dist.distribution.probs.argmax(dim=1))

    model.save(tmp_path / "m.zip")
    loaded = InfoNavA2C.load(tmp_path / "m.zip")
    for n, p in loaded.ema_policy.named_parameters():
        th.testing.assert_close(p, averaged[n])
    for n, p in loaded.policy.named_parameters():
        th.testing.assert_close(p, dict(model.policy.named_parameters())[n])
    exported = load_policy(export_policy(model, tmp_path / "export"))
    for n, p in exported.named_parameters():
        th.testing.assert_close(p, averaged[n])


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, "0.99"])
def test_ema_decay_outside_0_1_is_refused(bad):
    with pytest.raises(ValueError, match="ema_decay"):
        make_model(ema_decay=bad)


def test_the_prior_cross_entropy_trains_the_controller_to_read_the_priors_next_state():
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=4, seed=0, env_kwargs=dict(resolution=16))
    with pytest.raises(ValueError, match=r"prior_ce_coef=1.0 .*TDA3CPolicy"):
        InfoNavA2C("TDA3CPolicy", env, seed=0, device="cpu", prior_ce_coef=1.0, policy_kwargs=SMALL_TDA3C)
    with pytest.raises(ValueError, match=r"conditional"):
        make_model(env, prior_ce_coef=1.0, policy_kwargs={**SMALL_POLICY, "prior": "standard_normal"})
    model = make_model(env, n_steps=50, prior_ce_coef=1.0, use_rms_prop=False, learning_rate=1e-3)
    batch = next(collect(model).get(batch_size=None))
    model.policy.set_training_mode(False)
    terms = model.loss_terms(batch)
    assert terms.prior_ce_loss.item() > 0
    # the prior's s_{t+1} is held fixed: the term moves the controller and the action head, not the prior or generator
    module = model.policy.mlp_extractor
    assert_term_moves(model, terms.prior_ce_loss, [module.controller], [module.prior, module.generator, module.posterior])
    # the posterior's pass is the same with and without the term (one controller pass for both)
    plain = make_model(env, n_steps=50)
    plain.policy.load_state_dict(model.policy.state_dict())
    plain.policy.set_training_mode(False)
    th.manual_seed(0)
    a = model.loss_terms(batch)
    th.manual_seed(0)
    b = plain.loss_terms(batch)
    assert th.allclose(a.ce_loss, b.ce_loss) and th.allclose(a.recon_loss, b.recon_loss)
    assert b.prior_ce_loss.item() == 0.0
    assert_term_falls(model, batch, "prior_ce_loss", 40)


def test_a_controller_reading_all_four_views_trains_saves_and_loads(tmp_path):
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=dict(resolution=16))
    with pytest.raises(ValueError, match=r"controller_input must be 'front' or 'views', got 'all'"):
        make_model(env, policy_kwargs={**SMALL_POLICY, "controller_input": "all"})
    model = make_model(env, n_steps=20, prior_ce_coef=1.0, policy_kwargs={**SMALL_POLICY, "controller_input": "views"})
    module = model.policy.mlp_extractor
    s = model.policy.features_extractor.state_dim
    assert module.controller.net[0].in_features == 6 * s  # four views, s_{t+1}, a_{t-1}
    # the side views reach the controller: with s_{t+1} held, view 2's state moves its latent (not the front-only one's)
    features = model.policy.extract_features(model.policy.obs_to_tensor(env.reset())[0])
    front_only = make_model(env)
    for m, reads_side_views in ((model, True), (front_only, False)):
        m.policy.set_training_mode(False)
        mod = m.policy.mlp_extractor
        views, _, prev = split_features(features, mod.layout)
        moved = views.clone()
        moved[:, 2] += 1.0
        with th.no_grad():
            next_state = mod.imagine(features, deterministic=True).next_state
            a = mod.controller(mod.current_state(views), next_state, prev)
            b = mod.controller(mod.current_state(moved), next_state, prev)
        assert th.allclose(a, b) != reads_side_views
    model.learn(40)
    model.save(tmp_path / "model.zip")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.policy.controller_input == "views" and loaded.prior_ce_coef == 1.0


def test_a_prior_reading_all_four_views_trains_saves_and_loads(tmp_path):
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=dict(resolution=16))
    with pytest.raises(ValueError, match=r"prior_input must be 'front' or 'views', got 'side'"):
        make_model(env, policy_kwargs={**SMALL_POLICY, "prior_input": "side"})
    model = make_model(env, n_steps=20, policy_kwargs={**SMALL_POLICY, "prior_input": "views"})
    s = model.policy.features_extractor.state_dim
    assert model.policy.mlp_extractor.prior.trunk[0].in_features == 5 * s  # four views and the embedded a^gt_t
    # the side views reach the prior (not the front-only one's); the controller still reads the front view alone
    features = model.policy.extract_features(model.policy.obs_to_tensor(env.reset())[0])
    a_gt = th.tensor([0, 4])
    for m, reads_side_views in ((model, True), (make_model(env), False)):
        m.policy.set_training_mode(False)
        mod = m.policy.mlp_extractor
        moved = features.clone()
        moved[:, 2 * s : 3 * s] += 1.0  # view 2's state (see split_features)
        with th.no_grad():
            p, q = mod.imagine(features, a_gt).prior, mod.imagine(moved, a_gt).prior
        assert th.allclose(p[0], q[0]) != reads_side_views
    assert model.policy.mlp_extractor.controller.net[0].in_features == 3 * s  # front view, s_{t+1}, a_{t-1}
    model.learn(40)
    model.save(tmp_path / "model.zip")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.policy.prior_input == "views"
    assert th.equal(loaded.policy.mlp_extractor.prior.trunk[0].weight, model.policy.mlp_extractor.prior.trunk[0].weight)


def test_the_forecast_trains_the_prior_and_generator_on_what_a_random_movement_shows():
    kw = dict(resolution=16)
    with pytest.raises(ValueError, match=r"forecast_coef=1.0 .*TDA3CPolicy"):
        InfoNavA2C("TDA3CPolicy", make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=kw), forecast_coef=1.0)
    plain_env = make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=kw)
    with pytest.raises(KeyError, match=r"forecast_labels=True"):
        make_model(plain_env, n_steps=5, forecast_coef=1.0).learn(10)
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=4, seed=0, env_kwargs=dict(kw, forecast_labels=True))
    model = make_model(env, n_steps=50, forecast_coef=1.0, use_rms_prop=False, learning_rate=1e-3)
    batch = next(collect(model).get(batch_size=None))
    assert batch.forecast_actions.min() >= 0 and {4, 5} <= set(batch.forecast_actions.tolist())  # turns too
    assert batch.forecast_next_views.shape == batch.oracle_next_views.shape
    model.policy.set_training_mode(False)
    th.manual_seed(0)
    terms = model.loss_terms(batch)
    assert terms.forecast_loss.item() > 0
    # the prior, its action embedding and the generator learn from it; the posterior and the controller do not
    module = model.policy.mlp_extractor
    moved = [module.prior, module.prior_action_embedding, module.generator]
    assert_term_moves(model, terms.forecast_loss, moved, [module.posterior, module.controller, module.fusion])
    # the paper's terms are the same with and without it (drawn before the forecast's noise)
    plain = make_model(env, n_steps=50)
    plain.policy.load_state_dict(model.policy.state_dict())
    plain.policy.set_training_mode(False)
    th.manual_seed(0)
    b = plain.loss_terms(batch)
    assert th.allclose(terms.ce_loss, b.ce_loss) and th.allclose(terms.recon_loss, b.recon_loss)
    assert th.allclose(terms.kl_loss, b.kl_loss) and b.forecast_loss.item() == 0.0
    assert_term_falls(model, batch, "forecast_loss", 60)
