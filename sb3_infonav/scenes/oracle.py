"""Shortest paths to a goal set: the oracle labels and the geodesic distance of the reward.

For one (scene, goal set) pair, :class:`GoalField` holds, for every state, the number of actions
to the goal set, the first action of a shortest path (the paper's ``a_gt``) and, for every
location, the geodesic distance in metres (``Geo`` of Eq. 1). It is computed once and cached by
:class:`SceneOracle`, so a reset is a dictionary lookup and a step is O(1).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sb3_infonav.scenes.scene_graph import IMAGE_GOAL, MOVE_ACTIONS, STOP, SceneGraph

#: ``oracle_action`` of a state from which the goal set cannot be reached (one-way edges, e.g. AVD).
UNREACHABLE = -1


@dataclass(frozen=True)
class GoalField:
    """Distance fields of one goal set.

    :param goal: bool (S,): stopping in this state succeeds
    :param action_distance: int32 (S,): actions (moves and rotations, stop excluded) to the goal set; -1 if unreachable
    :param oracle_action: int8 (S,): first action of a shortest path, 6 (stop) inside the goal set, -1 if unreachable
    :param shortest_actions: uint8 (S,): bit a set for every action a that starts a shortest path (only
        stop inside the goal set, 0 if unreachable); ``oracle_action`` is its lowest set bit
    :param geodesic: float32 (L,): geodesic distance in metres from each location to the nearest goal location
    :param starts: int32: states outside the goal set from which it is reachable (valid task starts)
    :param goal_views: uint8 (S,): bit k set when stopping would succeed after turning to view_k (the state of
        view_k is in the goal set); bit 0 is ``goal`` itself
    """

    goal: np.ndarray
    action_distance: np.ndarray
    oracle_action: np.ndarray
    shortest_actions: np.ndarray
    geodesic: np.ndarray
    starts: np.ndarray
    goal_views: np.ndarray

    @property
    def lists(self) -> tuple[list, list, list, list, list]:
        """oracle_action, goal, geodesic, shortest_actions, goal_views as Python lists: the env's step indexes them with Python
        ints (faster than numpy scalars). Made at each reset, not cached: with its lists a field takes about 4x the
        memory of its arrays (32 against 9 KB for 732 states), and a worker's cache of the goal sets it has seen
        grows for hours (SynthHouse train: 9054 of them, about 270 MiB per worker with lists, 72 MiB without)."""
        return (
            self.oracle_action.tolist(),
            self.goal.tolist(),
            self.geodesic.tolist(),
            self.shortest_actions.tolist(),
            self.goal_views.tolist(),
        )


class SceneOracle:
    """Shortest-path oracle of one scene, with a cache of goal fields.

    :param scene: the scene graph
    :param cache_size: goal fields kept (least recently used are dropped)
    """

    def __init__(self, scene: SceneGraph, cache_size: int = 4096) -> None:
        self.scene = scene
        self.cache_size = cache_size
        self._fields: OrderedDict[tuple[int, int, float | None], GoalField] = OrderedDict()
        t = np.asarray(scene.transitions)
        n = len(t)
        src, act = np.nonzero(t >= 0)
        dst = t[src, act]
        # reversed state graph: the distance *to* the goal set is a search *from* it over reversed edges
        # (duplicate edges only add weight, which an unweighted search ignores)
        self._reverse = csr_matrix((np.ones(len(src)), (dst, src)), shape=(n, n))
        # location graph for Geo: locations joined by a move, weighted by their Euclidean distance
        moves = np.isin(act, MOVE_ACTIONS)
        loc = np.asarray(scene.location)
        a, b = loc[src[moves]], loc[dst[moves]]
        pos = np.asarray(scene.positions, dtype=np.float64)
        w = np.linalg.norm(pos[a] - pos[b], axis=1)
        m = scene.num_locations
        # one edge per location pair (csr_matrix would sum the duplicates of the four headings)
        pair, first = np.unique(a.astype(np.int64) * m + b, return_index=True)
        keep = (pair // m) != (pair % m)
        self._locations = csr_matrix((w[first][keep], (pair[keep] // m, pair[keep] % m)), shape=(m, m))
        self._transitions = t

    def goal_set(self, object_id: int, target_view: int, success_distance: float | None = None) -> np.ndarray:
        """States where stopping succeeds: ``object_id`` in the front view, within the distance of the target view.

        With ``object_id == IMAGE_GOAL`` the goal is the target view's place: within the distance of its
        location and within the scene's heading tolerance of its heading (:meth:`image_goal_set`).

        :param success_distance: metres; the scene's own threshold when None
        """
        if object_id == IMAGE_GOAL:
            return self.image_goal_set(target_view, success_distance)
        scene = self.scene
        d = scene.success_distance if success_distance is None else success_distance
        states = scene.target_views(object_id)
        pos = np.asarray(scene.positions)
        loc = np.asarray(scene.location)
        near = np.linalg.norm(pos[loc[states]] - pos[loc[target_view]], axis=1) <= d + 1e-6
        goal = np.zeros(scene.num_states, dtype=bool)
        goal[states[near]] = True
        return goal

    def image_goal_set(self, target_view: int, success_distance: float | None = None) -> np.ndarray:
        """States within ``success_distance`` of the target view's location and within the heading tolerance of its heading.

        The tolerance is ``meta["goal_heading_tolerance"]`` degrees (AVD: 60, the authors' check), 0 when a
        reader records none, so on a 90-degree grid only the target view's own heading counts.
        """
        scene = self.scene
        d = scene.success_distance if success_distance is None else success_distance
        tolerance = float(scene.meta.get("goal_heading_tolerance", 0.0))
        pos = np.asarray(scene.positions, dtype=np.float64)
        loc = np.asarray(scene.location)
        heading = np.asarray(scene.heading, dtype=np.float64)
        near = np.linalg.norm(pos[loc] - pos[loc[target_view]], axis=1) <= d + 1e-6
        turn = np.abs((heading - heading[target_view] + 180.0) % 360.0 - 180.0)
        # headings are measured (AVD's reconstruction): the authors accept angle < tolerance + 1 degree
        goal = near & (turn < tolerance + 1.0)
        goal[target_view] = True
        return goal

    def field(self, object_id: int, target_view: int, success_distance: float | None = None) -> GoalField:
        """The cached goal field of the task (object, target view)."""
        # an object goal set depends on the target view only through its location; an image goal's on the view itself
        where = int(target_view) if object_id == IMAGE_GOAL else int(self.scene.location[target_view])
        key = (int(object_id), where, success_distance)
        f = self._fields.get(key)
        if f is not None:
            self._fields.move_to_end(key)
            return f
        f = self.compute_field(self.goal_set(object_id, target_view, success_distance))
        self._fields[key] = f
        if len(self._fields) > self.cache_size:
            self._fields.popitem(last=False)
        return f

    def compute_field(self, goal: np.ndarray) -> GoalField:
        """Distance fields of an arbitrary goal set (bool (S,))."""
        goal_states = np.flatnonzero(goal)
        if len(goal_states) == 0:
            raise ValueError(f"scene {self.scene.name!r}: the goal set is empty")
        dist = dijkstra(self._reverse, directed=True, indices=goal_states, unweighted=True, min_only=True)
        reachable = np.isfinite(dist)
        action_distance = np.where(reachable, dist, -1).astype(np.int32)
        # first action, in the paper's order, whose successor is one action closer (ties -> lowest id)
        t = self._transitions
        succ = np.where(t >= 0, action_distance[np.maximum(t, 0)], -2)
        on_path = (succ == (action_distance - 1)[:, None]) & (t >= 0)
        oracle = np.argmax(on_path, axis=1).astype(np.int8)
        oracle[goal] = STOP
        oracle[~reachable] = UNREACHABLE
        # ties are the rule on a grid (two or more shortest first actions in most states): keep them all
        shortest = (on_path[:, :STOP].astype(np.uint8) << np.arange(STOP, dtype=np.uint8)).sum(axis=1).astype(np.uint8)
        shortest[goal] = 1 << STOP
        shortest[~reachable] = 0
        goal_locations = np.unique(np.asarray(self.scene.location)[goal_states])
        geodesic = dijkstra(self._locations, directed=False, indices=goal_locations, min_only=True).astype(np.float32)
        starts = np.flatnonzero(reachable & ~goal).astype(np.int32)
        goal_views = (goal[np.asarray(self.scene.views)].astype(np.uint8) << np.arange(4, dtype=np.uint8)).sum(axis=1)
        goal_views = goal_views.astype(np.uint8)
        for arr in (goal, action_distance, oracle, shortest, geodesic, starts, goal_views):
            arr.flags.writeable = False
        return GoalField(goal, action_distance, oracle, shortest, geodesic, starts, goal_views)
