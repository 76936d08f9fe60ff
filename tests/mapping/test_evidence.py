"""Map evidence: votes over frames are order-independent, a single wrong frame does not flip
cells that several frames agree on (max evidence keeps it), one frame of one label per voxel
gives the max map, and a votes map takes frames only."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, OCCUPIED, MapFrame, SemanticMap
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.labels import CATEGORY_IDS, CEILING_LABEL, NUM_STRUCTURE_LABELS, category_label

TABLE: tuple[float, ...] = (1.4, 0.0, 2.5, 2.6, 0.75, 3.3)
FRIDGE: tuple[float, ...] = (0.2, 0.0, 2.6, 0.9, 1.8, 3.3)  # tall: its class cells saturate at cap
POSES = [(2.0, 1.6, 0, 30), (1.0, 1.6, 0, 30), (2.8, 1.8, 330, 30)]
WRONG = category_label("Sofa")

Frame = tuple[np.ndarray, np.ndarray, float, float, float, float, float]


@pytest.fixture(scope="module")
def views() -> list[Frame]:
    """True-label frames of a DiningTable and a Fridge from three poses."""
    scene = box_room(objects=[("DiningTable", TABLE), ("Fridge", FRIDGE)])
    renderer = Renderer(scene, 128, 128)
    out = []
    for x, z, yaw, horizon in POSES:
        view = renderer.render(x, z, yaw, horizon, rgb=False)
        out.append((view.semantic, view.depth, x, z, yaw, horizon, scene.camera_height))
    return out


def relabel(frame: Frame, label: int) -> Frame:
    """The frame with every class pixel labelled ``label`` (a segmenter's wrong frame)."""
    semantic = np.where(frame[0] >= NUM_STRUCTURE_LABELS, label, frame[0]).astype(np.int16)
    return (semantic, *frame[1:])


def mapped(frames: list[Frame], evidence: str) -> SemanticMap:
    semantic_map = SemanticMap(MapFrame.of(box_room()), evidence=evidence)
    for frame in frames:
        semantic_map.update(*frame)
    return semantic_map


def test_votes_do_not_depend_on_the_order_of_the_frames(views: list[Frame]) -> None:
    rng = np.random.default_rng(0)
    noisy = []
    for frame in views:  # a noisy segmenter: a third of the class pixels get a random class
        flip = (frame[0] >= NUM_STRUCTURE_LABELS) & (rng.random(frame[0].shape) < 0.3)
        semantic = np.where(flip, rng.integers(NUM_STRUCTURE_LABELS, 30, frame[0].shape), frame[0]).astype(np.int16)
        noisy.append((semantic, *frame[1:]))
    frames = [*views, *noisy, relabel(views[0], WRONG)]
    reference = mapped(frames, "votes").data
    assert reference[CATEGORY_IDS["DiningTable"]].any()
    for order in itertools.islice(itertools.permutations(range(len(frames))), 1, None, 997):
        np.testing.assert_array_equal(mapped([frames[i] for i in order], "votes").data, reference)


@pytest.mark.parametrize("wrong_at", [0, 3])  # first (the class cells must go down again) or last
def test_a_single_wrong_frame_does_not_flip_what_several_frames_agree_on(views: list[Frame], wrong_at: int) -> None:
    agreeing = [views[0], views[0], views[1], views[2]]  # every voxel the wrong frame sees, two frames saw right
    frames = [*agreeing]
    frames.insert(wrong_at, relabel(views[0], WRONG))
    votes, truth = mapped(frames, "votes"), mapped(agreeing, "votes")
    np.testing.assert_array_equal(votes.data, truth.data)
    sofa = CATEGORY_IDS["Sofa"]
    assert not votes.marked([sofa]).any()
    for name in ("DiningTable", "Fridge"):
        assert votes.marked([CATEGORY_IDS[name]]).any()
    assert (votes.data[CATEGORY_IDS["Fridge"]] == MAP_CAP).any(), "the Fridge saturates: the recount path ran"
    # Max evidence keeps the wrong frame's label for good.
    assert mapped(frames, "max").marked([sofa]).sum() > 50


def test_occupied_and_explored_do_not_depend_on_the_evidence(views: list[Frame]) -> None:
    frames = [*views, relabel(views[1], WRONG)]
    votes_map, max_map = mapped(frames, "votes"), mapped(frames, "max")
    votes, maximum = votes_map.data, max_map.data
    np.testing.assert_array_equal(votes[OCCUPIED:], maximum[OCCUPIED:])
    assert votes[EXPLORED].any()
    assert votes_map.nbytes > max_map.nbytes > votes.nbytes  # the votes' state, the per-frame tables


def test_one_frame_gives_the_max_map_where_each_voxel_gets_one_label(views: list[Frame]) -> None:
    frame = views[0]
    votes, maximum = mapped([frame], "votes").data, mapped([frame], "max").data
    # A voxel that also holds floor or wall points goes to the lower label: votes never count more.
    assert (votes <= maximum).all() and votes[CATEGORY_IDS["DiningTable"]].any()
    one_label = (np.where(frame[0] == CEILING_LABEL, CEILING_LABEL, WRONG).astype(np.int16), *frame[1:])
    np.testing.assert_array_equal(mapped([one_label], "votes").data, mapped([one_label], "max").data)


def test_ties_go_to_the_lower_label(views: list[Frame]) -> None:
    table, sofa = category_label("DiningTable"), WRONG
    low, high = sorted((table, sofa))
    frames = [relabel(views[0], table), relabel(views[0], sofa)]
    for order in (frames, frames[::-1]):
        semantic_map = mapped(order, "votes")
        assert semantic_map.marked([low - NUM_STRUCTURE_LABELS]).any()
        assert not semantic_map.marked([high - NUM_STRUCTURE_LABELS]).any()


def test_a_votes_map_takes_frames_only_and_a_max_map_can_hold_the_max_of_two(views: list[Frame]) -> None:
    votes, wrong = mapped(views, "votes"), mapped([relabel(views[0], WRONG)], "max")
    with pytest.raises(ValueError, match="evidence is 'votes'"):
        votes.merge(wrong)
    fused = SemanticMap(votes.frame)
    fused.merge(mapped([relabel(views[1], category_label("Chair"))], "max"))  # stale: fused anew below
    fused.assign_max(wrong, votes)
    np.testing.assert_array_equal(fused.data, np.maximum(wrong.data, votes.data))
    assert not fused.marked([CATEGORY_IDS["Chair"]]).any()
    with pytest.raises(ValueError, match="evidence is 'votes'"):
        votes.assign_max(fused, wrong)
    with pytest.raises(ValueError, match="cap"):
        SemanticMap(votes.frame, cap=1).assign_max(wrong, votes)


def test_bad_evidence_and_frames_too_large_for_votes() -> None:
    frame = MapFrame.of(box_room())
    with pytest.raises(ValueError, match="evidence is 'sum'"):
        SemanticMap(frame, evidence="sum")
    with pytest.raises(ValueError, match="too many voxels"):
        SemanticMap(MapFrame.of(box_room(), (1000, 1000)), evidence="votes")
    assert SemanticMap(MapFrame.of(box_room(), (1000, 1000))).evidence == "max"
