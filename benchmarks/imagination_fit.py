"""Why does the agent's prior not forecast the next view? The imagination fitted on the agent's own loss, term by term.

``forecast_fit.py`` fits a prior and a generator on the reconstruction alone and finds them forecasting the next view
far above chance in unseen houses, while the trained agent's prior stays at chance (``next_view_probe.py``). What
differs is the rest of the agent's loss. Here a fresh imagination module of the agent's sizes (fusion, posterior,
prior, generator, controller, action head; the agent's state dropout) is fitted with the agent's supervised terms,
on the states the agent visits in training houses, and judged on those it visits in unseen ones:

- ``agent``: E_1 (the cross-entropy to the set of shortest actions, through the controller on the posterior's
  s_{t+1}) + beta E_2 (the posterior's and the prior's s_{t+1} against f(x^gt_{t+1})) + gamma E_3 (KL(q || p)), at
  the default's weights, per-dimension means, as ``InfoNavA2C.supervised_terms`` computes them;
- ``no_ce``: the same without E_1: the conditional VAE alone;
- ``generator_by_recon``: E_1's gradient reaches z through the generator but does not change the generator, which
  only E_2 trains: p(s_{t+1} | z) stays a decoder of next views, and the cross-entropy can move z only along them;
- ``ce_detached``: the controller reads s_{t+1} with its gradient stopped: E_1 trains only the controller and the
  action head, and the imagination is the conditional VAE of ``no_ce``;
- ``bc``: TD-A3C(BC)'s module of the same sizes (the fusion, a deterministic joint state, the controller) on E_1
  alone: the baseline that an imagination variant must beat on the unseen houses' states;
- ``bc_next_views``: ``bc`` with a look-ahead: each movement's logit also gets a score of its next view against the
  target (a match fusion and a linear score, shared by the movements), from f of the view the movement really leads
  to. What knowing the next views is worth, the most a forward model can give;
- ``bc_forecast``: the same from next views that a forward model forecasts from the four view states and the
  movement, fitted on every movement's view by the reconstruction alone (the score reads them with their gradient
  stopped): what a forward model of these sizes gives.

Each with ``--kl`` weights; ``--tie-break random`` draws a^gt among the shortest actions anew for each sample (the
env's ``oracle_tie_break="random"``), where the gap between a prior fitted alone and the agent's is widest; ``--eps``
and ``--clip`` set Adam's eps and the clipping of the gradients' norm (the agent's: 1e-5 and 0.5). Reported on the
unseen houses: the controller's argmax among the shortest actions (the agent's oracle accuracy), the posterior's
s_{t+1} nearest a shortest action's view, and the prior's forecast of each movement's view (``prior_forecasts`` of
``next_view_probe.py``; chance about 0.19). The argmax is also judged at ten checkpoints along each fit, since the
fits memorize their states and the held-out share moves between checkpoints; ``--states`` keeps the collected states
for the next run of the same model.

    python benchmarks/imagination_fit.py runs/tie40_s11/best_model.zip --tie-break random \
        --json docs/results/imagination_fit_tie40_s11.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch as th
import torch.nn.functional as F
from next_view_probe import STOP, collect, encode, nearest, prior_forecasts, r2
from torch import nn
from torch.func import functional_call

from sb3_infonav import evaluation as ev
from sb3_infonav.torch_layers import ImaginationModule, TargetDrivenModule, ViewTargetFusion, gaussian_kl, mlp, split_features

VARIANTS = ("agent", "no_ce", "generator_by_recon", "ce_detached", "bc", "bc_next_views", "bc_forecast")


class LookAhead(nn.Module):
    """TD-A3C(BC)'s module, and a score of each movement's next view against the target added to its logit."""

    def __init__(self, td: TargetDrivenModule, n_views: int, forecast: bool) -> None:
        super().__init__()
        self.td, s = td, td.fusion.state_dim
        self.score_fusion = ViewTargetFusion(s, fusion="match")
        self.score = nn.Linear(s, 1)
        # x_t's four view states and the movement -> f(x^a_{t+1}); None: the true next views
        self.forecaster = mlp(n_views * s + STOP, [2 * s, s, s], last_activation=False) if forecast else None

    def next_views(self, views: th.Tensor, cand: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The movements' next view states (N, STOP, D) the score reads, and the reconstruction error (0: true views)."""
        if self.forecaster is None:
            return cand, cand.new_zeros(())
        moves = th.eye(STOP, dtype=views.dtype).expand(len(views), STOP, STOP)
        x = th.cat([views.flatten(1)[:, None].expand(-1, STOP, -1), moves], dim=2)
        forecast = self.forecaster(x)
        return forecast.detach(), (forecast - cand).pow(2).mean(2).mean()

    def forward(self, batch: dict[str, th.Tensor]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """The TD latent, the movements' look-ahead scores (N, STOP) and the reconstruction error."""
        views, goal, prev = split_features(batch["features"], self.td.layout)
        n = views.shape[1]
        # one dropout mask for the views, the next views and the goal, as the agent's states
        both, goal = self.td.state_dropout(th.cat([views, batch["cand"]], dim=1), goal)
        views, cand = both[:, :n], both[:, n:]
        fused = self.td.fusion(views, goal)
        latent = self.td.controller(views[:, 0], self.td.joint(fused), prev)
        nxt, recon = self.next_views(views, cand)
        scores = self.score(self.score_fusion(nxt, goal).reshape(len(nxt), STOP, -1)).squeeze(-1)
        return latent, scores, recon


def baseline_logits(
    module: TargetDrivenModule | LookAhead, head: nn.Linear, batch: dict[str, th.Tensor]
) -> tuple[th.Tensor, th.Tensor]:
    """The logits of ``bc`` and of the look-ahead variants, and the forecaster's reconstruction error (0 without one)."""
    if isinstance(module, TargetDrivenModule):
        logits = head(module.forward_labelled(batch["features"])[0])
        return logits, logits.new_zeros(())
    latent, scores, recon = module(batch)
    logits = head(latent)
    return th.cat([logits[:, :STOP] + scores, logits[:, STOP:]], dim=1), recon


def build(model: Any, seed: int, prior_input: str | None, variant: str = "agent") -> tuple[nn.Module, nn.Linear]:
    """A fresh imagination module (TD-A3C(BC)'s module for ``bc``) and action head of the agent's sizes and options
    (its prior's input unless given)."""
    agent = model.policy.mlp_extractor
    th.manual_seed(seed)
    kwargs = model.policy._get_constructor_parameters()
    if variant.startswith("bc"):
        td = TargetDrivenModule(
            model.policy.features_extractor,
            controller_arch=kwargs["controller_arch"],
            fusion=kwargs.get("fusion", "concat"),
            state_dropout=kwargs.get("state_dropout", 0.0),
        )
        head = nn.Linear(td.controller.latent_dim, agent.n_actions)
        if variant == "bc":
            return td, head
        return LookAhead(td, model.policy.features_extractor.n_views, variant == "bc_forecast"), head
    module = ImaginationModule(
        model.policy.features_extractor,
        agent.n_actions,
        latent_dim=agent.generator[0].in_features,
        controller_arch=kwargs["controller_arch"],
        fusion=kwargs.get("fusion", "concat"),
        state_dropout=kwargs.get("state_dropout", 0.0),
        prior_input=prior_input or agent.prior_input,
        controller_input=agent.controller_input,
    )
    return module, nn.Linear(module.controller.latent_dim, agent.n_actions)


def set_ce(log_pi: th.Tensor, batch: dict[str, th.Tensor]) -> th.Tensor:
    """E_1: -log of the policy's probability of the set of shortest actions (with a^gt in it)."""
    target = th.zeros_like(log_pi, dtype=th.bool)
    target[:, :STOP] = batch["in_set"]
    target[th.arange(len(log_pi)), batch["a_gt"]] = True
    return -th.logsumexp(log_pi.masked_fill(~target, float("-inf")), dim=1).mean()


def terms(
    module: nn.Module, head: nn.Linear, batch: dict[str, th.Tensor], variant: str
) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
    """E_1, E_2, E_3 and the logits of one batch, as the variant routes the gradients."""
    if isinstance(module, (TargetDrivenModule, LookAhead)):
        logits, recon = baseline_logits(module, head, batch)
        return set_ce(F.log_softmax(logits, dim=1), batch), recon, recon.new_zeros(()), logits
    views, goal, prev = split_features(batch["features"], module.layout)
    views, goal = module.state_dropout(views, goal)
    fused = module.fusion(views, goal)
    mean, log_var = module.posterior(fused)
    z = mean + (0.5 * log_var).exp() * th.randn_like(mean)
    prior = module.prior_of(views, batch["a_gt"])
    z_prior = prior[0] + (0.5 * prior[1]).exp() * th.randn_like(prior[0])
    next_state, prior_next_state = module.generator(th.cat([z, z_prior])).split(z.shape[0])
    if variant == "generator_by_recon":  # the same generator, its parameters held fixed for E_1's path
        frozen = {k: v.detach() for k, v in module.generator.named_parameters()}
        acted_on = functional_call(module.generator, frozen, (z,))
    elif variant == "ce_detached":
        acted_on = next_state.detach()
    else:
        acted_on = next_state
    logits = head(module.controller(module.current_state(views), acted_on, prev))
    ce = set_ce(F.log_softmax(logits, dim=1), batch)
    gt = batch["cand"][th.arange(len(logits)), batch["a_gt"]]
    recon = ((next_state - gt).pow(2).mean(1) + (prior_next_state - gt).pow(2).mean(1)).mean()
    kl = gaussian_kl(mean, log_var, *prior).mean(1).mean()
    return ce, recon, kl, logits


def argmax_in_shortest(greedy: th.Tensor, in_set: th.Tensor) -> float:
    """The share of argmax actions that are movements among the shortest ones (the agent's oracle accuracy)."""
    rows = th.arange(len(greedy))
    return float((in_set[rows, greedy.clamp(max=STOP - 1)] & (greedy < STOP)).float().mean())


def judge(
    module: nn.Module, head: nn.Linear, batch: dict[str, th.Tensor], seed: int, forecasts: bool = True
) -> dict[str, float]:
    """The controller's argmax among the shortest actions, the posterior's s_{t+1} nearest a shortest action's view,
    its R^2 against f(x^gt_{t+1}), and (``forecasts``) the prior's forecasts; z sampled as the agent acts."""
    module.eval()
    th.manual_seed(seed)
    if isinstance(module, (TargetDrivenModule, LookAhead)):
        with th.no_grad():
            logits, recon = baseline_logits(module, head, batch)
        module.train()
        return {"argmax_in_shortest": argmax_in_shortest(logits.argmax(1), batch["in_set"]), "recon": float(recon)}
    with th.no_grad():
        views, goal, prev = split_features(batch["features"], module.layout)
        mean, log_var = module.posterior(module.fusion(views, goal))
        s = module.generator(mean + (0.5 * log_var).exp() * th.randn_like(mean))
        greedy = head(module.controller(module.current_state(views), s, prev)).argmax(1)
        rows = th.arange(len(greedy))
        in_set = batch["in_set"]
        out = {
            "argmax_in_shortest": argmax_in_shortest(greedy, in_set),
            "posterior_nearest_in_shortest": float(in_set[rows, nearest(s, batch["cand"], batch["valid"])].float().mean()),
            "posterior_r2": r2(s, batch["cand"][rows, batch["a_gt"]]),
        }
    if forecasts:
        out.update({f"prior_{k}": v for k, v in prior_forecasts(module, batch).items()})
    module.train()
    return out


def fit(
    model: Any,
    batches: dict[str, dict[str, th.Tensor]],
    variant: str,
    recon_coef: float,
    kl_coef: float,
    args: argparse.Namespace,
) -> dict[str, Any]:
    module, head = build(model, args.seed, args.prior_input, variant)
    params = [*module.parameters(), *head.parameters()]
    optimizer = th.optim.Adam(params, lr=args.lr, eps=args.eps)
    # the imagination's own parameters: how large their gradients are against Adam's eps, after the clipping
    own = list(params)
    if isinstance(module, ImaginationModule):
        own = [*module.posterior.parameters(), *module.prior.parameters(), *module.generator.parameters()]
    train = batches["train"]
    n = len(train["a_gt"])
    generator = th.Generator().manual_seed(args.seed)
    curve, held_out = [], []
    for step in range(1, args.steps + 1):
        idx = th.randint(n, (args.batch_size,), generator=generator)
        batch = {k: v[idx] for k, v in train.items()}
        if args.tie_break == "random":  # a^gt drawn among the shortest actions, anew each time, as the env's option
            batch["a_gt"] = th.multinomial(batch["in_set"].float(), 1, generator=generator).squeeze(1)
        ce, recon, kl, _ = terms(module, head, batch, variant)
        # the forecaster of bc_forecast is trained by its reconstruction alone, at full weight
        beta = 1.0 if variant == "bc_forecast" else recon_coef
        loss = (0.0 if variant == "no_ce" else 1.0) * ce + beta * recon + kl_coef * kl
        optimizer.zero_grad()
        loss.backward()
        if args.clip:
            nn.utils.clip_grad_norm_(params, args.clip)  # as the agent's updates
        optimizer.step()
        if step % max(args.steps // 10, 1) == 0:
            grad = th.cat([q.grad.flatten() for q in own if q.grad is not None]).abs()
            curve.append([step, ce.item(), recon.item(), kl.item(), grad.median().item()])
            # the unseen houses' accuracy along the fit: the fits memorize their states, so its best is read too
            held_out.append([step, judge(module, head, batches["test"], args.seed, forecasts=False)["argmax_in_shortest"]])
    out: dict[str, Any] = {k: judge(module, head, b, args.seed) for k, b in batches.items()}
    out["curve_step_ce_recon_kl_median_abs_grad"] = curve
    out["curve_step_test_argmax_in_shortest"] = held_out
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", help="an InfoNavA2C .zip with the conditional prior (its f, sizes and visited states)")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--train-episodes", type=int, default=300, help="episodes in training houses to fit on")
    p.add_argument("--test-episodes", type=int, default=100, help="test tasks (known targets) to judge on")
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--eps", type=float, default=1e-5, help="Adam's eps (the agent's: 1e-5)")
    p.add_argument("--clip", type=float, default=0.5, help="clip the gradients' total norm to this (0: none)")
    p.add_argument("--recon", type=float, default=0.01, help="beta")
    p.add_argument("--kl", type=float, nargs="+", default=[1e-4, 1e-2], help="gamma, one fit per weight")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    p.add_argument("--prior-input", choices=("front", "views"), default=None, help="the prior's input (default: the agent's)")
    p.add_argument("--tie-break", choices=("lowest", "random"), default="lowest", help="a^gt among the shortest actions")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--states", default=None, help="keep the collected states here and read them back if it exists")
    p.add_argument("--json", default=None, help="write the result here")
    args = p.parse_args()

    model = ev.load_model(args.model, "infonav_a2c", "cpu")
    model.policy.set_training_mode(False)
    batches = {}
    # the states an earlier run collected (its tasks drawn with its --seed), for the same model and episode counts
    collected = {"model": args.model, "train": args.train_episodes, "test": args.test_episodes}
    if args.states and Path(args.states).exists():
        saved = th.load(args.states)
        if saved.pop("collected", None) != collected:
            raise ValueError(f"--states {args.states} holds states collected for other arguments; expected {collected}")
        batches = saved
    fresh = not batches
    for split, n in (("train", args.train_episodes), ("test", args.test_episodes)):
        if split in batches:
            continue
        kwargs: dict[str, Any] = {"split": split, "targets": "known"}
        if ev.model_resolution(model) is not None:
            kwargs["resolution"] = ev.model_resolution(model)
        env = ev.make_env(args.env, kwargs)
        ev.check_spaces(model, env)
        batch = encode(model.policy, collect(model, env, ev.sample_tasks(env, n, args.seed), args.seed))
        batches[split] = batch
        print(f"{split}: {len(batch['a_gt'])} states", flush=True)
    if args.states and fresh:
        th.save({**batches, "collected": collected}, args.states)
    valid = batches["test"]["valid"]
    result: dict[str, Any] = {
        "n_states": {k: len(b["a_gt"]) for k, b in batches.items()},
        "chance_forecasts_its_action": float((1.0 / valid.sum(1).float()).mean()),
        "chance_nearest_in_shortest": float((batches["test"]["in_set"] & valid).sum(1).float().div(valid.sum(1)).mean()),
    }
    for kl_coef in args.kl:
        for variant in args.variants:
            name = f"{variant}_kl{kl_coef:g}"
            result[name] = fit(model, batches, variant, args.recon, kl_coef, args)
            best = max(acc for _, acc in result[name]["curve_step_test_argmax_in_shortest"])
            print(name, json.dumps(result[name]["test"]), f"best along the fit {best:.4f}", flush=True)
    if args.json:
        record = {"model": args.model, "env": args.env, "seed": args.seed, "steps": args.steps, "lr": args.lr}
        record.update(batch_size=args.batch_size, recon_coef=args.recon, eps=args.eps, clip=args.clip)
        record.update(prior_input=args.prior_input, tie_break=args.tie_break)
        record.update(result=result)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
