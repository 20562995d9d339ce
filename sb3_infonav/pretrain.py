"""Pretraining f on the objects visible in each view, for a frozen encoder with cached features.

Zhu et al.'s TD-A3C navigates from frozen ResNet features cached per state. Here f itself is pretrained,
on the training houses only, to say which object classes are visible in an image (the dataset's visible-
object sets: the classes of the objects within visibility distance covering enough of the image), a
multi-label cross-entropy. Frozen afterwards (``freeze_encoder=True``), f encodes each distinct image once
for the whole run, so an update of the navigation model is MLP-only: on a CPU that is the difference
between thousands and millions of updates.

    scenes = training_scenes("InfoNav/SynthHouse-v0")
    result = pretrain_encoder(scenes, state_dim=256, epochs=8)
    save_encoder(result, "encoder.pt")   # tensors only; load_encoder() reads it with weights_only=True
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_infonav.scenes.scene_graph import SceneGraph
from sb3_infonav.torch_layers import SpectralConvEncoder, make_encoder

ENCODER_FORMAT = 1


@dataclass
class PretrainedEncoder:
    """f's weights and what they were trained on.

    :param state_dict: f's parameters and buffers
    :param config: encoder preset or kwargs, state_dim, image shape (C, H, W), classes
    :param history: per epoch: training loss, and on held-out scenes the accuracy of every class decision
        and the mean F1 over classes
    """

    state_dict: dict[str, th.Tensor]
    config: dict[str, Any]
    history: list[dict[str, float]] = field(default_factory=list)

    def __repr__(self) -> str:
        c = self.config
        return f"PretrainedEncoder({c.get('encoder')!r}, state_dim={c.get('state_dim')}, images={c.get('image_shape')})"


def visible_class_labels(scene: SceneGraph, classes: Sequence[str]) -> np.ndarray:
    """(S, len(classes)) float32 multi-hot: the classes of the objects visible in each state's front view."""
    index = {c: i for i, c in enumerate(classes)}
    class_of = {o.id: index.get(o.name, -1) for o in scene.objects}
    ptr, ids = np.asarray(scene.visible_ptr), np.asarray(scene.visible_ids)
    rows = np.repeat(np.arange(scene.num_states), np.diff(ptr))
    cols = np.array([class_of.get(int(i), -1) for i in ids], dtype=np.int64)
    keep = cols >= 0
    labels = np.zeros((scene.num_states, len(classes)), np.float32)
    labels[rows[keep], cols[keep]] = 1.0
    return labels


def visible_class_geometry(scene: SceneGraph, classes: Sequence[str], visibility_distance: float = 1.5) -> np.ndarray:
    """(S, len(classes), 3) float32: per visible class, its nearest instance's distance (in units of
    ``visibility_distance``) and the sine and cosine of its bearing from the heading; NaN where the class is not
    visible or the scene has no object positions.

    Object classes alone say *what* is in view; whether the agent stands where the target image was taken
    (the success test) depends on *where* it is, so f also learns how far away and how far off-centre it is.
    """
    index = {c: i for i, c in enumerate(classes)}
    out = np.full((scene.num_states, len(classes), 3), np.nan, np.float32)
    ptr, ids = np.asarray(scene.visible_ptr), np.asarray(scene.visible_ids)
    rows = np.repeat(np.arange(scene.num_states), np.diff(ptr))
    objects = {o.id: o for o in scene.objects}
    cols = np.array([index.get(objects[int(i)].name, -1) if int(i) in objects else -1 for i in ids], np.int64)
    placed = np.array([int(i) in objects and objects[int(i)].position is not None for i in ids], bool)
    keep = (cols >= 0) & placed
    if not keep.any():
        return out
    rows, cols = rows[keep], cols[keep]
    obj = np.array([objects[int(i)].position for i in ids[keep]], np.float64)
    agent = np.asarray(scene.positions, np.float64)[np.asarray(scene.location)[rows]]
    heading = np.deg2rad(np.asarray(scene.heading, np.float64)[rows])
    d = obj - agent
    # heading is clockwise from north; the floor plane's y axis points south
    fwd = np.stack([np.sin(heading), -np.cos(heading)], axis=1)
    bearing = np.arctan2(fwd[:, 0] * d[:, 1] - fwd[:, 1] * d[:, 0], (fwd * d).sum(axis=1))
    dist = np.linalg.norm(d, axis=1) / visibility_distance
    # the nearest instance of each class: write the farthest first so that the nearest overwrites it
    order = np.argsort(-dist)
    r, c = rows[order], cols[order]
    out[r, c, 0] = dist[order]
    out[r, c, 1] = np.sin(bearing[order])
    out[r, c, 2] = np.cos(bearing[order])
    return out


def place_triples(scenes: Sequence[SceneGraph], anchors_per_object: int = 8, seed: int = 0) -> np.ndarray:
    """(N, 3) int64 indices into the scenes' concatenated images: an anchor view of an object, a view of the same
    object from within the success distance of the anchor's location (stopping there would succeed), and one from
    farther away (a wrong stop: the object in sight, the place wrong). The stop decision is this comparison.
    """
    rng = np.random.default_rng(seed)
    triples, offset = [], 0
    for scene in scenes:
        pos = np.asarray(scene.positions)[np.asarray(scene.location)]
        for o in scene.objects:
            views = scene.target_views(o.id)
            if len(views) < 3:
                continue
            for anchor in rng.choice(views, size=min(anchors_per_object, len(views)), replace=False):
                near = np.linalg.norm(pos[views] - pos[anchor], axis=1) <= scene.success_distance + 1e-6
                near_others = views[near & (views != anchor)]
                far = views[~near]
                if len(near_others) and len(far):
                    k = min(len(near_others), len(far), 4)
                    a = np.full(k, anchor)
                    triples.append(np.stack([a, rng.choice(near_others, k), rng.choice(far, k)], 1) + offset)
        offset += scene.num_states
    return np.concatenate(triples) if triples else np.zeros((0, 3), np.int64)


def _images_and_labels(images: Sequence[np.ndarray], scenes: Sequence[SceneGraph], classes: Sequence[str]):
    x = np.concatenate([np.asarray(im) for im in images])
    y = np.concatenate([visible_class_labels(s, classes) for s in scenes])
    return x, y


def _geometry(scenes: Sequence[SceneGraph], classes: Sequence[str]) -> np.ndarray:
    return np.concatenate([visible_class_geometry(s, classes) for s in scenes])


def scene_images(
    env_id: str, split: str, env_kwargs: Mapping[str, Any] | None = None
) -> tuple[list[SceneGraph], list[np.ndarray]]:
    """The scenes of an env's split and their images exactly as the agent sees them (modality, resolution)."""
    import gymnasium as gym

    import sb3_infonav  # noqa: F401  (env ids)

    env = gym.make(env_id, **{**(env_kwargs or {}), "split": split}).unwrapped
    runtimes = list(env._runtimes.values())
    return [rt.scene for rt in runtimes], [rt.images for rt in runtimes]


def _f1(logits: th.Tensor, y: th.Tensor) -> tuple[float, float]:
    pred = logits > 0
    acc = (pred == (y > 0.5)).float().mean().item()
    tp = (pred & (y > 0.5)).sum(0).float()
    fp = (pred & (y < 0.5)).sum(0).float()
    fn = (~pred & (y > 0.5)).sum(0).float()
    present = (y > 0.5).any(0)
    f1 = (2 * tp / (2 * tp + fp + fn).clamp(min=1))[present].mean().item() if present.any() else float("nan")
    return acc, f1


def augment_images(x: th.Tensor, generator: th.Generator, shift: int = 4, jitter: float = 0.2) -> th.Tensor:
    """Random shifts and photometric jitter of a float (N, C, H, W) batch in [0, 1], for an f that generalizes.

    f sees a few dozen training houses (32 or 80 on SynthHouse); unseen houses differ in their lighting, wall and
    floor colours and the exact framing of each view. Each image is shifted by up to ``shift`` pixels (edge
    padding, as DrQ), its brightness and contrast scaled by factors in [1 - jitter, 1 + jitter] and each channel by
    [1 - jitter / 2, 1 + jitter / 2].
    No flips: they would invert the bearing that the geometry head learns.
    """
    n, c, h, w = x.shape
    if shift > 0:
        padded = F.pad(x, (shift, shift, shift, shift), mode="replicate")
        dy, dx = th.randint(0, 2 * shift + 1, (2, n), generator=generator)
        rows = (dy[:, None] + th.arange(h))[:, None, :, None].expand(n, c, h, w + 2 * shift)
        x = padded.gather(2, rows)
        cols = (dx[:, None] + th.arange(w))[:, None, None, :].expand(n, c, h, w)
        x = x.gather(3, cols)
    u = lambda *size: 2 * th.rand(*size, generator=generator) - 1  # noqa: E731  (uniform in [-1, 1])
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * (1 + jitter * u(n, 1, 1, 1)) + mean * (1 + jitter * u(n, 1, 1, 1))
    x = x * (1 + 0.5 * jitter * u(n, c, 1, 1))
    return x.clamp(0.0, 1.0)


def pretrain_encoder(
    train: tuple[Sequence[SceneGraph], Sequence[np.ndarray]],
    held_out: tuple[Sequence[SceneGraph], Sequence[np.ndarray]] | None = None,
    encoder: str | Mapping[str, Any] = "light",
    state_dim: int = 256,
    epochs: int = 8,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    geometry_coef: float = 0.0,
    place_coef: float = 0.0,
    augment: bool = False,
    pixel_mean: float = 0.0,
    device: str = "cpu",
    progress: bool = True,
) -> PretrainedEncoder:
    """Train f and a linear head to predict the visible object classes of every image of the training scenes.

    :param train: the training scenes and their images (uint8 (S, H, W, C) per scene), see :func:`scene_images`
    :param held_out: scenes and images to report accuracy and F1 on after each epoch (never trained on)
    :param encoder: f's preset or kwargs (as for :class:`~sb3_infonav.policies.InfoNavPolicy`)
    :param state_dim: size of f's states; must match the policy's ``state_dim``
    :param geometry_coef: weight of a second head's squared error on each visible class's distance and bearing
        (:func:`visible_class_geometry`); 0 trains on the classes alone
    :param place_coef: weight of a pair head's cross-entropy on "would stopping at this view succeed for that
        target view" (:func:`place_triples`, a quarter batch of triples per batch); 0 leaves it out
    :param augment: train on randomly shifted and colour-jittered images (:func:`augment_images`); the
        held-out scores are on the images as they are
    :param pixel_mean: f's input centring (:class:`~sb3_infonav.torch_layers.SpectralConvEncoder`), saved with its
        weights. 0 (default, unlike f trained by RL): the images as they are, the recipe with which every
        pretrained f of the results was measured
    """
    from tqdm.auto import tqdm

    scenes, images = train
    classes = sorted({o.name for s in scenes for o in s.objects})
    x, y = _images_and_labels(images, scenes, classes)
    image_shape = (x.shape[3], x.shape[1], x.shape[2])
    g = th.Generator().manual_seed(seed)
    th.manual_seed(seed)
    f = make_encoder(encoder, image_shape, state_dim, pixel_mean).to(device)
    head = nn.Linear(state_dim, len(classes)).to(device)
    geometry_head = nn.Linear(state_dim, 3 * len(classes)).to(device)
    # the pair head sees both states and their products and differences, as a Siamese comparison
    place_head = nn.Sequential(nn.Linear(4 * state_dim, 256), nn.ReLU(), nn.Linear(256, 1)).to(device)
    opt = th.optim.Adam(
        [*f.parameters(), *head.parameters(), *geometry_head.parameters(), *place_head.parameters()], lr=learning_rate
    )
    geometry = th.as_tensor(_geometry(scenes, classes)) if geometry_coef > 0 else None
    triples = th.as_tensor(place_triples(scenes, seed=seed)) if place_coef > 0 else None
    if triples is not None and len(triples) == 0:
        raise ValueError("place_coef > 0 needs objects seen from both near and far, and the training scenes have none")
    xt = th.as_tensor(x).permute(0, 3, 1, 2)  # uint8, channel-first as SB3 feeds images
    yt = th.as_tensor(y)
    pos = yt.mean(0).clamp(1e-3, 1 - 1e-3)
    pos_weight = ((1 - pos) / pos).sqrt().to(device)  # rare classes count more, without drowning the negatives
    held = None
    if held_out is not None:
        hx, hy = _images_and_labels(held_out[1], held_out[0], classes)
        held = (th.as_tensor(hx).permute(0, 3, 1, 2), th.as_tensor(hy))
    history = []
    bar = tqdm(
        total=epochs * ((len(xt) + batch_size - 1) // batch_size), desc="pretrain f", unit="batch", disable=not progress
    )
    start = time.perf_counter()
    for epoch in range(epochs):
        f.train()
        order = th.randperm(len(xt), generator=g)
        total = 0.0
        for i in range(0, len(xt), batch_size):
            idx = order[i : i + batch_size]
            if triples is not None:
                pick = triples[th.randint(len(triples), (batch_size // 4,), generator=g)]
                idx = th.cat([idx, pick.T.reshape(-1)])
            batch = xt[idx].float() / 255.0
            state = f((augment_images(batch, g) if augment else batch).to(device))
            if triples is not None:
                state, (anchor, near, far) = state[: -3 * len(pick)], state[-3 * len(pick) :].chunk(3)
                a, b = th.cat([anchor, anchor]), th.cat([near, far])
                same_place = place_head(th.cat([a, b, a * b, (a - b).abs()], 1)).squeeze(1)
                label = th.cat([th.ones(len(pick)), th.zeros(len(pick))]).to(device)
                idx = idx[: -3 * len(pick)]
            loss = F.binary_cross_entropy_with_logits(head(state), yt[idx].to(device), pos_weight=pos_weight)
            if geometry is not None:
                target = geometry[idx].to(device)
                seen = ~th.isnan(target)
                pred = geometry_head(state).view_as(target)
                loss = loss + geometry_coef * F.mse_loss(pred[seen], target[seen]) if seen.any() else loss
            if triples is not None:
                loss = loss + place_coef * F.binary_cross_entropy_with_logits(same_place, label)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            bar.update(1)
        row = {"epoch": epoch + 1, "train_loss": total / len(xt), "seconds": round(time.perf_counter() - start, 1)}
        if held is not None:
            f.eval()
            with th.no_grad():
                logits = th.cat(
                    [head(f(held[0][i : i + 1024].to(device).float() / 255.0)).cpu() for i in range(0, len(held[0]), 1024)]
                )
            row["held_out_accuracy"], row["held_out_f1"] = _f1(logits, held[1])
        history.append(row)
        bar.set_postfix({k: round(v, 3) for k, v in row.items() if k != "epoch"})
    bar.close()
    f.eval()
    config = {
        "format": ENCODER_FORMAT,
        "encoder": encoder if isinstance(encoder, str) else dict(encoder),
        "state_dim": state_dim,
        "image_shape": list(image_shape),
        "classes": classes,
        "epochs": epochs,
        "batch_size": batch_size,
        "learning_rate": learning_rate,
        "seed": seed,
        "geometry_coef": geometry_coef,
        "place_coef": place_coef,
        "augment": augment,
        "pixel_mean": pixel_mean,
        "train_scenes": [s.name for s in scenes],  # what it learnt from, so that a reuse can be checked
    }
    return PretrainedEncoder({k: v.detach().cpu() for k, v in f.state_dict().items()}, config, history)


def save_encoder(result: PretrainedEncoder, path: str | os.PathLike[str]) -> Path:
    """``path`` (tensors only, ``torch.save``) and ``path`` + ``.json`` (config and training history)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    th.save(result.state_dict, tmp)
    tmp.replace(path)
    Path(f"{path}.json").write_text(json.dumps({"config": result.config, "history": result.history}, indent=1))
    return path


def load_encoder(path: str | os.PathLike[str]) -> PretrainedEncoder:
    """Read :func:`save_encoder`'s files; the weights with ``weights_only=True`` (no pickled code)."""
    path = Path(path)
    meta_path = Path(f"{path}.json")
    if not path.is_file() or not meta_path.is_file():
        raise FileNotFoundError(
            f"encoder weights {path} (and {meta_path.name}) not found; make them with `sb3-infonav pretrain`"
        )
    meta = json.loads(meta_path.read_text())
    state = th.load(path, map_location="cpu", weights_only=True)
    return PretrainedEncoder(state, meta["config"], meta.get("history", []))


def load_into(f: SpectralConvEncoder, pretrained: PretrainedEncoder, source: str = "the pretrained encoder") -> None:
    """Copy pretrained weights into a policy's f, with a clear error when the shapes do not match."""
    mine = {k: tuple(v.shape) for k, v in f.state_dict().items()}
    # files saved before f recorded its input centring have none (f loads them as uncentred)
    theirs = {"pixel_mean": (), **{k: tuple(v.shape) for k, v in pretrained.state_dict.items()}}
    if mine != theirs:
        diff = sorted(k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k))[:4]
        raise ValueError(
            f"{source} does not fit this policy's f (encoder {pretrained.config.get('encoder')!r}, state_dim "
            f"{pretrained.config.get('state_dim')}, images {pretrained.config.get('image_shape')}); differing: {diff}"
        )
    f.load_state_dict(pretrained.state_dict)


def add_parser(subparsers: Any) -> None:
    """``sb3-infonav pretrain``: f for ``InfoNavA2C(encoder_weights=...)`` and ``freeze_encoder=True``."""
    p = subparsers.add_parser("pretrain", help="pretrain the encoder f on the objects visible in each view")
    p.add_argument("--env", default="InfoNav/SynthHouse-v0", help="env id whose train split f learns from")
    p.add_argument("--out", required=True, help="weights file to write (and OUT.json with the config and history)")
    p.add_argument("--encoder", default="light", help="f's preset: light (64x64, default) or paper")
    p.add_argument("--state-dim", type=int, default=256, help="size of f's states (the policy's state_dim)")
    p.add_argument("--resolution", type=int, default=None, help="image side (default: the env's)")
    p.add_argument(
        "--train-houses",
        type=int,
        default=None,
        help="SynthHouse training houses a category (env kwarg train_houses; the default config's: 40)",
    )
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--geometry-coef", type=float, default=0.0, help="weight of the distance and bearing of each visible class")
    p.add_argument(
        "--place-coef", type=float, default=0.0, help="weight of the same-place pair term (near vs far views of a goal)"
    )
    p.add_argument("--augment", action="store_true", help="train on randomly shifted and colour-jittered images")
    p.add_argument(
        "--pixel-mean", type=float, default=0.0, help="subtracted from the images in [0, 1] before f (default 0: as they are)"
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_pretrain_command)


def _pretrain_command(args: Any) -> int:
    env_kwargs = {} if args.resolution is None else {"resolution": args.resolution}
    if args.train_houses is not None:
        env_kwargs["train_houses"] = args.train_houses
    train = scene_images(args.env, "train", env_kwargs)
    try:
        held_out = scene_images(args.env, "val", env_kwargs)
    except ValueError:
        held_out = None
    result = pretrain_encoder(
        train,
        held_out,
        encoder=args.encoder,
        state_dim=args.state_dim,
        epochs=args.epochs,
        seed=args.seed,
        geometry_coef=args.geometry_coef,
        place_coef=args.place_coef,
        augment=args.augment,
        pixel_mean=args.pixel_mean,
        progress=not args.no_progress,
    )
    path = save_encoder(result, args.out)
    last = result.history[-1]
    held = f", held-out F1 {last['held_out_f1']:.3f}" if "held_out_f1" in last else ""
    print(
        f"Wrote {path} ({len(train[0])} training houses, {len(result.config['classes'])} classes, {args.epochs} epochs{held})"
    )
    return 0


__all__ = [
    "PretrainedEncoder",
    "augment_images",
    "load_encoder",
    "load_into",
    "place_triples",
    "pretrain_encoder",
    "save_encoder",
    "scene_images",
    "visible_class_geometry",
    "visible_class_labels",
]
