"""The learned segmenter's model: region proposals from RGB-D, classified by a small graph network.

Segmentation runs in two steps, like an instance segmenter (the paper's Mask R-CNN) but
much cheaper:

1. **Regions** (in :func:`region_graph`, compiled): neighbouring pixels join one region when
   their log-chromaticity ``log(1 + c) - mean_c log(1 + c)`` agrees (the renderer's
   shading, textures and distance fall-off are multiplicative, so chromaticity is nearly
   constant over one object instance) and their depth is continuous. On test frames these
   regions are almost exactly the object instances: labelling each region with its
   ground-truth majority label scores mIoU ~0.98. With :attr:`NetConfig.faces` they are also
   split where the surface turns between level and upright (a white ceiling from a white wall,
   a box's top from its front), which raises that figure to ~0.99.
2. **Classification** (:class:`RegionNet`, torch): every region gets
   :data:`BASE_FEATURES` descriptors (:func:`region_graph`: colour, chromaticity, brightness
   and texture statistics, metric size from depth, image position, camera-frame height), or
   :data:`NUM_FEATURES` with exact extents and occlusion (:attr:`NetConfig.extents`);
   an MLP embeds them, rounds of message passing mix in the embeddings of adjacent regions
   (all neighbours, the ones below -- what an object stands on -- and the ones above; or a
   narrow projection of them, :attr:`NetConfig.message`), and a linear layer gives per-region
   logits. Every pixel takes its region's label.

The network therefore reads depth as well as colour (the agents are RGB-D; the paper
segments RGB alone).
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import asdict, dataclass

import numba
import numpy as np
import torch
from torch import nn

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.weights_io import load_payload
from sb3_mavsn.world.camera import FIELD_OF_VIEW_DEG

NUM_FEATURES = 33
"""Descriptors per region with extents (see :func:`region_graph`)."""
BASE_FEATURES = 30
"""Descriptors per region without extents: the first 30 (:attr:`NetConfig.extents`)."""
OCCLUSION_STEP = 0.05
"""Depth step (metres) across a region boundary above which the nearer side occludes the farther."""
HEIGHT_FEATURES = slice(24, 27)
"""The descriptors that are heights: a region's mean, lowest and highest point (see :func:`region_graph`)."""
NUM_RELATIONS = 3
"""Edge kinds between adjacent regions: any neighbour, the neighbour below, the neighbour above."""
MIN_BATCH_ROWS = 4
"""Fewest rows :meth:`RegionNet.predict` runs the network on (padding rows of zeros, no edges).

torch's CPU matrix products compute a row of one, two or three rows along other paths than a row of
four or more, whose values are the same bit for bit in any batch of four or more (measured for every
batch size 4..400 at several offsets); so a frame's labels do not depend on which frames share its
pass, which lets :class:`~sb3_mavsn.perception.learned.LearnedSegmenter` reuse them."""
CHROMA_TOLERANCE = 0.02
"""Largest log-chromaticity step inside one region (plus ``1 / (1 + brightness)`` for quantisation noise)."""
DEPTH_TOLERANCE = 0.06
"""Largest relative depth step inside one region (plus 2 cm)."""
LEVEL_NORMAL = math.cos(math.radians(45.0))
"""Smallest ``|cos|`` of the angle between a pixel's surface normal and the world's vertical at which
:func:`region_graph` with ``faces`` takes the surface as level (floor, ceiling, a top) rather than upright."""
FACE_MIN_PIXELS = 16
"""Fewest pixels of a face that :func:`region_graph` with ``faces`` keeps as a region of its own; a
smaller piece (the pixels along a crease, whose normal straddles two faces) rejoins the largest
piece of the region it was cut from, so that faces cost few regions."""
_LOG1P = np.log1p(np.arange(256, dtype=np.float32))
_BRIGHTNESS = np.arange(766) / 765.0
_BY_SUM = np.stack(
    [_BRIGHTNESS, np.log(_BRIGHTNESS + 0.01), CHROMA_TOLERANCE + 1.0 / (255.0 * _BRIGHTNESS + 1.0)], axis=1
).astype(np.float32)
"""Per channel sum ``0..765``: brightness in [0, 1], log-brightness, chromaticity tolerance of a pixel."""
_UNIT_RGB = np.arange(256) / 255.0
"""Each channel value's ``value / 255.0`` (float64): a table, not a division per pixel."""


@dataclass(frozen=True)
class NetConfig:
    """Architecture hyper-parameters (stored beside the weights as plain types).

    :param num_labels: output classes.
    :param hidden: width of the region embeddings.
    :param rounds: message-passing rounds between adjacent regions.
    :param upright: the height descriptors are heights above the camera along the world's
        vertical (from the camera horizon, which every agent knows), not along the image's
        vertical axis. Weights written before this option load with ``False``.
    :param floor: the height descriptors are heights above the *floor* (the camera's height,
        which every agent knows, added), so that one network reads the same heights behind
        the rooms' 1.5 m and the apartments' 0.9 m cameras. Needs ``upright``; weights written
        before this option load with ``False``.
    :param extents: the network reads :data:`NUM_FEATURES` descriptors, the last three being
        the region's exact extents along the camera's lateral and (level) forward axes and the
        share of its boundary where a nearer region occludes it; without it the first
        :data:`BASE_FEATURES` (and :func:`region_graph` does not compute the others). Weights
        written before this option load with ``False``.
    :param message: width of what a region sends its neighbours in a round (a linear projection of
        its embedding); 0 sends the embedding itself. A round's mixing layer reads
        ``hidden + NUM_RELATIONS * width`` inputs, most of a frame's cost, so a narrow message
        pays for a wider embedding. Weights written before this option load with 0.
    :param faces: regions are also split where the surface turns between level and upright
        (:func:`region_graph`); needs ``upright`` (the world's vertical comes from the camera
        horizon). Weights written before this option load with ``False``.
    """

    num_labels: int
    hidden: int = 256
    rounds: int = 2
    upright: bool = False
    floor: bool = False
    extents: bool = False
    message: int = 0
    faces: bool = False

    @property
    def num_features(self) -> int:
        """Descriptors per region the network reads."""
        return NUM_FEATURES if self.extents else BASE_FEATURES

    @property
    def message_width(self) -> int:
        """Width of one relation's message: :attr:`message`, or :attr:`hidden` where it is 0."""
        return self.message or self.hidden

    def to_dict(self) -> dict[str, object]:
        """Plain-type form for the weights file."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> NetConfig:
        """Inverse of :meth:`to_dict`.

        :raises ValueError: if a field is missing or malformed.
        """
        try:
            config = cls(
                int(data["num_labels"]),  # type: ignore[call-overload]
                int(data["hidden"]),  # type: ignore[call-overload]
                int(data["rounds"]),  # type: ignore[call-overload]
                bool(data.get("upright", False)),
                bool(data.get("floor", False)),
                bool(data.get("extents", False)),
                int(data.get("message", 0)),  # type: ignore[call-overload]
                bool(data.get("faces", False)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"architecture metadata is malformed: {exc!r}") from None
        if (
            min(config.num_labels, config.hidden) <= 0
            or min(config.rounds, config.message) < 0
            or ((config.floor or config.faces) and not config.upright)
        ):
            raise ValueError(f"architecture metadata is malformed: {data!r}")
        return config


@dataclass(frozen=True)
class RegionGraph:
    """Regions of a batch of frames and their adjacency.

    ``regions`` ``(N, H, W)`` int64 holds batch-wide region ids (frame ``k``'s ids follow
    frame ``k - 1``'s); ``features`` ``(R, NUM_FEATURES)`` float32; ``edges`` ``(E, 2)``
    int64 ``(region, neighbour)`` pairs; ``weights`` ``(E, NUM_RELATIONS)`` float32, each
    relation's weights summing to 1 over a region's neighbours (or 0 where it has none).
    """

    regions: np.ndarray
    features: np.ndarray
    edges: np.ndarray
    weights: np.ndarray

    @property
    def num_regions(self) -> int:
        """``R``."""
        return len(self.features)


class RegionNet(nn.Module):
    """Per-region logits from region descriptors and their adjacency (see module docstring)."""

    def __init__(self, config: NetConfig) -> None:
        super().__init__()
        self.config = config
        h, f, m = config.hidden, config.num_features, config.message_width
        self.register_buffer("feature_mean", torch.zeros(f))
        self.register_buffer("feature_std", torch.ones(f))
        self.embed = nn.Sequential(nn.Linear(f, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        self.mix = nn.ModuleList(nn.Linear(h + NUM_RELATIONS * m, h) for _ in range(config.rounds))
        self.send = nn.ModuleList(nn.Linear(h, m) for _ in range(config.rounds if config.message else 0))
        self.classifier = nn.Linear(h, config.num_labels)

    def set_normalisation(self, features: np.ndarray) -> None:
        """Standardise inputs with the mean and spread of training ``features`` ``(R, num_features)``."""
        x = torch.as_tensor(features, dtype=torch.float32)
        self.feature_mean.copy_(x.mean(dim=0))
        self.feature_std.copy_(x.std(dim=0).clamp_min(1e-4))

    def forward(self, features: torch.Tensor, edges: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Logits ``(R, num_labels)`` for :class:`RegionGraph` arrays as tensors."""
        e = self.embed((features - self.feature_mean) / self.feature_std)
        src, dst = edges[:, 0], edges[:, 1]
        r, m = len(e), self.config.message_width
        for k, layer in enumerate(self.mix):
            said = self.send[k](e) if self.config.message else e
            sent = (said[dst].unsqueeze(1) * weights.unsqueeze(2)).reshape(-1, NUM_RELATIONS * m)
            messages = e.new_zeros(r, NUM_RELATIONS * m).index_add_(0, src, sent)
            e = e + torch.relu(layer(torch.cat([e, messages], dim=1)))
        return self.classifier(e)

    @torch.inference_mode()
    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        horizons: np.ndarray | None = None,
        camera_heights: np.ndarray | None = None,
    ) -> np.ndarray:
        """Labels ``(N, H, W)`` int16 for ``rgb`` ``(N, H, W, 3)`` uint8 and ``depth`` ``(N, H, W)`` metres.

        :param horizons: ``(N,)`` camera horizons in degrees; needed by an :attr:`NetConfig.upright` network.
        :param camera_heights: ``(N,)`` camera heights above the floor in metres; needed by an
            :attr:`NetConfig.floor` network.
        :raises ValueError: if an upright network gets no horizons, or a floor network no camera heights.
        """
        if self.config.upright and horizons is None:
            raise ValueError("this segmenter reads heights along the world's vertical; pass the camera horizons")
        if self.config.floor and camera_heights is None:
            raise ValueError("this segmenter reads heights above the floor; pass the camera heights")
        graph = region_graph(
            rgb,
            depth,
            horizons if self.config.upright else None,
            camera_heights if self.config.floor else None,
            self.config.extents,
            self.config.faces,
        )
        labels = self.graph_logits(graph).argmax(dim=1).to(torch.int16).numpy()
        return labels[graph.regions]

    def graph_logits(self, graph: RegionGraph) -> torch.Tensor:
        """Logits ``(R, num_labels)`` of a graph's regions, each the same bit for bit whatever
        other frames share the graph (padded to :data:`MIN_BATCH_ROWS` rows)."""
        features = graph.features
        if len(features) < MIN_BATCH_ROWS:
            padding = np.zeros((MIN_BATCH_ROWS - len(features), features.shape[1]), features.dtype)
            features = np.concatenate([features, padding])
        logits = self(torch.from_numpy(features), torch.from_numpy(graph.edges), torch.from_numpy(graph.weights))
        return logits[: graph.num_regions]


def region_graph(
    rgb: np.ndarray,
    depth: np.ndarray,
    horizons: np.ndarray | None = None,
    camera_heights: np.ndarray | None = None,
    extents: bool = False,
    faces: bool = False,
) -> RegionGraph:
    """Regions, descriptors and adjacency of a batch of frames.

    With ``faces`` every region is split further into its level and its upright pixels
    (:func:`_level_pixels`, from depth and the camera horizon), pieces under
    :data:`FACE_MIN_PIXELS` rejoining the largest piece of their region (:func:`_split_faces`).

    Descriptors of a region (pixels ``p``, depth ``d`` in metres, focal length ``f`` pixels):
    ``log |p|``; mean, min and max ``d``; log metric width, height (bounding box times mean
    ``d / f``) and area (``sum (d / f)^2``); mean RGB in [0, 1]; mean log-chromaticity (3);
    mean and spread of log-brightness and the brightest pixel; top and bottom row, distance
    to the nearer side and width (fractions of the frame); mean row; whether it touches the
    frame border; log fill ratio of its bounding box; log aspect ratio; mean, min and max
    height above the camera (``-row offset / f * d`` along the image's vertical, or along the
    world's vertical from ``horizons`` ``(N,)`` in degrees; above the floor when the
    ``camera_heights`` ``(N,)`` in metres are given) and the log of its extent; mean
    brightness step between horizontal and between vertical neighbours (texture); then,
    with ``extents`` (:data:`NUM_FEATURES` in all), the log of the region's lateral extent
    ``max - min`` of ``(column offset / f) d`` plus one pixel's footprint ``mean d / f``, the
    log of its extent along the level forward axis (plus 1 cm), and the share of its
    boundary pixel pairs where the neighbour is nearer by more than :data:`OCCLUSION_STEP`
    (occluded, so its sizes are lower bounds).
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    n, h, w, _ = rgb.shape
    focal = 0.5 * w / math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)
    tilt = np.zeros(n) if horizons is None else np.radians(np.asarray(horizons, dtype=np.float64).reshape(n))
    lift = None if camera_heights is None else np.asarray(camera_heights, dtype=np.float32).reshape(n)
    regions = np.empty((n, h, w), dtype=np.int64)
    features, edges, weights = [], [], []
    offset = 0
    not_level = np.zeros((h, w), dtype=np.bool_)
    for k in range(n):
        terms = _pixel_terms(rgb[k], _LOG1P, _BY_SUM)
        count = _find_regions(terms, depth[k], not_level, regions[k])
        if faces:
            level = _level_pixels(depth[k], focal, math.sin(tilt[k]), math.cos(tilt[k]))
            count = _split_faces(terms, depth[k], level, regions[k], count)
        f, pairs = _describe(
            rgb[k], terms, depth[k], regions[k], count, focal, math.sin(tilt[k]), math.cos(tilt[k]), extents
        )
        if lift is not None:
            f[:, HEIGHT_FEATURES] += lift[k]
        e, wt = _adjacency(pairs, count)
        features.append(f)
        edges.append(e + offset)
        weights.append(wt)
        regions[k] += offset
        offset += count
    return RegionGraph(regions, np.concatenate(features), np.concatenate(edges), np.concatenate(weights))


def _adjacency(pairs: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique ``(region, neighbour)`` edges, sorted, and their per-relation weights from boundary pixel pairs."""
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, NUM_RELATIONS), dtype=np.float32)
    return _edges_and_weights(pairs, count)


@numba.njit(cache=True, nogil=True)
def _edges_and_weights(pairs: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`_adjacency` for non-empty ``pairs`` ``(P, 3)``: an edge's relation-``k`` weight is its
    share of its region's boundary pairs of relation ``k`` (relation 0 counts every pair)."""
    keys = pairs[:, 0] * count + pairs[:, 1]
    order = np.argsort(keys)
    edges = np.empty((len(keys), 2), dtype=np.int64)
    counts = np.zeros((len(keys), NUM_RELATIONS))
    totals = np.zeros((count, NUM_RELATIONS))
    unique, previous = -1, -1
    for j in order:
        if keys[j] != previous:
            unique += 1
            previous = keys[j]
            edges[unique, 0], edges[unique, 1] = pairs[j, 0], pairs[j, 1]
        kind = pairs[j, 2]
        counts[unique, 0] += 1.0
        totals[pairs[j, 0], 0] += 1.0
        if kind > 0:
            counts[unique, kind] += 1.0
            totals[pairs[j, 0], kind] += 1.0
    unique += 1
    weights = np.empty((unique, NUM_RELATIONS), dtype=np.float32)
    for e in range(unique):
        for k in range(NUM_RELATIONS):
            weights[e, k] = counts[e, k] / max(totals[edges[e, 0], k], 1.0)
    return edges[:unique], weights


@numba.njit(cache=True, nogil=True)
def _root(parent: np.ndarray, i: int) -> int:  # pragma: no cover - compiled
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True)
def _pixel_terms(rgb: np.ndarray, log1p: np.ndarray, by_sum: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Per pixel: log-chromaticity (3), then :data:`_BY_SUM` of its channel sum (3)."""
    h, w, _ = rgb.shape
    out = np.empty((h, w, 6), dtype=np.float32)
    for y in range(h):
        for x in range(w):
            r, g, b = rgb[y, x, 0], rgb[y, x, 1], rgb[y, x, 2]
            mean_log = (log1p[r] + log1p[g] + log1p[b]) / np.float32(3.0)
            out[y, x, 0] = log1p[r] - mean_log
            out[y, x, 1] = log1p[g] - mean_log
            out[y, x, 2] = log1p[b] - mean_log
            total = np.int64(r) + np.int64(g) + np.int64(b)
            out[y, x, 3] = by_sum[total, 0]
            out[y, x, 4] = by_sum[total, 1]
            out[y, x, 5] = by_sum[total, 2]
    return out


@numba.njit(cache=True, nogil=True)
def _same_region(terms: np.ndarray, depth: np.ndarray, y: int, x: int, v: int, u: int) -> bool:  # pragma: no cover
    tol = max(terms[y, x, 5], terms[v, u, 5])
    for c in range(3):
        if abs(terms[y, x, c] - terms[v, u, c]) > tol:
            return False
    d1, d2 = depth[y, x], depth[v, u]
    return abs(d1 - d2) <= DEPTH_TOLERANCE * min(d1, d2) + 0.02


@numba.njit(cache=True, nogil=True)
def _find_regions(
    terms: np.ndarray, depth: np.ndarray, level: np.ndarray, out: np.ndarray
) -> int:  # pragma: no cover - compiled
    """Connected regions of 4-neighbours that :func:`_same_region` joins and that agree on
    ``level`` ``(H, W)`` bool (all ``False``: colour and depth alone decide); writes ids
    ``0..count-1`` into ``out`` ``(H, W)``, numbered in raster order of each region's first pixel.

    One raster pass gives each pixel its left or upper neighbour's provisional label (or a new
    one) and links the two labels where both neighbours join it; the root of a set is its
    smallest label, which belongs to the region's first pixel, so the numbering is canonical.
    """
    h, w = depth.shape
    parent = np.empty(h * w, dtype=np.int64)
    labels = 0
    for y in range(h):
        for x in range(w):
            left = x > 0 and level[y, x] == level[y, x - 1] and _same_region(terms, depth, y, x, y, x - 1)
            up = y > 0 and level[y, x] == level[y - 1, x] and _same_region(terms, depth, y, x, y - 1, x)
            if left:
                label = out[y, x - 1]
                if up and out[y - 1, x] != label:  # one label: nothing to link (most pixels)
                    a, b = _root(parent, label), _root(parent, out[y - 1, x])
                    parent[max(a, b)] = min(a, b)
            elif up:
                label = out[y - 1, x]
            else:
                label = labels
                parent[label] = label
                labels += 1
            out[y, x] = label
    compact = np.empty(labels, dtype=np.int64)
    count = 0
    for label in range(labels):
        root = _root(parent, label)
        if root == label:
            compact[label] = count
            count += 1
        else:
            compact[label] = compact[root]
    for y in range(h):
        for x in range(w):
            out[y, x] = compact[out[y, x]]
    return count


@numba.njit(cache=True, nogil=True)
def _level_pixels(depth: np.ndarray, focal: float, sin_tilt: float, cos_tilt: float) -> np.ndarray:  # pragma: no cover
    """``(H, W)`` bool: whether each pixel's surface is level (:data:`LEVEL_NORMAL`).

    The normal is the cross product of the steps to a horizontal and a vertical neighbour's
    point in camera coordinates (right, image up, forward), each step taken on the side where
    depth jumps least (so that it stays on the pixel's own surface at an object's edge); the
    world's vertical in camera coordinates is ``(0, cos_tilt, -sin_tilt)``.
    """
    h, w = depth.shape
    forward = depth.astype(np.float64)
    right = np.empty((h, w))
    up = np.empty((h, w))
    for y in range(h):
        row = -(y + 0.5 - h / 2) / focal
        for x in range(w):
            right[y, x] = (x + 0.5 - w / 2) / focal * forward[y, x]
            up[y, x] = row * forward[y, x]
    out = np.zeros((h, w), dtype=np.bool_)
    for y in range(h):
        for x in range(w):
            d = depth[y, x]
            x0 = x if x + 1 < w and (x == 0 or abs(depth[y, x + 1] - d) <= abs(depth[y, x - 1] - d)) else x - 1
            y0 = y if y + 1 < h and (y == 0 or abs(depth[y + 1, x] - d) <= abs(depth[y - 1, x] - d)) else y - 1
            ux, uy, uz = right[y, x0 + 1] - right[y, x0], up[y, x0 + 1] - up[y, x0], forward[y, x0 + 1] - forward[y, x0]
            vx, vy, vz = right[y0 + 1, x] - right[y0, x], up[y0 + 1, x] - up[y0, x], forward[y0 + 1, x] - forward[y0, x]
            nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            out[y, x] = norm > 0.0 and abs(ny * cos_tilt - nz * sin_tilt) > LEVEL_NORMAL * norm
    return out


@numba.njit(cache=True, nogil=True)
def _split_faces(
    terms: np.ndarray, depth: np.ndarray, level: np.ndarray, regions: np.ndarray, count: int
) -> int:  # pragma: no cover - compiled
    """Split ``regions`` ``(H, W)`` (``count`` ids from :func:`_find_regions`) in place into the
    pieces that also agree on ``level``; a piece under :data:`FACE_MIN_PIXELS` joins the largest
    piece of its region (the first of equals). Ids are renumbered in raster order of each
    region's first pixel; returns their count."""
    h, w = depth.shape
    pieces = np.empty((h, w), dtype=np.int64)
    num_pieces = _find_regions(terms, depth, level, pieces)
    size = np.zeros(num_pieces, dtype=np.int64)
    whole = np.empty(num_pieces, dtype=np.int64)
    for y in range(h):
        for x in range(w):
            size[pieces[y, x]] += 1
            whole[pieces[y, x]] = regions[y, x]
    largest = np.full(count, -1, dtype=np.int64)
    for p in range(num_pieces):
        if largest[whole[p]] < 0 or size[p] > size[largest[whole[p]]]:
            largest[whole[p]] = p
    ids = np.full(num_pieces, -1, dtype=np.int64)
    out = 0
    for y in range(h):
        for x in range(w):
            p = pieces[y, x]
            if size[p] < FACE_MIN_PIXELS:
                p = largest[whole[p]]
            if ids[p] < 0:
                ids[p] = out
                out += 1
            regions[y, x] = ids[p]
    return out


@numba.njit(cache=True, nogil=True)
def _describe(
    rgb: np.ndarray,
    terms: np.ndarray,
    depth: np.ndarray,
    regions: np.ndarray,
    count: int,
    focal: float,
    sin_tilt: float,
    cos_tilt: float,
    extents: bool,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Region descriptors ``(count, NUM_FEATURES or BASE_FEATURES)`` (with or without ``extents``) and
    boundary pairs ``(P, 3)`` (region, neighbour, relation); ``sin_tilt``, ``cos_tilt`` of the
    camera horizon (0 and 1: heights along the image's vertical)."""
    h, w = depth.shape
    acc = np.zeros((count, 16))
    n = np.zeros(count)
    lo = np.full((count, 6), np.inf)  # row, column, depth, camera height, lateral, forward
    hi = np.full((count, 7), -np.inf)  # the same, then brightness
    boundary = np.zeros(count)  # boundary pixel pairs
    occluded = np.zeros(count)  # those where the neighbour is nearer
    pairs = np.empty((4 * h * w, 3), dtype=np.int64)
    n_pairs = 0
    for y in range(h):
        row_height = -(y + 0.5 - h / 2) / focal * cos_tilt - sin_tilt  # a row's height per metre of depth
        row_forward = cos_tilt - (y + 0.5 - h / 2) / focal * sin_tilt  # its level forward distance per metre
        for x in range(w):
            r = regions[y, x]
            d = np.float64(depth[y, x])
            lb = np.float64(terms[y, x, 4])
            yc = row_height * d
            n[r] += 1
            lo[r, 0], hi[r, 0] = min(lo[r, 0], y), max(hi[r, 0], y)
            lo[r, 1], hi[r, 1] = min(lo[r, 1], x), max(hi[r, 1], x)
            lo[r, 2], hi[r, 2] = min(lo[r, 2], d), max(hi[r, 2], d)
            lo[r, 3], hi[r, 3] = min(lo[r, 3], yc), max(hi[r, 3], yc)
            hi[r, 6] = max(hi[r, 6], terms[y, x, 3])
            if extents:
                xl = (x + 0.5 - w / 2) / focal * d
                fw = row_forward * d
                lo[r, 4], hi[r, 4] = min(lo[r, 4], xl), max(hi[r, 4], xl)
                lo[r, 5], hi[r, 5] = min(lo[r, 5], fw), max(hi[r, 5], fw)
            acc[r, 0] += d
            acc[r, 1] += (d / focal) ** 2
            for c in range(3):
                acc[r, 2 + c] += _UNIT_RGB[rgb[y, x, c]]
                acc[r, 5 + c] += terms[y, x, c]
            acc[r, 8] += lb
            acc[r, 9] += lb * lb
            acc[r, 10] += y
            acc[r, 11] += yc
            if x + 1 < w:
                s = regions[y, x + 1]
                if s == r:
                    acc[r, 12] += abs(lb - terms[y, x + 1, 4])
                    acc[r, 13] += 1
                else:
                    pairs[n_pairs] = (r, s, 0)
                    pairs[n_pairs + 1] = (s, r, 0)
                    n_pairs += 2
                    if extents:
                        _count_occlusion(d, np.float64(depth[y, x + 1]), r, s, boundary, occluded)
            if y + 1 < h:
                s = regions[y + 1, x]
                if s == r:
                    acc[r, 14] += abs(lb - terms[y + 1, x, 4])
                    acc[r, 15] += 1
                else:
                    pairs[n_pairs] = (r, s, 1)  # s lies below r
                    pairs[n_pairs + 1] = (s, r, 2)  # r lies above s
                    n_pairs += 2
                    if extents:
                        _count_occlusion(d, np.float64(depth[y + 1, x]), r, s, boundary, occluded)
    out = np.zeros((count, NUM_FEATURES if extents else BASE_FEATURES), dtype=np.float32)
    for r in range(count):
        m = n[r]
        md = acc[r, 0] / m
        bw, bh = hi[r, 1] - lo[r, 1] + 1, hi[r, 0] - lo[r, 0] + 1
        mb = acc[r, 8] / m
        out[r, 0] = math.log(m)
        out[r, 1], out[r, 2], out[r, 3] = md, lo[r, 2], hi[r, 2]
        out[r, 4] = math.log(bw * md / focal)
        out[r, 5] = math.log(bh * md / focal)
        out[r, 6] = math.log(acc[r, 1])
        for c in range(6):
            out[r, 7 + c] = acc[r, 2 + c] / m
        out[r, 13] = mb
        out[r, 14] = math.sqrt(max(acc[r, 9] / m - mb * mb, 0.0))
        out[r, 15] = hi[r, 6]
        out[r, 16], out[r, 17] = lo[r, 0] / h, hi[r, 0] / h
        out[r, 18] = min(lo[r, 1], w - 1 - hi[r, 1]) / w
        out[r, 19] = bw / w
        out[r, 20] = acc[r, 10] / m / h
        out[r, 21] = 1.0 if lo[r, 0] == 0 or lo[r, 1] == 0 or hi[r, 1] == w - 1 or hi[r, 0] == h - 1 else 0.0
        out[r, 22] = math.log(m / (bw * bh))
        out[r, 23] = math.log(bw / bh)
        out[r, 24], out[r, 25], out[r, 26] = acc[r, 11] / m, lo[r, 3], hi[r, 3]
        out[r, 27] = acc[r, 12] / max(acc[r, 13], 1.0)
        out[r, 28] = acc[r, 14] / max(acc[r, 15], 1.0)
        out[r, 29] = math.log(hi[r, 3] - lo[r, 3] + 0.01)
        if extents:
            out[r, 30] = math.log(hi[r, 4] - lo[r, 4] + md / focal)
            out[r, 31] = math.log(hi[r, 5] - lo[r, 5] + 0.01)
            out[r, 32] = occluded[r] / max(boundary[r], 1.0)
    return out, pairs[:n_pairs]


@numba.njit(cache=True, nogil=True)
def _count_occlusion(
    d1: float, d2: float, r: int, s: int, boundary: np.ndarray, occluded: np.ndarray
) -> None:  # pragma: no cover - compiled
    """One boundary pixel pair of regions ``r`` (depth ``d1``) and ``s`` (``d2``): both count it,
    and the farther one counts it as occluded when the step exceeds :data:`OCCLUSION_STEP`."""
    boundary[r] += 1
    boundary[s] += 1
    if d2 < d1 - OCCLUSION_STEP:
        occluded[r] += 1
    elif d1 < d2 - OCCLUSION_STEP:
        occluded[s] += 1


WEIGHTS_FORMAT = "sb3_mavsn.regionnet/1"
"""Tag stored in every weights file; a file without it is rejected."""


def save_weights(path: str | os.PathLike[str], net: RegionNet, meta: dict[str, object]) -> None:
    """Write ``net`` atomically as ``{"format", "config", "meta", "state_dict"}`` (plain tensors and types).

    The file loads with ``torch.load(path, weights_only=True)``.
    """
    payload = {
        "format": WEIGHTS_FORMAT,
        "config": net.config.to_dict(),
        "meta": dict(meta),
        "state_dict": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_weights(path: str | os.PathLike[str]) -> tuple[RegionNet, dict[str, object]]:
    """The network (eval mode) and metadata stored at ``path``.

    :raises ValueError: if the file is missing, unreadable, not a weights file of this format,
        or its tensors do not fit the stored architecture.
    """
    path = os.fspath(path)
    payload = load_payload(path, "segmenter", WEIGHTS_FORMAT)
    config = NetConfig.from_dict(payload.get("config") or {})
    net = RegionNet(config)
    try:
        net.load_state_dict(payload["state_dict"])
    except (KeyError, RuntimeError, TypeError) as exc:
        raise ValueError(f"segmenter weights file {path!r} does not match its architecture: {exc}") from None
    meta = payload.get("meta")
    return net.eval(), dict(meta) if isinstance(meta, dict) else {}
