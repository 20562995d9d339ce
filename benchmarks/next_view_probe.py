"""Is the imagined next view the right one? Nearest neighbours of s_{t+1} among the views each action leads to.

On the states an agent visits (its own sampled actions, as ``sb3-infonav evaluate`` runs it), every movement action
a leads to a next view x^a_{t+1} (the front view of the state it reaches; blocked actions have none). The
imagination is judged against their states f(x^a_{t+1}), the reconstruction's targets:

- ``posterior``: s_{t+1} from q(z | x_t, g) (its mean, and a sample). If its nearest candidate is the view of a
  shortest action as often as the controller's argmax is one, the controller acts on a next view it imagined; if
  the nearest candidate is no better than chance, s_{t+1} is a code the controller reads, not a next view;
- ``prior``: s_{t+1} from p(z | x_t, a) for every unblocked a (its mean, and a sample), nearest to f(x^a_{t+1})
  among the candidates: how well the prior forecasts what each action shows, split into turns (whose next view is
  a side view of x_t) and steps;
- R^2 of each s_{t+1} against f(x^gt_{t+1}) (1 - squared error / the targets' variance about their mean), beside
  that of the front view's own state taken for the next one (``front_copy``).

    python benchmarks/next_view_probe.py runs/houses40_s11/best_model.zip --split test --targets known \
        --json docs/results/next_view_probe_houses40_s11_known.json
"""

from __future__ import annotations

from typing import Any

import _probe_cli  # benchmarks/_probe_cli.py (the script's folder)
import numpy as np
import torch as th

from sb3_infonav import evaluation as ev
from sb3_infonav.scenes.scene_graph import ACTIONS
from sb3_infonav.torch_layers import ImaginationModule, split_features

STOP = ACTIONS.index("stop")
TURNS = (ACTIONS.index("rotate_ccw"), ACTIONS.index("rotate_cw"))


def collect(model: Any, env: Any, tasks: list, seed: int) -> dict[str, Any]:
    """Observations, candidate next views (N, STOP, H, W, C), their mask, shortest-action sets and a^gt of the
    visited states where the oracle moves (a goal state's label is the stop, with no next view)."""
    obs_rows: list[dict[str, np.ndarray]] = []
    candidates, valid, shortest, oracle = [], [], [], []
    for i, task in enumerate(tasks):
        obs, _ = env.reset(seed=seed + i, options={"task": task})
        done = False
        while not done:
            base = env.unwrapped
            s, rt = base._state, base._rt
            label = base.oracle_action()
            if label != STOP:
                nxt = rt.transitions[s][:STOP]
                obs_rows.append({k: np.asarray(v).copy() for k, v in obs.items()})
                candidates.append(rt.images[[n if n >= 0 else s for n in nxt]])
                valid.append([n >= 0 for n in nxt])
                shortest.append(base._shortest_actions[s])
                oracle.append(label)
            action, _ = model.predict(obs, deterministic=False)
            obs, _, terminated, truncated, _ = env.step(int(action))
            done = terminated or truncated
    stacked = {k: np.stack([o[k] for o in obs_rows]) for k in obs_rows[0]}
    return dict(
        obs=stacked, candidates=np.stack(candidates), valid=np.array(valid), shortest=shortest, oracle=np.array(oracle)
    )


def nearest(states: th.Tensor, cand: th.Tensor, valid: th.Tensor) -> th.Tensor:
    """Index of the nearest valid candidate state (N, A, D) to each state (N, D)."""
    d = (cand - states[:, None]).pow(2).sum(-1)
    return d.masked_fill(~valid, float("inf")).argmin(1)


def r2(pred: th.Tensor, target: th.Tensor) -> float:
    return float(1 - (pred - target).pow(2).sum() / (target - target.mean(0)).pow(2).sum())


def encode(policy: Any, data: dict[str, Any]) -> dict[str, th.Tensor]:
    """The features of the collected observations, the states of the candidate next views (N, STOP, D), their mask,
    the shortest-action sets as (N, STOP) booleans and a^gt."""
    n = len(data["oracle"])
    in_set = th.zeros(n, STOP, dtype=th.bool)
    for i, bits in enumerate(data["shortest"]):  # bit a: a starts a shortest path
        in_set[i] = th.tensor([bool(bits >> a & 1) for a in range(STOP)])
    with th.no_grad():
        obs_t, _ = policy.obs_to_tensor(data["obs"])
        features = policy.extract_features(obs_t)
        images = th.as_tensor(data["candidates"].reshape(-1, *data["candidates"].shape[2:]))
        if images.shape[1:] != obs_t["view_0"].shape[1:]:
            images = images.permute(0, 3, 1, 2)  # stored channel-last, observed channel-first
        cand = policy.features_extractor.encode_images(policy._preprocess_image(images)).reshape(n, STOP, -1)
    return dict(
        features=features, cand=cand, valid=th.as_tensor(data["valid"]), in_set=in_set, a_gt=th.as_tensor(data["oracle"])
    )


def prior_next_state(module: ImaginationModule, features: th.Tensor, actions: th.Tensor, use_mean: bool) -> th.Tensor:
    """s_{t+1} generated from p(z | x_t, a) (its mean, or a sample) for the given actions."""
    mean, log_var = module.prior_of(split_features(features, module.layout)[0], actions)
    return module.generator(mean if use_mean else mean + (0.5 * log_var).exp() * th.randn_like(mean))


def prior_forecasts(module: ImaginationModule, batch: dict[str, th.Tensor], use_mean: bool = True) -> dict[str, float]:
    """For every unblocked movement a: is f(x^a_{t+1}) the candidate nearest the prior's s_{t+1} for a? Overall, for
    turns and for steps; and R^2 of the prior's s_{t+1} for a^gt against f(x^gt_{t+1})."""
    features, cand, valid, a_gt = batch["features"], batch["cand"], batch["valid"], batch["a_gt"]
    hits = th.zeros_like(valid)
    with th.no_grad():
        for a in range(STOP):
            m = valid[:, a]
            s = prior_next_state(module, features[m], th.full((int(m.sum()),), a), use_mean)
            hits[m, a] = nearest(s, cand[m], valid[m]) == a
        s_gt = prior_next_state(module, features, a_gt, use_mean)
    turn = th.zeros(STOP, dtype=th.bool)
    turn[list(TURNS)] = True
    return {
        "forecasts_its_action": float(hits.sum() / valid.sum()),
        "forecasts_turns": float(hits[:, turn].sum() / valid[:, turn].sum()),
        "forecasts_steps": float(hits[:, ~turn].sum() / valid[:, ~turn].sum()),
        "gt_r2": r2(s_gt, cand[th.arange(len(a_gt)), a_gt]),
    }


def probe(model: Any, data: dict[str, Any], seed: int) -> dict[str, Any]:
    policy = model.policy
    module = policy.mlp_extractor
    if not (isinstance(module, ImaginationModule) and module.prior is not None):
        raise ValueError("the probe needs an InfoNavPolicy with the conditional prior p(z | x_t, a^gt_t)")
    policy.set_training_mode(False)
    th.manual_seed(seed)
    batch = encode(policy, data)
    cand, valid, in_set, a_gt = batch["cand"], batch["valid"], batch["in_set"], batch["a_gt"]
    rows = th.arange(len(a_gt))
    target = cand[rows, a_gt]
    chance = (in_set & valid).sum(1).float() / valid.sum(1).float()
    out: dict[str, Any] = {"n_states": len(a_gt), "chance_nearest_in_shortest": float(chance.mean())}
    with th.no_grad():
        views, goal, prev = split_features(batch["features"], module.layout)
        mean, log_var = module.posterior(module.fusion(*module.state_dropout(views, goal)))
        z = mean + (0.5 * log_var).exp() * th.randn_like(mean)
        post = {"mean": module.generator(mean), "sample": module.generator(z)}
        # the controller as the agent acts (z sampled): how often is its argmax a shortest action?
        greedy = policy.action_net(module.controller(module.current_state(views), post["sample"], prev)).argmax(1)
    is_move = greedy < STOP  # a stop is never among the moves' shortest actions here
    out["controller_argmax_in_shortest"] = float((in_set[rows, greedy.clamp(max=STOP - 1)] & is_move).float().mean())
    for k, s in post.items():
        nn_a = nearest(s, cand, valid)
        out[f"posterior_{k}_nearest_in_shortest"] = float(in_set[rows, nn_a].float().mean())
        out[f"posterior_{k}_nearest_is_gt"] = float((nn_a == a_gt).float().mean())
        out[f"posterior_{k}_r2"] = r2(s, target)
    # the prior for every movement action: does it forecast what that action shows?
    for k in ("mean", "sample"):
        out.update({f"prior_{k}_{name}": v for name, v in prior_forecasts(module, batch, k == "mean").items()})
    out["chance_nearest_is_given"] = float((1.0 / valid.sum(1).float()).mean())
    # the simplest forecast: the next view is the front view (right for no action, close for small steps)
    out["front_copy_gt_r2"] = r2(views[:, 0], target)
    out["front_copy_nearest_is_gt"] = float((nearest(views[:, 0], cand, valid) == a_gt).float().mean())
    return out


def main() -> None:
    p = _probe_cli.parser(__doc__, "an InfoNavA2C .zip with the conditional prior", 100, "tasks of the split's list")
    args = p.parse_args()
    model, _, env = _probe_cli.load(args)
    tasks = ev.sample_tasks(env, args.episodes, args.seed)
    result = probe(model, collect(model, env, tasks, args.seed), args.seed)
    for k, v in result.items():
        print(f"{k:40s} {v:.3f}" if isinstance(v, float) else f"{k:40s} {v}")
    _probe_cli.write_record(args, n_tasks=len(tasks), result=result)


if __name__ == "__main__":
    main()
