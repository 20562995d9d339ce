"""Where the package finds its data files (``envs/``, ``zoo_configs/``) and its scene caches; a scene's split."""

from __future__ import annotations

import json
import os
import re
from functools import cache
from pathlib import Path
from typing import Any

PACKAGE_DATA = Path(__file__).resolve().parent / "data"


def env_definition_path(name: str) -> Path:
    """``envs/<name>.json``: splits and goal classes of a dataset."""
    path = PACKAGE_DATA / "envs" / f"{name}.json"
    if not path.is_file():
        known = sorted(p.stem for p in (PACKAGE_DATA / "envs").glob("*.json"))
        raise FileNotFoundError(f"no environment definition {path.name} in {path.parent}; known: {known}")
    return path


@cache
def env_definition(name: str) -> dict[str, Any]:
    return json.loads(env_definition_path(name).read_text())


def zoo_configs_dir() -> Path:
    return PACKAGE_DATA / "zoo_configs"


def data_root() -> Path:
    """Root of converted and generated datasets: ``$SB3_INFONAV_DATA`` or the user cache directory."""
    env = os.environ.get("SB3_INFONAV_DATA")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "sb3_infonav"


def split_of(definition: dict[str, Any], scene: str) -> str | None:
    """A scene's split by the dataset definition: listed names, or number ranges of the scene number.

    The number is the first group of ``definition["scene_number"]`` (default: trailing digits), modulo 100:
    AI2-THOR's ``FloorPlan226`` is living room 26. A name that does not match has no split.
    """
    pattern = definition.get("scene_number", r"(\d+)$")
    for split, members in definition.get("splits", {}).items():
        if isinstance(members, list) and len(members) == 2 and all(isinstance(m, int) for m in members):
            m = re.search(pattern, scene)
            if m and members[0] <= int(m.group(1)) % 100 <= members[1]:
                return split
        elif scene in members:
            return split
    return None
