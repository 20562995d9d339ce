"""The command line the model probes share: a saved InfoNavA2C, the split's env it is evaluated in, a JSON record."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sb3_infonav import evaluation as ev


def parser(doc: str, model_help: str, episodes: int | None, episodes_help: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("model", help=model_help)
    p.add_argument("--env", default="InfoNav/SynthHouse-v0")
    p.add_argument("--split", default="test")
    p.add_argument("--targets", default="known")
    p.add_argument("--episodes", type=int, default=episodes, help=episodes_help)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="write the result here")
    return p


def load(args: argparse.Namespace) -> tuple[Any, dict[str, Any], Any]:
    """The model, the env kwargs of its split (at the model's resolution) and one env of them."""
    model = ev.load_model(args.model, "infonav_a2c", "cpu")
    split = None if args.split == "all" else args.split  # as sb3-infonav evaluate: every scene
    env_kwargs: dict[str, Any] = {"split": split, "targets": args.targets}
    resolution = ev.model_resolution(model)
    if resolution is not None:
        env_kwargs["resolution"] = resolution
    env = ev.make_env(args.env, env_kwargs)
    ev.check_spaces(model, env)
    return model, env_kwargs, env


def write_record(args: argparse.Namespace, **fields: Any) -> None:
    """The probe's settings and ``fields`` as JSON at ``--json`` (nothing without it)."""
    if not args.json:
        return
    record = {"model": args.model, "env": args.env, "split": args.split, "targets": args.targets, "seed": args.seed}
    record.update(fields)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(record, indent=1))
