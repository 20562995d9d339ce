"""Where a trained policy stops: its probability of stop at goal states and elsewhere, sampling as in evaluation.

Most failed episodes end in a wrong stop. This separates a policy that cannot tell a goal state from a state
that merely shows the goal object (the two stop probabilities close together) from one that stops at random.

    python benchmarks/stop_check.py runs/default_s0/best_model.zip --split train --episodes 150

With ``--stop-threshold TAU`` it samples as ``sb3-infonav evaluate --stop-threshold TAU`` does, and its episode ends
tell the step-limit episodes that passed through a goal state (a stop there was not taken) from those that never
reached one (the search failed).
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
from sb3_infonav.policies import mask_unlikely_stop
from sb3_infonav.scenes.scene_graph import STOP
from sb3_infonav.validation import check_stop_threshold


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--split", default="train")
    p.add_argument("--targets", default="known")
    p.add_argument("--episodes", type=int, default=150)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--stop-threshold", type=float, default=0.0, help="sample stop only at probability >= this")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    try:
        check_stop_threshold(args.stop_threshold, "--stop-threshold")
    except ValueError as e:
        raise SystemExit(str(e)) from None
    model = InfoNavA2C.load(args.model, device="cpu")
    # a loaded policy is in training mode: state dropout would hide part of every state, as predict() never does
    model.policy.set_training_mode(False)
    env = gym.make(args.env, split=args.split, targets=args.targets)
    rng = np.random.default_rng(args.seed)
    th.manual_seed(args.seed)
    groups = {"goal": [], "goal object in front, not a goal": [], "other": []}
    stops = {k: 0 for k in groups}
    ends = {"success": 0, "wrong stop": 0, "step limit, a goal state passed": 0, "step limit, no goal state reached": 0}
    best_p_stop_passed: list[float] = []  # the highest stop probability at a goal state, per step-limit episode
    for episode in range(args.episodes):
        obs, info = env.reset(seed=args.seed * 100_000 + episode)
        done = False
        at_goal: list[float] = []
        while not done:
            with th.no_grad():
                probs = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution.probs
                sampled = mask_unlikely_stop(probs, args.stop_threshold)[0].numpy()
            probs = probs[0].numpy()
            action = int(rng.choice(len(sampled), p=sampled / sampled.sum()))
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
            if group == "goal":
                at_goal.append(float(probs[STOP]))
            done = terminated or truncated
        if info["is_success"]:
            ends["success"] += 1
        elif terminated:
            ends["wrong stop"] += 1
        elif at_goal:
            ends["step limit, a goal state passed"] += 1
            best_p_stop_passed.append(max(at_goal))
        else:
            ends["step limit, no goal state reached"] += 1
    result = {
        "command": f"python benchmarks/stop_check.py {args.model} --split {args.split} --targets {args.targets} "
        f"--episodes {args.episodes} --seed {args.seed}"
        + (f" --stop-threshold {args.stop_threshold:g}" if args.stop_threshold else ""),
        "success_rate": ends["success"] / args.episodes,
        "ends": {k: round(v / args.episodes, 4) for k, v in ends.items()},
        "median_best_p_stop_at_a_passed_goal": round(float(np.median(best_p_stop_passed)), 4) if best_p_stop_passed else None,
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
