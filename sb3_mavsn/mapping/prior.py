"""The scene-prior knowledge graph: which object categories tend to be found together.

The paper's key-object map marks the targets and "the objects which have a common spatial
relationship with target objects" in the scene-prior graph ``G = (Q, E)``: one node per object
category, one edge per relationship between two categories. This module builds that graph
(an undirected :class:`networkx.Graph`; relationships such as "cup on table" are symmetric
for finding things) from three sources:

* :func:`graph_from_scenes` (the default prior): statistics of our own **training** scenes.
  ``on`` and ``in`` come from each instance's ``relation`` and ``parent``; ``near`` holds
  between two instances of the same room whose floor footprints are at most
  :data:`NEAR_DISTANCE` (0.5 m) apart and that are not parent and child.
* :func:`graph_from_visual_genome`: Visual Genome's ``relationships.json`` (as the paper
  does), through an alias map from VG names to our categories.
* :func:`graph_from_savn_adjacency`: the adjacency matrix that Yang et al. (2018) extracted
  from Visual Genome for the THOR v1 types and SAVN distributes (``objects.txt`` +
  ``edges.csv``).

Weights (scenes and Visual Genome)
----------------------------------
Counting runs over *units*: rooms for scenes, images for Visual Genome. ``n(a)`` is the number
of units holding category ``a``, ``n(a, b)`` the number of units in which some instance of
``a`` and some instance of ``b`` are related (by any counted relation). The edge weight is
the overlap coefficient

    w(a, b) = n(a, b) / min(n(a), n(b))        (in (0, 1], since n(a, b) <= min(n(a), n(b)))

i.e. how often the rarer of the two, when present, is related to the other. An edge is kept
when ``n(a, b) >= min_count`` and ``w >= min_weight``, and, when ``top_k`` is given, when it is
among the ``top_k`` heaviest edges of at least one of its two nodes (ties broken by support,
then catalog order), which keeps hubs such as CounterTop linked to all their objects while
thinning the rest. Edge attributes: ``weight`` (float), ``count`` (``n(a, b)``, units) and
``relations`` (relation kind -> number of related *instance pairs*, e.g.
``{"in": 0, "near": 12, "on": 57}``). The SAVN adjacency has weight 1.0 on every edge,
``count`` = number of original THOR v1 edges merged into it and ``relations = {"adjacency":
count}``. Nodes carry no attributes; ``graph.graph`` records the source and the parameters.

Files
-----
:func:`save_graph` / :func:`load_graph` write and read JSON (node-link layout with a
``format_version``) or GraphML, chosen by the file extension; :func:`load_graph` validates the
nodes (catalog categories) and edge attributes. See ``docs/scene_prior.md`` for the measured
agreement between the sources.
"""

from __future__ import annotations

import copy
import csv
import io
import json
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import ParseError

import networkx as nx
import numpy as np

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.checks import is_int, is_number
from sb3_mavsn.mapping.vg_aliases import DEFAULT_VG_ALIASES, DEFAULT_VG_PREDICATES, THOR_V1_DROPPED, THOR_V1_NAMES
from sb3_mavsn.scenes.families import family_spec, load_scene
from sb3_mavsn.world.labels import CATEGORY_IDS
from sb3_mavsn.world.model import Scene

PRIOR_FORMAT_VERSION = 1
"""Version of the JSON and GraphML layouts; :func:`load_graph` rejects other versions."""
PRIOR_FORMAT = "sb3_mavsn.scene_prior"
"""The ``format`` field of a JSON prior file."""
NEAR_DISTANCE = 0.5
"""Largest horizontal gap (metres) between two footprints that still counts as ``near``."""
SCENE_MIN_COUNT = 3
"""Default ``min_count`` of :func:`graph_from_scenes`: an edge needs related pairs in 3 rooms."""
SCENE_MIN_WEIGHT = 0.1
"""Default ``min_weight`` of :func:`graph_from_scenes`."""
SCENE_TOP_K = 8
"""Default ``top_k`` of :func:`graph_from_scenes`."""
VG_MIN_COUNT = 3
"""Default ``min_count`` of :func:`graph_from_visual_genome` (images)."""
SCENE_RELATIONS = ("on", "in", "near")
"""Relation kinds counted in scenes (the keys of an edge's ``relations``)."""
SAVN_RELATION = "adjacency"
"""The only relation kind of :func:`graph_from_savn_adjacency` graphs."""
DEFAULT_SAVN_FOLDER = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "scene_prior_vg"
"""Where the SAVN prior lies next to a source checkout (``<repo>/../shared/data/scene_prior_vg``)."""

Pair = tuple[str, str]


def _pair(a: str, b: str) -> Pair:
    """The canonical (catalog-ordered) form of an unordered category pair."""
    return (a, b) if CATEGORY_IDS[a] < CATEGORY_IDS[b] else (b, a)


@dataclass
class _Counts:
    """Co-occurrence statistics over units (rooms or images)."""

    kinds: tuple[str, ...]
    units: int = 0
    present: Counter[str] = field(default_factory=Counter)
    """Category -> number of units holding it."""
    related: Counter[Pair] = field(default_factory=Counter)
    """Pair -> number of units in which the pair is related."""
    instances: dict[Pair, Counter[str]] = field(default_factory=dict)
    """Pair -> relation kind -> number of related instance pairs."""

    def add_unit(self, categories: Iterable[str], relations: Iterable[tuple[str, str, str]]) -> None:
        """Count one unit holding ``categories`` and the ``(a, b, kind)`` relations among them."""
        self.units += 1
        self.present.update(set(categories))
        pairs: set[Pair] = set()
        for a, b, kind in relations:
            if a == b:
                continue
            pair = _pair(a, b)
            pairs.add(pair)
            self.instances.setdefault(pair, Counter())[kind] += 1
        self.related.update(pairs)


def _check_thresholds(min_count: int, min_weight: float, top_k: int | None) -> None:
    if not is_int(min_count) or min_count < 1:
        raise ValueError(f"min_count is {min_count!r}; expected an integer >= 1")
    if not 0.0 <= float(min_weight) <= 1.0:
        raise ValueError(f"min_weight is {min_weight!r}; expected a number in [0, 1]")
    if top_k is not None and (not is_int(top_k) or top_k < 1):
        raise ValueError(f"top_k is {top_k!r}; expected None or an integer >= 1")


def _graph_from_counts(
    counts: _Counts, min_count: int, min_weight: float, top_k: int | None, attrs: dict[str, Any]
) -> nx.Graph:
    """Weight, threshold and sparsify ``counts`` into a graph (see the module docstring)."""
    candidates: dict[Pair, float] = {}
    for (a, b), n_ab in counts.related.items():
        weight = n_ab / min(counts.present[a], counts.present[b])
        if n_ab >= min_count and weight >= min_weight:
            candidates[(a, b)] = weight
    kept = set(candidates)
    if top_k is not None:
        ranked: dict[str, list[tuple[float, int, int, Pair]]] = {}
        for (a, b), weight in candidates.items():
            n_ab = counts.related[(a, b)]
            ranked.setdefault(a, []).append((-weight, -n_ab, CATEGORY_IDS[b], (a, b)))
            ranked.setdefault(b, []).append((-weight, -n_ab, CATEGORY_IDS[a], (a, b)))
        kept = {entry[3] for edges in ranked.values() for entry in sorted(edges)[:top_k]}
    graph = nx.Graph(**attrs, units=counts.units)
    graph.add_nodes_from(sorted(counts.present, key=CATEGORY_IDS.__getitem__))
    for a, b in sorted(kept, key=lambda p: (CATEGORY_IDS[p[0]], CATEGORY_IDS[p[1]])):
        instances = counts.instances[(a, b)]
        relations = {kind: int(instances[kind]) for kind in sorted(set(counts.kinds) | set(instances))}
        graph.add_edge(a, b, weight=candidates[(a, b)], count=int(counts.related[(a, b)]), relations=relations)
    return graph


# --------------------------------------------------------------------------- scenes
def _footprint_gaps(rects: np.ndarray) -> np.ndarray:
    """Pairwise horizontal gap (metres, 0 when touching or overlapping) of ``(n, 4)`` footprints."""
    x0, z0, x1, z1 = rects.T
    dx = np.maximum(0.0, np.maximum(x0[None, :] - x1[:, None], x0[:, None] - x1[None, :]))
    dz = np.maximum(0.0, np.maximum(z0[None, :] - z1[:, None], z0[:, None] - z1[None, :]))
    return np.hypot(dx, dz)


def _count_scene(counts: _Counts, scene: Scene, near_distance: float) -> None:
    """Add every room of ``scene`` to ``counts`` as one unit."""
    objects = scene.objects
    for room in range(len(scene.rooms)):
        members = [k for k, obj in enumerate(objects) if obj.room == room]
        relations: list[tuple[str, str, str]] = []
        for k in members:
            obj = objects[k]
            if obj.parent is not None and obj.relation in ("on", "in"):
                relations.append((obj.category, objects[obj.parent].category, obj.relation))
        if len(members) > 1:
            gaps = _footprint_gaps(np.array([objects[k].footprint for k in members], dtype=np.float64))
            for i, j in zip(*np.nonzero(np.triu(gaps <= near_distance, k=1)), strict=True):
                a, b = objects[members[i]], objects[members[j]]
                if a.parent != members[j] and b.parent != members[i]:
                    relations.append((a.category, b.category, "near"))
        counts.add_unit((objects[k].category for k in members), relations)


def graph_from_scene_list(
    scenes: Iterable[Scene],
    *,
    near_distance: float = NEAR_DISTANCE,
    min_count: int = SCENE_MIN_COUNT,
    min_weight: float = SCENE_MIN_WEIGHT,
    top_k: int | None = SCENE_TOP_K,
) -> nx.Graph:
    """The scene-statistics prior of the given scenes (each room is one unit).

    :param scenes: the scenes to count (use training scenes only, or the prior leaks test layouts).
    :param near_distance: largest horizontal gap in metres between two footprints counted as ``near``.
    :param min_count: an edge needs related instance pairs in at least this many rooms.
    :param min_weight: an edge needs at least this weight ``n(a, b) / min(n(a), n(b))``.
    :param top_k: keep only edges among the ``top_k`` heaviest of one of their nodes; ``None`` keeps all.
    :raises ValueError: for a negative ``near_distance`` or thresholds out of range.
    """
    if not float(near_distance) >= 0.0:
        raise ValueError(f"near_distance is {near_distance!r}; expected a non-negative number of metres")
    _check_thresholds(min_count, min_weight, top_k)
    counts = _Counts(SCENE_RELATIONS)
    names = []
    for scene in scenes:
        _count_scene(counts, scene, float(near_distance))
        names.append(scene.name)
    attrs = {
        "source": "scenes",
        "scenes": len(names),
        "near_distance": float(near_distance),
        "min_count": min_count,
        "min_weight": float(min_weight),
        "top_k": top_k,
    }
    return _graph_from_counts(counts, min_count, float(min_weight), top_k, attrs)


def _scene_selection(
    families: tuple[str, ...], split: str, scene_indices: Sequence[int] | Mapping[str, Sequence[int]] | None
) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """``(family, indices)`` per family, checked against ``split``."""
    if isinstance(scene_indices, Mapping):
        unknown = sorted(set(scene_indices) - set(families))
        if unknown:
            raise ValueError(f"scene_indices names families {unknown} that are not among {list(families)}")
        chosen = {f: tuple(scene_indices.get(f, ())) for f in families}
    elif scene_indices is not None:
        if len(families) != 1:
            raise ValueError("a plain list of scene_indices needs exactly one family; pass a mapping family -> indices")
        chosen = {families[0]: tuple(scene_indices)}
    else:
        chosen = {f: family_spec(f).split(split) for f in families}
    for family, indices in chosen.items():
        allowed = set(family_spec(family).split(split))
        outside = [i for i in indices if i not in allowed]
        if outside:
            raise ValueError(f"scene indices {outside} of {family!r} are not in its {split!r} split")
    return tuple((f, tuple(sorted(set(indices)))) for f, indices in chosen.items())


@lru_cache(maxsize=8)
def _cached_scene_graph(
    selection: tuple[tuple[str, tuple[int, ...]], ...],
    split: str,
    near_distance: float,
    min_count: int,
    min_weight: float,
    top_k: int | None,
) -> nx.Graph:
    scenes = (load_scene(family, index) for family, indices in selection for index in indices)
    graph = graph_from_scene_list(
        scenes, near_distance=near_distance, min_count=min_count, min_weight=min_weight, top_k=top_k
    )
    graph.graph.update(families=[family for family, _ in selection], split=split)
    return graph


def graph_from_scenes(
    family_or_families: str | Sequence[str] = ("rooms", "apartments"),
    split: str = "train",
    scene_indices: Sequence[int] | Mapping[str, Sequence[int]] | None = None,
    *,
    near_distance: float = NEAR_DISTANCE,
    min_count: int = SCENE_MIN_COUNT,
    min_weight: float = SCENE_MIN_WEIGHT,
    top_k: int | None = SCENE_TOP_K,
) -> nx.Graph:
    """The default scene prior: relation statistics of the ``split`` scenes of the families.

    Deterministic (scenes are a pure function of family and index) and cached per process, so
    only the first call pays for generating the scenes (about 15-20 s for all training scenes);
    every call returns a fresh deep copy.

    :param family_or_families: one family name or several (``"rooms"``, ``"apartments"``).
    :param split: the split whose scenes are counted; the env's prior must use ``"train"``.
    :param scene_indices: ``None`` for the whole split, a list of indices (one family only) or a
        mapping family -> indices; every index must lie in ``split``.
    :param near_distance: see :func:`graph_from_scene_list`.
    :param min_count: see :func:`graph_from_scene_list`.
    :param min_weight: see :func:`graph_from_scene_list`.
    :param top_k: see :func:`graph_from_scene_list`.
    :raises ValueError: for unknown families or splits, indices outside the split, bad thresholds.
    """
    families = (family_or_families,) if isinstance(family_or_families, str) else tuple(family_or_families)
    if not families or len(set(families)) != len(families):
        raise ValueError(f"family_or_families is {family_or_families!r}; expected distinct family names")
    selection = _scene_selection(families, split, scene_indices)
    _check_thresholds(min_count, min_weight, top_k)
    graph = _cached_scene_graph(selection, split, float(near_distance), min_count, float(min_weight), top_k)
    return copy.deepcopy(graph)


# -------------------------------------------------------------------- Visual Genome
def normalise_vg_name(name: str) -> str:
    """Lowercase, trim and collapse the spaces of a VG object name or predicate; drop a leading article.

    :param name: a raw name such as ``" The  Coffee Cup "``.
    """
    words = name.lower().split()
    if len(words) > 1 and words[0] in ("a", "an", "the"):
        words = words[1:]
    return " ".join(words)


def _singular_forms(name: str) -> list[str]:
    """``name`` followed by the simple singulars of its last word (cups, boxes, berries, knives)."""
    forms = [name]
    if name.endswith("ies"):
        forms.append(name[:-3] + "y")
    if name.endswith("ves"):
        forms += [name[:-3] + "f", name[:-3] + "fe"]
    if name.endswith("es"):
        forms.append(name[:-2])
    if name.endswith("s") and not name.endswith("ss"):
        forms.append(name[:-1])
    return forms


def _check_categories(mapping: Mapping[str, Sequence[str]], what: str) -> dict[str, tuple[str, ...]]:
    """Validate a name -> categories map; a single category may be given as a string."""
    checked: dict[str, tuple[str, ...]] = {}
    for name, targets in mapping.items():
        categories = (targets,) if isinstance(targets, str) else tuple(targets)
        for category in categories:
            if category not in CATEGORY_IDS:
                raise ValueError(f"{what} maps {name!r} to {category!r}, which is not a catalog category")
        checked[name] = categories
    return checked


def _vg_object_name(obj: Any, where: str) -> list[str]:
    """The names of one VG subject/object: ``names`` (current releases) or ``name`` (v1.0-1.2)."""
    if not isinstance(obj, dict):
        raise ValueError(f"malformed Visual Genome file: {where} is {obj!r}, expected an object")
    if "names" in obj:
        names = obj["names"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"malformed Visual Genome file: {where}.names is {names!r}, expected a list of strings")
        return names
    if isinstance(obj.get("name"), str):
        return [obj["name"]]
    raise ValueError(f"malformed Visual Genome file: {where} has neither 'names' nor 'name'")


def graph_from_visual_genome(
    path_to_relationships_json: str | Path,
    aliases: Mapping[str, Sequence[str]] = DEFAULT_VG_ALIASES,
    min_count: int = VG_MIN_COUNT,
    *,
    predicates: Mapping[str, str] | None = DEFAULT_VG_PREDICATES,
    min_weight: float = 0.0,
    top_k: int | None = None,
) -> nx.Graph:
    """The prior counted from Visual Genome's ``relationships.json`` (each image is one unit).

    The file is a JSON list of images ``{"image_id": ..., "relationships": [{"predicate": "ON",
    "subject": {"names": ["cup"], ...}, "object": {"name": "table", ...}, ...}]}``. Names and
    predicates are normalised (:func:`normalise_vg_name`, then simple plurals -> singular);
    names missing from ``aliases`` are skipped, and a subject or object with several names uses
    the first that maps. ``n(a)`` counts the images where ``a`` is the subject or object of any
    relationship, ``n(a, b)`` those with a counted relationship between ``a`` and ``b``. The
    whole file is parsed in memory (the full 2.3 GB release needs a machine with RAM to match).

    :param path_to_relationships_json: the ``relationships.json`` file.
    :param aliases: normalised VG name -> catalog category (or several).
    :param min_count: an edge needs related pairs in at least this many images.
    :param predicates: normalised predicate -> relation kind; unlisted predicates are skipped.
        ``None`` counts every predicate, under its kind in :data:`DEFAULT_VG_PREDICATES` or
        ``"other"``.
    :param min_weight: an edge needs at least this weight.
    :param top_k: as in :func:`graph_from_scene_list`; ``None`` keeps all edges.
    :raises ValueError: if an alias names a category outside the catalog (naming it), the file
        is not valid JSON or not in the relationships layout, or thresholds are out of range.
    :raises FileNotFoundError: if the file is missing.
    """
    alias_map = {normalise_vg_name(k): v for k, v in _check_categories(aliases, "the VG alias map").items()}
    _check_thresholds(min_count, min_weight, top_k)
    chosen = DEFAULT_VG_PREDICATES if predicates is None else predicates
    predicate_map = {normalise_vg_name(k): v for k, v in chosen.items()}
    kinds = {*predicate_map.values(), *(("other",) if predicates is None else ())}
    try:
        images = json.loads(Path(path_to_relationships_json).read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"malformed Visual Genome file {str(path_to_relationships_json)!r}: {exc}") from None
    if not isinstance(images, list):
        raise ValueError("malformed Visual Genome file: expected a JSON list of images")

    def categories(obj: Any, where: str) -> tuple[str, ...]:
        for raw in _vg_object_name(obj, where):
            for form in _singular_forms(normalise_vg_name(raw)):
                if form in alias_map:
                    return alias_map[form]
        return ()

    counts = _Counts(tuple(sorted(kinds)))
    for i, image in enumerate(images):
        relationships = image.get("relationships") if isinstance(image, dict) else None
        if not isinstance(relationships, list):
            raise ValueError(f"malformed Visual Genome file: image [{i}] has no 'relationships' list")
        present: set[str] = set()
        relations: list[tuple[str, str, str]] = []
        for j, rel in enumerate(relationships):
            where = f"image [{i}] (id {image.get('image_id')!r}) relationship [{j}]"
            if not isinstance(rel, dict) or not isinstance(rel.get("predicate"), str):
                raise ValueError(f"malformed Visual Genome file: {where} has no string 'predicate'")
            subjects = categories(rel.get("subject"), f"{where}.subject")
            objects = categories(rel.get("object"), f"{where}.object")
            present.update(subjects, objects)
            predicate = normalise_vg_name(rel["predicate"])
            kind = predicate_map.get(predicate, "other" if predicates is None else None)
            if kind is not None:
                relations += [(a, b, kind) for a in subjects for b in objects]
        counts.add_unit(present, relations)
    attrs = {"source": "visual_genome", "min_count": min_count, "min_weight": float(min_weight), "top_k": top_k}
    return _graph_from_counts(counts, min_count, float(min_weight), top_k, attrs)


# ----------------------------------------------------------------------------- SAVN
def graph_from_savn_adjacency(
    folder: str | Path = DEFAULT_SAVN_FOLDER,
    renames: Mapping[str, Sequence[str]] = THOR_V1_NAMES,
    dropped: Iterable[str] = THOR_V1_DROPPED,
) -> nx.Graph:
    """The Yang et al. / SAVN Visual Genome adjacency over THOR v1 types, in our categories.

    Every name of ``objects.txt`` must be a catalog category, a key of ``renames`` or a member
    of ``dropped`` (the clean rule: nothing is silently lost). Renamed nodes merge into their
    categories (a split type such as ``TableTop`` feeds all its successors), dropped ones vanish
    with their edges, and self-loops (stored or created by a merge) are left out. The stored
    direction is ignored. Every edge has weight 1.0.

    :param folder: the folder holding ``objects.txt`` and ``edges.csv``.
    :param renames: THOR v1 name -> catalog categories it became.
    :param dropped: THOR v1 names with no counterpart.
    :raises ValueError: for a name outside catalog, ``renames`` and ``dropped`` (naming it), a
        rename to a non-catalog category, a duplicate node, or a malformed ``edges.csv``.
    :raises FileNotFoundError: if a file is missing.
    """
    folder = Path(folder)
    rename_map = _check_categories(renames, "the THOR v1 rename map")
    drop = frozenset(dropped)
    nodes: dict[str, tuple[str, ...]] = {}
    lines = (folder / "objects.txt").read_text(encoding="utf-8").splitlines()
    for number, line in enumerate(lines, start=1):
        name = line.strip()
        if not name:
            continue
        if name in nodes:
            raise ValueError(f"objects.txt line {number}: node {name!r} is listed twice")
        if name in rename_map:
            nodes[name] = rename_map[name]
        elif name in CATEGORY_IDS:
            nodes[name] = (name,)
        elif name in drop:
            nodes[name] = ()
        else:
            raise ValueError(
                f"objects.txt line {number}: unknown category {name!r} (not in the catalog, "
                f"the THOR v1 rename map or the drop list)"
            )
    rows = list(csv.reader(io.StringIO((folder / "edges.csv").read_text(encoding="utf-8"))))
    if not rows or [cell.strip() for cell in rows[0]] != ["source", "target"]:
        raise ValueError("malformed edges.csv: the first row must be the header 'source,target'")
    merged: dict[Pair, set[frozenset[str]]] = {}
    for number, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != 2:
            raise ValueError(f"malformed edges.csv line {number}: {row!r}, expected 'source,target'")
        source, target = (cell.strip() for cell in row)
        for name in (source, target):
            if name not in nodes:
                raise ValueError(f"edges.csv line {number}: {name!r} is not a node of objects.txt")
        for a in nodes[source]:
            for b in nodes[target]:
                if a != b:
                    merged.setdefault(_pair(a, b), set()).add(frozenset((source, target)))
    graph = nx.Graph(source="savn", nodes_in_file=len(nodes))
    graph.add_nodes_from(sorted({c for cats in nodes.values() for c in cats}, key=CATEGORY_IDS.__getitem__))
    for (a, b), originals in sorted(merged.items(), key=lambda kv: (CATEGORY_IDS[kv[0][0]], CATEGORY_IDS[kv[0][1]])):
        graph.add_edge(a, b, weight=1.0, count=len(originals), relations={SAVN_RELATION: len(originals)})
    return graph


# ----------------------------------------------------------------------- files
def _check_graph(graph: Any, where: str) -> nx.Graph:
    """Validate a prior graph: undirected, catalog nodes, no self-loops, sane edge attributes."""
    if type(graph) is not nx.Graph:
        raise ValueError(f"{where}: expected an undirected simple graph, got {type(graph).__name__}")
    for node in graph.nodes:
        if node not in CATEGORY_IDS:
            raise ValueError(f"{where}: unknown category node {node!r}")
    for a, b, data in graph.edges(data=True):
        edge = f"{where}: edge {a!r}-{b!r}"
        if a == b:
            raise ValueError(f"{edge} is a self-loop")
        weight = data.get("weight")
        if not is_number(weight) or not 0.0 < weight <= 1.0:
            raise ValueError(f"{edge} has weight {weight!r}; expected a number in (0, 1]")
        count = data.get("count")
        if not is_int(count) or count < 0:
            raise ValueError(f"{edge} has count {count!r}; expected a non-negative integer")
        relations = data.get("relations")
        if not isinstance(relations, dict) or not all(
            isinstance(k, str) and is_int(v) and v >= 0 for k, v in relations.items()
        ):
            raise ValueError(f"{edge} has relations {relations!r}; expected a map kind -> non-negative integer")
        if set(data) - {"weight", "count", "relations"}:
            raise ValueError(f"{edge} has unexpected attributes {sorted(set(data) - {'weight', 'count', 'relations'})}")
    return graph


def _to_json(graph: nx.Graph) -> bytes:
    data = {
        "format": PRIOR_FORMAT,
        "format_version": PRIOR_FORMAT_VERSION,
        "directed": False,
        "multigraph": False,
        "graph": dict(graph.graph),
        "nodes": [{"id": node} for node in graph.nodes],
        "edges": [{"source": a, "target": b, **d} for a, b, d in graph.edges(data=True)],
    }
    return (json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")


def _from_json(raw: bytes, where: str) -> nx.Graph:
    try:
        data = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != PRIOR_FORMAT:
        raise ValueError(f"{where}: not a scene-prior file (expected format {PRIOR_FORMAT!r})")
    if data.get("format_version") != PRIOR_FORMAT_VERSION:
        raise ValueError(f"{where}: format_version {data.get('format_version')!r}, expected {PRIOR_FORMAT_VERSION}")
    if data.get("directed") is not False or data.get("multigraph") is not False:
        raise ValueError(f"{where}: expected an undirected simple graph")
    nodes, edges, attrs = data.get("nodes"), data.get("edges"), data.get("graph")
    if not (isinstance(nodes, list) and isinstance(edges, list) and isinstance(attrs, dict)):
        raise ValueError(f"{where}: expected 'graph' (object), 'nodes' and 'edges' (lists)")
    graph = nx.Graph(**attrs)
    for i, node in enumerate(nodes):
        if not isinstance(node, dict) or set(node) != {"id"} or not isinstance(node["id"], str):
            raise ValueError(f"{where}: nodes[{i}] is {node!r}, expected {{'id': <category>}}")
        graph.add_node(node["id"])
    for i, edge in enumerate(edges):
        if (
            not isinstance(edge, dict)
            or not isinstance(edge.get("source"), str)
            or not isinstance(edge.get("target"), str)
        ):
            raise ValueError(f"{where}: edges[{i}] is {edge!r}, expected string 'source' and 'target'")
        attrs = {k: v for k, v in edge.items() if k not in ("source", "target")}
        for end in (edge["source"], edge["target"]):
            if end not in graph:
                raise ValueError(f"{where}: edges[{i}] names {end!r}, which is not in 'nodes'")
        if graph.has_edge(edge["source"], edge["target"]):
            raise ValueError(f"{where}: edges[{i}] repeats the edge {edge['source']!r}-{edge['target']!r}")
        graph.add_edge(edge["source"], edge["target"], **attrs)
    return graph


def _to_graphml(graph: nx.Graph) -> bytes:
    encoded = nx.Graph(format_version=PRIOR_FORMAT_VERSION, attributes=json.dumps(graph.graph, sort_keys=True))
    encoded.add_nodes_from(graph.nodes)
    for a, b, d in graph.edges(data=True):
        encoded.add_edge(
            a, b, weight=float(d["weight"]), count=int(d["count"]), relations=json.dumps(d["relations"], sort_keys=True)
        )
    return ("\n".join(nx.generate_graphml(encoded)) + "\n").encode("utf-8")


def _from_graphml(path: Path, where: str) -> nx.Graph:
    try:
        encoded = nx.read_graphml(path)
    except (ParseError, nx.NetworkXError, KeyError, ValueError) as exc:
        raise ValueError(f"{where}: not a valid GraphML file ({exc})") from None
    if type(encoded) is not nx.Graph:
        raise ValueError(f"{where}: expected an undirected simple graph, got {type(encoded).__name__}")
    if encoded.graph.get("format_version") != PRIOR_FORMAT_VERSION:
        raise ValueError(
            f"{where}: format_version {encoded.graph.get('format_version')!r}, expected {PRIOR_FORMAT_VERSION}"
        )
    try:
        graph = nx.Graph(**json.loads(encoded.graph.get("attributes", "{}")))
        graph.add_nodes_from(encoded.nodes)
        for a, b, d in encoded.edges(data=True):
            relations = json.loads(d["relations"]) if isinstance(d.get("relations"), str) else d.get("relations")
            graph.add_edge(a, b, **{**d, "relations": relations})
    except (json.JSONDecodeError, TypeError) as exc:
        raise ValueError(f"{where}: malformed JSON-encoded attribute ({exc})") from None
    return graph


def _format_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".json", ".graphml"):
        raise ValueError(f"{str(path)!r}: unknown prior file extension {suffix!r}; expected .json or .graphml")
    return suffix


def save_graph(graph: nx.Graph, path: str | Path) -> None:
    """Write a prior graph atomically as JSON (``.json``) or GraphML (``.graphml``).

    :param graph: a graph from one of the builders (or of the same shape).
    :param path: the destination; its extension picks the format.
    :raises ValueError: for another extension, a missing folder or a graph that would not load.
    """
    path = Path(path)
    suffix = _format_of(path)
    _check_graph(graph, "graph to save")
    atomic_write_bytes(path, _to_json(graph) if suffix == ".json" else _to_graphml(graph))


def load_graph(path: str | Path) -> nx.Graph:
    """Read a prior graph written by :func:`save_graph` and validate it.

    :param path: a ``.json`` or ``.graphml`` file.
    :raises ValueError: for another extension, a malformed file, another format version, an
        unknown category node (naming it) or a bad edge weight, count or relations.
    """
    path = Path(path)
    suffix = _format_of(path)
    where = str(path)
    graph = _from_json(path.read_bytes(), where) if suffix == ".json" else _from_graphml(path, where)
    _check_graph(graph, where)
    for _, _, data in graph.edges(data=True):
        data["weight"] = float(data["weight"])
    return graph


# ----------------------------------------------------------------------- helpers
def related_categories(
    graph: nx.Graph, targets: Iterable[str], k: int | None = None, min_weight: float | None = None
) -> set[str]:
    """The categories linked to any of ``targets`` in ``graph``, the targets themselves excluded.

    This is the paper's second key-object layer: "objects which have a common spatial
    relationship with target objects".

    :param graph: a prior graph.
    :param targets: target category names; one absent from the graph contributes nothing.
    :param k: per target, keep only its ``k`` heaviest neighbours (ties: catalog order); ``None`` keeps all.
    :param min_weight: keep only edges of at least this weight; ``None`` keeps all.
    :raises ValueError: for a target that is not a catalog category or a ``k`` below 1.
    """
    targets = set(targets)
    for target in targets:
        if target not in CATEGORY_IDS:
            raise ValueError(f"target {target!r} is not a catalog category")
    if k is not None and (not is_int(k) or k < 1):
        raise ValueError(f"k is {k!r}; expected None or an integer >= 1")
    related: set[str] = set()
    for target in targets & set(graph.nodes):
        neighbours = [
            (-float(data["weight"]), CATEGORY_IDS[other], other)
            for other, data in graph[target].items()
            if min_weight is None or data["weight"] >= min_weight
        ]
        related.update(name for _, _, name in sorted(neighbours)[:k])
    return related - targets


def edge_overlap(g1: nx.Graph, g2: nx.Graph) -> dict[str, float]:
    """How well two prior graphs agree on the categories they share.

    Both edge sets are restricted to the shared nodes before comparing. ``precision`` is the
    fraction of ``g2``'s edges that ``g1`` has, ``recall`` the fraction of ``g1``'s edges that
    ``g2`` has (so with ``g1`` the reference); ``chance_precision`` and ``chance_recall`` are what
    a random graph with as many edges would score (the edge density over the shared nodes of
    ``g1`` and of ``g2``). Ratios with an empty denominator are 0.0.

    :param g1: the reference graph.
    :param g2: the graph compared with it.
    """
    shared = set(g1.nodes) & set(g2.nodes)

    def restricted(graph: nx.Graph) -> set[frozenset[str]]:
        return {frozenset((a, b)) for a, b in graph.edges if a in shared and b in shared and a != b}

    e1, e2 = restricted(g1), restricted(g2)
    inter, union = len(e1 & e2), len(e1 | e2)
    possible = len(shared) * (len(shared) - 1) // 2

    def ratio(num: int, den: int) -> float:
        return num / den if den else 0.0

    return {
        "shared_nodes": len(shared),
        "edges_g1": len(e1),
        "edges_g2": len(e2),
        "intersection": inter,
        "union": union,
        "jaccard": ratio(inter, union),
        "precision": ratio(inter, len(e2)),
        "recall": ratio(inter, len(e1)),
        "chance_precision": ratio(len(e1), possible),
        "chance_recall": ratio(len(e2), possible),
    }


__all__ = [
    "DEFAULT_SAVN_FOLDER",
    "NEAR_DISTANCE",
    "PRIOR_FORMAT_VERSION",
    "edge_overlap",
    "graph_from_savn_adjacency",
    "graph_from_scene_list",
    "graph_from_scenes",
    "graph_from_visual_genome",
    "load_graph",
    "normalise_vg_name",
    "related_categories",
    "save_graph",
]
