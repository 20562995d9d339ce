"""rl_zoo3 integration: ``infonav_a2c`` as a zoo algorithm, with a hyperparameter sampler for the regularizer.

``sb3-infonav zoo train ...`` and ``sb3-infonav zoo enjoy ...`` run rl_zoo3's own entry points with
the algorithm registered, so zoo YAML files, ``--gym-packages sb3_infonav`` and ``-optimize`` work::

    sb3-infonav zoo train --algo infonav_a2c --env InfoNav/SynthHouse-v0 \\
        --conf-file zoo_configs/infonav_a2c.yml --gym-packages sb3_infonav
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

ALGO_NAME = "infonav_a2c"


def _require_zoo() -> None:
    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        raise SystemExit('rl_zoo3 is not installed: pip install "sb3-infonav[zoo]"') from None


def sample_infonav_a2c_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna sampler for the regularizer weights (alpha, beta, gamma, omega) and the learning rate.

    Ranges are centred on the paper's values (alpha 1.0, beta 0.01, gamma 1e-4, omega 0.5, lr 1e-4).
    """
    return {
        "ce_coef": trial.suggest_float("ce_coef", 0.1, 10.0, log=True),
        "recon_coef": trial.suggest_float("recon_coef", 1e-4, 1.0, log=True),
        "kl_coef": trial.suggest_float("kl_coef", 1e-6, 1e-2, log=True),
        "vf_coef": trial.suggest_float("vf_coef", 0.05, 1.0, log=True),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
    }


def register_zoo_algorithm() -> None:
    """Make ``--algo infonav_a2c`` known to rl_zoo3 (training, enjoy, and ``-optimize``)."""
    _require_zoo()
    from rl_zoo3 import utils
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER

    from sb3_infonav.infonav_a2c import InfoNavA2C

    utils.ALGOS[ALGO_NAME] = InfoNavA2C
    HYPERPARAMS_SAMPLER[ALGO_NAME] = sample_infonav_a2c_params
    HYPERPARAMS_CONVERTER[ALGO_NAME] = dict  # the sampler already returns constructor kwargs


def check_zoo_args(zoo_args: list[str]) -> None:
    """Check ``--env`` and the ``--conf-file`` section for ``--algo`` before rl_zoo3 builds anything.

    rl_zoo3 passes every key of the section to the algorithm's constructor, so a RecurrentPPO file given to
    ``--algo infonav_a2c`` ends in a TypeError from ``A2C.__init__``; this names the file, the key and the
    algorithm it belongs to instead.
    """
    from rl_zoo3 import utils

    from sb3_infonav.cli.train import load_section, parse_policy_kwargs
    from sb3_infonav.validation import check_env_id, check_hyperparams

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("-conf", "--conf-file", default=None)
    known, _ = parser.parse_known_args(zoo_args)
    check_env_id(known.env)
    if known.conf_file is None or known.algo not in utils.ALGOS:
        return  # rl_zoo3's own hyperparams/ folder, or an algorithm rl_zoo3 rejects with its own message
    path = Path(known.conf_file)
    if path.suffix not in (".yml", ".yaml") or not path.is_file():
        return  # a Python config module, or a missing file (rl_zoo3 says so)
    section = load_section(path, known.env)
    if "policy_kwargs" in section:
        section["policy_kwargs"] = parse_policy_kwargs(section["policy_kwargs"])
    check_hyperparams(section, known.algo, utils.ALGOS[known.algo], f"{path} [{known.env}]", dict(utils.ALGOS), zoo=True)


def run_zoo(command: str, zoo_args: list[str]) -> None:
    """Run ``rl_zoo3``'s ``train`` or ``enjoy`` with the given arguments."""
    register_zoo_algorithm()
    import sb3_infonav  # noqa: F401  (registers the env ids in this process)

    if command == "train":
        check_zoo_args(zoo_args)

    if command == "train":
        from rl_zoo3.train import train as entry
    elif command == "enjoy":
        from rl_zoo3.enjoy import enjoy as entry
    else:
        raise SystemExit(f"sb3-infonav zoo: unknown command {command!r}, expected train or enjoy")
    argv = sys.argv
    sys.argv = [f"rl_zoo3 {command}", *zoo_args]
    try:
        entry()
    finally:
        sys.argv = argv


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "zoo",
        help="run rl_zoo3 train/enjoy with infonav_a2c registered",
        description="Pass the remaining arguments to rl_zoo3's train or enjoy, with --algo infonav_a2c available.",
    )
    p.add_argument("zoo_command", choices=["train", "enjoy"])
    p.add_argument("zoo_args", nargs=argparse.REMAINDER, help="arguments for rl_zoo3 (see `sb3-infonav zoo train -h`)")
    p.set_defaults(func=lambda args: run_zoo(args.zoo_command, args.zoo_args))
