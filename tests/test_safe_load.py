"""Loading without unpickling: the shipped policy and train's zips act as SB3's loader makes them act;
crafted files that run code when unpickled are refused (or read without running it) and run nothing."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import pickle
import re
import zipfile
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import A2C, PPO

from sb3_mavsn.cli import run_cli
from sb3_mavsn.evaluate import main
from sb3_mavsn.models import PRETRAINED_MODEL, load_model
from sb3_mavsn.policies import MAVSNPolicy
from sb3_mavsn.safe_load import build_space, describe_space, policy_file_bytes, read_sb3_zip
from sb3_mavsn.testing import sample_observations
from sb3_mavsn.training.config import TrainConfig
from sb3_mavsn.training.train import train

OLD_SHIPPED_ZIP = Path(__file__).parent / "policies" / "data" / "pretrained_ppo_sb3.zip"
"""The shipped policy as the SB3 zip it was before it became a policy file."""
SHIPPED_SHA256 = "10802427efcd1c1a4a07f4429eed1a1804e4bf2dd5358ce24050eebb6c58ec5c"
"""The shipped policy file's checksum (update it when a new policy is shipped)."""
OPTIONS = {"codec": "raw", "max_steps": 12}
EVALUATE = ["--agents", "1", "--episodes", "1", "--set", "codec=raw", "max_steps=12"]


class _Payload:
    """Unpickling this writes ``marker``: what a malicious model file would do instead."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return exec, (f"open({self.marker!r}, 'w').write('ran')",)


def _pickled(marker: Path) -> dict[str, str]:
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker))).decode()}


def _rewrite(source: Path, target: Path, keep: set[str] | None = None, **data_entries: object) -> Path:
    """A copy of an SB3 zip with ``data_entries`` set in its data (and only the ``keep`` entries, if given)."""
    with zipfile.ZipFile(source) as archive, zipfile.ZipFile(target, "w") as out:
        for name in archive.namelist():
            if keep is not None and name not in keep:
                continue
            content = archive.read(name)
            if name == "data":
                content = json.dumps({**json.loads(content), **data_entries}).encode()
            out.writestr(name, content)
    return target


def _assert_same_policy(expected: object, loaded: object, observations: list[dict[str, np.ndarray]]) -> None:
    """The same deterministic actions and action probabilities (SB3's loader against ours)."""
    for observation in observations:
        action, _ = expected.predict(observation, deterministic=True)
        assert loaded.predict(observation, deterministic=True)[0] == action
        probabilities = []
        for model in (expected, loaded):
            tensor, _ = model.policy.obs_to_tensor(observation)
            with torch.no_grad():
                probabilities.append(model.policy.get_distribution(tensor).distribution.probs)
        assert torch.equal(*probabilities)


@pytest.fixture(scope="module")
def tiny_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tiny") / "tiny.zip"
    PPO(MAVSNPolicy, gymnasium.make("MAVSN-v0", **OPTIONS), n_steps=8, batch_size=8, seed=0).save(path)
    return path


def test_the_shipped_policy_file_is_the_pinned_one_and_acts_as_the_old_shipped_zip() -> None:
    assert hashlib.sha256(PRETRAINED_MODEL.read_bytes()).hexdigest() == SHIPPED_SHA256
    _assert_same_policy(PPO.load(OLD_SHIPPED_ZIP, device="cpu"), load_model("pretrained"), sample_observations(6))


@pytest.mark.parametrize("algo", ["ppo", "a2c"])
def test_zips_saved_by_train_load_without_unpickling_and_act_the_same(algo: str, tmp_path: Path) -> None:
    config = tmp_path / "tiny.yml"
    batch = "  batch_size: 8\n" if algo == "ppo" else ""
    config.write_text(f"MAVSN-v0:\n  n_steps: 8\n{batch}  learning_rate: 0.001\n")
    train(
        TrainConfig(
            algo=algo, env_id="MAVSN-v0", num_agents=1, timesteps=16, n_envs=1, config=str(config), out=str(tmp_path),
            checkpoint_every=8, eval_every=0, progress=False, options=OPTIONS,
        )
    )  # fmt: skip
    trusted = {"ppo": PPO, "a2c": A2C}[algo].load(tmp_path / "model.zip", device="cpu")
    _assert_same_policy(trusted, load_model(tmp_path / "model.zip", **OPTIONS), sample_observations(4, **OPTIONS))
    assert read_sb3_zip(tmp_path / "model.zip").data["num_timesteps"] == trusted.num_timesteps == 16


def test_a_copy_with_an_extra_pickled_entry_is_refused_and_runs_nothing(
    tiny_zip: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "ran.txt"
    crafted = _rewrite(tiny_zip, tmp_path / "crafted.zip", payload=_pickled(marker))
    assert run_cli(main, ["--model", str(crafted), *EVALUATE]) == 2
    err = capsys.readouterr().err.strip()
    assert str(crafted) in err and "'payload'" in err and "--trust-model" in err and "\n" not in err
    assert not marker.exists()
    out = tmp_path / "eval"
    assert run_cli(main, ["--model", str(crafted), "--trust-model", "--out", str(out), *EVALUATE]) == 0
    assert marker.read_text() == "ran"  # the payload is real: SB3's loader runs it


def test_a_zip_with_only_a_data_entry_is_refused_and_runs_nothing(
    tiny_zip: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "ran.txt"
    crafted = _rewrite(tiny_zip, tmp_path / "crafted.zip", keep={"data"}, payload=_pickled(marker))
    assert run_cli(main, ["--model", str(crafted), *EVALUATE]) == 2
    err = capsys.readouterr().err.strip()
    assert str(crafted) in err and "no 'policy.pth' entry" in err and "\n" not in err
    assert not marker.exists()


@pytest.mark.parametrize("entry", ["observation_space", "action_space", "lr_schedule", "clip_range"])
def test_a_payload_in_an_entry_sb3_writes_is_never_unpickled(entry: str, tiny_zip: Path, tmp_path: Path) -> None:
    marker = tmp_path / "ran.txt"
    original = json.loads(zipfile.ZipFile(tiny_zip).read("data"))[entry]
    payload = _pickled(marker)[":serialized:"]
    crafted = _rewrite(tiny_zip, tmp_path / "crafted.zip", **{entry: {**original, ":serialized:": payload}})
    observations = sample_observations(2, **OPTIONS)
    _assert_same_policy(PPO.load(tiny_zip, device="cpu"), load_model(crafted, **OPTIONS), observations)
    assert not marker.exists()


def test_a_payload_as_the_policy_class_is_refused_and_runs_nothing(tiny_zip: Path, tmp_path: Path) -> None:
    marker = tmp_path / "ran.txt"
    crafted = _rewrite(tiny_zip, tmp_path / "crafted.zip", policy_class=_pickled(marker))
    with pytest.raises(ValueError, match=re.escape("names 'builtins.exec' in its policy_class entry")):
        load_model(crafted, **OPTIONS)
    assert not marker.exists()


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_pickled_policy_kwargs_are_evaluated_from_opcodes_and_anything_else_is_refused(
    protocol: int, tiny_zip: Path, tmp_path: Path
) -> None:
    def read(value: object) -> object:
        entry = {":type:": "<class 'dict'>", ":serialized:": base64.b64encode(pickle.dumps(value, protocol)).decode()}
        return read_sb3_zip(_rewrite(tiny_zip, tmp_path / "kwargs.zip", policy_kwargs=entry)).data["policy_kwargs"]

    plain = {"net_arch": [{"pi": [8], "vf": [8]}], "optimizer_class": torch.optim.Adam, "x": (1, -2.5, None, 2**70)}
    assert read(plain) == plain
    shared = [1]
    assert read({"a": shared, "b": shared}) == {"a": [1], "b": [1]}
    refused = [
        ({"s": {1, 2}}, r"EMPTY_SET|\.set'"),
        ({"b": b"x"}, "BINBYTES|_codecs"),
        ({"f": os.system}, "system"),
        ({"a": np.zeros(2)}, "numpy"),
        ([1, 2], "not keyword arguments"),
    ]
    for value, named in refused:
        with pytest.raises(ValueError, match=named):
            read(value)


def test_another_policy_class_or_a_class_outside_the_allow_list_in_policy_kwargs_is_refused(tmp_path: Path) -> None:
    generic = tmp_path / "generic.zip"
    PPO("MultiInputPolicy", gymnasium.make("MAVSN-v0", **OPTIONS), n_steps=8, batch_size=8).save(generic)
    generic_class = "stable_baselines3.common.policies.MultiInputActorCriticPolicy"
    with pytest.raises(ValueError, match=re.escape(f"names {generic_class!r} in its policy_class entry")):
        load_model(generic, **OPTIONS)
    assert load_model(generic, trust=True, **OPTIONS).policy.__class__.__name__ == "MultiInputActorCriticPolicy"
    activation = tmp_path / "activation.zip"
    env = gymnasium.make("MAVSN-v0", **OPTIONS)
    PPO(MAVSNPolicy, env, n_steps=8, policy_kwargs={"activation_fn": torch.nn.Hardtanh}).save(activation)
    hardtanh = "torch.nn.modules.activation.Hardtanh"
    with pytest.raises(ValueError, match=re.escape(f"names {hardtanh!r} in its policy_kwargs entry")):
        load_model(activation, **OPTIONS)


def test_a_policy_file_holding_a_pickled_object_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    marker, crafted = tmp_path / "ran.txt", tmp_path / "crafted.pt"
    payload = torch.load(PRETRAINED_MODEL, weights_only=True)
    torch.save({**payload, "extra": _Payload(marker)}, crafted)
    with pytest.raises(ValueError, match="corrupted or not a torch file"):
        load_model(crafted)
    assert not marker.exists()
    torch.save({**payload, "metadata": payload["metadata"].replace("SpatialMAVSNPolicy", "Evil")}, crafted)
    with pytest.raises(ValueError, match=re.escape("names policy class 'sb3_mavsn.policies.spatial.Evil'")):
        load_model(crafted)


def test_policy_files_keep_allowed_classes_in_policy_kwargs_and_refuse_others(tmp_path: Path) -> None:
    env = gymnasium.make("MAVSN-v0", **OPTIONS)
    a2c = A2C(MAVSNPolicy, env, n_steps=8, seed=0, policy_kwargs={"activation_fn": torch.nn.Tanh})  # and RMSprop
    path = tmp_path / "a2c.pt"
    path.write_bytes(policy_file_bytes(a2c))
    loaded = load_model(path)
    assert isinstance(loaded.policy.optimizer, torch.optim.RMSprop) and loaded.policy.activation_fn is torch.nn.Tanh
    _assert_same_policy(a2c, loaded, sample_observations(2, **OPTIONS))
    with pytest.raises(ValueError, match="cannot be saved without pickle"):
        policy_file_bytes(A2C(MAVSNPolicy, env, n_steps=8, policy_kwargs={"activation_fn": torch.nn.Hardtanh}))
    payload = torch.load(path, weights_only=True)
    crafted = tmp_path / "crafted.pt"
    torch.save({**payload, "metadata": payload["metadata"].replace("torch.nn.modules.activation.Tanh", "os.system")},
               crafted)  # fmt: skip
    with pytest.raises(ValueError, match=re.escape("class 'os.system' is not one of")):
        load_model(crafted)


def test_model_and_controller_exclude_each_other(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--model", "pretrained", "--controller", "random"], ["--trust-model"]):
        assert run_cli(main, [*argv, *EVALUATE]) == 2
        err = capsys.readouterr().err.strip()
        assert argv[-1] in err and "\n" not in err


def test_space_descriptions_round_trip() -> None:
    env = gymnasium.make("MAVSN-v0")
    for space in (env.observation_space, env.action_space, spaces.Box(np.arange(3.0), 5.0, dtype=np.float64)):
        assert build_space(json.loads(json.dumps(describe_space(space)))) == space
    with pytest.raises(ValueError, match="cannot be described"):
        describe_space(spaces.MultiBinary(3))
    with pytest.raises(ValueError, match="malformed"):
        build_space({"type": "Tuple"})
