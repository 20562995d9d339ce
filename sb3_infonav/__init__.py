"""sb3-infonav: information-theoretically regularized visual navigation (Wu et al., RA-L 2021) for Stable-Baselines3."""

import importlib
from pathlib import Path

from sb3_infonav.envs import GraphNavEnv, register_envs
from sb3_infonav.envs.registration import preload_in_forkserver_workers
from sb3_infonav.scenes.tasks import NavTask

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()

register_envs()
preload_in_forkserver_workers()

# The learning side (torch, Stable-Baselines3) is imported on first use: a process that only makes the envs
# (a SubprocVecEnv worker, a script around gym.make) starts in a fraction of a second instead of seconds.
_LAZY = {
    "InfoNavA2C": "sb3_infonav.infonav_a2c",
    "InfoNavPolicy": "sb3_infonav.policies",
    "TDA3CPolicy": "sb3_infonav.policies",
    "GatedLSTMPolicy": "sb3_infonav.policies",
    "export_policy": "sb3_infonav.export",
    "load_policy": "sb3_infonav.export",
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'sb3_infonav' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [
    "GatedLSTMPolicy",
    "GraphNavEnv",
    "InfoNavA2C",
    "InfoNavPolicy",
    "NavTask",
    "TDA3CPolicy",
    "__version__",
    "export_policy",
    "load_policy",
]
