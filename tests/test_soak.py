"""Soak test: train with SubprocVecEnv for a long time and check that memory stays flat.

Run it as a test (30 minutes; ``SB3_INFONAV_SOAK_MINUTES`` shortens it)::

    python -m pytest -m slow tests/test_soak.py

or as a script that writes the RSS samples to a JSON file::

    python tests/test_soak.py --minutes 30 --json docs/results/soak.json

The run trains the SynthHouse default model (f frozen, its state cache on) with 2 SubprocVecEnv workers and
checkpoints every 20k steps. Once a minute it samples the resident set size of the trainer and of each worker.

The bound: after a warm-up of a third of the run (the frozen f's cache fills with the states of the images seen,
bounded by the dataset's size), the anonymous memory of all processes (see :func:`memory`) may grow by at most
``max(64 MiB, 5%)`` of its value at that point. A leak of one rollout's images per update (1.4 MiB with 2 envs
at 64x64) would exceed it within a minute. The total RSS is recorded as well.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

import sb3_infonav  # noqa: F401  (env ids, also in the workers, which import this module as their __main__)

MIB = 2**20


def memory() -> dict[str, int]:
    """RSS and its anonymous part (RSS less file-backed and shared pages) of this process and of its children
    (the SubprocVecEnv workers), in bytes.

    The workers memory-map the scene caches, so their RSS also counts the pages of the dataset read so far: page
    cache, bounded by the dataset's size and given back under pressure. A leak shows in the anonymous part.
    """
    import psutil

    out = {"rss": 0, "anon": 0, "rss_main": 0}
    for i, proc in enumerate([psutil.Process(), *psutil.Process().children(recursive=True)]):
        try:
            m = proc.memory_info()
        except psutil.NoSuchProcess:
            continue
        out["rss"] += m.rss
        out["anon"] += m.rss - m.shared
        if i == 0:
            out["rss_main"] = m.rss
    return out


def soak(minutes: float, env_id: str = "InfoNav/SynthHouse-v0", n_envs: int = 2, sample_s: float = 60.0) -> dict[str, Any]:
    """Train for ``minutes`` and return the RSS samples and the verdict."""
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from sb3_infonav import InfoNavA2C
    from sb3_infonav.cli.train import ZOO_KEYS, load_section, parse_policy_kwargs, resolve_config_path

    th.set_num_threads(1)
    hp = load_section(resolve_config_path("infonav_a2c.yml"), env_id)
    kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs.get("policy_kwargs"))
    env = make_vec_env(env_id, n_envs=n_envs, seed=0, env_kwargs={"split": "train"}, vec_env_cls=SubprocVecEnv)
    model = InfoNavA2C(hp.get("policy", "MultiInputPolicy"), env, seed=0, device="cpu", **kwargs)
    samples: list[dict[str, Any]] = []
    start = time.monotonic()

    def sample() -> None:
        mem = memory()
        extractor = model.policy.features_extractor
        samples.append(
            {
                "minute": round((time.monotonic() - start) / 60, 2),
                "timesteps": int(model.num_timesteps),
                "rss_mib": round(mem["rss"] / MIB, 1),
                "anon_mib": round(mem["anon"] / MIB, 1),
                "rss_main_mib": round(mem["rss_main"] / MIB, 1),
                "f_cache_entries": len(getattr(extractor, "_state_cache", {})),
            }
        )
        print(json.dumps(samples[-1]), flush=True)

    class Sampler(BaseCallback):
        def _on_step(self) -> bool:
            elapsed = time.monotonic() - start
            if elapsed >= len(samples) * sample_s:
                sample()
            return elapsed < minutes * 60

    with tempfile.TemporaryDirectory() as tmp:
        checkpoints = CheckpointCallback(max(1, 20_000 // n_envs), tmp, name_prefix="soak")
        model.learn(10**12, callback=[Sampler(), checkpoints])
    sample()
    env.close()

    warm_at = minutes / 3
    warm = next(s for s in samples if s["minute"] >= warm_at)
    after = [s for s in samples if s["minute"] >= warm_at]
    bound = max(64.0, 0.05 * warm["anon_mib"])
    peak = max(samples, key=lambda s: s["rss_mib"])
    return {
        "env": env_id,
        "n_envs": n_envs,
        "vec_env": "SubprocVecEnv",
        "minutes": samples[-1]["minute"],
        "timesteps": samples[-1]["timesteps"],
        "rss_start_mib": samples[0]["rss_mib"],
        "rss_warm_mib": warm["rss_mib"],
        "rss_peak_mib": peak["rss_mib"],
        "rss_peak_minute": peak["minute"],
        "rss_end_mib": samples[-1]["rss_mib"],
        "anon_start_mib": samples[0]["anon_mib"],
        "anon_warm_mib": warm["anon_mib"],
        "anon_peak_mib": max(s["anon_mib"] for s in samples),
        "anon_end_mib": samples[-1]["anon_mib"],
        "rss_growth_after_warmup_mib": round(max(s["rss_mib"] for s in after) - warm["rss_mib"], 1),
        "growth_after_warmup_mib": round(max(s["anon_mib"] for s in after) - warm["anon_mib"], 1),
        "bound_mib": round(bound, 1),
        "torch": th.__version__,
        "samples": samples,
    }


def flat(result: dict[str, Any]) -> bool:
    return result["growth_after_warmup_mib"] <= result["bound_mib"]


@pytest.mark.slow
def test_memory_stays_flat_over_a_long_run():
    pytest.importorskip("psutil")
    result = soak(float(os.environ.get("SB3_INFONAV_SOAK_MINUTES", 30)))
    assert len(result["samples"]) >= 3
    assert flat(result), {k: v for k, v in result.items() if k != "samples"}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--env", default="InfoNav/SynthHouse-v0")
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="write the samples and the verdict here")
    a = parser.parse_args()
    res = soak(a.minutes, a.env, a.n_envs)
    res["flat"] = flat(res)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(res, indent=1))
    print(json.dumps({k: v for k, v in res.items() if k != "samples"}, indent=1))
    sys.exit(0 if res["flat"] else 1)
