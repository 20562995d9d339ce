"""Run an exported policy in a plain loop: no SB3 algorithm class, no .zip, no pickle.

    sb3-infonav export runs/synthhouse/best_model.zip --out policy/
    python docs/run_exported_policy.py policy/ --env InfoNav/SynthHouse-v0 --split test --episodes 20

``load_policy`` reads ``policy/config.json`` (JSON) and ``policy/policy.pt`` (tensors, with
``torch.load(weights_only=True)``) and rebuilds the InfoNavPolicy network. On a robot, replace the env by the
camera: the policy needs the four views and the target image as HxWx3 uint8 arrays, and the previous action.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

from sb3_infonav import load_policy  # importing sb3_infonav also registers the InfoNav/* env ids

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("policy", help="directory written by `sb3-infonav export`")
parser.add_argument("--env", default="InfoNav/SynthHouse-v0")
parser.add_argument("--split", default="test")
parser.add_argument("--episodes", type=int, default=10)
parser.add_argument("--deterministic", action="store_true", help="most likely action instead of a sampled one")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()

policy = load_policy(args.policy)  # an InfoNavPolicy in eval mode, on the CPU
side = policy.observation_space["view_0"].shape[-1]  # the policy stores images channel-first
env = gym.make(args.env, split=args.split, resolution=side)
torch.manual_seed(args.seed)  # sampled actions (and the sampled z) draw from torch's generator

successes = []
for episode in range(args.episodes):
    obs, info = env.reset(seed=args.seed if episode == 0 else None)
    done, state = False, None  # state: a recurrent policy's (GatedLSTMPolicy), None to start an episode
    while not done:
        # obs: view_0..view_3 and target as (H, W, 3) uint8, prev_action as an int; no batch dimension needed
        action, state = policy.predict(obs, state, deterministic=args.deterministic)
        obs, reward, terminated, truncated, info = env.step(int(action))
        done = terminated or truncated
    successes.append(bool(info["is_success"]))
    outcome = "success" if successes[-1] else "failure"
    print(f"episode {episode}: {outcome} in {info['path_length']} actions, SPL {info['spl']:.2f}")
print(f"success rate {np.mean(successes):.2f} over {len(successes)} episodes")
