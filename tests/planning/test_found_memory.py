"""The memory of failed Founds: a mislabelled object is not claimed again and again."""

from __future__ import annotations

import numpy as np
import pytest

import sb3_mavsn
from sb3_mavsn.mapping.semantic_map import MapFrame
from sb3_mavsn.perception.segmenters import Segmenter
from sb3_mavsn.planning.found_memory import RETRY_GROWTH, FoundMemory, pixel_cells
from sb3_mavsn.sim.render import View
from sb3_mavsn.sim.simulator import Action, Simulator
from sb3_mavsn.world.labels import WALL_LABEL, category_label

FRAME = MapFrame.of((0.0, 0.0, 4.0, 4.0))
CAMERA = (2.0, 2.0)


def _mask(rows: slice, cols: slice, size: int = 32) -> np.ndarray:
    mask = np.zeros((size, size), dtype=bool)
    mask[rows, cols] = True
    return mask


DEPTH = np.full((32, 32), 0.6, dtype=np.float32)


def test_pixel_cells_lie_in_front_of_the_camera_at_the_depth() -> None:
    cells = pixel_cells(FRAME, DEPTH, _mask(slice(16, 17), slice(16, 17)), CAMERA, yaw=0.0, horizon=0.0)
    # yaw 0 faces +z: 0.6 m ahead of (2, 2) is z = 2.6, cell 52; x stays in cell 40
    assert cells.tolist() == [[40, 52]]


def test_a_rejected_object_is_allowed_again_only_when_it_shows_twice_the_pixels() -> None:
    memory = FoundMemory(FRAME)
    small = _mask(slice(14, 18), slice(14, 18))  # 16 pixels
    assert memory.allows("Mug", small, DEPTH, CAMERA, 0.0, 0.0, min_pixels=10)
    memory.reject("Mug", small, DEPTH, CAMERA, 0.0, 0.0)
    assert not memory.allows("Mug", small, DEPTH, CAMERA, 0.0, 0.0, min_pixels=10)
    grown = _mask(slice(14, 18), slice(12, 20))  # 32 pixels, mostly on the rejected cells
    assert np.count_nonzero(grown) == RETRY_GROWTH * np.count_nonzero(small)
    assert memory.allows("Mug", grown, DEPTH, CAMERA, 0.0, 0.0, min_pixels=40)
    grown[14, 19] = False  # one pixel short of twice
    assert not memory.allows("Mug", grown, DEPTH, CAMERA, 0.0, 0.0, min_pixels=40)
    # another category, or the same one elsewhere, is not affected
    assert memory.allows("Cup", small, DEPTH, CAMERA, 0.0, 0.0, min_pixels=10)
    assert memory.allows("Mug", small, DEPTH, CAMERA, 180.0, 0.0, min_pixels=10)
    assert memory.rejected("Mug").max() == 16 and memory.rejected("Cup").max() == 0


def test_fresh_pixels_outside_the_rejected_cells_allow_a_found() -> None:
    memory = FoundMemory(FRAME)
    memory.reject("Mug", _mask(slice(0, 32), slice(0, 4)), DEPTH, CAMERA, 0.0, 0.0)
    left_and_right = _mask(slice(0, 32), slice(0, 4)) | _mask(slice(10, 13), slice(26, 30))  # 12 fresh pixels
    assert memory.allows("Mug", left_and_right, DEPTH, CAMERA, 0.0, 0.0, min_pixels=10)
    assert not memory.allows("Mug", left_and_right, DEPTH, CAMERA, 0.0, 0.0, min_pixels=13)


class _WallsAreTargets(Segmenter):
    """Labels every wall pixel as ``target``: the worst mislabelling, right in front of the agent."""

    needs_rgb = False

    def __init__(self, target: str) -> None:
        self.label = category_label(target)

    def segment(self, view: View) -> np.ndarray:
        semantic = view.semantic.copy()
        semantic[semantic == WALL_LABEL] = self.label
        return semantic


def test_an_agent_facing_a_mislabelled_wall_does_not_claim_it_at_every_step(monkeypatch: pytest.MonkeyPatch) -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1, split="test", max_steps=120)
    env.reset(seed=0, options={"task_index": 0})
    env._segmenter = _WallsAreTargets(env.task.targets[0])  # the env's perception, replaced for this test
    founds: list[bool] = []
    step = Simulator.step

    def counting(sim: Simulator, actions: list[int]):  # type: ignore[no-untyped-def]
        result = step(sim, actions)
        founds.extend(bool(result.found[a]) for a, act in enumerate(actions) if act == Action.FOUND)
        return result

    monkeypatch.setattr(Simulator, "step", counting)
    env.reset(seed=0, options={"task_index": 0})
    while env.agents:
        env.step({name: 0 for name in env.agents})
    false_founds = founds.count(False)
    assert 0 < false_founds <= 30, false_founds  # without the memory: nearly every step near a wall
