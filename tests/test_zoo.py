"""RL Zoo trains a registered id from zoo_configs/ppo.yml (the policy named by dotted path)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_rl_zoo_trains_mavsn_from_the_shipped_config(tmp_path: Path) -> None:
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "MAVSN-v0", "--gym-packages", "sb3_mavsn",
        "-conf", str(ROOT / "zoo_configs" / "ppo.yml"), "-n", "32", "--log-folder", str(tmp_path), "--seed", "0",
        "-params", "n_steps:16", "batch_size:16", "n_envs:1", "n_epochs:1",
    ]  # fmt: skip
    proc = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    saved = list(tmp_path.glob("ppo/MAVSN-v0_*/MAVSN-v0.zip"))
    assert len(saved) == 1
    assert "MAVSNPolicy" in (saved[0].parent / "MAVSN-v0" / "config.yml").read_text()
