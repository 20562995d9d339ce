"""The networks of the regularized navigation model (paper Sec. III-C and Appendix "Network Architecture", Fig. 6).

- f, :class:`SpectralConvEncoder`: image -> state, spectral norm on its strided convolutions, LeakyReLU(0.1).
- :class:`InfoNavExtractor`: applies f to the views and the target (and, while training, the oracle next view)
  in one batched pass, and one-hot encodes the previous action.
- :class:`ImaginationModule`: the view/target fusion, the posterior q(z | x_t, g), the prior p(z | f(x_t), a^gt_t),
  the generator p(s_{t+1} | z) and the controller [f(x_t), s_{t+1}, a_{t-1}] -> latent, from which the policy's
  action and value heads read (the value from the controller's last hidden layer, as in the paper).
- :class:`TargetDrivenModule`: the same fusion and controller without imagination (the TD-A3C baselines).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F
from torch.nn.utils.parametrizations import spectral_norm

VIEW_KEYS = ("view_0", "view_1", "view_2", "view_3")
LOG_VAR_BOUNDS = (-20.0, 4.0)  # keeps exp(log-variance) finite; far outside anything a trained model uses

# f's layer sizes. "paper": the authors' network.py for 300x300 images (six 5x5 stride-2 SpectralNorm convs
# 3 -> 32 -> ... -> 1024, a 3x3 conv, Linear 1024 -> 1024 -> 512). "light": four stride-2 spectral-norm convs
# 16-32-64-128 for 64x64 images; 3x3 kernels, as 5x5 ones cost this encoder 1.6x the training time on a CPU,
# and a layer-normalized state (see SpectralConvEncoder).
ENCODERS: dict[str, dict[str, Any]] = {
    "light": dict(
        channels=(16, 32, 64, 128), kernel_size=3, stride=2, padding=1, final_conv=0, hidden=(), normalize_state=True
    ),
    "paper": dict(channels=(32, 64, 128, 256, 512, 1024), kernel_size=5, stride=2, padding=1, final_conv=3, hidden=(1024,)),
}


def mlp(
    in_dim: int, widths: Sequence[int], activation_fn: type[nn.Module] = nn.ReLU, last_activation: bool = True
) -> nn.Sequential:
    """Linear layers of the given widths, each followed by the activation (the authors' MLPs end in ReLU too).

    :param last_activation: False leaves the last layer linear, for an output that must reach negative targets
    """
    layers: list[nn.Module] = []
    for i, width in enumerate(widths):
        layers.append(nn.Linear(in_dim, width))
        if last_activation or i < len(widths) - 1:
            layers.append(activation_fn())
        in_dim = width
    return nn.Sequential(*layers)


def gaussian_kl(mean_q: th.Tensor, log_var_q: th.Tensor, mean_p: th.Tensor, log_var_p: th.Tensor) -> th.Tensor:
    """KL(q || p) of two diagonal Gaussians given by mean and log-variance, per dimension (same shape as the means).

    Closed form: 0.5 * (log var_p - log var_q + (var_q + (mean_q - mean_p)^2) / var_p - 1); the KL of the
    Gaussians is its sum over the last dimension.
    """
    return 0.5 * (log_var_p - log_var_q + (log_var_q.exp() + (mean_q - mean_p).pow(2)) / log_var_p.exp() - 1.0)


class SpectralConvEncoder(nn.Module):
    """The state encoder f: strided spectral-norm convolutions with LeakyReLU(0.1), then linear layers with ReLU.

    :param image_shape: channel-first image shape (C, H, W)
    :param state_dim: size of the state f(x) (512 in the paper)
    :param channels: output channels of the spectral-norm convolutions
    :param kernel_size: their kernel size
    :param stride: their stride
    :param padding: their padding
    :param final_conv: kernel of a last plain convolution (the authors' 3x3 conv), 0 for none
    :param hidden: widths of linear layers between the flattened convolution output and the state
    :param normalize_state: layer-normalize f(x), without learned parameters. Spectral norm keeps the
        light encoder's states nearly constant across images at initialisation (spread ~0.005 around ~0.02),
        which stalls learning on a CPU budget (on the test scene, rollout success after 24k steps: 0.12 with
        normalized states, 0.01 without; one seed each)
    :param pixel_mean: subtracted from the images (in [0, 1]) before the convolutions. Uncentred (SynthHouse's
        pixels average 0.64), f's states at init are mostly an offset common to all images (per unit, a mean 4x
        its spread over images). At the class defaults with lr 1e-3 the first RMSprop steps switch 60-86% of the
        fusion's units off for every input either way, but uncentred they stay off for 100-250 updates, in which
        the model gives one action, and centred they are back by update 100 (``benchmarks/dead_units.py``). The
        300 labelled samples of the learning checks are fitted in 110-155 updates at lr 1e-3 centred (seeds 0-5;
        260-520 uncentred) and in 50-80 at lr 1e-4 (80-130). A buffer, saved with the weights; weights saved
        without it were trained on uncentred images and load with 0
    """

    def __init__(
        self,
        image_shape: Sequence[int],
        state_dim: int = 512,
        channels: Sequence[int] = (16, 32, 64, 128),
        kernel_size: int = 3,
        stride: int = 2,
        padding: int = 1,
        final_conv: int = 0,
        hidden: Sequence[int] = (),
        normalize_state: bool = False,
        pixel_mean: float = 0.5,
    ) -> None:
        super().__init__()
        self.normalize_state = normalize_state
        self.register_buffer("pixel_mean", th.tensor(float(pixel_mean)))
        self.register_load_state_dict_pre_hook(_uncentred_if_unrecorded)
        c_in = int(image_shape[0])
        convs: list[nn.Module] = []
        for c_out in channels:
            convs += [spectral_norm(nn.Conv2d(c_in, c_out, kernel_size, stride, padding)), nn.LeakyReLU(0.1)]
            c_in = c_out
        if final_conv:
            # the authors leave their last convolution without spectral norm ("the first six layers")
            convs.append(nn.Conv2d(c_in, c_in, final_conv))
        convs.append(nn.Flatten())
        self.convs = nn.Sequential(*convs)
        with th.no_grad():
            n_flat = self.convs(th.zeros(1, *image_shape)).shape[1]
        self.head = mlp(n_flat, [*hidden, state_dim])
        self.state_dim = state_dim

    def forward(self, images: th.Tensor) -> th.Tensor:
        state = self.head(self.convs(images - self.pixel_mean))
        return F.layer_norm(state, (self.state_dim,)) if self.normalize_state else state


def _uncentred_if_unrecorded(module: nn.Module, state_dict: dict, prefix: str, *_: Any) -> None:
    """f's weights saved before ``pixel_mean`` was recorded with them were trained on uncentred images (a state dict
    without any of f's weights, as a partial load gives, leaves f's own centring alone)."""
    if prefix + "pixel_mean" not in state_dict and any(k.startswith(prefix) for k in state_dict):
        state_dict[prefix + "pixel_mean"] = th.tensor(0.0)


def make_encoder(
    encoder: str | Mapping[str, Any], image_shape: Sequence[int], state_dim: int, pixel_mean: float | None = None
) -> SpectralConvEncoder:
    """f from a preset name (``"light"``, ``"paper"``) or a dict of :class:`SpectralConvEncoder` kwargs.

    :param pixel_mean: f's input centring, over the preset's or the dict's (None: theirs, by default 0.5)
    """
    if isinstance(encoder, str):
        if encoder not in ENCODERS:
            raise ValueError(
                f"encoder must be one of {sorted(ENCODERS)} or a dict of SpectralConvEncoder kwargs, got {encoder!r}"
            )
        name, encoder = repr(encoder), ENCODERS[encoder]
    else:
        name = "given"
    _check_image_side(image_shape, name, **encoder)
    if pixel_mean is not None:
        encoder = {**encoder, "pixel_mean": pixel_mean}
    return SpectralConvEncoder(image_shape, state_dim, **encoder)


def _check_image_side(image_shape: Sequence[int], name: str, **kwargs: Any) -> None:
    """Raise ValueError when f's convolutions would shrink an image of this size to nothing (torch says so only
    from inside the first forward pass, in terms of padded kernel sizes)."""
    channels = kwargs.get("channels", (16, 32, 64, 128))
    k, stride, pad = kwargs.get("kernel_size", 3), kwargs.get("stride", 2), kwargs.get("padding", 1)
    final = kwargs.get("final_conv", 0)

    def out_side(side: int) -> int:
        for _ in channels:
            side = (side + 2 * pad - k) // stride + 1
            if side < 1:
                return 0
        return side - final + 1 if final else side

    h, w = int(image_shape[1]), int(image_shape[2])
    if min(out_side(h), out_side(w)) < 1:
        need = next(n for n in range(1, 4096) if out_side(n) >= 1)
        convs = f"{len(channels)} stride-{stride} {k}x{k} convolutions" + (f" and a {final}x{final} one" if final else "")
        raise ValueError(
            f"images of {h}x{w} are too small for the {name} encoder f ({convs}): it needs at least {need}x{need}; "
            f"pass a larger resolution= to the env, or encoder='light'"
        )


_HASH_WEIGHTS: dict[tuple[int, th.device], th.Tensor] = {}


def distinct_images(images: th.Tensor) -> tuple[th.Tensor, th.Tensor] | None:
    """The distinct images of a batch and, for each image, the index of its copy among them; None if all differ.

    Images are grouped by a random projection and every group is then checked for exact equality, so a
    hash collision can only cost the saving, never change a result.
    """
    n = images.shape[0]
    flat = images.reshape(n, -1)
    key = (flat.shape[1], flat.device)
    w = _HASH_WEIGHTS.get(key)
    if w is None:
        w = th.randn(flat.shape[1], generator=th.Generator().manual_seed(0))
        w = _HASH_WEIGHTS[key] = w.to(flat.device)
    # a row-wise sum, not a matrix-vector product: a BLAS gemv may sum identical rows in different orders and
    # round their codes apart, which would lose every saving; the sum reduces each row the same way
    codes = (flat.detach().float() * w).sum(dim=1)
    unique_codes, inverse = th.unique(codes, return_inverse=True)
    if len(unique_codes) == n:
        return None
    # the first image of each group stands for it
    first = th.full((len(unique_codes),), n, dtype=th.long, device=images.device).scatter_reduce(
        0, inverse, th.arange(n, device=images.device), reduce="amin"
    )
    if not th.equal(flat, flat[first[inverse]]):
        return None
    return images[first], inverse


def encode_distinct(f: nn.Module, images: th.Tensor) -> th.Tensor:
    """``f(images)``, computing f once per distinct image of the batch.

    Exact: the same outputs, and through the indexing the same gradients (each copy's gradient is summed
    into its distinct image). Within a rollout the target repeats for a whole episode, a rotation shows the
    same four images in another order, and x^gt_{t+1} is often the next step's front view.
    """
    found = distinct_images(images)
    if found is None:
        return f(images)
    distinct, inverse = found
    return f(distinct)[inverse]


class InfoNavExtractor(BaseFeaturesExtractor):
    """f over the views and the target in one batched pass, and the previous action one-hot.

    The features are ``[f(view_0), ..., f(view_{n_views-1}), f(target), one_hot(prev_action)]`` concatenated;
    :func:`split_features` cuts them back apart. :meth:`encode` also encodes extra images (the oracle next view
    x^gt_{t+1} during training) in the same pass.

    :param observation_space: the env's Dict space (channel-first images, as SB3's VecTransposeImage gives them)
    :param encoder: ``"light"`` (default, 64x64 on a CPU), ``"paper"`` (the authors' sizes for 300x300),
        or a dict of :class:`SpectralConvEncoder` kwargs
    :param state_dim: size of f(x); ``self.state_dim`` adds the thumbnail's 3 * thumbnail**2 values
    :param n_views: how many views the model reads: 4, or 1 for the front view only (Ours-FroView)
    :param freeze: keep f fixed (no gradient, always in eval mode) and cache its state of every distinct image
        for the life of the extractor, so that f encodes each image once (see :mod:`sb3_infonav.pretrain`)
    :param pixel_scale: what the policy divides uint8 images by before f reads them (255 with SB3's
        ``normalize_images``, 1 without)
    :param thumbnail: append to each state f(x) the image average-pooled to ``thumbnail`` x ``thumbnail`` pixels
        (0: f(x) alone). f is trained to name objects, which makes it blind to exactly where they are; the
        thumbnail keeps the appearance that tells the target view's place from another view of the same object
    :param pixel_mean: f's input centring (:class:`SpectralConvEncoder`; None: the encoder's, 0.5). Weights loaded
        into f bring their own
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        encoder: str | Mapping[str, Any] = "light",
        state_dim: int = 512,
        n_views: int = 4,
        freeze: bool = False,
        pixel_scale: float = 255.0,
        thumbnail: int = 0,
        pixel_mean: float | None = None,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise TypeError(f"InfoNavExtractor needs a Dict observation space, got {observation_space}")
        if not 1 <= n_views <= len(VIEW_KEYS):
            raise ValueError(f"n_views must be in 1..{len(VIEW_KEYS)}, got {n_views}")
        self.view_keys = VIEW_KEYS[:n_views]
        missing = [k for k in (*self.view_keys, "target", "prev_action") if k not in observation_space.spaces]
        if missing:
            raise KeyError(
                f"the observation space lacks {missing}; GraphNavEnv observations have {[*VIEW_KEYS, 'target', 'prev_action']}"
            )
        view_space = observation_space["view_0"]
        if not (is_image_space(view_space, check_channels=False) and is_image_space_channels_first(view_space)):  # type: ignore[arg-type]
            raise ValueError(
                "view_0 must be a channel-first uint8 image space (SB3 transposes channel-last ones with VecTransposeImage), "
                f"got {view_space}"
            )
        target_space, prev_space = observation_space["target"], observation_space["prev_action"]
        if not isinstance(prev_space, spaces.Discrete):
            raise TypeError(f"prev_action must be Discrete, got {prev_space}")
        self.target_is_image = target_space.shape == view_space.shape
        n_prev = int(prev_space.n)
        if thumbnail < 0:
            raise ValueError(f"thumbnail must be >= 0 (pixels per side; 0 for none), got {thumbnail}")
        self.thumbnail = int(thumbnail)
        # the state of an image: f(x), then its thumbnail
        full_dim = state_dim + view_space.shape[0] * self.thumbnail**2
        super().__init__(observation_space, (n_views + 1) * full_dim + n_prev)
        self.state_dim, self.n_views, self.n_prev = full_dim, n_views, n_prev
        self.f = make_encoder(encoder, view_space.shape, state_dim, pixel_mean)  # type: ignore[arg-type]
        self.frozen = freeze
        self._state_cache: dict[bytes, th.Tensor] = {}
        # a frozen f keys its cache by the bytes of uint8 images; SB3 divides them by 255 (normalize_images)
        self.uint8_images = view_space.dtype == np.uint8
        self.pixel_scale = float(pixel_scale)
        # the policy then skips SB3's float conversion of these keys (InfoNavPolicy.preprocess)
        self.reads_uint8 = freeze and self.uint8_images
        self.image_keys = frozenset([*self.view_keys, *(["target"] if self.target_is_image else [])])
        if freeze:
            self.f.requires_grad_(False)
            self.f.eval()
        # target_mode="label" (TD-Semantic comparison): a one-hot goal class instead of an image
        self.goal_embedding = None if self.target_is_image else mlp(int(target_space.shape[0]), [full_dim])  # type: ignore[index]

    def encode(self, obs: dict[str, th.Tensor], extra_images: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor | None]:
        """Features of preprocessed observations and, from the same pass of f, the states of ``extra_images``.

        :param obs: preprocessed observations (images as floats in [0, 1], prev_action one-hot)
        :param extra_images: preprocessed images encoded alongside, or None
        :return: the features and f(extra_images) (None without extra images)
        """
        images = [obs[k] for k in self.view_keys]
        if self.target_is_image:
            images.append(obs["target"])
        if extra_images is not None:
            images.append(extra_images)
        states = list(self.encode_images(th.cat(images)).split(images[0].shape[0]))
        extra = states.pop() if extra_images is not None else None
        if self.goal_embedding is not None:
            states.append(self.goal_embedding(obs["target"]))
        prev = obs["prev_action"].reshape(-1, self.n_prev)
        return th.cat([*states, prev], dim=1), extra

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:  # type: ignore[override]
        return self.encode(observations)[0]

    def encode_images(self, images: th.Tensor) -> th.Tensor:
        """The state of each preprocessed image (:meth:`state_of`): from the cache of a frozen f, else each distinct
        image encoded once."""
        return self._encode_frozen(images) if self.frozen else encode_distinct(self.state_of, images)

    @property
    def features_fixed(self) -> bool:
        """Whether the features of an observation depend on no trained parameter (a frozen f and an image target):
        then a rollout's acting-time features are exactly those of its training pass, and the rollout buffer keeps
        them rather than have f look its images up again."""
        return self.frozen and self.goal_embedding is None

    def state_of(self, images: th.Tensor) -> th.Tensor:
        """The state of each preprocessed image: f(x), with its thumbnail appended when ``thumbnail`` > 0."""
        state = self.f(images)
        if not self.thumbnail:
            return state
        return th.cat([state, nn.functional.adaptive_avg_pool2d(images, self.thumbnail).flatten(1)], dim=1)

    def train(self, mode: bool = True) -> InfoNavExtractor:
        super().train(mode)
        if self.frozen:
            self.f.eval()  # spectral norm's power iteration would move a frozen f (and stale its cache)
        return self

    def clear_cache(self) -> None:
        """Forget the cached states of a frozen f (after its weights were changed by hand)."""
        self._state_cache.clear()

    def load_state_dict(self, *args: Any, **kwargs: Any) -> Any:
        self.clear_cache()
        return super().load_state_dict(*args, **kwargs)

    def _encode_frozen(self, images: th.Tensor) -> th.Tensor:
        """The states of images (:meth:`state_of`) from the cache, encoding only images never seen before (keys:
        SHA-256 digests: where the CPU has SHA instructions, about twice as fast as BLAKE2b).

        The images are uint8 observations, as they are or divided by ``pixel_scale`` (SB3's preprocessing: then
        multiplying back and rounding recovers their bytes exactly), so equal keys mean equal images.
        """
        import hashlib

        flat = images.reshape(len(images), -1)
        if images.dtype == th.uint8:
            rows = flat.cpu().numpy()
        elif self.uint8_images:
            rows = (flat * self.pixel_scale).round_().to(th.uint8).cpu().numpy()
        else:  # any other dtype: hash the values themselves
            rows = flat.detach().cpu().numpy()
        keys = [hashlib.sha256(row).digest() for row in rows]  # each row a C-contiguous buffer: hashed in place
        cache = self._state_cache
        missing: dict[bytes, int] = {}
        for i, k in enumerate(keys):
            if k not in cache and k not in missing:
                missing[k] = i
        if missing:
            new_images = images[list(missing.values())]
            if new_images.dtype == th.uint8:  # as SB3 would have preprocessed them
                new_images = new_images.float() / self.pixel_scale
            # a cached state outlives the pass that asked for it: compute it in float32 under any caller's autocast
            with th.no_grad(), th.autocast(new_images.device.type, enabled=False):
                new = self.state_of(new_images)
            for k, state in zip(missing, new):
                cache[k] = state
        return th.stack([cache[k] for k in keys])

    @property
    def layout(self) -> tuple[int, int, int]:
        """(n_views, state_dim, n_prev): how :func:`split_features` cuts the features."""
        return self.n_views, self.state_dim, self.n_prev


def split_features(features: th.Tensor, layout: tuple[int, int, int]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Cut :class:`InfoNavExtractor` features into view states (N, n_views, state_dim), goal state, previous action."""
    n, s, n_prev = layout
    views, goal, prev = features.split([n * s, s, n_prev], dim=1)
    return views.reshape(-1, n, s), goal, prev


#: how ViewTargetFusion joins a view state with the goal state
FUSIONS = ("concat", "match")


class StateDropout(nn.Module):
    """Dropout of state dimensions, one mask per sample shared by its views and its goal (training mode only).

    Independent masks would corrupt the comparison of a view with the goal (``|v - g|`` of a dimension dropped in
    one of them only); a shared mask hides a dimension from the whole sample, so that the model cannot lean on a
    few dimensions of the training houses' states.

    :param p: probability of hiding a dimension (0: identity)
    """

    def __init__(self, p: float = 0.0) -> None:
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"state_dropout must be in [0, 1), got {p!r}")
        self.p = float(p)

    def forward(self, views: th.Tensor, goal: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        if not self.training or self.p == 0.0:
            return views, goal
        keep = th.empty(views.shape[0], 1, views.shape[2], dtype=views.dtype, device=views.device)
        keep.bernoulli_(1.0 - self.p).div_(1.0 - self.p)
        return views * keep, goal * keep[:, 0]

    def extra_repr(self) -> str:
        return f"p={self.p}"


class StateAdapter(nn.Module):
    """A trained residual MLP over each cached state of a frozen f: ``s + W_2 ReLU(W_1 s)``, zero at the start.

    With f frozen, nothing the loss terms learn reaches the representation of an image. The paper's argument for
    its regularization is that the reconstruction and the KL shape that representation (f is trained by every
    term); the adapter gives the terms a trained layer over f's states to shape while f's states stay cached. Its
    last layer starts at zero, so that the adapted states start as f's own.

    :param state_dim: size of a state
    """

    def __init__(self, state_dim: int) -> None:
        super().__init__()
        self.hidden = nn.Linear(state_dim, state_dim)
        self.out = nn.Linear(state_dim, state_dim)
        self.reset_residual()

    def reset_residual(self) -> None:
        """Zero the last layer, so that the adapter starts as the identity (after any init of the whole model)."""
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, states: th.Tensor) -> th.Tensor:
        return states + self.out(F.relu(self.hidden(states)))


def adapt_states(adapter: StateAdapter | None, views: th.Tensor, goal: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The view states (N, n_views, state_dim) and the goal state (N, state_dim) through the adapter, in one pass."""
    if adapter is None:
        return views, goal
    n, k, s = views.shape
    adapted = adapter(th.cat([views.reshape(n * k, s), goal]))
    return adapted[: n * k].reshape(n, k, s), adapted[n * k :]


class ViewTargetFusion(nn.Module):
    """Fig. 6(b): each view state concatenated with the goal state, a shared MLP, the results concatenated.

    It also gives, per view, the logit that the goal object is visible in that view (:meth:`goal_logits`), an
    auxiliary output trained from the dataset's visibility labels when ``visibility_coef`` > 0, and with
    ``goal_set_head`` the logit that a stop facing that view would succeed (:meth:`goal_set_logits`, trained when
    ``goal_set_coef`` > 0).

    :param state_dim: size of a state
    :param activation_fn: activation of the MLP
    :param fusion: ``"concat"`` ([view, goal], the paper) or ``"match"`` ([view, goal, view * goal, |view - goal|],
        a Siamese comparison: whether a view is the target's is then a function of their difference, which
        carries over to unseen houses better than one learned from the pair)
    :param goal_set_head: also a head for :meth:`goal_set_logits`
    """

    def __init__(
        self, state_dim: int, activation_fn: type[nn.Module] = nn.ReLU, fusion: str = "concat", goal_set_head: bool = False
    ) -> None:
        super().__init__()
        if fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
        self.state_dim, self.match = state_dim, fusion == "match"
        self.net = mlp((4 if self.match else 2) * state_dim, [state_dim, state_dim], activation_fn)
        self.goal_visible = nn.Linear(state_dim, 1)
        self.goal_set = nn.Linear(state_dim, 1) if goal_set_head else None

    def forward(self, views: th.Tensor, goal: th.Tensor) -> th.Tensor:
        goal = goal.unsqueeze(1).expand_as(views)
        pairs = th.cat([views, goal, views * goal, (views - goal).abs()] if self.match else [views, goal], dim=2)
        return self.net(pairs).flatten(1)

    def goal_logits(self, fused: th.Tensor) -> th.Tensor:
        """(N, n_views) logits that the goal is visible in each view, from the fused states."""
        return self.goal_visible(fused.reshape(fused.shape[0], -1, self.state_dim)).squeeze(-1)

    def goal_set_logits(self, fused: th.Tensor) -> th.Tensor | None:
        """(N, n_views) logits that a stop facing each view would succeed (None without ``goal_set_head``)."""
        if self.goal_set is None:
            return None
        return self.goal_set(fused.reshape(fused.shape[0], -1, self.state_dim)).squeeze(-1)


class DiagonalGaussian(nn.Module):
    """An MLP to the mean and log-variance of a diagonal Gaussian.

    :param in_dim: input size
    :param hidden: hidden widths
    :param latent_dim: size of the Gaussian
    :param activation_fn: activation of the hidden layers
    """

    def __init__(self, in_dim: int, hidden: Sequence[int], latent_dim: int, activation_fn: type[nn.Module] = nn.ReLU) -> None:
        super().__init__()
        self.trunk = mlp(in_dim, hidden, activation_fn)
        self.mean = nn.Linear(hidden[-1] if hidden else in_dim, latent_dim)
        self.log_var = nn.Linear(hidden[-1] if hidden else in_dim, latent_dim)

    def forward(self, x: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        h = self.trunk(x)
        return self.mean(h), self.log_var(h).clamp(*LOG_VAR_BOUNDS)


class Controller(nn.Module):
    """[f(x_t), s_{t+1}, embedding of a_{t-1}] -> the latent read by the action and value heads.

    :param state_dim: size of a state
    :param n_prev: size of the one-hot previous action
    :param arch: hidden widths (the paper: 1024, 512, 256)
    :param activation_fn: activation
    :param n_current: states of x_t it reads (1: the front view; 4: all four views)
    """

    def __init__(
        self, state_dim: int, n_prev: int, arch: Sequence[int], activation_fn: type[nn.Module] = nn.ReLU, n_current: int = 1
    ) -> None:
        super().__init__()
        self.prev_action_embedding = mlp(n_prev, [state_dim], activation_fn)
        self.net = mlp((n_current + 2) * state_dim, arch, activation_fn)
        self.latent_dim = int(arch[-1])

    def forward(self, current: th.Tensor, next_state: th.Tensor, prev_action: th.Tensor) -> th.Tensor:
        """:param current: f(x_t), (N, n_current * state_dim)"""
        return self.net(th.cat([current, next_state, self.prev_action_embedding(prev_action)], dim=1))


@dataclass
class Imagination:
    """What the imagination module computes for a batch.

    :param latent: controller output, read by the action and value heads
    :param next_state: the generated next state s_{t+1} the controller acted on
    :param posterior: (mean, log-variance) of q(z | x_t, g); None without a latent (Ours-NoGen)
    :param prior: (mean, log-variance) of the prior, when oracle actions were given (zeros for N(0, I))
    :param prior_next_state: s_{t+1} generated from a sample of the conditional prior, when oracle actions were given
    :param goal_logits: (N, n_views) logits that the goal is visible in each view, when oracle actions were given
    :param goal_set_logits: (N, n_views) logits that a stop facing each view would succeed, when oracle actions
        were given and the fusion has the head
    :param prior_latent: the controller's output on the prior's s_{t+1} (held fixed), when asked for
    """

    latent: th.Tensor
    next_state: th.Tensor
    posterior: tuple[th.Tensor, th.Tensor] | None = None
    prior: tuple[th.Tensor, th.Tensor] | None = None
    prior_next_state: th.Tensor | None = None
    goal_logits: th.Tensor | None = None
    goal_set_logits: th.Tensor | None = None
    prior_latent: th.Tensor | None = None


class ImaginationModule(nn.Module):
    """The part of the model between f and the action/value heads (paper Sec. III-C, Fig. 6), used as SB3's mlp_extractor.

    :param extractor: the features extractor whose features this module reads (for their layout)
    :param n_actions: number of actions (one-hot size of a^gt_t for the prior)
    :param latent_dim: size of z (512 in the paper)
    :param controller_arch: hidden widths of the controller
    :param generator: ``"stochastic"`` (z ~ q, s_{t+1} ~ p(s_{t+1} | z)) or ``"deterministic"``
        (Ours-NoGen: s_{t+1} predicted from the fused view/target states, no latent, no KL)
    :param prior: ``"conditional"`` (p(z | f(x_t), a^gt_t)) or ``"standard_normal"`` (Ours-VallinaGen: p(z) = N(0, I))
    :param activation_fn: activation of the MLPs
    :param linear_generator: end the generator in a linear layer, so that s_{t+1} can reach f's states wherever
        they lie (a layer-normalized f has negative entries, which a ReLU output never reaches)
    :param embed_prior_action: embed the one-hot a^gt_t to a state-sized vector before the prior reads it, as the
        authors' code does (a raw 7-d one-hot among 519 inputs); False concatenates the one-hot itself
    :param fusion: how each view state is joined with the goal state (see :class:`ViewTargetFusion`)
    :param state_dropout: hide this share of the state dimensions of each training sample (see :class:`StateDropout`)
    :param goal_set_head: the fusion also gives the per-view goal-set logits (see :class:`ViewTargetFusion`)
    :param controller_input: what of x_t the controller reads beside s_{t+1}: ``"front"`` (the front view's state, the
        paper's f(x_t)) or ``"views"`` (all four views' states: then the view a turn leads to is among its inputs, and
        which action leads from x_t to an imagined s_{t+1} is well posed for turns too). The target reaches the action
        only through s_{t+1} either way
    :param prior_input: what of x_t the conditional prior reads beside a^gt_t: ``"front"`` (the front view's state,
        Fig. 6(c)) or ``"views"`` (all four views' states: the view a turn leads to is then among its inputs, so
        p(z | x_t, a^gt_t) can be a forward model for turns, not only for the steps it must guess)
    :param state_adapter: a trained :class:`StateAdapter` over f's states, views and goal (for a frozen f)
    """

    def __init__(
        self,
        extractor: InfoNavExtractor,
        n_actions: int,
        latent_dim: int = 512,
        controller_arch: Sequence[int] = (1024, 512, 256),
        generator: str = "stochastic",
        prior: str = "conditional",
        activation_fn: type[nn.Module] = nn.ReLU,
        linear_generator: bool = True,
        embed_prior_action: bool = True,
        fusion: str = "concat",
        state_dropout: float = 0.0,
        goal_set_head: bool = False,
        controller_input: str = "front",
        prior_input: str = "front",
        state_adapter: bool = False,
    ) -> None:
        super().__init__()
        if controller_input not in ("front", "views"):
            raise ValueError(f"controller_input must be 'front' or 'views', got {controller_input!r}")
        if prior_input not in ("front", "views"):
            raise ValueError(f"prior_input must be 'front' or 'views', got {prior_input!r}")
        if generator not in ("stochastic", "deterministic"):
            raise ValueError(f"generator must be 'stochastic' or 'deterministic' (Ours-NoGen), got {generator!r}")
        if prior not in ("conditional", "standard_normal"):
            raise ValueError(f"prior must be 'conditional' or 'standard_normal' (Ours-VallinaGen), got {prior!r}")
        if generator == "deterministic" and prior != "conditional":
            raise ValueError("prior='standard_normal' needs a latent; generator='deterministic' (Ours-NoGen) has none")
        s, fused_dim = extractor.state_dim, extractor.n_views * extractor.state_dim
        self.layout = extractor.layout
        self.n_actions, self.stochastic, self.conditional_prior = n_actions, generator == "stochastic", prior == "conditional"
        self.adapter = StateAdapter(s) if state_adapter else None
        self.state_dropout = StateDropout(state_dropout)
        self.fusion = ViewTargetFusion(s, activation_fn, fusion, goal_set_head)
        self.posterior: DiagonalGaussian | None = None
        self.prior: DiagonalGaussian | None = None
        if self.stochastic:
            # q(z | x_t, g): the fused states 4s -> 2s -> s -> (mean, log-variance) (authors: 2048 -> 1024 -> 512 -> 512)
            self.posterior = DiagonalGaussian(fused_dim, [2 * s, s], latent_dim, activation_fn)
            if self.conditional_prior:
                # p(z | f(x_t), a^gt_t): the front-view state (Fig. 6(c)) or all four, and the oracle action
                self.prior_action_embedding = mlp(n_actions, [s], activation_fn) if embed_prior_action else nn.Identity()
                a_dim = s if embed_prior_action else n_actions
                x_dim = extractor.n_views * s if prior_input == "views" else s
                self.prior = DiagonalGaussian(x_dim + a_dim, [s, s], latent_dim, activation_fn)
            # p(s_{t+1} | z), shared by posterior and prior samples
            self.generator = mlp(latent_dim, [s, s], activation_fn, last_activation=not linear_generator)
        else:
            self.generator = mlp(fused_dim, [2 * s, s, s], activation_fn, last_activation=not linear_generator)
        self.controller_input, self.prior_input = controller_input, prior_input
        n_current = extractor.n_views if controller_input == "views" else 1
        self.controller = Controller(s, extractor.n_prev, controller_arch, activation_fn, n_current)
        self.latent_dim_pi = self.latent_dim_vf = self.controller.latent_dim

    def imagine(
        self,
        features: th.Tensor,
        oracle_actions: th.Tensor | None = None,
        deterministic: bool = False,
        act_on_prior: bool = False,
    ) -> Imagination:
        """Posterior, generated next state and controller latent; with oracle actions also the prior and its generation.

        :param features: output of :class:`InfoNavExtractor`
        :param oracle_actions: a^gt_t (long, -1 where unknown) during training, None when acting
        :param deterministic: take z as the posterior mean instead of a sample (test time)
        :param act_on_prior: with oracle actions, also run the controller on the prior's s_{t+1} (see
            ``InfoNavA2C(prior_ce_coef=)``)
        """
        views, goal, prev = split_features(features, self.layout)
        views, goal = self.state_dropout(*adapt_states(self.adapter, views, goal))
        current = self.current_state(views)
        fused = self.fusion(views, goal)
        goal_logits = goal_set_logits = None
        if oracle_actions is not None:
            goal_logits, goal_set_logits = self.fusion.goal_logits(fused), self.fusion.goal_set_logits(fused)
        if self.posterior is None:
            next_state = self.generator(fused)
            latent = self.controller(current, next_state, prev)
            return Imagination(latent, next_state, goal_logits=goal_logits, goal_set_logits=goal_set_logits)
        mean, log_var = self.posterior(fused)
        z = mean if deterministic else mean + (0.5 * log_var).exp() * th.randn_like(mean)
        prior = prior_next_state = None
        if oracle_actions is None:
            next_state = self.generator(z)
        elif self.prior is None:
            prior = (th.zeros_like(mean), th.zeros_like(log_var))
            next_state = self.generator(z)
        else:
            prior = self.prior_of(views, oracle_actions.clamp(min=0))
            z_prior = prior[0] + (0.5 * prior[1]).exp() * th.randn_like(prior[0])
            # one generator pass for the posterior and the prior sample
            next_state, prior_next_state = self.generator(th.cat([z, z_prior])).split(z.shape[0])
        prior_latent = None
        if act_on_prior and prior_next_state is not None:
            # one controller pass for both; the prior's s_{t+1} held fixed, so that only the controller learns from it
            # to read a generated next state as the view its action leads to
            latent, prior_latent = self.controller(
                current.repeat(2, 1), th.cat([next_state, prior_next_state.detach()]), prev.repeat(2, 1)
            ).split(z.shape[0])
        else:
            latent = self.controller(current, next_state, prev)
        return Imagination(
            latent, next_state, (mean, log_var), prior, prior_next_state, goal_logits, goal_set_logits, prior_latent
        )

    def prior_of(self, views: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """(mean, log-variance) of p(z | x_t, a) from the view states (N, n_views, state_dim) and the actions a."""
        assert self.prior is not None
        one_hot = nn.functional.one_hot(actions, self.n_actions).to(views.dtype)
        x = views.flatten(1) if self.prior_input == "views" else views[:, 0]
        return self.prior(th.cat([x, self.prior_action_embedding(one_hot)], dim=1))

    def forecast(self, features: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """s_{t+1} generated from a sample of p(z | x_t, a) for the given actions (``InfoNavA2C(forecast_coef=)``):
        the prior as a forward model of any action, not only of a^gt_t."""
        if self.prior is None:
            raise ValueError("forecast() needs the conditional prior p(z | x_t, a); this module has none")
        views, goal, _ = split_features(features, self.layout)
        views, _ = self.state_dropout(*adapt_states(self.adapter, views, goal))
        mean, log_var = self.prior_of(views, actions)
        return self.generator(mean + (0.5 * log_var).exp() * th.randn_like(mean))

    def target_state(self, states: th.Tensor) -> th.Tensor:
        """The reconstruction target of f's states of real next views: through the adapter when there is one, held
        fixed there (the adapter learns from the target's inputs, not by moving the target toward the generated
        state, which would also reward collapsing it)."""
        if self.adapter is None:
            return states
        with th.no_grad():
            return self.adapter(states)

    def current_state(self, views: th.Tensor) -> th.Tensor:
        """What the controller reads of x_t, from the view states (N, n_views, state_dim)."""
        return views.flatten(1) if self.controller_input == "views" else views[:, 0]

    def forward(self, features: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor]:
        latent = self.imagine(features, deterministic=deterministic).latent
        return latent, latent

    def forward_actor(self, features: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return self.imagine(features, deterministic=deterministic).latent

    def forward_critic(self, features: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return self.imagine(features, deterministic=deterministic).latent


class TargetDrivenModule(nn.Module):
    """The TD-A3C baselines' mlp_extractor: the same fusion and controller, with a deterministic joint state of the
    views and the target in place of the imagined next state (no generator, no latent, no reconstruction target).

    :param extractor: the features extractor whose features this module reads
    :param controller_arch: hidden widths of the controller
    :param activation_fn: activation of the MLPs
    :param fusion: how each view state is joined with the goal state (see :class:`ViewTargetFusion`)
    :param state_dropout: hide this share of the state dimensions of each training sample (see :class:`StateDropout`)
    :param goal_set_head: the fusion also gives the per-view goal-set logits (see :class:`ViewTargetFusion`)
    :param state_adapter: a trained :class:`StateAdapter` over f's states, views and goal (for a frozen f)
    """

    def __init__(
        self,
        extractor: InfoNavExtractor,
        controller_arch: Sequence[int] = (1024, 512, 256),
        activation_fn: type[nn.Module] = nn.ReLU,
        fusion: str = "concat",
        state_dropout: float = 0.0,
        goal_set_head: bool = False,
        state_adapter: bool = False,
    ) -> None:
        super().__init__()
        s = extractor.state_dim
        self.layout = extractor.layout
        self.adapter = StateAdapter(s) if state_adapter else None
        self.state_dropout = StateDropout(state_dropout)
        self.fusion = ViewTargetFusion(s, activation_fn, fusion, goal_set_head)
        self.joint = mlp(extractor.n_views * s, [2 * s, s], activation_fn)
        self.controller = Controller(s, extractor.n_prev, controller_arch, activation_fn)
        self.latent_dim_pi = self.latent_dim_vf = self.controller.latent_dim

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.forward_labelled(features)[0]

    def forward_labelled(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """The latent, the per-view goal-visibility logits and the per-view goal-set logits (None without the head)."""
        views, goal, prev = split_features(features, self.layout)
        views, goal = self.state_dropout(*adapt_states(self.adapter, views, goal))
        fused = self.fusion(views, goal)
        latent = self.controller(views[:, 0], self.joint(fused), prev)
        return latent, self.fusion.goal_logits(fused), self.fusion.goal_set_logits(fused)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.forward_actor(features)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        latent = self.forward_actor(features)
        return latent, latent


class GatedAttentionLSTM(nn.Module):
    """The Gated-LSTM-A3C baseline's mlp_extractor (Wu et al. 2018, after Chaplot et al.'s gated attention): each view
    state gated by the goal, ``s_k * sigmoid(W g)``, the gated views through an MLP, then an LSTM over the episode
    with the previous action beside them. The latent of a step is the LSTM's output h_t.

    Unlike the feed-forward modules it reads a sequence: :meth:`step` advances one step of every env, and
    :meth:`unroll` runs a rollout's steps from the state it started in, resetting where an episode starts.

    :param extractor: the features extractor whose features this module reads
    :param arch: hidden widths of the MLP between the gated views and the LSTM
    :param lstm_hidden_size: size of h_t and c_t
    :param activation_fn: activation of the MLP
    :param state_dropout: hide this share of the state dimensions of each training sample (see :class:`StateDropout`)
    :param fusion: how each view meets the goal: ``"gate"`` (the gated attention above, the paper's row) or one of
        :class:`ViewTargetFusion`'s, ``"concat"`` or ``"match"``, the feed-forward rows' comparison under the same
        memory, so that what the LSTM adds is measured apart from what the gate costs
    """

    def __init__(
        self,
        extractor: InfoNavExtractor,
        arch: Sequence[int] = (256,),
        lstm_hidden_size: int = 256,
        activation_fn: type[nn.Module] = nn.ReLU,
        state_dropout: float = 0.0,
        fusion: str = "gate",
    ) -> None:
        super().__init__()
        if lstm_hidden_size < 1 or not arch:
            raise ValueError(f"lstm_hidden_size must be >= 1 and arch non-empty, got {lstm_hidden_size}, {tuple(arch)}")
        if fusion != "gate" and fusion not in FUSIONS:
            raise ValueError(f"fusion must be 'gate' or one of {FUSIONS}, got {fusion!r}")
        s = extractor.state_dim
        self.layout = extractor.layout
        self.state_dropout = StateDropout(state_dropout)
        if fusion == "gate":
            self.goal_gate = nn.Linear(s, s)
            self.goal_visible = nn.Linear(s, 1)  # per gated view: is the goal in it (the visibility auxiliary)
            self.fusion = None
        else:
            self.fusion = ViewTargetFusion(s, activation_fn, fusion)  # with its own visibility head
        self.net = mlp(extractor.n_views * s, arch, activation_fn)
        self.lstm = nn.LSTMCell(int(arch[-1]) + extractor.n_prev, lstm_hidden_size)
        self.hidden_size = lstm_hidden_size
        self.latent_dim_pi = self.latent_dim_vf = lstm_hidden_size

    def inputs(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The LSTM's inputs of a batch of steps (any order: nothing recurrent yet) and the per-view goal logits."""
        views, goal, prev = split_features(features, self.layout)
        views, goal = self.state_dropout(views, goal)
        if self.fusion is not None:
            fused = self.fusion(views, goal)
            return th.cat([self.net(fused), prev], dim=1), self.fusion.goal_logits(fused)
        gated = views * th.sigmoid(self.goal_gate(goal)).unsqueeze(1)
        return th.cat([self.net(gated.flatten(1)), prev], dim=1), self.goal_visible(gated).squeeze(-1)

    def step(
        self, features: th.Tensor, state: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor
    ) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
        """One step of each env: the latent h_t and the new state (h_t, c_t).

        :param features: (n_envs, features_dim)
        :param state: (h, c), each (n_envs, lstm_hidden_size), the state after the env's previous step
        :param episode_starts: (n_envs,) 1 where this step is an episode's first: its state starts at zero
        """
        keep = (1.0 - episode_starts.to(features.dtype)).unsqueeze(1)
        h, c = self.lstm(self.inputs(features)[0], (state[0] * keep, state[1] * keep))
        return h, (h, c)

    def unroll(
        self, features: th.Tensor, episode_starts: th.Tensor, state: tuple[th.Tensor, th.Tensor]
    ) -> tuple[th.Tensor, th.Tensor]:
        """The latents and goal logits of a rollout's steps, ordered env by env and in time within an env.

        :param features: (n_envs * n_steps, features_dim)
        :param episode_starts: (n_envs * n_steps,)
        :param state: (h, c) of each env at the rollout's start, each (n_envs, lstm_hidden_size)
        """
        n_envs = state[0].shape[0]
        x, goal_logits = self.inputs(features)  # the MLP once for all steps; only the LSTM runs step by step
        x = x.reshape(n_envs, -1, x.shape[1])
        keep = (1.0 - episode_starts.to(x.dtype)).reshape(n_envs, -1, 1)
        h, c = state
        latents = []
        for t in range(x.shape[1]):
            h, c = self.lstm(x[:, t], (h * keep[:, t], c * keep[:, t]))
            latents.append(h)
        return th.stack(latents, dim=1).flatten(0, 1), goal_logits

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        raise TypeError(
            "GatedAttentionLSTM is recurrent: it needs the state of each env (step or unroll), which SB3's "
            "feed-forward passes do not carry; train it with InfoNavA2C and act through predict(obs, state, episode_start)"
        )

    forward_actor = forward_critic = forward
