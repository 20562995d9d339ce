"""A policy file without pickles: ``sb3-infonav export MODEL.zip --out policy/`` and :func:`load_policy`.

An SB3 ``.zip`` holds pickles, and loading one from an untrusted source runs its code. An exported
policy is two files that hold data only::

    policy/policy.pt      the policy's state dict: ``torch.save`` of tensors, read with ``torch.load(weights_only=True)``
    policy/config.json    the policy class (one of :data:`EXPORTABLE`), its constructor kwargs, the spaces, the versions

:func:`load_policy` rebuilds the policy from them. Its ``predict`` gives the actions of the model's ``predict`` for
the same observations (and the same torch seed, for sampled actions); it needs no algorithm class and no env.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from torch import nn

from sb3_infonav.policies import GatedLSTMPolicy, InfoNavPolicy, TDA3CPolicy
from sb3_infonav.torch_layers import InfoNavExtractor

EXPORT_FORMAT = 1
WEIGHTS, CONFIG = "policy.pt", "config.json"
#: the policy classes an exported config may name (the loader builds nothing else)
EXPORTABLE: dict[str, type[InfoNavPolicy] | type[TDA3CPolicy] | type[GatedLSTMPolicy]] = {
    "InfoNavPolicy": InfoNavPolicy,
    "TDA3CPolicy": TDA3CPolicy,
    "GatedLSTMPolicy": GatedLSTMPolicy,
}
# constructor parameters that matter only for training (the optimizer) or that the loader sets itself
_NOT_EXPORTED = ("observation_space", "action_space", "lr_schedule", "optimizer_class", "optimizer_kwargs")


def _space_to_json(space: spaces.Space, name: str) -> dict[str, Any]:
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {k: _space_to_json(s, f"{name}[{k!r}]") for k, s in space.spaces.items()}}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        low, high = np.unique(space.low), np.unique(space.high)
        if len(low) != 1 or len(high) != 1:
            raise ValueError(f"cannot export {name}: a Box with per-element bounds ({space})")
        return {
            "type": "Box",
            "low": low[0].item(),
            "high": high[0].item(),
            "shape": list(space.shape),
            "dtype": str(space.dtype),
        }
    raise ValueError(f"cannot export {name}: {type(space).__name__} spaces are not supported")


def _space_from_json(d: Mapping[str, Any]) -> spaces.Space:
    if d["type"] == "Dict":
        return spaces.Dict({k: _space_from_json(v) for k, v in d["spaces"].items()})
    if d["type"] == "Discrete":
        return spaces.Discrete(int(d["n"]), start=int(d.get("start", 0)))
    if d["type"] == "Box":
        return spaces.Box(d["low"], d["high"], tuple(d["shape"]), np.dtype(d["dtype"]))
    raise ValueError(f"unknown space type {d['type']!r}")


def _to_json(key: str, value: Any) -> Any:
    """A constructor kwarg as JSON; classes by name, and only those the loader can rebuild without unpickling."""
    if isinstance(value, type):
        if issubclass(value, nn.Module) and getattr(nn, value.__name__, None) is value:
            return {"torch.nn": value.__name__}
        if value is InfoNavExtractor:
            return {"sb3_infonav": "InfoNavExtractor"}
        raise ValueError(f"cannot export policy kwarg {key}={value!r}: only torch.nn activations and InfoNavExtractor")
    if isinstance(value, (tuple, list)):
        return [_to_json(key, v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _to_json(f"{key}.{k}", v) for k, v in value.items()}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ValueError(f"cannot export policy kwarg {key}={value!r}: not a JSON value")


def _from_json(value: Any) -> Any:
    if isinstance(value, dict) and set(value) == {"torch.nn"}:
        cls = getattr(nn, value["torch.nn"], None)
        if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
            raise ValueError(f"unknown torch.nn class {value['torch.nn']!r}")
        return cls
    if isinstance(value, dict) and set(value) == {"sb3_infonav"}:
        if value["sb3_infonav"] != "InfoNavExtractor":
            raise ValueError(f"unknown sb3_infonav class {value['sb3_infonav']!r}")
        return InfoNavExtractor
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    return value


def export_policy(model: Any, out: str | os.PathLike[str]) -> Path:
    """Write ``model.policy`` (``model.ema_policy`` when it averages its parameters, or a policy) as ``policy.pt``
    and ``config.json`` in the directory ``out``.

    The directory is written under a temporary name and renamed when complete; an existing one is replaced.

    :param model: an :class:`~sb3_infonav.InfoNavA2C` (or any SB3 model) whose policy is one of :data:`EXPORTABLE`,
        or such a policy
    :param out: the directory to write
    :return: ``out``
    """
    from sb3_infonav import __version__
    from sb3_infonav.scenes.scene_graph import replace_directory

    # a model that averages its parameters (ema_decay) acts with the average, and so does its export
    policy = getattr(model, "ema_policy", None) or getattr(model, "policy", model)
    name = type(policy).__name__
    if EXPORTABLE.get(name) is not type(policy):
        raise ValueError(f"cannot export a {type(policy).__module__}.{name} policy; export handles {sorted(EXPORTABLE)}")
    kwargs = {k: _to_json(k, v) for k, v in policy._get_constructor_parameters().items() if k not in _NOT_EXPORTED}
    config = {
        "format": EXPORT_FORMAT,
        "policy_class": name,
        "policy_kwargs": kwargs,
        "observation_space": _space_to_json(policy.observation_space, "the observation space"),
        "action_space": _space_to_json(policy.action_space, "the action space"),
        "sb3_infonav_version": __version__,
        "torch_version": th.__version__,
    }
    state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        th.save(state, tmp / WEIGHTS)
        (tmp / CONFIG).write_text(json.dumps(config, indent=1))
        replace_directory(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def load_policy(
    path: str | os.PathLike[str], device: th.device | str = "cpu"
) -> InfoNavPolicy | TDA3CPolicy | GatedLSTMPolicy:
    """Rebuild an exported policy; nothing is unpickled (``torch.load(weights_only=True)``, JSON).

    :param path: the directory written by :func:`export_policy` / ``sb3-infonav export``
    :param device: torch device
    :return: the policy in evaluation mode; act with ``policy.predict(obs, deterministic=...)``
    """
    from sb3_infonav import __version__

    root = Path(path)
    weights, config_path = root / WEIGHTS, root / CONFIG
    if not weights.is_file() or not config_path.is_file():
        raise FileNotFoundError(f"{root} is not an exported policy: expected {WEIGHTS} and {CONFIG} (sb3-infonav export)")
    try:
        config = json.loads(config_path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{config_path} is not valid JSON ({e})") from None
    fmt = config.get("format")
    if not isinstance(fmt, int) or fmt > EXPORT_FORMAT:
        raise ValueError(
            f"{config_path} has export format {fmt!r} (written by sb3-infonav {config.get('sb3_infonav_version', '?')}); "
            f"this sb3-infonav {__version__} reads format {EXPORT_FORMAT} and older"
        )
    cls = EXPORTABLE.get(config.get("policy_class", ""))
    if cls is None:
        raise ValueError(f"{config_path}: policy_class {config.get('policy_class')!r} is not one of {sorted(EXPORTABLE)}")
    policy = cls(
        _space_from_json(config["observation_space"]),  # type: ignore[arg-type]
        _space_from_json(config["action_space"]),  # type: ignore[arg-type]
        lambda _: 0.0,  # no optimizer step ever runs
        **{k: _from_json(v) for k, v in config["policy_kwargs"].items()},
    )
    try:
        state = th.load(weights, map_location=device, weights_only=True)
    except Exception as e:  # a truncated or foreign file: torch's unpickler error
        raise ValueError(f"{weights} is not a tensor state dict that torch.load(weights_only=True) reads ({e})") from None
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        raise ValueError(f"{weights} does not fit the {cls.__name__} of {config_path}: {str(e).splitlines()[0]}") from None
    policy.to(device)
    policy.set_training_mode(False)
    return policy


def _export(args: argparse.Namespace) -> int:
    from sb3_infonav.evaluation import load_model

    model = load_model(args.model, args.algo, device="cpu")
    out = export_policy(model, args.out)
    print(f"wrote {out / WEIGHTS} and {out / CONFIG}; load with sb3_infonav.load_policy({str(out)!r})")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export",
        help="write a model's policy as tensors and JSON, loadable without pickles",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("model", help="the saved model (.zip) to export; it is unpickled, so export only models you trust")
    p.add_argument("--out", required=True, help="directory to write (replaced if it exists)")
    p.add_argument("--algo", default="auto", help="SB3 class to load MODEL with (default auto)")
    p.set_defaults(func=_export)


__all__ = ["EXPORTABLE", "export_policy", "load_policy"]
