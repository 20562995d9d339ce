"""Policies: the regularized navigation model (:class:`InfoNavPolicy`), the TD-A3C baseline (:class:`TDA3CPolicy`) and
the recurrent Gated-LSTM-A3C baseline (:class:`GatedLSTMPolicy`).

Both are SB3 ``ActorCriticPolicy`` subclasses over the same encoder f (:class:`~sb3_infonav.torch_layers.InfoNavExtractor`),
so plain SB3 algorithms can train them too. Besides SB3's interface each has :meth:`evaluate_labelled`, the one
training-time pass that :class:`~sb3_infonav.infonav_a2c.InfoNavA2C` needs for its loss.

The Table I ablations are kwargs of :class:`InfoNavPolicy` (see :data:`ABLATIONS`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn
from torch.nn import functional as F

from sb3_infonav.scenes.scene_graph import STOP
from sb3_infonav.torch_layers import (
    GatedAttentionLSTM,
    Imagination,
    ImaginationModule,
    InfoNavExtractor,
    TargetDrivenModule,
)
from sb3_infonav.validation import check_move_temperature, check_observation, check_stop_threshold

# policy kwargs of the Table I rows that change the network (the others change loss weights, see infonav_a2c.TABLE_I)
ABLATIONS: dict[str, dict[str, Any]] = {
    "Ours": {},
    "Ours-FroView": {"posterior_input": "front"},
    "Ours-NoGen": {"generator": "deterministic"},
    "Ours-VallinaGen": {"prior": "standard_normal"},
}


@dataclass
class LabelledEvaluation:
    """One training-time pass over a labelled batch.

    :param values: v(x_t, g), shape (N, 1)
    :param log_prob: log pi(a_t | x_t, g) of the actions taken
    :param entropy: entropy of the action distribution
    :param logits: action logits (for the cross-entropy to a^gt_t)
    :param imagination: the imagination module's outputs; None for a policy without one
    :param target_state: f(x^gt_{t+1}), from the same pass of f as the observation; None when not needed
    :param goal_logits: (N, n_views) logits that the goal is visible in each view
    :param goal_set_logits: (N, n_views) logits that a stop facing each view would succeed; None without the head
    :param prior_logits: action logits of the controller acting on the prior's s_{t+1}, when asked for
    :param features: the features the pass read (for a term that reads them again, the prior's forecast)
    """

    values: th.Tensor
    log_prob: th.Tensor
    entropy: th.Tensor
    logits: th.Tensor
    imagination: Imagination | None = None
    target_state: th.Tensor | None = None
    goal_logits: th.Tensor | None = None
    goal_set_logits: th.Tensor | None = None
    prior_logits: th.Tensor | None = None
    features: th.Tensor | None = None

    def float(self) -> LabelledEvaluation:
        """The same outputs in float32 (a pass under bfloat16 autocast gives bfloat16 ones), so that the loss terms
        are computed in full precision; gradients flow back through the casts."""
        return _to_float32(self)


def _to_float32(value: Any) -> Any:
    if isinstance(value, th.Tensor):
        return value.float() if value.is_floating_point() else value
    if isinstance(value, tuple):
        return tuple(_to_float32(v) for v in value)
    if dataclasses.is_dataclass(value):
        return dataclasses.replace(value, **{f.name: _to_float32(getattr(value, f.name)) for f in dataclasses.fields(value)})
    return value


def _fused_adam_kwargs(
    optimizer_class: type[th.optim.Optimizer], optimizer_kwargs: dict[str, Any] | None
) -> dict[str, Any] | None:
    """Adam's kwargs with the fused kernel switched on, unless the caller chose an implementation.

    The same update in one kernel over all parameters instead of a dozen small ops per tensor (a replay step on
    a CPU is 1.28x faster, ``benchmarks/bench_replay_step.py``); SB3's eps of 1e-5 for Adam is kept, as SB3 sets
    it only when no kwargs are given.
    """
    if optimizer_class not in (th.optim.Adam, th.optim.AdamW):
        return optimizer_kwargs
    if optimizer_kwargs is None:
        optimizer_kwargs = {"eps": 1e-5} if optimizer_class is th.optim.Adam else {}
    if "fused" in optimizer_kwargs or "foreach" in optimizer_kwargs:
        return optimizer_kwargs
    return {**optimizer_kwargs, "fused": True}


def temper_moves(probs: th.Tensor, temperature: float) -> th.Tensor:
    """Action probabilities (batch, 7) with the movement actions' distribution flattened at ``temperature``: each
    raised to 1/T, then rescaled to the movements' total, so that stop keeps its probability (T 1: unchanged)."""
    if temperature == 1.0:
        return probs
    is_stop = th.arange(probs.shape[-1], device=probs.device) == STOP
    moves = probs.masked_fill(is_stop, 0.0)
    tempered = moves.pow(1.0 / temperature)
    tempered = tempered * (moves.sum(-1, keepdim=True) / tempered.sum(-1, keepdim=True).clamp_min(1e-30))
    return th.where(is_stop, probs, tempered)


def mask_unlikely_stop(probs: th.Tensor, threshold: float) -> th.Tensor:
    """Action probabilities (batch, 7) with stop set to 0 in the rows that give it less than ``threshold``; the other
    actions keep their ratios (sampling renormalizes)."""
    is_stop = th.arange(probs.shape[-1], device=probs.device) == STOP
    return probs.masked_fill(is_stop & (probs[:, STOP : STOP + 1] < threshold), 0.0)


def decode(probs: th.Tensor, stop_threshold: float = 0.0, move_temperature: float = 1.0) -> th.Tensor:
    """The deployment decoding rules on action probabilities (batch, 7): stop masked below ``stop_threshold``
    (:func:`mask_unlikely_stop`), then the movements at ``move_temperature`` (:func:`temper_moves`); unnormalized."""
    return temper_moves(mask_unlikely_stop(probs, stop_threshold), move_temperature)


class _SharedEncoderPolicy(ActorCriticPolicy):
    """An actor-critic over one :class:`InfoNavExtractor`, shared by the actor and the critic (encode once).

    ``policy.stop_threshold = tau`` makes ``predict`` (sampled actions only) draw stop only where the policy gives it
    at least tau, and ``policy.move_temperature = T`` draws the movement actions at temperature T (:func:`decode`);
    rollouts and the loss are not affected. They are decoding rules for deployment, not saved with the model:
    ``sb3-infonav evaluate --stop-threshold --move-temperature`` applies the same rules to any SB3 policy (README
    "Results").
    """

    features_extractor: InfoNavExtractor
    _stop_threshold: float = 0.0
    _move_temperature: float = 1.0

    @property
    def stop_threshold(self) -> float:
        return self._stop_threshold

    @stop_threshold.setter
    def stop_threshold(self, value: float) -> None:
        self._stop_threshold = check_stop_threshold(value)

    @property
    def move_temperature(self) -> float:
        return self._move_temperature

    @move_temperature.setter
    def move_temperature(self, value: float) -> None:
        self._move_temperature = check_move_temperature(value)

    def _select_actions(self, distribution: Any, deterministic: bool) -> th.Tensor:
        if deterministic or (self._stop_threshold <= 0.0 and self._move_temperature == 1.0):
            return distribution.get_actions(deterministic=deterministic)
        probs = decode(distribution.distribution.probs, self._stop_threshold, self._move_temperature)
        return th.multinomial(probs, 1)[:, 0]

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._select_actions(self.get_distribution(observation), deterministic)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        return self.act_on_features(self.extract_features(obs), deterministic)

    def act_on_features(self, features: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """A rollout step's actions, values and log-probabilities from the extractor's features (what
        ``forward`` computes after f; InfoNavA2C calls the two apart to keep the features of a frozen f)."""
        raise NotImplementedError

    def _act(self, latent: th.Tensor, deterministic: bool) -> tuple[th.Tensor, th.Tensor]:
        """A rollout step's actions and their log-probabilities from the controller's latent: what SB3's
        CategoricalDistribution computes (the same normalized logits, softmax and multinomial draw), without building
        and checking a torch Distribution each step (about 5% of the call, ``benchmarks/bench_acting.py``)."""
        logits = self.action_net(latent)
        log_pi = logits - logits.logsumexp(dim=-1, keepdim=True)
        probs = F.softmax(log_pi, dim=-1)
        actions = probs.argmax(dim=1) if deterministic else th.multinomial(probs, 1, True).squeeze(1)
        return actions, log_pi.gather(1, actions.unsqueeze(1)).squeeze(1)

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        n_views: int,
        encoder: str | Mapping[str, Any] = "light",
        state_dim: int = 512,
        controller_arch: Sequence[int] = (1024, 512, 256),
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[InfoNavExtractor] = InfoNavExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        freeze_encoder: bool = False,
        thumbnail: int = 0,
        fusion: str = "concat",
        state_dropout: float = 0.0,
        value_init_gain: float = 0.01,
        goal_set_head: bool = False,
        pixel_mean: float | None = None,
        state_adapter: bool = False,
        **kwargs: Any,
    ) -> None:
        if not isinstance(action_space, spaces.Discrete):
            raise TypeError(f"{type(self).__name__} needs a Discrete action space (the paper's 7 actions), got {action_space}")
        if kwargs.pop("share_features_extractor", True) is not True:
            raise ValueError(f"{type(self).__name__} shares f between actor and critic (the paper's shared layers)")
        kwargs.pop("net_arch", None)  # the architecture is given by controller_arch
        kwargs["optimizer_kwargs"] = _fused_adam_kwargs(
            kwargs.get("optimizer_class", th.optim.Adam), kwargs.get("optimizer_kwargs")
        )
        self.encoder, self.state_dim, self.controller_arch = encoder, state_dim, tuple(controller_arch)
        self.freeze_encoder, self.thumbnail, self.fusion = freeze_encoder, thumbnail, fusion
        self.state_dropout, self.value_init_gain, self.goal_set_head = state_dropout, value_init_gain, goal_set_head
        self.pixel_mean, self.state_adapter = pixel_mean, state_adapter
        features_extractor_kwargs = {
            **(features_extractor_kwargs or {}),
            "encoder": encoder,
            "state_dim": state_dim,
            "n_views": n_views,
            "freeze": freeze_encoder,
            "thumbnail": thumbnail,
            "pixel_scale": 255.0 if kwargs.get("normalize_images", True) else 1.0,
            "pixel_mean": pixel_mean,
        }
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=True,
            **kwargs,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        # SB3's orthogonal init gives the critic's head gain 1 and the actor's 0.01. f and the controller are shared,
        # so at gain 1 the value loss, whose target the state cannot yet predict, sends f a gradient ~100x the
        # cross-entropy's and RMSprop follows it; the actor's gain balances the two
        if self.ortho_init and self.value_init_gain != 1.0:
            self.value_net.apply(functools.partial(self.init_weights, gain=self.value_init_gain))
        adapter = getattr(self.mlp_extractor, "adapter", None)
        if adapter is not None:
            adapter.reset_residual()  # the orthogonal init above covers the whole mlp_extractor

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("net_arch", None)
        data.update(
            encoder=self.encoder,
            state_dim=self.state_dim,
            controller_arch=self.controller_arch,
            freeze_encoder=self.freeze_encoder,
            thumbnail=self.thumbnail,
            fusion=self.fusion,
            state_dropout=self.state_dropout,
            value_init_gain=self.value_init_gain,
            goal_set_head=self.goal_set_head,
            pixel_mean=self.pixel_mean,
            state_adapter=self.state_adapter,
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        # predict() calls this on every call: walking nn.Module.train over the policy's modules is about a tenth of a
        # batch-one predict, so skip it when every module is already in that mode (train(mode) would change nothing)
        if any(m.training != mode for m in self.modules()):
            super().set_training_mode(mode)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        # a wrong key, shape or dtype would otherwise fail inside SB3's preprocessing or f, or pass silently (float images)
        check_observation(observation, self.observation_space)
        return super().predict(observation, state, episode_start, deterministic)

    def encode_labelled(
        self, obs: PyTorchObs, oracle_next_views: th.Tensor | None = None, features: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor | None]:
        """The features of a stored batch and, from the same pass of f, f(x^gt_{t+1}) (None without next views).

        :param obs: observations as stored in the rollout buffer
        :param oracle_next_views: x^gt_{t+1} stored like ``view_0`` (uint8, channel-first), or None
        :param features: the batch's features as the rollout stored them (see
            :attr:`~sb3_infonav.torch_layers.InfoNavExtractor.features_fixed`): then f encodes only x^gt_{t+1}
        """
        extra = None if oracle_next_views is None else self._preprocess_image(oracle_next_views)
        if features is None:
            return self.features_extractor.encode(self.preprocess(obs), extra)  # type: ignore[arg-type]
        return features, None if extra is None else self.features_extractor.encode_images(extra)

    def evaluate_labelled(
        self,
        obs: PyTorchObs,
        actions: th.Tensor,
        oracle_actions: th.Tensor,
        oracle_next_views: th.Tensor | None = None,
        detach_target: bool = True,
        features: th.Tensor | None = None,
        act_on_prior: bool = False,
    ) -> LabelledEvaluation:
        """The training pass: f runs once over the views, the target and the oracle next views together, then
        :meth:`evaluate_features`.

        :param obs: observations as stored in the rollout buffer
        :param actions: actions taken (long, shape (N,))
        :param oracle_actions: a^gt_t (long, -1 where the oracle has none)
        :param oracle_next_views: x^gt_{t+1} stored like ``view_0`` (uint8, channel-first); None skips f(x^gt_{t+1})
        :param detach_target: stop the gradient at f(x^gt_{t+1}), so that the reconstruction moves s_{t+1}
            towards the state of the true next view and not f towards the generated state
        :param features: the batch's features as the rollout stored them, or None (see :meth:`encode_labelled`)
        :param act_on_prior: also the logits of acting on the prior's s_{t+1} (a policy with a conditional prior)
        """
        features, target_state = self.encode_labelled(obs, oracle_next_views, features)
        if target_state is not None and detach_target:
            target_state = target_state.detach()
        return self.evaluate_features(features, actions, oracle_actions, target_state, act_on_prior)

    def evaluate_features(
        self,
        features: th.Tensor,
        actions: th.Tensor,
        oracle_actions: th.Tensor,
        target_state: th.Tensor | None = None,
        act_on_prior: bool = False,
    ) -> LabelledEvaluation:
        """Everything of :meth:`evaluate_labelled` after f, from features f already gave (a replayed transition's).

        :param features: :class:`~sb3_infonav.torch_layers.InfoNavExtractor` features
        :param actions: actions taken (long, shape (N,))
        :param oracle_actions: a^gt_t (long, -1 where the oracle has none)
        :param target_state: f(x^gt_{t+1}), or None
        :param act_on_prior: also the logits of acting on the prior's s_{t+1} (see :meth:`evaluate_labelled`)
        """
        raise NotImplementedError

    def _preprocess_image(self, images: th.Tensor) -> th.Tensor:
        """An image batch stored like the observations (uint8, channel-first) as f reads it."""
        if self.features_extractor.reads_uint8:
            return images
        return images.float() / 255.0 if self.normalize_images else images.float()

    def preprocess(self, obs: PyTorchObs) -> dict[str, th.Tensor]:
        """SB3's preprocessing, except that a frozen f takes its uint8 images as they are: it keys its cache by their
        bytes and converts to floats only the images it has never seen."""
        if not self.features_extractor.reads_uint8:
            return preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)  # type: ignore[return-value]
        images = self.features_extractor.image_keys
        return {
            k: v if k in images else preprocess_obs(v, self.observation_space[k], normalize_images=self.normalize_images)
            for k, v in obs.items()  # type: ignore[union-attr]
        }

    def extract_features(self, obs: PyTorchObs, features_extractor: BaseFeaturesExtractor | None = None) -> th.Tensor:  # type: ignore[override]
        return (features_extractor or self.features_extractor)(self.preprocess(obs))

    def _evaluate(self, latent: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        logits = self.action_net(latent)
        distribution = self.action_dist.proba_distribution(action_logits=logits)
        return self.value_net(latent), distribution.log_prob(actions), distribution.entropy(), logits


class InfoNavPolicy(_SharedEncoderPolicy):
    """The regularized navigation model of Wu et al. (RA-L 2021) as an SB3 actor-critic policy.

    f encodes the four views and the target (one batched pass); the imagination module infers z ~ q(z | x_t, g),
    generates s_{t+1} ~ p(s_{t+1} | z), and the controller maps [f(x_t), s_{t+1}, a_{t-1}] to the action logits and
    the value. Acting needs only the observation; ``deterministic=True`` takes z as the posterior mean.

    :param observation_space: GraphNavEnv's Dict space (images channel-first, as SB3 feeds them)
    :param action_space: Discrete(7)
    :param lr_schedule: learning rate schedule
    :param encoder: f: ``"light"`` (4 spectral-norm convs 16-32-64-128, for 64x64 on a CPU), ``"paper"``
        (the authors' sizes, for 300x300), or a dict of :class:`~sb3_infonav.torch_layers.SpectralConvEncoder` kwargs
    :param state_dim: size of the states f(x) and s_{t+1} (512 in the paper)
    :param latent_dim: size of z (512 in the paper)
    :param controller_arch: hidden widths of the controller (1024, 512, 256 in the paper)
    :param posterior_input: ``"views"`` (all four views with the target) or ``"front"`` (Ours-FroView)
    :param generator: ``"stochastic"`` or ``"deterministic"`` (Ours-NoGen: no latent, no KL)
    :param prior: ``"conditional"`` p(z | f(x_t), a^gt_t) or ``"standard_normal"`` (Ours-VallinaGen)
    :param activation_fn: activation of the MLPs (f uses LeakyReLU(0.1) in its convolutions)
    :param linear_generator: the generator's last layer is linear (see :class:`~sb3_infonav.torch_layers.ImaginationModule`)
    :param embed_prior_action: the prior reads an embedding of a^gt_t, not the one-hot
    :param controller_input: ``"front"`` (the paper's f(x_t)) or ``"views"``: what of x_t the controller reads beside
        s_{t+1} (see :class:`~sb3_infonav.torch_layers.ImaginationModule`)
    :param prior_input: ``"front"`` (the paper's f(x_t)) or ``"views"``: what of x_t the conditional prior reads
        beside a^gt_t (see :class:`~sb3_infonav.torch_layers.ImaginationModule`)
    :param freeze_encoder: keep f fixed and cache its states (with pretrained weights, ``InfoNavA2C(encoder_weights=)``)
    :param thumbnail: append each image average-pooled to this many pixels a side to its state (0: f(x) alone;
        see :class:`~sb3_infonav.torch_layers.InfoNavExtractor`)
    :param fusion: ``"concat"`` (the paper) or ``"match"`` (with the product and absolute difference of each
        view and goal state; see :class:`~sb3_infonav.torch_layers.ViewTargetFusion`)
    :param state_dropout: share of the state dimensions hidden from each training sample, views and goal alike
        (see :class:`~sb3_infonav.torch_layers.StateDropout`; 0, the paper: none)
    :param value_init_gain: orthogonal-init gain of the critic's head (SB3's: 1; ``ortho_init=False`` ignores it).
        0.01, the actor head's, keeps the value loss from swamping the cross-entropy in the shared layers
    :param goal_set_head: a head that tells, per view fused with the target, whether a stop facing it would succeed
        (trained by ``InfoNavA2C(goal_set_coef=)`` from ``info["goal_set_in_views"]``)
    :param pixel_mean: subtracted from the images (in [0, 1]) before f's convolutions (None: the encoder's, 0.5, unless
        an ``encoder`` dict sets it). Centred, the class defaults fit at lr 1e-3 in under half the updates (see
        :class:`~sb3_infonav.torch_layers.SpectralConvEncoder`). Pretrained weights (``encoder_weights``) and saved
        models bring their own (0 for those saved before it was recorded)
    :param state_adapter: a trained residual MLP over each of f's states, starting as the identity (see
        :class:`~sb3_infonav.torch_layers.StateAdapter`): with a frozen f, a layer of the representation the loss
        terms can shape, its input still cached
    :param features_extractor_class: the extractor holding f
    :param features_extractor_kwargs: more kwargs for it
    :param kwargs: the remaining :class:`~stable_baselines3.common.policies.ActorCriticPolicy` kwargs
        (``ortho_init``, ``normalize_images``, ``optimizer_class``, ``optimizer_kwargs``, ...)
    """

    mlp_extractor: ImaginationModule

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        encoder: str | Mapping[str, Any] = "light",
        state_dim: int = 512,
        latent_dim: int = 512,
        controller_arch: Sequence[int] = (1024, 512, 256),
        posterior_input: str = "views",
        generator: str = "stochastic",
        prior: str = "conditional",
        activation_fn: type[nn.Module] = nn.ReLU,
        linear_generator: bool = True,
        embed_prior_action: bool = True,
        controller_input: str = "front",
        prior_input: str = "front",
        features_extractor_class: type[InfoNavExtractor] = InfoNavExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        if posterior_input not in ("views", "front"):
            raise ValueError(f"posterior_input must be 'views' or 'front' (Ours-FroView), got {posterior_input!r}")
        self.latent_dim, self.posterior_input, self.generator, self.prior = latent_dim, posterior_input, generator, prior
        self.linear_generator, self.embed_prior_action = linear_generator, embed_prior_action
        self.controller_input, self.prior_input = controller_input, prior_input
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            n_views=1 if posterior_input == "front" else 4,  # Ours-FroView encodes only what it reads
            encoder=encoder,
            state_dim=state_dim,
            controller_arch=controller_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            **kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = ImaginationModule(
            self.features_extractor,
            int(self.action_space.n),  # type: ignore[attr-defined]
            latent_dim=self.latent_dim,
            controller_arch=self.controller_arch,
            generator=self.generator,
            prior=self.prior,
            activation_fn=self.activation_fn,
            linear_generator=self.linear_generator,
            embed_prior_action=self.embed_prior_action,
            fusion=self.fusion,
            state_dropout=self.state_dropout,
            goal_set_head=self.goal_set_head,
            controller_input=self.controller_input,
            prior_input=self.prior_input,
            state_adapter=self.state_adapter,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            latent_dim=self.latent_dim,
            posterior_input=self.posterior_input,
            generator=self.generator,
            prior=self.prior,
            linear_generator=self.linear_generator,
            embed_prior_action=self.embed_prior_action,
            controller_input=self.controller_input,
            prior_input=self.prior_input,
        )
        return data

    @property
    def latent_mean(self) -> bool:
        """Whether ``predict`` with sampled actions takes z as the posterior mean (a decoding rule for deployment, not
        saved with the model; rollouts always sample z, as the paper does). ``deterministic=True`` takes the mean
        anyway."""
        return self._latent_mean

    @latent_mean.setter
    def latent_mean(self, value: bool) -> None:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"latent_mean must be True or False, got {value!r}")
        if value and not self.mlp_extractor.stochastic:
            raise ValueError("latent_mean needs a latent z; generator='deterministic' (Ours-NoGen) has none")
        self._latent_mean = bool(value)

    _latent_mean: bool = False

    def act_on_features(self, features: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        # as ActorCriticPolicy.forward, but the latent z follows `deterministic` too
        latent, _ = self.mlp_extractor(features, deterministic=deterministic)
        actions, log_prob = self._act(latent, deterministic)
        return actions, self.value_net(latent), log_prob

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        latent = self.mlp_extractor.forward_actor(
            self.extract_features(observation), deterministic=deterministic or self._latent_mean
        )
        return self._select_actions(self._get_action_dist_from_latent(latent), deterministic)

    def get_distribution(self, obs: PyTorchObs) -> Any:
        """The action distribution at ``obs``, with z sampled, or the posterior mean under :attr:`latent_mean`."""
        latent = self.mlp_extractor.forward_actor(self.extract_features(obs), deterministic=self._latent_mean)
        return self._get_action_dist_from_latent(latent)

    def evaluate_features(
        self,
        features: th.Tensor,
        actions: th.Tensor,
        oracle_actions: th.Tensor,
        target_state: th.Tensor | None = None,
        act_on_prior: bool = False,
    ) -> LabelledEvaluation:
        """Values, log-probabilities, logits and the imagination with the prior (see :meth:`evaluate_labelled`)."""
        if target_state is not None:
            target_state = self.mlp_extractor.target_state(target_state)
        imagination = self.mlp_extractor.imagine(features, oracle_actions=oracle_actions, act_on_prior=act_on_prior)
        values, log_prob, entropy, logits = self._evaluate(imagination.latent, actions)
        prior_logits = None if imagination.prior_latent is None else self.action_net(imagination.prior_latent)
        return LabelledEvaluation(
            values,
            log_prob,
            entropy,
            logits,
            imagination,
            target_state,
            imagination.goal_logits,
            imagination.goal_set_logits,
            prior_logits,
            features,
        )


class TDA3CPolicy(_SharedEncoderPolicy):
    """The TD-A3C / TD-A3C(BC) baseline (Zhu et al. 2017 as adapted in the paper): the same f, fusion, previous
    action and controller as :class:`InfoNavPolicy`, without the imagination module. A plain SB3 policy: SB3's own
    A2C/PPO train it as they train any policy.

    :param observation_space: GraphNavEnv's Dict space (images channel-first)
    :param action_space: Discrete(7)
    :param lr_schedule: learning rate schedule
    :param encoder: f, as for :class:`InfoNavPolicy`
    :param state_dim: size of the states
    :param controller_arch: hidden widths of the controller
    :param n_views: views read (4)
    :param activation_fn: activation of the MLPs
    :param features_extractor_class: the extractor holding f
    :param features_extractor_kwargs: more kwargs for it
    :param kwargs: the remaining ActorCriticPolicy kwargs
    """

    mlp_extractor: TargetDrivenModule

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        encoder: str | Mapping[str, Any] = "light",
        state_dim: int = 512,
        controller_arch: Sequence[int] = (1024, 512, 256),
        n_views: int = 4,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[InfoNavExtractor] = InfoNavExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self.n_views = n_views
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            n_views=n_views,
            encoder=encoder,
            state_dim=state_dim,
            controller_arch=controller_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            **kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = TargetDrivenModule(
            self.features_extractor,
            self.controller_arch,
            self.activation_fn,
            self.fusion,
            self.state_dropout,
            self.goal_set_head,
            self.state_adapter,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_views=self.n_views)
        return data

    def act_on_features(self, features: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        latent = self.mlp_extractor.forward_actor(features)
        actions, log_prob = self._act(latent, deterministic)
        return actions, self.value_net(latent), log_prob

    def evaluate_features(
        self,
        features: th.Tensor,
        actions: th.Tensor,
        oracle_actions: th.Tensor,
        target_state: th.Tensor | None = None,
        act_on_prior: bool = False,
    ) -> LabelledEvaluation:
        """Values, log-probabilities and logits of a labelled batch (no imagination: a^gt_t and f(x^gt_{t+1}) are
        unused, and so is ``act_on_prior``; the cross-entropy reads the logits)."""
        latent, goal_logits, goal_set_logits = self.mlp_extractor.forward_labelled(features)
        return LabelledEvaluation(*self._evaluate(latent, actions), goal_logits=goal_logits, goal_set_logits=goal_set_logits)


class GatedLSTMPolicy(_SharedEncoderPolicy):
    """The Gated-LSTM-A3C(BC) baseline (Wu et al. 2018 as adapted in the paper): the same f and previous action as
    :class:`TDA3CPolicy`, each view gated by the goal, and an LSTM as memory (:class:`GatedAttentionLSTM`).

    A recurrent policy: :class:`~sb3_infonav.infonav_a2c.InfoNavA2C` carries each env's state through its rollouts and
    trains on whole rollouts from the state they started in (truncated backpropagation through time over ``n_steps``),
    and ``predict(obs, state, episode_start)`` takes and returns the state as sb3-contrib's recurrent policies do, a
    tuple (h, c) of (1, n_envs, lstm_hidden_size) arrays. SB3's feed-forward passes (``forward``,
    ``evaluate_actions``, ``predict_values``) raise: they carry no state.

    :param observation_space: GraphNavEnv's Dict space (images channel-first)
    :param action_space: Discrete(7)
    :param lr_schedule: learning rate schedule
    :param controller_arch: hidden widths of the MLP between the gated views and the LSTM
    :param lstm_hidden_size: size of the LSTM's state
    :param n_views: views read (4)
    :param fusion: ``"gate"`` (each view gated by the goal, the paper's row) or TD-A3C's ``"concat"`` or ``"match"``
        (see :class:`~sb3_infonav.torch_layers.GatedAttentionLSTM`)
    :param kwargs: f and the rest as for :class:`TDA3CPolicy` (``encoder``, ``state_dim``, ``freeze_encoder``,
        ``thumbnail``, ``state_dropout``, ...); ``goal_set_head`` and ``state_adapter`` are TD-A3C's and not taken
    """

    mlp_extractor: GatedAttentionLSTM
    recurrent = True

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        controller_arch: Sequence[int] = (256,),
        lstm_hidden_size: int = 256,
        n_views: int = 4,
        fusion: str = "gate",
        **kwargs: Any,
    ) -> None:
        for key in ("goal_set_head", "state_adapter"):
            if key in kwargs:
                raise ValueError(f"GatedLSTMPolicy takes no {key!r}: it is TD-A3C's and has no counterpart here")
        self.n_views, self.lstm_hidden_size = n_views, int(lstm_hidden_size)
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            n_views=n_views,
            controller_arch=controller_arch,
            fusion=fusion,
            **kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = GatedAttentionLSTM(
            self.features_extractor,
            self.controller_arch,
            self.lstm_hidden_size,
            self.activation_fn,
            self.state_dropout,
            self.fusion,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("goal_set_head", "state_adapter"):
            data.pop(key)
        data.update(n_views=self.n_views, lstm_hidden_size=self.lstm_hidden_size)
        return data

    def initial_state(self, n_envs: int) -> tuple[th.Tensor, th.Tensor]:
        """The state (h, c) before an episode's first step, each (n_envs, lstm_hidden_size)."""
        return tuple(th.zeros(n_envs, self.lstm_hidden_size, device=self.device) for _ in range(2))  # type: ignore[return-value]

    def act_recurrent(
        self,
        features: th.Tensor,
        state: tuple[th.Tensor, th.Tensor],
        episode_starts: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, tuple[th.Tensor, th.Tensor]]:
        """A rollout step of each env: actions, values, log-probabilities and the new state.

        :param episode_starts: (n_envs,) 1 where the observation starts an episode (its state is reset first)
        """
        latent, state = self.mlp_extractor.step(features, state, episode_starts)
        actions, log_prob = self._act(latent, deterministic)
        return actions, self.value_net(latent), log_prob, state

    def value_recurrent(self, features: th.Tensor, state: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor) -> th.Tensor:
        """v of the next step of each env from its state (a rollout's last observation, a truncated episode's end)."""
        return self.value_net(self.mlp_extractor.step(features, state, episode_starts)[0])

    def evaluate_sequences(
        self,
        obs: PyTorchObs,
        actions: th.Tensor,
        episode_starts: th.Tensor,
        state: tuple[th.Tensor, th.Tensor],
        features: th.Tensor | None = None,
    ) -> LabelledEvaluation:
        """The training pass over a rollout, ordered env by env and in time within an env, unrolled from the state
        each env started it in.

        :param obs: observations as stored in the rollout buffer
        :param actions: actions taken (long, shape (N,))
        :param episode_starts: (N,) 1 where a step starts an episode
        :param state: (h, c) of each env at the rollout's start
        :param features: the rollout's features as it stored them, or None (see :meth:`encode_labelled`)
        """
        features, _ = self.encode_labelled(obs, None, features)
        latent, goal_logits = self.mlp_extractor.unroll(features, episode_starts, state)
        return LabelledEvaluation(*self._evaluate(latent, actions), goal_logits=goal_logits)

    def act_on_features(self, features: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        return self.mlp_extractor.forward(features)  # raises: a step needs the state

    def evaluate_features(self, *args: Any, **kwargs: Any) -> LabelledEvaluation:
        raise TypeError(
            "GatedLSTMPolicy is recurrent: a single transition has no state to act from; InfoNavA2C trains it and "
            "replays it on whole sequences (evaluate_sequences)"
        )

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        check_observation(observation, self.observation_space)
        self.set_training_mode(False)
        obs_tensor, vectorized = self.obs_to_tensor(observation)
        n = next(iter(obs_tensor.values())).shape[0]  # type: ignore[union-attr]
        expected = (1, n, self.lstm_hidden_size)
        if state is None:
            h, c = self.initial_state(n)
        else:
            if len(state) != 2 or any(np.shape(s) != expected for s in state):
                shapes = [np.shape(s) for s in state]
                raise ValueError(f"predict: state has shapes {shapes}; expected (h, c), each of shape {expected}")
            h, c = (th.as_tensor(np.asarray(s), dtype=th.float32, device=self.device)[0] for s in state)
        starts = np.zeros(n) if episode_start is None else np.asarray(episode_start, dtype=np.float32).reshape(n)
        with th.no_grad():
            features = self.extract_features(obs_tensor)
            latent, (h, c) = self.mlp_extractor.step(features, (h, c), th.as_tensor(starts, device=self.device))
            logits = self.action_net(latent)
            actions = self._select_actions(self.action_dist.proba_distribution(action_logits=logits), deterministic)
        actions_np = actions.cpu().numpy()
        if not vectorized:
            actions_np = actions_np.squeeze(0)
        return actions_np, (h.cpu().numpy()[None], c.cpu().numpy()[None])


MultiInputPolicy = InfoNavPolicy
