"""Time of one replayed gradient step of the default SynthHouse model, by optimizer implementation and precision
(not a test; numbers vary by machine).

    python benchmarks/bench_replay_step.py [--steps 10] [--repeats 5] [--threads 1] [--json FILE]

A replay step (``InfoNavA2C.replay_step``: 256 transitions, the supervised terms, backward, optimizer) is most of
what the default job spends per update. The variants alternate within each repeat, so that a slow phase of a
shared machine hits all alike; the report is the median ms per step of each and its ratio to the first.

It also counts a step's floating-point operations (``torch.utils.flop_counter``) and times a large matrix product in
float32 and bfloat16 on the same threads: the step's GFLOP/s as a share of that peak says how much of its time is
arithmetic the model asks for, which only fewer operations or a lower precision can shorten.
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time

import torch as th
from _machine import bf16_flags  # benchmarks/_machine.py (the script's folder)
from stable_baselines3.common.env_util import make_vec_env
from torch.utils.flop_counter import FlopCounterMode

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C

POLICY = dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion="match")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=10, help="replay steps per timed repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--warmup", type=int, default=3000, help="env steps trained first, to fill the replay")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    th.set_num_threads(args.threads)
    env = make_vec_env("InfoNav/SynthHouse-v0", n_envs=6, seed=0)
    model = InfoNavA2C(
        "MultiInputPolicy",
        env,
        n_steps=10,
        learning_rate=5e-4,
        use_rms_prop=False,
        visibility_coef=1.0,
        replay_size=30000,
        replay_steps=4,
        replay_batch_size=256,
        seed=0,
        policy_kwargs=POLICY,
    )
    model.learn(args.warmup)
    params = list(model.policy.parameters())
    per_tensor = th.optim.Adam(params, lr=5e-4, eps=1e-5, foreach=False)
    fused = model.policy.optimizer  # the default: fused Adam
    variants = {
        "per-tensor Adam, float32": (per_tensor, None),
        "fused Adam, float32": (fused, None),
        "fused Adam, bfloat16 autocast": (fused, "bfloat16"),
    }
    with FlopCounterMode(display=False) as counter:
        model.replay_step()
    gflop = counter.get_total_flops() / 1e9
    ms: dict[str, list[float]] = {name: [] for name in variants}
    peak_ms: dict[str, list[float]] = {str(dtype).removeprefix("torch."): [] for dtype in PEAK_DTYPES}
    for _ in range(args.repeats):
        for name, (optimizer, autocast) in variants.items():
            model.policy.optimizer, model.autocast = optimizer, autocast
            t0 = time.perf_counter()
            for _ in range(args.steps):
                model.replay_step()
            ms[name].append(1e3 * (time.perf_counter() - t0) / args.steps)
        for dtype, times in zip(PEAK_DTYPES, peak_ms.values()):
            times.append(matmul_ms(dtype))
    medians = {name: statistics.median(v) for name, v in ms.items()}
    peak_gflops = {name: 2 * PEAK_SIDE**3 / 1e6 / statistics.median(v) for name, v in peak_ms.items()}
    first = next(iter(medians.values()))
    print(
        f"replay step of {model.replay_batch_size} transitions, {gflop:.2f} GFLOP, "
        f"{args.threads} torch threads (median of {args.repeats}):"
    )
    for name, m in medians.items():
        print(f"  {name:32s} {m:7.1f} ms   {first / m:.2f}x   {gflop / m * 1e3:6.1f} GFLOP/s")
    peaks = ", ".join(f"{k} {v:.1f} GFLOP/s" for k, v in peak_gflops.items())
    print(f"  peak of a {PEAK_SIDE} x {PEAK_SIDE} matrix product: {peaks}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "command": "python benchmarks/bench_replay_step.py " + shlex.join(sys.argv[1:]),
                    "args": vars(args),
                    "ms_per_step": ms,
                    "median_ms": medians,
                    "speedup_over_first": {name: first / m for name, m in medians.items()},
                    "gflop_per_step": gflop,
                    "gflops": {name: gflop / m * 1e3 for name, m in medians.items()},
                    "matmul_peak_gflops": peak_gflops,
                    "cpu_bf16_flags": bf16_flags(),
                },
                f,
                indent=1,
            )


PEAK_SIDE = 1024
PEAK_DTYPES = (th.float32, th.bfloat16)


def matmul_ms(dtype: th.dtype, repeats: int = 5) -> float:
    """ms of one PEAK_SIDE-square matrix product in ``dtype`` (the best of ``repeats``: the CPU's attainable rate)."""
    a, b = th.randn(PEAK_SIDE, PEAK_SIDE, dtype=dtype), th.randn(PEAK_SIDE, PEAK_SIDE, dtype=dtype)
    a @ b  # warm the kernel
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


if __name__ == "__main__":
    main()
