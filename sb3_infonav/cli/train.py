"""``sb3-infonav train``: train from an rl-zoo-style YAML file into a self-contained run directory.

A run directory holds everything needed to rerun or resume the experiment::

    RUN/config.yml          the resolved hyperparameters and command-line settings
    RUN/tb/                 tensorboard logs (every loss term, eval/success_rate, eval/spl)
    RUN/encoder.pt          f from the config's pretrain_encoder stage (or the --encoder file it reused), with .json
    RUN/checkpoints/        periodic checkpoints
    RUN/best_model.zip      the best model by validation SR (the paper's model selection)
    RUN/evaluations.json    the validation metrics of every evaluation
    RUN/final_model.zip     the model at the end (or at Ctrl-C; ``--resume RUN`` continues from it)
    RUN/replay_buffer.pt    after an interruption (always with --keep-replay), the labelled replay (with replay_steps),
                            which --resume restores
    RUN/train_summary.json  steps trained, whether interrupted, the best validation SR, and the wall-clock seconds
                            (encoder pretraining included, summed over the invocations that resumed the run)
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import shutil
import time
from pathlib import Path
from typing import Any

import yaml

from sb3_infonav._data import zoo_configs_dir
from sb3_infonav.validation import RL_ZOO_KEYS

DEFAULT_CONFIG = "infonav_a2c.yml"
DEFAULT_ENV = "InfoNav/SynthHouse-v0"
#: rl-zoo keys that ``sb3-infonav train`` applies itself
APPLIED_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "env_kwargs", "eval_env_kwargs", "callback")
#: the other rl-zoo keys (``sb3-infonav zoo train`` applies them): refused unless they ask for nothing, so that no
#: YAML trains other than it says
NOT_APPLIED_ZOO_KEYS = tuple(sorted(RL_ZOO_KEYS - set(APPLIED_ZOO_KEYS)))
#: keys of a zoo section that are not algorithm kwargs
ZOO_KEYS = (*APPLIED_ZOO_KEYS, "pretrain_encoder", *NOT_APPLIED_ZOO_KEYS)


def resolve_config_path(config: str | None) -> Path:
    """A YAML file given by path, or by name among the shipped ``zoo_configs/``."""
    name = config or DEFAULT_CONFIG
    path = Path(name)
    if path.is_file():
        return path
    shipped = zoo_configs_dir() / path.name
    if shipped.is_file():
        return shipped
    known = sorted(p.name for p in zoo_configs_dir().glob("*.yml"))
    raise FileNotFoundError(f"config {name} not found (neither a file nor a shipped zoo config; shipped: {known})")


def load_section(path: Path, env_id: str) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` in an rl-zoo YAML file."""
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {e}") from None
    if env_id not in data:
        raise ValueError(f"{path} has no section for env {env_id!r}; it has {sorted(data)}")
    return dict(data[env_id])


def parse_policy_kwargs(value: Any) -> dict[str, Any]:
    """rl-zoo writes ``policy_kwargs`` as a Python expression string, e.g. ``"dict(latent_dim=256)"``."""
    if value is None:
        return {}
    if isinstance(value, dict):
        return value
    import torch

    try:
        out = eval(str(value), {"__builtins__": {}}, {"dict": dict, "nn": torch.nn, "th": torch, "True": True, "False": False})
    except Exception as e:  # a config error: name the value
        raise ValueError(f"policy_kwargs {value!r} is not a valid expression: {e}") from None
    if not isinstance(out, dict):
        raise ValueError(f"policy_kwargs must evaluate to a dict, got {type(out).__name__}")
    return out


def make_callbacks(spec: Any) -> list[Any]:
    """Instantiate rl-zoo ``callback`` entries: a dotted class path, or ``{path: kwargs}``, or a list of them."""
    if not spec:
        return []
    out = []
    for entry in spec if isinstance(spec, list) else [spec]:
        name, kwargs = (entry, {}) if isinstance(entry, str) else next(iter(entry.items()))
        module, _, cls = name.rpartition(".")
        try:
            out.append(getattr(importlib.import_module(module), cls)(**(kwargs or {})))
        except (ImportError, AttributeError) as e:
            raise ValueError(f"callback {name!r} cannot be imported: {e}") from None
    return out


def positive_int(text: str) -> int:
    """An argparse type: a count of at least 1, refused with the value and what is expected otherwise."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number of tasks, got {text!r}")
    return n


def resolve(args: argparse.Namespace) -> dict[str, Any]:
    """The resolved run configuration: YAML section plus command-line overrides."""
    path = resolve_config_path(args.config)
    section = load_section(path, args.env)
    run = {
        "env": args.env,
        "algo": args.algo,
        "config_file": str(path),
        "seed": args.seed,
        "device": args.device,
        "n_timesteps": int(args.timesteps if args.timesteps is not None else section.get("n_timesteps", 100_000)),
        "n_envs": int(args.n_envs if args.n_envs is not None else section.get("n_envs", 1)),
        "vec_env": args.vec_env,
        "eval_freq": args.eval_freq,
        "eval_episodes": args.eval_episodes,
        "eval_train_episodes": args.eval_train_episodes,
        "checkpoint_freq": args.checkpoint_freq,
        "keep_replay": args.keep_replay,
        "encoder_file": args.encoder,
        "hyperparams": section,
    }
    return run


def build_env(run: dict[str, Any]) -> Any:
    """The training VecEnv of a resolved run (split train unless the config says otherwise)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import sb3_infonav  # noqa: F401  (env ids)

    env_kwargs = {"split": "train", **(run["hyperparams"].get("env_kwargs") or {})}
    vec_cls = SubprocVecEnv if run["vec_env"] == "subproc" and run["n_envs"] > 1 else DummyVecEnv
    return make_vec_env(run["env"], n_envs=run["n_envs"], seed=run["seed"], env_kwargs=env_kwargs, vec_env_cls=vec_cls)


def algo_class(name: str) -> Any:
    from sb3_infonav.evaluation import ALGOS

    if name not in ALGOS:
        raise ValueError(f"unknown --algo {name!r}; expected one of {sorted(ALGOS)}")
    module, cls = ALGOS[name]
    return getattr(importlib.import_module(module), cls)


def pretrain_stage(run: dict[str, Any], out: Path, policy_kwargs: dict[str, Any], progress: bool = True) -> Path:
    """The config's ``pretrain_encoder`` stage: f trained on the visible objects of the training houses.

    Writes ``encoder.pt`` (and ``encoder.pt.json``, with held-out accuracy per epoch) into the run directory. With
    ``--encoder FILE`` (checked by :func:`check_encoder_file`) the stage copies that file instead of training.
    """
    from sb3_infonav.pretrain import pretrain_encoder, save_encoder, scene_images

    if run.get("encoder_file"):
        source = Path(run["encoder_file"])
        for suffix in ("", ".json"):
            shutil.copyfile(f"{source}{suffix}", out / f"encoder.pt{suffix}")
        recorded = "train_scenes" in json.loads(Path(f"{source}.json").read_text())["config"]
        checked = "settings, seed and training houses" if recorded else "settings and seed; its houses are unrecorded"
        print(f"Pretrained f: reused {source} (the same {checked})")
        return out / "encoder.pt"
    spec = dict(run["hyperparams"]["pretrain_encoder"] or {})
    env_kwargs = run["hyperparams"].get("env_kwargs") or {}
    train = scene_images(run["env"], "train", env_kwargs)
    try:
        held_out = scene_images(run["env"], "val", env_kwargs)
    except ValueError:  # a dataset without a val split
        held_out = None
    result = pretrain_encoder(
        train,
        held_out,
        encoder=policy_kwargs.get("encoder", "light"),
        state_dim=int(policy_kwargs.get("state_dim", 512)),
        seed=run["seed"],
        device="cpu" if run["device"] == "auto" else run["device"],
        progress=progress,
        **spec,
    )
    last = result.history[-1]
    print("Pretrained f: " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in last.items()))
    return save_encoder(result, out / "encoder.pt")


def check_encoder_file(run: dict[str, Any]) -> None:
    """``--encoder FILE`` stands in for the config's ``pretrain_encoder`` stage, so it must be what that stage would
    train: the same f, settings and seed, learnt from the same training houses. Raise ValueError naming each
    difference otherwise (an ablation grid pretrains the same f once and reuses it, and nothing else)."""
    import inspect

    from sb3_infonav.pretrain import load_encoder, pretrain_encoder

    source = run["encoder_file"]
    hp = run["hyperparams"]
    if hp.get("pretrain_encoder") is None:
        where = f"{run['config_file']} [{run['env']}]"
        raise ValueError(f"--encoder {source}: {where} has no pretrain_encoder stage to stand in for")
    recorded = {"pixel_mean": 0.0, **load_encoder(source).config}  # older files: f pretrained on uncentred images
    params = inspect.signature(pretrain_encoder).parameters.items()
    defaults = {k: p.default for k, p in params if p.default is not inspect.Parameter.empty}
    policy_kwargs = parse_policy_kwargs(hp.get("policy_kwargs"))
    expected = {
        **{
            k: defaults[k]
            for k in ("epochs", "batch_size", "learning_rate", "geometry_coef", "place_coef", "augment", "pixel_mean")
        },
        **dict(hp["pretrain_encoder"] or {}),
        "encoder": policy_kwargs.get("encoder", "light"),
        "state_dim": int(policy_kwargs.get("state_dim", 512)),
        "seed": run["seed"],
    }
    differ = [f"{k} {recorded[k]!r} (the config's: {v!r})" for k, v in expected.items() if recorded.get(k, v) != v]
    if "train_scenes" in recorded:  # files of older versions do not record them
        import gymnasium as gym

        env = gym.make(run["env"], **{**(hp.get("env_kwargs") or {}), "split": "train"})
        scenes = list(env.unwrapped.scene_names)
        env.close()
        if recorded["train_scenes"] != scenes:
            differ.append(
                f"training houses ({len(recorded['train_scenes'])} recorded, {len(scenes)} in the config's train split)"
            )
    if differ:
        raise ValueError(f"--encoder {source} was pretrained otherwise than this run would: " + "; ".join(differ))


def check_run(run: dict[str, Any]) -> None:
    """Raise ValueError for an env id, an algorithm or a YAML key that training would trip over later."""
    from sb3_infonav.evaluation import ALGOS
    from sb3_infonav.validation import check_env_id, check_env_kwargs, check_hyperparams

    check_env_id(run["env"])
    hp = dict(run["hyperparams"])
    source = f"{run['config_file']} [{run['env']}]"
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = parse_policy_kwargs(hp["policy_kwargs"])
    for key in NOT_APPLIED_ZOO_KEYS:
        if hp.get(key) not in (None, False, {}):
            raise ValueError(
                f"{source}: {key}: {hp[key]!r} is an rl-zoo key that sb3-infonav train does not apply; run this config "
                "with `sb3-infonav zoo train`, where rl_zoo3 applies it, or remove the key"
            )
    others = {}
    for name in ALGOS:
        try:
            others[name] = algo_class(name)
        except ImportError:  # sb3-contrib missing: no hint for its keys
            pass
    check_hyperparams(hp, run["algo"], algo_class(run["algo"]), source, others, extra_keys=ZOO_KEYS)
    for key in ("env_kwargs", "eval_env_kwargs"):
        check_env_kwargs(run["env"], hp.get(key) or {}, source)


REPLAY_FILE = "replay_buffer.pt"  # an interrupted run's labelled replay (InfoNavA2C with replay_steps)


def save_atomic(model: Any, path: Path) -> None:
    """Save under a temporary name and rename: a kill while saving leaves the previous file whole."""
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    model.save(tmp)
    tmp.replace(path)


def schedule(value: Any) -> Any:
    """rl-zoo's ``lin_<x>``: a value that falls linearly from x to 0 over the training; any other value as it is."""
    from sb3_infonav.validation import linear_schedule_start

    start = linear_schedule_start(value)
    if start is None:
        return value
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(start, 0.0, 1.0)


def build_model(run: dict[str, Any], env: Any, out: Path, progress: bool = True) -> Any:
    hp = run["hyperparams"]
    kwargs = {k: schedule(v) for k, v in hp.items() if k not in ZOO_KEYS}
    kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs.get("policy_kwargs"))
    if hp.get("pretrain_encoder") is not None:
        kwargs["encoder_weights"] = pretrain_stage(run, out, kwargs["policy_kwargs"], progress)
    return algo_class(run["algo"])(
        hp.get("policy", "MultiInputPolicy"),
        env,
        seed=run["seed"],
        device=run["device"],
        tensorboard_log=str(out / "tb"),
        verbose=0,
        **kwargs,
    )


def build_callbacks(run: dict[str, Any], out: Path) -> list[Any]:
    """The config's callbacks, checkpoints, and validation evaluation with best-model selection."""
    from sb3_infonav.callbacks import NavEvalCallback, StepGridCheckpoint

    hp = run["hyperparams"]
    callbacks = make_callbacks(hp.get("callback"))
    every = max(1, run["checkpoint_freq"] // run["n_envs"])
    callbacks.append(StepGridCheckpoint(every, str(out / "checkpoints"), name_prefix="model"))
    if run["eval_freq"] > 0:
        env_kwargs = {**(hp.get("env_kwargs") or {}), "split": "val", **(hp.get("eval_env_kwargs") or {})}
        train_env_kwargs = {**(hp.get("env_kwargs") or {}), "split": "train"}
        callbacks.append(
            NavEvalCallback(
                run["env"],
                env_kwargs,
                n_episodes=run["eval_episodes"],
                eval_freq=max(1, run["eval_freq"] // run["n_envs"]),
                run_dir=out,
                seed=run["seed"],
                train_env_kwargs=train_env_kwargs if run.get("eval_train", True) else None,
                train_episodes=run.get("eval_train_episodes", run["eval_episodes"]),
            )
        )
    return callbacks


def default_run_dir(env_id: str, algo: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{re.sub(r'[^A-Za-z0-9]+', '_', env_id).strip('_')}_{algo}_{stamp}"


def resume_point(out: Path) -> Path:
    """The model a run continues from: its final model, or the newest checkpoint of a run that was killed
    before it could save one (a lost machine, SIGKILL). A checkpoint newer than the final model wins."""
    candidates = [out / "final_model.zip"] if (out / "final_model.zip").is_file() else []
    steps = re.compile(r"model_(\d+)_steps\.zip$")
    checkpoints = [
        (int(m.group(1)), f) for f in (out / "checkpoints").glob("model_*_steps.zip") if (m := steps.search(f.name))
    ]
    if checkpoints:
        candidates.append(max(checkpoints)[1])
    if not candidates:
        raise SystemExit(f"--resume {out}: no final_model.zip and no checkpoints/model_*_steps.zip to resume from")
    saved = max(candidates, key=lambda f: f.stat().st_mtime)
    if saved.name != "final_model.zip":
        print(f"--resume {out}: continuing from the checkpoint {saved.name}")
    return saved


def keep_replay(model: Any, out: Path, interrupted: bool, always: bool = False) -> None:
    """An interrupted run keeps its labelled replay next to final_model.zip, so that ``--resume`` continues with the
    same data; a finished run removes it (a few hundred MB for the SynthHouse default) unless ``always``
    (``--keep-replay``), so that ``--resume --timesteps N`` extends it as one longer run would have trained."""
    path = out / REPLAY_FILE
    if (interrupted or always) and getattr(model, "replay", None) is not None and len(model.replay):
        tmp = path.with_name(f".{path.name}.tmp")
        model.save_replay_buffer(tmp)
        tmp.replace(path)
    elif not interrupted:
        path.unlink(missing_ok=True)


def restore_replay(model: Any, out: Path, saved: Path) -> None:
    """Give a resumed model the replay its run kept at the interruption that saved ``saved``."""
    if getattr(model, "replay", None) is None:
        return
    path = out / REPLAY_FILE
    if saved.name == "final_model.zip" and path.is_file():
        model.load_replay_buffer(path)
        print(f"--resume {out}: restored {len(model.replay)} labelled transitions to replay from {path.name}")
    else:
        print(f"--resume {out}: no replay kept with {saved.name}; the replay refills from empty")


def previous_wall_time(out: Path) -> float:
    """The seconds that earlier invocations of a resumed run spent (0 for a new run)."""
    path = out / "train_summary.json"
    return float(json.loads(path.read_text()).get("wall_time_s", 0.0)) if path.is_file() else 0.0


def train(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    if args.resume:
        out = Path(args.resume)
        cfg = out / "config.yml"
        if not cfg.is_file():
            raise SystemExit(f"--resume {out}: no config.yml there (is it a run directory of `sb3-infonav train`?)")
        run = yaml.safe_load(cfg.read_text())
        if args.timesteps is not None:  # extending a run to a new total
            run["n_timesteps"] = int(args.timesteps)
        if args.keep_replay:
            run["keep_replay"] = True
        if args.timesteps is not None or args.keep_replay:  # its config says so, for a later --resume too
            cfg.write_text(yaml.safe_dump(run, sort_keys=False))
        saved = resume_point(out)
        earlier_s = previous_wall_time(out)
        check_run(run)
        env = build_env(run)
        model = algo_class(run["algo"]).load(saved, env=env, device=run["device"], tensorboard_log=str(out / "tb"))
        restore_replay(model, out, saved)
        remaining = run["n_timesteps"] - model.num_timesteps
        if remaining <= 0:
            print(f"{out}: already trained for {model.num_timesteps} of {run['n_timesteps']} steps")
            return 0
        reset = False
    else:
        from sb3_infonav.validation import check_env_id

        check_env_id(args.env)  # before looking for its section in the config
        run = resolve(args)
        check_run(run)  # before the run directory exists: a bad config leaves nothing behind
        if run["encoder_file"]:
            check_encoder_file(run)
        out = Path(args.out) if args.out else default_run_dir(run["env"], run["algo"])
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.yml").write_text(yaml.safe_dump(run, sort_keys=False))
        env = build_env(run)
        model = build_model(run, env, out, progress=not args.no_progress)
        remaining, reset, earlier_s = run["n_timesteps"], True, 0.0
    from sb3_infonav.callbacks import StopOnSignal
    from sb3_infonav.validation import NonFiniteLossError

    # SIGTERM (a batch scheduler) or Ctrl-C: finish the update in progress, save and exit; --resume continues
    stop = StopOnSignal()
    callbacks = [stop, *build_callbacks(run, out)]
    if hasattr(model, "nonfinite_checkpoint_dir"):  # InfoNavA2C stops on a NaN loss term, saving a checkpoint here
        model.nonfinite_checkpoint_dir = out / "checkpoints"
    print(f"Training {run['algo']} on {run['env']} for {remaining} steps ({run['n_envs']} envs) -> {out}")
    interrupted = False
    try:
        model.learn(
            remaining, callback=callbacks, progress_bar=not args.no_progress, reset_num_timesteps=reset, tb_log_name="run"
        )
        interrupted = stop.received is not None
    except KeyboardInterrupt:
        interrupted = True
    except NonFiniteLossError:
        env.close()
        raise
    finally:
        stop.restore()
    save_atomic(model, out / "final_model.zip")
    keep_replay(model, out, interrupted, always=bool(run.get("keep_replay")))
    env.close()
    summary = {
        "num_timesteps": int(model.num_timesteps),
        "interrupted": interrupted,
        "wall_time_s": round(earlier_s + time.perf_counter() - started, 1),
    }
    best = next((c for c in callbacks if hasattr(c, "best_success_rate")), None)
    if best is not None:
        summary["best_val_success_rate"] = best.best_success_rate
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    if interrupted:
        print(f"Interrupted at {model.num_timesteps} steps; saved {out / 'final_model.zip'}.")
        print(f"Resume with: sb3-infonav train --resume {out}")
        return 130
    print(f"Done: {out / 'final_model.zip'}" + (f" (best validation SR {best.best_success_rate:.3f})" if best else ""))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a navigation agent from a zoo YAML config",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--config", default=None, help=f"zoo YAML file, or the name of a shipped one (default {DEFAULT_CONFIG})")
    p.add_argument("--algo", default="infonav_a2c", help="algorithm: infonav_a2c (default), a2c, ppo, recurrent_ppo")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default: n_timesteps of the config)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: n_envs of the config)")
    p.add_argument("--vec-env", choices=["dummy", "subproc"], default="dummy", help="VecEnv class (default dummy)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="run directory (default runs/<env>_<algo>_<time>)")
    p.add_argument("--resume", default=None, metavar="DIR", help="continue an interrupted run directory")
    p.add_argument(
        "--eval-freq",
        type=int,
        default=50_000,
        help="env steps between validation evaluations, one per checkpoint (0: none; default 50000)",
    )
    p.add_argument(
        "--eval-episodes",
        type=positive_int,
        default=None,
        help="validation tasks per evaluation (default: the validation task list, 250 on SynthHouse; else 100)",
    )
    p.add_argument(
        "--eval-train-episodes", type=positive_int, default=50, help="training-house tasks per evaluation (the curves' gap)"
    )
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument(
        "--keep-replay",
        action="store_true",
        help="keep the labelled replay when the run finishes too, so that --resume --timesteps N extends it exactly",
    )
    p.add_argument(
        "--encoder",
        default=None,
        metavar="FILE",
        help="f pretrained by another run with the same settings and seed (its encoder.pt), instead of the "
        "config's pretrain_encoder stage",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=train)
