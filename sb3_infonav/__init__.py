"""sb3-infonav: information-theoretically regularized visual navigation (Wu et al., RA-L 2021) for Stable-Baselines3."""

from pathlib import Path

from sb3_infonav.envs import GraphNavEnv, register_envs
from sb3_infonav.envs.registration import preload_in_forkserver_workers
from sb3_infonav.export import export_policy, load_policy
from sb3_infonav.infonav_a2c import InfoNavA2C
from sb3_infonav.policies import InfoNavPolicy, TDA3CPolicy
from sb3_infonav.scenes.tasks import NavTask

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()

register_envs()
preload_in_forkserver_workers()

__all__ = [
    "GraphNavEnv",
    "InfoNavA2C",
    "InfoNavPolicy",
    "NavTask",
    "TDA3CPolicy",
    "__version__",
    "export_policy",
    "load_policy",
]
