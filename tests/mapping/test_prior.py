"""The scene-prior graph: its three builders, file round trips, validation and helpers."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import networkx as nx
import pytest

from sb3_mavsn.mapping.prior import (
    NEAR_DISTANCE,
    PRIOR_FORMAT_VERSION,
    edge_overlap,
    graph_from_savn_adjacency,
    graph_from_scene_list,
    graph_from_scenes,
    graph_from_visual_genome,
    load_graph,
    normalise_vg_name,
    related_categories,
    save_graph,
)
from sb3_mavsn.mapping.vg_aliases import DEFAULT_VG_ALIASES, THOR_V1_DROPPED, THOR_V1_NAMES
from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.labels import CATEGORY_IDS
from sb3_mavsn.world.model import Scene

VG_FIXTURE = Path(__file__).parent / "fixtures" / "vg_relationships_tiny.json"
SAVN_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "scene_prior_vg"
SUBSET = [60, 61, 90, 91]
"""Two training bedrooms and two training bathrooms of the ``rooms`` family."""


def _edges(graph: nx.Graph) -> dict[frozenset[str], dict]:
    return {frozenset((a, b)): d for a, b, d in graph.edges(data=True)}


def _assert_same(g1: nx.Graph, g2: nx.Graph) -> None:
    assert list(g1.nodes) == list(g2.nodes)
    assert _edges(g1) == _edges(g2)
    assert g1.graph == g2.graph
    for _, _, d in g2.edges(data=True):
        assert type(d["weight"]) is float and type(d["count"]) is int


def _weighted(edges: list[tuple[str, str, float]]) -> nx.Graph:
    graph = nx.Graph(source="test")
    for a, b, w in edges:
        graph.add_edge(a, b, weight=w, count=1, relations={"on": 1})
    return graph


@pytest.fixture(scope="module")
def subset_graph() -> nx.Graph:
    return graph_from_scenes("rooms", "train", SUBSET, min_count=1)


@pytest.fixture(scope="module")
def vg_graph() -> nx.Graph:
    return graph_from_visual_genome(VG_FIXTURE, min_count=1)


# ---------------------------------------------------------------- scene statistics
def test_scene_subset_holds_the_known_prior_edges(subset_graph: nx.Graph) -> None:
    # The catalog puts bedroom pillows on the bed (or an armchair) and toilet paper mostly on
    # the toilet; both hold in these four rooms.
    bed_pillow = subset_graph.edges["Bed", "Pillow"]
    assert bed_pillow["weight"] == 1.0 and bed_pillow["relations"]["on"] >= 2 and bed_pillow["count"] == 2
    assert subset_graph.edges["Toilet", "ToiletPaper"]["relations"]["on"] >= 1
    assert not subset_graph.has_edge("Bed", "Toilet")  # never in the same room
    assert subset_graph.graph["units"] == 4 and subset_graph.graph["split"] == "train"
    assert set(subset_graph.nodes) <= set(CATEGORY_IDS)
    for a, b, d in subset_graph.edges(data=True):
        assert a != b and 0.0 < d["weight"] <= 1.0
        assert set(d["relations"]) == {"on", "in", "near"} and sum(d["relations"].values()) >= d["count"] >= 1


def test_scene_graph_is_deterministic_and_returns_fresh_copies(subset_graph: nx.Graph) -> None:
    scenes = [load_scene("rooms", i) for i in SUBSET]
    again = graph_from_scene_list(scenes, min_count=1)
    assert _edges(again) == _edges(subset_graph) and list(again.nodes) == list(subset_graph.nodes)
    fresh = graph_from_scenes("rooms", "train", SUBSET, min_count=1)
    fresh.edges["Bed", "Pillow"]["relations"]["on"] = -1
    fresh.remove_node("Bed")
    _assert_same(graph_from_scenes("rooms", "train", list(reversed(SUBSET)), min_count=1), subset_graph)


def test_scene_thresholds_thin_the_graph(subset_graph: nx.Graph) -> None:
    thinner = graph_from_scenes("rooms", "train", SUBSET, min_count=1, min_weight=0.6, top_k=2)
    assert set(_edges(thinner)) < set(_edges(subset_graph))
    assert all(d["weight"] >= 0.6 for _, _, d in thinner.edges(data=True))
    assert graph_from_scenes("rooms", "train", SUBSET).number_of_edges() == 0  # default min_count 3 > 2 rooms


def _near_room() -> list[Scene]:
    scene = box_room(
        6.0,
        6.0,
        objects=[
            ("Sofa", (0.5, 0.0, 0.5, 2.0, 0.8, 1.3)),
            ("Pillow", (0.7, 0.8, 0.6, 1.0, 1.0, 0.9)),
            ("FloorLamp", (2.4, 0.0, 0.5, 2.75, 1.6, 0.85)),  # 0.4 m from the sofa
            ("GarbageCan", (0.5, 0.0, 1.9, 0.8, 0.5, 2.2)),  # 0.6 m from the sofa
        ],
    )
    objects = list(scene.objects)
    objects[1] = dataclasses.replace(objects[1], parent=0)
    return [dataclasses.replace(scene, objects=tuple(objects))]


def test_scene_relations_on_a_hand_made_room() -> None:
    graph = graph_from_scene_list(_near_room(), min_count=1, min_weight=0.0, top_k=None)
    assert NEAR_DISTANCE == 0.5
    assert set(_edges(graph)) == {frozenset(("Sofa", "Pillow")), frozenset(("Sofa", "FloorLamp"))}
    assert graph.edges["Sofa", "Pillow"]["relations"] == {"in": 0, "near": 0, "on": 1}  # parent-child is not near
    assert graph.edges["Sofa", "FloorLamp"]["relations"] == {"in": 0, "near": 1, "on": 0}
    closer = graph_from_scene_list(_near_room(), near_distance=0.3, min_count=1, min_weight=0.0, top_k=None)
    assert set(_edges(closer)) == {frozenset(("Sofa", "Pillow"))}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scene_indices": [20]}, r"\[20\].*not in its 'train' split"),
        ({"split": "val"}, "split 'val'"),
        ({"family_or_families": "castles"}, "castles"),
        ({"family_or_families": ("rooms", "apartments"), "scene_indices": [0]}, "exactly one family"),
        ({"scene_indices": {"apartments": [0]}, "family_or_families": "rooms"}, "apartments"),
        ({"scene_indices": [0], "min_count": 0}, "min_count"),
        ({"scene_indices": [0], "top_k": 0}, "top_k"),
        ({"scene_indices": [0], "min_weight": 2.0}, "min_weight"),
    ],
)
def test_scene_builder_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        graph_from_scenes(**{"family_or_families": "rooms", **kwargs})


@pytest.mark.expensive
def test_full_training_prior_and_its_agreement_with_savn() -> None:
    graph = graph_from_scenes()
    assert graph.number_of_nodes() == len(CATEGORY_IDS) and graph.graph["scenes"] == 140
    for a, b in [("Bed", "Pillow"), ("Toilet", "ToiletPaper"), ("TVStand", "Television"), ("CounterTop", "Microwave")]:
        assert graph.edges[a, b]["weight"] > 0.5
    if not SAVN_DIR.is_dir():
        pytest.skip(f"shared SAVN prior not found at {SAVN_DIR}")
    overlap = edge_overlap(graph, graph_from_savn_adjacency(SAVN_DIR))
    assert overlap["precision"] > 2 * overlap["chance_precision"]


# -------------------------------------------------------------------- Visual Genome
def test_visual_genome_counts_both_name_layouts(vg_graph: nx.Graph) -> None:
    assert vg_graph.graph["units"] == 5
    assert set(vg_graph.nodes) == {
        "Cup",
        "DiningTable",
        "CoffeeTable",
        "SideTable",
        "Pillow",
        "Sofa",
        "Television",
        "RemoteControl",
        "Mug",
        "CounterTop",
        "HousePlant",
        "GarbageCan",
        "Chair",
    }
    # "cup ON table" (names) and "cup on top of dining table" (name); three images hold a cup
    # and three a dining table ("table" stands for all three table types).
    assert vg_graph.edges["Cup", "DiningTable"] == {
        "weight": 2 / 3,
        "count": 2,
        "relations": {"in": 0, "near": 0, "on": 2},
    }
    assert vg_graph.edges["Pillow", "Sofa"]["weight"] == 1.0 and vg_graph.edges["Pillow", "Sofa"]["count"] == 3
    assert vg_graph.has_edge("Cup", "SideTable") and vg_graph.has_edge("Mug", "CounterTop")  # first mapped name
    assert vg_graph.edges["HousePlant", "GarbageCan"]["relations"]["near"] == 1
    assert not vg_graph.has_edge("Television", "RemoteControl")  # "has" is not a spatial predicate


def test_visual_genome_thresholds_and_predicates() -> None:
    assert set(_edges(graph_from_visual_genome(VG_FIXTURE, min_count=2))) == {
        frozenset(("Cup", "DiningTable")),
        frozenset(("Pillow", "Sofa")),
    }
    assert set(_edges(graph_from_visual_genome(VG_FIXTURE))) == {frozenset(("Pillow", "Sofa"))}
    every = graph_from_visual_genome(VG_FIXTURE, min_count=1, predicates=None)
    assert every.edges["Television", "RemoteControl"]["relations"] == {"in": 0, "near": 0, "on": 0, "other": 1}
    only_near = graph_from_visual_genome(VG_FIXTURE, min_count=1, predicates={"Next To": "near"})
    assert set(_edges(only_near)) == {frozenset(("HousePlant", "GarbageCan"))}


def test_vg_names_normalise() -> None:
    assert normalise_vg_name("  The  Coffee   CUP ") == "coffee cup"
    assert all(name == normalise_vg_name(name) for name in DEFAULT_VG_ALIASES)
    assert all(c in CATEGORY_IDS for cats in DEFAULT_VG_ALIASES.values() for c in cats)


def test_alias_to_an_unknown_category_is_named() -> None:
    with pytest.raises(ValueError, match="Chalice"):
        graph_from_visual_genome(VG_FIXTURE, aliases={"cup": "Chalice"})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[{", "malformed Visual Genome file"),
        ('{"image_id": 1}', "JSON list of images"),
        ('[{"image_id": 1}]', "no 'relationships' list"),
        ('[{"image_id": 7, "relationships": [{"subject": {"name": "cup"}}]}]', "id 7.*'predicate'"),
        (
            '[{"image_id": 7, "relationships": [{"predicate": "on", "subject": {"name": "cup"}, "object": {}}]}]',
            r"relationship \[0\]\.object has neither",
        ),
        (
            '[{"image_id": 7, "relationships": [{"predicate": "on", "subject": {"names": "cup"}, "object": {}}]}]',
            "names is 'cup'",
        ),
    ],
)
def test_malformed_visual_genome_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "relationships.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        graph_from_visual_genome(path)


# ----------------------------------------------------------------------------- SAVN
def _savn_folder(tmp_path: Path, objects: str, edges: str) -> Path:
    (tmp_path / "objects.txt").write_text(objects)
    (tmp_path / "edges.csv").write_text(edges)
    return tmp_path


def test_savn_rename_merge_and_drop_rules(tmp_path: Path) -> None:
    folder = _savn_folder(
        tmp_path,
        "TableTop\nMug\nMirror\nButterKnife\nLamp\n",
        "source,target\nMug,TableTop\nTableTop,Mug\nMug,Mug\nMirror,Mug\nButterKnife,TableTop\nLamp,Mug\n",
    )
    graph = graph_from_savn_adjacency(folder)
    tables = ("DiningTable", "CoffeeTable", "SideTable")
    assert set(graph.nodes) == {*tables, "Mug", "Knife", "DeskLamp", "FloorLamp"}
    expected = {frozenset((t, other)) for t in tables for other in ("Mug", "Knife")}
    assert set(_edges(graph)) == expected | {frozenset(("Mug", "DeskLamp")), frozenset(("Mug", "FloorLamp"))}
    assert graph.edges["Mug", "DiningTable"] == {"weight": 1.0, "count": 1, "relations": {"adjacency": 1}}


def test_savn_shared_data() -> None:
    if not SAVN_DIR.is_dir():
        pytest.skip(f"shared SAVN prior not found at {SAVN_DIR}")
    graph = graph_from_savn_adjacency(SAVN_DIR)
    names = [n.strip() for n in (SAVN_DIR / "objects.txt").read_text().splitlines() if n.strip()]
    assert len(names) == 83 and all(n in CATEGORY_IDS or n in THOR_V1_NAMES or n in THOR_V1_DROPPED for n in names)
    assert set(graph.nodes) <= set(CATEGORY_IDS) and nx.number_of_selfloops(graph) == 0
    assert all(d["weight"] == 1.0 for _, _, d in graph.edges(data=True))
    for a, b in [("Toilet", "ToiletPaper"), ("Bed", "Pillow"), ("Television", "RemoteControl")]:
        assert graph.has_edge(a, b)
    assert {"DiningTable", "Knife", "DeskLamp"} <= set(graph.nodes) and "Mirror" not in graph


@pytest.mark.parametrize(
    ("objects", "edges", "match"),
    [
        ("Mug\nSpaceship\n", "source,target\n", "line 2: unknown category 'Spaceship'"),
        ("Mug\nMug\n", "source,target\n", "'Mug' is listed twice"),
        ("Mug\nBowl\n", "from,to\nMug,Bowl\n", "header"),
        ("Mug\nBowl\n", "source,target\nMug,Bowl,Cup\n", "line 2"),
        ("Mug\nBowl\n", "source,target\nMug,Cup\n", "'Cup' is not a node"),
    ],
)
def test_savn_bad_files(tmp_path: Path, objects: str, edges: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        graph_from_savn_adjacency(_savn_folder(tmp_path, objects, edges))


def test_savn_rename_to_an_unknown_category_is_named(tmp_path: Path) -> None:
    folder = _savn_folder(tmp_path, "TableTop\n", "source,target\n")
    with pytest.raises(ValueError, match="Workbench"):
        graph_from_savn_adjacency(folder, renames={"TableTop": ("DiningTable", "Workbench")})


# ---------------------------------------------------------------------------- files
@pytest.mark.parametrize("suffix", [".json", ".graphml"])
def test_round_trip(tmp_path: Path, suffix: str, subset_graph: nx.Graph, vg_graph: nx.Graph) -> None:
    for i, graph in enumerate((subset_graph, vg_graph)):
        path = tmp_path / f"prior{i}{suffix}"
        save_graph(graph, path)
        _assert_same(graph, load_graph(path))
        first = path.read_bytes()
        save_graph(load_graph(path), path)
        assert path.read_bytes() == first


def _json_prior(tmp_path: Path, mutate: Callable[[dict], object]) -> Path:
    path = tmp_path / "prior.json"
    save_graph(_weighted([("Cup", "DiningTable", 0.5)]), path)
    data = json.loads(path.read_text())
    mutate(data)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d["nodes"].append({"id": "Spaceship"}), "unknown category node 'Spaceship'"),
        (lambda d: d["edges"][0].update(weight=1.5), r"weight 1\.5"),
        (lambda d: d["edges"][0].update(weight=0.0), r"weight 0\.0"),
        (lambda d: d["edges"][0].update(weight="heavy"), "weight 'heavy'"),
        (lambda d: d["edges"][0].pop("weight"), "weight None"),
        (lambda d: d["edges"][0].update(count=-1), "count -1"),
        (lambda d: d["edges"][0].update(relations={"on": "x"}), "relations"),
        (lambda d: d["edges"][0].update(target="Cup"), "self-loop"),
        (lambda d: d["edges"][0].update(target="Mug"), "'Mug', which is not in 'nodes'"),
        (lambda d: d["edges"].append(dict(d["edges"][0])), "repeats"),
        (lambda d: d.update(format_version=PRIOR_FORMAT_VERSION + 1), "format_version"),
        (lambda d: d.update(directed=True), "undirected"),
        (lambda d: d.pop("format"), "not a scene-prior file"),
        (lambda d: d.update(nodes={}), "'nodes' and 'edges'"),
    ],
)
def test_bad_json_prior(tmp_path: Path, mutate: Callable[[dict], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_graph(_json_prior(tmp_path, mutate))


def test_bad_graphml_and_other_files(tmp_path: Path) -> None:
    broken = tmp_path / "broken.graphml"
    broken.write_text("<graphml><graph")
    with pytest.raises(ValueError, match="not a valid GraphML"):
        load_graph(broken)
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_graph(tmp_path / "broken.json")
    foreign = nx.Graph(format_version=PRIOR_FORMAT_VERSION)
    foreign.add_edge("Cup", "Spaceship", weight=0.5, count=1, relations="{}")
    nx.write_graphml(foreign, tmp_path / "foreign.graphml")
    with pytest.raises(ValueError, match="Spaceship"):
        load_graph(tmp_path / "foreign.graphml")
    directed = nx.DiGraph(format_version=PRIOR_FORMAT_VERSION)
    directed.add_edge("Cup", "Mug", weight=0.5, count=1, relations="{}")
    nx.write_graphml(directed, tmp_path / "directed.graphml")
    with pytest.raises(ValueError, match="DiGraph"):
        load_graph(tmp_path / "directed.graphml")
    with pytest.raises(ValueError, match="extension"):
        save_graph(_weighted([("Cup", "Mug", 0.5)]), tmp_path / "prior.txt")
    with pytest.raises(ValueError, match="weight 2"):
        save_graph(_weighted([("Cup", "Mug", 2)]), tmp_path / "prior.json")
    assert not (tmp_path / "prior.json").exists()


# -------------------------------------------------------------------------- helpers
def test_related_categories() -> None:
    graph = _weighted([("Cup", "DiningTable", 0.9), ("Cup", "Sink", 0.4), ("Cup", "Mug", 0.2), ("Mug", "Desk", 0.7)])
    assert related_categories(graph, ["Cup"]) == {"DiningTable", "Sink", "Mug"}
    assert related_categories(graph, ["Cup", "Mug"]) == {"DiningTable", "Sink", "Desk"}  # targets excluded
    assert related_categories(graph, ["Cup"], k=2) == {"DiningTable", "Sink"}
    assert related_categories(graph, ["Cup", "Mug"], min_weight=0.5) == {"DiningTable", "Desk"}
    assert related_categories(graph, ["Bed"]) == set()  # a category the graph does not hold
    with pytest.raises(ValueError, match="Spaceship"):
        related_categories(graph, ["Spaceship"])
    with pytest.raises(ValueError, match="k is 0"):
        related_categories(graph, ["Cup"], k=0)


def test_edge_overlap() -> None:
    g1 = _weighted([("Cup", "Mug", 1.0), ("Cup", "Sink", 1.0), ("Mug", "Sink", 1.0), ("Bed", "Pillow", 1.0)])
    g2 = _weighted([("Cup", "Mug", 1.0), ("Cup", "Desk", 1.0), ("Sink", "Desk", 1.0)])
    g2.add_node("Sink")
    overlap = edge_overlap(g1, g2)
    assert overlap == {
        "shared_nodes": 3,
        "edges_g1": 3,
        "edges_g2": 1,
        "intersection": 1,
        "union": 3,
        "jaccard": 1 / 3,
        "precision": 1.0,
        "recall": 1 / 3,
        "chance_precision": 1.0,
        "chance_recall": 1 / 3,
    }
    empty = edge_overlap(g1, nx.Graph())
    assert empty["shared_nodes"] == 0 and empty["jaccard"] == 0.0 and empty["precision"] == 0.0
