"""Navigation metrics and their aggregation in the shape of the paper's tables.

Metrics are small named objects in the manner of habitat-lab (:class:`Success`, :class:`SPL`,
:class:`PathLength`, :class:`Collisions`, :class:`DistanceToGoal`): each is reset with the
``reset()`` info of an episode and updated with every ``step()`` info. An episode's values become
an :class:`EpisodeResult`; :func:`summarize` aggregates episodes into one row of Table I (SR, SPL,
SR and SPL for L >= 5, P, CR), :func:`per_category` into one row per scene category and
:func:`per_distance` into the bins of Fig. 3. Definitions follow ``docs/PROTOCOL.md`` ("Metrics").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from sb3_infonav.scenes.scene_graph import STOP

#: Shortest paths of at least this many actions (stop included) form the "L >= 5" columns of Table I.
MIN_LONG_PATH = 5
#: P counts tasks whose geodesic / Euclidean start-goal distance lies in this range (Savva et al. 2019).
STRAIGHT_RATIO = (1.0, 1.1)
#: A wrong stop this close (geodesic metres) to the goal set is a near miss: the agent found the goal's place and
#: stopped a step or two short of it, or facing away (distance 0). Half a metre is THOR's success radius.
NEAR_MISS_DISTANCE = 0.5


# ---------------------------------------------------------------------------------------------- measures
class Measure:
    """One per-episode metric, fed the ``reset()`` info and then every ``step()`` info of the episode."""

    #: the metric's key in :class:`EpisodeResult` and in the JSON file
    uuid: ClassVar[str] = ""

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        """Start an episode.

        :param info: the ``reset()`` info of the episode
        """

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        """Account for one step.

        :param action: the action taken
        :param info: the ``step()`` info it returned
        """

    def get_metric(self) -> float:
        raise NotImplementedError


class Success(Measure):
    """1 when the agent stopped inside the goal set, else 0."""

    uuid = "success"

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        self._value = 0.0

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        if "is_success" in info:
            self._value = float(bool(info["is_success"]))

    def get_metric(self) -> float:
        return self._value


class PathLength(Measure):
    """The agent's path length p in actions, the final stop included (moves into walls count too)."""

    uuid = "path_length"

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        self._steps = 0

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        self._steps += 1

    def get_metric(self) -> float:
        return float(self._steps)


class SPL(Measure):
    """Success weighted by path length, S * l / max(p, l) (Anderson et al. 2018).

    l (``shortest_path_length`` of the reset info) and p are both counted in actions with the stop,
    so the oracle scores exactly 1 (PROTOCOL.md).
    """

    uuid = "spl"

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        self._shortest = int(info["shortest_path_length"])
        self._success = Success()
        self._length = PathLength()
        for m in (self._success, self._length):
            m.reset_metric(info)

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        self._success.update_metric(action, info)
        self._length.update_metric(action, info)

    def get_metric(self) -> float:
        p, s = self._length.get_metric(), self._success.get_metric()
        return s * self._shortest / max(p, self._shortest) if self._shortest > 0 else s


class Collisions(Measure):
    """Number of moves into an obstacle (the agent stays where it was)."""

    uuid = "collisions"

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        self._count = 0

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        self._count += int(bool(info.get("collided", False)))

    def get_metric(self) -> float:
        return float(self._count)


class DistanceToGoal(Measure):
    """Geodesic distance in metres from the agent's last location to the nearest goal location."""

    uuid = "distance_to_goal"

    def reset_metric(self, info: Mapping[str, Any]) -> None:
        self._value = float(info["geodesic_distance"])

    def update_metric(self, action: int, info: Mapping[str, Any]) -> None:
        self._value = float(info["geodesic_distance"])

    def get_metric(self) -> float:
        return self._value


#: The measures every evaluation records.
DEFAULT_MEASURES: tuple[type[Measure], ...] = (Success, SPL, PathLength, Collisions, DistanceToGoal)


# ---------------------------------------------------------------------------------------------- episodes
@dataclass
class EpisodeResult:
    """The record of one evaluated episode.

    :param index: position of the task in the evaluated task list
    :param task: the task (``NavTask.to_dict()``)
    :param scene_category: the scene's category (``kitchen``, ``living_room``, ...)
    :param shortest_path_length: l, actions of a shortest path, stop included
    :param geodesic_distance: geodesic start-goal distance in metres
    :param euclidean_distance: Euclidean start-goal distance in metres
    :param success: stopped inside the goal set
    :param spl: S * l / max(p, l)
    :param path_length: p, actions taken, stop included
    :param collisions: moves into obstacles
    :param distance_to_goal: geodesic distance to the goal at the end, metres
    :param episode_return: sum of rewards
    :param actions: the actions taken, in order (trajectories and videos are replayed from them)
    :param goal_visible_at_start: the goal object is visible in one of the 4 start views (None when the env
        does not say); separates what the agent fails to see from what it fails to find
    """

    index: int
    task: dict[str, Any]
    scene_category: str
    shortest_path_length: int
    geodesic_distance: float
    euclidean_distance: float
    success: bool
    spl: float
    path_length: int
    collisions: int
    distance_to_goal: float
    episode_return: float = 0.0
    actions: list[int] = field(default_factory=list)
    goal_visible_at_start: bool | None = None

    @property
    def end(self) -> str:
        """How the episode ended: ``success``, ``wrong_stop`` (a stop outside the goal set) or ``step_limit``."""
        if self.success:
            return "success"
        return "wrong_stop" if self.actions and self.actions[-1] == STOP else "step_limit"

    @property
    def geodesic_ratio(self) -> float:
        """Geodesic over Euclidean start-goal distance; 1 when both are 0 (the start already faces a goal location)."""
        if self.euclidean_distance <= 1e-9:
            return 1.0 if self.geodesic_distance <= 1e-9 else math.inf
        return self.geodesic_distance / self.euclidean_distance

    @property
    def near_straight(self) -> bool:
        """The task counts towards P: its geodesic/Euclidean ratio lies in [1, 1.1] (float32 geodesics: 1e-6 slack)."""
        lo, hi = STRAIGHT_RATIO
        return lo - 1e-6 <= self.geodesic_ratio <= hi + 1e-6

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        ratio = self.geodesic_ratio
        d["geodesic_ratio"] = ratio if math.isfinite(ratio) else None
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EpisodeResult:
        names = cls.__dataclass_fields__
        return cls(**{k: v for k, v in d.items() if k in names})


class EpisodeRecorder:
    """Feeds the measures of one episode and turns them into an :class:`EpisodeResult`.

    :param index: position of the task in the task list
    :param reset_info: the ``reset()`` info of the episode
    :param measures: measure classes to record
    """

    def __init__(
        self, index: int, reset_info: Mapping[str, Any], measures: Sequence[type[Measure]] = DEFAULT_MEASURES
    ) -> None:
        for key in ("task", "shortest_path_length", "geodesic_distance"):
            if key not in reset_info:
                raise KeyError(f"reset info lacks {key!r} (got {sorted(reset_info)}); is the env a GraphNavEnv?")
        self.index = index
        self.reset_info = dict(reset_info)
        self.measures = [m() for m in measures]
        for m in self.measures:
            m.reset_metric(reset_info)
        self.actions: list[int] = []
        self.episode_return = 0.0

    def step(self, action: int, reward: float, info: Mapping[str, Any]) -> None:
        """Account for one step.

        :param action: the action taken
        :param reward: its reward
        :param info: the ``step()`` info
        """
        self.actions.append(int(action))
        self.episode_return += float(reward)
        for m in self.measures:
            m.update_metric(int(action), info)

    def finish(self) -> EpisodeResult:
        values = {m.uuid: m.get_metric() for m in self.measures}
        r = self.reset_info
        return EpisodeResult(
            index=self.index,
            task=dict(r["task"]),
            scene_category=str(r.get("scene_category", "unknown")),
            shortest_path_length=int(r["shortest_path_length"]),
            geodesic_distance=float(r["geodesic_distance"]),
            euclidean_distance=float(r.get("euclidean_distance", math.nan)),
            success=bool(values.get("success", 0.0)),
            spl=float(values.get("spl", 0.0)),
            path_length=int(values.get("path_length", len(self.actions))),
            collisions=int(values.get("collisions", 0)),
            distance_to_goal=float(values.get("distance_to_goal", math.nan)),
            episode_return=self.episode_return,
            actions=list(self.actions),
            goal_visible_at_start=None if r.get("goal_in_views") is None else bool(r["goal_in_views"]),
        )


# ---------------------------------------------------------------------------------------------- aggregation
def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def summarize(episodes: Sequence[EpisodeResult], min_length: int = MIN_LONG_PATH) -> dict[str, Any]:
    """One row of Table I: SR, SPL, SR and SPL for L >= ``min_length``, P and CR, as fractions in [0, 1].

    A value over an empty set is ``None``.

    :param episodes: the evaluated episodes
    :param min_length: shortest-path length (actions, stop included) of the "L >= 5" subset
    """
    long = [e for e in episodes if e.shortest_path_length >= min_length]
    return {
        "n_episodes": len(episodes),
        "sr": _mean([float(e.success) for e in episodes]),
        "spl": _mean([e.spl for e in episodes]),
        "n_long": len(long),
        "sr_long": _mean([float(e.success) for e in long]),
        "spl_long": _mean([e.spl for e in long]),
        "p": _mean([float(e.near_straight) for e in episodes]),
        "cr": _mean([float(e.collisions > 0) for e in episodes]),
        "mean_path_length": _mean([e.path_length for e in episodes]),
        "mean_shortest_path_length": _mean([e.shortest_path_length for e in episodes]),
        "mean_collisions": _mean([e.collisions for e in episodes]),
        "mean_geodesic_distance": _mean([e.geodesic_distance for e in episodes]),
        "mean_distance_to_goal": _mean([e.distance_to_goal for e in episodes]),
        "mean_return": _mean([e.episode_return for e in episodes]),
        **_ends(episodes),
        **_by_start_visibility(episodes),
    }


def _ends(episodes: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Shares of the episodes ending in success, a wrong stop, a wrong stop that is a near miss (within
    :data:`NEAR_MISS_DISTANCE` of the goal set) and the step limit; the mean step of a wrong stop."""
    out: dict[str, Any] = {
        f"end_{k}": _mean([float(e.end == k) for e in episodes]) for k in ("success", "wrong_stop", "step_limit")
    }
    # a float32 geodesic of exactly 0.5 m may read 0.50000001
    near = [e.end == "wrong_stop" and e.distance_to_goal <= NEAR_MISS_DISTANCE + 1e-6 for e in episodes]
    out["end_wrong_stop_near"] = _mean([float(n) for n in near])
    out["mean_wrong_stop_step"] = _mean([e.path_length for e in episodes if e.end == "wrong_stop"])
    return out


def _by_start_visibility(episodes: Sequence[EpisodeResult]) -> dict[str, Any]:
    """SR of the episodes whose goal is visible in a start view, and of the others."""
    seen = [e for e in episodes if e.goal_visible_at_start is True]
    unseen = [e for e in episodes if e.goal_visible_at_start is False]
    return {
        "n_goal_visible_at_start": len(seen),
        "sr_goal_visible_at_start": _mean([float(e.success) for e in seen]),
        "sr_goal_not_visible_at_start": _mean([float(e.success) for e in unseen]),
    }


def per_category(episodes: Sequence[EpisodeResult], min_length: int = MIN_LONG_PATH) -> dict[str, dict[str, Any]]:
    """:func:`summarize` per scene category, categories in sorted order.

    :param episodes: the evaluated episodes
    :param min_length: see :func:`summarize`
    """
    cats = sorted({e.scene_category for e in episodes})
    return {c: summarize([e for e in episodes if e.scene_category == c], min_length) for c in cats}


def per_distance(episodes: Sequence[EpisodeResult], bin_width: float = 1.0) -> list[dict[str, Any]]:
    """SR and SPL per bin of start geodesic distance (paper Fig. 3): bins ``[k w, (k+1) w)`` from 0 to the farthest start.

    Empty bins are kept (``n = 0``, rates ``None``) so that curves of several policies share their x axis.

    :param episodes: the evaluated episodes
    :param bin_width: bin width in metres
    """
    if bin_width <= 0:
        raise ValueError(f"bin_width must be positive, got {bin_width}")
    if not episodes:
        return []
    far = max(e.geodesic_distance for e in episodes)
    n_bins = int(far // bin_width) + 1
    bins = []
    for k in range(n_bins):
        lo, hi = k * bin_width, (k + 1) * bin_width
        inside = [e for e in episodes if lo <= e.geodesic_distance < hi or (k == n_bins - 1 and e.geodesic_distance == hi)]
        bins.append(
            {
                "lo": lo,
                "hi": hi,
                "n": len(inside),
                "sr": _mean([float(e.success) for e in inside]),
                "spl": _mean([e.spl for e in inside]),
            }
        )
    return bins


@dataclass
class EvaluationResult:
    """The outcome of evaluating one policy on one task list.

    :param label: the row name (``"model"``, ``"oracle"``, ``"random"`` or a model file name)
    :param config: what was evaluated and how (env id, split, targets, policy, seed, ...)
    :param episodes: the episodes in task-list order
    :param bin_width: bin width of :attr:`per_distance`, metres
    """

    label: str
    config: dict[str, Any]
    episodes: list[EpisodeResult]
    bin_width: float = 1.0

    @property
    def summary(self) -> dict[str, Any]:
        return summarize(self.episodes)

    @property
    def per_category(self) -> dict[str, dict[str, Any]]:
        return per_category(self.episodes)

    @property
    def per_distance(self) -> list[dict[str, Any]]:
        return per_distance(self.episodes, self.bin_width)

    def to_dict(self, with_episodes: bool = True) -> dict[str, Any]:
        """The JSON form (see ``sb3-infonav evaluate --help`` and the module docstring of ``cli.evaluate``)."""
        d: dict[str, Any] = {
            "label": self.label,
            "config": self.config,
            "summary": self.summary,
            "per_category": self.per_category,
            "per_distance": self.per_distance,
        }
        if with_episodes:
            d["episodes"] = [e.to_dict() for e in self.episodes]
        return d
