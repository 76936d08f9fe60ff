"""The PettingZoo ``MAVSNParallelEnv``: API and seed tests, Done agents, the three sharing modes,
action semantics of both action modes, the reward, the RGB observation and bad input."""

from __future__ import annotations

import importlib.resources
from collections import deque
from typing import Any

import cv2
import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import sb3_mavsn
from sb3_mavsn.comm.area import receivers
from sb3_mavsn.comm.bandwidth import FOUND_EVENT_BYTES, BandwidthMeter
from sb3_mavsn.envs.parallel import MAVSNParallelEnv
from sb3_mavsn.envs.spaces import EXPLORED_CHANNEL, TARGET_CHANNEL
from sb3_mavsn.scenes import Scene, load_scene, load_task_set
from sb3_mavsn.sim.navgrid import GRID_SIZE, YAW_STEP, grid_to_world, reachable_mask
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, NUM_ACTIONS, Action, Pose, Simulator

ENV_ID = "MAVSN-v0"
A = Action
SEMANTIC = TARGET_CHANNEL  # K classes, occupied, explored; the last 2 map channels are key objects
EXPLORED = EXPLORED_CHANNEL
AUTOENCODER = importlib.resources.files("sb3_mavsn").joinpath("comm", "weights", "autoencoder.pt")


def make(num_agents: int = 3, **options: Any) -> MAVSNParallelEnv:
    options.setdefault("codec", "raw")
    return sb3_mavsn.parallel_env(ENV_ID, num_agents=num_agents, **options)


def step_all(env: MAVSNParallelEnv, *actions: int) -> tuple[dict, dict, dict, dict, dict]:
    return env.step({agent: int(a) for agent, a in zip(env.possible_agents, actions, strict=True)})


def world(scene: Scene, pose: Pose) -> tuple[float, float]:
    x, z = grid_to_world(scene.bounds, pose.gx, pose.gz)
    return float(x), float(z)


# --------------------------------------------------------------------------- PettingZoo tests
@pytest.mark.parametrize("num_agents", [1, 3])
@pytest.mark.parametrize("action_mode", ["subgoal", "primitive"])
def test_parallel_api(num_agents: int, action_mode: str) -> None:
    env = make(num_agents, action_mode=action_mode, max_steps=60)
    parallel_api_test(env, num_cycles=20)
    assert env.possible_agents == [f"agent_{i}" for i in range(num_agents)]


@pytest.mark.parametrize("num_agents", [1, 3])
def test_parallel_seed(num_agents: int) -> None:
    parallel_seed_test(lambda: make(num_agents, max_steps=40), num_cycles=20)


def test_parallel_api_with_the_autoencoder_codec() -> None:
    assert AUTOENCODER.is_file()
    env = sb3_mavsn.parallel_env(ENV_ID, num_agents=3, max_steps=60, codec="autoencoder")
    parallel_api_test(env, num_cycles=10)


def test_the_autoencoder_codec_runs_through_communication_rounds() -> None:
    env = sb3_mavsn.parallel_env(ENV_ID, num_agents=3, action_mode="primitive", codec="autoencoder")
    sent = 0
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(4):
            _, _, _, _, infos = step_all(env, A.ROTATE_RIGHT, A.ROTATE_RIGHT, A.MOVE_AHEAD)
            sent += sum(info["bytes_sent"] for info in infos.values())
    assert sent > 0


def test_reset_seed_picks_the_task_and_task_index_overrides_it() -> None:
    env = make(2)
    env.reset(seed=4)
    first = env.task
    env.reset(seed=4)
    assert env.task == first
    _, infos = env.reset(seed=4, options={"task_index": 7})
    task = load_task_set("rooms", "train", "known")[7]
    assert env.task == task
    assert infos["agent_0"]["scene"] == task.scene
    assert [infos[a]["pose"] for a in env.agents] == list(task.starts[:2])


# --------------------------------------------------------------------------- Done agents
def test_a_done_agent_stays_in_agents_frozen_with_zero_reward() -> None:
    env = make(3, action_mode="primitive", sharing="none", step_penalty=0.05)
    env.reset(options={"task_index": 2})
    obs, rewards, terms, truncs, infos = step_all(env, A.DONE, A.ROTATE_RIGHT, A.ROTATE_LEFT)
    assert rewards["agent_0"] == pytest.approx(-0.05)  # the Done itself is a step
    assert infos["agent_0"]["done"] and not infos["agent_1"]["done"]
    frozen_pose, frozen_steps, frozen_obs = infos["agent_0"]["pose"], infos["agent_0"]["steps"], obs["agent_0"]
    for actions in [(A.MOVE_AHEAD, A.MOVE_AHEAD, A.ROTATE_RIGHT), (A.ROTATE_RIGHT, A.LOOK_DOWN, A.MOVE_AHEAD)] * 2:
        obs, rewards, terms, truncs, infos = step_all(env, *actions)
        assert env.agents == env.possible_agents
        assert not any(terms.values()) and not any(truncs.values())
        assert infos["agent_0"]["pose"] == frozen_pose
        assert infos["agent_0"]["steps"] == frozen_steps
        assert infos["agent_0"]["done"]
        assert rewards["agent_0"] == 0.0  # no step penalty either
        for key in ("pose", "last_action", "map", "targets"):
            assert np.array_equal(obs["agent_0"][key], frozen_obs[key])
    assert obs["agent_0"]["last_action"].argmax() == A.DONE
    assert infos["agent_1"]["steps"] == frozen_steps + 4
    # The episode ends (terminated, not truncated, no success) once every agent is Done.
    _, rewards, terms, truncs, infos = step_all(env, A.DONE, A.DONE, A.DONE)
    assert all(terms.values()) and not any(truncs.values())
    assert env.agents == []
    assert rewards["agent_0"] == 0.0
    assert not infos["agent_1"]["success"]
    with pytest.raises(RuntimeError, match="reset"):
        step_all(env, A.DONE, A.DONE, A.DONE)


def test_found_and_success_rewards_go_to_the_finder_and_to_everyone() -> None:
    plain = make(3, sharing="none")
    bonus = make(3, sharing="none", success_reward=1.0, found_reward=0.5)
    plain.reset(options={"task_index": 0})
    bonus.reset(options={"task_index": 0})
    cell = target_cell(plain)
    found_at = None
    for k in range(20):
        _, r0, terms, _, infos = step_all(plain, cell, cell, cell)
        _, r1, _, _, _ = step_all(bonus, cell, cell, cell)
        extra = {a: r1[a] - r0[a] for a in plain.possible_agents}
        if found_at is None and infos["agent_0"]["found_by"]:
            found_at = k
            finder = plain.possible_agents[next(iter(infos["agent_0"]["found_by"].values()))]
            expected = {a: 0.5 if a == finder else 0.0 for a in plain.possible_agents}
        else:
            expected = dict.fromkeys(plain.possible_agents, 0.0)
        if all(terms.values()):
            expected = {a: v + 1.0 for a, v in expected.items()}
        assert extra == pytest.approx(expected)
        if all(terms.values()):
            break
    assert found_at is not None, "the planner should find the target next to its sub-goal"
    assert all(terms.values())
    assert infos["agent_0"]["success"]
    assert set(infos["agent_0"]["found_by"]) == set(plain.task.targets)


def target_cell(env: MAVSNParallelEnv) -> int:
    """The sub-goal action of the cell holding the centre of the task's first target."""
    assert env.task is not None
    scene = load_scene(env.config.family, env.task.scene)
    obj = next(o for o in scene.objects if o.category == env.task.targets[0])
    fx0, fz0, fx1, fz1 = obj.footprint
    u = int(((fx0 + fx1) / 2 - scene.bounds[0]) / 0.5)
    v = int(((fz0 + fz1) / 2 - scene.bounds[1]) / 0.5)
    return u * env.config.grid + v


# --------------------------------------------------------------------------- sharing modes
def _run_sharing(sharing: str, actions: list[tuple[int, int, int]], task_index: int = 0) -> tuple[dict, dict]:
    env = make(3, action_mode="primitive", sharing=sharing)
    obs, infos = env.reset(options={"task_index": task_index})
    for act in actions:
        obs, _, _, _, infos = step_all(env, *act)
    return obs, infos


WALK = [(A.ROTATE_RIGHT, A.MOVE_AHEAD, A.ROTATE_LEFT), (A.MOVE_AHEAD, A.ROTATE_RIGHT, A.MOVE_AHEAD)] * 2


def test_central_gives_every_agent_the_union_of_what_each_saw() -> None:
    none_obs, _ = _run_sharing("none", WALK)
    central_obs, central_infos = _run_sharing("central", WALK)
    maps = [central_obs[a]["map"] for a in sorted(central_obs)]
    for m in maps[1:]:
        assert np.array_equal(m, maps[0])
    own = [none_obs[a]["map"][:SEMANTIC] for a in sorted(none_obs)]
    # Without sharing every agent only has its own map, and the three differ ...
    assert not np.array_equal(own[0], own[1]) or not np.array_equal(own[1], own[2])
    # ... and the central map is exactly their element-wise max (maps merge by max).
    assert np.array_equal(maps[0][:SEMANTIC], np.maximum.reduce(own))
    # Central sharing is not communication: no bytes are counted.
    assert all(info["bytes_sent"] == info["bytes_received"] == 0 for info in central_infos.values())
    # Everything but the map (pose, last action, targets) stays per-agent.
    assert not np.array_equal(central_obs["agent_0"]["pose"], central_obs["agent_1"]["pose"])


def _comm_rounds(env: MAVSNParallelEnv, infos: dict) -> list[list[int]]:
    assert env.task is not None
    scene = load_scene(env.config.family, env.task.scene)
    poses = [infos[a]["pose"] for a in env.possible_agents]
    positions = np.array([world(scene, p) for p in poses])
    yaws = np.array([p.yaw for p in poses], dtype=np.float64)
    return [receivers(positions, yaws, a) for a in range(len(poses))]


def test_comm_counts_map_bytes_only_to_agents_inside_the_senders_area() -> None:
    env = make(3, action_mode="primitive", sharing="comm")
    message = SEMANTIC * (round(8.0 / 0.05) ** 2)  # raw codec: the own 5 cm map, uint8
    seen_some = seen_none = False
    for task_index in range(12):
        _, infos = env.reset(options={"task_index": task_index})
        heard = _comm_rounds(env, infos)
        for a, agent in enumerate(env.possible_agents):
            assert infos[agent]["bytes_sent"] == message * len(heard[a])
            senders = sum(a in r for r in heard)
            assert infos[agent]["bytes_received"] == message * senders
        seen_some |= any(heard)
        seen_none |= not any(heard)
        if seen_some and seen_none:
            break
    assert seen_some and seen_none, "expected tasks both with and without an agent in another's area"


def test_the_env_byte_counts_equal_a_bandwidth_meter_fed_with_every_round_and_found_event() -> None:
    """An independent meter, fed from the poses and the found categories in the infos alone."""
    env = make(3, sharing="comm")
    message = SEMANTIC * (round(8.0 / 0.05) ** 2)
    _, infos = env.reset(options={"task_index": 3})
    meter = BandwidthMeter(3, message, message)
    found: set[str] = set()

    def feed(infos: dict) -> None:
        """A decision's found events (during its primitive steps), then the round that ends it."""
        by = infos["agent_0"]["found_by"]
        for target in sorted(set(by) - found):
            meter.found_event(by[target])
            found.add(target)
        for a, heard_by in enumerate(_comm_rounds(env, infos)):
            meter.map_round(a, heard_by)

    feed(infos)
    for _ in range(40):
        _, _, terms, truncs, infos = env.step({agent: env.teacher_subgoal(agent) for agent in env.agents})
        feed(infos)
        for a, agent in enumerate(env.possible_agents):
            assert infos[agent]["bytes_sent"] == meter.sent_bytes[a]
            assert infos[agent]["bytes_received"] == meter.received_bytes[a]
        if all(terms.values()) or all(truncs.values()):
            break
    assert found and meter.found_bytes > 0 and meter.total_bytes > meter.found_bytes


def test_comm_merges_a_senders_map_into_its_receivers_only() -> None:
    env = make(3, action_mode="primitive", sharing="comm")
    alone = make(3, action_mode="primitive", sharing="none")
    for task_index in range(12):
        obs, infos = env.reset(options={"task_index": task_index})
        own, _ = alone.reset(options={"task_index": task_index})
        heard = _comm_rounds(env, infos)
        silent = [b for b in range(3) if not any(b in r for r in heard)]
        if any(heard) and silent:
            break
    else:
        pytest.fail("no task with one sender and one silent agent among the first 12")
    for b, agent in enumerate(env.possible_agents):
        mine = own[agent]["map"][:SEMANTIC]
        assert np.all(obs[agent]["map"][:SEMANTIC] >= mine)  # never less than what it saw itself
        senders = [a for a, r in enumerate(heard) if b in r]
        if not senders:
            assert np.array_equal(obs[agent]["map"], own[agent]["map"])
        for a in senders:
            assert np.all(obs[agent]["map"][:SEMANTIC] >= own[env.possible_agents[a]]["map"][:SEMANTIC])


def test_none_sends_no_map_bytes_but_found_events_cost_two_bytes_each() -> None:
    env = make(3, sharing="none")
    _, infos = env.reset(options={"task_index": 0})
    assert all(info["bytes_sent"] == info["bytes_received"] == 0 for info in infos.values())
    cell = target_cell(env)
    for _ in range(10):
        obs, _, _, _, infos = step_all(env, cell, cell, cell)
        if infos["agent_0"]["found_by"]:
            break
    found_by = infos["agent_0"]["found_by"]
    assert found_by, "the planner should find the target next to its sub-goal"
    for a, agent in enumerate(env.possible_agents):
        found = sum(1 for finder in found_by.values() if finder == a)
        others = len(found_by) - found
        assert infos[agent]["bytes_sent"] == FOUND_EVENT_BYTES * found * 2  # to both other agents
        assert infos[agent]["bytes_received"] == FOUND_EVENT_BYTES * others
    # Every agent learns of the find: its targets vector drops the found category.
    for agent in env.possible_agents:
        assert obs[agent]["targets"].sum() == len(env.task.targets) - len(found_by)


# --------------------------------------------------------------------------- primitive actions
def test_primitive_action_ids_are_the_action_enum() -> None:
    env = make(1, action_mode="primitive")
    assert env.action_space("agent_0") == gymnasium.spaces.Discrete(NUM_ACTIONS)
    assert [a.name for a in Action] == [
        "MOVE_AHEAD", "ROTATE_RIGHT", "ROTATE_LEFT", "LOOK_UP", "LOOK_DOWN", "FOUND", "DONE"
    ]  # fmt: skip


def test_primitive_steps_move_agents_exactly_like_the_simulator() -> None:
    env = make(3, action_mode="primitive", sharing="none")
    _, infos = env.reset(options={"task_index": 5})
    task = env.task
    assert task is not None
    sim = Simulator(load_scene("rooms", task.scene), 3, 32, 32)
    sim.reset(task.starts, task.targets)
    rng = np.random.default_rng(1)
    moved = turned = 0
    for _ in range(15):
        acts = [int(a) for a in rng.choice([A.MOVE_AHEAD, A.MOVE_AHEAD, A.ROTATE_RIGHT, A.LOOK_DOWN, A.LOOK_UP], 3)]
        before = [infos[a]["pose"] for a in env.possible_agents]
        obs, _, _, _, infos = step_all(env, *acts)
        sim.step(acts)
        after = [infos[a]["pose"] for a in env.possible_agents]
        assert tuple(after) == sim.poses
        for act, p, q, agent in zip(acts, before, after, env.possible_agents, strict=True):
            assert obs[agent]["last_action"].argmax() == act and obs[agent]["last_action"].sum() == 1
            if act == A.MOVE_AHEAD and q != p:
                dx, dz = YAW_STEP[p.yaw]
                assert (q.gx, q.gz, q.yaw, q.horizon) == (p.gx + dx, p.gz + dz, p.yaw, p.horizon)
                moved += 1
            elif act == A.ROTATE_RIGHT:
                assert (q.gx, q.gz, q.yaw) == (p.gx, p.gz, (p.yaw + 90) % 360)
                turned += 1
            elif act == A.LOOK_DOWN:
                assert q.horizon == min(p.horizon + 30, 60) and q.yaw == p.yaw
            elif act == A.LOOK_UP:
                assert q.horizon == max(p.horizon - 30, -30)
            # The pose features follow the pose.
            yaw = np.deg2rad(q.yaw)
            assert obs[agent]["pose"][2:] == pytest.approx([np.sin(yaw), np.cos(yaw), q.horizon / 60], abs=1e-6)
    assert moved > 0 and turned > 0
    assert [infos[a]["episode_steps"] for a in env.possible_agents] == [15, 15, 15]


# --------------------------------------------------------------------------- sub-goal actions
def test_subgoal_steps_run_at_most_macro_steps_and_end_by_truncation() -> None:
    env = make(2, macro_steps=3, max_steps=10)
    _, infos = env.reset(seed=0)
    last = 0
    deltas = []
    rng = np.random.default_rng(0)
    for _ in range(20):
        acts = rng.integers(env.config.grid**2, size=2)
        _, _, terms, truncs, infos = step_all(env, *acts)
        steps = infos["agent_0"]["episode_steps"]
        deltas.append(steps - last)
        last = steps
        if any(truncs.values()) or any(terms.values()):
            break
    assert all(1 <= d <= 3 for d in deltas), deltas
    assert all(truncs.values()) and not any(terms.values())
    assert last == 10
    assert env.agents == []


@pytest.mark.parametrize("task_index", [3, 8])
def test_subgoal_action_a_is_cell_a_div_g_along_x_and_a_mod_g_along_z(task_index: int) -> None:
    env = make(1, sharing="none")
    _, infos = env.reset(options={"task_index": task_index})
    G = env.config.grid
    scene = load_scene("rooms", env.task.scene)
    x0, z0, x1, _ = scene.bounds
    start = np.array(world(scene, infos["agent_0"]["pose"]))
    # The cell farthest along x from the start in the start's row of z (inside the scene).
    u = 0 if start[0] > (x0 + x1) / 2 else int((x1 - x0) // 0.5) - 1
    v = int((start[1] - z0) // 0.5)
    goal = np.array([x0 + (u + 0.5) * 0.5, z0 + (v + 0.5) * 0.5])
    swapped = np.array([x0 + (v + 0.5) * 0.5, z0 + (u + 0.5) * 0.5])
    for _ in range(4):
        _, _, _, _, infos = env.step({"agent_0": u * G + v})
    end = np.array(world(scene, infos["agent_0"]["pose"]))
    assert np.linalg.norm(end - goal) < np.linalg.norm(start - goal) - 1.0
    assert np.linalg.norm(end - goal) < np.linalg.norm(end - swapped)


# --------------------------------------------------------------------------- reward
def _gap(footprint: tuple[float, float, float, float], px: np.ndarray, pz: np.ndarray) -> np.ndarray:
    """Horizontal distance from points to a footprint (0 inside), computed independently of the env."""
    x0, z0, x1, z1 = footprint
    return np.hypot(np.clip(px, x0, x1) - px, np.clip(pz, z0, z1) - pz)


def _near_mask(scene: Scene, free: np.ndarray, targets: tuple[str, ...]) -> np.ndarray:
    nx, nz = free.shape
    px, pz = grid_to_world(scene.bounds, np.arange(nx)[:, None], np.arange(nz)[None, :])
    near = np.zeros(free.shape, dtype=bool)
    for obj in scene.objects:
        if obj.category in targets:
            near |= _gap(obj.footprint, px, pz) < FOUND_DISTANCE
    return near & free


def _bfs_metres(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    dist = np.full(free.shape, -1, dtype=np.int64)
    queue = deque(zip(*np.nonzero(sources), strict=True))
    for p in queue:
        dist[p] = 0
    while queue:
        gx, gz = queue.popleft()
        for dx, dz in YAW_STEP.values():
            q = (gx + dx, gz + dz)
            if 0 <= q[0] < free.shape[0] and 0 <= q[1] < free.shape[1] and free[q] and dist[q] < 0:
                dist[q] = dist[gx, gz] + 1
                queue.append(q)
    return dist * GRID_SIZE


def test_primitive_reward_is_alpha_times_the_drop_in_geodesic_target_distance() -> None:
    env = make(1, action_mode="primitive", prior=False, alpha=0.7, beta=0.3)
    _, infos = env.reset(options={"task_index": 6})
    task = env.task
    scene = load_scene("rooms", task.scene)
    free = reachable_mask(scene)
    dist = _bfs_metres(free, _near_mask(scene, free, task.targets))
    pose = infos["agent_0"]["pose"]
    assert dist[pose.gx, pose.gz] > 0
    changed = 0
    rng = np.random.default_rng(2)
    for _ in range(20):
        act = int(rng.choice([A.MOVE_AHEAD, A.MOVE_AHEAD, A.MOVE_AHEAD, A.ROTATE_RIGHT, A.ROTATE_LEFT, A.LOOK_UP]))
        _, rewards, _, _, infos = env.step({"agent_0": act})
        new = infos["agent_0"]["pose"]
        expected = 0.7 * (dist[pose.gx, pose.gz] - dist[new.gx, new.gz])
        assert rewards["agent_0"] == pytest.approx(expected, abs=1e-9)
        changed += (new.gx, new.gz) != (pose.gx, pose.gz)
        pose = new
    assert changed >= 4


def _centre_cell(scene: Scene, footprint: tuple[float, float, float, float]) -> tuple[int, int]:
    """The 0.5 m sub-goal cell holding a footprint's centre."""
    x0, z0, x1, z1 = footprint
    return int(((x0 + x1) / 2 - scene.bounds[0]) / 0.5), int(((z0 + z1) / 2 - scene.bounds[1]) / 0.5)


@pytest.mark.parametrize("task_index", [3, 6, 40])
def test_teacher_subgoal_is_the_centre_cell_of_a_target_instance_near_the_first_reachable_near_point(
    task_index: int,
) -> None:
    env = make(2)
    _, infos = env.reset(options={"task_index": task_index})
    scene = load_scene("rooms", env.task.scene)
    free = reachable_mask(scene)
    near = _near_mask(scene, free, env.task.targets)
    for agent in env.possible_agents:
        pose = infos[agent]["pose"]
        start = np.zeros(free.shape, dtype=bool)
        start[pose.gx, pose.gz] = True
        walk = _bfs_metres(free, start)
        first = np.argwhere(near & (walk == walk[near & (walk >= 0)].min()))
        cell = divmod(env.teacher_subgoal(agent), env.config.grid)
        chosen = [
            o for o in scene.objects if o.category in env.task.targets and _centre_cell(scene, o.footprint) == cell
        ]
        assert chosen, cell
        px, pz = grid_to_world(scene.bounds, first[:, 0], first[:, 1])
        gaps = [_gap(o.footprint, px, pz).min() for o in chosen]
        assert min(gaps) < FOUND_DISTANCE


def test_following_the_noise_free_teacher_is_much_faster_than_random_subgoals() -> None:
    env = make(2)
    rng = np.random.default_rng(0)
    teacher_steps, random_steps = [], []
    for task_index in range(0, 60, 6):
        for steps, choose in (
            (teacher_steps, env.teacher_subgoal),
            (random_steps, lambda _: int(rng.integers(env.config.grid**2))),
        ):
            env.reset(options={"task_index": task_index})
            while env.agents:
                _, _, _, _, infos = env.step({agent: choose(agent) for agent in env.agents})
            steps.append(infos["agent_0"]["episode_steps"] if infos["agent_0"]["success"] else env.config.max_steps)
    assert sum(teacher_steps) < 0.5 * sum(random_steps), (teacher_steps, random_steps)
    assert max(teacher_steps) < env.config.max_steps  # every task solved


def test_teacher_subgoal_needs_a_reset_and_a_known_agent() -> None:
    env = make(1)
    with pytest.raises(ValueError, match="after reset"):
        env.teacher_subgoal("agent_0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'agent_7'"):
        env.teacher_subgoal("agent_7")


def test_without_the_prior_beta_has_no_effect_and_with_it_beta_matters() -> None:
    walk = [A.MOVE_AHEAD, A.MOVE_AHEAD, A.ROTATE_RIGHT, A.MOVE_AHEAD, A.MOVE_AHEAD, A.ROTATE_LEFT, A.MOVE_AHEAD]

    def rewards(**options: Any) -> list[list[float]]:
        env = make(1, action_mode="primitive", **options)
        out = []
        for task_index in range(6):
            env.reset(options={"task_index": task_index})
            out.append([env.step({"agent_0": int(a)})[1]["agent_0"] for a in walk])
        return out

    assert rewards(prior=False, beta=0.3) == rewards(prior=False, beta=5.0)
    ko_only = rewards(prior=True, alpha=0.0, beta=1.0)
    assert any(r != 0.0 for episode in ko_only for r in episode)


# --------------------------------------------------------------------------- observations, render
def test_rgb_observation_is_channel_first_uint8() -> None:
    env = make(2, observation="rgb", resolution=40, action_mode="primitive")
    space = env.observation_space("agent_0")
    assert set(space.spaces) == {"rgb", "last_action", "targets"}
    assert space["rgb"].shape == (3, 40, 40) and space["rgb"].dtype == np.uint8
    obs, _ = env.reset(seed=0)
    assert space.contains(obs["agent_0"])
    assert obs["agent_0"]["rgb"].shape == (3, 40, 40) and obs["agent_0"]["rgb"].dtype == np.uint8
    obs2, *_ = step_all(env, A.ROTATE_RIGHT, A.LOOK_DOWN)
    assert not np.array_equal(obs["agent_0"]["rgb"], obs2["agent_0"]["rgb"])
    # The observation is the agent's own camera: not the other agent's.
    assert not np.array_equal(obs2["agent_0"]["rgb"], obs2["agent_1"]["rgb"])


def test_multi_agent_render_puts_every_egocentric_view_below_the_top_view() -> None:
    env = make(3, observation="rgb", resolution=32, render_mode="rgb_array", action_mode="primitive")
    obs, _ = env.reset(seed=2)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    H, W, _ = frame.shape
    strip = np.concatenate([obs[a]["rgb"].transpose(1, 2, 0) for a in env.possible_agents], axis=1)
    strip_h = round(32 * W / (3 * 32))
    bottom = cv2.resize(frame[H - strip_h :], (3 * 32, 32), interpolation=cv2.INTER_AREA)
    assert np.abs(bottom.astype(int) - strip.astype(int)).mean() < 5
    assert strip_h < H


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"num_agents": 0}, "num_agents"),
        ({"num_agents": 6}, "num_agents"),
        ({"family": "castles"}, "castles"),
        ({"colour": "red"}, "colour"),
        ({"action_mode": "x"}, "action_mode"),
        ({"sharing": "y"}, "sharing"),
        ({"observation": "depth"}, "observation"),
        ({"codec": "zip"}, "codec"),
        ({"max_steps": 0}, "max_steps"),
        ({"prior": "yes"}, "prior"),
        ({"objects": "unknown"}, "unknown"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_options_raise_value_error_naming_them(options: dict, named: str) -> None:
    num_agents = options.pop("num_agents", 1)
    with pytest.raises(ValueError, match=named):
        sb3_mavsn.parallel_env(ENV_ID, num_agents=num_agents, **options)


def test_unknown_env_id_raises() -> None:
    with pytest.raises(ValueError, match="MAVSN-v9"):
        sb3_mavsn.parallel_env("MAVSN-v9")


@pytest.mark.parametrize("action", [256, -1, 1.0, True, "3"])
def test_an_out_of_range_action_raises_naming_it(action: Any) -> None:
    env = make(2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="agent_1"):
        env.step({"agent_0": 0, "agent_1": action})


def test_a_missing_agent_action_raises_naming_the_agent() -> None:
    env = make(3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="agent_2"):
        env.step({"agent_0": 0, "agent_1": 0})


@pytest.mark.parametrize("index", [-1, 7900, 10**6])
def test_task_index_out_of_range_raises(index: int) -> None:
    env = make(1)
    assert env.num_tasks == 7900
    with pytest.raises(ValueError, match="task_index"):
        env.reset(options={"task_index": index})


def test_step_before_reset_says_so_and_step_after_the_end_says_the_episode_ended() -> None:
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        make(1).step({"agent_0": 0})
    env = make(1, max_steps=1, action_mode="primitive")
    env.reset(seed=0)
    env.step({"agent_0": int(A.ROTATE_RIGHT)})
    assert env.agents == []
    with pytest.raises(RuntimeError, match=r"^the episode has ended; call reset\(\)"):
        env.step({"agent_0": int(A.ROTATE_RIGHT)})


@pytest.mark.parametrize(
    ("actions", "error", "named"),
    [
        ({"agent_0": 0, "agent_1": 0, "agent_9": None}, ValueError, r"unknown agent\(s\) \['agent_9'\]"),
        ({"agent_0": 0, "agent_1": 0, 0: 1}, ValueError, r"unknown agent\(s\) \[0\]"),
        ([0, 0], TypeError, r"actions is a list \(\[0, 0\]\); expected a dict"),
        (np.array([0, 0]), TypeError, "actions is a ndarray"),
        (None, TypeError, "actions is a NoneType"),
        ({"agent_0": 0, "agent_1": np.array([1])}, ValueError, r"action array\(\[1\]\) of agent_1"),
        ({"agent_0": 0, "agent_1": np.array(1.0)}, ValueError, "of agent_1 is outside Discrete"),
    ],
)
def test_step_rejects_a_non_dict_unknown_agents_and_non_integer_arrays(
    actions: Any, error: type[Exception], named: str
) -> None:
    env = make(2)
    env.reset(seed=0)
    with pytest.raises(error, match=named):
        env.step(actions)
    assert env.agents == ["agent_0", "agent_1"]
    env.step({"agent_0": 0, "agent_1": np.int64(1)})  # the env is still usable


def test_gymnasium_ids_are_single_agent() -> None:
    with pytest.raises(ValueError, match="num_agents"):
        gymnasium.make(ENV_ID, num_agents=3)


def test_non_numeric_reward_weights_raise_at_construction() -> None:
    with pytest.raises(ValueError, match="alpha"):
        make(1, alpha="x")


def test_a_zero_dimensional_array_action_is_accepted() -> None:
    env = make(1, action_mode="primitive")
    env.reset(seed=0)
    action = np.array(int(A.ROTATE_RIGHT))
    assert env.action_space("agent_0").contains(action)
    _, _, _, _, infos = env.step({"agent_0": action})
    assert infos["agent_0"]["pose"].yaw == (env.task.starts[0].yaw + 90) % 360


def test_rgb_observations_carry_the_pose_with_subgoal_actions_only() -> None:
    """A sub-goal is a grid cell: an RGB sub-goal policy (the paper's w/o SemMap.) needs to know where it is."""
    env = make(2, observation="rgb", resolution=32)
    assert set(env.observation_space("agent_0").spaces) == {"rgb", "pose", "last_action", "targets"}
    obs, _ = env.reset(seed=3)
    mapped = make(2, resolution=32)
    expected, _ = mapped.reset(seed=3)
    assert all(np.array_equal(obs[a]["pose"], expected[a]["pose"]) for a in env.possible_agents)
    assert env.observation_space("agent_0").contains(obs["agent_0"])
    primitive = make(2, observation="rgb", resolution=32, action_mode="primitive")
    assert "pose" not in primitive.observation_space("agent_0").spaces
