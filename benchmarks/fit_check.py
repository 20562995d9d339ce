"""Can the model fit a fixed set of labelled SynthHouse samples? One curve per variant of loss, model and optimizer.

    python benchmarks/fit_check.py [--rollouts 10] [--updates 500] [--variants NAME ...] [--json docs/results/fit_check.json]

The samples are ``--rollouts`` rollouts of 6 train-house envs x 10 steps (600 by default) of a freshly
initialised policy, collected once with seed 0; every variant starts from its own seed-0 initialisation
and makes ``--updates`` gradient steps of its full loss (every weighted term) on minibatches of 60 drawn
from the set. The accuracy is "the argmax is one of the shortest actions" on the whole set.

Variants add one change at a time to the configuration before the fixes ("before": sums over dimensions,
a ReLU at the generator's output, the raw one-hot a^gt into the prior, the single lowest-id label, RMSprop).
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
from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.diagnostics import collect_labelled_samples, fit_labelled_samples

CPU = dict(state_dim=256, latent_dim=128, controller_arch=(256, 128))
BEFORE_POLICY = dict(linear_generator=False, embed_prior_action=False)
TF_LIKE = dict(alpha=0.99, eps=1e-5, weight_decay=0)
BEFORE_ALGO = dict(loss_reduction="sum", ce_target="oracle_action", learning_rate=5e-4)

# name: (policy kwargs, InfoNavA2C kwargs), each on top of the CPU sizes
VARIANTS: dict[str, tuple[dict, dict]] = {
    "before": (BEFORE_POLICY, BEFORE_ALGO),
    "+mean": (BEFORE_POLICY, dict(BEFORE_ALGO, loss_reduction="mean")),
    "+mean+linear_gen": (dict(BEFORE_POLICY, linear_generator=True), dict(BEFORE_ALGO, loss_reduction="mean")),
    "+mean+linear_gen+embed": ({}, dict(BEFORE_ALGO, loss_reduction="mean")),
    "+mean+linear_gen+embed+set": ({}, dict(learning_rate=5e-4)),
    "+all, Adam 5e-4": ({}, dict(learning_rate=5e-4, use_rms_prop=False)),
    "+all, Adam 5e-4, torch init": (dict(ortho_init=False), dict(learning_rate=5e-4, use_rms_prop=False)),
    "before, Adam 5e-4": (BEFORE_POLICY, dict(BEFORE_ALGO, use_rms_prop=False)),
    "+all, RMSprop 1e-4 (paper lr)": ({}, dict(learning_rate=1e-4)),
    "+all, RMSprop 1e-3": ({}, dict(learning_rate=1e-3)),
    "+all, Adam 1e-3": ({}, dict(learning_rate=1e-3, use_rms_prop=False)),
    "+all, Adam 1e-4": ({}, dict(learning_rate=1e-4, use_rms_prop=False)),
    # the critic head's init: SB3's gain 1 against the class default 0.01 (the actor head's)
    "+all, RMSprop 1e-4, value gain 1": (dict(value_init_gain=1.0), dict(learning_rate=1e-4)),
    "+all, RMSprop 1e-3, value gain 1": (dict(value_init_gain=1.0), dict(learning_rate=1e-3)),
    # TensorFlow's RMSprop (SB3's RMSpropTFLike) starts its square average at 1, not 0: no 10x first steps
    "+all, RMSprop 1e-4, TF-like": (dict(optimizer_class=RMSpropTFLike, optimizer_kwargs=TF_LIKE), dict(learning_rate=1e-4)),
    "+all, RMSprop 1e-3, TF-like": (dict(optimizer_class=RMSpropTFLike, optimizer_kwargs=TF_LIKE), dict(learning_rate=1e-3)),
}


def make(env, policy_kwargs: dict, algo_kwargs: dict, sizes: dict | None) -> InfoNavA2C:
    kwargs = {"seed": 0, "device": "cpu", **algo_kwargs}
    return InfoNavA2C("MultiInputPolicy", env, policy_kwargs={**(CPU if sizes is None else sizes), **policy_kwargs}, **kwargs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rollouts", type=int, default=10)
    p.add_argument("--updates", type=int, default=500)
    p.add_argument("--eval-every", type=int, default=50)
    p.add_argument("--variants", nargs="*", default=list(VARIANTS))
    p.add_argument("--class-defaults", action="store_true", help="the class's default sizes (512/512/1024-512-256) instead")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    th.set_num_threads(args.threads)
    sizes = {} if args.class_defaults else None
    env = make_vec_env("InfoNav/SynthHouse-v0", n_envs=6, seed=0, env_kwargs=dict(split="train"))
    samples = collect_labelled_samples(make(env, {}, {}, sizes), args.rollouts)
    labels = samples.oracle_actions
    share = float((labels == labels[labels >= 0].mode().values).float().mean())
    print(f"{len(labels)} samples; the most common label's share: {share:.2f}")
    results: dict = {}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    for name in args.variants:
        policy_kwargs, algo_kwargs = VARIANTS[name]
        model = make(env, policy_kwargs, algo_kwargs, sizes)
        start = time.perf_counter()
        curve = fit_labelled_samples(model, samples, updates=args.updates, eval_every=args.eval_every)
        seconds = time.perf_counter() - start
        results[name] = dict(policy_kwargs=policy_kwargs, algo_kwargs=algo_kwargs, accuracy=curve, seconds=round(seconds, 1))
        print(f"{name:34s} " + " ".join(f"{u}:{a:.2f}" for u, a in curve.items()) + f"  ({seconds:.0f} s)", flush=True)
        if args.json:  # after every variant, so that a cut-off run keeps what it measured
            args.json.parent.mkdir(parents=True, exist_ok=True)
            out = {
                "command": "python benchmarks/fit_check.py " + shlex.join(sys.argv[1:]),
                "commit": commit,
                "samples": len(labels),
                "most_common_label_share": share,
                "sizes": "class defaults" if args.class_defaults else CPU,
                "variants": results,
            }
            args.json.write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
