"""Packaging: setup.cfg lists every package, the suite data and weights ship, metadata is consistent."""

from __future__ import annotations

import configparser
import importlib.resources
from pathlib import Path

import sb3_mavsn
from sb3_mavsn.scenes.tasks import TASK_SET_SIZES, task_set_filename

ROOT = Path(__file__).resolve().parents[1]


def _setup_cfg() -> configparser.ConfigParser:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    return cfg


def test_setup_cfg_lists_every_package_in_the_tree() -> None:
    listed = set(_setup_cfg()["options"]["packages"].split())
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "sb3_mavsn").rglob("__init__.py")}
    found.add("sb3_mavsn.suite")
    assert listed == found


def test_suite_folder_installs_as_a_subpackage_not_as_top_level_envs() -> None:
    mapping = _setup_cfg()["options"]["package_dir"]
    assert "sb3_mavsn.suite = envs" in mapping
    tasks = importlib.resources.files("sb3_mavsn.suite").joinpath("tasks")
    for family, split, objects in TASK_SET_SIZES:
        assert tasks.joinpath(task_set_filename(family, split, objects)).is_file()


def test_version_is_exposed_and_typed_marker_ships() -> None:
    assert sb3_mavsn.__version__.count(".") == 2
    assert (ROOT / "sb3_mavsn" / "py.typed").is_file()
    assert "py.typed" in _setup_cfg()["options.package_data"]["sb3_mavsn"]


def test_every_weights_file_is_package_data() -> None:
    data = _setup_cfg()["options.package_data"]
    files = [p for p in (ROOT / "sb3_mavsn").rglob("weights/*") if p.is_file() and not p.name.startswith(".")]
    assert {p.suffix for p in files} >= {".pt", ".md"}
    for path in files:
        package_dir = path.parent.parent
        patterns = [p.strip() for p in data.get(".".join(package_dir.relative_to(ROOT).parts), "").split(",")]
        assert any(path.relative_to(package_dir).match(p) for p in patterns if p), f"{path} is not package data"
