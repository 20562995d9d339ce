"""Pretraining f on the visible objects, the frozen encoder with its state cache, and the train CLI's pretrain stage."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.pretrain import (
    PretrainedEncoder,
    augment_images,
    load_encoder,
    place_triples,
    pretrain_encoder,
    save_encoder,
    scene_images,
    visible_class_geometry,
    visible_class_labels,
)
from sb3_infonav.scenes import make_test_scene

SMALL = dict(state_dim=32, latent_dim=16, controller_arch=(64, 32))


@pytest.fixture(scope="module")
def pretrained(tmp_path_factory):
    train = scene_images("InfoNav/TestHouse-v0", "train", {"resolution": 32})
    result = pretrain_encoder(train, train, state_dim=32, epochs=3, progress=False)
    return save_encoder(result, tmp_path_factory.mktemp("enc") / "encoder.pt")


def test_visible_class_labels_are_the_classes_of_the_visible_objects():
    scene = make_test_scene(resolution=16)
    classes = sorted({o.name for o in scene.objects})
    labels = visible_class_labels(scene, classes)
    assert labels.shape == (scene.num_states, len(classes))
    names = {o.id: o.name for o in scene.objects}
    for s in range(0, scene.num_states, 5):
        expected = {names[int(i)] for i in scene.visible_objects(s)}
        assert {classes[j] for j in np.flatnonzero(labels[s])} == expected
    assert labels.any()


def test_geometry_labels_are_the_nearest_visible_instance_in_front():
    scene = make_test_scene(resolution=16)
    classes = sorted({o.name for o in scene.objects})
    geometry = visible_class_geometry(scene, classes)
    labels = visible_class_labels(scene, classes)
    assert geometry.shape == (scene.num_states, len(classes), 3)
    # defined exactly where the class is visible
    np.testing.assert_array_equal(~np.isnan(geometry[..., 0]), labels > 0)
    seen = labels > 0
    dist, sin, cos = geometry[..., 0][seen], geometry[..., 1][seen], geometry[..., 2][seen]
    np.testing.assert_allclose(sin**2 + cos**2, 1.0, rtol=1e-5)
    assert (dist > 0).all()
    # a visible object is ahead, not behind: its bearing is within the field of view (plus its extent)
    assert np.median(cos) > 0.5 and (cos > 0).mean() > 0.9
    # the distance is that of a visible instance, never nearer than the class's nearest instance
    pos = np.asarray(scene.positions)[np.asarray(scene.location)]
    for s in np.flatnonzero(seen.any(axis=1))[:20]:
        for c in np.flatnonzero(seen[s]):
            nearest = min(np.linalg.norm(np.asarray(o.position) - pos[s]) for o in scene.objects if o.name == classes[c])
            assert geometry[s, c, 0] * 1.5 >= nearest - 1e-5


def test_place_triples_pair_a_target_view_with_a_near_and_a_far_view_of_its_object():
    scene = make_test_scene(resolution=16)
    triples = place_triples([scene], seed=0)
    assert len(triples) > 0
    pos = np.asarray(scene.positions)[np.asarray(scene.location)]
    for anchor, near, far in triples:
        assert anchor != near
        assert np.linalg.norm(pos[near] - pos[anchor]) <= scene.success_distance + 1e-6
        assert np.linalg.norm(pos[far] - pos[anchor]) > scene.success_distance
        shared = set(scene.visible_objects(anchor)) & set(scene.visible_objects(near)) & set(scene.visible_objects(far))
        assert shared, (anchor, near, far)


def test_pretraining_with_geometry_and_place_terms_learns(tmp_path):
    train = scene_images("InfoNav/TestHouse-v0", "train", {"resolution": 32})
    result = pretrain_encoder(train, state_dim=32, epochs=3, geometry_coef=1.0, place_coef=1.0, progress=False)
    history = result.history
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    assert result.config["geometry_coef"] == 1.0 and result.config["place_coef"] == 1.0


def test_augmentation_shifts_and_jitters_within_range_and_is_the_identity_at_zero():
    x = th.rand(8, 3, 16, 16, generator=th.Generator().manual_seed(1))
    g = th.Generator().manual_seed(0)
    th.testing.assert_close(augment_images(x, g, shift=0, jitter=0.0), x)
    y = augment_images(x, g, shift=2, jitter=0.0)
    assert y.shape == x.shape
    # a pure shift: every image is x moved by (dy, dx) in [-2, 2]^2 with the edge repeated
    padded = th.nn.functional.pad(x, (2, 2, 2, 2), mode="replicate")
    for n in range(len(x)):
        crops = [padded[n, :, dy : dy + 16, dx : dx + 16] for dy in range(5) for dx in range(5)]
        assert any(th.allclose(y[n], c, atol=1e-6) for c in crops), n
    assert not th.equal(y, x)
    z = augment_images(x, th.Generator().manual_seed(0), shift=0, jitter=0.5)
    assert z.min() >= 0.0 and z.max() <= 1.0 and not th.allclose(z, x)
    # the same generator state gives the same batch: pretraining stays seeded
    th.testing.assert_close(augment_images(x, th.Generator().manual_seed(3)), augment_images(x, th.Generator().manual_seed(3)))


def test_pretraining_on_augmented_images_learns_and_records_it():
    train = scene_images("InfoNav/TestHouse-v0", "train", {"resolution": 32})
    result = pretrain_encoder(train, train, state_dim=32, epochs=3, augment=True, progress=False)
    assert result.history[-1]["train_loss"] < result.history[0]["train_loss"]
    assert result.config["augment"] is True


def test_pretraining_learns_and_round_trips_without_pickles(pretrained):
    meta = json.loads(pretrained.with_name("encoder.pt.json").read_text())
    history = meta["history"]
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    loaded = load_encoder(pretrained)  # torch.load(weights_only=True)
    assert loaded.config["state_dim"] == 32 and loaded.config["image_shape"] == [3, 32, 32]
    with pytest.raises(FileNotFoundError, match="sb3-infonav pretrain"):
        load_encoder(pretrained.with_name("missing.pt"))


def frozen_pretrained_model(env, pretrained, **kwargs) -> InfoNavA2C:
    """The small policy with f frozen at the pretrained weights."""
    policy_kwargs = dict(SMALL, freeze_encoder=True)
    return InfoNavA2C(
        "MultiInputPolicy", env, encoder_weights=pretrained, policy_kwargs=policy_kwargs, seed=0, device="cpu", **kwargs
    )


def test_frozen_pretrained_f_is_loaded_never_trained_and_encodes_each_image_once(pretrained, tmp_path, monkeypatch):
    import shutil

    for name in ("encoder.pt", "encoder.pt.json"):
        shutil.copy(pretrained.with_name(name), tmp_path / name)
    pretrained = tmp_path / "encoder.pt"
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=4, seed=0, env_kwargs=dict(resolution=32))
    model = frozen_pretrained_model(env, pretrained)
    extractor = model.policy.features_extractor
    weights = load_encoder(pretrained).state_dict
    for k, v in extractor.f.state_dict().items():
        th.testing.assert_close(v, weights[k], rtol=0, atol=0)
    encoded = []
    forward = extractor.f.forward
    monkeypatch.setattr(extractor.f, "forward", lambda x: encoded.append(len(x)) or forward(x))
    model.learn(400)
    for k, v in extractor.f.state_dict().items():  # no gradient step and no power iteration moved f
        th.testing.assert_close(v, weights[k], rtol=0, atol=0)
    assert not extractor.f.training
    # 400 steps of 5 images and an oracle next view each: f saw each distinct image once
    assert sum(encoded) == len(extractor._state_cache) < 400 * 6 / 2
    # the cached states are f's: the same as encoding afresh
    obs = model.policy.obs_to_tensor(env.reset())[0]
    cached = model.policy.extract_features(obs)
    extractor.clear_cache()
    th.testing.assert_close(model.policy.extract_features(obs), cached)
    # a saved model restores f from its own parameters, not from the weights file
    model.save(pretrained.parent / "model.zip")
    pretrained.unlink()
    again = InfoNavA2C.load(pretrained.parent / "model.zip", env=env)
    assert again.policy.features_extractor.frozen
    th.testing.assert_close(again.policy.extract_features(obs), cached)


def test_pretrained_f_brings_its_centring_into_the_policy_and_older_files_load_uncentred(tmp_path):
    train = scene_images("InfoNav/TestHouse-v0", "train", {"resolution": 32})
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=1, env_kwargs=dict(resolution=32))
    plain = pretrain_encoder(train, state_dim=32, epochs=1, progress=False)  # the measured recipe: uncentred
    centred = pretrain_encoder(train, state_dim=32, epochs=1, progress=False, pixel_mean=0.5)
    assert plain.config["pixel_mean"] == 0.0 and float(plain.state_dict["pixel_mean"]) == 0.0
    # a file written before f recorded its centring
    older = PretrainedEncoder(
        {k: v for k, v in plain.state_dict.items() if k != "pixel_mean"},
        {k: v for k, v in plain.config.items() if k != "pixel_mean"},
        plain.history,
    )
    older_path = save_encoder(older, tmp_path / "older.pt")
    for source, expected in ((plain, 0.0), (centred, 0.5), (older_path, 0.0)):
        model = InfoNavA2C("MultiInputPolicy", env, encoder_weights=source, policy_kwargs=SMALL, device="cpu")
        assert float(model.policy.features_extractor.f.pixel_mean) == expected, source
    # and f trained by RL from its init centres its images
    fresh = InfoNavA2C("MultiInputPolicy", env, policy_kwargs=SMALL, device="cpu")
    assert float(fresh.policy.features_extractor.f.pixel_mean) == 0.5


def test_encoder_weights_of_another_shape_are_a_clear_error(tmp_path):
    train = scene_images("InfoNav/TestHouse-v0", "train", {"resolution": 32})
    path = save_encoder(pretrain_encoder(train, state_dim=16, epochs=1, progress=False), tmp_path / "e.pt")
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=1, env_kwargs=dict(resolution=32))
    with pytest.raises(ValueError, match="does not fit this policy's f"):
        InfoNavA2C("MultiInputPolicy", env, encoder_weights=path, policy_kwargs=SMALL, device="cpu")


def test_pretrain_command_writes_weights_a_model_can_load(tmp_path, capsys):
    from sb3_infonav.cli import main

    out = tmp_path / "f.pt"
    assert (
        main(
            [
                "pretrain",
                "--env",
                "InfoNav/TestHouse-v0",
                "--resolution",
                "32",
                "--state-dim",
                "32",
                "--epochs",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert "Wrote" in capsys.readouterr().out
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=1, env_kwargs=dict(resolution=32))
    InfoNavA2C("MultiInputPolicy", env, encoder_weights=out, policy_kwargs=dict(SMALL, freeze_encoder=True), device="cpu")


def test_pretrain_command_takes_the_training_houses_of_a_config(tmp_path, capsys):
    # the default config trains on train_houses: 40; f pretrained apart must be able to see the same houses
    from sb3_infonav.cli import main

    args = ["pretrain", "--resolution", "16", "--state-dim", "16", "--epochs", "1", "--no-progress"]
    assert main([*args, "--train-houses", "1", "--out", str(tmp_path / "f.pt")]) == 0
    assert "(4 training houses," in capsys.readouterr().out  # the first house of each of the 4 categories
    with pytest.raises(SystemExit, match="sb3-infonav pretrain: error: train_houses must be a positive int"):
        main([*args, "--train-houses", "0", "--out", str(tmp_path / "g.pt")])
    assert not (tmp_path / "g.pt").exists()


def test_frozen_f_reads_uint8_images_and_gives_the_states_of_sb3_preprocessing():
    from stable_baselines3.common.policies import BaseModel

    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=3, seed=0, env_kwargs=dict(resolution=32))
    model = InfoNavA2C("MultiInputPolicy", env, policy_kwargs=dict(SMALL, freeze_encoder=True), seed=0, device="cpu")
    policy = model.policy
    obs, _ = policy.obs_to_tensor(env.reset())
    assert obs["view_0"].dtype == th.uint8
    pre = policy.preprocess(obs)
    assert pre["view_0"].dtype == th.uint8 and pre["prev_action"].dtype == th.float32  # one-hot as SB3 gives it
    with th.no_grad():
        fast = policy.extract_features(obs)
        policy.features_extractor.clear_cache()
        # SB3's own path: every image converted to floats in [0, 1] first
        reference = BaseModel.extract_features(policy, obs, policy.features_extractor)
    assert th.equal(fast, reference)


def test_the_parameter_average_starts_from_the_pretrained_f_and_shares_its_cache(pretrained):
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=2, seed=0, env_kwargs=dict(resolution=32))
    model = frozen_pretrained_model(env, pretrained, ema_decay=0.99)
    weights = load_encoder(pretrained).state_dict
    for k, v in model.ema_policy.features_extractor.f.state_dict().items():
        th.testing.assert_close(v, weights[k], rtol=0, atol=0)
    model.learn(40)
    assert model.ema_policy.features_extractor._state_cache is model.policy.features_extractor._state_cache
    obs = env.reset()
    model.policy.predict(obs)
    cached = len(model.policy.features_extractor._state_cache)
    model.predict(obs)  # the average acts from the states the trained policy cached: nothing new to encode
    assert len(model.policy.features_extractor._state_cache) == cached


def test_train_reuses_an_encoder_pretrained_with_the_same_settings_and_nothing_else(tmp_path, capsys):
    # an ablation grid pretrains the same f for every config of a seed: --encoder reuses it, and the run is the one
    # that pretraining would have given
    import yaml

    from sb3_infonav.cli import main

    section = {
        "n_envs": 2,
        "env_kwargs": {"train_houses": 1, "resolution": 16},
        "n_steps": 10,
        "learning_rate": 1e-3,
        "use_rms_prop": False,
        "policy_kwargs": "dict(state_dim=16, latent_dim=8, controller_arch=(32, 16), freeze_encoder=True)",
        "pretrain_encoder": {"epochs": 1},
    }

    def config(name, **changes):
        path = tmp_path / f"{name}.yml"
        path.write_text(yaml.safe_dump({"InfoNav/SynthHouse-v0": {**section, **changes}}))
        return str(path)

    base = ["train", "--timesteps", "40", "--eval-freq", "0", "--no-progress", "--seed", "3"]
    assert main([*base, "--config", config("a"), "--out", str(tmp_path / "a")]) == 0
    encoder = tmp_path / "a" / "encoder.pt"
    assert json.loads(encoder.with_name("encoder.pt.json").read_text())["config"]["train_scenes"]
    capsys.readouterr()
    assert main([*base, "--config", config("a"), "--out", str(tmp_path / "b"), "--encoder", str(encoder)]) == 0
    assert f"Pretrained f: reused {encoder}" in capsys.readouterr().out  # and not trained again
    assert (tmp_path / "b" / "encoder.pt").read_bytes() == encoder.read_bytes()
    assert yaml.safe_load((tmp_path / "b" / "config.yml").read_text())["encoder_file"] == str(encoder)
    a, b = (InfoNavA2C.load(tmp_path / r / "final_model.zip").policy.state_dict() for r in ("a", "b"))
    for k in a:
        assert th.equal(a[k], b[k]), k
    # what the file was not pretrained with is refused, naming the difference, before a run directory exists
    refused = {
        "epochs 1 (the config's: 2)": (config("epochs", pretrain_encoder={"epochs": 2}), "3"),
        "seed 3 (the config's: 4)": (config("a"), "4"),
        "training houses (4 recorded, 8 in the config's train split)": (
            config("houses", env_kwargs={"train_houses": 2, "resolution": 16}),
            "3",
        ),
        "has no pretrain_encoder stage": (config("none", pretrain_encoder=None), "3"),
    }
    for message, (path, seed) in refused.items():
        out = tmp_path / f"refused_{seed}_{Path(path).stem}"
        args = [*base[:-1], seed, "--config", path, "--out", str(out), "--encoder", str(encoder)]
        with pytest.raises(SystemExit, match=re.escape(message)):
            main(args)
        assert not out.exists()
