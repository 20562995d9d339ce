"""What shapes the representation: each weighted loss term's share of the gradient norm on f, or with f frozen on the
state adapter over its states (``policy_kwargs=dict(state_adapter=True)``), for a saved model.

The model trains on for ``--steps`` more env steps (from its own weights, an empty replay) with
``grad_share_interval=1``, and the shares the algorithm logs at each update (``train/grad_share_*``, the norms in
``train/grad_norm_{f,adapter}_*``) are averaged. The model file is not changed.

    python benchmarks/grad_shares.py runs/ours8as_s0/checkpoints/model_49998_steps.zip --train-houses 8
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from typing import Any

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import sb3_infonav  # noqa: F401  (registers the environments)
from sb3_infonav import InfoNavA2C


def grad_shares(model: InfoNavA2C, steps: int) -> dict[str, float]:
    """Each logged gradient share and norm, averaged over the updates of ``steps`` more env steps of ``model``."""
    model.grad_share_interval = 1
    model.set_logger(configure(None, []))
    logged: dict[str, list[float]] = defaultdict(list)
    record = model.logger.record

    def keep(key: str, value: Any, *args: Any, **kwargs: Any) -> None:
        if key.startswith(("train/grad_share_", "train/grad_norm_")):
            logged[key].append(float(value))
        record(key, value, *args, **kwargs)

    model.logger.record = keep  # type: ignore[method-assign]
    model.learn(steps, reset_num_timesteps=False)
    if not logged:
        raise ValueError("no gradient shares were logged: the model has neither a trained f nor a state adapter")
    return {key: float(np.mean(values)) for key, values in sorted(logged.items())}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="a saved InfoNavA2C .zip")
    parser.add_argument("--env", default="InfoNav/SynthHouse-v0")
    parser.add_argument("--train-houses", type=int, default=None, help="env kwarg train_houses (the model's run's)")
    parser.add_argument("--n-envs", type=int, default=6)
    parser.add_argument("--steps", type=int, default=1200, help="env steps to train on (default 1200: 20 updates)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="also write the shares here")
    args = parser.parse_args(argv)
    env_kwargs = {} if args.train_houses is None else {"train_houses": args.train_houses}
    env = make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed, env_kwargs=env_kwargs)
    model = InfoNavA2C.load(args.model, env=env, device="cpu")
    shares = grad_shares(model, args.steps)
    for key, value in shares.items():
        print(f"{key:40s} {value:.4f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"model": args.model, "steps": args.steps, "shares": shares}, fh, indent=1)


if __name__ == "__main__":
    main()
