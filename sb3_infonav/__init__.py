"""sb3-infonav: information-theoretically regularized visual navigation (Wu et al., RA-L 2021) for Stable-Baselines3."""

from pathlib import Path

from sb3_infonav.envs import GraphNavEnv, NavTask, register_envs

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()

register_envs()

__all__ = ["GraphNavEnv", "NavTask", "__version__"]
