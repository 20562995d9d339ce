"""What happens inside the class defaults while they fit 300 labelled SynthHouse samples: ReLU units that die.

    python benchmarks/dead_units.py [--lr 1e-3] [--seeds 0 5] [--updates 300] [--every 10] [--json FILE]

The same fit as ``benchmarks/fit_seeds.py`` (``InfoNavA2C("MultiInputPolicy", env, seed=seed, learning_rate=lr)``,
5 rollouts of 6 train-house envs x 10 steps, minibatches of 60), read every ``--every`` updates on the whole set: the
oracle accuracy and, for each ReLU of the MLPs, the share of its units that are zero on every input of the set (dead:
no gradient reaches their weights; inputs are f's distinct images, the fusion's views and the other layers' samples)
and the spread of its output (the mean over units of the standard deviation over inputs; near 0, the layer says the
same thing for every input).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger
from torch import nn

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.diagnostics import _index, collect_labelled_samples, oracle_accuracy


def layers(policy) -> dict[str, nn.Module]:
    """The last ReLU of f's head, the fusion, the posterior's trunk and each of the controller's, by name."""
    ex = policy.mlp_extractor
    return {
        "f": policy.features_extractor.f.head[-1],
        "fusion": ex.fusion.net[-1],
        "posterior": ex.posterior.trunk[-1],
        **{f"controller_{i // 2}": ex.controller.net[i] for i in range(1, len(ex.controller.net), 2)},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 5])
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--every", type=int, default=10)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    th.set_num_threads(args.threads)
    env = make_vec_env("InfoNav/SynthHouse-v0", n_envs=6, seed=0, env_kwargs=dict(split="train"))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    results: dict = {}
    for seed in args.seeds:
        results[seed] = fit_and_read(env, seed, args.lr, args.updates, args.every)
        if args.json:
            out = {
                "command": "python benchmarks/dead_units.py " + shlex.join(sys.argv[1:]),
                "commit": commit,
                "learning_rate": args.lr,
                "seeds": results,
            }
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))


def fit_and_read(env, seed: int, lr: float, updates: int, every: int) -> dict[int, dict]:
    """One seed's fit, read at update 0 and every ``every`` updates: ``{update: {accuracy, layer: {dead, spread}}}``."""
    model = InfoNavA2C("MultiInputPolicy", env, seed=seed, device="cpu", learning_rate=lr)
    model.set_logger(Logger(folder=None, output_formats=[]))
    samples = collect_labelled_samples(model, n_rollouts=5)
    outputs: dict[str, th.Tensor] = {}
    for name, module in layers(model.policy).items():
        module.register_forward_hook(lambda _m, _i, out, name=name: outputs.__setitem__(name, out.detach()))
    rng = np.random.default_rng(seed)
    n, curve = len(samples.actions), {}
    for update in range(updates + 1):
        if update:
            model.policy.set_training_mode(True)
            model.gradient_step(_index(samples, th.as_tensor(rng.choice(n, size=min(60, n), replace=False))))
            model._n_updates += 1
        if update % every:
            continue
        outputs.clear()
        row: dict = {"accuracy": oracle_accuracy(model, samples)}  # one eval pass over the set fills ``outputs``
        for name, out in outputs.items():
            out = out.reshape(-1, out.shape[-1])  # rows: the distinct images (f), the views (fusion), the samples
            row[name] = {"dead": float((out.amax(0) <= 0).float().mean()), "spread": float(out.std(0).mean())}
        curve[update] = row
        read = "  ".join(f"{k} dead {v['dead']:.2f} spread {v['spread']:.3f}" for k, v in row.items() if k != "accuracy")
        print(f"seed {seed} update {update:4d} accuracy {row['accuracy']:.3f}  {read}", flush=True)
    return curve


if __name__ == "__main__":
    main()
