"""GraphNavEnv: target-driven visual navigation on pre-rendered scene graphs (paper Sec. III-A).

The agent sees four views around it and an image of the target, acts in the paper's seven
actions, and is rewarded by Eq. 1. Every step also returns the oracle labels of the state it
acted in (``oracle_action``, ``oracle_next_view``, ``oracle_shortest_actions``, the bitmask of
every action that starts a shortest path, ``goal_in_views``, the bitmask of the views in which
the goal object is visible, and ``goal_set_in_views``, the bitmask of the views facing which a stop would
succeed) so that the regularized objective can be trained from the
``info`` dicts. A step is index arithmetic on memory-mapped arrays.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_infonav.scenes.oracle import GoalField, SceneOracle
from sb3_infonav.scenes.scene_graph import ACTIONS, IMAGE_GOAL, STOP, SceneGraph
from sb3_infonav.scenes.tasks import NavTask, load_tasks

NO_ACTION = len(ACTIONS)  # prev_action at the first step of an episode
#: with ``prev_collision=True``, prev_action is ``COLLIDED + a`` after a move ``a`` that hit an obstacle
COLLIDED = NO_ACTION + 1
#: the number of prev_action values with ``prev_collision=True`` (any action, none, any action that collided)
N_PREV_WITH_COLLISION = COLLIDED + NO_ACTION
# the actions whose bits are set in a shortest-actions mask, per mask value
_ACTIONS_OF_MASK = [[a for a in range(len(ACTIONS)) if m >> a & 1] for m in range(1 << len(ACTIONS))]
MAX_STEPS = 100


def check_resolution(resolution: Any) -> None:
    """Raise ValueError unless ``resolution`` is None or a positive integer (an image side in pixels)."""
    if resolution is not None and (
        isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 1
    ):
        raise ValueError(f"resolution must be a positive integer (the image side in pixels), got {resolution!r}")


class _SceneRuntime:
    """What a step needs from one scene, as Python lists (indexing a list by int beats a numpy scalar lookup)."""

    def __init__(self, scene: SceneGraph, modality: str, resolution: int | None) -> None:
        self.scene = scene
        self.oracle = SceneOracle(scene)
        self.transitions = np.asarray(scene.transitions).tolist()
        self.views = np.asarray(scene.views).tolist()
        self.location = np.asarray(scene.location).tolist()
        if modality not in scene.images:
            raise ValueError(f"scene {scene.name!r} has no {modality!r} images; it has {sorted(scene.images)}")
        images = scene.images[modality]
        if resolution is not None and images.shape[1:3] != (resolution, resolution):
            import cv2

            # one resize at load time, never per step
            resized = np.stack([cv2.resize(im, (resolution, resolution), interpolation=cv2.INTER_AREA) for im in images])
            images = resized.reshape(len(images), resolution, resolution, -1)
        self.images = images
        self.positions = np.asarray(scene.positions, dtype=np.float64)
        self._goal_in_views: dict[int, list[int]] = {}
        # goal class -> (object id, target view) pairs; the candidate targets of a task
        self.targets: dict[str, list[tuple[int, int]]] = {}
        for obj in scene.objects:
            for tv in scene.target_views(obj.id).tolist():
                self.targets.setdefault(obj.name, []).append((obj.id, tv))

    def goal_in_views(self, object_id: int) -> list[int]:
        """Per state, a bitmask of the four views (bit k for view_k) in which ``object_id`` is visible."""
        bits = self._goal_in_views.get(object_id)
        if bits is None:
            scene = self.scene
            ptr, ids = np.asarray(scene.visible_ptr), np.asarray(scene.visible_ids)
            seen = np.zeros(scene.num_states, dtype=np.int64)
            seen[np.searchsorted(ptr, np.flatnonzero(ids == object_id), side="right") - 1] = 1
            views = np.asarray(scene.views)
            bits = (seen[views] << np.arange(4)).sum(axis=1).tolist()
            self._goal_in_views[object_id] = bits
        return bits


class GraphNavEnv(gym.Env):
    """Target-driven navigation on scene graphs (the task of Wu et al. 2021, Sec. III-A).

    :param scenes: the scene graphs (or cache directories) to navigate; filtered by ``split`` when their meta has one
    :param split: keep only scenes whose ``meta["split"]`` equals it (``None`` keeps all)
    :param goal_classes: allowed goal classes: a list, or ``{category: {"known": [...], "novel": [...]}}``
        read with ``targets``; ``None`` allows every object class
    :param targets: ``"known"``, ``"novel"`` or ``"all"``: which classes of ``goal_classes`` are goals
    :param tasks: a task list (file or sequence) to replay in order instead of sampling (evaluation mode)
    :param resolution: image side; images of another size are resized once at construction
    :param modality: ``"rgb"``, ``"depth"`` or ``"semantic"``
    :param target_mode: ``"image"`` (the paper) or ``"label"`` (a one-hot goal class, as TD-Semantic)
    :param max_steps: the episode is truncated after this many actions (100 in the paper)
    :param success_distance: metres from the target view; the scene's own threshold when None
    :param label_distance: metres from the target view of the set the oracle labels lead to (``oracle_action``,
        ``oracle_shortest_actions``, ``oracle_next_view``); at most the success distance, the goal set itself when
        None. Success, reward and ``goal_set_in_views`` keep the goal set. With 0 the labels stop only where the
        target image was taken, so the agent learns to stop where its view matches the target image rather than at
        the edge of the success radius, where a stop one move short fails; where the smaller set cannot be reached
        the goal set's labels stand
    :param reward_first_step: reward of the first action (Eq. 1, t = 0)
    :param reward_success: reward of a successful stop
    :param reward_collision: reward of a move into an obstacle (the agent stays)
    :param reward_step: constant added to the geodesic progress in the remaining case
    :param reward_wrong_stop: reward of a stop outside the goal set, the first action's too (-5 in the authors' code);
        None follows Eq. 1 (the first case for the first action, the last case after it)
    :param prev_collision: prev_action also tells whether the previous move hit an obstacle (``COLLIDED + a``, so
        ``Discrete(15)`` instead of ``Discrete(8)``), as a bump sensor or AI2-THOR's ``lastActionSuccess`` would:
        a reactive agent cannot otherwise tell a blocked move from a free one whose view looks alike
    :param forecast_labels: every step info also holds ``forecast_action``, a movement drawn uniformly among those
        not blocked in the state the action was taken in (-1 where all are), and ``forecast_next_view``, the front
        view of the state it leads to: a label of the dynamics for every action, where ``oracle_next_view`` shows only
        the oracle's (the lowest id among the shortest actions, which is hardly ever a turn). Drawn from a generator
        of its own, so that the tasks and everything else stay those of the same seed without it
    :param oracle_tie_break: which of several equally short actions is ``oracle_action`` (a^gt_t, with
        ``oracle_next_view`` the view it leads to): ``"lowest"``, the lowest id (the authors' oracle; on SynthHouse a
        turn in 0.8% of the states an agent visits and 4.2% of a random walk's, so the prior hardly sees what a turn
        shows), or ``"random"``, drawn uniformly among them at each step from a generator of its own (the tasks stay
        those of the same seed), or ``"agent"``, the action the agent took when it is one of them and the lowest id
        otherwise: the authors' relabelling (a move that shortens the path becomes a^gt_t and its real next view
        x^gt_{t+1}), so that the imagination learns the view the agent's own choice among the ties leads to.
        ``oracle_shortest_actions`` and ``oracle_action()`` are unchanged
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scenes: Sequence[SceneGraph | str | os.PathLike[str]],
        split: str | None = None,
        goal_classes: Sequence[str] | Mapping[str, Mapping[str, Sequence[str]]] | None = None,
        targets: str = "known",
        tasks: str | os.PathLike[str] | Sequence[Mapping[str, Any] | NavTask] | None = None,
        resolution: int | None = None,
        modality: str = "rgb",
        target_mode: str = "image",
        max_steps: int = MAX_STEPS,
        success_distance: float | None = None,
        reward_first_step: float = -0.01,
        reward_success: float = 10.0,
        reward_collision: float = -0.2,
        reward_step: float = -0.01,
        reward_wrong_stop: float | None = None,
        render_mode: str | None = None,
        prev_collision: bool = False,
        label_distance: float | None = None,
        forecast_labels: bool = False,
        oracle_tie_break: str = "lowest",
    ) -> None:
        super().__init__()
        if targets not in ("known", "novel", "all"):
            raise ValueError(f"targets must be 'known', 'novel' or 'all', got {targets!r}")
        if target_mode not in ("image", "label"):
            raise ValueError(f"target_mode must be 'image' or 'label', got {target_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        check_resolution(resolution)
        loaded = [s if isinstance(s, SceneGraph) else SceneGraph.load(s) for s in scenes]
        chosen = [s for s in loaded if split is None or s.split in (None, split)]
        if not chosen:
            raise ValueError(f"no scene of split {split!r} among {[s.name for s in loaded]}")
        self.split, self.targets, self.modality, self.target_mode = split, targets, modality, target_mode
        self.max_steps, self.success_distance = int(max_steps), success_distance
        self.reward_first_step, self.reward_success = float(reward_first_step), float(reward_success)
        self.reward_collision, self.reward_step = float(reward_collision), float(reward_step)
        self.reward_wrong_stop = reward_wrong_stop
        self.render_mode = render_mode
        if not isinstance(prev_collision, (bool, np.bool_)):
            raise ValueError(f"prev_collision must be True or False, got {prev_collision!r}")
        self.prev_collision = bool(prev_collision)
        if not isinstance(forecast_labels, (bool, np.bool_)):
            raise ValueError(f"forecast_labels must be True or False, got {forecast_labels!r}")
        self.forecast_labels = bool(forecast_labels)
        self._forecast_rng = np.random.default_rng()
        if oracle_tie_break not in ("lowest", "random", "agent"):
            raise ValueError(f"oracle_tie_break must be 'lowest', 'random' or 'agent', got {oracle_tie_break!r}")
        self.oracle_tie_break = oracle_tie_break
        self._tie_rng = np.random.default_rng()
        self._runtimes = {s.name: _SceneRuntime(s, modality, resolution) for s in chosen}
        self.label_distance = self._check_label_distance(label_distance, success_distance, chosen)
        self.scene_names = list(self._runtimes)

        # the goal classes of each scene, per split/targets, in a fixed order (the label vocabulary)
        self._scene_classes = {
            name: [c for c in self._allowed_classes(goal_classes, rt.scene.category) if c in rt.targets]
            for name, rt in self._runtimes.items()
        }
        self.goal_class_names = sorted({c for cs in self._scene_classes.values() for c in cs})
        self.task_list = load_tasks(tasks, {n: rt.scene for n, rt in self._runtimes.items()}) if tasks is not None else None
        if self.task_list is None:
            self._sampled_scenes = [n for n, cs in self._scene_classes.items() if cs]
            if not self._sampled_scenes:
                raise ValueError(
                    f"no scene of split {split!r} has a target view of an allowed goal class ({targets} targets); "
                    f"scenes: {self.scene_names}"
                )
        else:
            for i, t in enumerate(self.task_list):
                if t.scene not in self._runtimes:
                    raise ValueError(f"task {i} names scene {t.scene!r}, which this env does not have ({self.scene_names})")
                scene = self._runtimes[t.scene].scene
                for what, state in (("start", t.start), ("target_view", t.target_view)):
                    if not 0 <= state < scene.num_states:
                        raise ValueError(f"task {i}: {what} {state} is not a state of {t.scene!r} (0..{scene.num_states - 1})")
                if t.goal_object == IMAGE_GOAL:  # the target view's place is the goal, not an object
                    continue
                names = {o.id: o.name for o in scene.objects}
                if t.goal_object not in names:
                    raise ValueError(
                        f"task {i}: scene {t.scene!r} has no object with id {t.goal_object} "
                        f"(its objects: {sorted(names)[:20]})"
                    )
                if t.goal_class and t.goal_class != names[t.goal_object]:
                    raise ValueError(
                        f"task {i}: object {t.goal_object} of {t.scene!r} is a {names[t.goal_object]}, not a {t.goal_class}"
                    )
        self._task_index = 0

        img = next(iter(self._runtimes.values())).images
        shape = tuple(img.shape[1:])
        for rt in self._runtimes.values():
            if tuple(rt.images.shape[1:]) != shape:
                raise ValueError(
                    f"scene {rt.scene.name!r} has images of shape {rt.images.shape[1:]}, expected {shape}; pass resolution="
                )
        image_space = spaces.Box(0, 255, shape, np.uint8)
        target_space = (
            image_space if target_mode == "image" else spaces.Box(0.0, 1.0, (max(1, len(self.goal_class_names)),), np.float32)
        )
        self.observation_space = spaces.Dict(
            {
                "view_0": image_space,
                "view_1": image_space,
                "view_2": image_space,
                "view_3": image_space,
                "target": target_space,
                "prev_action": spaces.Discrete(N_PREV_WITH_COLLISION if self.prev_collision else NO_ACTION + 1),
            }
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._rt: _SceneRuntime | None = None
        self.task: NavTask | None = None

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _check_label_distance(
        label_distance: Any, success_distance: float | None, scenes: Sequence[SceneGraph]
    ) -> float | None:
        if label_distance is None:
            return None
        if isinstance(label_distance, bool) or not isinstance(label_distance, (int, float, np.integer, np.floating)):
            raise ValueError(f"label_distance must be None or a distance in metres, got {label_distance!r}")
        for scene in scenes:
            d = scene.success_distance if success_distance is None else success_distance
            if not 0 <= label_distance <= d:
                raise ValueError(
                    f"label_distance must be in [0, {d}] (the success distance of scene {scene.name!r}, metres), "
                    f"got {label_distance!r}: the labels must lead into the goal set"
                )
        return float(label_distance)

    def _labels(self, rt: _SceneRuntime, task: NavTask) -> tuple[list, list]:
        """oracle_action and oracle_shortest_actions of every state, toward the label set (see ``label_distance``)."""
        f = self._field
        inner = rt.oracle.field(task.goal_object, task.target_view, self.label_distance)
        reach = inner.action_distance >= 0
        oracle = np.where(reach, inner.oracle_action, f.oracle_action)
        shortest = np.where(reach, inner.shortest_actions, f.shortest_actions)
        return oracle.tolist(), shortest.tolist()

    def _allowed_classes(self, goal_classes: Any, category: str) -> list[str]:
        if goal_classes is None:
            return sorted({c for rt in self._runtimes.values() for c in rt.targets})
        if isinstance(goal_classes, Mapping):
            entry = goal_classes.get(category)
            if entry is None:
                return []
            keys = ("known", "novel") if self.targets == "all" else (self.targets,)
            return sorted({c for k in keys for c in entry.get(k, [])})
        return sorted(goal_classes)

    @property
    def scene(self) -> SceneGraph:
        if self._rt is None:
            raise RuntimeError("call reset() first")
        return self._rt.scene

    @property
    def field(self) -> GoalField:
        """The goal field of the current task."""
        return self._field

    def oracle_action(self) -> int:
        """The shortest-path action from the current state (the label the next ``step`` will report)."""
        return int(self._oracle[self._state])

    def set_scene_categories(self, categories: Sequence[str] | None) -> list[str]:
        """Sample training tasks only from scenes of these categories (the paper's curriculum); None restores all.

        :return: the names of the scenes now sampled
        """
        scenes = [n for n, cs in self._scene_classes.items() if cs]
        if categories is not None:
            wanted = set(categories)
            scenes = [n for n in scenes if self._runtimes[n].scene.category in wanted]
            if not scenes:
                have = sorted({rt.scene.category for rt in self._runtimes.values()})
                raise ValueError(f"no scene of categories {sorted(wanted)} to sample from; this env has categories {have}")
        self._sampled_scenes = scenes
        return list(scenes)

    def scene_graph(self, name: str) -> SceneGraph:
        return self._runtimes[name].scene

    def _obs(self, extra_views: Sequence[int] = ()) -> dict[str, Any]:
        """The observation of the current state; the images of the states ``extra_views`` are stored under
        ``"_extra"``.

        All images come from one gather, so the returned arrays are new on every call (Gymnasium
        requires it; a view into the shared read-only cache would alias across calls).
        """
        v = self._rt.views[self._state]  # type: ignore[union-attr]
        frames = self._images[[v[0], v[1], v[2], v[3], self._target_view, *extra_views]]
        obs = {
            "view_0": frames[0],
            "view_1": frames[1],
            "view_2": frames[2],
            "view_3": frames[3],
            "target": frames[4] if self._target is None else self._target.copy(),
            "prev_action": self._prev_action,
        }
        if extra_views:
            obs["_extra"] = frames[5:]
        return obs

    def _sample_task(self, scene: str | None = None, goal_class: str | None = None) -> NavTask:
        rng = self.np_random
        name = scene if scene is not None else self._sampled_scenes[rng.integers(len(self._sampled_scenes))]
        if name not in self._runtimes:
            raise ValueError(f"unknown scene {name!r}; this env has {self.scene_names}")
        rt = self._runtimes[name]
        classes = self._scene_classes[name]
        if goal_class is None:
            if not classes:
                raise ValueError(f"scene {name!r} has no target view of an allowed goal class")
            goal_class = classes[rng.integers(len(classes))]
        candidates = rt.targets.get(goal_class, [])
        if not candidates:
            raise ValueError(
                f"scene {name!r} has no target view of class {goal_class!r} (its goal classes: {sorted(rt.targets)})"
            )
        # a target view from which no start can reach the goal set is skipped; try the others in random order
        for i in rng.permutation(len(candidates)).tolist():
            obj, tv = candidates[i]
            f = rt.oracle.field(obj, tv, self.success_distance)
            if len(f.starts):
                start = int(f.starts[rng.integers(len(f.starts))])
                return NavTask(name, start, obj, goal_class, tv)
        raise ValueError(f"scene {name!r}: no target view of class {goal_class!r} is reachable from any start state")

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode.

        :param options: ``{"task": NavTask | dict}`` to run a given task; ``{"scene": name, "goal_class": cls}``
            to sample within a scene or class; ``{"task_index": i}`` to jump in the task list
        """
        super().reset(seed=seed)
        if seed is not None:
            self._forecast_rng = np.random.default_rng([int(seed), 1])
            self._tie_rng = np.random.default_rng([int(seed), 2])
        options = options or {}
        if "task" in options:
            t = options["task"]
            task = t if isinstance(t, NavTask) else NavTask.from_dict(t)
        elif self.task_list is not None:
            if "task_index" in options:
                self._task_index = int(options["task_index"])
            task = self.task_list[self._task_index % len(self.task_list)]
            self._task_index += 1
        else:
            task = self._sample_task(options.get("scene"), options.get("goal_class"))
        rt = self._runtimes.get(task.scene)
        if rt is None:
            raise ValueError(f"task names scene {task.scene!r}, which this env does not have ({self.scene_names})")
        self._rt, self.task = rt, task
        self._field = rt.oracle.field(task.goal_object, task.target_view, self.success_distance)
        if not (0 <= task.start < rt.scene.num_states) or self._field.action_distance[task.start] < 0:
            raise ValueError(f"task {task}: the goal set is not reachable from start state {task.start}")
        # Python containers for the hot path
        self._oracle, self._goal, self._geodesic, self._shortest_actions, self._goal_set_views = self._field.lists
        if self.label_distance is not None:
            self._oracle, self._shortest_actions = self._labels(rt, task)
        self._goal_visible = rt.goal_in_views(task.goal_object)
        self._images = rt.images
        self._target_view = task.target_view
        self._target = None  # image mode: the target image comes with the views
        if self.target_mode == "label":
            self._target = np.zeros(self.observation_space["target"].shape, np.float32)
            if task.goal_class in self.goal_class_names:
                self._target[self.goal_class_names.index(task.goal_class)] = 1.0
        self._state = task.start
        self._prev_action = NO_ACTION
        self._t = 0
        self._collisions = 0
        self._shortest = int(self._field.action_distance[task.start]) + 1  # counted in actions, stop included
        self._geo = self._geodesic[rt.location[task.start]]
        info = {
            "task": task.to_dict(),
            "scene_category": rt.scene.category,
            "shortest_path_length": self._shortest,
            "geodesic_distance": self._geo,
            "euclidean_distance": self._euclidean_to_goal(task.start),
            "goal_in_views": self._goal_visible[task.start],
        }
        return self._obs(), info

    def _euclidean_to_goal(self, state: int) -> float:
        rt = self._rt
        goal_locs = np.asarray(rt.scene.location)[self._field.goal]  # type: ignore[union-attr]
        d = np.linalg.norm(rt.positions[goal_locs] - rt.positions[rt.location[state]], axis=1)  # type: ignore[union-attr]
        return float(d.min())

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._rt is None:
            raise RuntimeError("call reset() before step()")
        try:
            a = int(action)
            valid = a == action and 0 <= a <= STOP
        except (TypeError, ValueError):
            valid = False
        if not valid:
            raise ValueError(f"action must be an integer in 0..6 ({', '.join(ACTIONS)}), got {action!r}")
        rt, s = self._rt, self._state
        label = self._oracle[s]
        if self.oracle_tie_break == "agent":
            if self._shortest_actions[s] >> a & 1:
                label = a
        elif self.oracle_tie_break == "random":
            ties = _ACTIONS_OF_MASK[self._shortest_actions[s]]
            if len(ties) > 1:
                label = ties[int(self._tie_rng.integers(len(ties)))]
        # oracle labels belong to s_t, the state the action is taken in
        next_gt = rt.transitions[s][label] if 0 <= label < STOP else s
        extra = [next_gt]
        if self.forecast_labels:
            moves = [a for a, n in enumerate(rt.transitions[s][:STOP]) if n >= 0]
            forecast = moves[int(self._forecast_rng.integers(len(moves)))] if moves else -1
            extra.append(rt.transitions[s][forecast] if forecast >= 0 else s)
        collided = success = terminated = False
        if a == STOP:
            terminated = True
            success = self._goal[s]
        else:
            nxt = rt.transitions[s][a]
            if nxt < 0:
                collided = True
                self._collisions += 1
            else:
                self._state = nxt
        geo = self._geodesic[rt.location[self._state]]
        # Eq. 1, its cases in its order; a wrong-stop penalty, when set, comes first: under Eq. 1's t = 0 case a stop
        # as the first action would escape it, and the policy gradient learns exactly that stop
        if a == STOP and not success and self.reward_wrong_stop is not None:
            reward = float(self.reward_wrong_stop)
        elif self._t == 0:
            reward = self.reward_first_step
        elif success:
            reward = self.reward_success
        elif collided:
            reward = self.reward_collision
        else:
            reward = self._geo - geo + self.reward_step if geo != np.inf else self.reward_step
        self._geo = geo
        self._t += 1
        self._prev_action = COLLIDED + a if collided and self.prev_collision else a
        truncated = not terminated and self._t >= self.max_steps
        obs = self._obs(extra)
        extra_frames = obs.pop("_extra")
        info: dict[str, Any] = {
            "oracle_action": label,
            "oracle_shortest_actions": self._shortest_actions[s],
            "goal_in_views": self._goal_visible[s],
            "goal_set_in_views": self._goal_set_views[s],
            "oracle_next_view": extra_frames[0],
            "geodesic_distance": geo,
            "collided": collided,
        }
        if self.forecast_labels:
            info["forecast_action"], info["forecast_next_view"] = forecast, extra_frames[1]
        if terminated or truncated:
            info["is_success"] = success
            info["path_length"] = self._t
            info["shortest_path_length"] = self._shortest
            info["spl"] = self._shortest / max(self._t, self._shortest) if success else 0.0
            info["collisions"] = self._collisions
            info["scene_category"] = rt.scene.category
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The four views side by side, then the target image (rgb_array)."""
        if self.render_mode != "rgb_array" or self._rt is None:
            return None
        obs = self._obs()
        tiles = [obs[f"view_{k}"] for k in range(4)]
        tiles.append(self._rt.images[self.task.target_view])  # type: ignore[union-attr]
        out = np.concatenate(tiles, axis=1)
        return out if out.shape[-1] == 3 else np.repeat(out[..., :1], 3, axis=-1)
