"""Unit tests of the model's building blocks (sb3_infonav.torch_layers)."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from torch.distributions import Independent, Normal, kl_divergence

from sb3_infonav.torch_layers import ENCODERS, InfoNavExtractor, SpectralConvEncoder, gaussian_kl, split_features


def test_gaussian_kl_equals_torch_distributions():
    g = th.Generator().manual_seed(0)
    mean_q, mean_p = th.randn(5, 8, generator=g), th.randn(5, 8, generator=g)
    log_var_q, log_var_p = th.randn(5, 8, generator=g), th.randn(5, 8, generator=g)
    q = Independent(Normal(mean_q, (0.5 * log_var_q).exp()), 1)
    p = Independent(Normal(mean_p, (0.5 * log_var_p).exp()), 1)
    th.testing.assert_close(gaussian_kl(mean_q, log_var_q, mean_p, log_var_p).sum(-1), kl_divergence(q, p))
    # against N(0, I) (Ours-VallinaGen) and of a distribution with itself
    standard = Independent(Normal(th.zeros(5, 8), th.ones(5, 8)), 1)
    zeros = th.zeros(5, 8)
    th.testing.assert_close(gaussian_kl(mean_q, log_var_q, zeros, zeros).sum(-1), kl_divergence(q, standard))
    th.testing.assert_close(gaussian_kl(mean_q, log_var_q, mean_q, log_var_q), th.zeros(5, 8))


def test_light_encoder_is_spectral_normalised_with_leaky_relu():
    f = SpectralConvEncoder((3, 64, 64), state_dim=512, **ENCODERS["light"])
    convs = [m for m in f.convs if isinstance(m, th.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 32, 64, 128]
    assert all(th.nn.utils.parametrize.is_parametrized(c, "weight") for c in convs)
    assert all(m.negative_slope == 0.1 for m in f.convs if isinstance(m, th.nn.LeakyReLU))
    assert f(th.rand(2, 3, 64, 64)).shape == (2, 512)


def test_f_centres_its_images_and_weights_saved_without_the_centring_load_uncentred(tmp_path):
    th.manual_seed(0)
    f = SpectralConvEncoder((3, 64, 64), state_dim=32, **ENCODERS["light"]).eval()
    uncentred = SpectralConvEncoder((3, 64, 64), state_dim=32, **ENCODERS["light"], pixel_mean=0.0).eval()
    uncentred.load_state_dict(f.state_dict() | {"pixel_mean": th.tensor(0.0)})
    images = th.rand(3, 3, 64, 64)
    assert float(f.pixel_mean) == 0.5
    with th.no_grad():
        th.testing.assert_close(f(images), uncentred(images - 0.5))
        # weights written before f recorded its centring: a strict load, read as uncentred
        old = {k: v for k, v in f.state_dict().items() if k != "pixel_mean"}
        f.load_state_dict(old)
        assert float(f.pixel_mean) == 0.0
        th.testing.assert_close(f(images), uncentred(images))
    # a partial load that holds none of f's weights leaves its centring alone
    centred = SpectralConvEncoder((3, 64, 64), state_dim=32, **ENCODERS["light"])
    centred.load_state_dict({}, strict=False)
    assert float(centred.pixel_mean) == 0.5


def test_paper_encoder_has_the_authors_sizes_at_300():
    f = SpectralConvEncoder((3, 300, 300), state_dim=512, **ENCODERS["paper"])
    convs = [m for m in f.convs if isinstance(m, th.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [32, 64, 128, 256, 512, 1024, 1024]
    # spectral norm on the first six layers only, as the paper's Appendix says
    assert [th.nn.utils.parametrize.is_parametrized(c, "weight") for c in convs] == [True] * 6 + [False]
    linears = [m for m in f.head if isinstance(m, th.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(1024, 1024), (1024, 512)]


def _space(size: int = 16) -> spaces.Dict:
    image = spaces.Box(0, 255, (3, size, size), np.uint8)
    return spaces.Dict({**{f"view_{k}": image for k in range(4)}, "target": image, "prev_action": spaces.Discrete(8)})


@pytest.mark.parametrize("n_views", [4, 1])
def test_extractor_encodes_every_image_in_one_pass(n_views):
    space = _space()
    extractor = InfoNavExtractor(space, state_dim=8, n_views=n_views).eval()  # no power iteration between calls
    calls = []
    extractor.f.register_forward_hook(lambda module, inputs, output: calls.append(inputs[0].shape[0]))
    obs = {k: th.as_tensor(np.stack([space[k].sample() for _ in range(3)])) for k in space.spaces}
    pre = preprocess_obs(obs, space)
    next_view = th.rand(3, 3, 16, 16)
    features, target_state = extractor.encode(pre, next_view)
    assert calls == [3 * (n_views + 2)]  # the views read, the target and the next view, together
    assert features.shape == (3, extractor.features_dim) == (3, (n_views + 1) * 8 + 8)
    views, goal, prev = split_features(features, extractor.layout)
    th.testing.assert_close(views[:, 0], extractor.f(pre["view_0"]))
    th.testing.assert_close(goal, extractor.f(pre["target"]))
    th.testing.assert_close(target_state, extractor.f(next_view))
    th.testing.assert_close(prev, pre["prev_action"])


def test_extractor_rejects_channel_last_images():
    image = spaces.Box(0, 255, (16, 16, 3), np.uint8)
    space = spaces.Dict({**{f"view_{k}": image for k in range(4)}, "target": image, "prev_action": spaces.Discrete(8)})
    with pytest.raises(ValueError, match="channel-first"):
        InfoNavExtractor(space)


def test_distinct_images_groups_exact_copies_only():
    from sb3_infonav.torch_layers import distinct_images

    g = th.Generator().manual_seed(0)
    base = th.rand(4, 3, 8, 8, generator=g)
    batch = base[th.tensor([0, 1, 0, 2, 3, 3, 1])]
    distinct, inverse = distinct_images(batch)
    assert len(distinct) == 4
    th.testing.assert_close(distinct[inverse], batch, rtol=0, atol=0)
    assert distinct_images(base) is None  # nothing repeats: nothing to save
    near = batch.clone()
    near[2, 0, 0, 0] += 1e-6  # differs in one pixel: its own image
    assert len(distinct_images(near)[0]) == 5


def test_encoding_each_distinct_image_once_gives_the_same_losses_and_gradients(monkeypatch):
    """One training pass on a real rollout batch with and without the de-duplication of f's inputs."""
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_infonav.torch_layers as tl
    from sb3_infonav import InfoNavA2C
    from sb3_infonav.diagnostics import collect_labelled_samples

    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=4, seed=0, env_kwargs=dict(resolution=32))
    model = InfoNavA2C("MultiInputPolicy", env, seed=0, device="cpu", policy_kwargs=dict(state_dim=64, latent_dim=32))
    batch = collect_labelled_samples(model, n_rollouts=2)
    images = th.cat(
        [batch.observations[k] for k in ("view_0", "view_1", "view_2", "view_3", "target")] + [batch.oracle_next_views]
    )
    assert len(tl.distinct_images(images.float())[0]) < 0.6 * len(images)  # the saving is real on rollouts

    def pass_once():
        model.policy.set_training_mode(True)
        model.policy.zero_grad()
        th.manual_seed(1)  # the same z samples
        terms = model.loss_terms(batch)
        loss = th.stack(list(model.weighted_terms(terms).values())).sum()
        loss.backward()
        return terms, {k: p.grad.clone() for k, p in model.policy.named_parameters() if p.grad is not None}

    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    terms, grads = pass_once()
    model.policy.load_state_dict(state)  # spectral norm's power iteration moved on: start both passes alike
    monkeypatch.setattr(tl, "distinct_images", lambda images: None)
    plain_terms, plain_grads = pass_once()
    for name in ("ce_loss", "recon_loss", "kl_loss", "value_loss"):
        th.testing.assert_close(getattr(terms, name), getattr(plain_terms, name), rtol=1e-5, atol=1e-6)
    assert grads.keys() == plain_grads.keys()
    for k in grads:
        th.testing.assert_close(grads[k], plain_grads[k], rtol=1e-4, atol=1e-6, msg=k)
