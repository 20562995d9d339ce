"""Does the agent act on what it imagines? Episodes with the imagined next state drawn from the prior instead.

The controller reads [f(x_t), s_{t+1}, a_{t-1}], and s_{t+1} is the only route by which the target reaches the
action. While acting, z ~ q(z | x_t, g) (``posterior``, what ``sb3-infonav evaluate`` runs). The KL term pulls q
towards the prior p(z | f(x_t), a^gt_t), which knows the shortest action but not the target. Here z is drawn from
that prior instead, fed the oracle's action (``prior-oracle``) or a uniformly random one (``prior-random``):

- prior-oracle far above posterior: the generator and controller turn an imagined step into that step, and what
  bounds the agent is the posterior's inference of the step from the views and the target;
- prior-oracle near prior-random: the prior's z tells the controller nothing about the action, so the imagination
  is no action-conditioned prediction, only the posterior's encoding of the target (TD-A3C's joint state with
  noise).

The same task list, seeds and sampling as ``sb3-infonav evaluate --seed S``; ``posterior`` reproduces its episodes.

    python benchmarks/imagination_probe.py runs/houses40_s2/best_model.zip --split test --targets known \
        --json docs/results/imagination_probe_houses40_s2_known.json
"""

from __future__ import annotations

from typing import Any

import _probe_cli  # benchmarks/_probe_cli.py (the script's folder)
import numpy as np
import torch as th

from sb3_infonav import evaluation as ev
from sb3_infonav.torch_layers import ImaginationModule, split_features

#: where z comes from while acting
SOURCES = ("posterior", "prior-oracle", "prior-random")


class ImaginedPolicy(ev.ModelPolicy):
    """:class:`~sb3_infonav.evaluation.ModelPolicy` with z drawn from ``source`` (one of :data:`SOURCES`).

    :param model: an InfoNavA2C whose policy has the conditional prior
    :param source: ``posterior`` (the model as it acts), ``prior-oracle`` or ``prior-random``
    :param seed: base seed of the sampled z and actions (and of the random actions of ``prior-random``)
    """

    def __init__(self, model: Any, source: str, seed: int = 0) -> None:
        if source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
        module = getattr(model.policy, "mlp_extractor", None)
        if source != "posterior" and not (isinstance(module, ImaginationModule) and module.prior is not None):
            raise ValueError(f"source {source!r} needs a policy with the conditional prior p(z | f(x_t), a^gt_t)")
        super().__init__(model, deterministic=False, label=source, seed=seed)
        self.source, self._rng = source, np.random.default_rng(seed)
        self._given: np.ndarray = np.zeros(0, dtype=np.int64)
        self._next = 0

    def reset(self) -> None:
        super().reset()
        self._rng = np.random.default_rng(self.seed)

    def act(self, obs: Any, vec_env: Any, episode_starts: np.ndarray) -> np.ndarray:
        n = len(episode_starts)
        if self.source == "prior-oracle":
            self._given = np.asarray(vec_env.env_method("oracle_action"), dtype=np.int64)
        else:
            self._given = self._rng.integers(int(self.model.action_space.n), size=n)
        self._next = 0  # ModelPolicy.act predicts env by env, in order
        return super().act(obs, vec_env, episode_starts)

    def _predict_one(self, obs: Any, state: Any, episode_start: np.ndarray) -> tuple[np.ndarray, Any]:
        given = self._given[self._next]
        self._next += 1
        if self.source == "posterior":
            return super()._predict_one(obs, state, episode_start)
        policy = self.model.policy
        policy.set_training_mode(False)
        obs_t, _ = policy.obs_to_tensor(obs)
        with th.no_grad():
            features = policy.extract_features(obs_t)
            module: ImaginationModule = policy.mlp_extractor
            imagination = module.imagine(features, oracle_actions=th.as_tensor([given]))
            views, _, prev = split_features(features, module.layout)
            latent = module.controller(module.current_state(views), imagination.prior_next_state, prev)
            action = policy._get_action_dist_from_latent(latent).get_actions(deterministic=False)
        return action.cpu().numpy(), state


def main() -> None:
    p = _probe_cli.parser(__doc__, "an InfoNavA2C .zip", None, "tasks of the split's list (default: all)")
    p.add_argument("--sources", nargs="+", default=list(SOURCES), choices=SOURCES)
    args = p.parse_args()
    model, env_kwargs, ref = _probe_cli.load(args)
    own = ref.task_list
    tasks = ev.sample_tasks(ref, args.episodes or (len(own) if own else 250), args.seed)
    keys = ("sr", "spl", "end_success", "end_wrong_stop", "end_step_limit", "mean_path_length")
    summaries = {}
    for source in args.sources:
        result = ev.evaluate(args.env, tasks, ImaginedPolicy(model, source, args.seed), env_kwargs, seed=args.seed)
        summaries[source] = {k: result.summary[k] for k in keys}
        print(source, " ".join(f"{k} {v:.3f}" for k, v in summaries[source].items()), flush=True)
    _probe_cli.write_record(args, n_tasks=len(tasks), summaries=summaries)


if __name__ == "__main__":
    main()
