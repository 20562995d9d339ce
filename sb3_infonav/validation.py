"""Checks of what users hand in: env ids, YAML hyperparameters, observations, saved models.

Each check fails with one message that names the input and says what was expected, before the input
reaches numpy or torch, where the same mistake would surface as a traceback from deep inside.
"""

from __future__ import annotations

import base64
import difflib
import inspect
import json
import math
import os
import pickletools
import zipfile
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

#: the format of the sb3-infonav part of a saved model (attributes of InfoNavA2C, its policies' state dict);
#: a file of a newer format is refused, an older one loads when its state dict fits
SAVE_FORMAT = 1

#: keys of an rl-zoo section that rl_zoo3 itself reads (not constructor kwargs of the algorithm)
RL_ZOO_KEYS = frozenset(
    {
        "n_envs",
        "n_timesteps",
        "policy",
        "env_kwargs",
        "eval_env_kwargs",
        "callback",
        "normalize",
        "normalize_kwargs",
        "env_wrapper",
        "vec_env_wrapper",
        "frame_stack",
        "monitor_kwargs",
    }
)


class NonFiniteLossError(FloatingPointError):
    """A loss term (or the gradient) became NaN or inf; training stopped before the update that would apply it.

    :param term: the name of the term (``ce_loss``, ..., or ``gradient``)
    :param value: its value
    :param num_timesteps: the env step at which it happened
    :param n_updates: the update at which it happened
    :param checkpoint: where the model, as before this update, was saved (None if saving failed)
    """

    def __init__(self, term: str, value: float, num_timesteps: int, n_updates: int, checkpoint: Path | None) -> None:
        self.term, self.value, self.num_timesteps, self.n_updates, self.checkpoint = (
            term,
            value,
            num_timesteps,
            n_updates,
            checkpoint,
        )
        saved = f"; the model before this update is saved in {checkpoint}" if checkpoint else "; no checkpoint could be saved"
        super().__init__(
            f"training stopped: {term} is {value} at step {num_timesteps} (update {n_updates + 1}){saved}. "
            "Lower learning_rate or the weight of that term, or check the inputs of that step"
        )


# ---------------------------------------------------------------------------------------------- env ids
def check_env_id(env_id: str) -> None:
    """Raise ValueError unless ``env_id`` is a registered Gymnasium id (the InfoNav ones are registered on import)."""
    import gymnasium as gym

    import sb3_infonav  # noqa: F401  (registers the InfoNav ids)

    if not isinstance(env_id, str) or env_id not in gym.registry:
        known = sorted(k for k in gym.registry if k.startswith("InfoNav/"))
        close = difflib.get_close_matches(str(env_id), list(gym.registry), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"env id {env_id!r} is not registered{hint}; expected one of {known} or another registered id")


# ---------------------------------------------------------------------------------------------- hyperparameters
def constructor_parameters(cls: type) -> dict[str, inspect.Parameter]:
    """The keyword parameters of ``cls(...)``, following ``**kwargs`` up the base classes that receive them."""
    params: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        signature = inspect.signature(vars(klass)["__init__"])
        for name, p in signature.parameters.items():
            if name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                params.setdefault(name, p)
        if not any(p.kind == p.VAR_KEYWORD for p in signature.parameters.values()):
            break
    return params


def linear_schedule_start(value: Any) -> float | None:
    """The start of an rl-zoo linear schedule ``lin_<x>`` (x decays linearly to 0 over training), else None."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            return float(value[4:])
        except ValueError:
            return None
    return None


def _type_problem(value: Any, default: Any, schedules: bool) -> str | None:
    """What is wrong with ``value`` for a parameter whose default is ``default`` (None: nothing we can tell)."""
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "true or false"
    if isinstance(default, int):
        return None if isinstance(value, int) and not isinstance(value, bool) else "an integer"
    if isinstance(default, float):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return None
        if schedules and linear_schedule_start(value) is not None:
            return None
        return "a number" + (" or lin_<number>" if schedules else "")
    if isinstance(default, str):
        return None if isinstance(value, str) else "a string"
    return None


def _other_algorithms(key: str, hyperparams: Mapping[str, Any], algos: Mapping[str, type], exclude: str) -> list[str]:
    """The algorithms that take ``key``, those that know the section's policy and take most of its keys first."""
    policy = hyperparams.get("policy")

    def fit(name: str) -> tuple[bool, int]:
        params = constructor_parameters(algos[name])
        return policy in getattr(algos[name], "policy_aliases", {}), sum(k in params for k in hyperparams)

    names = [name for name, cls in algos.items() if name != exclude and key in constructor_parameters(cls)]
    return sorted(names, key=fit, reverse=True)


def check_hyperparams(
    hyperparams: Mapping[str, Any],
    algo: str,
    algo_cls: type,
    source: str,
    algos: Mapping[str, type] | None = None,
    extra_keys: Iterable[str] = (),
    zoo: bool = False,
) -> None:
    """Raise ValueError for the first key of a YAML section that ``algo_cls`` would not take.

    Unknown keys, keys of another algorithm (``batch_size`` of a PPO file given to InfoNavA2C), values of the
    wrong type (a string where a number is expected), a policy the algorithm does not know, and policy kwargs
    that the policy class does not take.

    :param hyperparams: the section of one env id
    :param algo: the algorithm's name on the command line (``infonav_a2c``)
    :param algo_cls: its class
    :param source: the file and section, for the message (``"zoo_configs/x.yml [InfoNav/SynthHouse-v0]"``)
    :param algos: the other algorithms by name, to tell a key meant for one of them
    :param extra_keys: keys the caller reads itself (besides rl_zoo3's when ``zoo``)
    :param zoo: the section goes to rl_zoo3, which reads its own keys
    """
    params = constructor_parameters(algo_cls)
    # a key nobody reads would reach the algorithm's constructor as an unexpected keyword
    allowed = (set(RL_ZOO_KEYS) if zoo else set()) | set(extra_keys)
    for key, value in hyperparams.items():
        if key in allowed:
            continue
        if key in ("env", "_init_setup_model") or key not in params:
            others = _other_algorithms(key, hyperparams, algos or {}, algo)
            if others:
                raise ValueError(
                    f"{source}: {key!r} is not a hyperparameter of {algo} ({algo_cls.__name__}) but of "
                    f"{', '.join(others[:4])}{', ...' if len(others) > 4 else ''}: "
                    f"this config looks meant for --algo {others[0]}"
                )
            close = difflib.get_close_matches(key, [*params, *allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            takes = sorted(k for k in params if not k.startswith("_") and k not in ("env", "policy"))
            raise ValueError(f"{source}: unknown key {key!r}{hint}; {algo} takes {takes} and rl-zoo's {sorted(allowed)}")
        problem = _type_problem(value, params[key].default, schedules=True)  # both front-ends read lin_<x>
        if problem:
            raise ValueError(f"{source}: {key} must be {problem}, got {value!r} ({type(value).__name__})")
    for key in ("n_envs", "n_timesteps"):
        if key in hyperparams and (isinstance(hyperparams[key], bool) or not isinstance(hyperparams[key], (int, float))):
            raise ValueError(f"{source}: {key} must be a number, got {hyperparams[key]!r}")
    for key in ("env_kwargs", "eval_env_kwargs"):
        if hyperparams.get(key) is not None and not isinstance(hyperparams[key], Mapping):
            raise ValueError(f"{source}: {key} must be a mapping of env kwargs, got {hyperparams[key]!r}")
    policy = hyperparams.get("policy", "MultiInputPolicy")
    aliases = getattr(algo_cls, "policy_aliases", {})
    if isinstance(policy, str) and "." not in policy and policy not in aliases:
        others = [n for n, c in (algos or {}).items() if n != algo and policy in getattr(c, "policy_aliases", {})]
        meant = f"; {policy} is a policy of {', '.join(others)}: use --algo {others[0]}" if others else ""
        raise ValueError(f"{source}: policy {policy!r} is not one of {algo}'s policies {sorted(aliases)}{meant}")
    policy_kwargs = hyperparams.get("policy_kwargs")
    if isinstance(policy, str) and policy in aliases and isinstance(policy_kwargs, Mapping):
        policy_params = constructor_parameters(aliases[policy])
        for key, value in policy_kwargs.items():
            if key not in policy_params:
                close = difflib.get_close_matches(key, list(policy_params), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ValueError(f"{source}: policy_kwargs has unknown key {key!r}{hint} for {aliases[policy].__name__}")
            problem = _type_problem(value, policy_params[key].default, schedules=False)
            if problem:
                raise ValueError(f"{source}: policy_kwargs {key} must be {problem}, got {value!r}")


def check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any], source: str) -> None:
    """Raise ValueError for an env kwarg that the factory of an InfoNav id (and GraphNavEnv behind it) does not take."""
    import gymnasium as gym

    from sb3_infonav.envs.graph_nav_env import GraphNavEnv

    spec = gym.registry.get(env_id)
    if spec is None or not env_id.startswith("InfoNav/") or ":" not in str(spec.entry_point):
        return
    module, _, name = str(spec.entry_point).partition(":")
    factory = getattr(__import__(module, fromlist=[name]), name)
    takes = {n for n, p in inspect.signature(factory).parameters.items() if p.kind != p.VAR_KEYWORD}
    takes |= set(constructor_parameters(GraphNavEnv)) - {"scenes"}
    for key in env_kwargs:
        if key not in takes:
            close = difflib.get_close_matches(key, sorted(takes), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{source}: env kwarg {key!r}{hint} is not one that {env_id} takes; it takes {sorted(takes)}")


# ---------------------------------------------------------------------------------------------- decoding rules
def check_stop_threshold(value: Any, name: str = "stop_threshold") -> float:
    """``value`` as a float in [0, 1), the probability stop must reach to be sampled; else ValueError naming ``name``."""
    if not 0.0 <= float(value) < 1.0:
        raise ValueError(f"{name} must be in [0, 1), got {value!r}")
    return float(value)


def check_move_temperature(value: Any, name: str = "move_temperature") -> float:
    """``value`` as a finite float > 0, the temperature of the movement actions; else ValueError naming ``name``."""
    if not (math.isfinite(float(value)) and float(value) > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


# ---------------------------------------------------------------------------------------------- observations
def check_observation(observation: Any, observation_space: spaces.Space) -> None:
    """Raise ValueError (keys, shapes, values) or TypeError (dtypes) unless ``observation`` fits a policy's space.

    Images may be channel-first (as the policy stores them) or channel-last (as GraphNavEnv returns them),
    with or without a leading batch dimension.

    :param observation: what was given to ``predict``
    :param observation_space: the policy's (channel-first) observation space
    """
    if not isinstance(observation_space, spaces.Dict):
        return
    expected = sorted(observation_space.spaces)
    if not isinstance(observation, Mapping):
        raise TypeError(f"predict: the observation must be a dict with keys {expected}, got {type(observation).__name__}")
    if sorted(observation) != expected:
        missing = sorted(set(expected) - set(observation))
        extra = sorted(set(observation) - set(expected))
        raise ValueError(
            f"predict: the observation has keys {sorted(observation)}; expected {expected}"
            + (f" (missing {missing})" if missing else "")
            + (f" (unexpected {extra})" if extra else "")
        )
    batch: dict[str, int] = {}
    for key, space in observation_space.spaces.items():
        value = np.asarray(observation[key])
        if isinstance(space, spaces.Box):
            shapes = [tuple(space.shape)]
            if len(space.shape) == 3:
                c, h, w = space.shape
                shapes.append((h, w, c))
            if value.dtype != space.dtype:
                raise TypeError(
                    f"predict: observation[{key!r}] has dtype {value.dtype}; expected {space.dtype}"
                    + (" (images as the env returns them, 0..255)" if space.dtype == np.uint8 else "")
                )
            if tuple(value.shape) in shapes:
                batch[key] = 1
            elif value.ndim == len(space.shape) + 1 and tuple(value.shape[1:]) in shapes:
                batch[key] = value.shape[0]
            else:
                alternatives = " or ".join(str(s) for s in shapes)
                raise ValueError(
                    f"predict: observation[{key!r}] has shape {value.shape}; expected {alternatives}, "
                    "optionally with a leading batch dimension"
                )
        elif isinstance(space, spaces.Discrete):
            if not np.issubdtype(value.dtype, np.integer):
                raise TypeError(
                    f"predict: observation[{key!r}] has dtype {value.dtype}; expected an integer in 0..{space.n - 1}"
                )
            if value.ndim > 1 and not (value.ndim == 2 and value.shape[1] == 1):
                raise ValueError(f"predict: observation[{key!r}] has shape {value.shape}; expected () or (n_envs,)")
            if value.size and (value.min() < space.start or value.max() >= space.start + space.n):
                raise ValueError(
                    f"predict: observation[{key!r}] holds {value.ravel().tolist()[:8]}; expected integers in "
                    f"{space.start}..{space.start + space.n - 1}"
                )
            batch[key] = 1 if value.ndim == 0 else value.shape[0]
    if len(set(batch.values())) > 1:
        raise ValueError(f"predict: the observation's keys have different batch sizes {batch}; expected one for all")


# ---------------------------------------------------------------------------------------------- saved models
def _pickled_class_name(serialized: str) -> str:
    """``module.Name`` of a class pickled by SB3 (``:serialized:``), read from the pickle's opcodes without running it."""
    strings = []
    try:
        for op, arg, _ in pickletools.genops(base64.b64decode(serialized)):
            if op.name == "GLOBAL":
                return str(arg).replace(" ", ".")
            if isinstance(arg, str):
                strings.append(arg)
            if op.name == "STACK_GLOBAL" and len(strings) >= 2:
                return f"{strings[-2]}.{strings[-1]}"
    except Exception:  # a damaged pickle: the caller reports what it knows
        return ""
    return ""


def read_model_file(path: str | os.PathLike[str]) -> tuple[Path, dict[str, Any], str]:
    """Open a saved SB3 model and read its ``data`` without unpickling anything.

    :return: the path (``.zip`` added where SB3 would add it), the ``data`` JSON, the SB3 version that saved it
    :raises FileNotFoundError: no such file
    :raises ValueError: a truncated or damaged archive, or a zip that is not an SB3 model
    """
    p = Path(path)
    if not p.is_file() and p.with_suffix(".zip").is_file():
        p = p.with_suffix(".zip")
    if not p.is_file():
        raise FileNotFoundError(f"model file {path} does not exist (expected a .zip saved by model.save)")
    try:
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
            damaged = zf.testzip()
            if damaged is not None:
                raise ValueError(f"model file {p} is damaged: {damaged} fails its CRC check (a partial copy?)")
            if "data" not in names or "policy.pth" not in names:
                # a truncated model can still open as a zip: the archive of policy.pth nested inside it
                raise ValueError(
                    f"model file {p} is not a complete model saved by model.save: truncated, or another kind of zip "
                    f"(it holds {sorted(names)[:4]}{' ...' if len(names) > 4 else ''}, no data and policy.pth)"
                )
            data = json.loads(zf.read("data"))
            version_entry = "_stable_baselines3_version"
            sb3_version = zf.read(version_entry).decode().strip() if version_entry in names else ""
    except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as e:
        raise ValueError(
            f"model file {p} is not a complete zip archive ({e}): truncated, or not written by model.save"
        ) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"model file {p} is damaged: its data entry is not JSON ({e})") from None
    return p, data, sb3_version


def saved_policy_class(data: Mapping[str, Any]) -> str:
    """``module.Name`` of the policy class recorded in a saved model's ``data`` (empty when not recorded)."""
    entry = data.get("policy_class")
    if isinstance(entry, Mapping):
        return _pickled_class_name(str(entry.get(":serialized:", ""))) or str(entry.get("__module__", ""))
    return ""


def check_model_file(path: str | os.PathLike[str], algo_cls: type, algo: str | None = None) -> Path:
    """Raise unless ``path`` is a complete model saved by ``algo_cls`` (or an algorithm with its policies) in a format
    this version reads. Nothing is unpickled.

    :param path: the ``.zip``
    :param algo_cls: the class that will load it
    :param algo: its name on the command line, for the message
    :return: the path of the file
    """
    import stable_baselines3

    from sb3_infonav import __version__

    p, data, sb3_version = read_model_file(path)
    name = algo or algo_cls.__name__
    if sb3_version and sb3_version.split(".")[0] != stable_baselines3.__version__.split(".")[0]:
        raise ValueError(
            f"model file {p} was saved by stable-baselines3 {sb3_version}; this is {stable_baselines3.__version__}, "
            "whose files it cannot read: load it with the version that saved it"
        )
    fmt = data.get("sb3_infonav_format")
    if isinstance(fmt, int) and fmt > SAVE_FORMAT:
        raise ValueError(
            f"model file {p} was saved by sb3-infonav {data.get('sb3_infonav_version', '?')} (model format {fmt}); "
            f"this sb3-infonav {__version__} reads format {SAVE_FORMAT} and older: upgrade sb3-infonav"
        )
    policy = saved_policy_class(data)
    ours = {f"{c.__module__}.{c.__name__}" for c in getattr(algo_cls, "policy_aliases", {}).values()}
    if policy and ours and policy not in ours and not policy.startswith("sb3_infonav."):
        guess = "recurrent_ppo" if "recurrent" in policy else "a2c or ppo"
        raise ValueError(
            f"model file {p} holds a {policy} policy, which {name} does not train (its policies: {sorted(ours)}); "
            f"it was saved by another algorithm: load it with --algo {guess}"
        )
    return p


__all__ = [
    "SAVE_FORMAT",
    "NonFiniteLossError",
    "check_env_id",
    "check_env_kwargs",
    "check_hyperparams",
    "check_model_file",
    "check_observation",
    "constructor_parameters",
    "read_model_file",
]
