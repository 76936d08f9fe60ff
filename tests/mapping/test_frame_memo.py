"""A map that remembers the frames it projected gives the map of one that projects every frame."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.mapping import semantic_map as semantic_map_module
from sb3_mavsn.mapping.semantic_map import MapFrame, SemanticMap
from sb3_mavsn.memo import Memo
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.testing import box_room, random_episode
from sb3_mavsn.world.labels import NUM_STRUCTURE_LABELS, category_label

POSES = [(2.0, 1.6, 0, 30), (1.0, 1.6, 0, 30), (2.8, 1.8, 330, 30), (2.0, 1.6, 90, 0)]
Frame = tuple[np.ndarray, np.ndarray, float, float, float, float, float]


@pytest.fixture(scope="module")
def views() -> list[Frame]:
    scene = box_room(
        objects=[("DiningTable", (1.4, 0.0, 2.5, 2.6, 0.75, 3.3)), ("Fridge", (0.2, 0.0, 2.6, 0.9, 1.8, 3.3))]
    )
    renderer = Renderer(scene, 96, 96)
    out = []
    for x, z, yaw, horizon in POSES:
        view = renderer.render(x, z, yaw, horizon, rgb=False)
        out.append((view.semantic, view.depth, x, z, yaw, horizon, scene.camera_height))
    wrong = np.where(out[0][0] >= NUM_STRUCTURE_LABELS, category_label("Sofa"), out[0][0]).astype(np.int16)
    return [*out, (wrong, *out[0][1:])]  # a mislabelled copy of the first frame: another frame


def _maps(frames: list[Frame], evidence: str) -> tuple[SemanticMap, SemanticMap]:
    """The map with its memo and one without, after the same frames."""
    remembering = SemanticMap(MapFrame.of(box_room()), evidence=evidence)
    forgetting = SemanticMap(MapFrame.of(box_room()), evidence=evidence)
    forgetting._frames = Memo(0)
    for frame in frames:
        remembering.update(*frame)
        forgetting.update(*frame)
        np.testing.assert_array_equal(remembering.view, forgetting.view)
    return remembering, forgetting


@pytest.mark.parametrize("evidence", ["max", "votes"])
def test_frames_seen_again_give_the_map_of_frames_projected_again(views: list[Frame], evidence: str) -> None:
    order = [0, 1, 0, 4, 0, 2, 2, 4, 4, 4, 1, 3, 0]  # under votes the wrong frame wins the first cells once it leads
    remembering, forgetting = _maps([views[k] for k in order], evidence)
    assert remembering._frames.hits == len(order) - len(set(order))
    assert np.array_equal(remembering.present, forgetting.present)
    if evidence == "votes":  # the votes themselves, not only the winners on the map
        assert remembering._entries == forgetting._entries
        np.testing.assert_array_equal(remembering._votes, forgetting._votes)
        np.testing.assert_array_equal(remembering._records, forgetting._records)


def test_the_same_pixels_from_another_pose_are_another_frame(views: list[Frame]) -> None:
    semantic, depth, x, z, yaw, horizon, height = views[0]
    remembering, _ = _maps([views[0], (semantic, depth, x + 0.25, z, yaw, horizon, height)], "max")
    assert remembering._frames.hits == 0


def test_a_map_whose_cells_went_down_projects_a_frame_seen_before_again(views: list[Frame]) -> None:
    fused, empty = (SemanticMap(MapFrame.of(box_room())) for _ in range(2))
    fused.update(*views[0])
    fresh = fused.data
    fused.assign_max(empty, empty)  # every cell back to 0
    fused.update(*views[0])
    np.testing.assert_array_equal(fused.view, fresh)


@pytest.mark.parametrize("segmentation", ["oracle", "learned"])  # max and votes evidence
def test_an_episode_with_the_memo_is_the_episode_without_it(segmentation: str, monkeypatch: pytest.MonkeyPatch) -> None:
    options = dict(num_agents=2, segmentation=segmentation, max_steps=120)
    _, remembered = random_episode("MAVSN-v0", 4, **options)
    monkeypatch.setattr(semantic_map_module, "FRAMES_KEPT", {"max": 0, "votes": 0})
    _, projected = random_episode("MAVSN-v0", 4, **options)
    assert remembered == projected
