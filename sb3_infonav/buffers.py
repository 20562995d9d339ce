"""Rollout buffer that stores the oracle labels with each transition, and images as uint8."""

from __future__ import annotations

from collections.abc import Generator, Sequence
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer
from stable_baselines3.common.type_aliases import TensorDict
from stable_baselines3.common.vec_env import VecNormalize

ORACLE_KEYS = ("oracle_action", "oracle_next_view")


class InfoNavRolloutBufferSamples(NamedTuple):
    observations: TensorDict
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    oracle_actions: th.Tensor  # a^gt_t, long, -1 where the oracle has no label
    oracle_next_views: th.Tensor  # x^gt_{t+1}, uint8, laid out like the observation's view_0
    oracle_shortest_actions: th.Tensor  # bitmask of every shortest first action, long (1 << a^gt_t without the info key)
    goal_in_views: th.Tensor  # bitmask of the views showing the goal object, long, -1 where the env does not say
    goal_set_in_views: th.Tensor  # bitmask of the views facing which a stop succeeds, long, -1 where the env does not say
    features: th.Tensor | None = None  # the extractor's features of the observations, where the buffer keeps them
    forecast_actions: th.Tensor | None = None  # a random unblocked movement a^f_t, long, -1 where the env gives none
    forecast_next_views: th.Tensor | None = None  # the view a^f_t leads to, uint8, laid out like view_0
    episode_starts: th.Tensor | None = None  # 1 where the step starts an episode (float), in the batches of get_in_order


class InfoNavRolloutBuffer(DictRolloutBuffer):
    """A :class:`~stable_baselines3.common.buffers.DictRolloutBuffer` that also stores, for each transition, the
    oracle action a^gt_t and the oracle next view x^gt_{t+1} of the state the action was taken in.

    Observations are kept in their space's dtype (uint8 images; older SB3 releases stored every key as float32,
    4x the memory), and the next view as uint8 in the observation's layout: the step infos are channel-last as
    the env writes them, while SB3's VecTransposeImage makes the observations channel-first.

    :param buffer_size: steps per env in a rollout
    :param observation_space: Dict observation space with a ``view_0`` image
    :param action_space: action space
    :param device: PyTorch device
    :param gae_lambda: GAE lambda (1.0: the n-step returns of the paper)
    :param gamma: discount factor
    :param n_envs: number of parallel envs
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict) or "view_0" not in observation_space.spaces:
            raise ValueError(
                f"InfoNavRolloutBuffer needs a Dict observation space with a view_0 image, got {observation_space}"
            )
        self.features_dim: int | None = None  # set by keep_features
        self.view_shape = tuple(observation_space["view_0"].shape)  # type: ignore[arg-type]
        c, h, w = self.view_shape
        self._channel_last_shape = (h, w, c)
        super().__init__(
            buffer_size, observation_space, action_space, device, gae_lambda=gae_lambda, gamma=gamma, n_envs=n_envs
        )

    def reset(self) -> None:
        super().reset()
        for key, obs in self.observations.items():
            dtype = self.observation_space[key].dtype
            if obs.dtype != dtype:  # older SB3 releases allocated float32 for every key
                self.observations[key] = np.zeros(obs.shape, dtype=dtype)
        self.oracle_actions = np.full((self.buffer_size, self.n_envs), -1, dtype=np.int64)
        self.oracle_shortest_actions = np.zeros((self.buffer_size, self.n_envs), dtype=np.int64)
        self.goal_in_views = np.full((self.buffer_size, self.n_envs), -1, dtype=np.int64)
        self.goal_set_in_views = np.full((self.buffer_size, self.n_envs), -1, dtype=np.int64)
        self.oracle_next_views = np.zeros((self.buffer_size, self.n_envs, *self.view_shape), dtype=np.uint8)
        # the forecast labels (GraphNavEnv(forecast_labels=True)), allocated at the first step that has them
        self.forecast_actions: np.ndarray | None = None
        self.forecast_next_views: np.ndarray | None = None
        dim = self.features_dim
        self.features = None if dim is None else np.zeros((self.buffer_size, self.n_envs, dim), dtype=np.float32)

    def keep_features(self, features_dim: int | None) -> None:
        """Also store each observation's features (float32, ``features_dim`` of them; None: store none), for a
        policy whose features do not change within a rollout: the training pass then reads them instead of encoding
        the observations again. Takes effect at the next :meth:`reset`."""
        if features_dim is not None and features_dim < 1:
            raise ValueError(f"features_dim must be a positive size or None, got {features_dim}")
        self.features_dim = features_dim

    def add(
        self,
        *args: Any,
        infos: Sequence[dict[str, Any]] | None = None,
        features: th.Tensor | None = None,
        **kwargs: Any,
    ) -> None:
        """Store a transition and, from the step infos, the oracle labels of the state it was taken in.

        :param args: as for :meth:`DictRolloutBuffer.add` (obs, action, reward, episode_start, value, log_prob)
        :param infos: the infos of the step; an env whose info lacks the labels leaves a^gt_t = -1 (masked)
        :param features: the observations' features, (n_envs, features_dim), where the buffer keeps them
        :param kwargs: as for :meth:`DictRolloutBuffer.add`
        """
        if self.features is not None:
            if features is None:
                raise ValueError(
                    f"this buffer keeps the observations' features (keep_features({self.features_dim})): pass features="
                )
            self.features[self.pos] = features.detach().cpu().numpy()
        if infos is not None:
            for i, info in enumerate(infos):
                label = info.get("oracle_action")
                self.oracle_actions[self.pos, i] = -1 if label is None else int(label)
                shortest = info.get("oracle_shortest_actions")
                if shortest is None:  # an env that reports one label: the set of that label alone
                    shortest = 0 if label is None or label < 0 else 1 << int(label)
                self.oracle_shortest_actions[self.pos, i] = shortest
                self.goal_in_views[self.pos, i] = info.get("goal_in_views", -1)
                self.goal_set_in_views[self.pos, i] = info.get("goal_set_in_views", -1)
                view = info.get("oracle_next_view")
                if view is not None:
                    np.copyto(self.oracle_next_views[self.pos, i], self._as_observation_layout(np.asarray(view)))
                if "forecast_action" in info:
                    if self.forecast_actions is None:
                        self.forecast_actions = np.full((self.buffer_size, self.n_envs), -1, dtype=np.int64)
                        self.forecast_next_views = np.zeros_like(self.oracle_next_views)
                    self.forecast_actions[self.pos, i] = int(info["forecast_action"])
                    forecast_view = self._as_observation_layout(np.asarray(info["forecast_next_view"]), "forecast_next_view")
                    np.copyto(self.forecast_next_views[self.pos, i], forecast_view)  # type: ignore[index]
        super().add(*args, **kwargs)

    def _as_observation_layout(self, view: np.ndarray, key: str = "oracle_next_view") -> np.ndarray:
        # infos are channel-last (the env contract); a view of the exact stored shape is taken as it is,
        # which only matters for images with H == W == C
        if view.shape == self._channel_last_shape:
            return view.transpose(2, 0, 1)
        if view.shape == self.view_shape:
            return view
        raise ValueError(
            f"info[{key!r}] has shape {view.shape}; expected {self._channel_last_shape} (channel-last, "
            f"like the env's view_0) or {self.view_shape} (like the stored observations)"
        )

    def get(self, batch_size: int | None = None) -> Generator[InfoNavRolloutBufferSamples, None, None]:  # type: ignore[override]
        self._flatten_labels()
        yield from super().get(batch_size)  # type: ignore[misc]

    def get_in_order(self) -> InfoNavRolloutBufferSamples:
        """The whole rollout as one batch, env by env and in time within an env (``get`` shuffles), with
        ``episode_starts``: the sequences a recurrent policy is trained on."""
        self._flatten_labels()
        batches = super().get(1)  # the base generator flattens its arrays on its first step; its batch is not used
        next(batches)
        batches.close()
        n = self.buffer_size * self.n_envs
        starts = self.episode_starts.swapaxes(0, 1).reshape(n).astype(np.float32)
        return self._get_samples(np.arange(n))._replace(episode_starts=self.to_torch(starts))

    def _flatten_labels(self) -> None:
        if not self.generator_ready:  # the base generator flattens its own arrays on its first step
            self.oracle_actions = self.swap_and_flatten(self.oracle_actions)
            self.oracle_shortest_actions = self.swap_and_flatten(self.oracle_shortest_actions)
            self.goal_in_views = self.swap_and_flatten(self.goal_in_views)
            self.goal_set_in_views = self.swap_and_flatten(self.goal_set_in_views)
            self.oracle_next_views = self.swap_and_flatten(self.oracle_next_views)
            if self.features is not None:
                self.features = self.swap_and_flatten(self.features)
            if self.forecast_actions is not None:
                self.forecast_actions = self.swap_and_flatten(self.forecast_actions)
                self.forecast_next_views = self.swap_and_flatten(self.forecast_next_views)  # type: ignore[arg-type]

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> InfoNavRolloutBufferSamples:  # type: ignore[override]
        return InfoNavRolloutBufferSamples(
            *super()._get_samples(batch_inds, env),
            oracle_actions=self.to_torch(self.oracle_actions[batch_inds].flatten()),
            oracle_next_views=self.to_torch(self.oracle_next_views[batch_inds]),
            oracle_shortest_actions=self.to_torch(self.oracle_shortest_actions[batch_inds].flatten()),
            goal_in_views=self.to_torch(self.goal_in_views[batch_inds].flatten()),
            goal_set_in_views=self.to_torch(self.goal_set_in_views[batch_inds].flatten()),
            features=None if self.features is None else self.to_torch(self.features[batch_inds]),
            forecast_actions=None
            if self.forecast_actions is None
            else self.to_torch(self.forecast_actions[batch_inds].flatten()),
            forecast_next_views=None
            if self.forecast_next_views is None
            else self.to_torch(self.forecast_next_views[batch_inds]),
        )

    @property
    def bytes_per_transition(self) -> float:
        """Memory of the stored arrays divided by the number of transitions a rollout holds."""
        return rollout_bytes_per_transition(self)


def rollout_bytes_per_transition(buffer: Any) -> float:
    """Bytes of all numpy arrays a rollout buffer holds, per transition (works for SB3's buffers too)."""
    total = 0
    for value in vars(buffer).values():
        arrays = value.values() if isinstance(value, dict) else [value]
        total += sum(a.nbytes for a in arrays if isinstance(a, np.ndarray))
    return total / (buffer.buffer_size * buffer.n_envs)


class LabelledReplaySamples(NamedTuple):
    features: th.Tensor  # f's features of x_t, as InfoNavExtractor gives them
    target_states: th.Tensor | None  # f(x^gt_{t+1}); None when the replay keeps none
    oracle_actions: th.Tensor
    oracle_shortest_actions: th.Tensor
    goal_in_views: th.Tensor
    goal_set_in_views: th.Tensor
    forecast_actions: th.Tensor | None = None  # a^f_t; None when the replay keeps no forecast labels
    forecast_states: th.Tensor | None = None  # f(x^f_{t+1})


#: the oracle labels a replayed transition keeps beside its features
_LABEL_KEYS = ("oracle_actions", "oracle_shortest_actions", "goal_in_views", "goal_set_in_views")
#: the forecast labels, where the replay keeps them
_FORECAST_KEYS = ("forecast_actions", "forecast_states")


class LabelledReplay:
    """The last ``size`` labelled transitions, kept as the states of a frozen f: the supervised terms (the cross-entropy
    to the shortest actions, the reconstruction, the KL, goal visibility, the goal set) read only the state and its
    oracle labels, which do not depend on the policy that visited the state, so they stay valid off-policy (DAgger's
    aggregated data).

    :param size: transitions kept (the oldest are overwritten)
    :param feature_dim: size of the extractor's features
    :param state_dim: size of f(x^gt_{t+1}); None keeps no reconstruction targets
    :param device: where the arrays live (the policy's device)
    :param forecast_dim: size of f(x^f_{t+1}), to keep the forecast labels a^f_t and f(x^f_{t+1}); None keeps none
    """

    def __init__(
        self,
        size: int,
        feature_dim: int,
        state_dim: int | None,
        device: th.device | str = "cpu",
        forecast_dim: int | None = None,
    ) -> None:
        if size < 1:
            raise ValueError(f"a replay keeps at least one transition, got size={size}")
        self.size, self.pos, self.full = int(size), 0, False
        self.features = th.zeros((size, feature_dim), device=device)
        self.target_states = None if state_dim is None else th.zeros((size, state_dim), device=device)
        self.oracle_actions = th.full((size,), -1, dtype=th.long, device=device)
        self.oracle_shortest_actions = th.zeros((size,), dtype=th.long, device=device)
        self.goal_in_views = th.full((size,), -1, dtype=th.long, device=device)
        self.goal_set_in_views = th.full((size,), -1, dtype=th.long, device=device)
        forecast = forecast_dim is not None
        self.forecast_actions = th.full((size,), -1, dtype=th.long, device=device) if forecast else None
        self.forecast_states = th.zeros((size, forecast_dim), device=device) if forecast else None  # type: ignore[arg-type]

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def add(
        self,
        features: th.Tensor,
        target_states: th.Tensor | None,
        labels: InfoNavRolloutBufferSamples,
        forecast_states: th.Tensor | None = None,
    ) -> None:
        """Store a batch of transitions (a rollout): its features, f(x^gt_{t+1}), the labels of ``labels`` and, where the
        replay keeps them, a^f_t of ``labels`` and f(x^f_{t+1})."""
        n = len(features)
        if n > self.size:
            raise ValueError(f"a batch of {n} transitions does not fit a replay of {self.size}")
        rows = th.arange(self.pos, self.pos + n, device=self.features.device) % self.size
        self.features[rows] = features.detach()
        if self.target_states is not None and target_states is not None:
            self.target_states[rows] = target_states.detach()
        self.oracle_actions[rows] = labels.oracle_actions.long()
        self.oracle_shortest_actions[rows] = labels.oracle_shortest_actions.long()
        self.goal_in_views[rows] = labels.goal_in_views.long()
        self.goal_set_in_views[rows] = labels.goal_set_in_views.long()
        if self.forecast_actions is not None:
            if labels.forecast_actions is None or forecast_states is None:
                raise ValueError(
                    "this replay keeps the forecast labels: the rollout has none (GraphNavEnv(forecast_labels=True))"
                )
            self.forecast_actions[rows] = labels.forecast_actions.long()
            self.forecast_states[rows] = forecast_states.detach()  # type: ignore[index]
        self.full = self.full or self.pos + n >= self.size
        self.pos = (self.pos + n) % self.size

    def state_dict(self) -> dict[str, Any]:
        """The stored transitions and the write position (what :meth:`load_state_dict` restores)."""
        n = len(self)
        arrays = {k: getattr(self, k) for k in ("features", "target_states", *_LABEL_KEYS, *_FORECAST_KEYS)}
        # copies of the filled rows: saving a slice would write its whole storage
        rows = {k: None if v is None else v[:n].detach().cpu().clone() for k, v in arrays.items()}
        return {"size": self.size, "pos": self.pos, "full": self.full, **rows}

    def load_state_dict(self, state: dict[str, Any], source: str = "the replay state") -> None:
        """Restore transitions saved by :meth:`state_dict` from a replay of the same size and feature layout.

        :param state: what :meth:`state_dict` returned
        :param source: what the state was read from, for the error messages
        """
        features, targets = state["features"], state["target_states"]
        expected = (self.size, self.features.shape[1], None if self.target_states is None else self.target_states.shape[1])
        found = (state["size"], features.shape[1], None if targets is None else targets.shape[1])
        if found != expected:
            raise ValueError(
                f"{source} holds a replay of (size, feature size, target state size) {found}; "
                f"this model's replay is {expected} (same replay_size, policy_kwargs and recon_coef needed)"
            )
        n = len(features)
        self.features[:n] = features.to(self.features.device)
        if self.target_states is not None:
            self.target_states[:n] = targets.to(self.target_states.device)
        for key in (*_LABEL_KEYS, *_FORECAST_KEYS):
            stored, saved = getattr(self, key), state.get(key)
            if stored is not None and saved is not None:  # a label saved by none keeps -1 (unknown)
                stored[:n] = saved.to(self.features.device)
        self.pos, self.full = int(state["pos"]), bool(state["full"])

    def sample(self, batch_size: int) -> LabelledReplaySamples:
        """``batch_size`` transitions drawn uniformly with replacement (torch's global generator, which SB3 seeds)."""
        rows = th.randint(len(self), (batch_size,), device=self.features.device)
        return LabelledReplaySamples(
            self.features[rows],
            None if self.target_states is None else self.target_states[rows],
            self.oracle_actions[rows],
            self.oracle_shortest_actions[rows],
            self.goal_in_views[rows],
            self.goal_set_in_views[rows],
            None if self.forecast_actions is None else self.forecast_actions[rows],
            None if self.forecast_states is None else self.forecast_states[rows],
        )


class SequenceReplaySamples(NamedTuple):
    samples: LabelledReplaySamples  # the steps of the sequences, sequence by sequence and in time within one
    episode_starts: th.Tensor  # (n_sequences * seq_len,) 1 where a step starts an episode
    initial_state: tuple[th.Tensor, th.Tensor]  # (h, c) each sequence started in, each (n_sequences, hidden)


class SequenceReplay(LabelledReplay):
    """The last ``size`` labelled transitions as sequences of ``seq_len`` steps (one env's part of a rollout), for a
    recurrent policy: each keeps the episode starts within it and the state (h, c) the env started it in, under the
    parameters of then (a stored state, as R2D2 replays them). The labels hold off-policy as for
    :class:`LabelledReplay`; the stored state is stale by the updates since.

    :param size: transitions kept, a multiple of ``seq_len`` (the oldest sequences are overwritten)
    :param feature_dim: size of the extractor's features
    :param seq_len: steps of a sequence (``n_steps``)
    :param hidden_size: size of h and of c
    :param device: where the arrays live (the policy's device)
    """

    def __init__(self, size: int, feature_dim: int, seq_len: int, hidden_size: int, device: th.device | str = "cpu") -> None:
        if seq_len < 1 or size < seq_len or size % seq_len:
            raise ValueError(f"replay_size must be a positive multiple of n_steps ({seq_len}) for sequences, got {size}")
        super().__init__(size, feature_dim, None, device)
        self.seq_len = int(seq_len)
        self.episode_starts = th.zeros((size,), device=device)
        self.initial_states = th.zeros((size // seq_len, 2, hidden_size), device=device)

    def add_sequences(
        self,
        features: th.Tensor,
        labels: InfoNavRolloutBufferSamples,
        episode_starts: th.Tensor,
        initial_state: tuple[th.Tensor, th.Tensor],
    ) -> None:
        """Store a rollout in the order of :meth:`InfoNavRolloutBuffer.get_in_order` (env by env, each ``seq_len``
        steps), with its episode starts and the state each env started it in."""
        n = len(features)
        if n % self.seq_len or initial_state[0].shape[0] != n // self.seq_len:
            raise ValueError(
                f"a rollout of {n} steps in sequences of {self.seq_len} needs {n // self.seq_len} initial states, "
                f"got {initial_state[0].shape[0]}"
            )
        rows = th.arange(self.pos, self.pos + n, device=self.features.device) % self.size
        self.episode_starts[rows] = episode_starts.to(self.episode_starts.dtype)
        self.initial_states[rows[:: self.seq_len] // self.seq_len] = th.stack(initial_state, dim=1).detach()
        self.add(features, None, labels)

    def sample_sequences(self, n_sequences: int) -> SequenceReplaySamples:
        """``n_sequences`` stored sequences drawn uniformly with replacement (torch's global generator)."""
        blocks = th.randint(len(self) // self.seq_len, (n_sequences,), device=self.features.device)
        rows = (blocks.unsqueeze(1) * self.seq_len + th.arange(self.seq_len, device=blocks.device)).flatten()
        samples = LabelledReplaySamples(
            self.features[rows],
            None,
            self.oracle_actions[rows],
            self.oracle_shortest_actions[rows],
            self.goal_in_views[rows],
            self.goal_set_in_views[rows],
        )
        state = self.initial_states[blocks]
        return SequenceReplaySamples(samples, self.episode_starts[rows], (state[:, 0], state[:, 1]))

    def state_dict(self) -> dict[str, Any]:
        n = len(self)
        return {
            **super().state_dict(),
            "episode_starts": self.episode_starts[:n].detach().cpu().clone(),
            "initial_states": self.initial_states[: n // self.seq_len].detach().cpu().clone(),
        }

    def load_state_dict(self, state: dict[str, Any], source: str = "the replay state") -> None:
        if "initial_states" not in state or tuple(state["initial_states"].shape[1:]) != tuple(self.initial_states.shape[1:]):
            raise ValueError(f"{source} holds no sequences of this recurrent policy's state size: it was not saved by it")
        super().load_state_dict(state, source)
        n = len(state["episode_starts"])
        self.episode_starts[:n] = state["episode_starts"].to(self.episode_starts.device)
        self.initial_states[: n // self.seq_len] = state["initial_states"].to(self.initial_states.device)
