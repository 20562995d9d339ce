"""What bounds the acting forward's matrix products: each linear layer of the default SynthHouse model timed at the
rows it sees in a rollout step and at the training batch's (not a test; numbers vary by machine).

    python benchmarks/bench_linear.py [--n-envs 6] [--n-steps 10] [--calls 500] [--repeats 5] [--threads 1] [--json FILE]

Forward hooks record, for one rollout call of the policy, each ``nn.Linear`` it runs and the rows of its input (a
batch of ``--n-envs`` observations; the fusion's layers see 4 views per observation; the frozen f's own layers do not
run, its states of the batch's images being cached). Each layer is then timed with
random inputs under no_grad, the variants alternating within each repeat (median µs per call):
- ``F.linear`` at the rollout's rows (what acting does);
- MKL's packed GEMM at the same rows (``torch.ops.mkl._mkl_linear`` on weights reordered once by
  ``_mkl_reorder_linear_weight``, as a frozen inference graph would: the packing a GEMM does per call is gone);
- ``F.linear`` at ``--n-steps`` times the rows (a training pass over the rollout's batch).
Throughput is reported as GFLOP/s and as GB/s of weights read. If a call at the rollout's rows reads its weights at
a rate the packed GEMM does not raise, and ten times the rows cost far less than ten times the time, the acting
forward is bound by reading the weights, not by arithmetic or packing.
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time

import torch as th
import torch.nn.functional as F
from _machine import describe_cpu  # benchmarks/_machine.py (the script's folder)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import obs_as_tensor
from torch import nn

import sb3_infonav  # noqa: F401
from sb3_infonav import InfoNavA2C

#: the model of the default config (zoo_configs/infonav_a2c.yml, SynthHouse)
POLICY = dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion="match")


def acting_layers(policy: nn.Module, obs) -> list[tuple[str, int, int, int]]:
    """(name, in_features, out_features, input rows) of each linear layer one rollout call runs, in call order."""
    names = {m: n for n, m in policy.named_modules()}
    seen: list[tuple[str, int, int, int]] = []

    def hook(module: nn.Linear, inputs, _output) -> None:
        seen.append(
            (names[module], module.in_features, module.out_features, inputs[0].reshape(-1, module.in_features).shape[0])
        )

    handles = [m.register_forward_hook(hook) for m in policy.modules() if isinstance(m, nn.Linear)]
    try:
        with th.no_grad():
            policy(obs)
    finally:
        for h in handles:
            h.remove()
    return seen


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n-envs", type=int, default=6)
    p.add_argument("--n-steps", type=int, default=10, help="rollout steps: the training batch is n_steps x the rows")
    p.add_argument("--calls", type=int, default=500, help="calls per timed repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    th.set_num_threads(args.threads)
    th.manual_seed(0)

    model = InfoNavA2C("MultiInputPolicy", make_vec_env("InfoNav/SynthHouse-v0", args.n_envs, seed=0), policy_kwargs=POLICY)
    model.policy.set_training_mode(False)
    obs = obs_as_tensor(model.env.reset(), model.device)
    with th.no_grad():
        model.policy(obs)  # the frozen f caches the batch's states: the layers of a warm rollout step are what is left
    layers = acting_layers(model.policy, obs)
    variants = ("F.linear", "MKL packed", f"F.linear x{args.n_steps} rows")
    results = []
    with th.no_grad():
        for name, n_in, n_out, rows in layers:
            w, b = th.randn(n_out, n_in), th.randn(n_out)
            x, x_train = th.randn(rows, n_in), th.randn(rows * args.n_steps, n_in)
            packed = th.ops.mkl._mkl_reorder_linear_weight(w, rows)
            exact = th.equal(F.linear(x, w, b), th.ops.mkl._mkl_linear(x, packed, w, b, rows))
            calls = {
                variants[0]: lambda x=x, w=w, b=b: F.linear(x, w, b),
                variants[1]: lambda x=x, w=w, b=b, packed=packed, rows=rows: th.ops.mkl._mkl_linear(x, packed, w, b, rows),
                variants[2]: lambda x=x_train, w=w, b=b: F.linear(x, w, b),
            }
            us: dict[str, list[float]] = {v: [] for v in variants}
            for call in calls.values():
                for _ in range(20):
                    call()
            for _ in range(args.repeats):
                for v, call in calls.items():
                    t0 = time.perf_counter()
                    for _ in range(args.calls):
                        call()
                    us[v].append(1e6 * (time.perf_counter() - t0) / args.calls)
            med = {v: statistics.median(t) for v, t in us.items()}
            results.append(
                dict(
                    name=name,
                    in_features=n_in,
                    out_features=n_out,
                    rows=rows,
                    us=med,
                    packed_equal=exact,
                    weight_bytes=4 * n_in * n_out,
                )
            )

    cpu = describe_cpu()
    print(f"CPU: {cpu['model']}, {cpu['cores']} cores, L3 {cpu['l3_cache']}; {args.threads} torch threads")
    print(f"{'layer':46s} {'in x out':>11s} {'rows':>5s}  " + "  ".join(f"{v:>18s}" for v in variants) + "  (µs)")
    for r in results:
        print(
            f"{r['name']:46s} {r['in_features']:5d}x{r['out_features']:<5d} {r['rows']:5d}  "
            + "  ".join(f"{r['us'][v]:18.1f}" for v in variants)
        )
    totals = {v: sum(r["us"][v] for r in results) for v in variants}
    weights = sum(r["weight_bytes"] for r in results)
    flops = {v: sum(2 * r["in_features"] * r["out_features"] * r["rows"] for r in results) for v in variants}
    flops[variants[2]] *= args.n_steps
    summary = {
        v: {"us": totals[v], "gflop_per_s": flops[v] / totals[v] / 1e3, "weight_gb_per_s": weights / totals[v] / 1e3}
        for v in variants
    }
    print(f"all {len(results)} layers, {weights / 2**20:.1f} MB of float32 weights:")
    for v, s in summary.items():
        print(
            f"  {v:18s} {s['us']:8.1f} µs   {s['gflop_per_s']:6.1f} GFLOP/s   weights read at {s['weight_gb_per_s']:5.1f} GB/s"
        )
    print(
        f"  the packed GEMM gives the same outputs bit for bit in {sum(r['packed_equal'] for r in results)} "
        f"of {len(results)} layers"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "command": "python benchmarks/bench_linear.py " + shlex.join(sys.argv[1:]),
                    "args": vars(args),
                    "cpu": cpu,
                    "layers": results,
                    "summary": summary,
                },
                f,
                indent=1,
            )


if __name__ == "__main__":
    main()
