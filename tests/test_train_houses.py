"""``train_houses``: more (or fewer) SynthHouse training houses, with the val and test houses unchanged."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import sb3_infonav  # noqa: F401  (env ids)
from sb3_infonav._data import env_definition
from sb3_infonav.scenes.synthhouse import dataset
from sb3_infonav.scenes.synthhouse.dataset import (
    DEFINITION_ENV,
    check_train_houses,
    extra_test_specs,
    extra_train_specs,
    house_specs,
    read_manifest,
    sample_eval_tasks,
)

# four houses of one category: two train, one val, one test
TINY = {
    "seed": 11,
    "categories": {"kitchen": 0},
    "houses_per_category": 4,
    "splits": {"train": [1, 2], "val": [3, 3], "test": [4, 4]},
    "goal_classes": {"kitchen": {"known": ["Fridge", "Microwave", "Toaster", "Sink"], "novel": ["Cabinet"]}},
}


def test_extra_houses_of_the_default_definition_leave_val_and_test_alone():
    defn = env_definition("synthhouse")
    specs = extra_train_specs(20, defn)
    assert len(specs) == 4 * 12 and {s.split for s in specs} == {"train"}
    names = {s.name for s in specs}
    assert not names & {s.name for s in house_specs(defn)}
    assert {"SynthHouse13", "SynthHouse24", "SynthHouse213", "SynthHouse424"} <= names
    assert all(s.seed == defn["seed"] * 10000 + int(s.name.removeprefix("SynthHouse")) for s in specs)
    assert extra_train_specs(8, defn) == [] and extra_train_specs(3, defn) == []
    # living rooms are numbered 201-299: 12 in the definition, so 87 more at most, 95 training houses
    assert len(extra_train_specs(95, defn)) == 4 * 87
    with pytest.raises(ValueError, match="train_houses=96: living_room.*at most 95"):
        extra_train_specs(96, defn)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "20", None])
def test_bad_train_houses_are_refused(bad):
    with pytest.raises(ValueError, match="train_houses must be a positive int"):
        check_train_houses(bad)


def test_env_with_more_and_fewer_training_houses(tmp_path, monkeypatch):
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    monkeypatch.setenv(DEFINITION_ENV, str(tmp_path / "tiny.json"))
    monkeypatch.setenv("SB3_INFONAV_DATA", str(tmp_path / "data"))

    def scenes(**kwargs):
        return gym.make("InfoNav/SynthHouse-v0", tasks=None, **kwargs).unwrapped._runtimes

    assert sorted(scenes()) == ["SynthHouse1", "SynthHouse2"]
    assert sorted(scenes(train_houses=1)) == ["SynthHouse1"]
    more = scenes(train_houses=3)
    assert sorted(more) == ["SynthHouse1", "SynthHouse2", "SynthHouse5"]
    added = more["SynthHouse5"].scene
    assert added.split == "train" and added.category == "kitchen"
    assert not np.array_equal(more["SynthHouse5"].images[:1], more["SynthHouse1"].images[:1])
    # val and test keep their houses; the option is only checked there
    assert sorted(scenes(split="val", train_houses=3)) == ["SynthHouse3"]
    with pytest.raises(ValueError, match="train_houses"):
        scenes(split="val", train_houses=0)
    # the added house is generated once, into its own directory, and reused
    extra = [p for p in (tmp_path / "data" / "synthhouse").iterdir() if p.name.startswith("extra-")]
    assert len(extra) == 1
    manifest = read_manifest(extra[0])
    assert [h["name"] for h in manifest["houses"]] == ["SynthHouse5"]
    stamp = (extra[0] / "manifest.json").stat().st_mtime_ns
    env = gym.make("InfoNav/SynthHouse-v0", tasks=None, train_houses=3)
    obs, info = env.reset(seed=0)
    assert (extra[0] / "manifest.json").stat().st_mtime_ns == stamp
    assert info["task"]["scene"] in {"SynthHouse1", "SynthHouse2", "SynthHouse5"}


def test_added_test_houses_of_the_default_definition_are_apart_from_every_other_house():
    defn = env_definition("synthhouse")
    specs = extra_test_specs(6, defn)
    assert len(specs) == 4 * 4 and {s.split for s in specs} == {"test"}
    assert {"SynthHouseT1", "SynthHouseT4", "SynthHouseT201", "SynthHouseT404"} <= {s.name for s in specs}
    # no training house, whatever train_houses, shares a seed (and so a layout) with an added test house
    others = {s.seed for s in house_specs(defn) + extra_train_specs(95, defn)}
    assert not others & {s.seed for s in specs}
    assert extra_test_specs(2, defn) == [] and extra_test_specs(1, defn) == []
    with pytest.raises(ValueError, match="test_houses=102: at most 101 test houses a category"):
        extra_test_specs(102, defn)


@pytest.mark.parametrize("bad", [0, 2.5, "6"])
def test_bad_test_houses_are_refused(bad):
    with pytest.raises(ValueError, match=r"test_houses must be a positive int \(test houses a category\)"):
        gym.make("InfoNav/SynthHouse-v0", split="test", tasks=None, test_houses=bad)


def test_env_with_added_test_houses_and_their_task_list(tmp_path, monkeypatch):
    tiny = dict(TINY, tasks={"per_list": 20})
    (tmp_path / "tiny.json").write_text(json.dumps(tiny))
    monkeypatch.setenv(DEFINITION_ENV, str(tmp_path / "tiny.json"))
    monkeypatch.setenv("SB3_INFONAV_DATA", str(tmp_path / "data"))

    def env(**kwargs):
        return gym.make("InfoNav/SynthHouse-v0", **kwargs).unwrapped

    assert sorted(env(split="test", tasks=None)._runtimes) == ["SynthHouse4"]
    assert sorted(env(split="test", tasks=None, test_houses=3)._runtimes) == ["SynthHouse4", "SynthHouseT1", "SynthHouseT2"]
    assert sorted(env(split="train", tasks=None, test_houses=3)._runtimes) == ["SynthHouse1", "SynthHouse2"]
    # a tiny definition has no committed list: stand one in, as the default dataset's committed list would be
    house4 = env(split="test", tasks=None)._runtimes["SynthHouse4"].scene
    committed = sample_eval_tasks([house4], tiny["goal_classes"], "known", 10, seed=1)
    monkeypatch.setattr(dataset, "load_default_tasks", lambda split, targets, data_dir=None: committed)
    tasks = env(split="test", test_houses=3).task_list
    # the committed tasks first, then 20 a house for the added ones (as the list's 20 for the one house)
    assert tasks[:10] == committed and len(tasks) == 10 + 40
    assert {t.scene for t in tasks[10:]} == {"SynthHouseT1", "SynthHouseT2"}
    assert [t.scene for t in tasks[10:14]] == ["SynthHouseT1", "SynthHouseT2"] * 2
    # sampled once, cached, and the same list for every process that makes the env
    cached = list((tmp_path / "data" / "synthhouse").glob("added-test-tasks-*-known.json"))
    assert len(cached) == 1
    stamp = cached[0].stat().st_mtime_ns
    assert env(split="test", test_houses=3).task_list == tasks and cached[0].stat().st_mtime_ns == stamp
    # as many houses as the dataset has: its committed list alone
    assert env(split="test", test_houses=1).task_list == committed
