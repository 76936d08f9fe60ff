"""The layer contract of docs/architecture.md, checked on the import graph of the source tree.

Every ``import`` statement of every module counts, including those inside functions (a lazy
import is still a dependency). A module may import modules of its own layer and of the layers
below it, never above; the package facade (``import sb3_mavsn``: ``parallel_env`` and
``make_vec_env``) counts as the SB3 plugin layer, where ``make_vec_env`` lives; relative imports
are refused (the checker could not place them); nothing below the SB3 layer imports
``stable_baselines3``; and ``import sb3_mavsn`` loads neither torch nor SB3.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_mavsn"
FACADE = "__init__"
"""The unit of ``import sb3_mavsn`` itself."""

LAYERS: tuple[frozenset[str], ...] = tuple(
    frozenset(layer)
    for layer in (
        # base utilities, free of domain knowledge
        {"checks", "atomic", "cli", "weights_io", "processes", "video", "memo"},
        {"world"},
        {"sim"},
        {"scenes"},
        {"perception", "mapping"},
        {"comm"},
        {"planning"},
        {"envs", "metrics", "testing"},
        {"vec_env", "vec_workers", "policies", "safe_load", "models", FACADE},  # the SB3 plugin layer
        {"controllers"},
        {"training", "train", "evaluate", "diagnosis", "methods", "reproduce"},
        {"bench", "benchmarks"},
    )
)
CLI_ALIASES = {"sb3_mavsn.policies.shipping": "python -m sb3_mavsn.policies.shipping, a documented command"}
"""Modules that only forward a command to its new home above them (nothing imports them)."""
SB3_LAYER = next(i for i, layer in enumerate(LAYERS) if "policies" in layer)


def _unit(module: str) -> str:
    """The layer unit of a dotted module name inside the package (its first component)."""
    return module.split(".")[1] if "." in module else FACADE


def _layer_of(unit: str) -> int:
    for index, layer in enumerate(LAYERS):
        if unit in layer:
            return index
    raise AssertionError(f"sb3_mavsn.{unit} is in no layer of tests/test_layers.py; add it to LAYERS")


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(relative.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) > 1:  # the package's own __init__ is the public facade above every layer
            out.append((".".join(parts), path))
    return out


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: a relative import; write the absolute module path"
            names.add(str(node.module))
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


MODULES = _modules()


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_a_module_imports_only_its_own_layer_and_those_below(module: str, path: Path) -> None:
    if module in CLI_ALIASES:
        return
    own = _layer_of(_unit(module))
    above = sorted(
        name
        for name in _imports(path)
        if (name == "sb3_mavsn" or name.startswith("sb3_mavsn.")) and _known_unit(name) and _layer_of(_unit(name)) > own
    )
    assert not above, f"{module} (layer {own}) imports {above} from layers above it"


def _known_unit(name: str) -> bool:
    """Whether ``name`` lies in a unit of the source tree (not the suite data, ``sb3_mavsn.suite``)."""
    if _unit(name) == FACADE:
        return True
    return (PACKAGE / _unit(name)).is_dir() or (PACKAGE / f"{_unit(name)}.py").is_file()


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_nothing_below_the_sb3_layer_imports_stable_baselines3(module: str, path: Path) -> None:
    if _layer_of(_unit(module)) >= SB3_LAYER:
        return
    sb3 = sorted(name for name in _imports(path) if name.split(".")[0] in {"stable_baselines3", "sb3_contrib"})
    assert not sb3, f"{module} sits below the SB3 layer but imports {sb3}"


def test_every_package_unit_has_a_layer() -> None:
    units = {_unit(module) for module, _ in MODULES}
    for unit in units:
        _layer_of(unit)


def test_the_layer_test_sees_an_upward_import(tmp_path: Path) -> None:
    """The checker itself: an import of a higher layer is found, inside a function too."""
    source = tmp_path / "probe.py"
    source.write_text("def f():\n    from sb3_mavsn.policies.spatial import SpatialMAVSNPolicy\n")
    found = {n for n in _imports(source) if n.startswith("sb3_mavsn.")}
    assert any(_layer_of(_unit(n)) > _layer_of("sim") for n in found)
    source.write_text("import sb3_mavsn\n")  # the facade sits in the SB3 layer, above the environments
    assert _layer_of(_unit(next(iter(_imports(source))))) > _layer_of("envs")
    source.write_text("from .parallel import MAVSNParallelEnv\n")
    with pytest.raises(AssertionError, match="relative import"):
        _imports(source)


def test_importing_the_package_loads_neither_torch_nor_sb3() -> None:
    code = "import json, sys; import sb3_mavsn; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    loaded = set(json.loads(out.stdout))
    assert not loaded & {"torch", "stable_baselines3"}, sorted(loaded & {"torch", "stable_baselines3"})
    assert "sb3_mavsn.envs.registration" in loaded  # the probe did import the package


def test_nothing_imports_a_command_alias() -> None:
    importers = sorted(m for m, path in MODULES if set(CLI_ALIASES) & _imports(path))
    assert not importers, importers
