"""Replay of labelled transitions (InfoNavA2C replay_size / replay_steps): what it keeps, what it trains, and
what it refuses."""

import pytest
import torch as th
from cue_env import SMALL_POLICY, SMALL_TDA3C, CueEnv
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import InfoNavA2C
from sb3_infonav.buffers import LabelledReplay

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_model(policy="MultiInputPolicy", freeze=True, **kwargs):
    env = make_vec_env(CueEnv, n_envs=2, seed=0)
    small = SMALL_TDA3C if policy == "TDA3CPolicy" else SMALL_POLICY
    policy_kwargs = {**small, "freeze_encoder": freeze}
    return InfoNavA2C(policy, env, n_steps=8, seed=0, device="cpu", use_rms_prop=False, policy_kwargs=policy_kwargs, **kwargs)


def test_replay_needs_a_frozen_f():
    with pytest.raises(ValueError, match="freeze_encoder=True"):
        make_model(freeze=False, replay_size=64, replay_steps=1)
    with pytest.raises(ValueError, match="needs replay_size > 0"):
        make_model(replay_steps=2)


def test_the_replay_is_a_ring_of_the_latest_transitions():
    replay = LabelledReplay(5, feature_dim=2, state_dim=None)

    class Labels:
        def __init__(self, ids):
            self.oracle_actions = th.tensor(ids)
            self.oracle_shortest_actions = th.tensor(ids) * 0 + 1
            self.goal_in_views = th.tensor(ids) * 0 - 1
            self.goal_set_in_views = th.tensor(ids) * 0 - 1

    replay.add(th.tensor([[0.0, 0], [1, 1], [2, 2]]), None, Labels([0, 1, 2]))
    assert len(replay) == 3
    replay.add(th.tensor([[3.0, 3], [4, 4], [5, 5]]), None, Labels([3, 4, 5]))
    assert len(replay) == 5 and replay.pos == 1
    # the oldest (id 0) was overwritten by id 5; each row keeps its own labels
    assert sorted(replay.oracle_actions.tolist()) == [1, 2, 3, 4, 5]
    assert th.equal(replay.features[:, 0].long(), replay.oracle_actions)
    sample = replay.sample(50)
    assert th.equal(sample.features[:, 0].long(), sample.oracle_actions) and sample.target_states is None
    with pytest.raises(ValueError, match="does not fit"):
        replay.add(th.zeros(6, 2), None, Labels([0] * 6))


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_replayed_transitions_are_the_rollouts_states_and_labels(policy):
    model = make_model(policy, replay_size=1000, replay_steps=3, replay_batch_size=16)
    model.learn(3 * 16)  # 3 rollouts of 2 envs x 8 steps
    replay = model.replay
    assert len(replay) == 48 and not replay.full
    # the last rollout's states are the extractor's features of its observations, bit for bit, with their labels
    # (the rollout buffer hands its transitions out in a new random order each time: compare them as sets)
    batch = next(model.rollout_buffer.get(batch_size=None))
    with th.no_grad():
        features, target_states = model.policy.encode_labelled(batch.observations, batch.oracle_next_views)

    def rows(*columns):
        return sorted(tuple(th.cat([c.reshape(len(c), -1).float() for c in columns], dim=1)[i].tolist()) for i in range(16))

    kept = [replay.features[32:48], replay.oracle_actions[32:48], replay.oracle_shortest_actions[32:48]]
    given = [features, batch.oracle_actions, batch.oracle_shortest_actions]
    if policy == "MultiInputPolicy":
        kept.append(replay.target_states[32:48])
        given.append(target_states)
    assert rows(*kept) == rows(*given)
    # each rollout (all three hold >= replay_batch_size transitions) takes 1 + replay_steps optimizer steps; the value
    # head takes only the on-policy one (returns are not valid off-policy)
    opt = model.policy.optimizer
    steps = {name: int(opt.state[p]["step"]) for name, p in model.policy.named_parameters() if p in opt.state}
    assert {n: s for n, s in steps.items() if n.startswith("value_net")} == {"value_net.weight": 3, "value_net.bias": 3}
    assert {s for n, s in steps.items() if n.startswith("action_net")} == {12}


def test_a_replaying_model_saves_and_resumes(tmp_path):
    model = make_model(replay_size=200, replay_steps=2, replay_batch_size=16)
    model.learn(32)
    model.save(tmp_path / "m.zip")
    loaded = InfoNavA2C.load(tmp_path / "m.zip", env=make_vec_env(CueEnv, n_envs=2, seed=1))
    assert loaded.replay_steps == 2 and len(loaded.replay) == 0  # the replay is not saved: it refills
    loaded.learn(32, reset_num_timesteps=False)
    assert len(loaded.replay) == 32


def test_replay_fits_the_oracle_faster_per_env_step():
    # the cue env's oracle action is visible in the front view: with 4 replayed steps per rollout the same env
    # budget fits it better than the on-policy update alone (both with the same seed and frozen random f)
    def accuracy(**kwargs):
        model = make_model(learning_rate=1e-3, **kwargs)
        model.learn(60 * 16)
        return float(model.logger.name_to_value.get("train/oracle_accuracy", 0.0)), model

    plain, _ = accuracy()
    replayed, model = accuracy(replay_size=2000, replay_steps=4, replay_batch_size=64)
    print(f"oracle accuracy after 60 rollouts: plain {plain:.2f}, replay {replayed:.2f}")
    assert replayed > plain


def test_bfloat16_autocast_gives_the_float32_terms_to_bfloat16_precision_and_learns():
    with pytest.raises(ValueError, match="autocast must be None"):
        make_model(autocast="float16")
    model = make_model(replay_size=1000, replay_steps=2, replay_batch_size=16, autocast="bfloat16", visibility_coef=1.0)
    model.learn(3 * 16)
    batch = next(model.rollout_buffer.get(batch_size=None))
    model.policy.set_training_mode(False)
    terms = {}
    for mode in ("bfloat16", None):
        model.autocast = mode
        th.manual_seed(0)  # the same samples of z
        terms[mode] = model.loss_terms(batch)
    for name in ("ce_loss", "recon_loss", "kl_loss", "visibility_loss", "value_loss"):
        low, full = getattr(terms["bfloat16"], name), getattr(terms[None], name)
        assert low.dtype == th.float32 and th.isfinite(low), name  # the terms themselves are computed in float32
        assert th.allclose(low, full, rtol=0.05, atol=1e-3), (name, low.item(), full.item())
    # the parameters stay float32 and the replayed steps under autocast still fit the cue
    model.autocast = "bfloat16"
    assert all(p.dtype == th.float32 for p in model.policy.parameters())
    before = model.replay_step()["ce_loss"].item()
    for _ in range(30):
        after = model.replay_step()["ce_loss"].item()
    assert after < before


def test_bfloat16_autocast_acts_in_the_rollouts_and_keeps_values_and_cached_states_in_float32():
    model = make_model(replay_size=1000, replay_steps=1, replay_batch_size=16, autocast="bfloat16")
    policy, seen = model.policy, []
    extract_features = policy.extract_features

    def spy(*args, **kwargs):
        seen.append(th.is_autocast_enabled("cpu"))
        return extract_features(*args, **kwargs)

    class Callback(BaseCallback):
        def _on_step(self):
            in_callbacks.append(th.is_autocast_enabled("cpu"))
            return True

    in_callbacks = []
    policy.extract_features = spy
    model.learn(3 * 16, callback=Callback())
    assert seen and all(seen)  # every pass of the rollouts and the updates ran under autocast
    assert len(in_callbacks) == 3 * 8 and not any(in_callbacks)  # validation and checkpoints see the float32 model
    assert model.rollout_buffer.values.dtype == model.rollout_buffer.log_probs.dtype == "float32"
    # f's states are cached as float32 and equal to a float32 pass, whatever context first encoded them
    extractor = policy.features_extractor
    states = list(extractor._state_cache.values())
    assert states and all(s.dtype == th.float32 for s in states)
    obs = policy.obs_to_tensor(model.env.reset())[0]
    with th.no_grad():
        cached = extract_features(obs)
        extractor.clear_cache()
        fresh = extract_features(obs)
    assert th.equal(cached, fresh)
    # acting outside training stays float32
    seen.clear()
    model.predict(model.env.reset(), deterministic=True)
    assert not any(seen)


def test_a_saved_replay_comes_back_whole_into_a_loaded_model_and_a_mismatch_is_named(tmp_path):
    model = make_model(replay_size=40, replay_steps=1, replay_batch_size=8)
    model.learn(4 * 16)  # 64 transitions into a ring of 40: full, the write position inside it
    assert model.replay.full and model.replay.pos == 24
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "replay.pt")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", env=make_vec_env(CueEnv, n_envs=2, seed=0), device="cpu")
    assert len(loaded.replay) == 0  # not in the .zip
    loaded.load_replay_buffer(tmp_path / "replay.pt")
    assert (loaded.replay.pos, loaded.replay.full) == (24, True)
    for key in (
        "features",
        "target_states",
        "oracle_actions",
        "oracle_shortest_actions",
        "goal_in_views",
        "goal_set_in_views",
    ):
        assert th.equal(getattr(loaded.replay, key), getattr(model.replay, key)), key
    # a replay saved before the goal-set labels existed loads, with those labels unknown (-1)
    old = th.load(tmp_path / "replay.pt", weights_only=True)
    del old["goal_set_in_views"]
    loaded.replay.load_state_dict(old)
    assert (loaded.replay.goal_set_in_views == -1).all() and th.equal(loaded.replay.features, model.replay.features)

    with pytest.raises(ValueError, match=r"replay\.pt holds a replay of .*\(40, .*this model's replay is \(64, "):
        make_model(replay_size=64, replay_steps=1).load_replay_buffer(tmp_path / "replay.pt")
    with pytest.raises(ValueError, match="keeps no labelled replay"):
        make_model().load_replay_buffer(tmp_path / "replay.pt")
    with pytest.raises(ValueError, match="nothing to save"):
        make_model().save_replay_buffer(tmp_path / "none.pt")


@pytest.mark.parametrize("policy", ["MultiInputPolicy", "TDA3CPolicy"])
def test_a_frozen_f_trains_on_the_rollouts_features_as_on_its_observations_with_a_sixth_of_the_lookups(policy):
    # with a frozen f the rollout buffer keeps the acting pass's features, and the training pass and the replay read
    # them: the same parameters after three updates, bit for bit, with f looking up only x^gt_{t+1} after acting
    def trained(keep: bool):
        model = make_model(policy, replay_size=1000, replay_steps=2, replay_batch_size=16, recon_coef=0.01)
        extractor = model.policy.features_extractor
        assert model.rollout_buffer.features_dim == extractor.features_dim
        if not keep:
            model.rollout_buffer.keep_features(None)
        looked_up = []
        encode_frozen = extractor._encode_frozen
        extractor._encode_frozen = lambda images: looked_up.append(len(images)) or encode_frozen(images)
        model.learn(3 * 16)  # 3 rollouts of 2 envs x 8 steps
        return model, sum(looked_up)

    kept, kept_lookups = trained(keep=True)
    batch = next(kept.rollout_buffer.get(batch_size=None))
    assert batch.features is not None
    th.testing.assert_close(batch.features, kept.policy.extract_features(batch.observations), rtol=0, atol=0)
    again, again_lookups = trained(keep=False)
    assert next(again.rollout_buffer.get(batch_size=None)).features is None
    for (name, p), q in zip(kept.policy.named_parameters(), again.policy.parameters()):
        th.testing.assert_close(p, q, rtol=0, atol=0, msg=name)
    # acting looks up the 4 views and the target of each of the 48 states (and the last states' values); the training
    # pass and the replay's intake then look up x^gt_{t+1} alone, where they looked up all 6 images again
    acting = kept_lookups - 2 * 48
    assert again_lookups - acting == 2 * 48 * 6
    with pytest.raises(ValueError, match="features_dim must be a positive size"):
        kept.rollout_buffer.keep_features(0)


def test_the_replay_keeps_the_forecast_labels_and_saves_them(tmp_path):
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=dict(resolution=16, forecast_labels=True))
    kwargs = dict(n_steps=8, seed=0, device="cpu", use_rms_prop=False, forecast_coef=1.0)
    kwargs.update(replay_size=100, replay_steps=2, replay_batch_size=8, policy_kwargs={**SMALL_POLICY, "freeze_encoder": True})
    model = InfoNavA2C("MultiInputPolicy", env, **kwargs)
    model.learn(3 * 16)
    replay = model.replay
    assert len(replay) == 48 and replay.forecast_states.shape == (100, model.policy.features_extractor.state_dim)
    batch = next(model.rollout_buffer.get(batch_size=None))
    with th.no_grad():
        states = model.policy.features_extractor.encode_images(model.policy._preprocess_image(batch.forecast_next_views))
    # the last rollout's a^f_t and f(x^f_{t+1}), bit for bit (compared as sets: the buffer hands them out shuffled)
    kept = sorted((a, *s) for a, s in zip(replay.forecast_actions[32:48].tolist(), replay.forecast_states[32:48].tolist()))
    assert kept == sorted((a, *s) for a, s in zip(batch.forecast_actions.tolist(), states.tolist()))
    assert (replay.forecast_actions[:48] >= 0).all() and (replay.forecast_actions[48:] == -1).all()
    sample = replay.sample(8)
    assert sample.forecast_actions.shape == (8,) and sample.forecast_states.shape[0] == 8
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "replay.pt")
    loaded = InfoNavA2C.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.forecast_coef == 1.0
    loaded.load_replay_buffer(tmp_path / "replay.pt")
    assert th.equal(loaded.replay.forecast_states, replay.forecast_states)
    assert th.equal(loaded.replay.forecast_actions, replay.forecast_actions)
    loaded.learn(16, reset_num_timesteps=False)
    assert len(loaded.replay) == 64
