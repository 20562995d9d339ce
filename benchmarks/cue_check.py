"""How fast do the class defaults learn the cue env (tests/cue_env.py), per learning rate and critic-head init?

    python benchmarks/cue_check.py [--updates 100] [--json docs/results/cue_check.json]

The cue env paints the oracle action into the front view; the model (``InfoNavA2C("MultiInputPolicy", env)`` at
each learning rate, seed 0, 6 envs of 28x28 images) trains with its full loss and its accuracy on 300 fresh states
is measured every 10 updates. The default suite's learning check asks >= 0.95 within 100 updates.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

import torch as th
from stable_baselines3.common.env_util import make_vec_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from cue_env import CueEnv, cue_accuracy  # noqa: E402

from sb3_infonav import InfoNavA2C  # noqa: E402

VARIANTS = {f"RMSprop {lr:g}, value gain {gain:g}": (lr, gain) for lr in (1e-4, 1e-3) for gain in (1.0, 0.01)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--updates", type=int, default=100)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    th.set_num_threads(args.threads)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    results = {}
    for name, (lr, gain) in VARIANTS.items():
        env = make_vec_env(lambda: CueEnv(size=28), n_envs=6, seed=0)
        policy_kwargs = dict(value_init_gain=gain)
        model = InfoNavA2C("MultiInputPolicy", env, seed=0, device="cpu", learning_rate=lr, policy_kwargs=policy_kwargs)
        curve = {}
        while model._n_updates < args.updates:
            model.learn(10 * model.n_steps * model.n_envs, reset_num_timesteps=False)
            curve[model._n_updates] = round(cue_accuracy(model, size=28), 3)
        results[name] = curve
        print(f"{name:30s} " + " ".join(f"{u}:{a:.2f}" for u, a in curve.items()), flush=True)
    if args.json:
        out = {"command": "python benchmarks/cue_check.py " + shlex.join(sys.argv[1:]), "commit": commit, "variants": results}
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
