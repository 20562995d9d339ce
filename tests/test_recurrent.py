"""GatedLSTMPolicy (the Gated-LSTM-A3C(BC) row) and InfoNavA2C's recurrent path: the training unroll reproduces the
rollout, gradients flow back through an episode and stop at its start, predict carries the state."""

from functools import partial

import numpy as np
import pytest
import torch as th
from cue_env import SMALL_TDA3C, CueEnv
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import GatedLSTMPolicy, InfoNavA2C

SMALL_LSTM = dict(SMALL_TDA3C, controller_arch=(32,), lstm_hidden_size=16)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_model(n_envs=3, n_steps=8, policy_kwargs=SMALL_LSTM, **kwargs):
    # short episodes: a rollout holds episode starts, and most rollouts start in an episode under way
    env = make_vec_env(partial(CueEnv, cue_once=True, p_end=0.3), n_envs=n_envs, seed=0)
    kwargs = {"ce_coef": 1.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 0.0, **kwargs}
    return InfoNavA2C("GatedLSTMPolicy", env, n_steps=n_steps, seed=0, device="cpu", policy_kwargs=policy_kwargs, **kwargs)


@pytest.mark.parametrize("fusion", ["gate", "match"])
def test_the_training_unroll_gives_the_rollouts_log_probs_and_values(fusion):
    # train() unrolls the rollout from each env's state at its start: with nothing sampled in the pass (no dropout),
    # it must give the acting passes' numbers step by step, across episode starts and rollout boundaries
    model = make_model(policy_kwargs=dict(SMALL_LSTM, fusion=fusion))
    _, callback = model._setup_learn(10_000, None)
    carried = starts_inside = 0
    for _ in range(4):
        assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        batch = model.rollout_buffer.get_in_order()
        carried += int(model._rollout_state[0].abs().sum() > 0)
        starts_inside += int(batch.episode_starts.reshape(3, -1)[:, 1:].sum())
        with th.no_grad():
            out = model.policy.evaluate_sequences(
                batch.observations, batch.actions.long().flatten(), batch.episode_starts, model._rollout_state
            )
        th.testing.assert_close(out.log_prob, batch.old_log_prob, atol=1e-5, rtol=0)
        th.testing.assert_close(out.values.flatten(), batch.old_values, atol=1e-5, rtol=0)
        model.train()
    assert carried >= 2 and starts_inside >= 2  # the cases that could go wrong did occur


def test_the_cross_entropy_reaches_back_through_an_episode_and_stops_at_its_start():
    model = make_model(n_envs=2, n_steps=6)
    module = model.policy.mlp_extractor
    features = th.randn(12, model.policy.features_extractor.features_dim, requires_grad=True)
    starts = th.zeros(12)
    starts[3] = 1.0  # env 0: steps 0-2 end an episode, 3-5 are the next one
    state = (th.randn(2, 16), th.randn(2, 16))
    latents, _ = module.unroll(features, starts, state)
    (grad,) = th.autograd.grad(latents[5].sum(), features)  # env 0, its last step
    reached = grad.abs().sum(dim=1) > 0
    assert reached[3:6].all()  # the steps of its episode
    assert not reached[:3].any() and not reached[6:].any()  # not the episode before, not the other env


def test_predict_carries_the_state_and_resets_it_at_an_episode_start():
    model = make_model()
    obs = model.env.reset()
    actions, state = model.predict(obs, deterministic=True)
    assert [s.shape for s in state] == [(1, 3, 16), (1, 3, 16)]
    _, state_2 = model.predict(obs, state=state, episode_start=np.zeros(3), deterministic=True)
    assert not np.allclose(state_2[0], state[0])  # the state moved on
    _, fresh = model.predict(obs, state=state_2, episode_start=np.ones(3), deterministic=True)
    np.testing.assert_allclose(fresh[0], state[0], atol=1e-6)  # a start forgets the state: as from None
    single = {k: v[0] for k, v in obs.items()}  # one unbatched observation
    action, one_state = model.predict(single, deterministic=True)
    assert np.ndim(action) == 0 and one_state[0].shape == (1, 1, 16)
    with pytest.raises(ValueError, match=r"predict: state has shapes \[\(1, 2, 16\), \(1, 2, 16\)\]; expected"):
        model.predict(obs, state=(np.zeros((1, 2, 16)), np.zeros((1, 2, 16))))


def test_replayed_sequences_act_as_the_rollout_from_their_stored_states(tmp_path):
    # with the parameters unchanged, a replayed sequence must give the logits of the same steps in the rollout's pass
    kwargs = dict(replay_size=48, replay_steps=1, replay_batch_size=16)
    model = make_model(policy_kwargs=dict(SMALL_LSTM, freeze_encoder=True), **kwargs)
    _, callback = model._setup_learn(10_000, None)
    for _ in range(2):  # the second rollout starts in episodes under way
        assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    batch = model.rollout_buffer.get_in_order()
    model.replay.add_sequences(batch.features, batch, batch.episode_starts, model._rollout_state)
    with th.no_grad():
        full = model.policy.evaluate_sequences(
            None, batch.actions.long().flatten(), batch.episode_starts, model._rollout_state, batch.features
        )
        replayed = model.replay.sample_sequences(6)
        out = model.policy.evaluate_sequences(
            None, replayed.samples.oracle_actions, replayed.episode_starts, replayed.initial_state, replayed.samples.features
        )
    for k in range(6):
        rows = slice(8 * k, 8 * (k + 1))
        env = [e for e in range(3) if th.equal(batch.features[8 * e : 8 * (e + 1)], replayed.samples.features[rows])]
        assert len(env) == 1
        th.testing.assert_close(out.logits[rows], full.logits[8 * env[0] : 8 * (env[0] + 1)])
        th.testing.assert_close(replayed.samples.oracle_actions[rows], batch.oracle_actions[8 * env[0] : 8 * (env[0] + 1)])
    # and the sequences survive an interruption (--resume restores the replay)
    model.save_replay_buffer(tmp_path / "replay.pt")
    other = make_model(policy_kwargs=dict(SMALL_LSTM, freeze_encoder=True), **kwargs)
    other.load_replay_buffer(tmp_path / "replay.pt")
    for key in ("features", "episode_starts", "initial_states", "oracle_actions"):
        th.testing.assert_close(getattr(other.replay, key), getattr(model.replay, key))
    assert (other.replay.pos, len(other.replay)) == (model.replay.pos, len(model.replay)) == (24, 24)


def test_a_recurrent_policy_refuses_what_it_cannot_take_and_the_feed_forward_passes():
    with pytest.raises(ValueError, match=r"replay_size must be a positive multiple of n_steps \(8\)"):
        make_model(policy_kwargs=dict(SMALL_LSTM, freeze_encoder=True), replay_size=100, replay_steps=4)
    model = make_model()
    obs = model.policy.obs_to_tensor(model.env.reset())[0]
    with pytest.raises(TypeError, match="recurrent"):
        model.policy.predict_values(obs)
    with pytest.raises(TypeError, match="recurrent"):
        model.policy.evaluate_features(th.zeros(1), th.zeros(1), th.zeros(1))
    with pytest.raises(ValueError, match="takes no 'goal_set_head'"):
        GatedLSTMPolicy(model.observation_space, model.action_space, lambda _: 1e-3, goal_set_head=True)
    with pytest.raises(ValueError, match=r"fusion must be 'gate' or one of \('concat', 'match'\), got 'product'"):
        GatedLSTMPolicy(model.observation_space, model.action_space, lambda _: 1e-3, fusion="product")


@pytest.mark.parametrize("fusion", ["gate", "match"])
def test_a_loaded_model_starts_new_episodes_and_trains_on(tmp_path, fusion):
    model = make_model(policy_kwargs=dict(SMALL_LSTM, fusion=fusion))
    model.learn(48)
    assert model._lstm_state is not None
    model.save(tmp_path / "gated.zip")
    loaded = InfoNavA2C.load(tmp_path / "gated.zip", env=model.env, device="cpu")
    assert loaded._lstm_state is None and loaded.policy.lstm_hidden_size == 16  # the episodes under way are not saved
    assert loaded.policy.fusion == fusion and (loaded.policy.mlp_extractor.fusion is None) == (fusion == "gate")
    loaded.learn(48, reset_num_timesteps=False)
    assert loaded.num_timesteps == 96 and loaded._lstm_state[0].shape == (3, 16)


@pytest.mark.slow
def test_the_lstm_remembers_a_cue_seen_only_at_an_episodes_start():
    # cue_once: after an episode's first step nothing in the observation tells the label (a feed-forward policy is
    # at chance, 1/7, there); the LSTM must carry the first view's cue through the episode, across rollouts too
    model = make_model(n_envs=4, use_rms_prop=False, learning_rate=1e-3, vf_coef=0.0)
    accuracy = []
    train = model.train

    def train_and_record():
        batch = model.rollout_buffer.get_in_order()
        later = batch.episode_starts == 0
        with th.no_grad():
            out = model.policy.evaluate_sequences(
                batch.observations, batch.actions.long().flatten(), batch.episode_starts, model._rollout_state
            )
        accuracy.append((out.logits.argmax(1) == batch.oracle_actions)[later].float().mean().item())
        train()

    model.train = train_and_record
    model.learn(2000 * 32)  # about 1 min alone
    assert np.mean(accuracy[:100]) < 0.3
    assert np.mean(accuracy[-100:]) > 0.75  # 0.87 at seed 0
