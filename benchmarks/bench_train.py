"""Training throughput of InfoNavA2C against plain SB3 A2C (not a test; numbers vary by machine).

    python benchmarks/bench_train.py [--env InfoNav/SynthHouse-v0] [--n-envs 6] [--steps 1200] [--repeats 5] [--warmup N]
        [--policy-kwargs "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128))"]
        [--algo-kwargs "dict(replay_size=30000, replay_steps=4, visibility_coef=1.0)"] [--bfloat16] [--reencode]
        [--json FILE]

Three models train on the same env with the same n_envs and n_steps:
- InfoNavA2C with InfoNavPolicy and its full loss (f also encodes x^gt_{t+1}, and each distinct image of a
  batch once);
- SB3's ``A2C("MultiInputPolicy")``: NatureCNN per image key (CombinedExtractor), SB3's own buffer;
- SB3's A2C with TDA3CPolicy (the same f as InfoNavA2C, fusion and controller without imagination);
- with ``--bfloat16``, also InfoNavA2C with ``autocast="bfloat16"`` (its passes of training in bfloat16);
- with ``--reencode``, also InfoNavA2C with a frozen f's training pass looking the rollout's images up again
  rather than reading the features the rollout buffer kept from acting (the same losses and gradients).

The repeats alternate between the models so that a slow phase of a shared machine hits all alike; the
report is the median samples/s of each, the ratios of the medians and the medians of each repeat's ratios (the
steadier of the two where the machine's speed changes from one repeat to the next), the split of InfoNavA2C's
time (env, acting forward, training forward, backward, optimizer, replay, the rest), the rollout buffers' bytes per
transition and the CPU.
``--algo-kwargs`` passes InfoNavA2C's own settings (replay, the visibility term); the SB3 models have no
counterpart, so with replay the ratio compares unequal work per sample: what a default run pays against
plain A2C.
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time

import torch as th
from _machine import describe_cpu  # benchmarks/_machine.py (the script's folder)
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
    p.add_argument(
        "--warmup",
        type=int,
        default=0,
        help="samples each model trains before the timing (a frozen f's cache of image states then holds what a "
        "long run's does; 0: two rollouts, first-call overheads only)",
    )
    p.add_argument("--encoder", default="light")
    p.add_argument("--policy-kwargs", default="dict()", help="InfoNavPolicy / TDA3CPolicy kwargs (a dict expression)")
    p.add_argument(
        "--algo-kwargs", default="dict()", help="InfoNavA2C kwargs (a dict expression), e.g. the default config's replay"
    )
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--bfloat16", action="store_true", help="also time InfoNavA2C with autocast='bfloat16'")
    p.add_argument(
        "--reencode",
        action="store_true",
        help="also time InfoNavA2C with its frozen f looking each rollout's images up again in the training pass, "
        "as before the rollout buffer kept the acting pass's features",
    )
    p.add_argument("--subproc", action="store_true", help="SubprocVecEnv instead of DummyVecEnv")
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    th.set_num_threads(args.threads)

    vec_env_cls = SubprocVecEnv if args.subproc else DummyVecEnv
    common = dict(n_steps=args.n_steps, seed=0, device=args.device, learning_rate=1e-4)
    extra = eval(args.policy_kwargs, {"dict": dict})
    algo_kwargs = eval(args.algo_kwargs, {"dict": dict})
    tda3c_kwargs = {k: v for k, v in extra.items() if k in ("state_dim", "controller_arch")}

    def env():
        return make_vec_env(args.env, args.n_envs, seed=0, env_kwargs={"resolution": args.resolution}, vec_env_cls=vec_env_cls)

    def infonav(**overrides) -> InfoNavA2C:
        kwargs = {**common, **algo_kwargs, **overrides}
        return InfoNavA2C("MultiInputPolicy", env(), policy_kwargs={"encoder": args.encoder, **extra}, **kwargs)

    models = {
        "InfoNavA2C": infonav(),
        **({"InfoNavA2C-bf16": infonav(autocast="bfloat16")} if args.bfloat16 else {}),
        **({"InfoNavA2C-reencode": infonav()} if args.reencode else {}),
        "A2C-MultiInput": A2C("MultiInputPolicy", env(), **common),
        "A2C-TDA3C": A2C(TDA3CPolicy, env(), policy_kwargs={"encoder": args.encoder, **tda3c_kwargs}, **common),
    }
    if args.reencode:
        models["InfoNavA2C-reencode"].rollout_buffer.keep_features(None)
    batch = args.n_envs * args.n_steps
    steps = max(batch, args.steps // batch * batch)
    cpu = describe_cpu()
    print(f"CPU: {cpu['model']}, {cpu['cores']} cores, L3 {cpu['l3_cache']}, bfloat16 features {cpu['bf16_flags']}")
    print(
        f"{args.env} at {args.resolution}x{args.resolution}, {args.n_envs} envs ({vec_env_cls.__name__}), "
        f"n_steps {args.n_steps}, encoder {args.encoder!r}, {args.threads} torch threads, device {args.device}; "
        f"{steps} samples x {args.repeats} repeats"
    )
    for name, model in models.items():
        n_params = sum(p.numel() for p in model.policy.parameters())
        print(f"  {name:11s} {type(model.policy).__name__}: {n_params / 1e6:.2f} M parameters")
        model.learn(max(2 * batch, args.warmup))  # warm-up: allocations, first-call overheads, the state cache
    cached = len(getattr(models["InfoNavA2C"].policy.features_extractor, "_state_cache", {}))
    print(f"  InfoNavA2C's frozen f holds the states of {cached} distinct images after the warm-up")
    ours = [name for name in models if name.startswith("InfoNavA2C")]
    splits = {name: time_split(models[name]) for name in ours}

    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.repeats):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates[name].append(steps / (time.perf_counter() - t0))

    medians = {name: statistics.median(r) for name, r in rates.items()}
    pairs = [(a, b) for a in ours for b in models if b not in ours]
    if args.bfloat16:
        pairs.append(("InfoNavA2C-bf16", "InfoNavA2C"))
    if args.reencode:
        pairs.append(("InfoNavA2C", "InfoNavA2C-reencode"))
    ratios = {f"{a} / {b}": medians[a] / medians[b] for a, b in pairs}
    # a shared machine's speed changes within seconds (up to 2x here): each repeat's models ran back to back, so the
    # ratio within a repeat compares them in the same phase, and their median is the steadier measure
    paired = {f"{a} / {b}": statistics.median(x / y for x, y in zip(rates[a], rates[b])) for a, b in pairs}
    buffers = {name: rollout_bytes_per_transition(model.rollout_buffer) for name, model in models.items()}
    print("training samples/s (median of repeats; all repeats):")
    for name in models:
        print(f"  {name:15s} {medians[name]:8.1f}   [{', '.join(f'{r:.1f}' for r in rates[name])}]")
    for name, r in ratios.items():
        print(f"  ratio {name}: {r:.2f} (of the medians); {paired[name]:.2f} (the median of the repeats' ratios)")
    shares = {}
    for name, split in splits.items():
        total = split.pop("total")
        shares[name] = {k: v / total for k, v in split.items()}
        print(
            f"{name} time split over all timed repeats: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in shares[name].items())
        )
    print("rollout buffer bytes per transition: " + ", ".join(f"{k} {v:.0f}" for k, v in buffers.items()))
    if args.json:
        with open(args.json, "w") as f:
            results = {
                "samples_per_s": rates,
                "median": medians,
                "ratios": ratios,
                "paired_ratios": paired,
                "time_split": shares["InfoNavA2C"],
                **({"time_split_bf16": shares["InfoNavA2C-bf16"]} if args.bfloat16 else {}),
                **({"time_split_reencode": shares["InfoNavA2C-reencode"]} if args.reencode else {}),
                "cached_states_after_warmup": cached,
            }
            json.dump(
                {
                    "command": "python benchmarks/bench_train.py " + shlex.join(sys.argv[1:]),
                    "args": vars(args),
                    "cpu": cpu,
                    **results,
                    "bytes_per_transition": buffers,
                },
                f,
                indent=1,
            )


def time_split(model: InfoNavA2C) -> dict[str, float]:
    """Wrap the parts of an InfoNavA2C update with timers; the dict fills as the model learns."""
    parts = ("env", "acting forward", "training forward", "backward", "optimizer", "replay", "rest", "total")
    t = dict.fromkeys(parts, 0.0)

    def timed(fn, key):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                t[key] += time.perf_counter() - t0

        return wrapper

    model.env.step = timed(model.env.step, "env")
    # a rollout step runs policy.forward, or the same two halves apart where the buffer keeps the features
    model.policy.extract_features = timed(model.policy.extract_features, "acting forward")
    model.policy.act_on_features = timed(model.policy.act_on_features, "acting forward")
    model.loss_terms = timed(model.loss_terms, "training forward")
    step = model.policy.optimizer.step
    model.policy.optimizer.step = timed(step, "optimizer")
    train = model.train
    learn = model.learn

    def train_wrapper():
        t0 = time.perf_counter()
        before = t["training forward"] + t["optimizer"] + t["replay"]
        train()
        t["backward"] += time.perf_counter() - t0 - (t["training forward"] + t["optimizer"] + t["replay"] - before)

    def learn_wrapper(*a, **k):
        t0 = time.perf_counter()
        out = learn(*a, **k)
        t["total"] += time.perf_counter() - t0
        t["rest"] = t["total"] - sum(v for key, v in t.items() if key not in ("total", "rest"))
        return out

    def replay_wrapper(*a, **k):
        # the replay's forward, backward and optimizer steps all count as replay
        t0, optimizer_before = time.perf_counter(), t["optimizer"]
        try:
            return replay(*a, **k)
        finally:
            t["optimizer"] = optimizer_before
            t["replay"] += time.perf_counter() - t0

    replay = model._replay
    model._replay = replay_wrapper
    model.train = train_wrapper
    model.learn = learn_wrapper
    return t


if __name__ == "__main__":
    main()
