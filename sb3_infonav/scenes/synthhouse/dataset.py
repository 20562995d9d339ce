"""The default SynthHouse dataset: which houses, where they are cached, and its evaluation tasks.

The houses, their splits and goal classes are defined by ``envs/synthhouse.json``. The dataset
is generated on first use into ``data_root()/synthhouse/<version>`` (``SB3_INFONAV_DATA`` or the
user cache directory) and reused after. Generation is safe when several processes start at once
(SubprocVecEnv workers): one takes a lock and builds the dataset under a temporary name, renames it
when complete, and the others wait on the lock and then find it done.

The default evaluation tasks of the val and test houses (known and novel targets) are committed as
``envs/synthhouse_tasks_<split>_<targets>.json``. They name states of the generated houses, so they
record the dataset version and are refused by a dataset of another version.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_infonav._data import PACKAGE_DATA, data_root, env_definition
from sb3_infonav.scenes.oracle import SceneOracle
from sb3_infonav.scenes.scene_graph import SceneGraph, replace_directory
from sb3_infonav.scenes.synthhouse.generator import GENERATOR_VERSION, SynthHouseConfig, make_house_scene
from sb3_infonav.scenes.tasks import NavTask, load_tasks, save_tasks

DATASET = "synthhouse"
MANIFEST = "manifest.json"
EVAL_SPLITS = ("val", "test")
TARGETS = ("known", "novel")


@dataclass(frozen=True)
class HouseSpec:
    """One house of the dataset definition.

    :param name: scene name, ``SynthHouse<number>`` (numbered like AI2-THOR's FloorPlans: kitchens 1-, living rooms 201-)
    :param category: the category of its largest room
    :param split: train, val or test
    :param seed: the generator seed
    """

    name: str
    category: str
    split: str
    seed: int


#: An environment variable naming a JSON file that replaces ``envs/synthhouse.json``: other houses, splits or seeds.
DEFINITION_ENV = "SB3_INFONAV_SYNTHHOUSE_DEFINITION"


def definition() -> dict[str, Any]:
    """``envs/synthhouse.json``, or the file named by ``$SB3_INFONAV_SYNTHHOUSE_DEFINITION``.

    A dataset of another definition has another version, so it lives in a directory of its own and
    the committed task lists refuse it (its val/test splits sample their tasks with ``tasks=None``).
    """
    override = os.environ.get(DEFINITION_ENV)
    if not override:
        return env_definition(DATASET)
    path = Path(override).expanduser()
    try:
        defn = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"${DEFINITION_ENV}={override}: cannot read a SynthHouse definition there ({e})") from e
    missing = [k for k in ("seed", "categories", "houses_per_category", "splits", "goal_classes") if k not in defn]
    if missing:
        raise ValueError(f"${DEFINITION_ENV}={override}: the definition lacks {missing} (see envs/synthhouse.json)")
    return defn


def house_specs(defn: dict[str, Any] | None = None) -> list[HouseSpec]:
    """The houses of a dataset definition, in name order per category."""
    defn = defn or definition()
    specs = []
    for category, offset in defn["categories"].items():
        for i in range(1, int(defn["houses_per_category"]) + 1):
            split = next((s for s, (lo, hi) in defn["splits"].items() if lo <= i <= hi), None)
            if split is None:
                raise ValueError(f"envs/{DATASET}.json: house {i} of {category} is in no split range of {defn['splits']}")
            number = offset + i
            specs.append(HouseSpec(f"SynthHouse{number}", category, split, int(defn["seed"]) * 10000 + number))
    return specs


def extra_train_specs(train_houses: int, defn: dict[str, Any] | None = None) -> list[HouseSpec]:
    """The training houses past the definition's, for ``train_houses`` houses a category in all.

    They are numbered on from the definition's last house of each category and seeded by the same rule,
    so the val and test houses (and their committed task lists) stay as they are. The paper's AI2-THOR
    split trains on 20 scenes a category; ``envs/synthhouse.json`` has 8.

    :param train_houses: training houses a category wanted, at least the definition's
    :raises ValueError: when the houses would run into the next category's numbers
    """
    defn = defn or definition()
    lo, hi = defn["splits"]["train"]
    have, last = hi - lo + 1, int(defn["houses_per_category"])
    extra = int(train_houses) - have
    if extra <= 0:
        return []
    offsets = {c: int(o) for c, o in defn["categories"].items()}
    # a category's house numbers end where the next category's begin
    limit = {c: min((p - o for p in offsets.values() if p > o), default=10**6) - 1 for c, o in offsets.items()}
    specs = []
    for category, offset in offsets.items():
        if last + extra > limit[category]:
            most = min(limit.values()) - last + have
            raise ValueError(
                f"train_houses={train_houses}: {category}'s houses would run into the next category's numbers "
                f"(categories {defn['categories']}); at most {most} training houses a category"
            )
        for i in range(last + 1, last + extra + 1):
            number = offset + i
            specs.append(HouseSpec(f"SynthHouse{number}", category, "train", int(defn["seed"]) * 10000 + number))
    return specs


#: Added test houses are seeded from here on (seed * 10000 + EXTRA_TEST_SEED + number): past every house number of
#: a definition and of :func:`extra_train_specs`, so that no training house is ever among them.
EXTRA_TEST_SEED = 5000
#: The added test houses' names: this prefix and their number
ADDED_TEST_PREFIX = "SynthHouseT"


def extra_test_specs(test_houses: int, defn: dict[str, Any] | None = None) -> list[HouseSpec]:
    """The test houses past the definition's, for ``test_houses`` houses a category in all.

    They are named ``SynthHouseT<number>`` (numbered from 1 within each category, as the definition numbers its
    houses) and seeded apart from every house the definition or ``train_houses`` can make, so they are unseen
    whatever the training houses. The definition's test houses and their committed task lists stay as they are.

    :param test_houses: test houses a category wanted, at least the definition's
    :raises ValueError: when the names would run into the next category's numbers
    """
    defn = defn or definition()
    lo, hi = defn["splits"]["test"]
    extra = int(test_houses) - (hi - lo + 1)
    if extra <= 0:
        return []
    offsets = {c: int(o) for c, o in defn["categories"].items()}
    limit = {c: min((p - o for p in offsets.values() if p > o), default=10**6) - 1 for c, o in offsets.items()}
    if extra > min(limit.values()):
        raise ValueError(
            f"test_houses={test_houses}: at most {min(limit.values()) + hi - lo + 1} test houses a category "
            f"(categories {defn['categories']})"
        )
    base = int(defn["seed"]) * 10000 + EXTRA_TEST_SEED
    taken = {s.seed for s in house_specs(defn)}
    specs = [
        HouseSpec(f"{ADDED_TEST_PREFIX}{offset + i}", category, "test", base + offset + i)
        for category, offset in offsets.items()
        for i in range(1, extra + 1)
    ]
    if taken & {s.seed for s in specs}:  # only a definition with house numbers past EXTRA_TEST_SEED gets here
        raise ValueError(f"test_houses={test_houses}: the added houses' seeds would repeat houses of the definition")
    return specs


def extra_train_dir(specs: Sequence[HouseSpec], config: SynthHouseConfig | None = None) -> Path:
    """``data_root()/synthhouse/extra-<digest of the houses and settings>``: where added training or test houses
    are cached."""
    return data_root() / DATASET / f"extra-v{GENERATOR_VERSION}-{len(specs)}-{_digest(specs, config or SynthHouseConfig())}"


def check_train_houses(train_houses: Any, kwarg: str = "train_houses") -> int:
    """``train_houses`` (or the env kwarg named ``kwarg``) as an int, or a ValueError naming it."""
    if isinstance(train_houses, bool) or not isinstance(train_houses, (int, np.integer)) or train_houses < 1:
        what = kwarg.split("_")[0] + ("ing" if kwarg == "train_houses" else "")
        raise ValueError(f"{kwarg} must be a positive int ({what} houses a category), got {train_houses!r}")
    return int(train_houses)


def select_train_houses(scenes: Sequence[SceneGraph], train_houses: int, modality: str = "rgb") -> list[SceneGraph]:
    """The training scenes for ``train_houses`` houses a category: the first of each category when that is
    fewer than the dataset's, else all of them and the extra houses of :func:`extra_train_specs`, generated
    into :func:`extra_train_dir` on first use.
    """
    train_houses = check_train_houses(train_houses)
    specs = extra_train_specs(train_houses)
    if not specs:
        categories = [s.category for s in scenes]  # in house order within each category
        return [s for i, s in enumerate(scenes) if categories[:i].count(s.category) < train_houses]
    return list(scenes) + _added_houses(specs, modality)


def _added_houses(specs: Sequence[HouseSpec], modality: str) -> list[SceneGraph]:
    """The houses of ``specs``, generated into :func:`extra_train_dir` on first use."""
    config = config_for(modality)
    root = generate_dataset(extra_train_dir(specs, config), specs=specs, config=config)
    return load_dataset(root, modality=modality, generate=False)


def select_test_houses(scenes: Sequence[SceneGraph], test_houses: int, modality: str = "rgb") -> list[SceneGraph]:
    """The test scenes for ``test_houses`` houses a category: the first of each category when that is at most the
    dataset's, else all of them and the added houses of :func:`extra_test_specs`, generated on first use."""
    test_houses = check_train_houses(test_houses, "test_houses")
    specs = extra_test_specs(test_houses)
    if not specs:
        categories = [s.category for s in scenes]
        return [s for i, s in enumerate(scenes) if categories[:i].count(s.category) < test_houses]
    return list(scenes) + _added_houses(specs, modality)


def tasks_of_test_houses(
    scenes: Sequence[SceneGraph], targets: str, data_dir: str | os.PathLike[str] | None = None
) -> list[NavTask]:
    """The default task list of the test scenes that ``test_houses`` chose: the committed list's tasks in the
    dataset's houses among them, then, for the added houses, tasks sampled by the same recipe at the same number a
    house, with a seed of their own (cached beside the houses, so every worker replays the same list).

    The committed tasks come first and in their order, so ``--episodes 250`` (or fewer) replays the committed list
    when all the dataset's test houses are in.
    """
    names = {s.name for s in scenes}
    tasks = [t for t in load_default_tasks("test", targets, data_dir) if t.scene in names]
    added = [s for s in scenes if s.name.startswith(ADDED_TEST_PREFIX)]
    if not added:
        return tasks
    defn = definition()
    lo, hi = defn["splits"]["test"]
    params = defn.get("tasks", {})
    recipe = task_recipe(defn)  # the committed lists' recipe, at their number of tasks a house
    n = round(recipe["n"] * len(added) / ((hi - lo + 1) * len(defn["categories"])))
    # the file's name holds all that the list depends on: the houses, their generator, the recipe
    spec = json.dumps(
        {"houses": sorted(s.name for s in added), "dataset": dataset_version(defn), "n": n, "params": params}, sort_keys=True
    )
    digest = hashlib.sha1(spec.encode()).hexdigest()[:8]
    path = data_root() / DATASET / f"added-test-tasks-v{GENERATOR_VERSION}-{digest}-{targets}.json"
    if path.is_file():
        return tasks + load_tasks(json.loads(path.read_text())["tasks"])
    recipe["n"] = n
    extra = sample_eval_tasks(
        added, defn["goal_classes"], targets, seed=int(defn["seed"]) + EXTRA_TEST_SEED + TARGETS.index(targets), **recipe
    )
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    save_tasks(extra, tmp, dataset=DATASET, split="test", targets=targets, added_houses=sorted(s.name for s in added))
    os.replace(tmp, path)  # atomic: a worker that arrives meanwhile samples the same list and writes the same file
    return tasks + extra


#: The modalities of the dataset that ``modality="depth"`` or ``"semantic"`` asks for.
ALL_MODALITIES = ("rgb", "depth", "semantic")


def dataset_version(defn: dict[str, Any] | None = None, config: SynthHouseConfig | None = None) -> str:
    """``v<generator version>-<digest of the houses and renderer settings>``.

    The stored modalities are left out: they change the images kept, not the states, so a task list
    serves every modality.
    """
    return f"v{GENERATOR_VERSION}-{_digest(house_specs(defn), config or SynthHouseConfig(), modalities=False)}"


def _digest(specs: Sequence[HouseSpec], config: SynthHouseConfig, modalities: bool = True) -> str:
    """8 hex digits naming the houses and the generator settings (with or without the stored modalities)."""
    settings = asdict(config)
    if not modalities:
        settings.pop("modalities")
    payload = json.dumps({"houses": [asdict(s) for s in specs], "config": settings}, sort_keys=True)
    return hashlib.sha1(payload.encode()).hexdigest()[:8]


def config_for(modality: str) -> SynthHouseConfig:
    """The generator settings whose dataset has ``modality``: rgb alone, or all three modalities."""
    if modality not in ALL_MODALITIES:
        raise ValueError(f"modality must be one of {ALL_MODALITIES}, got {modality!r}")
    return SynthHouseConfig() if modality == "rgb" else SynthHouseConfig(modalities=ALL_MODALITIES)


def default_dataset_dir(config: SynthHouseConfig | None = None) -> Path:
    """``data_root()/synthhouse/<version>``, with a suffix naming the modalities when they are more than rgb."""
    config = config or SynthHouseConfig()
    suffix = "" if tuple(config.modalities) == ("rgb",) else "-" + "-".join(config.modalities)
    return data_root() / DATASET / (dataset_version(config=config) + suffix)


def read_manifest(root: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest of a complete dataset directory, or None when there is none (yet)."""
    f = Path(root) / MANIFEST
    if not f.is_file():
        return None
    return json.loads(f.read_text())


#: Seconds between "still waiting" messages of a process waiting for another one's build.
LOCK_MESSAGE_INTERVAL = 60.0


@contextlib.contextmanager
def build_lock(path: Path, what: str, poll: float = 0.5) -> Iterator[None]:
    """An exclusive lock between processes (POSIX ``flock``) that says who holds it.

    The holder writes its pid and host into the lock file. A process that finds the lock taken prints
    which process builds ``what`` and waits, repeating the message every :data:`LOCK_MESSAGE_INTERVAL`
    seconds. The kernel releases a ``flock`` when its holder dies, so the lock of a killed builder
    never blocks anyone. A no-op where fcntl is missing (Windows).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            waited, last = 0.0, -LOCK_MESSAGE_INTERVAL
            while True:
                if waited - last >= LOCK_MESSAGE_INTERVAL:
                    still = "still " if waited else ""
                    print(
                        f"sb3-infonav: {still}waiting for {holder} to finish building {what} "
                        f"({waited:.0f} s so far; lock {path})",
                        file=sys.stderr,
                        flush=True,
                    )
                    last = waited
                time.sleep(poll)
                waited += poll
                try:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    continue
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"process {os.getpid()} on {socket.gethostname()}")
            fh.flush()
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fh.flush()
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def build_house(
    spec: HouseSpec, config: SynthHouseConfig, out: str | os.PathLike[str], keep: Callable[[], bool] | None = None
) -> tuple[str, int]:
    """Generate, render and save one house into ``out/<name>``; returns its name and number of states.

    :param keep: asked after rendering; when it says False the house is not saved (its builder is gone)
    """
    scene = make_house_scene(spec.seed, spec.category, name=spec.name, split=spec.split, config=config)
    if keep is not None and not keep():
        raise SystemExit(1)
    scene.save(Path(out) / spec.name, source=f"SynthHouse generator v{GENERATOR_VERSION}, seed {spec.seed}")
    return spec.name, scene.num_states


def _package_parent() -> str:
    """The directory holding the ``sb3_infonav`` package, so a worker imports this very copy of it."""
    return str(Path(__file__).resolve().parents[3])


def _render_in_subprocesses(
    specs: Sequence[HouseSpec], config: SynthHouseConfig, out: Path, workers: int, done: Callable[[str, int], None]
) -> None:
    """Render houses in ``workers`` subprocesses of :mod:`build_worker`, handing out one house at a time.

    The workers start from this package's module, not from the caller's ``__main__`` (see
    :mod:`sb3_infonav.scenes.synthhouse.build_worker`), so this works from any caller: an unguarded
    script, ``python -c``, a notebook, a daemonic SubprocVecEnv worker.
    """
    jobs: queue.Queue[HouseSpec] = queue.Queue()
    for s in specs:
        jobs.put(s)
    results: queue.Queue[tuple[str, int] | BaseException] = queue.Queue()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([_package_parent()] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env.setdefault("OMP_NUM_THREADS", "1")
    procs: list[subprocess.Popen[str]] = []
    config_json = asdict(config)

    def feed(proc: subprocess.Popen[str], log: Any) -> None:
        try:
            assert proc.stdin is not None and proc.stdout is not None
            while True:
                try:
                    spec = jobs.get_nowait()
                except queue.Empty:
                    break
                proc.stdin.write(json.dumps({"spec": asdict(spec), "config": config_json}) + "\n")
                proc.stdin.flush()
                line = proc.stdout.readline()
                if not line:
                    proc.wait()
                    log.seek(0)
                    tail = log.read()[-3000:]
                    raise RuntimeError(
                        f"SynthHouse worker (pid {proc.pid}) exited with {proc.returncode} rendering {spec.name}:\n{tail}"
                    )
                r = json.loads(line)
                results.put((r["name"], int(r["num_states"])))
            proc.stdin.close()
            proc.wait()
        except BaseException as e:  # handed to the main thread, which raises it
            results.put(e)

    threads = []
    try:
        for _ in range(min(workers, len(specs))):
            log = tempfile.TemporaryFile("w+")
            proc = subprocess.Popen(
                [sys.executable, "-m", "sb3_infonav.scenes.synthhouse.build_worker", str(out)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=log,
                text=True,
                env=env,
            )
            procs.append(proc)
            t = threading.Thread(target=feed, args=(proc, log), daemon=True)
            t.start()
            threads.append(t)
        for _ in range(len(specs)):
            r = results.get()
            if isinstance(r, BaseException):
                raise r
            done(*r)
        for t in threads:
            t.join()
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def directory_size(path: str | os.PathLike[str]) -> int:
    """Bytes of all files under ``path``."""
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())


def generate_dataset(
    out: str | os.PathLike[str] | None = None,
    specs: Sequence[HouseSpec] | None = None,
    config: SynthHouseConfig | None = None,
    workers: int | None = None,
    progress: bool = True,
    force: bool = False,
) -> Path:
    """Generate the dataset (or reuse a complete one) and return its directory.

    :param out: the dataset directory; :func:`default_dataset_dir` when None
    :param specs: the houses; those of ``envs/synthhouse.json`` when None
    :param config: generator and renderer constants
    :param workers: processes rendering houses in parallel; ``min(4, cpu count)`` when None
    :param progress: show a progress bar
    :param force: regenerate even if a complete dataset is there
    """
    from tqdm.auto import tqdm

    config = config or SynthHouseConfig()
    specs = list(specs) if specs is not None else house_specs()
    out = Path(out) if out is not None else default_dataset_dir(config)
    if read_manifest(out) is not None and not force:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    with build_lock(out.parent / f".{out.name}.lock", f"the SynthHouse dataset in {out}"):
        if read_manifest(out) is not None and not force:
            return out  # another process built it while this one waited
        for stale in out.parent.glob(f".{out.name}.tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)  # left by a builder that was killed
        tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
        tmp.mkdir()
        try:
            start = time.perf_counter()
            workers = min(4, os.cpu_count() or 1) if workers is None else max(1, int(workers))
            states: dict[str, int] = {}
            bar = tqdm(total=len(specs), desc="SynthHouse", unit="house", disable=not progress)

            def done(name: str, n: int) -> None:
                states[name] = n
                bar.update(1)

            try:
                if workers == 1 or len(specs) == 1:
                    for spec in specs:
                        done(*build_house(spec, config, tmp))
                else:
                    _render_in_subprocesses(specs, config, tmp, workers, done)
            finally:
                bar.close()
            manifest = {
                "dataset": DATASET,
                "generator_version": GENERATOR_VERSION,
                "dataset_version": dataset_version(config=config) if specs == house_specs() else "custom",
                "config": asdict(config),
                "houses": [dict(asdict(s), num_states=states[s.name]) for s in specs],
                "generation_seconds": round(time.perf_counter() - start, 2),
                "bytes": directory_size(tmp),
            }
            (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1))
            replace_directory(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return out


def load_dataset(
    data_dir: str | os.PathLike[str] | None = None,
    split: str | None = None,
    modality: str = "rgb",
    generate: bool = True,
    progress: bool = True,
) -> list[SceneGraph]:
    """Open the houses of a generated dataset, generating the default one first if needed.

    :param data_dir: a dataset directory (with ``manifest.json``); the default cache when None
    :param split: open only the houses of this split
    :param modality: the modality needed: with ``depth`` or ``semantic`` the default cache is the dataset of all three
    :param generate: generate a missing dataset (into ``data_dir`` or the default cache)
    """
    config = config_for(modality)
    root = Path(data_dir) if data_dir is not None else default_dataset_dir(config)
    manifest = read_manifest(root)
    if manifest is None:
        if not generate:
            raise FileNotFoundError(f"{root} holds no SynthHouse dataset (no {MANIFEST}); run `sb3-infonav synth generate`")
        generate_dataset(root, config=config, progress=progress)
        manifest = read_manifest(root)
        assert manifest is not None
    if modality not in manifest["config"]["modalities"]:
        raise ValueError(
            f"{root} has modalities {manifest['config']['modalities']}, not {modality!r}; "
            f"generate one with it (`sb3-infonav synth generate --modalities rgb depth semantic --out DIR`)"
        )
    houses = [h for h in manifest["houses"] if split is None or h["split"] == split]
    if not houses:
        raise ValueError(
            f"{root}: no house of split {split!r}; splits there: {sorted({h['split'] for h in manifest['houses']})}"
        )
    return [SceneGraph.load(root / h["name"]) for h in houses]


# ---------------------------------------------------------------------- evaluation tasks
def task_list_path(split: str, targets: str) -> Path:
    """``envs/synthhouse_tasks_<split>_<targets>.json``."""
    if split not in EVAL_SPLITS or targets not in TARGETS:
        raise ValueError(
            f"default task lists exist for split in {EVAL_SPLITS} and targets in {TARGETS}, got {split!r}, {targets!r}"
        )
    return PACKAGE_DATA / "envs" / f"{DATASET}_tasks_{split}_{targets}.json"


def sample_eval_tasks(
    scenes: Sequence[SceneGraph],
    goal_classes: dict[str, dict[str, list[str]]],
    targets: str,
    n: int,
    seed: int,
    min_geodesic: float = 0.0,
    max_geodesic: float = 5.0,
    short_share: float = 0.15,
) -> list[NavTask]:
    """Evaluation tasks, balanced over scenes, with starts in a band of geodesic distance to the goal.

    Starts are uniform over the states in the band (0-5 m by default: within reach of 100 steps),
    and a fixed share of the tasks is short (a shortest path of fewer than 5 actions, stop
    included): the authors' AI2-THOR lists have 15-19% such tasks, so 15% makes lists at least as
    hard as theirs, with a uniformly random policy at the paper's level (see ``benchmarks/synthhouse_report.py``).

    :param goal_classes: ``{category: {"known": [...], "novel": [...]}}``
    :param targets: ``"known"`` or ``"novel"``
    :param n: number of tasks
    :param seed: sampling seed
    :param min_geodesic: metres from the start to the nearest goal location, at least
    :param max_geodesic: and at most
    :param short_share: share of the tasks with a shortest path of fewer than 5 actions
    """
    if not 0.0 <= short_share <= 1.0:
        raise ValueError(f"short_share must be in [0, 1], got {short_share}")
    rng = np.random.default_rng(seed)
    short = np.zeros(n, bool)
    short[: round(n * short_share)] = True
    rng.shuffle(short)
    pools = []
    for scene in scenes:
        allowed = set(goal_classes.get(scene.category, {}).get(targets, []))
        by_class: dict[str, list[tuple[int, int]]] = {}
        for obj in scene.objects:
            if obj.name in allowed:
                by_class.setdefault(obj.name, []).extend((obj.id, int(tv)) for tv in scene.target_views(obj.id))
        if by_class:
            pools.append((scene, SceneOracle(scene), by_class))
    if not pools:
        raise ValueError(f"no scene among {[s.name for s in scenes]} has a target view of a {targets} goal class")
    tasks: list[NavTask] = []
    tries = 0
    while len(tasks) < n:
        tries += 1
        if tries > 50 * n:
            raise RuntimeError(f"could not sample {n} tasks with starts {min_geodesic}-{max_geodesic} m from the goal")
        scene, oracle, by_class = pools[len(tasks) % len(pools)]
        classes = sorted(by_class)
        cls = classes[rng.integers(len(classes))]
        obj, tv = by_class[cls][rng.integers(len(by_class[cls]))]
        field = oracle.field(obj, tv, scene.success_distance)
        geo = field.geodesic[np.asarray(scene.location)[field.starts]]
        length = field.action_distance[field.starts] + 1  # in actions, stop included (PROTOCOL.md)
        wanted = length < 5 if short[len(tasks)] else length >= 5
        starts = field.starts[(geo >= min_geodesic) & (geo <= max_geodesic) & wanted]
        if not len(starts):
            continue
        tasks.append(NavTask(scene.name, int(starts[rng.integers(len(starts))]), obj, cls, tv))
    return tasks


def task_recipe(defn: dict[str, Any]) -> dict[str, Any]:
    """The definition's ``tasks`` entry as :func:`sample_eval_tasks` keywords: list length, distance band, short share."""
    params = defn.get("tasks", {})
    return {
        "n": int(params.get("per_list", 250)),
        "min_geodesic": float(params.get("min_geodesic", 0.0)),
        "max_geodesic": float(params.get("max_geodesic", 5.0)),
        "short_share": float(params.get("short_share", 0.15)),
    }


def make_default_task_lists(
    scenes: Sequence[SceneGraph], defn: dict[str, Any] | None = None
) -> dict[tuple[str, str], list[NavTask]]:
    """The default evaluation task lists of the val and test houses, from the dataset definition."""
    defn = defn or definition()
    lists = {}
    for k, split in enumerate(EVAL_SPLITS):
        chosen = [s for s in scenes if s.split == split]
        for j, targets in enumerate(TARGETS):
            lists[(split, targets)] = sample_eval_tasks(
                chosen, defn["goal_classes"], targets, seed=int(defn["seed"]) + 10 * k + j, **task_recipe(defn)
            )
    return lists


def write_default_task_lists(scenes: Sequence[SceneGraph], directory: str | os.PathLike[str] | None = None) -> list[Path]:
    """Write the default task lists (into ``envs/`` unless ``directory`` is given)."""
    paths = []
    for (split, targets), tasks in make_default_task_lists(scenes).items():
        path = task_list_path(split, targets)
        if directory is not None:
            path = Path(directory) / path.name
        paths.append(
            save_tasks(
                tasks,
                path,
                dataset=DATASET,
                split=split,
                targets=targets,
                generator_version=GENERATOR_VERSION,
                dataset_version=dataset_version(),
            )
        )
    return paths


def load_default_tasks(split: str, targets: str, dataset_dir: str | os.PathLike[str] | None = None) -> list[NavTask]:
    """A committed default task list, after checking that it was made for this generator and dataset.

    :param dataset_dir: the dataset the tasks will run on; its manifest's version must match the list's
    :raises ValueError: when the list was made by another generator version or for another dataset
    """
    path = task_list_path(split, targets)
    if not path.is_file():
        raise FileNotFoundError(f"default task list {path} is missing; create it with `sb3-infonav synth tasks`")
    data = json.loads(path.read_text())
    hint = "regenerate the lists with `sb3-infonav synth tasks`, or pass tasks=None to sample tasks"
    if data.get("generator_version") != GENERATOR_VERSION:
        raise ValueError(
            f"{path} was made by SynthHouse generator version {data.get('generator_version')!r}, "
            f"this is version {GENERATOR_VERSION!r}; {hint}"
        )
    manifest = read_manifest(dataset_dir) if dataset_dir is not None else None
    expected = manifest["dataset_version"] if manifest is not None else dataset_version()
    if data.get("dataset_version") != expected:
        raise ValueError(f"{path} was made for dataset {data.get('dataset_version')!r}, the dataset is {expected!r}; {hint}")
    return load_tasks(data["tasks"])
