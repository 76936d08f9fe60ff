"""Loading trained policies without running code from the file (no unpickling).

Two formats are read:

- **Our policy files** (``.pt``, written by :func:`policy_file_bytes`; the shipped policy is
  one): a ``torch.load(weights_only=True)`` dict of the tag ``format``, the policy's
  ``state_dict`` and ``metadata``, a JSON text naming the algorithm, the policy class (one of
  :data:`POLICY_CLASSES`), its keyword arguments (classes among them as ``{"class": name}``,
  optimizers and activations only) and the observation and action spaces.
- **SB3 ``.zip`` files** (``model.save``, as ``sb3_mavsn.train`` writes them): SB3 keeps the
  policy class, the spaces and the schedules as base64 cloudpickle under ``":serialized:"`` in
  the JSON ``data`` entry, and ``PPO.load`` unpickles them, which can run any code. Here
  nothing is unpickled: the policy class is read from its pickle's opcodes (which only name a
  module and a class) and must be one of :data:`POLICY_CLASSES`; the spaces are the env's,
  checked against the text SB3 writes beside each pickle; the weights come from ``policy.pth``
  with ``torch.load(weights_only=True)``. A file that needs unpickling (pickled policy
  arguments, another policy class, a pickled entry SB3 does not write) is refused.

``sb3_mavsn.models.load_model`` picks the loader (``trust=True`` / ``--trust-model`` is
SB3's own, unpickling, loader); ``docs/security.md`` says what each one trusts.
"""

from __future__ import annotations

import base64
import binascii
import io
import json
import os
import pickletools
import zipfile
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import data_to_json

from sb3_mavsn.policies import MAVSNPolicy, SpatialMAVSNPolicy
from sb3_mavsn.weights_io import load_payload

POLICY_FORMAT = "sb3_mavsn.policy/1"
"""The ``format`` tag of our policy files."""
POLICY_CLASSES: dict[str, type[ActorCriticPolicy]] = {
    f"{cls.__module__}.{cls.__qualname__}": cls for cls in (MAVSNPolicy, SpatialMAVSNPolicy)
}
"""The policy classes a file may name (by module and class name): ours, nothing else."""
SB3_PICKLED = frozenset(
    {
        "policy_class", "observation_space", "action_space", "lr_schedule", "learning_rate", "clip_range",
        "clip_range_vf", "rollout_buffer_class", "rollout_buffer_kwargs", "policy_kwargs", "action_noise",
        "_last_obs", "_last_original_obs", "_last_episode_starts", "ep_info_buffer", "ep_success_buffer",
    }
)  # fmt: skip
"""``data`` entries that SB3 PPO/A2C may pickle; none is unpickled here, another name is refused."""
_SPACE_FIELDS_IGNORED = {":serialized:", "_np_random"}
_KWARGS_CLASSES: dict[str, type] = {
    f"{cls.__module__}.{cls.__qualname__}": cls
    for cls in (
        torch.optim.Adam, torch.optim.AdamW, torch.optim.RMSprop, torch.optim.SGD,
        torch.nn.ReLU, torch.nn.Tanh, torch.nn.ELU, torch.nn.LeakyReLU, torch.nn.GELU, torch.nn.SiLU,
    )
}  # fmt: skip
"""Classes that pickled policy keyword arguments may name (optimizers and activations)."""
_PICKLE_CONSTANTS = {"NONE": None, "NEWTRUE": True, "NEWFALSE": False, "EMPTY_TUPLE": ()}
_TRUST_HINT = "pass --trust-model (trust=True) only for a file you trust"


@dataclass
class LoadedPolicy:
    """A policy loaded for acting: the parts of an SB3 model that evaluation uses."""

    policy: ActorCriticPolicy

    @property
    def observation_space(self) -> spaces.Space:
        return self.policy.observation_space

    @property
    def action_space(self) -> spaces.Space:
        return self.policy.action_space

    def predict(self, observation: Any, deterministic: bool = False) -> tuple[np.ndarray, None]:
        """The action for ``observation``, as ``BaseAlgorithm.predict`` gives it."""
        return self.policy.predict(observation, deterministic=deterministic)


@dataclass
class SB3Zip:
    """What an SB3 ``.zip`` holds that can be read without unpickling."""

    data: dict[str, Any]
    """The ``data`` entry's plain values (pickled ones keep their JSON wrapper, unread)."""
    policy_class: type[ActorCriticPolicy]
    policy_state: dict[str, torch.Tensor]
    optimizer_state: dict[str, Any] | None
    """``policy.optimizer.pth`` when the file has one (training checkpoints)."""


def _no_learning(_progress: float) -> float:
    """The learning-rate schedule of a policy built for acting (its optimizer never steps)."""
    return 0.0


def describe_space(space: spaces.Space) -> dict[str, Any]:
    """A JSON description of a Dict, Box or Discrete space (what :func:`build_space` reads back).

    :raises ValueError: for another kind of space.
    """
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {key: describe_space(sub) for key, sub in space.spaces.items()}}
    if isinstance(space, spaces.Box):
        bounds = {
            name: (values.flat[0].item() if np.all(values == values.flat[0]) else values.tolist())
            for name, values in (("low", space.low), ("high", space.high))
        }
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype), **bounds}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise ValueError(f"space {space!r} cannot be described; expected a Dict, Box or Discrete space")


def build_space(description: Any) -> spaces.Space:
    """The space :func:`describe_space` described.

    :raises ValueError: for a description that is not one.
    """
    try:
        return _build_space(description)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"space description {str(description)[:60]!r}... is malformed ({exc})") from None


def _build_space(description: dict[str, Any]) -> spaces.Space:
    kind = description["type"]
    if kind == "Dict":
        return spaces.Dict({key: _build_space(sub) for key, sub in description["spaces"].items()})
    if kind == "Box":
        dtype, shape = np.dtype(description["dtype"]), tuple(int(n) for n in description["shape"])
        low, high = (np.broadcast_to(np.asarray(description[name], dtype), shape).copy() for name in ("low", "high"))
        return spaces.Box(low, high, shape=shape, dtype=dtype)
    if kind == "Discrete":
        return spaces.Discrete(int(description["n"]), start=int(description["start"]))
    raise ValueError(f"type {kind!r}; expected 'Dict', 'Box' or 'Discrete'")


def build_policy(
    policy_class: type[ActorCriticPolicy],
    observation_space: spaces.Space,
    action_space: spaces.Space,
    policy_kwargs: dict[str, Any],
    use_sde: bool,
    state: dict[str, torch.Tensor],
    source: str,
) -> ActorCriticPolicy:
    """``policy_class`` on the spaces with ``state`` as its weights, on the CPU, in evaluation mode.

    :raises ValueError: naming ``source`` when the weights do not fit the policy (other spaces or settings).
    """
    try:
        policy = policy_class(observation_space, action_space, _no_learning, use_sde=use_sde, **policy_kwargs)
        policy.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError) as exc:
        reason = str(exc).strip().splitlines()[0]
        raise ValueError(
            f"model file {source!r}: its weights do not fit {policy_class.__name__} on these spaces ({reason})"
        ) from None
    policy.set_training_mode(False)
    return policy


def policy_file_bytes(model: BaseAlgorithm) -> bytes:
    """Our policy file of an SB3 model's policy (see the module docstring), as bytes.

    :raises ValueError: for a policy class outside :data:`POLICY_CLASSES`, or keyword arguments that are
        neither JSON nor classes of :data:`_KWARGS_CLASSES`.
    """
    policy, policy_kwargs = model.policy, model.policy_kwargs
    name = f"{type(policy).__module__}.{type(policy).__qualname__}"
    if name not in POLICY_CLASSES:
        raise ValueError(f"policy class {name!r} cannot be saved; expected one of {sorted(POLICY_CLASSES)}")
    try:
        kwargs = json.loads(json.dumps(policy_kwargs, default=_class_to_json))
    except TypeError as exc:
        raise ValueError(f"policy_kwargs {policy_kwargs!r} cannot be saved without pickle ({exc})") from None
    metadata = {
        "algo": type(model).__name__,
        "policy_class": name,
        "policy_kwargs": kwargs,
        "use_sde": bool(model.use_sde),
        "num_timesteps": int(model.num_timesteps),
        "observation_space": describe_space(policy.observation_space),
        "action_space": describe_space(policy.action_space),
    }
    state = {key: tensor.detach().cpu() for key, tensor in policy.state_dict().items()}  # aliases stay shared
    buffer = io.BytesIO()
    torch.save({"format": POLICY_FORMAT, "metadata": json.dumps(metadata), "state_dict": state}, buffer)
    return buffer.getvalue()


def _class_to_json(value: object) -> dict[str, str]:
    """A class of :data:`_KWARGS_CLASSES` in policy keyword arguments, as ``{"class": dotted name}``."""
    name = f"{getattr(value, '__module__', '')}.{getattr(value, '__qualname__', '')}"
    if name not in _KWARGS_CLASSES:
        raise TypeError(f"{value!r} is not plain data or one of {sorted(_KWARGS_CLASSES)}")
    return {"class": name}


def _class_from_json(value: dict[str, Any]) -> Any:
    """:func:`_class_to_json` read back (through the allow-list; nothing is imported)."""
    if set(value) != {"class"}:
        return value
    if value["class"] not in _KWARGS_CLASSES:
        raise ValueError(f"class {value['class']!r} is not one of {sorted(_KWARGS_CLASSES)}")
    return _KWARGS_CLASSES[value["class"]]


def load_policy_file(path: str | os.PathLike[str]) -> LoadedPolicy:
    """One of our policy files, read with ``torch.load(weights_only=True)`` (see :func:`policy_from_payload`).

    :raises ValueError: naming the file when it is missing, damaged, of another format or names another class.
    """
    path = os.fspath(path)
    return policy_from_payload(load_payload(path, "policy", POLICY_FORMAT), path)


def policy_from_payload(payload: dict[str, Any], source: str) -> LoadedPolicy:
    """The policy in the loaded dict of one of our policy files; its class must be one of :data:`POLICY_CLASSES`.

    :raises ValueError: naming ``source`` for malformed metadata, another class or weights that do not fit.
    """
    try:
        metadata = json.loads(payload["metadata"], object_hook=_class_from_json)
        name, state = metadata["policy_class"], payload["state_dict"]
        observation_space, action_space = (build_space(metadata[key]) for key in ("observation_space", "action_space"))
        kwargs, use_sde = dict(metadata["policy_kwargs"]), bool(metadata["use_sde"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"policy file {source!r} has malformed metadata ({exc})") from None
    if name not in POLICY_CLASSES:
        raise ValueError(
            f"policy file {source!r} names policy class {name!r}; expected one of {sorted(POLICY_CLASSES)}"
        )
    policy = build_policy(POLICY_CLASSES[name], observation_space, action_space, kwargs, use_sde, state, source)
    return LoadedPolicy(policy)


def _pickled(value: Any) -> bool:
    return isinstance(value, dict) and ":serialized:" in value


def _read_pickle(entry: dict[str, Any], allowed: dict[str, Any], what: str, path: str) -> Any:
    """The value of a pickled ``data`` entry, computed from its opcodes without unpickling.

    Only containers (dict, list, tuple), scalars, text and references to the ``allowed`` classes
    (by module and name, never imported or called) are understood; anything else is refused.

    :raises ValueError: naming the file and the entry for a pickle that does more, or names another class.
    """
    try:
        ops = [(op.name, arg) for op, arg, _ in pickletools.genops(base64.b64decode(entry[":serialized:"]))]
        return _evaluate_pickle(ops, allowed)
    except _NotAllowedError as exc:
        raise ValueError(
            f"model file {path!r} names {str(exc)!r} in its {what} entry; expected one of {sorted(allowed)} "
            f"({_TRUST_HINT})"
        ) from None
    except (_RefusedError, binascii.Error, ValueError, TypeError, IndexError, KeyError, AttributeError) as exc:
        raise ValueError(
            f"model file {path!r}: its {what} entry is a pickle that does more than name a class or hold plain "
            f"values ({type(exc).__name__}: {exc}); refused ({_TRUST_HINT})"
        ) from None


def _evaluate_pickle(ops: list[tuple[str, Any]], allowed: dict[str, Any]) -> Any:
    """Run a pickle's opcodes on a stack, for the few opcodes of plain values and class references."""
    stack: list[Any] = []
    marks: list[int] = []
    memo: dict[int, Any] = {}

    def pop_mark() -> list[Any]:
        start = marks.pop()
        items = stack[start:]
        del stack[start:]
        return items

    for name, arg in ops:
        if name in ("SHORT_BINUNICODE", "BINUNICODE", "BINFLOAT", "BININT", "BININT1", "BININT2", "LONG1"):
            stack.append(arg)
        elif name in _PICKLE_CONSTANTS:
            stack.append(_PICKLE_CONSTANTS[name])
        elif name in ("EMPTY_DICT", "EMPTY_LIST"):
            stack.append({} if name == "EMPTY_DICT" else [])
        elif name == "MARK":
            marks.append(len(stack))
        elif name == "MEMOIZE":
            memo[len(memo)] = stack[-1]
        elif name in ("BINPUT", "LONG_BINPUT"):
            memo[arg] = stack[-1]
        elif name in ("BINGET", "LONG_BINGET"):
            stack.append(memo[arg])
        elif name == "SETITEM":
            value, key = stack.pop(), stack.pop()
            stack[-1][key] = value
        elif name == "SETITEMS":
            items = pop_mark()
            stack[-1].update(zip(items[::2], items[1::2], strict=True))
        elif name == "APPEND":
            value = stack.pop()
            stack[-1].append(value)
        elif name == "APPENDS":
            items = pop_mark()
            stack[-1].extend(items)
        elif name == "TUPLE":
            stack.append(tuple(pop_mark()))
        elif name in ("TUPLE1", "TUPLE2", "TUPLE3"):
            count = int(name[-1])
            items = tuple(stack[-count:])
            del stack[-count:]
            stack.append(items)
        elif name in ("STACK_GLOBAL", "GLOBAL"):
            module, attribute = arg.split(" ") if name == "GLOBAL" else reversed((stack.pop(), stack.pop()))
            if f"{module}.{attribute}" not in allowed:
                raise _NotAllowedError(f"{module}.{attribute}")
            stack.append(allowed[f"{module}.{attribute}"])
        elif name == "STOP":
            return stack.pop()
        elif name not in ("PROTO", "FRAME"):
            raise _RefusedError(f"opcode {name}")
    raise _RefusedError("no STOP opcode")


class _RefusedError(Exception):
    """A pickle that :func:`_evaluate_pickle` does not evaluate."""


class _NotAllowedError(Exception):
    """A pickle naming a class outside the allow-list (the message is its dotted name)."""


def _torch_entry(archive: zipfile.ZipFile, name: str, path: str) -> Any:
    try:
        return torch.load(io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for damaged or pickled-object files
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"model file {path!r}: entry {name!r} is not plain tensors ({reason})") from None


def read_sb3_zip(path: str | os.PathLike[str]) -> SB3Zip:
    """The parts of an SB3 ``.zip`` that acting or resuming needs, read without unpickling.

    ``data["policy_kwargs"]`` is read with :func:`_read_pickle` when SB3 pickled it (A2C's RMSprop).

    :raises ValueError: naming the file and the entry when it is not such a zip, or needs unpickling.
    """
    path = os.fspath(path)
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"model file {path!r} is not an SB3 .zip ({exc})") from None
    with archive:
        names = set(archive.namelist())
        for needed in ("data", "policy.pth"):
            if needed not in names:
                raise ValueError(f"model file {path!r} has no {needed!r} entry; expected an SB3 .zip (model.save)")
        try:
            data = json.loads(archive.read("data"))
        except (zipfile.BadZipFile, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"model file {path!r}: its data entry is not JSON ({exc})") from None
        if not isinstance(data, dict):
            raise ValueError(f"model file {path!r}: its data entry is not a JSON object")
        foreign = sorted(key for key, value in data.items() if _pickled(value) and key not in SB3_PICKLED)
        if foreign:
            raise ValueError(
                f"model file {path!r} holds a pickled {foreign[0]!r} entry, which SB3 does not write and which "
                f"would run code when unpickled; refused ({_TRUST_HINT})"
            )
        kwargs = data.get("policy_kwargs", {})
        if _pickled(kwargs):
            kwargs = _read_pickle(kwargs, _KWARGS_CLASSES, "policy_kwargs", path)
        if not (isinstance(kwargs, dict) and all(isinstance(key, str) for key in kwargs)):
            raise ValueError(f"model file {path!r}: its policy_kwargs are not keyword arguments")
        entry = data.get("policy_class")
        if not _pickled(entry):
            raise ValueError(f"model file {path!r} names no policy class; expected an SB3 .zip (model.save)")
        policy_class = _read_pickle(entry, POLICY_CLASSES, "policy_class", path)
        if policy_class not in POLICY_CLASSES.values():
            raise ValueError(f"model file {path!r}: its policy_class entry is not a class")
        state = _torch_entry(archive, "policy.pth", path)
        optimizer = _torch_entry(archive, "policy.optimizer.pth", path) if "policy.optimizer.pth" in names else None
    return SB3Zip({**data, "policy_kwargs": kwargs}, policy_class, state, optimizer)


def _space_text(entry: Any) -> str:
    """A space as SB3 describes it in plain text beside its pickle (for comparison and messages)."""
    if not isinstance(entry, dict):
        return repr(entry)
    fields = {key: value for key, value in entry.items() if key not in _SPACE_FIELDS_IGNORED}
    kind = str(fields.pop(":type:", "?")).removeprefix("<class '").removesuffix("'>").rsplit(".", 1)[-1]
    if kind == "Dict" and "spaces" in fields:
        return f"Dict({fields['spaces']})"
    if kind == "Discrete" and "n" in fields:
        start = fields.get("start", "0")
        return f"Discrete({fields['n']})" if str(start) == "0" else f"Discrete({fields['n']}, start={start})"
    if kind == "Box" and {"low_repr", "high_repr", "_shape", "dtype"} <= set(fields):
        shape = tuple(fields["_shape"])
        return f"Box({fields['low_repr']}, {fields['high_repr']}, {shape}, {fields['dtype']})"
    return f"{kind}({', '.join(f'{key}={value}' for key, value in sorted(fields.items()))})"


def load_sb3_zip(
    path: str | os.PathLike[str], observation_space: spaces.Space, action_space: spaces.Space, env_name: str
) -> LoadedPolicy:
    """An SB3 ``.zip`` read by :func:`read_sb3_zip` as a policy on the env's spaces.

    :param env_name: the env the spaces come from, for messages.
    :raises ValueError: as :func:`read_sb3_zip`, or when the file was saved for other spaces.
    """
    path = os.fspath(path)
    saved = read_sb3_zip(path)
    expected = data_to_json({"observation_space": observation_space, "action_space": action_space})
    for key, kind in (("observation_space", "observations"), ("action_space", "actions")):
        have, want = _space_text(saved.data.get(key)), _space_text(json.loads(expected)[key])
        if have != want:
            raise ValueError(
                f"model file {path!r} was trained on {kind} {have}, but {env_name} gives {want}; "
                "evaluate it on the id and options it was trained on"
            )
    kwargs, use_sde = saved.data.get("policy_kwargs", {}), bool(saved.data.get("use_sde", False))
    return LoadedPolicy(
        build_policy(saved.policy_class, observation_space, action_space, kwargs, use_sde, saved.policy_state, path)
    )
