"""Can the stop decision be read from f's states? A probe on frozen encoders.

Success needs a stop within the success distance of the place the target image was taken, with the goal in the
front view. Among the views that show an object, this probe asks an MLP over [f(view), f(target view)] (and,
as a Siamese variant, their product and absolute difference) whether stopping there would succeed: trained on
pairs from the training houses, scored on pairs from the validation houses (balanced accuracy and ROC AUC).

    python benchmarks/stop_probe.py runs/default_s0/encoder.pt runs/place_s0/encoder.pt --out docs/results/stop_probe.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch as th
from torch import nn

from sb3_infonav.pretrain import load_encoder, scene_images
from sb3_infonav.torch_layers import make_encoder


def stop_pairs(scenes, images, f, targets_per_object: int, seed: int, thumbnail: int = 0):
    """f's states of every image (with a ``thumbnail`` x ``thumbnail`` average-pooled copy of the image appended,
    when > 0), and (view, target view, stopping succeeds) index pairs."""
    rng = np.random.default_rng(seed)
    states, views, targets, labels, offset = [], [], [], [], 0
    for scene, im in zip(scenes, images):
        x = th.from_numpy(np.array(im)).permute(0, 3, 1, 2)
        with th.no_grad():
            state = th.cat([f(x[i : i + 512].float() / 255.0) for i in range(0, len(x), 512)])
            if thumbnail:
                state = th.cat([state, nn.functional.adaptive_avg_pool2d(x.float() / 255.0, thumbnail).flatten(1)], 1)
            states.append(state)
        pos = np.asarray(scene.positions)[np.asarray(scene.location)]
        for o in scene.objects:
            seen = scene.target_views(o.id)
            if len(seen) < 4:
                continue
            for tv in rng.choice(seen, size=min(targets_per_object, len(seen)), replace=False):
                views.append(offset + seen)
                targets.append(np.full(len(seen), offset + tv))
                labels.append(np.linalg.norm(pos[seen] - pos[tv], axis=1) <= scene.success_distance + 1e-6)
        offset += len(im)
    cat = lambda a: th.as_tensor(np.concatenate(a))  # noqa: E731
    return th.cat(states), cat(views), cat(targets), cat(labels).float()


def scores(logits: th.Tensor, y: th.Tensor) -> dict[str, float]:
    pred = logits > 0
    balanced = 0.5 * (pred[y == 1].float().mean() + (~pred[y == 0]).float().mean()).item()
    ranks = th.empty(len(logits), dtype=th.float64)
    ranks[th.argsort(logits)] = th.arange(1, len(logits) + 1, dtype=th.float64)
    npos = y.sum().item()
    auc = (ranks[y == 1].sum().item() - npos * (npos + 1) / 2) / (npos * (len(y) - npos))
    return {"balanced_accuracy": round(balanced, 4), "auc": round(auc, 4)}


def probe(train, val, siamese: bool, steps: int, seed: int) -> dict[str, dict[str, float]]:
    th.manual_seed(seed)
    d = train[0].shape[1]
    width = (4 if siamese else 2) * d
    net = nn.Sequential(nn.Linear(width, 256), nn.ReLU(), nn.Linear(256, 128), nn.ReLU(), nn.Linear(128, 1))
    opt = th.optim.Adam(net.parameters(), lr=1e-3)

    def inputs(states, views, targets):
        a, b = states[views], states[targets]
        return th.cat([a, b, a * b, (a - b).abs()] if siamese else [a, b], 1)

    states, views, targets, y = train
    pos_weight = (1 - y.mean()) / y.mean()
    for _ in range(steps):
        i = th.randint(len(y), (512,))
        logits = net(inputs(states, views[i], targets[i])).squeeze(1)
        loss = nn.functional.binary_cross_entropy_with_logits(logits, y[i], pos_weight=pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with th.no_grad():
        return {name: scores(net(inputs(*data[:3])).squeeze(1), data[3]) for name, data in (("train", train), ("val", val))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("encoders", nargs="+", help="encoder weights written by `sb3-infonav pretrain` or a train run")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--thumbnail", type=int, default=0, help="append an N x N average-pooled image to f's states")
    p.add_argument("--out", default=None, help="JSON file for the results")
    args = p.parse_args()
    train_scenes, val_scenes = scene_images(args.env, "train"), scene_images(args.env, "val")
    command = "python benchmarks/stop_probe.py " + " ".join(args.encoders)
    results = {"command": command + (f" --thumbnail {args.thumbnail}" if args.thumbnail else ""), "encoders": {}}
    for path in args.encoders:
        pe = load_encoder(path)
        c = pe.config
        f = make_encoder(c["encoder"], c["image_shape"], c["state_dim"])
        f.load_state_dict(pe.state_dict)
        f.eval()
        train = stop_pairs(*train_scenes, f, 6, args.seed, args.thumbnail)
        val = stop_pairs(*val_scenes, f, 6, args.seed + 1, args.thumbnail)
        row = {
            "pretrain": {k: c.get(k, 0.0) for k in ("epochs", "geometry_coef", "place_coef", "augment")},
            "thumbnail": args.thumbnail,
            "held_out_class_f1": pe.history[-1].get("held_out_f1") if pe.history else None,
            "pairs": {"train": len(train[3]), "val": len(val[3]), "val_positive_share": round(val[3].mean().item(), 4)},
        }
        for kind, siamese in (("concat", False), ("siamese", True)):
            row[kind] = probe(train, val, siamese, args.steps, args.seed)
        results["encoders"][path] = row
        print(path, json.dumps({k: row[k] for k in ("pretrain", "held_out_class_f1", "concat", "siamese")}))
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
