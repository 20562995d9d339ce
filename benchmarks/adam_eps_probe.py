"""How much of each module's Adam step does eps cut? Read from the optimizer state a saved model carries.

Adam moves a parameter by lr * m / (sqrt(v) + eps), m and v the running means of its gradient and squared gradient
(bias-corrected). Where sqrt(v) is far below eps the step shrinks by sqrt(v) / (sqrt(v) + eps): the module all but
stops learning, whatever its loss term says. Per module of the policy (the imagination's parts one by one), this
reports the median of sqrt(v), the share of entries with sqrt(v) below eps and the mean factor sqrt(v) / (sqrt(v) +
eps) by which eps scales their steps (1: no cut).

    python benchmarks/adam_eps_probe.py runs/houses40_s11/checkpoints/model_*_steps.zip runs/td40_s11/final_model.zip \
        --json docs/results/adam_eps_probe.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch as th

from sb3_infonav import evaluation as ev


def module_of(name: str) -> str:
    """``mlp_extractor.prior.trunk.0.weight`` -> ``mlp_extractor.prior``; ``action_net.weight`` -> ``action_net``."""
    parts = name.split(".")
    return ".".join(parts[:2]) if parts[0] == "mlp_extractor" else parts[0]


def probe(model: Any) -> dict[str, Any]:
    optimizer = model.policy.optimizer
    if not isinstance(optimizer, (th.optim.Adam, th.optim.AdamW)):
        raise ValueError(f"the probe reads Adam's moments; this model's optimizer is {type(optimizer).__name__}")
    eps, beta2 = optimizer.defaults["eps"], optimizer.defaults["betas"][1]
    rms: dict[str, list[th.Tensor]] = {}
    step = 0
    for name, param in model.policy.named_parameters():
        state = optimizer.state.get(param)
        if not state:
            continue  # frozen (f), or never stepped
        n = int(state["step"])  # each parameter's own: those only the A2C terms reach skip the replay's steps
        step = max(step, n)
        v_hat = state["exp_avg_sq"] / (1 - beta2**n)
        rms.setdefault(module_of(name), []).append(v_hat.sqrt().flatten())
    out: dict[str, Any] = {"eps": eps, "optimizer_steps": step, "modules": {}}
    for name, parts in rms.items():
        r = th.cat(parts)
        out["modules"][name] = {
            "n_parameters": r.numel(),
            "median_rms_grad": float(r.median()),
            "share_below_eps": float((r < eps).float().mean()),
            "mean_step_factor": float((r / (r + eps)).mean()),
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="+", help="InfoNavA2C .zip files saved with their optimizer (checkpoints, final models)")
    p.add_argument("--json", default=None, help="write the result here")
    args = p.parse_args()
    result = {}
    for path in args.models:
        out = probe(ev.load_model(path, "infonav_a2c", "cpu"))
        result[path] = out
        print(f"{path}: eps {out['eps']:g}, {out['optimizer_steps']} steps")
        for name, m in out["modules"].items():
            print(
                f"  {name:38s} median sqrt(v) {m['median_rms_grad']:.1e}  below eps {m['share_below_eps']:.2f}"
                f"  step factor {m['mean_step_factor']:.2f}"
            )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"result": result}, indent=1))


if __name__ == "__main__":
    main()
