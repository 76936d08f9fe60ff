"""The options of a MAVSN environment, validated once, shared by every env class.

Every method of the paper is one setting of these options, so baselines and ablations need
no new environment; the methods registry (:mod:`sb3_mavsn.methods`) names each method's
options, policy and shipped weights, for example:

==========================  ==================================================================
method                      options
==========================  ==================================================================
Ours                        ``action_mode="subgoal", observation="map", sharing="comm"``
Central / Central w/o SP.   ``sharing="central"`` (``prior=False``)
Ours w/o SP.                ``prior=False``
Ours w/o HieDec.            ``action_mode="primitive"``
Random                      ``observation="rgb", sharing="none", action_mode="primitive"``
==========================  ==================================================================

The paper's setting adds ``segmentation="learned", codec="autoencoder"`` to every map method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from sb3_mavsn.checks import is_int, is_number
from sb3_mavsn.comm.inbox import RECEIVED_MAPS
from sb3_mavsn.envs.spaces import PoseCodec, SubgoalGrid
from sb3_mavsn.perception.segmenters import SEGMENTERS
from sb3_mavsn.perception.teammates import check_radius
from sb3_mavsn.planning.bfs import OBSTACLE_MODELS
from sb3_mavsn.scenes.families import family_spec
from sb3_mavsn.scenes.tasks import OBJECT_SETS, TASK_SET_SIZES

ACTION_MODES = ("subgoal", "primitive")
OBSERVATIONS = ("map", "rgb")
SHARING = ("comm", "central", "none")
SEGMENTATIONS = SEGMENTERS
CODECS = ("autoencoder", "raw")
MAP_EVIDENCE = ("auto", "max", "votes")
MAP_EXTENT = {"rooms": 8.0, "apartments": 12.0}
"""Side of the square every map of a family covers (metres): the largest scene fits."""
SUBGOAL_CELL = 0.5
"""Side of a sub-goal cell and of a policy-map cell (metres): ``G = extent / 0.5``."""


@dataclass(frozen=True)
class EnvConfig:
    """All options of a MAVSN environment (see the module docstring and the README).

    :param family: ``"rooms"`` or ``"apartments"``.
    :param split: task split, ``"train"`` or ``"test"``.
    :param objects: ``"known"`` or ``"unknown"`` target set (test split only for unknown).
    :param num_agents: N, 1 .. 5.
    :param action_mode: ``"subgoal"`` (``Discrete(G * G)`` cells, BFS low level, up to
        ``macro_steps`` primitive steps per env step) or ``"primitive"`` (the 7 actions).
    :param observation: ``"map"`` (semantic + key-object maps, pose, last action, remaining
        targets) or ``"rgb"`` (egocentric RGB, last action and remaining targets; the pose too
        with sub-goal actions).
    :param sharing: ``"comm"`` (encoded maps to agents in the sender's communication area),
        ``"central"`` (every agent sees the merged map of all) or ``"none"``.
    :param prior: use the scene-prior graph for the key-object map and the reward.
    :param segmentation: ``"oracle"`` (renderer labels), ``"learned"`` (the shipped network of
        every learned-label result in the README), ``"learned-v2"``, ``"learned-v3"``, ``"learned-v4"``
        or ``"learned-v5"`` (the shipped networks trained on generated scenes: better labels,
        docs/perception.md).
    :param codec: message codec of ``sharing="comm"``: the lossless ``"raw"`` map (default)
        or the shipped ``"autoencoder"`` (the paper's channel: int8 codes, 88x smaller than the
        raw map, test IoU 0.95, see its model card). Raw is the default because the
        autoencoder halves the env's throughput on a CPU; bytes are counted either way.
    :param map_evidence: how an agent's own map combines frames
        (:data:`~sb3_mavsn.mapping.semantic_map.EVIDENCE_MODES`): ``"max"`` (one frame's labels,
        max-merged), ``"votes"`` (per-voxel label votes over frames, so one wrong frame does not
        flip a voxel) or ``"auto"`` (default): votes with a learned segmentation, max with
        the oracle, whose labels are exact (see :attr:`evidence`).
    :param received_maps: how a receiver of ``sharing="comm"`` combines the messages it hears
        (:data:`~sb3_mavsn.comm.inbox.RECEIVED_MAPS`): ``"max"`` (default, the setting of every
        result in the README) max-merges every message, so a label its sender has since given
        up stays; ``"latest"`` keeps each sender's latest message, so it fades
        (docs/perception.md, "Received labels that fade").
    :param teammate_radius: metres: when above 0 (and N > 1) every agent broadcasts its grid
        position every primitive step (3 bytes to each other agent, counted) and labels
        ``Agent`` every pixel whose point lies within this distance of a teammate, so a
        teammate's body mislabelled by a learned segmenter marks no class on the map
        (:mod:`~sb3_mavsn.perception.teammates`, docs/perception.md, "Teammates in view");
        0 (default, every result in the README): off.
    :param resolution: egocentric image side in pixels.
    :param max_steps: primitive-step budget of an episode (the episode is truncated then).
    :param macro_steps: d, the most primitive steps per sub-goal.
    :param max_cycles: decision budget (``step()`` calls) of an episode, PettingZoo's
        ``max_cycles``: the episode is truncated after that many; ``None`` (default): no limit
        but ``max_steps``.
    :param alpha: weight of the target-distance term of the paper's reward.
    :param beta: weight of the key-object-distance term.
    :param found_reward: extra reward to an agent for each target its Found finds (default 0).
    :param success_reward: extra reward to every agent when the task succeeds (default 0).
    :param step_penalty: reward subtracted per primitive step taken (default 0).
    :param horizon: camera horizon the low-level planner keeps (degrees).
    :param planner_obstacles: how the low level's BFS reads the occupied map
        (:data:`~sb3_mavsn.planning.bfs.OBSTACLE_MODELS`): ``"cells"`` (default, the setting of
        every result in the README) keeps the agent's radius from every point of an occupied
        5 cm cell, which closes some passages the agent fits through; ``"centres"`` keeps it from
        the cells' centres and remembers, for the rest of the episode, each grid point where a
        MoveAhead hit the scene (docs/methods.md, "The planner's obstacles").
    :param task_range: ``(start, stop)``: use only these tasks of the set (e.g. to hold some
        training tasks out for evaluation); ``None`` uses all.
    """

    family: str = "rooms"
    split: str = "train"
    objects: str = "known"
    num_agents: int = 1
    action_mode: str = "subgoal"
    observation: str = "map"
    sharing: str = "comm"
    prior: bool = True
    segmentation: str = "oracle"
    codec: str = "raw"
    map_evidence: str = "auto"
    received_maps: str = "max"
    teammate_radius: float = 0.0
    resolution: int = 128
    max_steps: int = 500
    macro_steps: int = 10
    max_cycles: int | None = None
    alpha: float = 0.7
    beta: float = 0.3
    found_reward: float = 0.0
    success_reward: float = 0.0
    step_penalty: float = 0.0
    horizon: int = 30
    planner_obstacles: str = "cells"
    task_range: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        family_spec(self.family)
        if self.objects not in OBJECT_SETS or (self.family, self.split, self.objects) not in TASK_SET_SIZES:
            raise ValueError(
                f"no task set for split {self.split!r} and objects {self.objects!r}; "
                f"expected split 'train' or 'test' and objects {OBJECT_SETS} ('unknown' only for 'test')"
            )
        for name, allowed in (
            ("action_mode", ACTION_MODES),
            ("observation", OBSERVATIONS),
            ("sharing", SHARING),
            ("segmentation", SEGMENTATIONS),
            ("codec", CODECS),
            ("map_evidence", MAP_EVIDENCE),
            ("received_maps", RECEIVED_MAPS),
            ("planner_obstacles", OBSTACLE_MODELS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} is {getattr(self, name)!r}; expected one of {allowed}")
        for name, low, high in (
            ("num_agents", 1, 5),
            ("resolution", 16, 512),
            ("max_steps", 1, 100_000),
            ("macro_steps", 1, 100),
        ):
            value = getattr(self, name)
            if not is_int(value) or not low <= value <= high:
                raise ValueError(f"{name} is {value!r}; expected an integer in {low}..{high}")
        cycles = self.max_cycles
        bad_cycles = not is_int(cycles) or not 1 <= cycles <= 100_000
        if cycles is not None and bad_cycles:
            raise ValueError(f"max_cycles is {cycles!r}; expected None or an integer in 1..100000")
        for name in ("alpha", "beta", "found_reward", "success_reward", "step_penalty"):
            value = getattr(self, name)
            if not is_number(value) or not math.isfinite(value):
                raise ValueError(f"{name} is {value!r}; expected a finite number")
        if self.horizon not in (-30, 0, 30, 60):
            raise ValueError(f"horizon is {self.horizon!r}; expected one of (-30, 0, 30, 60)")
        if self.task_range is not None:
            size = TASK_SET_SIZES[(self.family, self.split, self.objects)]
            start, stop = self.task_range
            if not (isinstance(start, int) and isinstance(stop, int) and 0 <= start < stop <= size):
                raise ValueError(
                    f"task_range is {self.task_range!r}; expected (start, stop) with 0 <= start < stop <= {size}"
                )
            object.__setattr__(self, "task_range", (start, stop))
        object.__setattr__(self, "teammate_radius", check_radius(self.teammate_radius))
        if not isinstance(self.prior, bool):
            raise ValueError(f"prior is {self.prior!r}; expected True or False")

    @property
    def evidence(self) -> str:
        """The own maps' evidence mode, ``"max"`` or ``"votes"`` (``map_evidence`` with ``"auto"`` resolved)."""
        if self.map_evidence != "auto":
            return self.map_evidence
        return "max" if self.segmentation == "oracle" else "votes"

    @property
    def grid(self) -> int:
        """G: sub-goal cells (and policy-map cells) per side."""
        return round(MAP_EXTENT[self.family] / SUBGOAL_CELL)

    @property
    def subgoals(self) -> SubgoalGrid:
        """The sub-goal grid (action <-> cell <-> point)."""
        return SubgoalGrid(self.grid, SUBGOAL_CELL)

    @property
    def poses(self) -> PoseCodec:
        """The pose coding of the map observation."""
        return PoseCodec(MAP_EXTENT[self.family])

    @classmethod
    def from_kwargs(cls, **kwargs: object) -> EnvConfig:
        """Build from keyword options, naming any unknown option.

        :raises ValueError: for an unknown option or a bad value.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"unknown option(s) {unknown}; expected some of {sorted(known)}")
        return cls(**kwargs)  # type: ignore[arg-type]
