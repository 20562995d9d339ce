"""Pictures of an evaluation: SR/SPL against start distance (paper Fig. 3), top-down trajectory maps
(Fig. 5) and episode videos.

Every picture is drawn from :class:`~sb3_infonav.evaluation.EpisodeResult` records and the scene
graphs of a reference env: a trajectory is replayed from the start state and the recorded actions
(:func:`~sb3_infonav.evaluation.replay_states`), so nothing but actions is kept per step.
Figures have fixed pixel sizes (``*_SIZE`` constants, width x height) so that a reader can lay
them out and a test can check them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_infonav.envs.graph_nav_env import GraphNavEnv
from sb3_infonav.evaluation import goal_locations, replay_states
from sb3_infonav.metrics import EpisodeResult
from sb3_infonav.scenes.scene_graph import ACTIONS, IMAGE_GOAL, SceneGraph
from sb3_infonav.scenes.tasks import NavTask

#: Fig. 3 PNG, pixels (width, height)
DISTANCE_PLOT_SIZE = (1000, 400)
#: one trajectory map panel, pixels (width, height)
MAP_PANEL_SIZE = (400, 400)
#: video frame: a row of five 128 px tiles (four views and the target) above a 640 x 360 map
VIDEO_TILE = 128
VIDEO_MAP_SIZE = (640, 360)
_DPI = 100
_LEGEND_NAMES = ("reachable", "goal set", "path", "start", "goal", "end")

# the paper's Fig. 5 colours: blue reachable locations, green start triangle, red goal star
_REACHABLE, _START, _GOAL, _PATH, _END = "#4a7fd4", "#1f9e3a", "#d62728", "#ff8c00", "#222222"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only; no display on servers and in worker processes
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------------------------------------- Fig. 3
def plot_distance_curves(
    curves: Mapping[str, Sequence[Mapping[str, Any]]],
    path: str | os.PathLike[str],
    title: str = "",
) -> Path:
    """SR and SPL (%) against the start's geodesic distance, one line per policy (paper Fig. 3).

    :param curves: row label -> the bins of :func:`~sb3_infonav.evaluation.per_distance`
    :param path: the PNG to write (:data:`DISTANCE_PLOT_SIZE` pixels)
    :param title: figure title
    """
    plt = _pyplot()
    w, h = DISTANCE_PLOT_SIZE
    fig, axes = plt.subplots(1, 2, figsize=(w / _DPI, h / _DPI), dpi=_DPI)
    try:
        counted = False
        for key, ax, name in (("sr", axes[0], "SR (%)"), ("spl", axes[1], "SPL (%)")):
            for label, bins in curves.items():
                xs = [0.5 * (b["lo"] + b["hi"]) for b in bins if b["n"] and b[key] is not None]
                ys = [100.0 * b[key] for b in bins if b["n"] and b[key] is not None]
                ax.plot(xs, ys, marker="o", label=label)
            first = next(iter(curves.values()), [])
            if first:
                # episode counts per bin: a rate over a handful of episodes should read as such
                twin = ax.twinx()
                width = first[0]["hi"] - first[0]["lo"]
                twin.bar(
                    [0.5 * (b["lo"] + b["hi"]) for b in first],
                    [b["n"] for b in first],
                    width=0.8 * width,
                    color="0.6",
                    alpha=0.2,
                    zorder=0,
                )
                twin.set_ylabel("episodes", color="0.45")
                twin.tick_params(axis="y", colors="0.45")
                ax.set_zorder(twin.get_zorder() + 1)
                ax.patch.set_visible(False)
                counted = True
            ax.set_xlabel("start geodesic distance to the goal (m)")
            ax.set_ylabel(name)
            ax.set_ylim(-3, 103)
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=8)
        fig.suptitle(title or "SR and SPL vs start geodesic distance" + ("" if counted else " (no episodes)"), fontsize=11)
        fig.tight_layout()
        return _save(fig, path)
    finally:
        plt.close(fig)


def _save(fig: Any, path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # no bbox_inches="tight": it would change the pixel size promised by the *_SIZE constants
    fig.savefig(path, dpi=_DPI)
    return path


# ---------------------------------------------------------------------------------------------- Fig. 5
def pick_examples(episodes: Sequence[EpisodeResult], n_success: int = 3, n_failure: int = 3) -> list[EpisodeResult]:
    """The successes and failures with the farthest starts (Fig. 5 shows long tasks), ties by task order.

    :param episodes: the evaluated episodes
    :param n_success: successes to pick
    :param n_failure: failures to pick
    """

    def farthest(group: list[EpisodeResult], k: int) -> list[EpisodeResult]:
        return sorted(group, key=lambda e: (-e.geodesic_distance, e.index))[:k]

    successes = [e for e in episodes if e.success]
    failures = [e for e in episodes if not e.success]
    return farthest(successes, n_success) + farthest(failures, n_failure)


def draw_trajectory(ax: Any, env: GraphNavEnv, episode: EpisodeResult) -> None:
    """One Fig. 5 panel on a matplotlib axis: reachable locations, start triangle, goal star, the path.

    :param ax: the axis
    :param env: an env holding the episode's scene
    :param episode: the episode
    """
    task = NavTask.from_dict(episode.task)
    scene = env.scene_graph(task.scene)
    pos = np.asarray(scene.positions, dtype=np.float64)
    loc = np.asarray(scene.location)
    states = replay_states(scene, task.start, episode.actions)
    path = pos[loc[states]]
    goals = pos[goal_locations(env, task)]
    ax.scatter(pos[:, 0], pos[:, 1], s=10, c=_REACHABLE, alpha=0.55, linewidths=0, label="reachable")
    ax.scatter(goals[:, 0], goals[:, 1], s=70, facecolors="none", edgecolors=_GOAL, linewidths=1.0, label="goal set")
    obj = scene.object(task.goal_object) if task.goal_object != IMAGE_GOAL else None
    if obj is not None and obj.position is not None:
        ax.scatter([obj.position[0]], [obj.position[1]], s=40, marker="s", c=_GOAL, alpha=0.5, label=obj.name)
    ax.plot(path[:, 0], path[:, 1], "-", color=_PATH, lw=2.0, alpha=0.85, label="path")
    heading = float(scene.heading[task.start])
    # marker rotation is counter-clockwise on screen; headings are clockwise from north (up)
    ax.scatter([path[0, 0]], [path[0, 1]], s=160, marker=(3, 0, -heading), c=_START, zorder=5, label="start")
    tv = pos[loc[task.target_view]]
    ax.scatter([tv[0]], [tv[1]], s=260, marker="*", c=_GOAL, edgecolors="white", linewidths=0.6, zorder=6, label="goal")
    ax.scatter([path[-1, 0]], [path[-1, 1]], s=50, marker="X", c=_END, zorder=7, label="end")
    ax.set_aspect("equal", adjustable="datalim")  # the box keeps its layout slot, so titles are never clipped
    ax.invert_yaxis()  # y grows southwards (grid rows); north up
    pad = 0.6 * scene.grid_step
    ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
    ax.set_ylim(pos[:, 1].max() + pad, pos[:, 1].min() - pad)
    # the equal aspect widens one of the two ranges at draw time; a fixed one makes matplotlib log a warning per map
    ax.set_autoscale_on(True)
    ax.tick_params(labelsize=7)
    outcome = "success" if episode.success else "failure"
    ax.set_title(
        f"{outcome}: {task.scene} / {task.goal_class or 'goal image'}\n"
        f"geo {episode.geodesic_distance:.1f} m, L={episode.shortest_path_length}, p={episode.path_length}, "
        f"SPL={episode.spl:.2f}",
        fontsize=8,
        color=_START if episode.success else _GOAL,
    )


def plot_trajectory_map(env: GraphNavEnv, episode: EpisodeResult, path: str | os.PathLike[str]) -> Path:
    """One Fig. 5 panel as a PNG of :data:`MAP_PANEL_SIZE` pixels.

    :param env: an env holding the episode's scene
    :param episode: the episode
    :param path: the PNG to write
    """
    plt = _pyplot()
    w, h = MAP_PANEL_SIZE
    fig, ax = plt.subplots(figsize=(w / _DPI, h / _DPI), dpi=_DPI, layout="constrained")
    try:
        draw_trajectory(ax, env, episode)
        # below the axes: inside, the legend would hide part of the map
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, fontsize=6, markerscale=0.6, frameon=False)
        return _save(fig, path)
    finally:
        plt.close(fig)


def trajectory_grid_size(n_success: int, n_failure: int) -> tuple[int, int]:
    """Pixel size (width, height) of :func:`plot_trajectory_grid`: a row of successes above a row of failures."""
    rows = int(n_success > 0) + int(n_failure > 0)
    cols = max(n_success, n_failure, 1)
    return cols * MAP_PANEL_SIZE[0], max(rows, 1) * MAP_PANEL_SIZE[1]


def plot_trajectory_grid(env: GraphNavEnv, episodes: Sequence[EpisodeResult], path: str | os.PathLike[str]) -> Path:
    """Fig. 5: successes in the first row, failures in the second (sizes: :func:`trajectory_grid_size`).

    :param env: an env holding the scenes
    :param episodes: the episodes to draw, e.g. from :func:`pick_examples`
    :param path: the PNG to write
    """
    plt = _pyplot()
    succ = [e for e in episodes if e.success]
    fail = [e for e in episodes if not e.success]
    w, h = trajectory_grid_size(len(succ), len(fail))
    rows = [r for r in (succ, fail) if r] or [[]]
    cols = max(len(r) for r in rows) or 1
    # constrained layout keeps the titles of equal-aspect panels inside the figure (tight_layout can clip them)
    fig, axes = plt.subplots(len(rows), cols, figsize=(w / _DPI, h / _DPI), dpi=_DPI, squeeze=False, layout="constrained")
    try:
        for r, row in enumerate(rows):
            for c in range(cols):
                ax = axes[r][c]
                if c < len(row):
                    draw_trajectory(ax, env, row[c])
                else:
                    ax.axis("off")
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:
            # one legend for all panels; the goal object's class label is per panel, so it is named generically
            labels = ["goal object" if lab not in _LEGEND_NAMES else lab for lab in labels]
            fig.legend(
                handles, labels, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False, markerscale=0.7
            )
        return _save(fig, path)
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------------------------- videos
class _MapCanvas:
    """A top-down map of one scene drawn with OpenCV (fast enough for one frame per step)."""

    def __init__(self, scene: SceneGraph, goals: np.ndarray, size: tuple[int, int]) -> None:
        import cv2

        self.cv2 = cv2
        self.w, self.h = size
        pos = np.asarray(scene.positions, dtype=np.float64)
        lo, hi = pos.min(0), pos.max(0)
        margin = 24
        span = np.maximum(hi - lo, 1e-6)
        self.scale = float(min((self.w - 2 * margin) / span[0], (self.h - 2 * margin) / span[1]))
        self.offset = (np.array([self.w, self.h]) - span * self.scale) / 2 - lo * self.scale
        self.positions = pos
        base = np.full((self.h, self.w, 3), 255, np.uint8)
        r = max(2, int(0.12 * scene.grid_step * self.scale))
        for p in self.px(pos):
            cv2.circle(base, p, r, (74, 127, 212), -1, cv2.LINE_AA)
        for p in self.px(pos[goals]):
            cv2.circle(base, p, 3 * r, (214, 39, 40), 1, cv2.LINE_AA)
        self.base = base
        self.r = r

    def px(self, xy: np.ndarray) -> list[tuple[int, int]]:
        q = np.atleast_2d(xy) * self.scale + self.offset
        return [(int(round(x)), int(round(y))) for x, y in q]

    def frame(self, path_xy: np.ndarray, start_xy: np.ndarray, goal_xy: np.ndarray, heading: float) -> np.ndarray:
        cv2 = self.cv2
        img = self.base.copy()
        pts = self.px(path_xy)
        if len(pts) > 1:
            cv2.polylines(img, [np.array(pts, np.int32)], False, (255, 140, 0), 3, cv2.LINE_AA)
        cv2.drawMarker(img, self.px(start_xy)[0], (31, 158, 58), cv2.MARKER_TRIANGLE_UP, 6 * self.r, 3, cv2.LINE_AA)
        cv2.drawMarker(img, self.px(goal_xy)[0], (214, 39, 40), cv2.MARKER_STAR, 7 * self.r, 3, cv2.LINE_AA)
        here = pts[-1]
        cv2.circle(img, here, 2 * self.r, (30, 30, 30), -1, cv2.LINE_AA)
        # heading: clockwise from north, image y grows downwards like the map's y
        rad = np.deg2rad(heading)
        tip = (int(here[0] + 4 * self.r * np.sin(rad)), int(here[1] - 4 * self.r * np.cos(rad)))
        cv2.arrowedLine(img, here, tip, (30, 30, 30), 2, cv2.LINE_AA, tipLength=0.4)
        return img


def _rgb(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[..., None]
    return np.repeat(img[..., :1], 3, axis=-1) if img.shape[-1] != 3 else img


def episode_frames(env: GraphNavEnv, episode: EpisodeResult) -> list[np.ndarray]:
    """RGB frames of an episode, one per state visited: the four views and the target above the map.

    :param env: an env holding the episode's scene
    :param episode: the episode
    """
    import cv2

    task = NavTask.from_dict(episode.task)
    scene = env.scene_graph(task.scene)
    images = scene.images[env.modality] if env.modality in scene.images else scene.images["rgb"]
    views = np.asarray(scene.views)
    loc = np.asarray(scene.location)
    pos = np.asarray(scene.positions, dtype=np.float64)
    states = replay_states(scene, task.start, episode.actions)
    status_h = 26  # a text line under the map, so the text never covers the map
    canvas = _MapCanvas(scene, goal_locations(env, task), (VIDEO_MAP_SIZE[0], VIDEO_MAP_SIZE[1] - status_h))
    t = VIDEO_TILE
    target = cv2.resize(_rgb(images[task.target_view]), (t, t), interpolation=cv2.INTER_NEAREST)
    label_h = 22
    frames = []
    for k, s in enumerate(states.tolist()):
        tiles = [cv2.resize(_rgb(images[v]), (t, t), interpolation=cv2.INTER_NEAREST) for v in views[s]]
        row = np.concatenate([*tiles, target], axis=1)
        bar = np.full((label_h, row.shape[1], 3), 245, np.uint8)
        for j, name in enumerate(("front", "right", "back", "left", f"target: {task.goal_class or 'goal image'}")):
            cv2.putText(bar, name, (4 + j * t, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (40, 40, 40), 1, cv2.LINE_AA)
        m = canvas.frame(pos[loc[states[: k + 1]]], pos[loc[task.start]], pos[loc[task.target_view]], float(scene.heading[s]))
        if k == 0:
            text = "t=0 start"
        else:
            a = episode.actions[k - 1]
            blocked = a < len(ACTIONS) - 1 and states[k] == states[k - 1] and scene.transitions[states[k - 1], a] < 0
            text = f"t={k} {ACTIONS[a]}" + (" (collision)" if blocked else "")
        if k == len(states) - 1:
            text += f"  -> {'SUCCESS' if episode.success else 'failure'}  SPL={episode.spl:.2f}"
        status = np.full((status_h, m.shape[1], 3), 245, np.uint8)
        cv2.putText(status, text, (8, status_h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
        m = np.concatenate([m, status], axis=0)
        pad = np.full((m.shape[0], row.shape[1] - m.shape[1], 3), 255, np.uint8) if row.shape[1] > m.shape[1] else None
        bottom = m if pad is None else np.concatenate([m, pad], axis=1)
        frames.append(np.ascontiguousarray(np.concatenate([bar, row, bottom[:, : row.shape[1]]], axis=0)))
    return frames


def video_frame_size() -> tuple[int, int]:
    """Pixel size (width, height) of a video frame."""
    return 5 * VIDEO_TILE, 22 + VIDEO_TILE + VIDEO_MAP_SIZE[1]


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: int = 4, hold: int = 4) -> Path:
    """Write RGB frames as an mp4 (cv2.VideoWriter, ``mp4v``) or, when no codec opens, an animated GIF beside it.

    :param frames: equally sized RGB uint8 frames
    :param path: the ``.mp4`` to write; the GIF fallback takes its name with ``.gif``
    :param fps: frames per second
    :param hold: extra copies of the last frame, so the outcome stays on screen
    :return: the file written
    """
    import cv2

    if not frames:
        raise ValueError("an episode video needs at least one frame")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = list(frames) + [frames[-1]] * hold
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    if writer.isOpened():
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        writer.release()
        if path.is_file() and path.stat().st_size > 0:
            return path
    path.unlink(missing_ok=True)
    from PIL import Image

    gif = path.with_suffix(".gif")
    first, *rest = (Image.fromarray(f) for f in frames)
    first.save(gif, save_all=True, append_images=rest, duration=int(1000 / fps), loop=0)
    return gif


def write_episode_video(env: GraphNavEnv, episode: EpisodeResult, path: str | os.PathLike[str], fps: int = 4) -> Path:
    """An episode as a video: views, target and the map with the path so far (:func:`episode_frames`).

    :param env: an env holding the episode's scene
    :param episode: the episode
    :param path: the ``.mp4`` to write (see :func:`write_video` for the fallback)
    :param fps: frames per second
    """
    return write_video(episode_frames(env, episode), path, fps)
