import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_infonav  # noqa: F401  (registers the env ids)
from sb3_infonav.envs import GraphNavEnv, make_test_env
from sb3_infonav.envs.graph_nav_env import COLLIDED, NO_ACTION
from sb3_infonav.scenes import make_test_scene
from sb3_infonav.scenes.scene_graph import FORWARD, ROTATE_CCW, ROTATE_CW, STOP
from sb3_infonav.scenes.tasks import NavTask, load_tasks, save_tasks

GOALS = {"kitchen": {"known": ["Fridge", "Television"], "novel": []}}


@pytest.fixture(scope="module")
def scene():
    return make_test_scene(resolution=16)


@pytest.fixture
def env(scene):
    return GraphNavEnv([scene], goal_classes=GOALS)


def all_tasks(env):
    """Every (target view, start) pair of every goal object."""
    scene = env.scene_graph("testhouse")
    tasks = []
    for obj in scene.objects:
        if obj.name not in ("Fridge", "Television"):
            continue
        for tv in scene.target_views(obj.id).tolist():
            f = env._runtimes["testhouse"].oracle.field(obj.id, tv)
            tasks += [NavTask("testhouse", int(s), obj.id, obj.name, tv) for s in f.starts]
    return tasks


def test_spaces(env):
    obs, info = env.reset(seed=0)
    assert env.action_space == gym.spaces.Discrete(7)
    for k in range(4):
        assert obs[f"view_{k}"].shape == (16, 16, 3) and obs[f"view_{k}"].dtype == np.uint8
    assert obs["prev_action"] == NO_ACTION
    assert env.observation_space.contains(obs)
    assert set(info) >= {"task", "shortest_path_length", "geodesic_distance"}


def test_observation_is_the_four_views_and_the_target(env, scene):
    obs, info = env.reset(seed=3)
    s = info["task"]["start"]
    for k in range(4):
        np.testing.assert_array_equal(obs[f"view_{k}"], scene.images["rgb"][scene.views[s, k]])
    np.testing.assert_array_equal(obs["target"], scene.images["rgb"][info["task"]["target_view"]])
    obs, *_ = env.step(ROTATE_CW)
    np.testing.assert_array_equal(obs["view_0"], scene.images["rgb"][scene.views[s, 1]])
    assert obs["prev_action"] == ROTATE_CW


def test_oracle_reaches_success_in_exactly_the_shortest_path(env):
    tasks = all_tasks(env)
    assert len(tasks) > 500
    for task in tasks:
        _, info = env.reset(options={"task": task})
        l_opt = info["shortest_path_length"]
        for t in range(1, 101):  # noqa: B007  (t is the episode length after the loop)
            a = env.oracle_action()
            obs, r, term, trunc, info = env.step(a)
            assert info["oracle_action"] == a
            if term or trunc:
                break
        assert term and info["is_success"], task
        assert t == l_opt == info["path_length"] == info["shortest_path_length"]
        assert info["spl"] == 1.0 and r == 10.0


def test_oracle_next_view_is_the_front_view_after_the_oracle_action(env):
    for seed in range(20):
        env.reset(seed=seed)
        done = False
        while not done:
            a = env.oracle_action()
            obs, _, term, trunc, info = env.step(a)
            np.testing.assert_array_equal(info["oracle_next_view"], obs["view_0"])
            done = term or trunc


def test_label_belongs_to_the_state_acted_in(env):
    env.reset(seed=1)
    expected = env.oracle_action()
    wrong = next(a for a in range(6) if a != expected)
    _, _, _, _, info = env.step(wrong)
    assert info["oracle_action"] == expected


def find_blocked(env):
    for task in all_tasks(env):
        t = env.scene_graph("testhouse").transitions[task.start]
        if (t[:4] < 0).any() and env._runtimes["testhouse"].oracle.field(task.goal_object, task.target_view).oracle_action[
            task.start
        ] != int(np.flatnonzero(t[:4] < 0)[0]):
            return task, int(np.flatnonzero(t[:4] < 0)[0])
    raise AssertionError("test scene has no blocked move")


def test_reward_branches_of_eq1(env, scene):
    task, blocked = find_blocked(env)
    # t = 0: -0.01 whatever the action, even a collision
    env.reset(options={"task": task})
    assert env.step(blocked)[1] == pytest.approx(-0.01)
    # collision: -0.2
    assert env.step(blocked)[1] == pytest.approx(-0.2)
    # rotation: no geodesic progress, -0.01
    assert env.step(ROTATE_CW)[1] == pytest.approx(-0.01)
    # a move: Geo(x_{t-1}) - Geo(x_t) - 0.01
    env.reset(options={"task": task})
    env.step(ROTATE_CW)
    geo_before = env._geo
    for a in range(4):
        if scene.transitions[env._state, a] >= 0:
            break
    _, r, _, _, info = env.step(a)
    assert r == pytest.approx(geo_before - info["geodesic_distance"] - 0.01)
    # a move towards the goal earns the grid step minus 0.01
    env.reset(options={"task": task})
    env.step(ROTATE_CW)
    env.step(ROTATE_CW)
    env.step(ROTATE_CW)
    env.step(ROTATE_CW)
    while env.oracle_action() in (4, 5):
        env.step(env.oracle_action())
    if env.oracle_action() != STOP:
        _, r, _, _, _ = env.step(env.oracle_action())
        assert r == pytest.approx(scene.grid_step - 0.01)
    # success: +10
    while env.oracle_action() != STOP:
        env.step(env.oracle_action())
    _, r, term, _, info = env.step(STOP)
    assert r == 10.0 and term and info["is_success"]


def test_reward_constants_are_kwargs(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, reward_first_step=-1.0, reward_collision=-3.0, reward_wrong_stop=-5.0)
    task, blocked = find_blocked(env)
    env.reset(options={"task": task})
    assert env.step(blocked)[1] == -1.0
    assert env.step(blocked)[1] == -3.0
    assert env.step(STOP)[1] == -5.0


def test_a_wrong_stop_penalty_holds_for_the_first_action_too(env, scene):
    # under Eq. 1 a first-action stop is rewarded like any first action; a set penalty must not leave that way out
    task = all_tasks(env)[0]
    for wrong_stop, expected in ((None, -0.01), (-5.0, -5.0)):
        env = GraphNavEnv([scene], goal_classes=GOALS, reward_wrong_stop=wrong_stop)
        env.reset(options={"task": task})
        _, r, term, _, info = env.step(STOP)
        assert term and not info["is_success"] and r == pytest.approx(expected)


def test_collision_leaves_the_agent_in_place(env):
    task, blocked = find_blocked(env)
    obs0, _ = env.reset(options={"task": task})
    obs1, _, term, trunc, info = env.step(blocked)
    assert info["collided"] and not term and not trunc
    assert env._state == task.start
    for k in range(4):
        np.testing.assert_array_equal(obs0[f"view_{k}"], obs1[f"view_{k}"])
    env.step(blocked)
    while True:
        _, _, term, trunc, info = env.step(env.oracle_action())
        if term or trunc:
            break
    assert info["collisions"] == 2 and info["is_success"]
    assert info["spl"] == pytest.approx(info["shortest_path_length"] / (info["shortest_path_length"] + 2))


def test_prev_collision_codes_a_blocked_move_in_prev_action(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, prev_collision=True)
    assert env.observation_space["prev_action"] == gym.spaces.Discrete(15)
    task, blocked = find_blocked(env)
    obs, _ = env.reset(options={"task": task})
    assert obs["prev_action"] == NO_ACTION
    obs, _, _, _, info = env.step(blocked)
    assert info["collided"] and obs["prev_action"] == COLLIDED + blocked
    assert env.observation_space.contains(obs)
    obs, _, _, _, info = env.step(ROTATE_CW)  # a rotation always succeeds
    assert not info["collided"] and obs["prev_action"] == ROTATE_CW
    # without the option the same blocked move reads as the move itself
    plain = GraphNavEnv([scene], goal_classes=GOALS)
    plain.reset(options={"task": task})
    assert plain.step(blocked)[0]["prev_action"] == blocked
    sb3_check_env(env, warn=True)
    with pytest.raises(ValueError, match="prev_collision must be True or False, got 'yes'"):
        GraphNavEnv([scene], goal_classes=GOALS, prev_collision="yes")


def test_forecast_labels_show_the_view_a_random_unblocked_move_leads_to(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, forecast_labels=True)
    plain = GraphNavEnv([scene], goal_classes=GOALS)
    rt = env._runtimes["testhouse"]
    obs, info = env.reset(seed=3)
    plain_obs, plain_info = plain.reset(seed=3)
    assert info["task"] == plain_info["task"]  # the forecast draws leave the task stream as it is
    seen = set()
    rng = np.random.default_rng(0)
    for _ in range(300):
        s = env._state
        action = int(rng.integers(STOP))
        obs, _, term, trunc, info = env.step(action)
        plain_obs, *_, plain_info = plain.step(action)
        a = info["forecast_action"]
        assert 0 <= a < STOP and rt.transitions[s][a] >= 0  # a movement, never a blocked one
        np.testing.assert_array_equal(info["forecast_next_view"], rt.images[rt.transitions[s][a]])
        np.testing.assert_array_equal(info["oracle_next_view"], plain_info["oracle_next_view"])
        assert "forecast_action" not in plain_info
        seen.add(a)
        if term or trunc:
            env.reset()
            plain.reset()
    assert {ROTATE_CCW, ROTATE_CW} <= seen and len(seen) >= 5  # turns too, which the oracle's label hardly ever is
    sb3_check_env(env, warn=True)
    with pytest.raises(ValueError, match="forecast_labels must be True or False, got 1"):
        GraphNavEnv([scene], goal_classes=GOALS, forecast_labels=1)


def test_random_tie_break_draws_a_gt_among_the_shortest_actions(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, oracle_tie_break="random")
    plain = GraphNavEnv([scene], goal_classes=GOALS)
    rt = env._runtimes["testhouse"]
    obs, info = env.reset(seed=4)
    _, plain_info = plain.reset(seed=4)
    assert info["task"] == plain_info["task"]  # the tie draws leave the task stream as it is
    rng = np.random.default_rng(1)
    chosen: dict[int, set[int]] = {}
    for _ in range(600):
        s = env._state
        obs, _, term, trunc, info = env.step(action := int(rng.integers(STOP)))
        _, _, _, _, plain_info = plain.step(action)
        a, mask = info["oracle_action"], info["oracle_shortest_actions"]
        assert mask == plain_info["oracle_shortest_actions"] and mask >> a & 1  # a shortest action, always
        assert plain_info["oracle_action"] == (mask & -mask).bit_length() - 1  # the plain oracle: the lowest id
        nxt = rt.transitions[s][a] if a != STOP else s
        np.testing.assert_array_equal(info["oracle_next_view"], rt.images[nxt])  # the view a^gt leads to
        if bin(mask).count("1") > 1:
            chosen.setdefault(mask, set()).add(a)
        if term or trunc:
            env.reset()
            plain.reset()
    # among tied actions every one is drawn, not the lowest id alone
    assert chosen and sum(len(v) for v in chosen.values()) > len(chosen) * 1.5
    sb3_check_env(env, warn=True)
    with pytest.raises(ValueError, match="oracle_tie_break must be 'lowest', 'random' or 'agent', got 'first'"):
        GraphNavEnv([scene], goal_classes=GOALS, oracle_tie_break="first")


def test_agent_tie_break_takes_the_agents_shortest_action_and_its_real_next_view(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, oracle_tie_break="agent")
    plain = GraphNavEnv([scene], goal_classes=GOALS)
    obs, info = env.reset(seed=4)
    _, plain_info = plain.reset(seed=4)
    assert info["task"] == plain_info["task"]
    rng = np.random.default_rng(2)
    relabelled = kept = 0
    for _ in range(600):
        mask = env._shortest_actions[env._state]
        # mostly a shortest action, now and then any other, so that both cases come up
        ties = [a for a in range(STOP + 1) if mask >> a & 1]
        action = int(rng.choice(ties)) if rng.random() < 0.7 else int(rng.integers(STOP + 1))
        obs, _, term, trunc, info = env.step(action)
        _, _, _, _, plain_info = plain.step(action)
        assert info["oracle_shortest_actions"] == plain_info["oracle_shortest_actions"] == mask
        if mask >> action & 1:
            # the authors' relabelling: the agent's move shortened the path, so it is a^gt and what it saw x^gt_{t+1}
            assert info["oracle_action"] == action
            if action != STOP:
                np.testing.assert_array_equal(info["oracle_next_view"], obs["view_0"])
            relabelled += info["oracle_action"] != plain_info["oracle_action"]
        else:
            assert info["oracle_action"] == plain_info["oracle_action"]
            np.testing.assert_array_equal(info["oracle_next_view"], plain_info["oracle_next_view"])
            kept += 1
        if term or trunc:
            env.reset()
            plain.reset()
    assert relabelled > 20 and kept > 20
    sb3_check_env(env, warn=True)


def test_stop_outside_the_goal_set_fails(env):
    _, info = env.reset(seed=5)
    assert not env.field.goal[info["task"]["start"]]
    _, r, term, trunc, info = env.step(STOP)
    assert term and not trunc
    assert info["is_success"] is False and info["spl"] == 0.0 and info["path_length"] == 1


def test_truncation_at_100_steps(env):
    env.reset(seed=0)
    for t in range(1, 101):
        _, _, term, trunc, info = env.step(ROTATE_CW)
        assert not term
        assert trunc == (t == 100)
    assert info["path_length"] == 100 and info["is_success"] is False


def test_seeded_determinism(scene):
    a, b = GraphNavEnv([scene], goal_classes=GOALS), GraphNavEnv([scene], goal_classes=GOALS)
    for seed in (0, 1, 2):
        (oa, ia), (ob, ib) = a.reset(seed=seed), b.reset(seed=seed)
        assert ia["task"] == ib["task"]
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    tasks_a = [a.reset()[1]["task"] for _ in range(30)]
    tasks_b = [b.reset()[1]["task"] for _ in range(30)]
    assert tasks_a == tasks_b
    assert len({t["start"] for t in tasks_a}) > 10  # and they do vary


def test_task_list_replays_the_same_tasks(scene, tmp_path):
    sampler = GraphNavEnv([scene], goal_classes=GOALS)
    tasks = [NavTask(**sampler.reset(seed=i)[1]["task"]) for i in range(12)]
    path = save_tasks(tasks, tmp_path / "tasks.json", dataset="test")
    assert load_tasks(path) == tasks
    env = GraphNavEnv([scene], goal_classes=GOALS, tasks=path)
    for _ in range(2):  # the list cycles
        for task in tasks:
            _, info = env.reset()
            assert info["task"] == task.to_dict()
    _, info = env.reset(options={"task_index": 3})
    assert info["task"] == tasks[3].to_dict()


def test_known_and_novel_targets(scene):
    goals = {"kitchen": {"known": ["Fridge"], "novel": ["Television"]}}
    known = GraphNavEnv([scene], goal_classes=goals, targets="known")
    novel = GraphNavEnv([scene], goal_classes=goals, targets="novel")
    assert {known.reset(seed=i)[1]["task"]["goal_class"] for i in range(20)} == {"Fridge"}
    assert {novel.reset(seed=i)[1]["task"]["goal_class"] for i in range(20)} == {"Television"}


def test_label_target_mode(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, target_mode="label")
    obs, info = env.reset(seed=0)
    assert obs["target"].shape == (2,) and obs["target"].sum() == 1.0
    assert env.goal_class_names[int(obs["target"].argmax())] == info["task"]["goal_class"]


@pytest.mark.parametrize("action", [7, -1, 2.5, "forward"])
def test_bad_action_is_a_clear_error(env, action):
    env.reset(seed=0)
    with pytest.raises((ValueError, TypeError), match="0..6|action"):
        env.step(action)


def test_step_before_reset_is_a_clear_error(env):
    with pytest.raises(RuntimeError, match="reset"):
        env.step(FORWARD)


def test_class_without_reachable_target_view_is_a_clear_error():
    # the Chair is walled in: no state sees it
    layout = ("....#", ".A..#", ".....", "...##", "...#C")
    scene = make_test_scene(resolution=8, layout=layout)
    env = GraphNavEnv([scene], goal_classes=["Fridge", "Chair"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no target view of class 'Chair'"):
        env.reset(options={"goal_class": "Chair"})
    with pytest.raises(ValueError, match="no scene of split .* has a target view"):
        GraphNavEnv([scene], goal_classes=["Chair"])


def test_unknown_split_is_a_clear_error(scene):
    with pytest.raises(ValueError, match="no scene of split 'test'"):
        GraphNavEnv([scene], split="test")


def test_gymnasium_and_sb3_check_env(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, render_mode="rgb_array")
    gym_check_env(env, skip_render_check=False)
    sb3_check_env(GraphNavEnv([scene], goal_classes=GOALS), warn=True)


def test_registered_ids_make_envs():
    env = gym.make("InfoNav/TestHouse-v0")
    obs, _ = env.reset(seed=0)
    assert obs["view_0"].shape == (64, 64, 3)
    assert isinstance(make_test_env(resolution=32).reset(seed=0)[0]["view_0"], np.ndarray)
    for env_id in ("InfoNav/SynthHouse-v0", "InfoNav/AVD-v0", "InfoNav/THOR-v0"):
        assert env_id in gym.registry


def test_dataset_env_without_data_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="convert the avd dataset"):
        gym.make("InfoNav/AVD-v0", data_dir=tmp_path / "nothing")


def test_dataset_env_reads_converted_scene_caches(tmp_path):
    make_test_scene(resolution=16, name="FloorPlan26", split=None).save(tmp_path / "FloorPlan26")
    env = gym.make("InfoNav/THOR-v0", data_dir=tmp_path, split="test", goal_classes=GOALS)
    _, info = env.reset(seed=0)
    assert info["task"]["scene"] == "FloorPlan26"
    with pytest.raises(ValueError, match="no scene of split 'train'"):
        gym.make("InfoNav/THOR-v0", data_dir=tmp_path, split="train")


def test_scene_categories_restrict_sampling():
    scenes = [make_test_scene(8, name="k", category="kitchen"), make_test_scene(8, name="b", category="bedroom")]
    goals = {c: {"known": ["Fridge"], "novel": []} for c in ("kitchen", "bedroom")}
    env = GraphNavEnv(scenes, goal_classes=goals)
    assert {env.reset(seed=i)[1]["task"]["scene"] for i in range(20)} == {"k", "b"}
    assert env.set_scene_categories(["bedroom"]) == ["b"]
    assert {env.reset(seed=i)[1]["task"]["scene"] for i in range(20)} == {"b"}
    with pytest.raises(ValueError, match="no scene of categories"):
        env.set_scene_categories(["bathroom"])
    env.set_scene_categories(None)
    assert {env.reset(seed=i)[1]["task"]["scene"] for i in range(20)} == {"k", "b"}


def test_shortest_actions_are_every_first_action_of_a_shortest_path(env):
    scene = env.scene_graph("testhouse")
    t = np.asarray(scene.transitions)
    ties = 0
    for task in all_tasks(env)[::7]:
        field = env._runtimes["testhouse"].oracle.field(task.goal_object, task.target_view)
        _, _ = env.reset(options={"task": task})
        _, _, _, _, info = env.step(FORWARD)
        s, bits = task.start, info["oracle_shortest_actions"]
        shortest = [a for a in range(STOP + 1) if bits >> a & 1]
        d = field.action_distance
        # exactly the moves that bring the agent one action closer; the single label is the lowest of them
        assert shortest == [a for a in range(STOP) if t[s, a] >= 0 and d[t[s, a]] == d[s] - 1]
        assert info["oracle_action"] == shortest[0]
        ties += len(shortest) > 1
    assert ties  # ties exist on a grid, which is why the set is a label of its own
    goal_state = int(np.flatnonzero(field.goal)[0])
    assert field.shortest_actions[goal_state] == 1 << STOP


def test_goal_in_views_follows_the_visible_objects_of_each_view(env):
    scene = env.scene_graph("testhouse")
    seen = 0
    for task in all_tasks(env)[::11]:
        env.reset(options={"task": task})
        views = np.asarray(scene.views)[task.start]
        _, _, _, _, info = env.step(ROTATE_CW)
        expected = sum(1 << k for k in range(4) if task.goal_object in scene.visible_objects(int(views[k])))
        assert info["goal_in_views"] == expected
        seen += expected > 0
    assert seen


def test_goal_set_in_views_says_where_a_stop_facing_each_view_succeeds(env):
    scene = env.scene_graph("testhouse")
    views = np.asarray(scene.views)
    near = 0
    for task in all_tasks(env)[::5]:
        field = env._runtimes["testhouse"].oracle.field(task.goal_object, task.target_view)
        expected = (field.goal[views].astype(int) << np.arange(4)).sum(axis=1)
        assert np.array_equal(field.goal_views, expected) and np.array_equal(field.goal_views & 1, field.goal)
        # the oracle's path ends facing the goal: the info of its stop has bit 0, of the step before it the state then
        env.reset(options={"task": task})
        s, info = task.start, None
        while True:
            a = int(field.oracle_action[s])
            _, _, terminated, _, info = env.step(a)
            assert info["goal_set_in_views"] == expected[s]
            near += expected[s] > 0 and not field.goal[s]  # facing away from a goal place, a turn short of it
            if terminated:
                break
            s = int(scene.transitions[s, a])
        assert info["goal_set_in_views"] & 1 and info["is_success"]
    assert near


def test_label_distance_leads_the_labels_to_the_target_views_place_and_keeps_the_goal_set(scene):
    env = GraphNavEnv([scene], goal_classes=GOALS, label_distance=0.0)
    plain = GraphNavEnv([scene], goal_classes=GOALS)
    loc = np.asarray(scene.location)
    longer = early = 0
    for task in all_tasks(plain)[::7]:
        field = plain._runtimes["testhouse"].oracle.field(task.goal_object, task.target_view)
        env.reset(options={"task": task})
        steps, info = 0, {}
        while True:  # follow the labels: they stop only at the target view's place
            a = env.oracle_action()
            state = env._state
            _, _, terminated, truncated, info = env.step(a)
            assert info["oracle_action"] == a and info["oracle_shortest_actions"] & (1 << a)
            assert info["goal_set_in_views"] == field.goal_views[state]  # the goal set's, not the labels'
            steps += 1
            if terminated or truncated:
                break
        assert terminated and info["is_success"] and loc[state] == loc[task.target_view]
        longer += steps > field.action_distance[task.start] + 1
        # a stop inside the goal set but short of the label set still succeeds
        inner = env._runtimes["testhouse"].oracle.field(task.goal_object, task.target_view, 0.0)
        edge = np.flatnonzero(field.goal & ~inner.goal)
        if len(edge):
            inside = NavTask("testhouse", int(edge[0]), task.goal_object, task.goal_class, task.target_view)
            env.reset(options={"task": inside})
            assert env.oracle_action() != STOP
            for _ in range(4):  # a full turn: back in the same state, past Eq. 1's first step
                env.step(ROTATE_CW)
            _, reward, terminated, _, info = env.step(STOP)
            assert terminated and info["is_success"] and reward == env.reward_success
            early += 1
    assert longer and early


@pytest.mark.parametrize("bad", [-0.1, 5.0, "near", True])
def test_label_distance_outside_the_goal_set_is_refused(scene, bad):
    with pytest.raises(ValueError, match="label_distance"):
        GraphNavEnv([scene], goal_classes=GOALS, label_distance=bad)


SUBPROC_BY_ID = """\
import sb3_infonav
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
env = make_vec_env({env_id!r}, n_envs=2, seed=0, env_kwargs=dict(resolution=16), vec_env_cls=SubprocVecEnv)
env.reset()
env.step([0, 1])
env.close()
print("stepped")
"""


@pytest.mark.parametrize("env_id", ["InfoNav/TestHouse-v0", "sb3_infonav:InfoNav/TestHouse-v0"])
def test_subproc_workers_find_the_env_ids_when_the_main_module_does_not_import_the_package(env_id):
    # python -c (as pytest or a Jupyter kernel): the forkserver has no main module to preload, and its workers
    # unpickle only SB3's env factory; the package itself must be among the modules they preload
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", SUBPROC_BY_ID.format(env_id=env_id)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0 and "stepped" in proc.stdout, proc.stderr[-2000:]


ENVS_ALONE = """\
import sys
import gymnasium as gym
import sb3_infonav
env = gym.make("InfoNav/TestHouse-v0", resolution=16)
env.reset(seed=0)
env.step(0)
print("loaded", sorted(m for m in ("torch", "stable_baselines3") if m in sys.modules))
print("lazy", sb3_infonav.InfoNavA2C.__name__, "torch" in sys.modules)
"""


def test_the_envs_alone_import_neither_torch_nor_sb3():
    # SubprocVecEnv workers and gym.make scripts start without the learning side; it loads on first use
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", ENVS_ALONE], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "loaded []" in proc.stdout and "lazy InfoNavA2C True" in proc.stdout, proc.stdout
