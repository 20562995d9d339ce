"""InfoNavA2C: A2C with the information-theoretic regularization of Wu et al. (RA-L 2021), Eq. 5 and L = L_p + omega L_v.

The loss of one update, each term computed once on the rollout batch:

    alpha * CE(pi(x_t, g), a^gt_t)                      predictive control (Eq. 5, first term)
  + beta  * ||s_{t+1} - f(x^gt_{t+1})||^2                reconstruction (second term)
  + gamma * KL(q(z | x_t, g) || p(z | f(x_t), a^gt_t))   (third term, closed form)
  + omega * (R_t - v(x_t, g))^2                          value (vf_coef)
  + pg_coef * A2C policy gradient + ent_coef * entropy   (0 in the paper; 1 and 0.01 give TD-A3C)

a^gt_t and x^gt_{t+1} are read from the step infos of the env (``oracle_action``, ``oracle_next_view``).
"""

from __future__ import annotations

from dataclasses import dataclass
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

from sb3_infonav.buffers import ORACLE_KEYS, InfoNavRolloutBuffer, InfoNavRolloutBufferSamples
from sb3_infonav.policies import ABLATIONS, InfoNavPolicy, MultiInputPolicy, TDA3CPolicy
from sb3_infonav.torch_layers import gaussian_kl

SelfInfoNavA2C = TypeVar("SelfInfoNavA2C", bound="InfoNavA2C")

# The Table I rows as InfoNavA2C kwargs (loss weights, policy, policy kwargs). Gated-LSTM-A3C(BC) is a recurrent
# policy (sb3-contrib) and Random needs no model; neither is a configuration of this class.
TABLE_I: dict[str, dict[str, Any]] = {
    **{row: {"policy": "MultiInputPolicy", "policy_kwargs": kwargs} for row, kwargs in ABLATIONS.items()},
    "Ours-NoVal": {"policy": "MultiInputPolicy", "vf_coef": 0.0},
    "TD-A3C": {"policy": "TDA3CPolicy", "ce_coef": 0.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 1.0, "ent_coef": 0.01},
    "TD-A3C(BC)": {"policy": "TDA3CPolicy", "ce_coef": 1.0, "recon_coef": 0.0, "kl_coef": 0.0, "pg_coef": 0.0},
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
    :param oracle_accuracy: share of labelled states where the most likely action is a^gt_t
    """

    ce_loss: th.Tensor
    recon_loss: th.Tensor
    kl_loss: th.Tensor
    value_loss: th.Tensor
    policy_loss: th.Tensor
    entropy_loss: th.Tensor
    oracle_accuracy: th.Tensor


class InfoNavA2C(A2C):
    """A2C whose loss adds the paper's regularization (alpha CE + beta reconstruction + gamma KL) to the value loss.

    Same constructor as :class:`~stable_baselines3.A2C` with the paper's defaults (RMSprop lr 1e-4, alpha 0.99,
    eps 1e-5, n_steps 10, gae_lambda 1.0, gamma 0.99, max_grad_norm 0.5), plus the weights below. With one class:
    the paper's objective (defaults), behavioural cloning (``ce_coef`` only), plain A2C (``pg_coef=1``, the
    supervised weights 0) and hybrids; see :data:`TABLE_I` for the paper's rows.

    :param policy: ``"MultiInputPolicy"`` (= :class:`~sb3_infonav.policies.InfoNavPolicy`), ``"TDA3CPolicy"``, or a class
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
    :param detach_recon_target: stop the gradient at f(x^gt_{t+1}): the reconstruction trains the imagination to
        reach the state of the true next view rather than f to meet the generated state (which would also
        reward collapsing f). False lets the gradient into f through the target as well.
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
    }
    policy: InfoNavPolicy | TDA3CPolicy  # type: ignore[assignment]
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
        detach_recon_target: bool = True,
        max_grad_norm: float = 0.5,
        rms_prop_eps: float = 1e-5,
        use_rms_prop: bool = True,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        self.ce_coef, self.recon_coef, self.kl_coef, self.pg_coef = ce_coef, recon_coef, kl_coef, pg_coef
        self.detach_recon_target = detach_recon_target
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

    @property
    def needs_oracle_labels(self) -> bool:
        """Whether a term of the loss reads a^gt_t or x^gt_{t+1}."""
        return bool(self.ce_coef or self.recon_coef or self.kl_coef)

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
        callback.on_rollout_start()

        while n_steps < n_rollout_steps:
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[arg-type]
                actions, values, log_probs = self.policy(obs_tensor)
            actions = actions.cpu().numpy()

            new_obs, rewards, dones, infos = env.step(actions)
            if self.needs_oracle_labels:
                self._check_oracle_labels(env, infos)

            self.num_timesteps += env.num_envs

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
                        terminal_value = self.policy.predict_values(terminal_obs)[0]  # type: ignore[arg-type]
                    rewards[idx] += self.gamma * terminal_value

            # the infos of step(a_t) label s_t, i.e. self._last_obs (GraphNavEnv: "the label belongs to the state
            # in which the agent acted"), also on a terminal step, where new_obs is already the next episode's
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, values, log_probs, infos=infos)  # type: ignore[arg-type]
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones

        with th.no_grad():
            values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))  # type: ignore[arg-type]

        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    @staticmethod
    def _check_oracle_labels(env: VecEnv, infos: list[dict[str, Any]]) -> None:
        for i, info in enumerate(infos):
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
        labelled = (a_gt >= 0).float()  # -1: the goal is unreachable from that state
        out = self.policy.evaluate_labelled(
            batch.observations,
            actions,
            a_gt,
            batch.oracle_next_views if self.recon_coef else None,
            detach_target=self.detach_recon_target,
        )
        values = out.values.flatten()

        # E_1: predictive control, -log p(a^gt_t | f(x_t), s_{t+1}, a_{t-1})
        ce_loss = _masked_mean(F.cross_entropy(out.logits, a_gt.clamp(min=0), reduction="none"), labelled)
        oracle_accuracy = _masked_mean((out.logits.argmax(dim=1) == a_gt).float(), labelled).detach()

        zero = values.new_zeros(())
        recon_loss = kl_loss = zero
        imagination = out.imagination
        if imagination is not None:
            if out.target_state is not None:
                # E_2: ||s_{t+1} - f(x^gt_{t+1})||^2 for the posterior's s_{t+1} and, as in the authors' code, for the
                # prior's (the generator is shared, so p(z | x_t, a^gt_t) learns the action-conditioned dynamics)
                sq_err = (imagination.next_state - out.target_state).pow(2).sum(dim=1)
                if imagination.prior_next_state is not None:
                    sq_err = sq_err + (imagination.prior_next_state - out.target_state).pow(2).sum(dim=1)
                recon_loss = _masked_mean(sq_err, labelled)
            if imagination.posterior is not None and imagination.prior is not None:
                # E_3: KL(q(z | x_t, g) || p(z | f(x_t), a^gt_t)), closed form in the log-variances
                kl_loss = _masked_mean(gaussian_kl(*imagination.posterior, *imagination.prior), labelled)

        # L_v with the n-step returns of the rollout (gae_lambda = 1)
        value_loss = F.mse_loss(batch.returns, values)
        advantages = batch.advantages
        if self.normalize_advantage:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        policy_loss = -(advantages * out.log_prob).mean()
        entropy_loss = -out.entropy.mean()
        return LossTerms(ce_loss, recon_loss, kl_loss, value_loss, policy_loss, entropy_loss, oracle_accuracy)

    def train(self) -> None:
        """One gradient step on the rollout: L = alpha E_1 + beta E_2 + gamma E_3 + omega L_v (+ pg, entropy)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        for batch in self.rollout_buffer.get(batch_size=None):
            terms = self.loss_terms(batch)
            loss = self.ce_coef * terms.ce_loss + self.recon_coef * terms.recon_loss + self.kl_coef * terms.kl_loss
            loss = loss + self.vf_coef * terms.value_loss
            # only add the terms whose weight is set, so that e.g. the advantages cannot enter with pg_coef = 0
            if self.pg_coef:
                loss = loss + self.pg_coef * terms.policy_loss
            if self.ent_coef:
                loss = loss + self.ent_coef * terms.entropy_loss

            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        self._n_updates += 1
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/explained_variance", explained_var)
        self.logger.record("train/loss", loss.item())
        for name in ("ce_loss", "recon_loss", "kl_loss", "value_loss", "policy_loss", "entropy_loss", "oracle_accuracy"):
            self.logger.record(f"train/{name}", getattr(terms, name).item())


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
