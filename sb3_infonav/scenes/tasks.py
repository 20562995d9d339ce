"""Navigation tasks and task lists: what an episode is asked to do, independent of the env that runs it.

A task is a start state, a goal (an object, or with ``goal_object == IMAGE_GOAL`` the target view's
place) and the target view whose image is shown. Task lists are this project's JSON
(``NavTask.to_dict()``) or the authors' published formats, which only a scene can resolve
(:func:`task_from_entry`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sb3_infonav.scenes.scene_graph import SceneGraph


@dataclass(frozen=True)
class NavTask:
    """One navigation task: start state, goal object and the target view whose image is shown.

    :param scene: scene name
    :param start: start state id
    :param goal_object: goal object instance id; ``IMAGE_GOAL`` (0) for an image goal (the target view's place)
    :param goal_class: goal object class ("" for an image goal)
    :param target_view: state id of the target image
    """

    scene: str
    start: int
    goal_object: int
    goal_class: str
    target_view: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NavTask:
        missing = [k for k in ("scene", "start", "goal_object", "target_view") if k not in d]
        if missing:
            raise ValueError(f"a task needs keys scene, start, goal_object, target_view; missing {missing} in {dict(d)}")
        return cls(
            str(d["scene"]), int(d["start"]), int(d["goal_object"]), str(d.get("goal_class", "")), int(d["target_view"])
        )


def task_from_entry(entry: Mapping[str, Any] | NavTask, scenes: Mapping[str, SceneGraph] | None = None) -> NavTask:
    """One task-list entry as a NavTask: this project's dict, or one of the authors' published formats.

    - ``{"scene", "start", "goal_object", "target_view"}``: this project's (``NavTask.to_dict()``).
    - ``{"scene", "start_image", "goal_image"}``: the authors' AVD lists, an image goal
      (:func:`~sb3_infonav.scenes.avd.avd_task`).
    - ``{"world", "st_position", "st_rotation", "ed_position", "ed_rotation", "goalname"}``: the authors'
      AI2-THOR lists (:func:`~sb3_infonav.scenes.thor.thor_task`).

    :param scenes: scene name -> scene graph; the authors' formats name images and poses, which only a scene resolves
    """
    if isinstance(entry, NavTask):
        return entry
    if not isinstance(entry, Mapping):
        raise ValueError(f"expected a dict with scene, start, goal_object, target_view, got {entry!r}")
    if "start_image" in entry or "goal_image" in entry:
        from sb3_infonav.scenes.avd import avd_task as resolve

        name = entry.get("scene")
    elif "st_position" in entry or "ed_position" in entry:
        from sb3_infonav.scenes.thor import thor_task as resolve

        name = entry.get("world")
    else:
        return NavTask.from_dict(entry)
    scene = (scenes or {}).get(str(name))
    if scene is None:
        raise ValueError(f"task {dict(entry)} names scene {name!r}, which is not loaded ({sorted(scenes or {})})")
    return NavTask.from_dict(resolve(entry, scene))


def load_tasks(
    tasks: str | os.PathLike[str] | Sequence[Mapping[str, Any] | NavTask], scenes: Mapping[str, SceneGraph] | None = None
) -> list[NavTask]:
    """A task list from a JSON file (a list of task dicts, or ``{"tasks": [...]}``) or from a sequence.

    :param scenes: scene name -> scene graph, to resolve the authors' lists (:func:`task_from_entry`)
    :raises ValueError: naming the file and the entry at fault
    """
    where = ""
    if isinstance(tasks, (str, os.PathLike)):
        path = Path(tasks)
        if not path.is_file():
            raise FileNotFoundError(f"task list {path} does not exist")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ValueError(
                f'task list {path} is not valid JSON ({e}); expected a list of tasks or {{"tasks": [...]}}'
            ) from None
        tasks = data["tasks"] if isinstance(data, dict) and "tasks" in data else data
        if not isinstance(tasks, list):
            raise ValueError(f'task list {path} must hold a list of tasks or {{"tasks": [...]}}')
        where = f"task list {path}: "
    out = []
    for i, t in enumerate(tasks):
        try:
            out.append(task_from_entry(t, scenes))
        except (ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{where}entry {i}: {e}") from None
    return out


def save_tasks(tasks: Sequence[NavTask], path: str | os.PathLike[str], **meta: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**meta, "tasks": [t.to_dict() for t in tasks]}, indent=1))
    return path
