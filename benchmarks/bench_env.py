"""Env throughput: steps/s and resets/s of GraphNavEnv in one process (not a test; numbers vary by machine).

    python benchmarks/bench_env.py [--env InfoNav/TestHouse-v0] [--steps 50000] [--repeats 5]

Actions are drawn up front so that only the env is timed. Resets are timed once every goal
field the tasks need is cached (a cold reset computes one field; that cost is reported too).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import sb3_infonav  # noqa: F401


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="InfoNav/TestHouse-v0")
    p.add_argument("--resolution", type=int, default=64)
    p.add_argument("--steps", type=int, default=50_000)
    p.add_argument("--resets", type=int, default=10_000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()

    env = gym.make(args.env, resolution=args.resolution).unwrapped
    obs, _ = env.reset(seed=0)
    print(f"{args.env}: {len(env.scene_names)} scene(s), image {obs['view_0'].shape}")
    rng = np.random.default_rng(0)
    # stop ends an episode: draw it rarely so that steps, not resets, dominate the step benchmark
    actions = rng.choice(7, size=args.steps, p=[0.19, 0.19, 0.19, 0.19, 0.115, 0.115, 0.01]).tolist()

    step_rates = []
    for _ in range(args.repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        step_rates.append(args.steps / (time.perf_counter() - t0))

    # cold: a fresh env computes each goal field on first use
    cold = gym.make(args.env, resolution=args.resolution).unwrapped
    t0 = time.perf_counter()
    n_cold = 200
    for i in range(n_cold):
        cold.reset(seed=i)
    cold_rate = n_cold / (time.perf_counter() - t0)

    for i in range(args.resets):  # warm the field cache
        env.reset(seed=i)
    reset_rates = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for i in range(args.resets):
            env.reset(seed=i)
        reset_rates.append(args.resets / (time.perf_counter() - t0))

    print(f"steps/s : median {statistics.median(step_rates):9,.0f}  (repeats: {', '.join(f'{r:,.0f}' for r in step_rates)})")
    print(f"resets/s: median {statistics.median(reset_rates):9,.0f}  (repeats: {', '.join(f'{r:,.0f}' for r in reset_rates)})")
    print(f"resets/s with cold goal fields (first 200 of a fresh env): {cold_rate:,.0f}")


if __name__ == "__main__":
    main()
