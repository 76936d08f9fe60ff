"""The env's opt-in episode trace (``enable_trace``): it changes nothing the env returns, and it
records what ground truth and the agent's own labels showed before every primitive step."""

from __future__ import annotations

import pickle

import numpy as np

import sb3_mavsn
from sb3_mavsn.envs.parallel import MAVSNParallelEnv
from sb3_mavsn.envs.trace import moves_back, walked_cells
from sb3_mavsn.perception.segmenters import Segmenter
from sb3_mavsn.sim.render import View
from sb3_mavsn.sim.simulator import Action
from sb3_mavsn.world.labels import category_label
from sb3_mavsn.world.pose import Pose


def make(action_mode: str, traced: bool) -> MAVSNParallelEnv:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=3, action_mode=action_mode, codec="raw", max_steps=30)
    if traced:
        env.enable_trace()
    return env


def play(env: MAVSNParallelEnv, seed: int) -> list[bytes]:
    """Every output of one episode with seeded random actions, pickled step by step."""
    rng = np.random.default_rng(seed)
    outputs = [pickle.dumps(env.reset(seed=seed))]
    while env.agents:
        actions = {agent: int(rng.integers(env.action_space(agent).n)) for agent in env.agents}
        outputs.append(pickle.dumps(env.step(actions)))
    return outputs


def test_observations_rewards_and_infos_are_the_same_with_the_trace_on_or_off() -> None:
    for action_mode in ("primitive", "subgoal"):
        plain, traced = make(action_mode, False), make(action_mode, True)
        for seed in (0, 1):
            assert play(traced, seed) == play(plain, seed), action_mode
            assert plain.trace is None and traced.trace is not None and traced.trace.steps


def test_the_trace_records_every_active_agent_step_and_oracle_labels_agree_with_ground_truth() -> None:
    env = make("primitive", True)
    infos = pickle.loads(play(env, 3)[-1])[-1]
    trace = env.trace
    assert trace is not None and trace.finished and trace.episode_steps == infos["agent_0"]["episode_steps"]
    assert len(trace.steps) == sum(info["steps"] for info in infos.values())  # every step of an agent not Done
    for step in trace.steps:
        assert set(step.labelled) == set(step.in_view)  # oracle labels are the ground truth
        assert set(step.findable) <= set(step.in_view)
        assert set(step.found) <= set(step.findable)
        assert bool(step.claims) <= (step.action == Action.FOUND)
    assert trace.map_corrupted == 0  # oracle maps mark a class only on its footprints
    walked = [{(p.gx, p.gz) for p in know.path} for know in env._know]
    assert trace.cells_walked == len(set.union(*walked)) > 0
    assert trace.moves_back <= trace.moves and trace.moves >= trace.cells_walked - len(walked)
    assert trace.cells_walked_by_several == sum(
        sum(cell in cells for cells in walked) > 1 for cell in set.union(*walked)
    )


def test_walked_cells_count_the_ground_several_agents_stood_on() -> None:
    alone = [Pose(0, 0, 0), Pose(0, 0, 90), Pose(0, 1, 90)]  # a turn on the spot is one cell
    assert walked_cells([alone]) == (2, 0)
    assert walked_cells([alone, [Pose(0, 1, 0), Pose(1, 1, 0)], [Pose(0, 1, 180)]]) == (3, 1)
    assert walked_cells([]) == (0, 0)


def test_moves_back_count_moves_onto_the_agents_own_track() -> None:
    there_and_back = [Pose(0, 0, 0), Pose(0, 1, 0), Pose(0, 1, 180), Pose(0, 0, 180), Pose(1, 0, 90)]
    assert moves_back([there_and_back]) == (3, 1)  # the turn is no move; (0, 0) is entered again
    other = [Pose(0, 1, 0), Pose(0, 2, 0)]  # another agent's track does not count as its own
    assert moves_back([there_and_back, other]) == (4, 1)
    assert moves_back([[Pose(3, 3, 0)]]) == (0, 0)


class _EverythingIs(Segmenter):
    """Labels every pixel as one category (a segmenter gone wrong)."""

    needs_rgb = False

    def __init__(self, category: str) -> None:
        self.label = category_label(category)

    def segment(self, view: View) -> np.ndarray:
        return np.full(view.semantic.shape, self.label, dtype=np.int16)


def test_a_found_on_mislabelled_pixels_records_the_claim_with_few_true_pixels() -> None:
    env = make("primitive", True)
    env.reset(seed=0, options={"task_index": 0})
    target = env.task.targets[0]  # type: ignore[union-attr]
    env._segmenter = _EverythingIs(target)
    names = env.possible_agents
    for action in (Action.LOOK_DOWN, Action.LOOK_DOWN, Action.FOUND):  # the floor at the feet is near
        env.step(dict.fromkeys(names, int(action)))
    trace = env.trace
    assert trace is not None
    founds = [s for s in trace.steps if s.action == Action.FOUND]
    assert len(founds) == 3 and all(not s.found for s in founds)
    for step in founds:
        (claim,) = step.claims
        assert claim.target == target and claim.labelled == env.config.resolution**2
        assert 2 * claim.true <= claim.labelled
