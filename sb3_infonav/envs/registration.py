"""Environment ids and their factories, registered with Gymnasium on ``import sb3_infonav``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym

from sb3_infonav._data import data_root, env_definition, split_of
from sb3_infonav.envs.graph_nav_env import GraphNavEnv, check_resolution
from sb3_infonav.scenes.scene_graph import SceneGraph
from sb3_infonav.scenes.testing import make_test_scene

TEST_GOAL_CLASSES = {"kitchen": {"known": ["Fridge"], "novel": ["Television"]}}


def make_test_env(resolution: int = 64, targets: str = "all", **kwargs: Any) -> GraphNavEnv:
    """The hand-made test scene (three rooms, two goal objects); for tests and smoke runs."""
    check_resolution(resolution)
    kwargs.setdefault("goal_classes", TEST_GOAL_CLASSES)
    kwargs.pop("split", None)  # one scene serves every split
    return GraphNavEnv([make_test_scene(resolution)], targets=targets, **kwargs)


def load_scenes(dataset: str, data_dir: str | os.PathLike[str] | None = None) -> list[SceneGraph]:
    """Open every scene cache of a converted dataset directory (``data_dir`` or ``$SB3_INFONAV_DATA/<dataset>``)."""
    root = Path(data_dir) if data_dir is not None else data_root() / dataset
    if not root.is_dir():
        raise FileNotFoundError(
            f"dataset directory {root} does not exist: convert the {dataset} dataset there "
            f"(`sb3-infonav convert {dataset} ...`) or pass data_dir= / set SB3_INFONAV_DATA"
        )
    dirs = sorted(p for p in root.iterdir() if (p / "meta.json").is_file())
    if not dirs:
        raise FileNotFoundError(f"{root} holds no scene cache (no */meta.json)")
    definition = env_definition(dataset)
    scenes = []
    for d in dirs:
        scene = SceneGraph.load(d)
        if scene.meta.get("split") is None:
            scene.meta["split"] = split_of(definition, scene.name)
        if "goal_heading_tolerance" in definition:
            # caches converted before image goals existed lack it; the dataset definition states it
            scene.meta.setdefault("goal_heading_tolerance", definition["goal_heading_tolerance"])
        scenes.append(scene)
    return scenes


def make_dataset_env(
    dataset: str, data_dir: str | os.PathLike[str] | None = None, split: str = "train", **kwargs: Any
) -> GraphNavEnv:
    """A GraphNavEnv over a converted dataset, with its splits and goal classes from ``envs/<dataset>.json``."""
    definition = env_definition(dataset)
    kwargs.setdefault("goal_classes", definition["goal_classes"])
    return GraphNavEnv(load_scenes(dataset, data_dir), split=split, **kwargs)


def make_synthhouse_env(
    split: str = "train",
    targets: str = "known",
    tasks: Any = "default",
    data_dir: str | os.PathLike[str] | None = None,
    train_houses: int | None = None,
    test_houses: int | None = None,
    **kwargs: Any,
) -> GraphNavEnv:
    """The embedded default dataset, SynthHouse, generated into the cache on first use.

    :param split: ``train``, ``val`` or ``test`` houses
    :param targets: ``known`` or ``novel`` goal classes (``envs/synthhouse.json``), or ``all``
    :param tasks: ``"default"`` replays the committed evaluation list of a val/test split and samples
        on train; None always samples; a path or a sequence replays that list
    :param data_dir: a generated SynthHouse directory (``sb3-infonav synth generate --out``); the cache when None
    :param train_houses: training houses a category: fewer than the dataset's 8 keeps the first ones, more adds
        houses generated past house 12 by the same seed rule (the paper's AI2-THOR split has 20). Only the
        train split changes: val and test keep their houses and task lists, so one ``env_kwargs`` serves all three
    :param test_houses: test houses a category: fewer than the dataset's 2 keeps the first ones, more adds unseen
        houses (``SynthHouseT<n>``, seeded apart from every training house) and, with ``tasks="default"``, tasks
        sampled for them by the committed lists' recipe after the committed tasks. Only the test split changes:
        a tighter comparison of trained models, since the dataset's 8 test houses are few
    """
    # imported here: the generator is not needed to import the package
    from sb3_infonav.scenes.synthhouse.dataset import (
        EVAL_SPLITS,
        TARGETS,
        check_train_houses,
        definition,
        load_dataset,
        load_default_tasks,
        select_test_houses,
        select_train_houses,
        tasks_of_test_houses,
    )

    default_tasks = isinstance(tasks, str) and tasks == "default"
    if default_tasks:
        tasks = load_default_tasks(split, targets, data_dir) if split in EVAL_SPLITS and targets in TARGETS else None
    kwargs.setdefault("goal_classes", definition()["goal_classes"])
    modality = kwargs.get("modality", "rgb")
    scenes = load_dataset(data_dir, split=split, modality=modality)
    if train_houses is not None:
        check_train_houses(train_houses)
        if split == "train":
            scenes = select_train_houses(scenes, train_houses, modality=modality)
    if test_houses is not None:
        check_train_houses(test_houses, "test_houses")
        if split == "test":
            scenes = select_test_houses(scenes, test_houses, modality=modality)
            if default_tasks and targets in TARGETS:
                tasks = tasks_of_test_houses(scenes, targets, data_dir)
    return GraphNavEnv(scenes, split=split, targets=targets, tasks=tasks, **kwargs)


ENV_IDS = {
    "InfoNav/SynthHouse-v0": ("sb3_infonav.envs.registration:make_synthhouse_env", {}),
    "InfoNav/AVD-v0": ("sb3_infonav.envs.registration:make_dataset_env", {"dataset": "avd"}),
    "InfoNav/THOR-v0": ("sb3_infonav.envs.registration:make_dataset_env", {"dataset": "thor"}),
    "InfoNav/TestHouse-v0": ("sb3_infonav.envs.registration:make_test_env", {}),
}


def register_envs() -> None:
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            # no TimeLimit wrapper: the env truncates at max_steps itself (paper: 100)
            gym.register(env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=True)


def preload_in_forkserver_workers() -> None:
    """Have forkserver workers (SB3's SubprocVecEnv default) import sb3_infonav, so that ``gym.make("InfoNav/...")``
    finds its ids there even when the process's main module never imports it (pytest, a Jupyter kernel).

    Adds the package to the modules the forkserver preloads, keeping the others (Python's own default,
    ``__main__``, included); no effect once the forkserver runs. Spawned workers import nothing: there,
    ``"sb3_infonav:InfoNav/SynthHouse-v0"`` makes gymnasium import the package first.
    """
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    modules = getattr(server, "_preload_modules", None)
    if isinstance(modules, list) and "sb3_infonav" not in modules:
        forkserver.set_forkserver_preload([*modules, "sb3_infonav"])
