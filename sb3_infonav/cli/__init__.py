"""The ``sb3-infonav`` command line: one entry point, one module per subcommand.

Each module in :data:`COMMANDS` provides ``add_parser(subparsers)``, which adds its subparser
and sets ``func`` to a callable taking the parsed arguments. Modules are imported only when
their command runs, so ``sb3-infonav --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: subcommand -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("sb3_infonav.cli.train", "train a navigation agent from a zoo YAML config"),
    "evaluate": ("sb3_infonav.cli.evaluate", "evaluate a model or a reference policy: Table I, Fig. 3, maps, videos"),
    "convert": ("sb3_infonav.cli.convert", "convert a dataset on disk (AVD, AI2-THOR) into scene caches"),
    "pretrain": ("sb3_infonav.pretrain", "pretrain the encoder f on the objects visible in each view of the training houses"),
    "zoo": ("sb3_infonav.zoo", "run rl_zoo3 train/enjoy with infonav_a2c registered"),
    "synth": ("sb3_infonav.cli.synth", "generate, list and summarise the embedded SynthHouse dataset"),
    "show": ("sb3_infonav.scenes.synthhouse.show", "draw a scene: top-down map, the 4 views and a target image (PNG)"),
    "export": ("sb3_infonav.export", "write a model's policy as tensors and JSON, loadable without pickles"),
}

#: what a subcommand raises for bad input; the command line prints it as one line (SB3_INFONAV_TRACEBACK=1: in full)
INPUT_ERRORS: tuple[type[BaseException], ...] = (ValueError, TypeError, KeyError, FileNotFoundError, ArithmeticError)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-infonav",
        description="Information-theoretically regularized visual navigation for Stable-Baselines3.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        if command == name:
            importlib.import_module(module).add_parser(sub)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def _one_line(e: BaseException) -> str:
    text = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)  # a KeyError's str() adds quotes
    return "; ".join(line.strip() for line in text.splitlines() if line.strip()) or type(e).__name__


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except SystemExit as e:
        if isinstance(e.code, str):  # a subcommand's own error message
            raise SystemExit("; ".join(line.strip() for line in e.code.splitlines() if line.strip())) from None
        raise
    except INPUT_ERRORS as e:
        if os.environ.get("SB3_INFONAV_TRACEBACK"):
            raise
        raise SystemExit(f"sb3-infonav {args.command}: error: {_one_line(e)}") from None
    except Exception as e:
        import gymnasium as gym

        if isinstance(e, gym.error.Error) and not os.environ.get("SB3_INFONAV_TRACEBACK"):
            raise SystemExit(f"sb3-infonav {args.command}: error: {_one_line(e)}") from None
        raise


if __name__ == "__main__":
    sys.exit(main())
