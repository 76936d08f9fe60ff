"""The paper's key-object map: two layers, the targets and the objects related to them.

Layer 0 marks the task's targets, layer 1 the other key objects: the categories related to the
targets in the scene-prior graph, given here as plain category names (a target named in both
sets stays in layer 0 only). Each step, the pixels of key categories in the current
segmentation are back-projected into the map frame exactly as the semantic mapper does, and
every instance of the key categories already on the semantic map (its class channels) is
marked too.

By default the layers hold everything known about the key categories, whether or not it is in
view now. ``in_view_only=True`` follows the paper's text literally instead: the map is all
zero when no key object is in view, and otherwise marks the key objects in view plus the
semantic map's instances of the categories in view only.

The output is uint8 ``(2, L, W)`` with values 0/1, in the frame of the semantic map.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from sb3_mavsn.mapping.semantic_map import SemanticMap, camera_pose, check_frame, project_layers
from sb3_mavsn.world.labels import NUM_LABELS, NUM_STRUCTURE_LABELS, category_label

TARGET_LAYER = 0
RELATED_LAYER = 1


def _names(value: Iterable[str], what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        raise ValueError(f"{what} is the string {value!r}; expected an iterable of category names")
    names = tuple(dict.fromkeys(value))
    for name in names:
        category_label(name)
    return names


class KeyObjectMapper:
    """Builds the two-layer key-object map for one task.

    :param targets: the task's target category names (layer 0).
    :param related: other key category names, e.g. the targets' neighbours in the scene-prior
        graph (layer 1).
    :param in_view_only: follow the paper's text literally (see the module docstring).
    :raises ValueError: for an unknown category name or a plain string instead of names.
    """

    def __init__(self, targets: Iterable[str], related: Iterable[str], in_view_only: bool = False) -> None:
        self.targets = _names(targets, "targets")
        self.related = tuple(name for name in _names(related, "related") if name not in self.targets)
        self.in_view_only = bool(in_view_only)
        self._layer_of_label = np.full(NUM_LABELS, -1, dtype=np.int8)
        for layer, names in ((TARGET_LAYER, self.targets), (RELATED_LAYER, self.related)):
            for name in names:
                self._layer_of_label[category_label(name)] = layer
        self._labels = [
            np.array([category_label(n) for n in names], dtype=np.int64) for names in (self.targets, self.related)
        ]

    def compute(
        self,
        semantic_map: SemanticMap,
        semantic: np.ndarray,
        depth: np.ndarray,
        x: float,
        z: float,
        yaw: float,
        horizon: float,
        camera_height: float,
    ) -> np.ndarray:
        """The key-object map of the current frame and map, a fresh uint8 ``(2, L, W)`` array.

        :param semantic_map: the agent's semantic map (its frame is the output's frame).
        :param semantic: ``(H, W)`` integer label ids of the current view.
        :param depth: ``(H, W)`` z-buffer depth in metres of the current view.
        :param x: the camera's world ``x``.
        :param z: the camera's world ``z``.
        :param yaw: degrees, 0 faces ``+z``.
        :param horizon: degrees, positive looks down.
        :param camera_height: camera height above the floor in metres.
        :raises ValueError: for a wrong map, arrays of the wrong type or shape, or a bad pose.
        """
        if not isinstance(semantic_map, SemanticMap):
            raise ValueError(f"semantic_map is {type(semantic_map).__name__}; expected a SemanticMap")
        semantic, depth = check_frame(semantic, depth)
        H, W = semantic.shape
        pose = camera_pose(x, z, yaw, horizon, camera_height, W, H)
        frame = semantic_map.frame
        out = np.zeros((2, *frame.shape), dtype=np.uint8)
        pixels = np.zeros(NUM_LABELS, dtype=np.int64)
        cx, cy, cz = pose.position
        bounds = np.array(frame.bounds, dtype=np.float64)
        project_layers(
            semantic, depth, pose.rotation, cx, cy, cz, pose.focal, bounds, self._layer_of_label, out, pixels
        )
        for layer, labels in enumerate(self._labels):
            if self.in_view_only:
                labels = labels[pixels[labels] > 0]
            if labels.size:
                out[layer] |= semantic_map.marked(labels - NUM_STRUCTURE_LABELS)
        return out
