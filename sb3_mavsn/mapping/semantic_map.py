"""The paper's top-down semantic map: labelled depth pixels -> 3-D points -> voxels -> 5 cm map.

Every labelled pixel is back-projected with its depth and the camera pose into a world point,
the point falls into a voxel of :data:`CELL_SIZE` x :data:`VOXEL_HEIGHT` x :data:`CELL_SIZE`,
and the voxels are summed over height into a map of ``K + 2`` channels
(``K`` = :data:`~sb3_mavsn.world.labels.NUM_CATEGORIES`):

- channel ``c < K``: category ``c`` (label id ``c + 4``); the structural labels (floor, wall,
  ceiling, agent) have no class channel;
- channel :data:`OCCUPIED` (``K``): points of any label except Agent whose height lies in the
  obstacle band :data:`OCCUPIED_MIN_HEIGHT` .. ``camera_height +``
  :data:`OCCUPIED_HEADROOM`: everything an agent would bump into. The band starts at 5 cm so
  floor points never count (depth is exact, and pushed points stay within 5 mm of their
  surface) while the lowest things that block walking in the simulator (a tennis racket
  lying on the floor is 6 cm tall) do; it ends 10 cm above the camera because the agent's body
  is ``camera_height + 0.05`` tall and nothing above it is in the way. Other agents' bodies are
  left out: they move, and a stale obstacle would block the planner;
- channel :data:`EXPLORED` (``K + 1``): 1 where a back-projected point of any label (floor
  and other agents included) fell into the column, i.e. the cells the camera has seen; the floor under the rays
  between the camera and what they hit is *not* marked (it was not seen).

**Cell values.** A class or occupied cell holds a number of distinct 5 cm voxels of that
channel in its column (the paper's sum over height), saturated at ``cap`` (:data:`MAP_CAP` = 4
by default, so 20 cm of observed surface saturates; a small object such as an Apple still
reaches 2-3 and stays salient next to furniture). Maps are uint8 ``(K + 2, L, W)`` with values
``0 .. cap``, channel-first, so SB3 does not take them for images (see docs/architecture.md).
How frames combine into a class cell is the map's **evidence** mode:

- ``"max"`` (:data:`EVIDENCE_MODES`, the default): a class cell holds its column's voxels of
  that class in one frame, and frames are merged by element-wise max. Exact labels (the
  oracle) need nothing more, but one wrongly labelled frame marks a class on a cell for good.
- ``"votes"``: evidence accumulates over views. Each voxel counts, per label, the frames in
  which a point of that label fell into it (a frame votes at most once per voxel and label;
  every label votes except Ceiling, so Floor, Wall and Agent compete with the classes), and its
  label is the argmax of its counts, ties going to the lower label id. A class cell holds the
  number of voxels in its column won by that class, so a single wrong frame does not flip what
  several frames agree on, and the map depends on the set of frames, not on their order. A
  class cell can go down when a voxel changes hands. Only observed voxels cost memory: each
  voxel's winner (label and count) sits in a dense floor layer or in per-column pages opened on
  first use, the other labels' counts in a sparse open-addressing table (:func:`_cast_votes`).
  A votes map takes frames only, not merges.

The occupied and explored channels are the same in both modes: an occupied cell is the
maximum over frames of the column's voxels in the obstacle band in one frame. Maps received
from other agents are merged by element-wise **max** into a max map: max is commutative,
associative and idempotent, so receiving the same map twice changes nothing, which a
saturating sum would not give.

**Frame** (:class:`MapFrame`): cell ``(i, j)`` covers ``x0 + i * CELL_SIZE .. x0 + (i + 1) *
CELL_SIZE`` and likewise ``z`` from ``z0``, where ``(x0, z0)`` is the scene's outer corner. By
default the map is exactly the scene bounds; a larger fixed ``shape`` (one size for a whole
family, e.g. ``(240, 192)`` for 12 x 9.6 m apartments) pads it beyond ``x1``/``z1`` with cells
that stay zero. Points are clamped into the bounds, so the implicit outer walls land in the
one-cell rim inside the bounds.

**Range.** Pixels labelled Ceiling, and pixels whose depth (along the optical axis) is not in
``(0, MAX_DEPTH]`` with :data:`MAX_DEPTH` = 5 m (a THOR-like depth camera's useful range), are
ignored. Each point is pushed :data:`SURFACE_PUSH` (5 mm) further along its ray, into the
surface it lies on, so a face lying exactly on a cell boundary (every wall face does) falls in
the cell behind it, as the ground truth draws it, rather than on a side decided by rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from sb3_mavsn.checks import is_integer, is_real
from sb3_mavsn.mapping.block_merge import assign_max_blocks, block_peaks, merge_blocks, replace_blocks
from sb3_mavsn.mapping.pooling import max_pool
from sb3_mavsn.memo import Memo, array_digest
from sb3_mavsn.world.camera import camera_rotation, pixel_directions
from sb3_mavsn.world.labels import AGENT_LABEL, CEILING_LABEL, NUM_CATEGORIES, NUM_LABELS, NUM_STRUCTURE_LABELS
from sb3_mavsn.world.model import Rect, Scene

CELL_SIZE = 0.05
"""Side of a map cell (and of a voxel, horizontally) in metres, as the paper."""
VOXEL_HEIGHT = 0.05
"""Vertical voxel size in metres; 64 voxels cover heights 0 .. 3.2 m (walls are at most 3 m)."""
NUM_HEIGHT_VOXELS = 64
MAX_DEPTH = 5.0
"""Pixels farther than this along the optical axis are ignored (metres)."""
SURFACE_PUSH = 0.005
"""Points move this far along their ray (into their surface) before voxelising (metres)."""
OCCUPIED_MIN_HEIGHT = 0.05
"""Lower end of the obstacle band (metres above the floor)."""
OCCUPIED_HEADROOM = 0.1
"""The obstacle band ends this far above the camera (metres)."""
MAP_CAP = 4
"""Default saturation of a cell's voxel count."""
NUM_CHANNELS = NUM_CATEGORIES + 2
OCCUPIED = NUM_CATEGORIES
"""Channel index of the occupied layer."""
EXPLORED = NUM_CATEGORIES + 1
"""Channel index of the explored layer."""
EVIDENCE_MODES = ("max", "votes")
"""How frames combine into the class channels (see the module docstring)."""
_PAGE = 16
"""Votes evidence: winner records per page (16 x 4 bytes, one cache line). The floor voxel
(height 0) of every column has its record in a dense layer, as most pixels vote there; the
heights above open a page of a column the first time one of them is voted for."""
_PAGES_PER_COLUMN = -(-(NUM_HEIGHT_VOXELS - 1) // _PAGE)
_MAX_VOTES = (1 << 24) - 1
"""Vote counts saturate here (one frame per primitive step never gets there): a winner record
packs ``count << 8 | label`` into 32 bits."""
_VALUE_BITS = np.uint64(0xFFFFFFFF)


@dataclass(frozen=True)
class MapFrame:
    """Where a map lies in the world: the scene bounds and the map's ``(L, W)`` cells.

    :param bounds: the scene's ``(x0, z0, x1, z1)``; cell ``(0, 0)`` starts at ``(x0, z0)``
        and points are clamped inside the bounds.
    :param shape: cells ``(L, W)`` along ``x`` and ``z``; at least the bounds' extent.
    """

    bounds: Rect
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        x0, z0, x1, z1 = (float(v) for v in self.bounds)
        if not (math.isfinite(x0) and math.isfinite(z0) and x0 < x1 and z0 < z1):
            raise ValueError(f"bounds is {self.bounds!r}; expected finite (x0, z0, x1, z1) with x0 < x1 and z0 < z1")
        need = _cells(x1 - x0), _cells(z1 - z0)
        if len(self.shape) != 2 or any(
            not isinstance(n, int | np.integer) or n < m for n, m in zip(self.shape, need, strict=True)
        ):
            raise ValueError(
                f"shape is {self.shape!r}; expected two integers of at least {need} to cover {self.bounds}"
            )
        object.__setattr__(self, "bounds", (x0, z0, x1, z1))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))

    @classmethod
    def of(cls, scene: Scene | Rect, shape: tuple[int, int] | None = None) -> MapFrame:
        """The frame of a scene (or of bounds ``(x0, z0, x1, z1)``).

        :param scene: a :class:`~sb3_mavsn.world.model.Scene` or its bounds.
        :param shape: a fixed ``(L, W)``; ``None`` fits the bounds exactly.
        """
        bounds = scene.bounds if isinstance(scene, Scene) else tuple(scene)
        if shape is None:
            shape = (_cells(bounds[2] - bounds[0]), _cells(bounds[3] - bounds[1]))
        return cls(bounds, shape)  # type: ignore[arg-type]

    def cell_of(self, x: float, z: float) -> tuple[int, int]:
        """Map cell ``(i, j)`` holding the world point ``(x, z)`` (clamped into the bounds)."""
        x0, z0, x1, z1 = self.bounds
        i = int((min(max(x, x0), x1 - 1e-6) - x0) / CELL_SIZE)
        j = int((min(max(z, z0), z1 - 1e-6) - z0) / CELL_SIZE)
        return i, j

    def cells_of(self, xs: np.ndarray, zs: np.ndarray) -> np.ndarray:
        """Map cells ``(P, 2)`` int64 of world points ``(xs[k], zs[k])``, as :meth:`cell_of` for each."""
        x0, z0, x1, z1 = self.bounds
        i = (np.clip(xs, x0, x1 - 1e-6) - x0) / CELL_SIZE
        j = (np.clip(zs, z0, z1 - 1e-6) - z0) / CELL_SIZE
        return np.stack([i.astype(np.int64), j.astype(np.int64)], axis=1)

    def cell_centre(self, i: int, j: int) -> tuple[float, float]:
        """World ``(x, z)`` of the centre of cell ``(i, j)``."""
        return self.bounds[0] + (i + 0.5) * CELL_SIZE, self.bounds[1] + (j + 0.5) * CELL_SIZE


def _cells(length: float) -> int:
    """Cells needed to cover ``length`` metres (a tolerance keeps 4.0 m at exactly 80)."""
    return max(1, math.ceil(length / CELL_SIZE - 1e-6))


@lru_cache(maxsize=16)
def _focal(width: int, height: int) -> float:
    return pixel_directions(width, height)[1]


@dataclass(frozen=True)
class CameraPose:
    """A camera pose as the kernels take it: rotation, position and pinhole intrinsics."""

    rotation: np.ndarray
    position: tuple[float, float, float]
    focal: float


def camera_pose(
    x: float, z: float, yaw: float, horizon: float, camera_height: float, width: int, height: int
) -> CameraPose:
    """Camera pose of an agent at floor position ``(x, z)`` rendering ``width`` x ``height`` views.

    :raises ValueError: when a coordinate or angle is not a finite number.
    """
    values = {"x": x, "z": z, "yaw": yaw, "horizon": horizon, "camera_height": camera_height}
    for name, value in values.items():
        if not is_real(value) or not math.isfinite(value):
            raise ValueError(f"{name} is {value!r}; expected a finite number")
    return CameraPose(
        camera_rotation(float(yaw), float(horizon)), (float(x), float(camera_height), float(z)), _focal(width, height)
    )


def check_frame(semantic: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a segmentation and depth pair; returns them as int16 and float32 (no copy when already so).

    :param semantic: ``(H, W)`` integer label ids in ``0 .. NUM_LABELS - 1``.
    :param depth: ``(H, W)`` floating-point depth in metres.
    :raises ValueError: naming the array whose type, shape or values are wrong.
    """
    if not isinstance(semantic, np.ndarray) or semantic.ndim != 2 or not np.issubdtype(semantic.dtype, np.integer):
        what = (
            f"{semantic.dtype} array of shape {semantic.shape}"
            if isinstance(semantic, np.ndarray)
            else type(semantic).__name__
        )
        raise ValueError(f"semantic is a {what}; expected a 2-D integer (H, W) array of label ids")
    if not isinstance(depth, np.ndarray) or depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
        what = f"{depth.dtype} array of shape {depth.shape}" if isinstance(depth, np.ndarray) else type(depth).__name__
        raise ValueError(f"depth is a {what}; expected a 2-D floating-point (H, W) array in metres")
    if semantic.shape != depth.shape:
        raise ValueError(
            f"semantic has shape {semantic.shape} but depth has shape {depth.shape}; expected the same (H, W)"
        )
    if semantic.size and (int(semantic.min()) < 0 or int(semantic.max()) >= NUM_LABELS):
        raise ValueError(
            f"semantic holds labels {int(semantic.min())}..{int(semantic.max())}; expected 0..{NUM_LABELS - 1}"
        )
    return np.ascontiguousarray(semantic, dtype=np.int16), np.ascontiguousarray(depth, dtype=np.float32)


@njit(cache=True, inline="always")
def _point(
    rot: np.ndarray, cx: float, cy: float, cz: float, focal: float, i: int, j: int, H: int, W: int, t: float
) -> tuple[float, float, float]:
    """World point at ray parameter ``t`` of pixel ``(i, j)`` (the renderer's pinhole model)."""
    u = (j + 0.5 - 0.5 * W) / focal
    v = -(i + 0.5 - 0.5 * H) / focal
    px = cx + t * (rot[0, 0] * u + rot[0, 1] * v + rot[0, 2])
    py = cy + t * (rot[1, 0] * u + rot[1, 1] * v + rot[1, 2])
    pz = cz + t * (rot[2, 0] * u + rot[2, 1] * v + rot[2, 2])
    return px, py, pz


@njit(cache=True, inline="always")
def _column(px: float, pz: float, bounds: np.ndarray) -> tuple[int, int]:
    """Cell of a point clamped into ``bounds`` ``(x0, z0, x1, z1)``."""
    x = min(max(px, bounds[0]), bounds[2] - 1e-6)
    z = min(max(pz, bounds[1]), bounds[3] - 1e-6)
    return int((x - bounds[0]) / CELL_SIZE), int((z - bounds[1]) / CELL_SIZE)


@njit(cache=True)
def _insert(
    keys: np.ndarray, bits: np.ndarray, touched: np.ndarray, n_touched: int, key: int, h: int
) -> tuple[int, int]:
    """Set voxel bit ``h`` of ``key`` in the open-addressing table; returns the key's slot and
    the new touched count."""
    mask = keys.shape[0] - 1
    slot = (key * 2654435761) & mask
    while keys[slot] != -1 and keys[slot] != key:
        slot = (slot + 1) & mask
    if keys[slot] == -1:
        keys[slot] = key
        bits[slot] = np.uint64(0)
        touched[n_touched] = slot
        n_touched += 1
    bits[slot] |= np.uint64(1) << np.uint64(h)
    return slot, n_touched


@njit(cache=True, inline="always")
def _bit_count(x: np.uint64, cap: int) -> int:
    """Set bits of ``x``, at most ``cap``."""
    count = 0
    while x != np.uint64(0) and count < cap:
        x &= x - np.uint64(1)
        count += 1
    return count


@njit(cache=True, inline="always")
def _vote_slot(table: np.ndarray, shift: np.uint64, key: int) -> int:
    """Slot of ``key`` in the loser-count table (Fibonacci hashing, linear probing), or the empty
    slot where it goes. An entry is ``(key + 1) << 32 | count``; 0 is empty."""
    tag = np.uint64(key + 1) << np.uint64(32)
    mask = np.int64(table.shape[0] - 1)
    slot = np.int64((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> shift)
    while table[slot] != np.uint64(0) and (table[slot] & ~_VALUE_BITS) != tag:
        slot = (slot + np.int64(1)) & mask
    return slot


@njit(cache=True)
def _rehash(old: np.ndarray, new: np.ndarray, shift: np.uint64) -> None:
    """Move every entry of the loser-count table ``old`` into the (larger, empty) table ``new``."""
    for entry in old:
        if entry != np.uint64(0):
            new[_vote_slot(new, shift, np.int64(entry >> np.uint64(32)) - 1)] = entry


@njit(cache=True, inline="always")
def _class_won(data: np.ndarray, present: np.ndarray, col: int, label: int, cap: int) -> None:
    """A voxel of column ``col`` now has the winner ``label``: one more voxel for its class cell."""
    if label >= NUM_STRUCTURE_LABELS:
        c, ci, cj = label - NUM_STRUCTURE_LABELS, col // data.shape[2], col % data.shape[2]
        if data[c, ci, cj] < cap:
            data[c, ci, cj] += 1
        present[c] = True


@njit(cache=True, inline="always")
def _record_index(page_of: np.ndarray, columns: int, col: int, h: int) -> int:
    """Index of voxel ``(col, h)``'s winner record in ``records``, or -1 while its page is not open."""
    if h == 0:
        return col
    page = page_of[col * _PAGES_PER_COLUMN + (h - 1) // _PAGE]
    return -1 if page < 0 else columns + page * _PAGE + (h - 1) % _PAGE


@njit(cache=True)
def _class_lost(page_of: np.ndarray, records: np.ndarray, data: np.ndarray, col: int, label: int, cap: int) -> None:
    """A voxel of column ``col`` lost the winner ``label``: one voxel less for its class cell.

    Below ``cap`` a cell is the exact count; a saturated one is counted again from the column's
    winner records (the voxel's record already holds its new winner).
    """
    if label < NUM_STRUCTURE_LABELS:
        return
    c, ci, cj = label - NUM_STRUCTURE_LABELS, col // data.shape[2], col % data.shape[2]
    if data[c, ci, cj] < cap:
        data[c, ci, cj] -= 1
        return
    count = 0
    for h in range(NUM_HEIGHT_VOXELS):
        index = _record_index(page_of, data.shape[1] * data.shape[2], col, h)
        if index >= 0 and records[index] != 0 and (records[index] & 0xFF) == label:
            count += 1
    data[c, ci, cj] = min(count, cap)


@njit(cache=True, inline="always")
def _cast_votes(
    page_of: np.ndarray,
    records: np.ndarray,
    n_pages: int,
    table: np.ndarray,
    shift: np.uint64,
    data: np.ndarray,
    present: np.ndarray,
    col: int,
    label: int,
    heights: np.uint64,
    cap: int,
) -> tuple[int, int]:
    """One frame's votes of ``label`` for the voxels ``heights`` (bits) of column ``col``.

    A voxel's winner record (label and count) sits in ``records`` (:func:`_record_index`); the counts of the
    other labels sit in ``table`` keyed by ``voxel * NUM_LABELS + label`` (a winner's entry there
    is stale until it loses). Counts only grow, one at a time, so the new winner is the old one
    or the label just voted: the record is the argmax of the counts with ties to the lower
    label, whatever the order of the votes. Returns the pages in use and the table entries added.
    """
    added = 0
    h = 0
    while heights != np.uint64(0):
        if heights & np.uint64(1):
            index = _record_index(page_of, data.shape[1] * data.shape[2], col, h)
            if index < 0:  # open the page
                page_of[col * _PAGES_PER_COLUMN + (h - 1) // _PAGE] = n_pages
                n_pages += 1
                index = _record_index(page_of, data.shape[1] * data.shape[2], col, h)
            record = np.int64(records[index])
            winner, won = record & 0xFF, record >> 8
            if record == 0:
                records[index] = 1 << 8 | label
                _class_won(data, present, col, label, cap)
            elif winner == label:
                records[index] = min(won + 1, _MAX_VOTES) << 8 | label
            else:
                key = (col * NUM_HEIGHT_VOXELS + h) * NUM_LABELS
                slot = _vote_slot(table, shift, key + label)
                if table[slot] == np.uint64(0):
                    table[slot] = np.uint64(key + label + 1) << np.uint64(32)
                    added += 1
                count = min(np.int64(table[slot] & _VALUE_BITS) + 1, _MAX_VOTES)
                table[slot] = (table[slot] & ~_VALUE_BITS) | np.uint64(count)
                if count > won or (count == won and label < winner):
                    records[index] = count << 8 | label
                    slot = _vote_slot(table, shift, key + winner)
                    if table[slot] == np.uint64(0):
                        added += 1
                    table[slot] = (np.uint64(key + winner + 1) << np.uint64(32)) | np.uint64(won)
                    _class_lost(page_of, records, data, col, winner, cap)
                    _class_won(data, present, col, label, cap)
        heights >>= np.uint64(1)
        h += 1
    return n_pages, added


@njit(cache=True)
def _update_kernel(
    semantic: np.ndarray,
    depth: np.ndarray,
    rot: np.ndarray,
    cx: float,
    cy: float,
    cz: float,
    focal: float,
    bounds: np.ndarray,
    band_lo: float,
    band_hi: float,
    cap: int,
    keys: np.ndarray,
    bits: np.ndarray,
    touched: np.ndarray,
    occupied_bits: np.ndarray,
    occupied_touched: np.ndarray,
    data: np.ndarray,
    present: np.ndarray,
    votes: bool,
    structure_bits: np.ndarray,
    structure_touched: np.ndarray,
    page_of: np.ndarray,
    records: np.ndarray,
    n_pages: int,
    table: np.ndarray,
    shift: np.uint64,
    cast_keys: np.ndarray,
    cast_bits: np.ndarray,
) -> tuple[int, int, int, int]:
    """Project one frame into ``data`` ``(K + 2, L, W)``.

    A (column, class) pair's voxels of this frame collect as bits of one uint64 in a hash table
    keyed by ``column * (K + 1) + class``; the occupied channel, which most pixels feed, has a
    dense uint64 per column instead (``occupied_bits``, zero between frames), and so have the
    structure labels that vote (``structure_bits``, rows Floor, Wall, Agent). Max evidence
    max-merges a pair's count of set bits into its class cell; votes evidence casts a vote per
    set bit (:func:`_cast_votes`). Every channel the frame writes is flagged in ``present``.
    Votes evidence also writes the votes it casts to ``cast_keys`` and ``cast_bits`` (the
    structure rows' indices, then the classes' keys, with their voxel bits), so that the same
    frame can cast them again without its pixels (:func:`_recast_votes`). Returns the votes'
    pages in use, the table entries added, and the structure and class votes written.
    """
    H, W = semantic.shape
    K = data.shape[0] - 2
    Wm = data.shape[2]
    columns = data.shape[1] * Wm
    n_touched = 0
    n_occupied = 0
    n_structure = 0
    last_key, last_slot = -1, 0
    for i in range(H):
        for j in range(W):
            label = semantic[i, j]
            t = depth[i, j]
            if label == CEILING_LABEL or not (t > 0.0 and t <= MAX_DEPTH):
                continue
            px, py, pz = _point(rot, cx, cy, cz, focal, i, j, H, W, t + SURFACE_PUSH)
            ci, cj = _column(px, pz, bounds)
            data[K + 1, ci, cj] = 1
            present[K + 1] = True
            h = min(max(int(py / VOXEL_HEIGHT), 0), NUM_HEIGHT_VOXELS - 1)
            col = ci * Wm + cj
            if label >= NUM_STRUCTURE_LABELS:
                key = col * (K + 1) + label - NUM_STRUCTURE_LABELS
                if key == last_key:  # neighbouring pixels mostly share a column and class: no probe
                    bits[last_slot] |= np.uint64(1) << np.uint64(h)
                else:
                    last_slot, n_touched = _insert(keys, bits, touched, n_touched, key, h)
                    last_key = key
            elif votes:
                index = (label - (label > CEILING_LABEL)) * columns + col  # rows Floor, Wall, Agent
                if structure_bits[index] == np.uint64(0):
                    structure_touched[n_structure] = index
                    n_structure += 1
                structure_bits[index] |= np.uint64(1) << np.uint64(h)
            if label != AGENT_LABEL and band_lo <= py <= band_hi:
                if occupied_bits[col] == np.uint64(0):
                    occupied_touched[n_occupied] = col
                    n_occupied += 1
                occupied_bits[col] |= np.uint64(1) << np.uint64(h)
    for n in range(n_occupied):
        col = occupied_touched[n]
        count = _bit_count(occupied_bits[col], cap)
        ci, cj = col // Wm, col % Wm
        if data[K, ci, cj] < count:
            data[K, ci, cj] = count
        present[K] = True
        occupied_bits[col] = np.uint64(0)
    for n in range(n_structure):
        index = structure_touched[n]
        cast_keys[n], cast_bits[n] = index, structure_bits[index]
        structure_bits[index] = np.uint64(0)
    for n in range(n_touched):
        slot = touched[n]
        key = keys[slot]
        keys[slot] = -1
        if votes:
            cast_keys[n_structure + n], cast_bits[n_structure + n] = key, bits[slot]
            continue
        ch = key % (K + 1)
        col = key // (K + 1)
        count = _bit_count(bits[slot], cap)
        ci, cj = col // Wm, col % Wm
        if data[ch, ci, cj] < count:
            data[ch, ci, cj] = count
        present[ch] = True
    if not votes:
        return n_pages, 0, 0, 0
    n_pages, added = _recast_votes(
        cast_keys, cast_bits, n_structure, n_touched, page_of, records, n_pages, table, shift, data, present, cap
    )
    return n_pages, added, n_structure, n_touched


@njit(cache=True)
def _recast_votes(
    cast_keys: np.ndarray,
    cast_bits: np.ndarray,
    n_structure: int,
    n_classes: int,
    page_of: np.ndarray,
    records: np.ndarray,
    n_pages: int,
    table: np.ndarray,
    shift: np.uint64,
    data: np.ndarray,
    present: np.ndarray,
    cap: int,
) -> tuple[int, int]:
    """Cast a frame's votes as :func:`_update_kernel` wrote them: ``n_structure`` structure rows'
    voxel bits, then ``n_classes`` classes'. Returns the pages in use and the table entries added."""
    K = data.shape[0] - 2
    columns = data.shape[1] * data.shape[2]
    added = 0
    for n in range(n_structure):
        row, col = cast_keys[n] // columns, cast_keys[n] % columns
        n_pages, more = _cast_votes(
            page_of, records, n_pages, table, shift, data, present, col, row + (row >= CEILING_LABEL), cast_bits[n], cap
        )
        added += more
    for n in range(n_structure, n_structure + n_classes):
        ch, col = cast_keys[n] % (K + 1), cast_keys[n] // (K + 1)
        n_pages, more = _cast_votes(
            page_of, records, n_pages, table, shift, data, present, col, ch + NUM_STRUCTURE_LABELS, cast_bits[n], cap
        )
        added += more
    return n_pages, added


@njit(cache=True)
def project_layers(
    semantic: np.ndarray,
    depth: np.ndarray,
    rot: np.ndarray,
    cx: float,
    cy: float,
    cz: float,
    focal: float,
    bounds: np.ndarray,
    layer_of_label: np.ndarray,
    out: np.ndarray,
    pixels: np.ndarray,
) -> None:
    """Mark ``out[layer_of_label[label], i, j] = 1`` for each projected pixel whose label has a layer (>= 0).

    Uses the same back-projection, range and clamping as :class:`SemanticMap`;
    ``pixels[label]`` counts the projected pixels of each label.
    """
    H, W = semantic.shape
    for i in range(H):
        for j in range(W):
            label = semantic[i, j]
            layer = layer_of_label[label]
            t = depth[i, j]
            if layer < 0 or not (t > 0.0 and t <= MAX_DEPTH):
                continue
            px, _, pz = _point(rot, cx, cy, cz, focal, i, j, H, W, t + SURFACE_PUSH)
            ci, cj = _column(px, pz, bounds)
            out[layer, ci, cj] = 1
            pixels[label] += 1


FRAMES_KEPT = {"max": 4096, "votes": 128}
"""Frames a map remembers by evidence mode (:meth:`SemanticMap.update`): under max evidence a
digest each, under votes the votes the frame cast (a few thousand entries of 16 bytes)."""


def _next_power_of_two(n: int) -> int:
    return 1 << max(0, n - 1).bit_length()


class SemanticMap:
    """One agent's top-down semantic map, ``(K + 2, L, W)`` uint8 (see the module docstring).

    :param frame: the map's :class:`MapFrame` (``MapFrame.of(scene)``).
    :param cap: saturation of the voxel counts, 1 .. 254 (1 makes a binary map).
    :param evidence: how frames combine into the class channels, one of :data:`EVIDENCE_MODES`:
        ``"max"`` (per-frame counts, max-merged) or ``"votes"`` (per-voxel label votes).
    :raises ValueError: for a bad frame, cap or evidence mode, or a votes map too large for
        the table's 32-bit keys.
    """

    def __init__(self, frame: MapFrame, cap: int = MAP_CAP, evidence: str = "max") -> None:
        if not isinstance(frame, MapFrame):
            raise ValueError(f"frame is {type(frame).__name__}; expected a MapFrame")
        if not is_integer(cap) or not 1 <= cap <= 254:
            raise ValueError(f"cap is {cap!r}; expected an integer in 1..254")
        if evidence not in EVIDENCE_MODES:
            raise ValueError(f"evidence is {evidence!r}; expected one of {EVIDENCE_MODES}")
        columns = frame.shape[0] * frame.shape[1]
        if evidence == "votes" and columns * NUM_HEIGHT_VOXELS * NUM_LABELS >= 1 << 32:
            raise ValueError(f"a votes map of {frame.shape} cells has too many voxels for 32-bit keys")
        self.frame = frame
        self.cap = int(cap)
        self.evidence = evidence
        self._data = np.zeros((NUM_CHANNELS, *frame.shape), dtype=np.uint8)
        self._present = np.zeros(NUM_CHANNELS, dtype=np.bool_)
        """Channels that may hold a non-zero cell; a flag never clears (under votes a class can
        lose its last voxel, so the flags are then a superset)."""
        self._bounds = np.array(frame.bounds, dtype=np.float64)
        self._keys = np.empty(0, dtype=np.int64)
        self._bits = np.empty(0, dtype=np.uint64)
        self._touched = np.empty(0, dtype=np.int64)
        self._occupied_bits = np.empty(0, dtype=np.uint64)
        self._occupied_touched = np.empty(0, dtype=np.int64)
        # Votes evidence only (see _cast_votes): the structure labels' per-frame voxel bits, each
        # column's pages of winner records and the table of the other labels' counts.
        self._structure_bits = np.empty(0, dtype=np.uint64)
        self._structure_touched = np.empty(0, dtype=np.int64)
        self._page_of = np.empty(0, dtype=np.int32)
        self._records = np.empty(0, dtype=np.uint32)
        self._n_pages = 0
        self._votes = np.empty(0, dtype=np.uint64)
        self._entries = 0
        self._cast_keys = np.empty(0, dtype=np.int64)
        self._cast_bits = np.empty(0, dtype=np.uint64)
        self._frames: Memo[tuple[np.ndarray, np.ndarray, int]] = Memo(FRAMES_KEPT[evidence])
        """Frames projected before, by digest of the frame and pose: under max evidence a frame
        again changes nothing (values only grow, and a max is idempotent), so it is skipped; under
        votes it casts the votes it cast the first time (kept here), without its pixels."""

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(K + 2, L, W)``."""
        return self._data.shape  # type: ignore[return-value]

    @property
    def data(self) -> np.ndarray:
        """A fresh copy of the map, uint8 ``(K + 2, L, W)``."""
        return self._data.copy()

    @property
    def view(self) -> np.ndarray:
        """The map itself as a read-only uint8 ``(K + 2, L, W)`` array, without a copy: it changes
        as the map does (for a reader that is done with it before the next update)."""
        view = self._data.view()
        view.flags.writeable = False
        return view

    @property
    def present(self) -> np.ndarray:
        """Indices of the channels that hold a non-zero cell (a fresh array); under votes evidence
        also a class that lost its last voxel (a superset: readers test the cells anyway)."""
        return np.flatnonzero(self._present)

    def pooled(self, block: int) -> np.ndarray:
        """The map max-pooled over ``block x block`` cells, a fresh uint8 ``(K + 2, L / block, W / block)``
        array (:func:`~sb3_mavsn.mapping.pooling.max_pool`, computed for the present channels only).

        :raises ValueError: for a block that does not divide the map's sides.
        """
        return max_pool(self._data, block, channels=self.present)

    def marked(self, channels: Sequence[int]) -> np.ndarray:
        """Boolean ``(L, W)``: where any of ``channels`` is above 0 (a fresh array).

        :param channels: channel indices, e.g. category indices or :data:`OCCUPIED`.
        :raises ValueError: for a channel outside ``0 .. K + 1``.
        """
        index = np.asarray(channels, dtype=np.int64).reshape(-1)
        if index.size and (index.min() < 0 or index.max() >= NUM_CHANNELS):
            raise ValueError(f"channels {list(channels)!r}; expected indices in 0..{NUM_CHANNELS - 1}")
        index = index[self._present[index]]  # a channel that holds nothing marks nothing
        if len(index) == 1:  # the planner's obstacle layer, every primitive step: no stacked copy
            return self._data[index[0]] > 0
        return (self._data[index] > 0).any(axis=0)

    def _scratch(self, pixels: int) -> None:
        """Size the per-frame tables for one key per pixel (the hash table at load <= 1/2) and the
        occupied channel's per-column bits, on the first frame (maps that only merge need none);
        for votes also the structure labels' bits, the pages and the loser-count table, with room
        for every pixel to open a page and add two entries (the table at load <= 1/2)."""
        votes = self.evidence == "votes"
        columns = self.frame.shape[0] * self.frame.shape[1]
        if self._touched.shape[0] < pixels:
            size = _next_power_of_two(2 * pixels)
            self._keys = np.full(size, -1, dtype=np.int64)
            self._bits = np.zeros(size, dtype=np.uint64)
            self._touched = np.empty(pixels, dtype=np.int64)
            self._structure_touched = np.empty(pixels if votes else 0, dtype=np.int64)
            self._cast_keys = np.empty(pixels if votes else 0, dtype=np.int64)  # a pixel casts one vote at most
            self._cast_bits = np.empty(pixels if votes else 0, dtype=np.uint64)
        if not self._occupied_bits.size:
            self._occupied_bits = np.zeros(columns, dtype=np.uint64)
            self._occupied_touched = np.empty(columns, dtype=np.int64)
            if votes:
                self._structure_bits = np.zeros((NUM_STRUCTURE_LABELS - 1) * columns, dtype=np.uint64)
                self._page_of = np.full(columns * _PAGES_PER_COLUMN, -1, dtype=np.int32)
        if not votes:
            return
        pages = (self._records.shape[0] - columns) // _PAGE
        need = min(self._n_pages + pixels, columns * _PAGES_PER_COLUMN)
        if pages < need:
            records = np.zeros(columns + _PAGE * min(max(need, 2 * pages), columns * _PAGES_PER_COLUMN), np.uint32)
            records[: self._records.shape[0]] = self._records
            self._records = records
        need = 2 * (self._entries + 2 * pixels)
        if self._votes.shape[0] < need:
            table = np.zeros(_next_power_of_two(need), dtype=np.uint64)
            _rehash(self._votes, table, self._shift(table))
            self._votes = table

    @staticmethod
    def _shift(table: np.ndarray) -> np.uint64:
        """Fibonacci hashing's shift for a table of ``2 ** b`` slots: ``64 - b``."""
        return np.uint64(65 - table.shape[0].bit_length())

    @property
    def nbytes(self) -> int:
        """Bytes the map's arrays hold (the map, the per-frame tables, the votes' state and the
        votes of the frames it remembers)."""
        arrays = (self._data, self._keys, self._bits, self._touched, self._occupied_bits, self._occupied_touched)
        votes = (self._structure_bits, self._structure_touched, self._page_of, self._records, self._votes)
        cast = (self._cast_keys, self._cast_bits, *(a for k, b, _ in self._frames.values() for a in (k, b)))
        return sum(a.nbytes for a in arrays + votes + cast)

    def update(
        self,
        semantic: np.ndarray,
        depth: np.ndarray,
        x: float,
        z: float,
        yaw: float,
        horizon: float,
        camera_height: float,
    ) -> None:
        """Project one egocentric frame into the map (max-merge or votes, see the module docstring).

        :param semantic: ``(H, W)`` integer label ids (:mod:`sb3_mavsn.world.labels`).
        :param depth: ``(H, W)`` z-buffer depth in metres, as the renderer's.
        :param x: the camera's world ``x`` (the agent's floor position).
        :param z: the camera's world ``z``.
        :param yaw: degrees, 0 faces ``+z`` and 90 faces ``+x``.
        :param horizon: degrees, positive looks down.
        :param camera_height: camera height above the floor in metres.
        :raises ValueError: for arrays of the wrong type or shape, labels out of range or a
            non-finite pose.
        """
        semantic, depth = check_frame(semantic, depth)
        H, W = semantic.shape
        pose = camera_pose(x, z, yaw, horizon, camera_height, W, H)
        key = array_digest(semantic, depth, salt=tuple(float(v) for v in (x, z, yaw, horizon, camera_height)))
        votes = self.evidence == "votes"
        self._scratch(H * W)
        if key in self._frames:
            cast_keys, cast_bits, n_structure = self._frames.get(key)  # type: ignore[misc]
            if votes:
                self._n_pages, added = _recast_votes(
                    cast_keys, cast_bits, n_structure, len(cast_keys) - n_structure, self._page_of, self._records,
                    self._n_pages, self._votes, self._shift(self._votes), self._data, self._present, self.cap,
                )  # fmt: skip
                self._entries += added
            return
        cx, cy, cz = pose.position
        self._n_pages, added, n_structure, n_classes = _update_kernel(
            semantic, depth, pose.rotation, cx, cy, cz, pose.focal, self._bounds,
            OCCUPIED_MIN_HEIGHT, cy + OCCUPIED_HEADROOM, self.cap,
            self._keys, self._bits, self._touched, self._occupied_bits, self._occupied_touched,
            self._data, self._present, votes,
            self._structure_bits, self._structure_touched, self._page_of, self._records, self._n_pages,
            self._votes, self._shift(self._votes), self._cast_keys, self._cast_bits,
        )  # fmt: skip
        self._entries += added
        cast = n_structure + n_classes
        self._frames.put(key, (self._cast_keys[:cast].copy(), self._cast_bits[:cast].copy(), n_structure))

    def _check_merge(self, other: SemanticMap | None) -> None:
        """Refuse a merge into a votes map, or from a map of another frame."""
        if self.evidence != "max":
            raise ValueError(
                f"this map's evidence is {self.evidence!r}; expected 'max' to merge into it "
                "(a votes map takes frames only; merge it into a max map instead)"
            )
        if other is not None and other.frame != self.frame:
            raise ValueError(f"other map has frame {other.frame}; expected {self.frame}")

    def _checked_array(self, array: object) -> np.ndarray:
        """``array`` if it is a uint8 array of this map's shape.

        :raises ValueError: naming what it is instead.
        """
        if not isinstance(array, np.ndarray) or array.dtype != np.uint8 or array.shape != self._data.shape:
            what = type(array).__name__
            if isinstance(array, np.ndarray):
                what = f"{array.dtype} array of shape {array.shape}"
            raise ValueError(f"other is a {what}; expected a uint8 array of shape {self._data.shape}")
        return array

    def assign_max(self, first: SemanticMap, second: SemanticMap) -> None:
        """Make this max map the element-wise max of two maps, in one pass over the channels any
        of the three holds (e.g. the fused map of the received messages and a votes own map).

        :param first: a :class:`SemanticMap` of the same frame and cap (max or votes).
        :param second: another one.
        :raises ValueError: for a votes map here, another frame or another cap.
        """
        for other in (first, second):
            self._check_merge(other)
            if other.cap != self.cap:
                raise ValueError(f"other map has cap {other.cap}; expected {self.cap}")
        for c in np.flatnonzero(self._present | first._present | second._present):
            np.maximum(first._data[c], second._data[c], out=self._data[c])
        self._present[:] = first._present | second._present
        self._frames.clear()  # cells may have gone down: a frame seen before may raise them again

    def merge(self, other: SemanticMap | np.ndarray) -> None:
        """Merge another agent's map into this max map by element-wise max.

        :param other: a :class:`SemanticMap` of the same frame (max or votes), or a uint8
            ``(K + 2, L, W)`` array with values ``0 .. cap`` (e.g. a decoded message).
        :raises ValueError: for a votes map, another frame, shape or dtype, or values above ``cap``.
        """
        self._check_merge(other if isinstance(other, SemanticMap) else None)
        if isinstance(other, SemanticMap):
            array, channels = other._data, other.present
            peak = int(array.max(initial=0)) if other.cap > self.cap else 0  # else no value can exceed cap
        else:
            array = self._checked_array(other)
            peaks = array.reshape(array.shape[0], -1).max(axis=1, initial=0)
            peak, channels = int(peaks.max(initial=0)), np.flatnonzero(peaks)
        if peak > self.cap:
            raise ValueError(f"other holds values up to {peak}; expected at most cap = {self.cap}")
        for c in channels:  # only the channels the other map holds: most of the K classes are empty
            np.maximum(self._data[c], array[c], out=self._data[c])
        self._present[channels] = True

    def merge_blocks(self, array: np.ndarray, blocks: np.ndarray, patch: int) -> None:
        """:meth:`merge` of ``array`` restricted to some ``patch x patch``-cell blocks (flat indices,
        row-major over the block grid; blocks at the far edges are clipped to the map): what a
        whole merge gives when the rest of ``array`` was merged before.

        :raises ValueError: as :meth:`merge` for an array, or for a block outside the grid.
        """
        self._check_merge(None)
        array = self._checked_array(array)
        blocks = np.asarray(blocks, dtype=np.int64)
        grid = -(-self._data.shape[1] // patch) * -(-self._data.shape[2] // patch)
        if blocks.size and (blocks.min() < 0 or blocks.max() >= grid):
            raise ValueError(
                f"blocks {blocks.tolist()!r}; expected flat indices in 0..{grid - 1} of the {patch}-cell block grid"
            )
        peaks = block_peaks(array, blocks, patch)
        peak = int(peaks.max(initial=0))
        if peak > self.cap:
            raise ValueError(f"other holds values up to {peak}; expected at most cap = {self.cap}")
        merge_blocks(self._data, array, blocks, patch, peaks)
        self._present |= peaks > 0

    def _check_stack(self, stack: np.ndarray) -> None:
        """Refuse a votes map here, or a stack that is not ``(S, K + 2, L, W)`` uint8."""
        self._check_merge(None)
        if not isinstance(stack, np.ndarray) or stack.dtype != np.uint8 or stack.shape[1:] != self._data.shape:
            what = type(stack).__name__
            if isinstance(stack, np.ndarray):
                what = f"{stack.dtype} array of shape {stack.shape}"
            raise ValueError(f"stack is a {what}; expected a uint8 array of shape (S, *{self._data.shape})")

    def assign_max_blocks(self, stack: np.ndarray, blocks: np.ndarray, patch: int, channels: np.ndarray) -> None:
        """Make some ``patch x patch``-cell blocks of this max map the element-wise max of the maps
        in ``stack`` (e.g. each sender's latest message, :class:`~sb3_mavsn.comm.inbox.Inbox`):
        unlike :meth:`merge_blocks` a cell can go down. Only ``channels`` are written; the caller
        knows the others are unchanged in those blocks.

        :param stack: uint8 ``(S, K + 2, L, W)``, values ``0 .. cap``.
        :raises ValueError: for a votes map, a stack of another shape or dtype.
        """
        self._check_stack(stack)
        assign_max_blocks(self._data, stack, blocks, patch, channels)
        self._present[np.asarray(channels, dtype=np.int64)] = True
        self._frames.clear()  # cells may have gone down

    def replace_blocks(
        self, stack: np.ndarray, member: int, array: np.ndarray, blocks: np.ndarray, patch: int, channels: np.ndarray
    ) -> None:
        """Put ``array`` in place of ``stack[member]`` in some blocks and channels, this map being
        the max over ``stack`` before and after (:func:`~sb3_mavsn.mapping.block_merge.replace_blocks`):
        one pass that re-takes the max only where ``member`` held it and went down.

        :raises ValueError: as :meth:`assign_max_blocks`, or for an ``array`` of another shape.
        """
        self._check_stack(stack)
        replace_blocks(self._data, stack, member, self._checked_array(array), blocks, patch, channels)
        self._present[np.asarray(channels, dtype=np.int64)] = True
        self._frames.clear()  # cells may have gone down
