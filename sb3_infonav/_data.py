"""Where the package finds its data files (``envs/``, ``zoo_configs/``) and its scene caches."""

from __future__ import annotations

import json
import os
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
