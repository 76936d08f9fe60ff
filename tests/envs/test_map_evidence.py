"""The env's map evidence: ``"auto"`` keeps the oracle's max maps (the same episodes as an
explicit ``map_evidence="max"``) and gives learned labels votes maps; the fused map is the max
of the received messages and the current own map, so a voxel the own votes map gives up leaves
the fused map too."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import numpy as np
import pytest

import sb3_mavsn
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.envs.knowledge import AgentKnowledge
from sb3_mavsn.mapping.semantic_map import MapFrame
from sb3_mavsn.processes import torch_threads
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.testing import box_room, random_episode
from sb3_mavsn.world.labels import CATEGORY_IDS, NUM_STRUCTURE_LABELS, category_label


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread() -> Iterator[None]:
    """The learned segmenter on one thread: on a shared 2-core machine two threads run it 10x slower."""
    with torch_threads(1):
        yield


def episode_digest(**options: object) -> str:
    """A digest of everything one short random-sub-goal episode of 2 agents returned."""
    _, returned = random_episode(seed=3, num_agents=2, codec="raw", max_steps=25, **options)
    return hashlib.sha256(b"".join(returned)).hexdigest()


def test_auto_is_max_under_the_oracle_and_votes_with_learned_labels() -> None:
    assert EnvConfig().evidence == "max"
    assert EnvConfig(segmentation="learned").evidence == "votes"
    assert EnvConfig(segmentation="learned-v2").evidence == "votes"
    assert EnvConfig(segmentation="learned", map_evidence="max").evidence == "max"
    assert EnvConfig(map_evidence="votes").evidence == "votes"
    assert episode_digest() == episode_digest(map_evidence="max")


@pytest.mark.parametrize("segmentation", ["learned", "learned-v2"])
def test_learned_labels_map_with_votes_and_observations_stay_in_the_space(segmentation: str) -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2, codec="raw", segmentation=segmentation, max_steps=25)
    observations, _ = env.reset(seed=1)
    assert all(know.own.evidence == "votes" and know.fused is not know.received for know in env._know)
    rng = np.random.default_rng(1)
    while env.agents:
        for agent, observation in observations.items():
            assert env.observation_space(agent).contains(observation)
        observations, *_ = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
    assert all(know.own.data.any() for know in env._know)


def test_bad_map_evidence_is_named() -> None:
    with pytest.raises(ValueError, match="map_evidence is 'sum'"):
        EnvConfig(map_evidence="sum")


def test_fused_is_the_max_of_the_received_maps_and_the_current_own_map() -> None:
    scene = box_room(objects=[("DiningTable", (1.4, 0.0, 2.5, 2.6, 0.75, 3.3))])
    frame = MapFrame.of(scene)
    x, z, yaw, horizon = 2.0, 1.6, 0, 30
    view = Renderer(scene, 128, 128).render(x, z, yaw, horizon, rgb=False)
    args = (view.depth, x, z, yaw, horizon, scene.camera_height)
    sofa = category_label("Sofa")
    wrong = np.where(view.semantic >= NUM_STRUCTURE_LABELS, sofa, view.semantic).astype(np.int16)
    message = AgentKnowledge.new(frame, ("Sofa",), ()).own
    message.update(view.semantic, *args)  # another agent's map: a max map with the table
    know = AgentKnowledge.new(frame, ("Sofa",), (), evidence="votes")
    know.received.merge(message)
    know.own.update(wrong, *args)
    know.fuse()
    assert know.fused.marked([CATEGORY_IDS["Sofa"]]).any()
    for _ in range(2):
        know.own.update(view.semantic, *args)
    know.fuse()
    assert not know.fused.marked([CATEGORY_IDS["Sofa"]]).any()
    expected = np.maximum(know.received.data, know.own.data)
    np.testing.assert_array_equal(know.fused.data, expected)
    # An own max map only grows: the fused map is the received map, merged into in place.
    maximum = AgentKnowledge.new(frame, ("Sofa",), ())
    assert maximum.fused is maximum.received
