"""How many updates the class defaults need to fit 300 labelled SynthHouse samples, seed by seed.

    python benchmarks/fit_seeds.py [--lr 1e-3] [--seeds 0 1 2 3] [--updates 800] [--optimizer rmsprop] [--pixel-mean 0]
        [--json docs/results/fit_seeds_lr1e-3.json]

Each seed does what ``tests/test_learning.py::test_fixed_synthhouse_samples_are_fitted_in_500_updates`` does for
the class defaults: ``InfoNavA2C("MultiInputPolicy", env, seed=seed, learning_rate=lr)`` collects 5 rollouts of
6 train-house envs x 10 steps, then fits them with its full loss (minibatches of 60, drawn with the same seed),
reading the accuracy ("the argmax is one of the shortest actions") every 5 updates until it reaches 0.9.

``--optimizer bias_corrected_rmsprop`` replaces the class default's RMSprop (alpha 0.99, eps 1e-5) with the same
update with Adam's bias correction of the squared-gradient average (``Adam(betas=(0, 0.99), eps=1e-5)``): torch's
RMSprop starts that average at 0, so that its first steps are up to 10x the learning rate.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.cli.train import parse_policy_kwargs
from sb3_infonav.diagnostics import collect_labelled_samples, fit_labelled_samples


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    p.add_argument("--updates", type=int, default=800)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--optimizer", choices=("rmsprop", "bias_corrected_rmsprop"), default="rmsprop")
    p.add_argument(
        "--activation", default=None, help="a torch.nn activation for the MLPs (policy_kwargs activation_fn), e.g. LeakyReLU"
    )
    p.add_argument(
        "--pixel-mean", type=float, default=None, help="f's input centring (policy_kwargs pixel_mean; default: the class's)"
    )
    p.add_argument("--kwargs", default="dict()", help="more InfoNavA2C kwargs (a dict expression), e.g. dict(vf_coef=0.0)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    th.set_num_threads(args.threads)
    env = make_vec_env("InfoNav/SynthHouse-v0", n_envs=6, seed=0, env_kwargs=dict(split="train"))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    results: dict = {}
    for seed in args.seeds:
        policy_kwargs = {} if args.activation is None else dict(activation_fn=getattr(th.nn, args.activation))
        if args.pixel_mean is not None:
            policy_kwargs["pixel_mean"] = args.pixel_mean
        model = InfoNavA2C(
            "MultiInputPolicy",
            env,
            seed=seed,
            device="cpu",
            learning_rate=args.lr,
            policy_kwargs=policy_kwargs,
            **parse_policy_kwargs(args.kwargs),
        )
        if args.optimizer == "bias_corrected_rmsprop":
            model.policy.optimizer = th.optim.Adam(model.policy.parameters(), lr=args.lr, betas=(0.0, 0.99), eps=1e-5)
        samples = collect_labelled_samples(model, n_rollouts=5)
        start = time.perf_counter()
        curve = fit_labelled_samples(model, samples, updates=args.updates, eval_every=5, stop_at=0.9, seed=seed)
        reached = next((u for u, a in curve.items() if a >= 0.9), None)
        results[seed] = dict(
            updates_to_0_9=reached, best=max(curve.values()), accuracy=curve, seconds=round(time.perf_counter() - start, 1)
        )
        print(f"seed {seed}: 0.9 at {reached} updates (best {max(curve.values()):.3f})", flush=True)
        if args.json:  # after every seed, so that a cut-off run keeps what it measured
            args.json.parent.mkdir(parents=True, exist_ok=True)
            out = {
                "command": "python benchmarks/fit_seeds.py " + shlex.join(sys.argv[1:]),
                "commit": commit,
                "learning_rate": args.lr,
                "optimizer": args.optimizer,
                "activation": args.activation or "ReLU",
                "pixel_mean": args.pixel_mean if args.pixel_mean is not None else "class default",
                "kwargs": args.kwargs,
                "seeds": results,
            }
            args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
