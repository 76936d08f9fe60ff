"""The built wheel: it ships the suite data inside ``sb3_mavsn.suite`` and every registered id
works from a fresh virtual environment, away from the source tree."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from sb3_mavsn.envs.registration import suite_specs

ROOT = Path(__file__).resolve().parents[2]
# Build outputs and caches of the working tree must not leak into the copy that is built.
IGNORED = shutil.ignore_patterns(
    ".git", "build", "dist", "*.egg-info", "__pycache__", "*.nbi", "*.nbc", ".venv", "runs", ".*cache", "tests"
)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel built from a copy of the repository root (so the build leaves the tree untouched)."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "src"
    shutil.copytree(ROOT, source, ignore=IGNORED)
    out = tmp / "dist"
    # No build isolation: the machine has no network; setuptools >= 70.1 builds wheels itself.
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(out)]
    result = subprocess.run([*cmd, str(source)], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    (built,) = out.glob("sb3_mavsn-*.whl")
    return built


def test_wheel_ships_the_suite_data_and_no_top_level_envs(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    tasks = {n for n in names if n.startswith("sb3_mavsn/suite/tasks/") and n.endswith(".json.gz")}
    expected_tasks = {f"sb3_mavsn/suite/tasks/{p.name}" for p in (ROOT / "envs" / "tasks").glob("*.json.gz")}
    assert expected_tasks and tasks == expected_tasks
    for name in (
        "sb3_mavsn/suite/scene_prior.json",
        "sb3_mavsn/suite/mavsn_v0.json",
        "sb3_mavsn/py.typed",
        "sb3_mavsn/policies/weights/pretrained_ppo.pt",
    ):
        assert name in names
    for spec in (ROOT / "envs").glob("mavsn*.json"):
        assert f"sb3_mavsn/suite/{spec.name}" in names
    assert not any(n.startswith("envs/") for n in names)
    top_level = next(n for n in names if n.endswith(".dist-info/top_level.txt"))
    assert zipfile.ZipFile(wheel).read(top_level).decode().split() == ["sb3_mavsn"]
    # (Whether every package of the tree is listed is tests/test_packaging.py's job.)
    for module in ("__init__.py", "vec_env.py", "envs/registration.py", "envs/single.py", "envs/parallel.py"):
        assert f"sb3_mavsn/{module}" in names


def _running_site_dirs() -> list[str]:
    """The site directories of the interpreter running the tests, in its own order: where the
    README's install put the dependencies (and pip), whether that is a virtual environment or not.
    ``--system-site-packages`` would expose the *base* interpreter's instead, which holds none of
    them on a fresh machine."""
    dirs = [*site.getsitepackages(), *([site.getusersitepackages()] if site.ENABLE_USER_SITE else [])]
    return [d for d in dict.fromkeys(dirs) if Path(d).is_dir()]


def _see_running_site_packages(python: Path) -> None:
    """Let the fresh venv ``python`` import the running interpreter's packages through a ``.pth``
    file. Its plain path lines are appended after the venv's own site-packages, so the installed
    wheel wins, and the ``.pth`` files inside those directories (such as the editable install's
    finder that maps ``sb3_mavsn`` to the source tree) are not executed."""
    query = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    purelib = subprocess.run([str(python), "-c", query], capture_output=True, text=True, check=True, timeout=60)
    target = Path(purelib.stdout.strip())
    target.mkdir(parents=True, exist_ok=True)
    (target / "_running_site_packages.pth").write_text("".join(f"{d}\n" for d in _running_site_dirs()))


def test_every_id_works_from_the_installed_wheel(wheel: Path, tmp_path: Path) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / ("Scripts" if os.name == "nt" else "bin") / "python"
    _see_running_site_packages(python)
    install = [str(python), "-m", "pip", "install", "--no-deps", "--no-index", "--ignore-installed", str(wheel)]
    result = subprocess.run(install, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    script = """
import json, sys
import gymnasium
import sb3_mavsn, sb3_mavsn.suite
from sb3_mavsn.envs.registration import suite_specs
report = {"file": sb3_mavsn.__file__, "suite": sb3_mavsn.suite.__file__, "prefix": sys.prefix, "ids": {}}
for env_id in suite_specs():
    env = gymnasium.make(env_id)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    report["ids"][env_id] = [env.observation_space.contains(obs), float(reward), info["episode_steps"]]
print(json.dumps(report))
"""
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    run = subprocess.run(
        [str(python), "-c", script], cwd=work, env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout.strip().splitlines()[-1])
    site = Path(report["prefix"]).resolve()
    assert site == venv.resolve()
    for key in ("file", "suite"):
        path = Path(report[key]).resolve()
        assert path.is_relative_to(site), (key, path)
        assert not path.is_relative_to(ROOT)
    assert sorted(report["ids"]) == sorted(suite_specs())
    for env_id, (contains, _reward, steps) in report["ids"].items():
        assert contains, env_id
        assert 1 <= steps <= 10, env_id
