"""Evaluation: the task lists, the policies evaluated and the episode loop.

The metrics and their aggregation in the shape of the paper's tables are in :mod:`sb3_infonav.metrics`.

:func:`evaluate` runs a policy (a saved model, the shortest-path oracle or a uniform random policy)
on a task list, in one process or several. Each worker replays a fixed slice of the task list and
results are put back in task order, so the same model and tasks give the same numbers on every run.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_infonav.envs.graph_nav_env import GraphNavEnv
from sb3_infonav.metrics import DEFAULT_MEASURES, EpisodeRecorder, EpisodeResult, EvaluationResult, Measure
from sb3_infonav.scenes.oracle import SceneOracle
from sb3_infonav.scenes.scene_graph import ACTIONS, IMAGE_GOAL, STOP, SceneGraph
from sb3_infonav.scenes.tasks import NavTask, task_from_entry
from sb3_infonav.validation import check_move_temperature, check_observation, check_stop_threshold

#: JSON schema tag of the file written by ``sb3-infonav evaluate``.
SCHEMA = "sb3-infonav/evaluation/v1"


# ---------------------------------------------------------------------------------------------- tasks
def make_env(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> GraphNavEnv:
    """The unwrapped GraphNavEnv of an env id (module level so that worker processes can pickle it).

    :param env_id: a registered id, e.g. ``InfoNav/TestHouse-v0``
    :param env_kwargs: keyword arguments of the env
    """
    import sb3_infonav  # noqa: F401  (registers the ids in a fresh worker process)

    if env_id not in gym.registry:
        known = sorted(k for k in gym.registry if k.startswith("InfoNav/"))
        raise ValueError(f"unknown env id {env_id!r}; the registered InfoNav ids are {known}")
    env = gym.make(env_id, **dict(env_kwargs or {})).unwrapped
    if not isinstance(env, GraphNavEnv):
        raise TypeError(f"{env_id} makes a {type(env).__name__}; evaluation needs a GraphNavEnv")
    return env


def sample_tasks(env: GraphNavEnv, n: int, seed: int = 0) -> list[NavTask]:
    """``n`` tasks drawn by the env's own sampler from ``seed`` (the same seed gives the same list).

    An env that replays a task list (its ``tasks`` kwarg, or a dataset's published list) gives the first
    ``n`` tasks of that list instead, never a task twice.

    :param env: the env
    :param n: number of tasks
    :param seed: seed of the sampler
    """
    if n <= 0:
        raise ValueError(f"the number of episodes must be positive, got {n}")
    if env.task_list is not None:
        return list(env.task_list[:n])
    tasks = []
    for i in range(n):
        _, info = env.reset(seed=seed if i == 0 else None)
        tasks.append(NavTask.from_dict(info["task"]))
    return tasks


def read_tasks(path: str | os.PathLike[str], env: GraphNavEnv) -> list[NavTask]:
    """A task list file, checked entry by entry against the env's scenes.

    :param path: JSON file: a list of task dicts or ``{"tasks": [...]}``
    :param env: the env the tasks will run in
    :raises ValueError: naming the file and every bad entry
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"task list {path} does not exist")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"task list {path} is not valid JSON: {e}") from None
    entries = raw.get("tasks") if isinstance(raw, dict) else raw
    if not isinstance(entries, list):
        raise ValueError(f'task list {path} must hold a list of tasks or {{"tasks": [...]}}, got {type(raw).__name__}')
    problems, tasks = [], []
    scenes = {n: env.scene_graph(n) for n in env.scene_names}
    for i, entry in enumerate(entries):
        try:
            task = task_from_entry(entry, scenes)
            check_task(env, task)
            tasks.append(task)
        except (ValueError, KeyError, TypeError) as e:
            problems.append(f"  entry {i}: {e}")
    if problems:
        shown = problems[:10] + ([f"  ... and {len(problems) - 10} more"] if len(problems) > 10 else [])
        raise ValueError(f"task list {path} has {len(problems)} bad entries of {len(entries)}:\n" + "\n".join(shown))
    if not tasks:
        raise ValueError(f"task list {path} is empty")
    return tasks


def check_task(env: GraphNavEnv, task: NavTask) -> None:
    """Raise ValueError unless ``task`` can run in ``env`` (known scene, valid ids, goal reachable from the start).

    :param env: the env the task will run in (reset by the check)
    :param task: the task
    """
    if task.scene not in env.scene_names:
        split = f" of split {env.split!r}" if env.split else ""
        raise ValueError(f"scene {task.scene!r} is not among this env's scenes{split} ({env.scene_names}); check --split")
    scene = env.scene_graph(task.scene)
    if not 0 <= task.start < scene.num_states:
        raise ValueError(f"start {task.start} is not a state of {task.scene!r} (0..{scene.num_states - 1})")
    if not 0 <= task.target_view < scene.num_states:
        raise ValueError(f"target_view {task.target_view} is not a state of {task.scene!r} (0..{scene.num_states - 1})")
    if task.goal_object != IMAGE_GOAL:
        scene.object(task.goal_object)  # KeyError naming the scene and the id
    env.reset(options={"task": task})  # the env's own reachability check


# ---------------------------------------------------------------------------------------------- policies
class EvalPolicy:
    """What the episode loop asks of a policy: one action per env of a VecEnv."""

    #: row name in the tables
    label = "policy"

    def reset(self) -> None:
        """Forget everything of a previous evaluation."""

    def start_episode(self, env_index: int, task_index: int) -> None:
        """Env ``env_index`` starts the task at position ``task_index`` of the task list.

        :param env_index: index of the env in the VecEnv
        :param task_index: position of the task in the task list
        """

    def act(self, obs: Any, vec_env: Any, episode_starts: np.ndarray) -> np.ndarray:
        """The actions of all envs.

        :param obs: the VecEnv's batched observation
        :param vec_env: the VecEnv (the oracle asks it for ``oracle_action``)
        :param episode_starts: bool (n_envs,): which envs have just started an episode
        """
        raise NotImplementedError


class OraclePolicy(EvalPolicy):
    """The shortest-path oracle, ``env.oracle_action()`` (the ceiling row: SR = SPL = 1)."""

    label = "oracle"

    def act(self, obs: Any, vec_env: Any, episode_starts: np.ndarray) -> np.ndarray:
        return np.asarray(vec_env.env_method("oracle_action"), dtype=np.int64)


class RandomPolicy(EvalPolicy):
    """Uniform random actions (the floor row); each task draws from its own generator seeded by (seed, task index).

    Per-task generators make its numbers independent of how tasks are spread over workers.

    :param seed: base seed
    :param n_actions: size of the action space
    """

    label = "random"

    def __init__(self, seed: int = 0, n_actions: int = len(ACTIONS)) -> None:
        self.seed, self.n_actions = int(seed), int(n_actions)
        self._rngs: dict[int, np.random.Generator] = {}

    def reset(self) -> None:
        self._rngs.clear()

    def start_episode(self, env_index: int, task_index: int) -> None:
        self._rngs[env_index] = np.random.default_rng([self.seed, task_index])

    def act(self, obs: Any, vec_env: Any, episode_starts: np.ndarray) -> np.ndarray:
        return np.array([self._rngs[i].integers(self.n_actions) for i in range(len(episode_starts))], dtype=np.int64)


class ModelPolicy(EvalPolicy):
    """A trained SB3 model, through ``model.predict`` (recurrent policies get their state and ``episode_start``).

    Each env is predicted on its own, and sampled actions draw from a torch generator seeded by (seed, task index),
    so that the episodes of a task list do not depend on how many envs share a batch (``--n-envs``): a batch of one
    gives the same floats whatever the other envs hold, and no episode consumes another's random numbers.

    :param model: an SB3 algorithm (InfoNavA2C, A2C, PPO, RecurrentPPO, ...)
    :param deterministic: take the most likely action instead of sampling
    :param label: row name
    :param seed: base seed of the sampled actions
    :param stop_threshold: sample stop only where the policy gives it at least this probability (the other
        actions keep their ratios); 0 samples the policy as it is, as the paper does. A decoding rule for
        deployment, to be chosen on validation houses: a stop ends the episode, so a stop drawn at a small
        probability far from the goal costs the whole episode.
    :param move_temperature: sample the movement actions at this temperature (their probabilities raised to 1/T
        within their total, stop's probability kept, after ``stop_threshold``); 1 samples them as the policy gives
        them. Above 1 fewer episodes run to the step limit (docs/RESULTS.md). Another decoding rule to choose on
        validation houses.
    :param latent_mean: an InfoNavPolicy acts on the posterior mean of z and samples only its actions (the paper
        samples both); another decoding rule
    """

    def __init__(
        self,
        model: Any,
        deterministic: bool = False,
        label: str = "model",
        seed: int = 0,
        stop_threshold: float = 0.0,
        move_temperature: float = 1.0,
        latent_mean: bool = False,
    ) -> None:
        self.model, self.deterministic, self.label, self.seed = model, deterministic, label, int(seed)
        self.stop_threshold = check_stop_threshold(stop_threshold)
        self.move_temperature = check_move_temperature(move_temperature)
        policy = getattr(model, "policy", None)
        if latent_mean:
            if deterministic:
                raise ValueError("latent_mean applies to sampled actions; deterministic=True takes the posterior mean anyway")
            if not hasattr(policy, "latent_mean"):
                name = type(policy).__name__
                raise ValueError(f"latent_mean needs a policy with a latent z (InfoNavPolicy); {name} has none")
        if hasattr(policy, "latent_mean"):
            policy.latent_mean = bool(latent_mean)  # also turns off a rule an earlier evaluation of the model set
        self.latent_mean = bool(latent_mean)
        for name, value, default in (
            ("stop_threshold", self.stop_threshold, 0.0),
            ("move_temperature", self.move_temperature, 1.0),
        ):
            if value == default:
                continue
            if deterministic:
                raise ValueError(f"{name} applies to sampled actions; it has no meaning with deterministic=True")
            if getattr(model.policy, "lstm_actor", None) is not None or getattr(model.policy, "recurrent", False):
                raise ValueError(f"{name} needs a feed-forward policy; a recurrent one keeps its state in predict()")
        self._state: Any = None
        self._rng_states: dict[int, Any] = {}

    def reset(self) -> None:
        self._state = None  # a recurrent state left by an earlier evaluation
        self._rng_states.clear()

    def _cuda(self) -> list[Any]:
        device = getattr(self.model, "device", None)
        return [device] if device is not None and getattr(device, "type", "") == "cuda" else []

    def start_episode(self, env_index: int, task_index: int) -> None:
        if self.deterministic:
            return
        import torch

        seed = int(np.random.SeedSequence([self.seed, task_index]).generate_state(1)[0])
        with torch.random.fork_rng(devices=self._cuda()):
            torch.manual_seed(seed)
            self._rng_states[env_index] = (torch.get_rng_state(), [torch.cuda.get_rng_state(d) for d in self._cuda()])

    def _predict_one(self, obs: Any, state: Any, episode_start: np.ndarray) -> tuple[np.ndarray, Any]:
        if self.stop_threshold > 0.0 or self.move_temperature != 1.0:
            return self._sample_decoded(obs), state
        # non-recurrent policies ignore state and episode_start and hand the state back unchanged
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=self.deterministic)

    def _sample_decoded(self, obs: Any) -> np.ndarray:
        """An action drawn from the policy's probabilities under the decoding rules (stop threshold, temperature)."""
        import torch

        from sb3_infonav.policies import decode

        policy = self.model.policy
        policy.set_training_mode(False)
        check_observation(obs, policy.observation_space)  # as InfoNav policies' predict() does
        obs_tensor, _ = policy.obs_to_tensor(obs)
        with torch.no_grad():
            # z is sampled inside, as in predict(deterministic=False)
            probs = policy.get_distribution(obs_tensor).distribution.probs
            probs = decode(probs, self.stop_threshold, self.move_temperature)
            return torch.multinomial(probs, 1)[:, 0].cpu().numpy()

    def act(self, obs: Any, vec_env: Any, episode_starts: np.ndarray) -> np.ndarray:
        import torch

        n = len(episode_starts)
        actions = np.empty(n, dtype=np.int64)
        states = []
        for i in range(n):
            obs_i = {k: v[i : i + 1] for k, v in obs.items()} if isinstance(obs, dict) else obs[i : i + 1]
            state_i = None if self._state is None else _state_of(self._state, i)
            if self.deterministic or i not in self._rng_states:
                action, state = self._predict_one(obs_i, state_i, episode_starts[i : i + 1])
            else:
                cpu, cuda = self._rng_states[i]
                with torch.random.fork_rng(devices=self._cuda()):
                    torch.set_rng_state(cpu)
                    for d, st in zip(self._cuda(), cuda):
                        torch.cuda.set_rng_state(st, d)
                    action, state = self._predict_one(obs_i, state_i, episode_starts[i : i + 1])
                    self._rng_states[i] = (torch.get_rng_state(), [torch.cuda.get_rng_state(d) for d in self._cuda()])
            actions[i] = int(np.asarray(action).reshape(-1)[0])
            states.append(state)
        if states and states[0] is not None:
            self._state = _join_states(states)
        return actions


def _state_of(state: Any, i: int) -> Any:
    """Env ``i``'s part of a recurrent state: sb3-contrib's tuple of (n_layers, n_envs, hidden) arrays, or one
    array with the envs first."""
    if isinstance(state, tuple):
        return tuple(s[:, i : i + 1] for s in state)
    return state[i : i + 1]


def _join_states(states: list[Any]) -> Any:
    if isinstance(states[0], tuple):
        return tuple(np.concatenate([s[k] for s in states], axis=1) for k in range(len(states[0])))
    return np.concatenate(states, axis=0)


#: --algo name -> (module, class)
ALGOS: dict[str, tuple[str, str]] = {
    "infonav_a2c": ("sb3_infonav.infonav_a2c", "InfoNavA2C"),
    "a2c": ("stable_baselines3", "A2C"),
    "ppo": ("stable_baselines3", "PPO"),
    "recurrent_ppo": ("sb3_contrib", "RecurrentPPO"),
}


def _saved_policy_module(path: Path) -> str:
    """The module of the policy class recorded in a saved model's ``data`` (empty when unreadable)."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
        return str(data.get("policy_class", {}).get("__module__", ""))
    except (KeyError, ValueError, zipfile.BadZipFile, AttributeError):
        return ""


def resolve_algo(path: str | os.PathLike[str], algo: str = "auto") -> str:
    """The ``ALGOS`` key to load a model with: ``algo`` itself, or guessed from the saved policy class.

    ``auto`` picks RecurrentPPO for sb3-contrib recurrent policies, InfoNavA2C for this package's
    policies or when it is importable, else A2C (A2C and PPO policies predict alike).

    :param path: the saved ``.zip``
    :param algo: a key of :data:`ALGOS` or ``"auto"``
    """
    if algo != "auto":
        if algo not in ALGOS:
            raise ValueError(f"unknown --algo {algo!r}; expected auto or one of {sorted(ALGOS)}")
        return algo
    module = _saved_policy_module(Path(path))
    if "recurrent" in module:
        return "recurrent_ppo"
    if module.startswith("sb3_infonav"):
        return "infonav_a2c"
    if module.startswith("stable_baselines3"):
        return "a2c"
    try:
        __import__(ALGOS["infonav_a2c"][0])
        return "infonav_a2c"
    except ImportError:
        return "a2c"


def load_model(path: str | os.PathLike[str], algo: str = "auto", device: str = "auto") -> Any:
    """Load a saved SB3 model.

    :param path: the ``.zip`` written by ``model.save`` (the suffix may be left out)
    :param algo: a key of :data:`ALGOS` or ``"auto"`` (:func:`resolve_algo`)
    :param device: torch device
    """
    import importlib

    from sb3_infonav.validation import read_model_file

    p, _, _ = read_model_file(path)  # missing, truncated, damaged, or not a model: one message, before unpickling
    key = resolve_algo(p, algo)
    module, name = ALGOS[key]
    try:
        cls = getattr(importlib.import_module(module), name)
    except ImportError as e:
        extra = " (pip install sb3-contrib)" if module == "sb3_contrib" else ""
        raise ImportError(f"--algo {key} needs {module}.{name}, which cannot be imported: {e}{extra}") from None
    if key == "infonav_a2c":
        return cls.load(p, device=device)  # its load() names what does not fit (validation.check_model_file)
    try:
        return cls.load(p, device=device)
    except (RuntimeError, KeyError, ValueError) as e:
        # typically a state dict that does not fit the policy class of the installed code
        raise ValueError(
            f"model file {p} does not load as {name} ({e.__class__.__name__}: {str(e).splitlines()[0]}); "
            f"pass --algo if it was trained with another algorithm, or load it with the code version that saved it"
        ) from None


def model_resolution(model: Any) -> int | None:
    """The image side a model was trained on, read from its observation space (channel-first after SB3's transpose)."""
    space = getattr(model, "observation_space", None)
    if isinstance(space, gym.spaces.Dict) and "view_0" in space.spaces:
        return int(space["view_0"].shape[-2])
    return None


def model_prev_collision(model: Any) -> bool:
    """Whether a model was trained with ``prev_collision=True`` (its prev_action space also codes collisions)."""
    from sb3_infonav.envs.graph_nav_env import N_PREV_WITH_COLLISION

    space = getattr(model, "observation_space", None)
    if isinstance(space, gym.spaces.Dict) and isinstance(space.spaces.get("prev_action"), gym.spaces.Discrete):
        return int(space["prev_action"].n) == N_PREV_WITH_COLLISION
    return False


def check_spaces(model: Any, env: GraphNavEnv) -> None:
    """Raise ValueError when the env's observations do not fit the model.

    :param model: a loaded SB3 model
    :param env: the env it will act in
    """
    from stable_baselines3.common.preprocessing import is_image_space_channels_first

    ms = getattr(model, "observation_space", None)
    if not isinstance(ms, gym.spaces.Dict):
        raise ValueError(f"the model expects {ms}, a GraphNavEnv gives Dict observations")
    for key, space in env.observation_space.spaces.items():
        if key not in ms.spaces:
            raise ValueError(f"the model has no observation key {key!r} (it has {sorted(ms.spaces)})")
        if isinstance(space, gym.spaces.Discrete) and space != ms[key]:
            hint = " (make the env with the model's prev_collision setting)" if key == "prev_action" else ""
            raise ValueError(f"observation {key!r}: the model expects {ms[key]}, the env gives {space}{hint}")
        want = ms[key].shape
        got = space.shape
        if len(want) == 3 and is_image_space_channels_first(ms[key]):
            got = (got[2], got[0], got[1]) if len(got) == 3 else got
        if tuple(want) != tuple(got):
            raise ValueError(
                f"observation {key!r}: the model expects shape {want}, the env gives {space.shape}; pass --resolution"
            )


# ---------------------------------------------------------------------------------------------- episode loop
def _worker_env(env_id: str, env_kwargs: dict[str, Any]) -> GraphNavEnv:
    return make_env(env_id, env_kwargs)


def assign_tasks(n_tasks: int, n_workers: int) -> list[list[int]]:
    """Task indices of each worker: worker ``i`` replays tasks ``i, i + n, i + 2n, ...`` (a fixed, balanced split).

    :param n_tasks: length of the task list
    :param n_workers: number of env processes
    """
    n_workers = max(1, min(n_workers, n_tasks))
    return [list(range(i, n_tasks, n_workers)) for i in range(n_workers)]


def evaluate(
    env_id: str,
    tasks: Sequence[NavTask],
    policy: EvalPolicy,
    env_kwargs: Mapping[str, Any] | None = None,
    n_envs: int = 1,
    seed: int = 0,
    progress: bool = True,
    config: Mapping[str, Any] | None = None,
    bin_width: float = 1.0,
    start_method: str | None = None,
    measures: Sequence[type[Measure]] = DEFAULT_MEASURES,
) -> EvaluationResult:
    """Run ``policy`` once on every task and record the episodes.

    Worker ``i`` gets its slice of the task list (:func:`assign_tasks`) as its ``tasks`` kwarg and
    replays it in order; episodes are stored by task index, so the result does not depend on which
    worker finishes first. Workers that are done keep stepping (a VecEnv steps all envs) and their
    extra episodes are dropped.

    :param env_id: registered env id
    :param tasks: the task list
    :param policy: the policy to run
    :param env_kwargs: env keyword arguments (``tasks`` is set here)
    :param n_envs: env processes; more than 1 uses a SubprocVecEnv
    :param seed: seed of torch (stochastic models) and of the envs
    :param progress: show a tqdm bar over episodes
    :param config: recorded in the result as is
    :param bin_width: bin width of the distance table, metres
    :param start_method: multiprocessing start method of the SubprocVecEnv (its default when None)
    :param measures: measure classes to record
    """
    from stable_baselines3.common.utils import set_random_seed

    if not tasks:
        raise ValueError("the task list is empty")
    kwargs = {k: v for k, v in dict(env_kwargs or {}).items() if k != "tasks"}
    slices = assign_tasks(len(tasks), n_envs)
    fns: list[Callable[[], gym.Env]] = [
        partial(_worker_env, env_id, {**kwargs, "tasks": [tasks[j].to_dict() for j in sl]}) for sl in slices
    ]
    with _isolated_rng():
        set_random_seed(seed)
        return _run_episodes(
            fns=fns,
            slices=slices,
            tasks=tasks,
            policy=policy,
            seed=seed,
            progress=progress,
            config=config,
            bin_width=bin_width,
            start_method=start_method,
            measures=measures,
        )


@contextlib.contextmanager
def _isolated_rng() -> Iterator[None]:
    """Seed freely inside, give the caller's random, numpy and torch generators back untouched afterwards.

    A validation run in the middle of training must not rewind the training's random streams.
    """
    import random

    import torch

    py_state, np_state = random.getstate(), np.random.get_state()  # noqa: NPY002 (the state set_random_seed seeds)
    devices = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
    with torch.random.fork_rng(devices=devices):
        try:
            yield
        finally:
            random.setstate(py_state)
            np.random.set_state(np_state)  # noqa: NPY002


def _run_episodes(
    fns: list[Callable[[], gym.Env]],
    slices: list[list[int]],
    tasks: Sequence[NavTask],
    policy: EvalPolicy,
    seed: int,
    progress: bool,
    config: Mapping[str, Any] | None,
    bin_width: float,
    start_method: str | None,
    measures: Sequence[type[Measure]],
) -> EvaluationResult:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    from tqdm.auto import tqdm

    if len(fns) > 1 and (start_method or "forkserver") == "forkserver" and "forkserver" in mp.get_all_start_methods():
        # workers fork from a server that has imported SB3 (torch) and the env once, instead of each importing them
        mp.set_forkserver_preload(["stable_baselines3.common.vec_env.subproc_vec_env", "sb3_infonav.evaluation"])
    vec = DummyVecEnv(fns) if len(fns) == 1 else SubprocVecEnv(fns, start_method=start_method)
    results: list[EpisodeResult | None] = [None] * len(tasks)
    try:
        vec.seed(seed)
        obs = vec.reset()
        n = vec.num_envs
        policy.reset()
        pos = [0] * n
        recorders: list[EpisodeRecorder | None] = [None] * n

        def start(i: int) -> None:
            idx = slices[i][pos[i]]
            info = vec.reset_infos[i]
            if NavTask.from_dict(info["task"]) != tasks[idx]:
                raise RuntimeError(f"worker {i} runs {info['task']}, expected task {idx} {tasks[idx].to_dict()}")
            recorders[i] = EpisodeRecorder(idx, info, measures)
            policy.start_episode(i, idx)

        for i in range(n):
            start(i)
        episode_starts = np.ones(n, dtype=bool)
        with tqdm(total=len(tasks), desc=f"evaluate {policy.label}", unit="ep", disable=not progress) as bar:
            while any(r is not None for r in recorders):
                actions = policy.act(obs, vec, episode_starts)
                obs, rewards, dones, infos = vec.step(actions)
                for i in range(n):
                    rec = recorders[i]
                    if rec is None:
                        continue
                    # DummyVecEnv buffers rewards as float32, SubprocVecEnv stacks float64: round alike
                    rec.step(int(actions[i]), float(np.float32(rewards[i])), infos[i])
                    if dones[i]:
                        results[rec.index] = rec.finish()
                        bar.update(1)
                        pos[i] += 1
                        recorders[i] = None
                        if pos[i] < len(slices[i]):
                            start(i)
                episode_starts = np.asarray(dones, dtype=bool)
    finally:
        vec.close()
    done = [r for r in results if r is not None]
    assert len(done) == len(tasks)
    return EvaluationResult(policy.label, dict(config or {}), done, bin_width)


# ---------------------------------------------------------------------------------------------- replay
def replay_states(scene: SceneGraph, start: int, actions: Sequence[int]) -> np.ndarray:
    """The states visited by an episode, start first, one per action (a blocked move or the stop stays put).

    :param scene: the episode's scene
    :param start: start state
    :param actions: the actions taken
    """
    t = np.asarray(scene.transitions)
    states = [int(start)]
    s = int(start)
    for a in actions:
        if a != STOP:
            nxt = int(t[s, a])
            s = nxt if nxt >= 0 else s
        states.append(s)
    return np.asarray(states, dtype=np.int64)


def goal_locations(env: GraphNavEnv, task: NavTask | Mapping[str, Any]) -> np.ndarray:
    """Location ids where stopping (facing the goal object) succeeds for ``task``.

    :param env: an env holding the task's scene
    :param task: the task
    """
    task = task if isinstance(task, NavTask) else NavTask.from_dict(task)
    scene = env.scene_graph(task.scene)
    goal = SceneOracle(scene).goal_set(task.goal_object, task.target_view, env.success_distance)
    return np.unique(np.asarray(scene.location)[goal])
