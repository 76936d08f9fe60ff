"""Communication-area membership inside and outside."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.comm.area import COMM_DEPTH, distance_to_triangle, in_comm_area, receivers, view_triangle


def test_view_triangle_faces_the_heading() -> None:
    tri = view_triangle(1.0, 2.0, 0.0, depth=4.0)
    assert np.allclose(tri[0], [1.0, 2.0])
    assert np.allclose(sorted(tri[1:, 0]), [-3.0, 5.0]) and np.allclose(tri[1:, 1], 6.0)
    east = view_triangle(0.0, 0.0, 90.0, depth=2.0)
    assert np.allclose(east[1:, 0], 2.0)


@pytest.mark.parametrize(
    ("point", "inside"),
    [
        ((0.0, 3.0), True),  # straight ahead
        ((2.9, 3.0), True),  # inside the 90 degree cone (half-width 3 at z = 3)
        ((3.0 + 0.9 * np.sqrt(0.5) * 2, 3.0), True),  # 0.9 m beyond the cone's side
        ((0.0, -0.9), True),  # 0.9 m behind the sender
        ((0.0, -1.1), False),  # 1.1 m behind
        ((0.0, COMM_DEPTH + 0.9), True),  # 0.9 m past the far edge
        ((0.0, COMM_DEPTH + 1.1), False),
        ((-4.0, 1.0), False),  # far off to the side
    ],
)
def test_membership_is_within_one_metre_of_the_view(point: tuple[float, float], inside: bool) -> None:
    assert in_comm_area(0.0, 0.0, 0.0, *point) is inside


def test_distance_to_triangle_edges_and_inside() -> None:
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    assert distance_to_triangle(np.array([0.5, 0.5]), tri) == 0.0
    assert distance_to_triangle(np.array([1.0, -0.5]), tri) == pytest.approx(0.5)
    assert distance_to_triangle(np.array([-1.0, -1.0]), tri) == pytest.approx(np.sqrt(2))


def test_receivers_excludes_the_sender_and_agents_outside() -> None:
    positions = np.array([[0.0, 0.0], [0.0, 2.0], [0.0, -3.0], [3.5, 2.5]])
    yaws = np.array([0.0, 180.0, 0.0, 0.0])
    assert receivers(positions, yaws, 0) == [1, 3]
    assert receivers(positions, yaws, 1) == [0, 2]  # agent 1 looks back towards -z
    with pytest.raises(ValueError, match="sender 4"):
        receivers(positions, yaws, 4)
    with pytest.raises(ValueError, match="must be"):
        receivers(positions[:, :1], yaws, 0)
