"""``model.predict`` at a batch of one, as evaluation and validation call it (not a test; numbers vary by machine).

    python benchmarks/bench_predict.py [--calls 300] [--repeats 9] [--threads 1] [--json FILE]

The default SynthHouse model (untrained: the time does not depend on the weights) predicts one fixed observation
of a validation house. Two variants alternate within each repeat: the policies' ``set_training_mode``, which skips
``nn.Module.train`` when every module is already in the mode, and SB3's, which walks all modules on every call.
Reported: the median ms per call of each, and the median of the repeats' ratios.
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.policies import BaseModel

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C
from sb3_infonav.policies import _SharedEncoderPolicy

#: the model of the default config (zoo_configs/infonav_a2c.yml, SynthHouse)
POLICY = dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion="match")


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=300)
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    th.set_num_threads(args.threads)
    env = gym.make("InfoNav/SynthHouse-v0", split="val")
    model = InfoNavA2C("MultiInputPolicy", env, policy_kwargs=POLICY, seed=0, device="cpu")
    obs, _ = env.reset(seed=0)
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    variants = {"skip when unchanged": _SharedEncoderPolicy.set_training_mode, "SB3's walk": BaseModel.set_training_mode}
    times: dict[str, list[float]] = {name: [] for name in variants}
    try:
        for _ in range(args.repeats):
            for name, method in variants.items():
                _SharedEncoderPolicy.set_training_mode = method  # type: ignore[method-assign]
                for _ in range(20):
                    model.predict(batch)
                t = time.perf_counter()
                for _ in range(args.calls):
                    model.predict(batch)
                times[name].append((time.perf_counter() - t) / args.calls * 1e3)
    finally:
        _SharedEncoderPolicy.set_training_mode = variants["skip when unchanged"]  # type: ignore[method-assign]
    ratios = [w / s for s, w in zip(times["skip when unchanged"], times["SB3's walk"])]
    result = {
        "command": shlex.join(["python", "benchmarks/bench_predict.py", *(argv if argv is not None else sys.argv[1:])]),
        "threads": args.threads,
        "ms_per_call": {name: round(statistics.median(t), 4) for name, t in times.items()},
        "samples_ms": {name: [round(x, 4) for x in t] for name, t in times.items()},
        "walk_over_skip_median_of_repeats": round(statistics.median(ratios), 3),
    }
    for name, ms in result["ms_per_call"].items():
        print(f"{name:22s} {ms:.3f} ms a call")
    print(f"SB3's walk / skip, median of the repeats' ratios: {result['walk_over_skip_median_of_repeats']:.3f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    return result


if __name__ == "__main__":
    main()
