"""The paper's methods and tables as data: what each row of Tables I-III is in this project.

Every method is one :class:`Method`: the paper's name as printed in its tables, a command-line
slug, its env options (:class:`~sb3_mavsn.envs.config.EnvConfig` keywords), what drives the
agents (a policy class trained by the recipe, or a reference controller), and the weights the
package ships per suite (:func:`shipped_weights`). A method without shipped weights is still registered, so that
``python -m sb3_mavsn.reproduce`` shows its row as missing instead of dropping it; ``gap`` says
what the project lacks before it can be trained at all. :data:`TABLES` lists each table's
rows in the paper's order with the paper's figures (SR / SPL / EI in %, N = 1 .. 5, known and
unknown objects; ``None`` where the paper prints ``-``).

Every map method is trained and evaluated in the paper's setting, :data:`PAPER_SETTING`
(learned segmentation and the autoencoder channel).
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from sb3_mavsn.cli import set_flags
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.evaluate import ControllerSpec, check_model_fits
from sb3_mavsn.models import PRETRAINED_MODEL

SUITES = {"rooms": "MAVSN-v0", "apartments": "MAVSN-Apartments-v0"}
"""The registered id of each suite (AI2-THOR-style rooms: Tables I and III; RoboTHOR-style apartments: Table II)."""
PAPER_SETTING: dict[str, object] = {"segmentation": "learned", "codec": "autoencoder"}
"""The paper's perception and channel, for every map method."""
PACKAGE = Path(__file__).resolve().parent
RECIPE_ARGUMENTS: tuple[str, ...] = (
    "--agents", "3", "--n-envs", "4", "--timesteps", "0",
    "--imitate-decisions", "20000", "--imitate-rounds", "4", "--imitate-epochs", "4", "--imitate-noise", "0.1",
)  # fmt: skip
"""``python -m sb3_mavsn.train`` flags of the one recipe every learned method is trained with
(``train --method`` puts them before the user's own flags, which win): 4 DAgger rounds of 20,000
agent decisions of the privileged teacher (:mod:`sb3_mavsn.training.imitation`), no PPO step yet."""
RECIPE_HYPERPARAMETERS: dict[str, object] = {
    "learning_rate": 0.0001,
    "gamma": 0.99,
    "n_steps": 64,
    "batch_size": 128,
    "n_epochs": 4,
    "gae_lambda": 0.95,
    "ent_coef": 0.001,
    "clip_range": 0.2,
}
"""PPO hyperparameters of the recipe (those of ``zoo_configs/ppo_spatial.yml``; a test keeps them
equal). Without PPO steps only ``gamma`` matters: it discounts the value targets of the clone."""
POLICY_MODULE = "sb3_mavsn.policies"


def shipped_weights(slug: str, suite: str) -> str:
    """Where the package keeps a method's weights for ``suite`` (relative to the package): a
    folder per method and suite holding the policy file and its model card, as
    ``python -m sb3_mavsn.training.shipping --out`` writes them."""
    return f"policies/weights/{slug}-{check_suite(suite)}/{PRETRAINED_MODEL.name}"


@dataclass(frozen=True)
class Method:
    """One method of the paper (or an extra reference row) as this project builds it.

    :param slug: the command-line name.
    :param name: the name the paper's tables print.
    :param options: env options on top of the suite's id.
    :param policy: the policy class a learned method trains (``sb3_mavsn.policies``) with the
        recipe (:data:`RECIPE_ARGUMENTS`), else ``None``.
    :param controller: the reference controller (:data:`~sb3_mavsn.controllers.CONTROLLERS`) of a
        method that learns nothing, else ``None``.
    :param gap: what the project lacks to build the method as the paper describes it (``None``: nothing).
    """

    slug: str
    name: str
    options: Mapping[str, object] = field(default_factory=dict, hash=False)
    policy: str | None = None
    controller: str | None = None
    gap: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))  # read-only: entries share it

    @property
    def action_mode(self) -> str:
        """``"subgoal"`` (the hierarchical decision) or ``"primitive"``."""
        return str(self.options.get("action_mode", "subgoal"))

    def weights_for(self, suite: str) -> str | None:
        """The path of the weights the package ships for ``suite`` (:func:`shipped_weights`), ``None``
        when it ships none (a controller needs none)."""
        path = PACKAGE / shipped_weights(self.slug, suite)
        return str(path) if self.policy is not None and path.is_file() else None

    def missing(self, suite: str) -> str | None:
        """Why the method cannot be evaluated on ``suite`` (``None``: it can)."""
        if self.controller is not None or self.weights_for(suite) is not None:
            return None
        if self.gap is not None:
            return f"not buildable yet: {self.gap}"
        return f"no shipped {suite} weights; train them with {self.train_command(suite)}"

    def spec(self, suite: str, overrides: Mapping[str, object] | None = None) -> ControllerSpec | None:
        """What drives the agents on ``suite`` with the method's options and ``overrides`` (``None``
        when :meth:`missing`).

        :raises ValueError: in one line for options the env refuses, or when the shipped weights
            do not fit the suite's spaces under them.
        """
        options = {**self.options, **(overrides or {})}
        EnvConfig.from_kwargs(**options)
        if self.controller is not None:
            return ControllerSpec(controller=self.controller)
        path = self.weights_for(suite)
        if path is None:
            return None
        env_id = SUITES[suite]
        spec = ControllerSpec(model=path, env_id=env_id, options=tuple(sorted(options.items())))
        try:
            check_model_fits(spec.loaded_model(), env_id, **options)
        except ValueError as exc:
            raise ValueError(f"{self.slug}: its {suite} weights {path!r} do not fit {env_id}: {exc}") from None
        return spec

    @property
    def trainable(self) -> bool:
        """Whether ``python -m sb3_mavsn.train --method`` can train it (a learned method the project can build)."""
        return self.policy is not None and self.gap is None

    def hyperparameters(self) -> dict[str, object]:
        """The recipe's PPO hyperparameters with the method's policy class (as an RL-Zoo entry).

        :raises ValueError: for a method that learns nothing.
        """
        if self.policy is None:
            raise ValueError(f"method {self.slug!r} is the {self.controller!r} controller; it has no policy to train")
        return {"policy": f"{POLICY_MODULE}.{self.policy}", **RECIPE_HYPERPARAMETERS}

    def train_command(self, suite: str) -> str | None:
        """The ``python -m sb3_mavsn.train`` line that trains the method on ``suite`` (``None``: not trainable)."""
        if not self.trainable:
            return None
        return shlex.join(
            ["python", "-m", "sb3_mavsn.train", "--method", self.slug, "--env", SUITES[check_suite(suite)]]
        )

    def why_untrainable(self) -> str | None:
        """Why ``train --method`` refuses the method, in one line (``None``: it trains)."""
        if self.controller is not None:
            return (
                f"method {self.slug!r} is the {self.controller!r} controller and learns nothing; "
                f"evaluate it with python -m sb3_mavsn.evaluate --controller {self.controller}{set_flags(self.options)}"
            )
        if self.gap is not None:
            return f"method {self.slug!r} cannot be trained yet: {self.gap}"
        return None


def check_suite(suite: str) -> str:
    """``suite`` itself.

    :raises ValueError: for a suite that does not exist.
    """
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; expected one of {sorted(SUITES)}")
    return suite


def suite_of(env_id: str) -> str:
    """The suite whose id is ``env_id`` (methods train and ship weights per suite).

    :raises ValueError: for an id that is no suite's.
    """
    for suite, suite_id in SUITES.items():
        if suite_id == env_id:
            return suite
    raise ValueError(f"--env {env_id!r}: methods run on a suite; expected one of {sorted(SUITES.values())}")


_RGB = {"observation": "rgb", "sharing": "none", "action_mode": "primitive"}
_MAP_POLICY = {"policy": "SpatialMAVSNPolicy"}  # one logit per sub-goal cell
_DENSE_POLICY = {"policy": "MAVSNPolicy"}  # primitive actions: the dense head
METHODS: dict[str, Method] = {
    m.slug: m
    for m in (
        Method("random", "Random", _RGB, controller="random"),
        Method("rgb-rl", "RGB+IR", _RGB, gap="no ResNet-18 + A3C RGB policy yet (the RGB baselines issue)"),
        Method(
            "rgb-sp-rl",
            "RGB+SP.+IR",
            _RGB,
            gap="no RGB policy with the scene-prior GCN yet (the RGB baselines issue)",
        ),
        Method(
            "cordial-sync",
            "Cordial Sync",
            {**_RGB, "prior": False},
            gap="no talk/reply message rounds or SYNC policy between agents yet (the RGB baselines issue)",
        ),
        Method(
            "central-no-sp", "Central w/o SP.", {**PAPER_SETTING, "sharing": "central", "prior": False}, **_MAP_POLICY
        ),
        Method("ours", "Ours", PAPER_SETTING, **_MAP_POLICY),
        Method("central", "Central*", {**PAPER_SETTING, "sharing": "central"}, **_MAP_POLICY),
        Method(
            "ours-no-semmap",
            "Ours w/o SemMap.",
            {**PAPER_SETTING, "observation": "rgb"},
            **_DENSE_POLICY,
        ),
        Method("ours-no-sp", "Ours w/o SP.", {**PAPER_SETTING, "prior": False}, **_MAP_POLICY),
        Method("ours-no-hiedec", "Ours w/o HieDec.", {**PAPER_SETTING, "action_mode": "primitive"}, **_DENSE_POLICY),
        Method("random-subgoal", "Random sub-goal", PAPER_SETTING, controller="random"),
        Method("frontier", "Frontier", PAPER_SETTING, controller="frontier"),
    )
}
"""Every method by slug."""


def method(slug: str) -> Method:
    """The method called ``slug``.

    :raises ValueError: for a name that is not registered.
    """
    if slug not in METHODS:
        raise ValueError(f"unknown method {slug!r}; expected one of {sorted(METHODS)}")
    return METHODS[slug]


Figures = tuple[float | None, ...]
"""SR, SPL, EI (%) for N = 1 .. 5 in the paper's column order (15 values, ``None`` where it prints ``-``)."""


def _figures(text: str) -> Figures:
    """A table row's 15 figures as the paper prints them (``-``: none)."""
    words = text.split()
    if len(words) != 15:
        raise AssertionError(f"{text!r} has {len(words)} figures; a row has 15")
    return tuple(None if word == "-" else float(word) for word in words)


@dataclass(frozen=True)
class Table:
    """One table of the paper (or its ablation on the other suite): its suite, rows and the paper's figures.

    :param rows: method slugs, the paper's rows first, then this project's extra reference rows.
    :param paper: per objects set and slug, the paper's row as it prints it (15 figures, see
        :data:`Figures`); rows the paper lacks are absent.
    """

    name: str
    caption: str
    suite: str
    rows: tuple[str, ...]
    paper: Mapping[str, Mapping[str, str]] = field(hash=False)

    def paper_cell(self, slug: str, objects: str, n: int) -> dict[str, float | None] | None:
        """The paper's SR, SPL and EI (%) of one cell, ``None`` for a row the paper lacks."""
        text = self.paper.get(objects, {}).get(slug)
        if text is None:
            return None
        return dict(zip(("SR", "SPL", "EI"), _figures(text)[3 * (n - 1) : 3 * n], strict=True))


_OURS_ROOMS = {
    "known": "45.19 18.25 - 47.02 19.13 31.01 47.60 21.99 41.33 47.77 23.25 43.55 48.02 23.30 43.60",
    "unknown": "43.81 16.35 - 43.95 16.55 30.00 44.56 17.25 39.05 45.25 17.93 39.98 46.17 18.07 40.02",
}
"""Ours in AI2-THOR: the same figures in Tables I and III."""

_PAPER_I = {
    "known": {
        "random": "8.02 3.12 - 8.31 3.22 10.01 8.33 3.35 12.10 8.51 3.76 12.25 8.55 3.79 12.27",
        "rgb-rl": "23.30 13.51 - 23.49 13.60 25.50 24.05 13.69 35.15 24.39 14.06 35.69 24.45 14.30 37.01",
        "rgb-sp-rl": "25.63 14.77 - 26.13 14.86 28.33 27.29 15.06 37.23 28.17 16.30 37.36 28.35 16.43 37.69",
        "cordial-sync": "35.73 14.88 - 36.25 15.30 28.56 36.80 16.61 38.81 37.02 17.03 39.23 37.15 17.82 39.35",
        "central-no-sp": "41.00 15.10 - 43.17 15.56 29.07 44.03 18.01 40.03 44.28 18.32 40.31 44.50 18.39 40.36",
        "ours": _OURS_ROOMS["known"],
        "central": "45.19 18.25 - 47.93 19.66 32.10 48.16 22.33 42.00 48.71 23.56 43.59 48.90 23.69 43.75",
    },
    "unknown": {
        "random": "8.00 3.13 - 8.28 3.20 9.96 8.31 3.32 12.05 8.45 3.76 12.09 8.53 3.70 12.12",
        "rgb-rl": "16.05 6.89 - 16.33 7.02 20.03 17.27 7.55 30.76 17.66 7.90 33.77 17.70 8.02 33.90",
        "rgb-sp-rl": "20.25 9.95 - 21.33 10.55 25.74 22.05 11.12 33.32 23.35 12.03 35.66 23.58 12.25 36.05",
        "cordial-sync": "32.55 12.03 - 33.19 12.88 27.35 34.12 13.27 35.20 35.33 14.85 36.55 35.63 15.05 36.61",
        "central-no-sp": "39.73 13.06 - 40.20 13.75 28.35 41.88 15.12 39.12 43.01 17.00 40.17 43.29 17.22 40.26",
        "ours": _OURS_ROOMS["unknown"],
        "central": "43.81 16.35 - 43.98 17.01 30.75 45.15 18.85 40.33 46.33 19.60 41.35 46.72 19.77 41.66",
    },
}

_PAPER_II = {
    "known": {
        "random": "6.75 2.83 - 6.83 2.91 9.35 6.88 3.01 11.35 7.12 3.09 11.39 7.30 3.55 11.88",
        "rgb-rl": "19.72 10.33 - 20.03 10.52 23.15 21.85 11.08 33.90 22.12 12.01 34.15 22.39 12.25 34.23",
        "rgb-sp-rl": "20.90 11.05 - 21.76 11.69 25.70 23.15 12.76 35.01 24.09 12.90 35.80 24.87 13.15 35.88",
        "cordial-sync": "31.87 11.77 - 32.22 12.30 26.65 34.05 13.65 38.02 35.11 14.63 39.01 35.65 14.88 39.20",
        "central-no-sp": "36.15 12.60 - 37.76 12.99 28.88 38.95 15.03 39.95 39.16 15.25 40.35 39.17 15.30 40.39",
        "ours": "40.85 13.95 - 42.20 14.17 30.55 42.33 17.75 41.55 42.52 19.06 43.62 43.01 20.23 43.65",
        "central": "40.85 13.95 - 42.76 15.08 31.63 42.85 18.05 42.05 42.91 19.88 43.88 43.15 20.33 43.93",
    },
    "unknown": {
        "random": "6.57 2.80 - 6.83 2.88 9.25 6.85 2.97 11.30 7.10 3.00 11.36 7.22 3.32 11.55",
        "rgb-rl": "13.36 5.89 - 13.85 6.33 19.50 15.39 7.35 27.12 16.05 8.06 30.55 16.88 8.60 30.96",
        "rgb-sp-rl": "15.39 8.25 - 16.48 9.13 22.12 17.32 10.01 32.50 18.85 11.58 33.23 19.05 11.33 33.70",
        "cordial-sync": "28.55 10.03 - 29.12 11.31 24.85 31.56 12.05 36.77 33.35 12.90 37.50 33.62 13.05 37.89",
        "central-no-sp": "33.49 11.88 - 34.88 12.05 26.10 35.23 13.15 37.53 36.00 14.07 39.42 36.23 14.57 39.55",
        "ours": "38.66 12.12 - 39.89 12.65 29.36 40.88 14.96 39.33 41.15 15.50 40.85 41.33 15.72 40.99",
        "central": "38.66 12.12 - 40.19 13.30 30.35 41.33 15.21 40.25 41.89 16.33 41.25 42.07 16.93 41.60",
    },
}

_PAPER_III = {
    "known": {
        "ours-no-semmap": "30.33 12.50 - 31.85 13.39 23.33 33.65 15.06 25.68 34.09 15.25 27.30 34.21 15.30 27.52",
        "ours-no-sp": "41.00 15.10 - 42.85 15.21 28.55 43.25 17.15 39.02 43.31 18.01 39.95 43.50 18.23 40.01",
        "ours-no-hiedec": "38.88 14.76 - 40.33 15.09 28.08 42.87 17.03 39.01 43.22 17.75 39.66 43.39 18.00 39.63",
        "ours": _OURS_ROOMS["known"],
    },
    "unknown": {
        "ours-no-semmap": "23.50 7.21 - 24.39 8.01 20.12 26.02 10.23 22.10 27.25 11.60 25.11 27.40 11.88 25.60",
        "ours-no-sp": "39.73 13.06 - 39.33 13.25 27.10 41.16 14.88 38.60 42.59 15.98 38.89 42.70 16.10 39.05",
        "ours-no-hiedec": "36.50 12.12 - 38.00 13.10 26.56 40.01 14.66 38.55 42.39 15.66 38.80 42.60 15.73 38.91",
        "ours": _OURS_ROOMS["unknown"],
    },
}

_COMPARISON = (
    "random",
    "rgb-rl",
    "rgb-sp-rl",
    "cordial-sync",
    "central-no-sp",
    "ours",
    "central",
    "random-subgoal",
    "frontier",
)
"""The rows of Tables I and II: the paper's, then this project's two reference controllers."""

_ABLATION = ("ours-no-semmap", "ours-no-sp", "ours-no-hiedec", "ours")
"""The rows of Table III: the three ablations, then the full method."""

TABLES: dict[str, Table] = {
    "table1": Table(
        "table1",
        "Table I: multi-agent embodied visual semantic navigation in AI2-THOR (rooms)",
        "rooms",
        _COMPARISON,
        _PAPER_I,
    ),
    "table2": Table(
        "table2",
        "Table II: multi-agent embodied visual semantic navigation in RoboTHOR (apartments)",
        "apartments",
        _COMPARISON,
        _PAPER_II,
    ),
    "table3": Table(
        "table3",
        "Table III: ablation in AI2-THOR (rooms)",
        "rooms",
        _ABLATION,
        _PAPER_III,
    ),
    "table3-apartments": Table(
        "table3-apartments",
        "Table III's ablation in apartments (this project's; the paper runs it in AI2-THOR only)",
        "apartments",
        _ABLATION,
        {},
    ),
}
"""The paper's tables, and Table III's rows on apartments (no paper figures), by command-line name."""


def table(name: str) -> Table:
    """The table called ``name``.

    :raises ValueError: for a name that is not a table.
    """
    if name not in TABLES:
        raise ValueError(f"unknown table {name!r}; expected one of {sorted(TABLES)}")
    return TABLES[name]
