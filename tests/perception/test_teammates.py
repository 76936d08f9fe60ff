"""``teammate_radius``: pixels of a teammate's body become ``Agent`` from its broadcast position,
whatever the segmenter called them; pose events are counted on the channel."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.comm.bandwidth import POSE_EVENT_BYTES
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.perception.teammates import label_teammates
from sb3_mavsn.sim.simulator import Simulator
from sb3_mavsn.testing import box_room, random_episode
from sb3_mavsn.world.labels import AGENT_LABEL, category_label
from sb3_mavsn.world.pose import Pose


def test_a_mislabelled_teammate_becomes_agent_and_nothing_else_changes() -> None:
    scene = box_room(width=4.0, depth=4.0, objects=[("Sofa", (3.0, 0.0, 1.0, 3.8, 0.8, 1.8))])
    sim = Simulator(scene, 2, 64, 64)
    sim.reset([Pose(4, 4, 0, 0), Pose(4, 9, 180, 0)], ("Sofa",))  # facing each other, 1.25 m apart
    (view,) = sim.views([0], rgb=False)
    body = view.semantic == AGENT_LABEL
    assert body.sum() > 50
    wrong = np.where(body, category_label("Sofa"), view.semantic).astype(view.semantic.dtype)
    pose = sim.poses[0]
    changed = label_teammates(wrong, view.depth, sim.position(0), pose.yaw, pose.horizon, [sim.position(1)], 0.4)
    assert changed >= body.sum()
    assert (wrong[body] == AGENT_LABEL).all()
    far = ~body & (wrong == view.semantic)
    assert far.sum() > 0.9 * (~body).sum()  # only the floor around the teammate's feet changed besides
    untouched = wrong.copy()
    assert label_teammates(untouched, view.depth, sim.position(0), pose.yaw, pose.horizon, [], 0.4) == 0
    assert label_teammates(untouched, view.depth, sim.position(0), pose.yaw, pose.horizon, [(3.9, 0.1)], 0.4) == 0


def test_bad_teammate_radius_is_named() -> None:
    for bad in (-0.1, 3.0, "far", float("nan")):
        with pytest.raises(ValueError, match="teammate_radius is"):
            EnvConfig(teammate_radius=bad)


def test_pose_events_are_counted_and_one_agent_sends_none() -> None:
    env, _ = random_episode(seed=2, num_agents=3, max_steps=30, teammate_radius=0.4)
    meter = env._comm.meter  # type: ignore[attr-defined]
    assert meter.pose_bytes > 0 and meter.pose_bytes % (POSE_EVENT_BYTES * 2) == 0
    assert meter.raw_broadcast_bytes >= meter.pose_bytes
    assert int(meter.sent_bytes.sum()) == int(meter.received_bytes.sum())
    off, _ = random_episode(seed=2, num_agents=3, max_steps=30)
    assert off._comm.meter.pose_bytes == 0  # type: ignore[attr-defined]
    single_on, seen_on = random_episode(seed=2, num_agents=1, max_steps=30, teammate_radius=0.4)
    _, seen_off = random_episode(seed=2, num_agents=1, max_steps=30)
    assert seen_on == seen_off and single_on._comm.meter.pose_bytes == 0  # type: ignore[attr-defined]


def test_labels_that_cannot_be_written_in_place_are_refused() -> None:
    depth = np.ones((8, 8), dtype=np.float32)
    with pytest.raises(ValueError, match="expected a C-contiguous array"):
        label_teammates(np.zeros((8, 8), dtype=np.int16).T, depth, (1.0, 1.0), 0, 0, [(1.0, 2.0)], 0.4)
    with pytest.raises(ValueError, match=r"of the depth's shape \(8, 8\)"):
        label_teammates(np.zeros((8, 4), dtype=np.int16), depth, (1.0, 1.0), 0, 0, [(1.0, 2.0)], 0.4)
