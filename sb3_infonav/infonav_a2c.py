"""InfoNavA2C: A2C with the information-theoretic regularization of Wu et al. (RA-L 2021), Eq. 5 and L = L_p + omega L_v.

The loss of one update, each term computed once on the rollout batch:

    alpha * CE(pi(x_t, g), a^gt_t)                      predictive control (Eq. 5, first term)
  + beta  * ||s_{t+1} - f(x^gt_{t+1})||^2                reconstruction (second term)
  + gamma * KL(q(z | x_t, g) || p(z | f(x_t), a^gt_t))   (third term, closed form)
  + prior_ce_coef * CE(pi(x_t, s^p_{t+1}), a^gt_t)       the controller on the prior's s_{t+1} (0 in the paper)
  + forecast_coef * ||G(z^f) - f(x^f_{t+1})||^2          the prior as a forward model, z^f ~ p(z | x_t, a^f_t) for
                                                         a random unblocked movement a^f_t (0 in the paper)
  + omega * (R_t - v(x_t, g))^2                          value (vf_coef)
  + pg_coef * A2C policy gradient + ent_coef * entropy   (0 in the paper; 1 and 0.01 give TD-A3C)

With ``replay_steps`` the supervised terms (the first three, goal visibility and the goal set) also take that many more
gradient steps per rollout on replayed labelled transitions (:class:`~sb3_infonav.buffers.LabelledReplay`).

a^gt_t and x^gt_{t+1} are read from the step infos of the env (``oracle_action``, ``oracle_next_view``,
``oracle_shortest_actions``).

Scale of the terms (``loss_reduction``): the paper gives alpha 1, beta 0.01, gamma 1e-4 and leaves the
reduction open; the authors' code averages the squared error and the KL over their dimensions
(``0.1 * MSELoss() + 1e-4 * KL``, both means). With ``"mean"`` (the default) beta and gamma weigh
per-dimension means; with ``"sum"`` they weigh sums over the state_dim / latent_dim dimensions, which is
the same objective as ``"mean"`` with beta * state_dim and gamma * latent_dim.
"""

from __future__ import annotations

import contextlib
import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from torch.nn import functional as F

from sb3_infonav.buffers import (
    ORACLE_KEYS,
    InfoNavRolloutBuffer,
    InfoNavRolloutBufferSamples,
    LabelledReplay,
    LabelledReplaySamples,
    SequenceReplay,
)
from sb3_infonav.policies import (
    ABLATIONS,
    GatedLSTMPolicy,
    InfoNavPolicy,
    LabelledEvaluation,
    MultiInputPolicy,
    TDA3CPolicy,
)
from sb3_infonav.torch_layers import gaussian_kl
from sb3_infonav.validation import SAVE_FORMAT, NonFiniteLossError, check_model_file, read_model_file

SelfInfoNavA2C = TypeVar("SelfInfoNavA2C", bound="InfoNavA2C")

# The Table I rows as InfoNavA2C kwargs (loss weights, policy, policy kwargs); Random needs no model.
TABLE_I: dict[str, dict[str, Any]] = {
    **{row: {"policy": "MultiInputPolicy", "policy_kwargs": kwargs} for row, kwargs in ABLATIONS.items()},
    "Ours-NoVal": {"policy": "MultiInputPolicy", "vf_coef": 0.0},
    "TD-A3C": {"policy": "TDA3CPolicy", "ce_coef": 0.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 1.0, "ent_coef": 0.01},
    "TD-A3C(BC)": {"policy": "TDA3CPolicy", "ce_coef": 1.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 0.0},
    "Gated-LSTM-A3C(BC)": {"policy": "GatedLSTMPolicy", "ce_coef": 1.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 0.0},
}


def _masked_mean(x: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """Mean of ``x`` over the samples where ``mask`` holds (0 when none does)."""
    return (x * mask).sum() / mask.sum().clamp(min=1)


@dataclass
class LossTerms:
    """The loss terms of one update, unweighted, named as in the paper.

    :param ce_loss: E_1, cross-entropy of the policy to a^gt_t
    :param recon_loss: E_2, squared distance of the generated s_{t+1} to f(x^gt_{t+1})
    :param kl_loss: E_3, KL(q(z | x_t, g) || p(z | f(x_t), a^gt_t))
    :param value_loss: L_v, (R_t - v)^2
    :param policy_loss: the A2C policy-gradient loss -A_t log pi(a_t)
    :param entropy_loss: minus the mean entropy
    :param visibility_loss: binary cross-entropy of the per-view "goal visible" logits to the dataset's labels
    :param goal_set_loss: binary cross-entropy of the per-view "a stop facing this view succeeds" logits to the
        oracle's goal set (0 without the policy's goal-set head)
    :param prior_ce_loss: cross-entropy to a^gt_t of the controller acting on the prior's s_{t+1} (0 unless asked
        for by ``prior_ce_coef``)
    :param forecast_loss: squared distance of the s_{t+1} generated from p(z | x_t, a^f_t) to f(x^f_{t+1}), for the
        random movement a^f_t of ``info["forecast_action"]`` (0 unless asked for by ``forecast_coef``)
    :param oracle_accuracy: share of labelled states where the most likely action is a shortest one (one of
        ``oracle_shortest_actions``; a^gt_t itself for an env that gives only it)
    """

    ce_loss: th.Tensor
    recon_loss: th.Tensor
    kl_loss: th.Tensor
    value_loss: th.Tensor
    policy_loss: th.Tensor
    entropy_loss: th.Tensor
    oracle_accuracy: th.Tensor
    visibility_loss: th.Tensor
    goal_set_loss: th.Tensor
    prior_ce_loss: th.Tensor
    forecast_loss: th.Tensor


class InfoNavA2C(A2C):
    """A2C whose loss adds the paper's regularization (alpha CE + beta reconstruction + gamma KL) to the value loss.

    Same constructor as :class:`~stable_baselines3.A2C` with the paper's defaults (RMSprop lr 1e-4, alpha 0.99,
    eps 1e-5, n_steps 10, gae_lambda 1.0, gamma 0.99, max_grad_norm 0.5), plus the weights below. With one class:
    the paper's objective (defaults), behavioural cloning (``ce_coef`` only), plain A2C (``pg_coef=1``, the
    supervised weights 0) and hybrids; see :data:`TABLE_I` for the paper's rows.

    :param policy: ``"MultiInputPolicy"`` (= :class:`~sb3_infonav.policies.InfoNavPolicy`), ``"TDA3CPolicy"``,
        ``"GatedLSTMPolicy"`` (recurrent: its state is carried through the rollouts), or a class
    :param env: the environment; its step infos must carry ``oracle_action`` and ``oracle_next_view``
        (GraphNavEnv's do) unless all supervised weights are 0
    :param learning_rate: learning rate or schedule
    :param n_steps: steps per env per update (10 in the paper; 6 envs give its batch of 60)
    :param gamma: discount factor (tau in the paper)
    :param gae_lambda: 1.0 gives the paper's n-step returns R_t
    :param ce_coef: alpha, weight of the cross-entropy to the oracle action
    :param recon_coef: beta, weight of the next-state reconstruction
    :param kl_coef: gamma, weight of the KL between posterior and prior
    :param vf_coef: omega, weight of the value loss
    :param pg_coef: weight of the A2C policy-gradient loss (the paper has none)
    :param ent_coef: entropy bonus weight
    :param visibility_coef: weight of an auxiliary binary cross-entropy: from each view fused with the target, is the
        goal object visible in that view (``info["goal_in_views"]``, from the dataset's visible-object sets). Not in
        the paper; it supervises the view/target matching that navigation rests on
    :param goal_set_coef: weight of an auxiliary binary cross-entropy: from each view fused with the target, would a
        stop facing that view succeed (``info["goal_set_in_views"]``, the oracle's goal set). Not in the paper; the
        stop's own criterion for all four views, where the cross-entropy sees it for the front view only. Needs
        ``policy_kwargs=dict(goal_set_head=True)``
    :param prior_ce_coef: weight of the cross-entropy of the controller acting on s^p_{t+1}, the next state generated
        from the prior p(z | f(x_t), a^gt_t), held fixed. Not in the paper: there the controller only ever reads the
        posterior's s_{t+1}, which can carry the target instead of the next view; this term asks it to tell the
        action from the view that action leads to. Needs the conditional prior
    :param forecast_coef: weight of the prior's forecast: the s_{t+1} generated from p(z | x_t, a^f_t) against the
        state of the view a^f_t leads to, for a movement a^f_t drawn among the unblocked ones (``info["forecast_action"]``,
        ``info["forecast_next_view"]``: ``env_kwargs=dict(forecast_labels=True)``). Not in the paper: there the prior
        learns the dynamics of a^gt_t only, the lowest id among the shortest actions, which is hardly ever a turn, so it
        cannot tell what each action shows. Needs the conditional prior
    :param ce_target: ``"shortest_actions"`` maximizes the probability of the set of shortest first actions,
        log sum_{a in A*} pi(a | x_t, g) (most states have two or more, and no image tells which has the lowest id);
        ``"oracle_action"`` is the cross-entropy to the single label a^gt_t (ties broken to the lowest id)
    :param loss_reduction: ``"mean"`` or ``"sum"`` over the dimensions of the reconstruction and KL terms (see the
        module docstring)
    :param grad_share_interval: every this many updates, log each weighted term's share of the gradient norm on
        f (``train/grad_share_*``; one extra backward pass per term), or with f frozen on the state adapter over its
        states (``policy_kwargs=dict(state_adapter=True)``); 0 never
    :param encoder_weights: pretrained weights of f (a :func:`~sb3_infonav.pretrain.save_encoder` file or a
        :class:`~sb3_infonav.pretrain.PretrainedEncoder`), loaded once at construction; with
        ``policy_kwargs=dict(freeze_encoder=True)`` f then stays fixed and encodes each distinct image once
    :param detach_recon_target: stop the gradient at f(x^gt_{t+1}): the reconstruction trains the imagination to
        reach the state of the true next view rather than f to meet the generated state (which would also
        reward collapsing f). False lets the gradient into f through the target as well.
    :param replay_size: labelled transitions kept for replay (0: none); see ``replay_steps``
    :param replay_steps: after each rollout's update, this many more gradient steps of the supervised terms alone
        (alpha E_1 + beta E_2 + gamma E_3 + visibility + goal set) on transitions drawn from the last ``replay_size``. Their
        oracle labels do not depend on the policy that visited the state, so they stay valid off-policy; the value
        and policy-gradient terms are not replayed. Needs a frozen f (``policy_kwargs=dict(freeze_encoder=True)``):
        the replay keeps f's states, not the images. A recurrent policy replays whole sequences of ``n_steps`` (an
        env's part of a rollout) from the state it started them in (:class:`~sb3_infonav.buffers.SequenceReplay`)
    :param replay_batch_size: transitions per replayed gradient step (a recurrent policy: ``replay_batch_size //
        n_steps`` sequences)
    :param autocast: ``"bfloat16"`` runs the policy's passes of training under :func:`torch.autocast`: those of the
        updates (the rollout's and the replayed ones, and so their backward pass) and the rollouts' acting passes, so
        that their matrix products are in bfloat16. The parameters, the optimizer, the loss terms, the rollout's
        values and log-probabilities and a frozen f's cached states stay in float32, and so does acting outside
        training (:meth:`predict`, validation, evaluation). It pays on a CPU with AMX or AVX-512 BF16
        (``benchmarks/bench_replay_step.py``, ``benchmarks/bench_train.py``) and costs on one without. None
        (default): float32 throughout
    :param ema_decay: keep an exponential moving average of the policy's parameters, updated after every optimizer
        step (w_avg <- decay w_avg + (1 - decay) w), and act with it in :meth:`predict`, validation, evaluation and
        export; the rollouts keep acting with the trained parameters. Against the noise of the last updates; saved
        with the model as ``ema_policy``. None (default): no average
    :param max_grad_norm: gradient clipping
    :param rms_prop_eps: RMSprop epsilon
    :param use_rms_prop: RMSprop (alpha 0.99), as the paper; False uses Adam
    :param rollout_buffer_class: an :class:`~sb3_infonav.buffers.InfoNavRolloutBuffer` subclass (the default)
    :param policy_kwargs: policy kwargs, e.g. an ablation of :data:`~sb3_infonav.policies.ABLATIONS` (copied, never modified)
    :param kwargs: the remaining :class:`~stable_baselines3.A2C` kwargs (``policy_kwargs``, ``tensorboard_log``,
        ``seed``, ``device``, ``verbose``, ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MultiInputPolicy": MultiInputPolicy,
        "InfoNavPolicy": InfoNavPolicy,
        "TDA3CPolicy": TDA3CPolicy,
        "GatedLSTMPolicy": GatedLSTMPolicy,
    }
    policy: InfoNavPolicy | TDA3CPolicy | GatedLSTMPolicy  # type: ignore[assignment]
    rollout_buffer: InfoNavRolloutBuffer

    def __init__(
        self,
        policy: str | type[InfoNavPolicy] | type[TDA3CPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-4,
        n_steps: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 1.0,
        ce_coef: float = 1.0,
        recon_coef: float = 0.01,
        kl_coef: float = 1e-4,
        vf_coef: float = 0.5,
        pg_coef: float = 0.0,
        ent_coef: float = 0.0,
        visibility_coef: float = 0.0,
        goal_set_coef: float = 0.0,
        prior_ce_coef: float = 0.0,
        forecast_coef: float = 0.0,
        ce_target: str = "shortest_actions",
        loss_reduction: str = "mean",
        grad_share_interval: int = 100,
        encoder_weights: Any = None,
        detach_recon_target: bool = True,
        replay_size: int = 0,
        replay_steps: int = 0,
        replay_batch_size: int = 256,
        autocast: str | None = None,
        ema_decay: float | None = None,
        max_grad_norm: float = 0.5,
        rms_prop_eps: float = 1e-5,
        use_rms_prop: bool = True,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        self.ce_coef, self.recon_coef, self.kl_coef, self.pg_coef = ce_coef, recon_coef, kl_coef, pg_coef
        if ce_target not in ("shortest_actions", "oracle_action"):
            raise ValueError(f"ce_target must be 'shortest_actions' or 'oracle_action', got {ce_target!r}")
        if loss_reduction not in ("mean", "sum"):
            raise ValueError(f"loss_reduction must be 'mean' or 'sum', got {loss_reduction!r}")
        self.ce_target, self.loss_reduction, self.grad_share_interval = ce_target, loss_reduction, int(grad_share_interval)
        self.visibility_coef, self.goal_set_coef, self.prior_ce_coef = visibility_coef, goal_set_coef, prior_ce_coef
        self.forecast_coef = forecast_coef
        self.detach_recon_target = detach_recon_target
        if replay_steps < 0 or replay_size < 0 or replay_batch_size < 1:
            raise ValueError(
                f"replay_steps and replay_size must be >= 0 and replay_batch_size >= 1, "
                f"got {replay_steps}, {replay_size}, {replay_batch_size}"
            )
        if replay_steps and not replay_size:
            raise ValueError(f"replay_steps={replay_steps} needs replay_size > 0 (transitions kept to replay)")
        self.replay_size, self.replay_steps, self.replay_batch_size = (
            int(replay_size),
            int(replay_steps),
            int(replay_batch_size),
        )
        self.replay: LabelledReplay | None = None
        if autocast not in (None, "bfloat16"):
            raise ValueError(f"autocast must be None (float32) or 'bfloat16', got {autocast!r}")
        self.autocast = autocast
        if ema_decay is not None and not (isinstance(ema_decay, (int, float)) and 0.0 < ema_decay < 1.0):
            raise ValueError(f"ema_decay must be None or a number in (0, 1), got {ema_decay!r}")
        self.ema_decay = None if ema_decay is None else float(ema_decay)
        self.ema_policy: InfoNavPolicy | TDA3CPolicy | None = None
        # saved with the model, so that a later version can tell a file it cannot read (validation.check_model_file)
        self.sb3_infonav_version, self.sb3_infonav_format = _package_version(), SAVE_FORMAT
        #: where the model is saved when a loss term turns NaN or inf (None: the logger's folder, else the working one)
        self.nonfinite_checkpoint_dir: str | os.PathLike[str] | None = None
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            rms_prop_eps=rms_prop_eps,
            use_rms_prop=use_rms_prop,
            rollout_buffer_class=rollout_buffer_class,
            # a copy: A2C writes its optimizer into the dict (which may be a shared one such as TABLE_I's)
            policy_kwargs=dict(policy_kwargs or {}),
            _init_setup_model=False,
            **kwargs,
        )
        if _init_setup_model:
            self._setup_model()
            if encoder_weights is not None:
                # here and not in _setup_model: a saved model restores f from its own parameters, not from this file
                from sb3_infonav.pretrain import PretrainedEncoder, load_encoder, load_into

                pretrained = (
                    encoder_weights if isinstance(encoder_weights, PretrainedEncoder) else load_encoder(encoder_weights)
                )
                load_into(self.policy.features_extractor.f, pretrained, f"encoder_weights={encoder_weights}")
                self.policy.features_extractor.clear_cache()
                if self.ema_policy is not None:  # the average starts from the pretrained f too
                    self.ema_policy.load_state_dict(self.policy.state_dict())

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfInfoNavA2C],
        path: str | os.PathLike[str] | Any,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfInfoNavA2C:
        """:meth:`BaseAlgorithm.load`, after checking the file (complete, saved by this algorithm, in a format this
        version reads) without unpickling it; a state dict that does not fit the policy fails with a message."""
        saved_by = "an unknown version"
        if isinstance(path, (str, os.PathLike)):
            path = check_model_file(path, cls, "infonav_a2c")
            saved_by = f"sb3-infonav {read_model_file(path)[1].get('sb3_infonav_version', '0.1.0 or older')}"
        try:
            model = super().load(
                path,
                env=env,
                device=device,
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except (RuntimeError, KeyError) as e:
            # load_state_dict: the file's network is not the one this version builds from its saved kwargs
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ValueError(
                f"model file {path} was saved by {saved_by}, and its network does not fit this sb3-infonav "
                f"{_package_version()} ({first}); load it with the version that saved it"
            ) from None
        model.sb3_infonav_version, model.sb3_infonav_format = _package_version(), SAVE_FORMAT
        return model

    def save_replay_buffer(self, path: str | Path) -> None:
        """Save the labelled replay (``replay_size`` > 0) to ``path``, as SB3's off-policy algorithms save theirs: it
        is not part of the ``.zip``. :meth:`load_replay_buffer` gives it back to a loaded model."""
        if self.replay is None:
            raise ValueError("this model keeps no labelled replay (replay_steps=0): there is nothing to save")
        th.save(self.replay.state_dict(), path)

    def load_replay_buffer(self, path: str | Path) -> None:
        """Restore a replay saved by :meth:`save_replay_buffer` into this model's (same size and feature layout)."""
        if self.replay is None:
            raise ValueError(f"this model keeps no labelled replay (replay_steps=0): {path} cannot be loaded into it")
        self.replay.load_state_dict(th.load(path, map_location="cpu", weights_only=True), source=str(path))

    def _excluded_save_params(self) -> list[str]:
        # the replay is saved on its own (save_replay_buffer); a loaded model without it starts with an empty replay,
        # and replays once it holds replay_batch_size transitions again
        # a recurrent policy's states belong to the episodes under way: a loaded model starts new ones
        return [
            *super()._excluded_save_params(),
            "nonfinite_checkpoint_dir",
            "replay",
            "ema_policy",
            "_ema_pairs",
            "_lstm_state",
            "_rollout_state",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        return ([*state_dicts, "ema_policy"] if self.ema_policy is not None else state_dicts), tensors

    def predict(
        self,
        observation: Any,
        state: tuple[Any, ...] | None = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, tuple[Any, ...] | None]:
        """:meth:`BaseAlgorithm.predict`, with the averaged parameters when ``ema_decay`` is set (and the decoding rules
        set on ``model.policy``: its ``stop_threshold``, ``move_temperature`` and ``latent_mean``)."""
        policy = self.policy
        if self.ema_policy is not None:
            policy = self.ema_policy
            policy.stop_threshold, policy.move_temperature = self.policy.stop_threshold, self.policy.move_temperature
            if hasattr(policy, "latent_mean"):
                policy.latent_mean = self.policy.latent_mean
        return policy.predict(observation, state, episode_start, deterministic)

    def _setup_ema(self) -> None:
        """The averaged policy: a copy of the policy, without optimizer or gradients, sharing a frozen f's cache."""
        ema = copy.deepcopy(self.policy)
        del ema.optimizer
        ema.requires_grad_(False)
        ema.set_training_mode(False)
        extractor = self.policy.features_extractor
        if getattr(extractor, "frozen", False):  # the same f in both: encode each image once
            ema.features_extractor._state_cache = extractor._state_cache
        self.ema_policy = ema
        online = dict(self.policy.named_parameters())
        pairs = [(p, online[n]) for n, p in ema.named_parameters() if online[n].requires_grad]
        self._ema_pairs = ([p for p, _ in pairs], [q for _, q in pairs])  # (averaged, trained), made once

    def _update_ema(self) -> None:
        averaged, trained = self._ema_pairs
        with th.no_grad():
            th._foreach_lerp_(averaged, trained, 1.0 - self.ema_decay)

    @property
    def recurrent(self) -> bool:
        """Whether the policy keeps a state through an episode (:class:`~sb3_infonav.policies.GatedLSTMPolicy`)."""
        return bool(getattr(self.policy, "recurrent", False))

    @property
    def needs_oracle_labels(self) -> bool:
        """Whether a term of the loss reads a^gt_t or x^gt_{t+1}."""
        return bool(
            self.ce_coef
            or self.recon_coef
            or self.kl_coef
            or self.visibility_coef
            or self.goal_set_coef
            or self.prior_ce_coef
            or self.forecast_coef
        )

    def _setup_model(self) -> None:
        if self.rollout_buffer_class is None:
            self.rollout_buffer_class = InfoNavRolloutBuffer
        if not issubclass(self.rollout_buffer_class, InfoNavRolloutBuffer):
            raise TypeError(
                "InfoNavA2C stores oracle labels: rollout_buffer_class must subclass InfoNavRolloutBuffer, "
                f"got {self.rollout_buffer_class}"
            )
        super()._setup_model()
        if not hasattr(self.policy, "evaluate_labelled"):
            raise TypeError(
                "InfoNavA2C needs a policy with evaluate_labelled() (InfoNavPolicy, TDA3CPolicy), "
                f"got {type(self.policy).__name__}"
            )
        if getattr(self.policy.features_extractor, "features_fixed", False) and hasattr(self.policy, "act_on_features"):
            # a frozen f: the training pass reads the features the rollout computed, and f encodes only x^gt_{t+1}
            self.rollout_buffer.keep_features(self.policy.features_extractor.features_dim)
            self.rollout_buffer.reset()
        if self.goal_set_coef and not getattr(self.policy, "goal_set_head", False):
            raise ValueError(
                f"goal_set_coef={self.goal_set_coef} trains the policy's goal-set head, which it has not: "
                "pass policy_kwargs=dict(goal_set_head=True)"
            )
        has_prior = getattr(getattr(self.policy, "mlp_extractor", None), "prior", None) is not None
        if self.prior_ce_coef and not has_prior:
            raise ValueError(
                f"prior_ce_coef={self.prior_ce_coef} trains the controller on the conditional prior's s_{{t+1}}, which "
                f"{type(self.policy).__name__} has not: use InfoNavPolicy with prior='conditional', or set prior_ce_coef=0"
            )
        if self.forecast_coef and not has_prior:
            raise ValueError(
                f"forecast_coef={self.forecast_coef} trains the conditional prior p(z | x_t, a) as a forward model, which "
                f"{type(self.policy).__name__} has not: use InfoNavPolicy with prior='conditional', or set forecast_coef=0"
            )
        self._lstm_state: tuple[th.Tensor, th.Tensor] | None = None  # each env's state after its last step
        self._rollout_state: tuple[th.Tensor, th.Tensor] | None = None  # ... at the current rollout's start
        if self.replay_steps:
            extractor = self.policy.features_extractor
            if not getattr(extractor, "frozen", False):
                raise ValueError(
                    "replay_steps > 0 replays f's states, which a trained f would make stale: "
                    "freeze f with policy_kwargs=dict(freeze_encoder=True) (after pretrain_encoder), or set replay_steps=0"
                )
            state_dim = extractor.state_dim if self.recon_coef else None
            forecast_dim = extractor.state_dim if self.forecast_coef else None
            if self.recurrent:  # whole rollouts of an env, each with the state it started in
                hidden = self.policy.lstm_hidden_size  # type: ignore[attr-defined]
                self.replay = SequenceReplay(self.replay_size, extractor.features_dim, self.n_steps, hidden, self.device)
            else:
                self.replay = LabelledReplay(self.replay_size, extractor.features_dim, state_dim, self.device, forecast_dim)
        if self.ema_decay is not None:
            self._setup_ema()

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """Collect a rollout as :meth:`OnPolicyAlgorithm.collect_rollouts` does, storing each step's oracle labels
        with the observation the action was taken in.

        Copied from the base method because it offers no seam between ``env.step`` and ``rollout_buffer.add``
        to hand the infos to the buffer (sb3-contrib's MaskablePPO copies it for its masks the same way);
        the gSDE and Box-action branches are left out, the policies act in Discrete(7).
        """
        assert isinstance(rollout_buffer, InfoNavRolloutBuffer)
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)

        n_steps = 0
        rollout_buffer.reset()
        keep_features = rollout_buffer.features is not None
        recurrent = self.recurrent
        if recurrent:  # the state each env starts the rollout in, from which train() unrolls it
            if self._lstm_state is None or self._lstm_state[0].shape[0] != env.num_envs:
                self._lstm_state = self.policy.initial_state(env.num_envs)  # type: ignore[operator]
            self._rollout_state = (self._lstm_state[0].clone(), self._lstm_state[1].clone())
        callback.on_rollout_start()

        # one autocast context for the whole rollout: the parameters do not change within it, and autocast keeps their
        # bfloat16 casts until its outermost context ends, so they are cast once a rollout rather than once a step
        with self._autocast():
            while n_steps < n_rollout_steps:
                with th.no_grad():
                    obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[arg-type]
                    features = self.policy.extract_features(obs_tensor) if keep_features or recurrent else None  # type: ignore[arg-type]
                    if recurrent:
                        starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                        actions, values, log_probs, state = self.policy.act_recurrent(features, self._lstm_state, starts)  # type: ignore[operator]
                        self._lstm_state = (state[0].float(), state[1].float())
                    elif features is None:
                        actions, values, log_probs = self.policy(obs_tensor)
                    else:  # what policy(obs_tensor) computes, keeping the features for the training pass
                        actions, values, log_probs = self.policy.act_on_features(features)  # type: ignore[operator]
                values, log_probs = values.float(), log_probs.float()
                actions = actions.cpu().numpy()

                new_obs, rewards, dones, infos = env.step(actions)
                if self.needs_oracle_labels:
                    self._check_oracle_labels(env, infos, forecast=bool(self.forecast_coef))

                self.num_timesteps += env.num_envs

                with self._autocast(enabled=False):  # validation, checkpoints and logging see the float32 model
                    callback.update_locals(locals())
                    if not callback.on_step():
                        return False

                self._update_info_buffer(infos, dones)
                n_steps += 1

                if isinstance(self.action_space, spaces.Discrete):
                    actions = actions.reshape(-1, 1)

                # bootstrap truncated episodes with the value of their last observation (SB3 GH#633)
                for idx, done in enumerate(dones):
                    if (
                        done
                        and infos[idx].get("terminal_observation") is not None
                        and infos[idx].get("TimeLimit.truncated", False)
                    ):
                        terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                        with th.no_grad():
                            terminal_value = self._predict_values(terminal_obs, idx)[0].float()  # type: ignore[arg-type]
                        rewards[idx] += self.gamma * terminal_value

                # the infos of step(a_t) label s_t, i.e. self._last_obs (GraphNavEnv: "the label belongs to the state
                # in which the agent acted"), also on a terminal step, where new_obs is already the next episode's
                rollout_buffer.add(
                    self._last_obs,  # type: ignore[arg-type]
                    actions,
                    rewards,
                    self._last_episode_starts,  # type: ignore[arg-type]
                    values,
                    log_probs,
                    infos=infos,
                    features=features if keep_features else None,
                )
                self._last_obs = new_obs  # type: ignore[assignment]
                self._last_episode_starts = dones

            with th.no_grad():
                values = self._predict_values(obs_as_tensor(new_obs, self.device)).float()  # type: ignore[arg-type]

        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _predict_values(self, obs: Any, env_index: int | None = None) -> th.Tensor:
        """v of observations; a recurrent policy steps on from the state of each env (of ``env_index`` alone if given)
        after its last step, without keeping the step."""
        if not self.recurrent:
            return self.policy.predict_values(obs)
        assert self._lstm_state is not None
        h, c = self._lstm_state
        if env_index is not None:
            h, c = h[env_index : env_index + 1], c[env_index : env_index + 1]
        starts = h.new_zeros(h.shape[0])  # the observation continues the episode of that state
        return self.policy.value_recurrent(self.policy.extract_features(obs), (h, c), starts)  # type: ignore[operator]

    @staticmethod
    def _check_oracle_labels(env: VecEnv, infos: list[dict[str, Any]], forecast: bool = False) -> None:
        for i, info in enumerate(infos):
            if forecast and "forecast_action" not in info:
                raise KeyError(
                    f"forecast_coef > 0 trains the prior on info['forecast_action'] and info['forecast_next_view'], which "
                    f"the step info of env {i} lacks (its keys: {sorted(info)}): make the env with "
                    f"env_kwargs=dict(forecast_labels=True), or set forecast_coef=0. {_describe_env(env)}"
                )
            missing = [k for k in ORACLE_KEYS if k not in info]
            if missing:
                raise KeyError(
                    f"the step info of env {i} has no {missing[0]!r} (its keys: {sorted(info)}). "
                    f"InfoNavA2C trains on the oracle labels {list(ORACLE_KEYS)} that GraphNavEnv puts in every step info; "
                    f"{_describe_env(env)}. "
                    "A wrapper that returns a new info dict drops them: pass them through, or train without labels by setting "
                    "ce_coef=recon_coef=kl_coef=0."
                )

    def loss_terms(self, batch: InfoNavRolloutBufferSamples) -> LossTerms:
        """The unweighted loss terms on a rollout batch (one pass of the policy, one batched pass of f).

        :param batch: samples of an :class:`~sb3_infonav.buffers.InfoNavRolloutBuffer`
        """
        actions = batch.actions.long().flatten()
        a_gt = batch.oracle_actions.long()
        with self._autocast():
            if self.recurrent:  # the rollout in order, unrolled from each env's state at its start
                assert self._rollout_state is not None and batch.episode_starts is not None
                out = self.policy.evaluate_sequences(  # type: ignore[operator]
                    batch.observations, actions, batch.episode_starts, self._rollout_state, features=batch.features
                )
            else:
                out = self.policy.evaluate_labelled(
                    batch.observations,
                    actions,
                    a_gt,
                    batch.oracle_next_views if self.recon_coef else None,
                    detach_target=self.detach_recon_target,
                    features=batch.features,
                    act_on_prior=bool(self.prior_ce_coef),
                )
        out = out.float() if self.autocast else out
        values = out.values.flatten()
        supervised = self.supervised_terms(out, batch, self._forecast_states(batch.forecast_next_views))

        # L_v with the n-step returns of the rollout (gae_lambda = 1)
        value_loss = F.mse_loss(batch.returns, values)
        advantages = batch.advantages
        if self.normalize_advantage:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        policy_loss = -(advantages * out.log_prob).mean()
        entropy_loss = -out.entropy.mean()
        return LossTerms(value_loss=value_loss, policy_loss=policy_loss, entropy_loss=entropy_loss, **supervised)

    def supervised_terms(
        self,
        out: LabelledEvaluation,
        labels: InfoNavRolloutBufferSamples | LabelledReplaySamples,
        forecast_states: th.Tensor | None = None,
    ) -> dict[str, th.Tensor]:
        """The terms that read the oracle labels (E_1, E_2, E_3, goal visibility, goal set, the prior's forecast) and the
        oracle accuracy.

        :param out: the policy's pass over the labelled states
        :param labels: their ``oracle_actions``, ``oracle_shortest_actions``, ``goal_in_views`` and ``goal_set_in_views``
            (and ``forecast_actions``)
        :param forecast_states: f(x^f_{t+1}) of the views ``labels.forecast_actions`` lead to, with ``forecast_coef``
        """
        a_gt = labels.oracle_actions.long()
        labelled = (a_gt >= 0).float()  # -1: the goal is unreachable from that state

        # E_1: predictive control, -log pi(A* | f(x_t), s_{t+1}, a_{t-1}) for the set A* of shortest first actions
        # (its lowest id alone with ce_target="oracle_action")
        n_actions = out.logits.shape[1]
        shortest = (labels.oracle_shortest_actions.long().unsqueeze(1) >> th.arange(n_actions, device=a_gt.device)) & 1
        shortest = shortest.bool() & (labelled.unsqueeze(1) > 0)
        if self.ce_target == "shortest_actions":
            target = shortest | F.one_hot(a_gt.clamp(min=0), n_actions).bool()  # never an empty set where labelled
        else:
            target = F.one_hot(a_gt.clamp(min=0), n_actions).bool()

        def cross_entropy(logits: th.Tensor) -> th.Tensor:
            log_pi = F.log_softmax(logits, dim=1)
            return _masked_mean(-th.logsumexp(log_pi.masked_fill(~target, float("-inf")), dim=1), labelled)

        ce_loss = cross_entropy(out.logits)  # finite everywhere: the target set is never empty
        # the same, acting on the prior's s_{t+1} (prior_ce_coef)
        prior_ce_loss = out.logits.new_zeros(()) if out.prior_logits is None else cross_entropy(out.prior_logits)
        greedy = out.logits.argmax(dim=1)
        hit = shortest.gather(1, greedy.unsqueeze(1)).squeeze(1) | (greedy == a_gt)
        # in float64, so that 270 of 300 reads 0.9 and not 0.8999999762 (a threshold at 0.9 must hold there)
        oracle_accuracy = _masked_mean(hit.double(), labelled.double()).detach()

        reduce = (lambda x: x.mean(dim=1)) if self.loss_reduction == "mean" else (lambda x: x.sum(dim=1))
        zero = out.logits.new_zeros(())
        recon_loss = kl_loss = zero
        imagination = out.imagination
        if imagination is not None:
            if out.target_state is not None:
                # E_2: ||s_{t+1} - f(x^gt_{t+1})||^2 for the posterior's s_{t+1} and, as in the authors' code, for the
                # prior's (the generator is shared, so p(z | x_t, a^gt_t) learns the action-conditioned dynamics)
                sq_err = reduce((imagination.next_state - out.target_state).pow(2))
                if imagination.prior_next_state is not None:
                    sq_err = sq_err + reduce((imagination.prior_next_state - out.target_state).pow(2))
                recon_loss = _masked_mean(sq_err, labelled)
            if imagination.posterior is not None and imagination.prior is not None:
                # E_3: KL(q(z | x_t, g) || p(z | f(x_t), a^gt_t)), closed form in the log-variances
                kl_loss = _masked_mean(reduce(gaussian_kl(*imagination.posterior, *imagination.prior)), labelled)
        forecast_loss = zero
        a_f = getattr(labels, "forecast_actions", None)
        if self.forecast_coef and forecast_states is not None and a_f is not None and out.features is not None:
            # ||G(z^f) - f(x^f_{t+1})||^2, z^f ~ p(z | x_t, a^f_t): what a random unblocked movement shows, turns included
            a_f = a_f.long()
            forecast = self.policy.mlp_extractor.forecast(out.features, a_f.clamp(min=0))  # type: ignore[operator]
            forecast_states = self.policy.mlp_extractor.target_state(forecast_states)  # type: ignore[operator]
            forecast_loss = _masked_mean(reduce((forecast - forecast_states).pow(2)), (a_f >= 0).float())

        # auxiliary: is the goal visible in view k (bit k of goal_in_views), would a stop facing view k succeed (bit k
        # of goal_set_in_views); -1 where the env gives no label
        visibility_loss = _per_view_bce(out.goal_logits, labels.goal_in_views, zero)
        goal_set_loss = _per_view_bce(out.goal_set_logits, labels.goal_set_in_views, zero)
        return dict(
            ce_loss=ce_loss,
            recon_loss=recon_loss,
            kl_loss=kl_loss,
            prior_ce_loss=prior_ce_loss,
            forecast_loss=forecast_loss,
            visibility_loss=visibility_loss,
            goal_set_loss=goal_set_loss,
            oracle_accuracy=oracle_accuracy,
        )

    def weighted_terms(self, terms: LossTerms | dict[str, th.Tensor]) -> dict[str, th.Tensor]:
        """The terms of L among ``terms`` (a :class:`LossTerms`, or some of them by name) that their weights switch
        on, each times its weight (the advantages cannot enter with pg_coef 0)."""
        terms = terms if isinstance(terms, dict) else vars(terms)
        weights = {
            "ce_loss": self.ce_coef,
            "recon_loss": self.recon_coef,
            "kl_loss": self.kl_coef,
            "value_loss": self.vf_coef,
            "policy_loss": self.pg_coef,
            "entropy_loss": self.ent_coef,
            "visibility_loss": self.visibility_coef,
            "goal_set_loss": self.goal_set_coef,
            "prior_ce_loss": self.prior_ce_coef,
            "forecast_loss": self.forecast_coef,
        }
        return {name: w * terms[name] for name, w in weights.items() if w and name in terms}

    def gradient_step(self, batch: InfoNavRolloutBufferSamples) -> tuple[LossTerms, th.Tensor]:
        """One optimizer step of L = alpha E_1 + beta E_2 + gamma E_3 + omega L_v (+ pg, entropy) on ``batch``."""
        terms = self.loss_terms(batch)
        weighted = self.weighted_terms(terms)
        if self.grad_share_interval and self._n_updates % self.grad_share_interval == 0:
            self._log_grad_shares(weighted)
        return terms, self._optimize(weighted)

    def replay_step(self) -> dict[str, th.Tensor]:
        """One gradient step of the supervised terms on ``replay_batch_size`` replayed transitions."""
        assert self.replay is not None
        if isinstance(self.replay, SequenceReplay):  # replay_batch_size steps in whole sequences, from their stored states
            replayed = self.replay.sample_sequences(max(1, self.replay_batch_size // self.replay.seq_len))
            sample = replayed.samples
            with self._autocast():
                out = self.policy.evaluate_sequences(  # type: ignore[operator]
                    None, sample.oracle_actions.clamp(min=0), replayed.episode_starts, replayed.initial_state, sample.features
                )
            terms = self.supervised_terms(out.float() if self.autocast else out, sample)
            self._optimize(self.weighted_terms(terms))
            return terms
        sample = self.replay.sample(self.replay_batch_size)
        a_gt = sample.oracle_actions
        with self._autocast():
            out = self.policy.evaluate_features(
                sample.features, a_gt.clamp(min=0), a_gt, sample.target_states, act_on_prior=bool(self.prior_ce_coef)
            )
        terms = self.supervised_terms(out.float() if self.autocast else out, sample, sample.forecast_states)
        self._optimize(self.weighted_terms(terms))
        return terms

    def _forecast_states(self, views: th.Tensor | None) -> th.Tensor | None:
        """f(x^f_{t+1}) of the stored forecast views (a fixed target, as f(x^gt_{t+1})), with ``forecast_coef``."""
        if not self.forecast_coef or views is None:
            return None
        with th.no_grad():
            return self.policy.features_extractor.encode_images(self.policy._preprocess_image(views))  # type: ignore[operator]

    def _autocast(self, enabled: bool = True) -> th.autocast | contextlib.nullcontext[None]:
        """The context of a training pass of the policy: bfloat16 autocast, or nothing (see ``autocast``); the loss
        terms are computed outside it, in float32. ``enabled=False`` returns to float32 inside such a pass (its cached
        casts of the weights survive)."""
        if self.autocast is None:
            return contextlib.nullcontext()
        return th.autocast(self.device.type, dtype=th.bfloat16, enabled=enabled)

    def _optimize(self, weighted: dict[str, th.Tensor]) -> th.Tensor:
        """Sum the weighted terms, and take one clipped optimizer step on the sum (stopping on a non-finite one)."""
        loss = th.stack(list(weighted.values())).sum()
        if not th.isfinite(loss):
            name = next((n for n, t in weighted.items() if not th.isfinite(t)), "loss")
            self._stop_nonfinite(name, weighted.get(name, loss).item())
        self.policy.optimizer.zero_grad()
        loss.backward()
        grad_norm = th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        if not th.isfinite(grad_norm):  # finite terms can still overflow in the backward pass
            self.policy.optimizer.zero_grad()
            self._stop_nonfinite("gradient", grad_norm.item())
        self.policy.optimizer.step()
        if self.ema_policy is not None:
            self._update_ema()
        return loss

    def _stop_nonfinite(self, term: str, value: float) -> None:
        """Save the model as it is before this update (still finite) and stop training, naming the step and the term."""
        folder = Path(self.nonfinite_checkpoint_dir or self.logger.get_dir() or ".")
        checkpoint: Path | None = folder / f"nonfinite_{self.num_timesteps}_steps.zip"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            self.save(checkpoint)
        except Exception:  # the error to report is the non-finite term, not a failed save
            checkpoint = None
        raise NonFiniteLossError(term, value, self.num_timesteps, self._n_updates, checkpoint)

    def _log_grad_shares(self, weighted: dict[str, th.Tensor]) -> None:
        """Each weighted term's gradient norm on f as a share of their sum, so that a swamped term is visible; with f
        frozen, on the state adapter over its states (``train/grad_norm_adapter_*``), if the policy has one."""
        params = [p for p in self.policy.features_extractor.parameters() if p.requires_grad]
        where = "f"
        adapter = getattr(self.policy.mlp_extractor, "adapter", None)
        if not params and adapter is not None:
            params, where = list(adapter.parameters()), "adapter"
        if not params:  # a frozen f takes no gradient
            return
        norms = {}
        for name, term in weighted.items():
            if not term.requires_grad:
                continue
            grads = th.autograd.grad(term, params, retain_graph=True, allow_unused=True)
            norms[name] = th.sqrt(sum((g.pow(2).sum() for g in grads if g is not None), th.zeros(()))).item()
        total = sum(norms.values()) or 1.0
        for name, norm in norms.items():
            self.logger.record(f"train/grad_share_{name.removesuffix('_loss')}", norm / total)
            self.logger.record(f"train/grad_norm_{where}_{name.removesuffix('_loss')}", norm)

    def train(self) -> None:
        """One gradient step on the rollout (see :meth:`gradient_step`)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        batches = [self.rollout_buffer.get_in_order()] if self.recurrent else self.rollout_buffer.get(batch_size=None)
        for batch in batches:
            terms, loss = self.gradient_step(batch)
        if self.replay is not None:
            self._replay(batch)

        self._n_updates += 1
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/explained_variance", explained_var)
        self.logger.record("train/loss", loss.item())
        for name in LossTerms.__dataclass_fields__:
            self.logger.record(f"train/{name}", getattr(terms, name).item())

    def _replay(self, batch: InfoNavRolloutBufferSamples) -> None:
        """Keep the rollout's labelled states (f is frozen: its states come from the cache), then replay."""
        assert self.replay is not None
        with th.no_grad():
            features, target_states = self.policy.encode_labelled(
                batch.observations, batch.oracle_next_views if self.recon_coef else None, batch.features
            )
        if isinstance(self.replay, SequenceReplay):
            assert batch.episode_starts is not None and self._rollout_state is not None
            self.replay.add_sequences(features, batch, batch.episode_starts, self._rollout_state)
        else:
            self.replay.add(features, target_states, batch, self._forecast_states(batch.forecast_next_views))
        if len(self.replay) < self.replay_batch_size:
            return
        for _ in range(self.replay_steps):
            terms = self.replay_step()
        self.logger.record("train/replay_ce_loss", terms["ce_loss"].item())
        self.logger.record("train/replay_oracle_accuracy", terms["oracle_accuracy"].item())


def _per_view_bce(logits: th.Tensor | None, bits: th.Tensor, zero: th.Tensor) -> th.Tensor:
    """Mean binary cross-entropy of (N, n_views) logits to bit k of each label bitmask, over the labelled rows (a
    label of -1 is unknown); ``zero`` without logits."""
    if logits is None:
        return zero
    known = bits.long() >= 0
    k = th.arange(logits.shape[1], device=logits.device)
    target = ((bits.long().clamp(min=0).unsqueeze(1) >> k) & 1).float()
    bce = F.binary_cross_entropy_with_logits(logits, target, reduction="none").mean(dim=1)
    return _masked_mean(bce, known.float())


def _package_version() -> str:
    return (Path(__file__).parent / "version.txt").read_text().strip()


def _describe_env(env: VecEnv) -> str:
    """The VecEnv wrapper chain and the gym wrapper chain of the first env, for error messages."""
    vec_chain = []
    venv: Any = env
    while isinstance(venv, VecEnvWrapper):
        vec_chain.append(type(venv).__name__)
        venv = venv.venv
    vec_chain.append(type(venv).__name__)
    try:
        env_chain = str(env.env_method("__str__", indices=[0])[0])
    except Exception:  # a VecEnv that cannot call methods of its envs
        env_chain = "unknown"
    return f"VecEnv: {' -> '.join(vec_chain)}; env 0: {env_chain}"


__all__ = ["TABLE_I", "InfoNavA2C", "LossTerms"]
