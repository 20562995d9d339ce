"""Where the acting forward's time goes: the default SynthHouse model against SB3's ``A2C("MultiInputPolicy")``, one
rollout step's batch (not a test; numbers vary by machine).

    python benchmarks/bench_acting.py [--n-envs 6] [--calls 500] [--repeats 5] [--warmup 3000] [--threads 1] [--compile]
        [--json FILE]

Both models first train ``--warmup`` env steps (so that the frozen f's cache holds the images of the batch), then
``policy(obs)`` is timed on one fixed batch of ``--n-envs`` observations, as SB3's rollout calls it (no_grad, the
models alternating within each repeat; median ms per call). For each it also reports the weights of the linear
layers a call runs through (counted by forward hooks, once) and, from ``torch.profiler``, the share of the call's
CPU time spent in matrix products (``aten::addmm``/``aten::mm``): if that share is most of it and the weights are
many megabytes, the acting forward is bound by reading the weights, which no cache or batching of a single env
step shortens; only fewer parameters or a lower precision would. A third row times the InfoNav call with its actions
drawn through SB3's CategoricalDistribution (a torch ``Categorical`` built and checked each call), as
``InfoNavPolicy.forward`` drew them before it computed the same draw directly. ``--compile`` adds a row with everything
after f (``act_on_features``: fusion, posterior, generator, controller and the draw) compiled by ``torch.compile``
(inductor's C++ kernels, one graph for the batch's fixed shape; f's cache lookup stays eager), after checking that it
gives the eager call's argmax actions and values.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import shlex
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import obs_as_tensor
from torch import nn
from torch.profiler import ProfilerActivity, profile

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C

#: the model of the default config (zoo_configs/infonav_a2c.yml, SynthHouse)
POLICY = dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion="match")
MATMULS = ("aten::addmm", "aten::mm", "aten::bmm", "aten::matmul")
SB3_SAMPLING = "InfoNavA2C, actions via SB3's Categorical"
COMPILED = "InfoNavA2C, act_on_features compiled"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n-envs", type=int, default=6)
    p.add_argument("--calls", type=int, default=500, help="policy calls per timed repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--warmup", type=int, default=3000, help="env steps each model trains first")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--compile", action="store_true", help="also time the acting pass after f under torch.compile")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    th.set_num_threads(args.threads)

    def env():
        return make_vec_env("InfoNav/SynthHouse-v0", args.n_envs, seed=0)

    common = dict(n_steps=10, seed=0, device="cpu")
    models = {
        "InfoNavA2C (default config's model)": InfoNavA2C("MultiInputPolicy", env(), policy_kwargs=POLICY, **common),
        "SB3 A2C MultiInputPolicy": A2C("MultiInputPolicy", env(), **common),
    }
    batches = {}
    for name, model in models.items():
        model.learn(args.warmup)
        batches[name] = obs_as_tensor(model.env.reset(), model.device)  # as collect_rollouts passes it

    ours = "InfoNavA2C (default config's model)"
    # the same call through SB3's CategoricalDistribution, as InfoNavPolicy.forward drew its actions before
    calls = {name: functools.partial(model.policy, batches[name]) for name, model in models.items()}
    calls[SB3_SAMPLING] = functools.partial(sample_through_distribution, models[ours].policy, batches[ours])
    compile_s = None
    if args.compile:
        calls[COMPILED], compile_s = compiled_call(models[ours].policy, batches[ours])
    ms: dict[str, list[float]] = {name: [] for name in calls}
    with th.no_grad():
        for call in calls.values():
            for _ in range(20):
                call()
        for _ in range(args.repeats):
            for name, call in calls.items():
                t0 = time.perf_counter()
                for _ in range(args.calls):
                    call()
                ms[name].append(1e3 * (time.perf_counter() - t0) / args.calls)
        report = {}
        for name, model in models.items():
            report[name] = {
                "median_ms": statistics.median(ms[name]),
                "linear_weight_mb": linear_weight_bytes(model.policy, batches[name]) / 2**20,
                "matmul_share": matmul_share(model.policy, batches[name]),
            }
    print(
        f"policy(obs) at a batch of {args.n_envs}, {args.threads} torch threads "
        f"(median of {args.repeats} x {args.calls} calls):"
    )
    for name, r in report.items():
        print(
            f"  {name:36s} {r['median_ms']:6.2f} ms   linear weights read {r['linear_weight_mb']:5.1f} MB   "
            f"matrix products {100 * r['matmul_share']:.0f}% of the call's CPU time"
        )
    for name in (SB3_SAMPLING, COMPILED) if args.compile else (SB3_SAMPLING,):
        report[name] = {"median_ms": statistics.median(ms[name])}
        print(f"  {name:36s} {report[name]['median_ms']:6.2f} ms")
    if args.compile:
        ratios = [e / c for e, c in zip(ms[ours], ms[COMPILED])]
        report[COMPILED].update(compile_s=compile_s, median_speedup_of_repeats=statistics.median(ratios))
        print(
            f"  compiled against eager: {statistics.median(ratios):.3f}x (median of the repeats' ratios), "
            f"compiled in {compile_s:.1f} s"
        )
    keys = cache_key_ms(batches[ours], args.calls, args.repeats)
    print(
        f"cache keys of the call's {keys['images']} images: SHA-256 (InfoNavExtractor's) {keys['sha256']:.3f} ms, "
        f"BLAKE2b-128 of a bytes copy {keys['blake2b']:.3f} ms"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "command": "python benchmarks/bench_acting.py " + shlex.join(sys.argv[1:]),
                    "args": vars(args),
                    "ms_per_call": ms,
                    "models": report,
                    "cache_key_ms": keys,
                },
                f,
                indent=1,
            )


def sample_through_distribution(policy, obs):
    """InfoNavPolicy's rollout call with its actions drawn by SB3's CategoricalDistribution (a torch Categorical)."""
    latent, _ = policy.mlp_extractor(policy.extract_features(obs))
    distribution = policy._get_action_dist_from_latent(latent)
    actions = distribution.get_actions()
    return actions, policy.value_net(latent), distribution.log_prob(actions)


def compiled_call(policy, obs) -> tuple[Callable[[], Any], float]:
    """``policy(obs)`` with ``act_on_features`` compiled, and the seconds its first call took to compile; refuses a
    compiled graph whose argmax actions or values differ from the eager call's."""
    compiled = th.compile(policy.act_on_features, dynamic=False)
    with th.no_grad():
        features = policy.extract_features(obs)
        t0 = time.perf_counter()
        got = compiled(features, True)
        seconds = time.perf_counter() - t0
        want = policy.act_on_features(features, True)
    if not th.equal(got[0], want[0]) or not th.allclose(got[1], want[1], atol=1e-5):
        raise RuntimeError("the compiled acting pass differs from the eager one")

    def call():
        return compiled(policy.extract_features(obs))

    return call, seconds


def cache_key_ms(obs, calls: int, repeats: int) -> dict:
    """Median ms to key a call's images for the frozen f's cache: SHA-256 of each image buffer in place (what
    InfoNavExtractor does) against BLAKE2b-128 of a bytes copy of each (its keys before)."""
    images = th.cat([v for k, v in obs.items() if k != "prev_action"])
    images = images.reshape(len(images), -1).numpy()
    hashes = {
        "sha256": lambda: [hashlib.sha256(row).digest() for row in images],
        "blake2b": lambda: [hashlib.blake2b(row.tobytes(), digest_size=16).digest() for row in images],
    }
    ms: dict[str, list[float]] = {name: [] for name in hashes}
    for _ in range(repeats):
        for name, fn in hashes.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            ms[name].append(1e3 * (time.perf_counter() - t0) / calls)
    return {"images": len(images), **{name: statistics.median(v) for name, v in ms.items()}}


def linear_weight_bytes(policy: nn.Module, obs) -> int:
    """Bytes of the weights of the linear layers one call of ``policy(obs)`` runs (each counted once per run)."""
    seen: dict[int, int] = {}

    def hook(module: nn.Module, _inputs, _output) -> None:
        seen[id(module)] = sum(p.numel() * p.element_size() for p in module.parameters(recurse=False))

    handles = [m.register_forward_hook(hook) for m in policy.modules() if isinstance(m, nn.Linear)]
    try:
        policy(obs)
    finally:
        for h in handles:
            h.remove()
    return sum(seen.values())


def matmul_share(policy: nn.Module, obs, calls: int = 50) -> float:
    """Share of the CPU time of ``calls`` calls of ``policy(obs)`` that is spent in matrix products (self time)."""
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(calls):
            policy(obs)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    return sum(e.self_cpu_time_total for e in events if e.key in MATMULS) / total


if __name__ == "__main__":
    main()
