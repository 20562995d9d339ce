"""Training throughput of InfoNavA2C against plain SB3 A2C with the same encoder (not a test; numbers vary by machine).

    python benchmarks/bench_train.py [--env InfoNav/TestHouse-v0] [--n-envs 6] [--steps 1200] [--repeats 5]

Both algorithms train on the same env with the same n_envs, n_steps and encoder f: InfoNavA2C with
InfoNavPolicy and its full loss (one extra encoding per sample, f(x^gt_{t+1}), in the same pass of f),
SB3's A2C with TDA3CPolicy (f, fusion and controller without imagination) and SB3's own rollout buffer.
The repeats alternate between the two so that a slow phase of a shared machine hits both alike; the
report is the median samples/s of each, their ratio, and the rollout buffers' bytes per transition.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C, TDA3CPolicy
from sb3_infonav.buffers import rollout_bytes_per_transition


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="InfoNav/TestHouse-v0")
    p.add_argument("--resolution", type=int, default=64)
    p.add_argument("--n-envs", type=int, default=6)
    p.add_argument("--n-steps", type=int, default=10)
    p.add_argument("--steps", type=int, default=1200, help="samples per timed repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--encoder", default="light")
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--subproc", action="store_true", help="SubprocVecEnv instead of DummyVecEnv")
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    th.set_num_threads(args.threads)

    vec_env_cls = SubprocVecEnv if args.subproc else DummyVecEnv
    common = dict(n_steps=args.n_steps, seed=0, device=args.device, learning_rate=1e-4)
    models = {
        "InfoNavA2C": InfoNavA2C(
            "MultiInputPolicy",
            make_vec_env(args.env, args.n_envs, seed=0, env_kwargs={"resolution": args.resolution}, vec_env_cls=vec_env_cls),
            policy_kwargs={"encoder": args.encoder},
            **common,
        ),
        "A2C": A2C(
            TDA3CPolicy,
            make_vec_env(args.env, args.n_envs, seed=0, env_kwargs={"resolution": args.resolution}, vec_env_cls=vec_env_cls),
            policy_kwargs={"encoder": args.encoder},
            **common,
        ),
    }
    batch = args.n_envs * args.n_steps
    steps = max(batch, args.steps // batch * batch)
    print(
        f"{args.env} at {args.resolution}x{args.resolution}, {args.n_envs} envs ({vec_env_cls.__name__}), "
        f"n_steps {args.n_steps}, encoder {args.encoder!r}, {args.threads} torch threads, device {args.device}; "
        f"{steps} samples x {args.repeats} repeats"
    )
    for name, model in models.items():
        n_params = sum(p.numel() for p in model.policy.parameters())
        print(f"  {name:11s} {type(model.policy).__name__}: {n_params / 1e6:.2f} M parameters")
        model.learn(2 * batch)  # warm-up: allocations, first-call overheads

    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.repeats):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates[name].append(steps / (time.perf_counter() - t0))

    medians = {name: statistics.median(r) for name, r in rates.items()}
    ratio = medians["InfoNavA2C"] / medians["A2C"]
    buffers = {name: rollout_bytes_per_transition(model.rollout_buffer) for name, model in models.items()}
    obs_space = models["A2C"].observation_space
    float32_obs = sum(4 * int(np.prod(space.shape)) for space in obs_space.spaces.values())  # type: ignore[attr-defined]
    print("training samples/s (median of repeats; all repeats):")
    for name in models:
        print(f"  {name:11s} {medians[name]:8.1f}   [{', '.join(f'{r:.1f}' for r in rates[name])}]")
    print(f"  ratio InfoNavA2C / A2C: {ratio:.3f} (target >= 0.75)")
    print("rollout buffer bytes per transition:")
    print(f"  InfoNavRolloutBuffer (uint8 images + oracle labels): {buffers['InfoNavA2C']:.0f}")
    print(f"  SB3 {type(models['A2C'].rollout_buffer).__name__} (observations in their space dtype): {buffers['A2C']:.0f}")
    print(f"  observations alone, if stored as float32 (older SB3 releases): {float32_obs}")
    if args.json:
        with open(args.json, "w") as f:
            results = {"samples_per_s": rates, "median": medians, "ratio": ratio, "bytes_per_transition": buffers}
            json.dump({"args": vars(args), **results}, f, indent=1)


if __name__ == "__main__":
    main()
