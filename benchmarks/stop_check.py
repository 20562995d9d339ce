"""Where a trained policy stops: its probability of stop at goal states and elsewhere, sampling as in evaluation.

Most failed episodes end in a wrong stop. This separates a policy that cannot tell a goal state from a state
that merely shows the goal object (the two stop probabilities close together) from one that stops at random.

    python benchmarks/stop_check.py runs/default_s0/best_model.zip --split train --episodes 150
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

import sb3_infonav  # noqa: F401  (env ids)
from sb3_infonav import InfoNavA2C
from sb3_infonav.scenes.scene_graph import STOP


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--split", default="train")
    p.add_argument("--targets", default="known")
    p.add_argument("--episodes", type=int, default=150)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    model = InfoNavA2C.load(args.model, device="cpu")
    # a loaded policy is in training mode: state dropout would hide part of every state, as predict() never does
    model.policy.set_training_mode(False)
    env = gym.make(args.env, split=args.split, targets=args.targets)
    rng = np.random.default_rng(args.seed)
    th.manual_seed(args.seed)
    groups = {"goal": [], "goal object in front, not a goal": [], "other": []}
    stops = {k: 0 for k in groups}
    successes = 0
    for episode in range(args.episodes):
        obs, info = env.reset(seed=args.seed * 100_000 + episode)
        done = False
        while not done:
            with th.no_grad():
                probs = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution.probs[0].numpy()
            action = int(rng.choice(len(probs), p=probs / probs.sum()))
            obs, _, terminated, truncated, info = env.step(action)
            # the info of step(a_t) carries the labels of s_t, the state the stop probability was read in
            group = (
                "goal"
                if info["oracle_shortest_actions"] >> STOP & 1
                else "goal object in front, not a goal"
                if info["goal_in_views"] & 1
                else "other"
            )
            groups[group].append(float(probs[STOP]))
            stops[group] += action == STOP
            done = terminated or truncated
        successes += bool(info["is_success"])
    result = {
        "command": f"python benchmarks/stop_check.py {args.model} --split {args.split} --targets {args.targets} "
        f"--episodes {args.episodes} --seed {args.seed}",
        "success_rate": successes / args.episodes,
        "states": {
            k: {"n": len(v), "mean_p_stop": round(float(np.mean(v)), 4), "stops": int(stops[k])}
            for k, v in groups.items()
            if v
        },
    }
    print(json.dumps(result, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
