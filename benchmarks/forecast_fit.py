"""Can the conditional prior forecast the next view at all? p(z | x_t, a) and the generator fitted alone.

``next_view_probe.py`` finds the trained agent's prior p(z | x_t, a^gt_t) forecasting no action's next view (its
s_{t+1} is nearest the view of the action it was given no more often than chance). In training the generator is
shared with the posterior, whose s_{t+1} the cross-entropy shapes into a code for the controller. Here a fresh
prior and generator of the agent's sizes are fitted on the reconstruction alone, ||G(mean of p(z | x_t, a^gt_t)) -
f(x^gt_{t+1})||^2 with the agent's frozen f, on the states the agent visits in training houses, and judged on those
it visits in unseen houses, for the front-view prior (Fig. 6(c)) and the four-view one (``prior_input="views"``):

- both near chance: the architecture cannot forecast the next view from these states, whatever the loss;
- far above chance (turns for the four-view prior above all): it can, and the trained agent's prior does not
  because the shared generator serves the posterior's code.

The agent's prior learns only the oracle's action, the lowest id among the shortest ones, so it seldom sees a turn;
each fit is also made on every shortest action of each state (what a random tie-break would label) and on every
unblocked movement (a forward model of all actions).

    python benchmarks/forecast_fit.py runs/houses40_s11/best_model.zip --json docs/results/forecast_fit_houses40_s11.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch as th
from next_view_probe import STOP, collect, encode, prior_forecasts, prior_next_state

from sb3_infonav import evaluation as ev
from sb3_infonav.torch_layers import ImaginationModule

INPUTS = ("front", "views")
#: the actions each fit learns the next view of: a^gt, every shortest action, every unblocked movement
ACTION_SETS = ("oracle", "shortest", "all")


def fit(
    model: Any, train: dict[str, th.Tensor], prior_input: str, actions: str, steps: int, batch_size: int, lr: float, seed: int
) -> tuple[ImaginationModule, list]:
    """A fresh ImaginationModule of the agent's sizes; its prior, action embedding and generator fitted on the
    reconstruction from the prior's mean, for a^gt (``actions="oracle"``, as the agent's prior learns), for every
    shortest action (``"shortest"``) or for every unblocked movement (``"all"``). Returns the module and its training
    loss at every 10% of the steps."""
    agent = model.policy.mlp_extractor
    th.manual_seed(seed)
    module = ImaginationModule(
        model.policy.features_extractor,
        agent.n_actions,
        latent_dim=agent.generator[0].in_features,
        controller_arch=(8,),  # unused here
        prior_input=prior_input,
    )
    params = [*module.prior.parameters(), *module.prior_action_embedding.parameters(), *module.generator.parameters()]
    optimizer = th.optim.Adam(params, lr=lr)
    if actions == "oracle":
        rows, acts = th.arange(len(train["a_gt"])), train["a_gt"]
    elif actions == "shortest":  # every shortest action: the label under a random tie-break, in expectation
        rows, acts = (train["in_set"] & train["valid"]).nonzero(as_tuple=True)
    else:
        rows, acts = train["valid"].nonzero(as_tuple=True)
    features, target = train["features"][rows], train["cand"][rows, acts]
    generator = th.Generator().manual_seed(seed)
    curve = []
    for step in range(1, steps + 1):
        idx = th.randint(len(acts), (batch_size,), generator=generator)
        loss = (prior_next_state(module, features[idx], acts[idx], use_mean=True) - target[idx]).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % max(steps // 10, 1) == 0:
            curve.append([step, loss.item()])
    return module, curve


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", help="an InfoNavA2C .zip with the conditional prior (its f, sizes and visited states)")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--train-episodes", type=int, default=150, help="episodes in training houses to fit on")
    p.add_argument("--test-episodes", type=int, default=100, help="test tasks (known targets) to judge on")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--actions", nargs="+", default=list(ACTION_SETS), choices=ACTION_SETS, help="what the fits learn")
    p.add_argument("--inputs", nargs="+", default=list(INPUTS), choices=INPUTS, help="the priors' inputs")
    p.add_argument("--json", default=None, help="write the result here")
    args = p.parse_args()

    model = ev.load_model(args.model, "infonav_a2c", "cpu")
    model.policy.set_training_mode(False)
    batches = {}
    for split, targets, n in (("train", "known", args.train_episodes), ("test", "known", args.test_episodes)):
        kwargs: dict[str, Any] = {"split": split, "targets": targets}
        if ev.model_resolution(model) is not None:
            kwargs["resolution"] = ev.model_resolution(model)
        env = ev.make_env(args.env, kwargs)
        ev.check_spaces(model, env)
        batches[split] = encode(model.policy, collect(model, env, ev.sample_tasks(env, n, args.seed), args.seed))
        print(f"{split}: {len(batches[split]['a_gt'])} states", flush=True)
    result: dict[str, Any] = {"n_states": {k: len(b["a_gt"]) for k, b in batches.items()}}
    valid = batches["test"]["valid"]
    result["chance_forecasts_its_action"] = float((1.0 / valid.sum(1).float()).mean())
    result["agent"] = {k: prior_forecasts(model.policy.mlp_extractor, b) for k, b in batches.items()}
    print("agent", json.dumps(result["agent"]), flush=True)
    # how often each movement is a^gt: the label is the lowest id among the shortest actions, so turns seldom are
    a_gt = batches["train"]["a_gt"]
    result["oracle_action_share"] = [float((a_gt == a).float().mean()) for a in range(STOP)]
    for actions in args.actions:
        for prior_input in args.inputs:
            module, curve = fit(model, batches["train"], prior_input, actions, args.steps, args.batch_size, args.lr, args.seed)
            name = f"fitted_{prior_input}_{actions}_actions"
            result[name] = {k: prior_forecasts(module, b) for k, b in batches.items()}
            result[name]["train_loss"] = curve
            print(name, json.dumps(result[name]), flush=True)
    if args.json:
        record = {"model": args.model, "env": args.env, "seed": args.seed, "steps": args.steps, "lr": args.lr}
        record.update(batch_size=args.batch_size, result=result)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
