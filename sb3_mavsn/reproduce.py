"""``python -m sb3_mavsn.reproduce TABLE``: the paper's tables, our figures beside the paper's.

``TABLE`` is ``table1`` (rooms), ``table2`` (apartments), ``table3`` (the ablation, rooms) or
``table3-apartments`` (the same ablation on apartments, which the paper lacks: no paper figures).

Example::

    python -m sb3_mavsn.reproduce table1 --workers 2        # 200 tasks per cell, N = 1 .. 5, both object sets
    python -m sb3_mavsn.reproduce table3 --episodes 1 --agents 1 2 --objects known --set max_steps=20 --json

Every row of the table (:data:`sb3_mavsn.methods.TABLES`) that is a reference controller or has
shipped weights for the table's suite is evaluated with :func:`sb3_mavsn.evaluate.evaluate` in
the method's own env options, on the same test tasks for every method and N. Rows without
weights are printed as missing, with the reason, not dropped. Below each row the paper's
figures, ``(paper)``. ``--set KEY=VALUE`` options go on top of every row's options (e.g.
``max_steps=20`` for a quick run). Written atomically to ``--out`` (default
``runs/reproduce/<suite>``): ``<table>.csv`` (one line per method, objects set, N and metric,
ours and the paper's), ``<table>.json`` (what ``--json`` prints) and ``<table>.png`` (SR, SPL
and EI against N per method; needs matplotlib, the ``plots`` extra, else skipped with a note).
Each (row, objects set, N) cell is also kept, with its episodes, in
``rows/<slug>/<objects>-N<n>-<digest>.json`` as soon as it is evaluated, with what it depends on
(suite, tasks, seed, options, the package version, the SHA-256 of the row's weights and of the
shipped segmenter and codec) and its wall time (``timing``); a later run with the same settings
reuses it (one line on stderr per row says so), so a long table survives being stopped, can be
built a few cells at a time (``--agents 1 3 --objects known`` now, ``--objects unknown`` later,
then the whole table, which evaluates only the cells not kept yet), and Tables I and III, both
on rooms, share their ``ours`` cells (``table3-apartments`` shares Table II's). ``--rows SLUG
...`` evaluates only those rows' cells that are not kept and shows the other rows' kept cells
(the rest as missing); ``--kept`` evaluates nothing and shows every kept cell (e.g. ``--out
docs/results/rooms``, the cells behind the README's tables); ``--fresh`` evaluates again,
reusing no kept cell. The key does not see code changes within a version: use ``--fresh`` after
changing the package.
"""

from __future__ import annotations

import argparse
import csv
import functools
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import sb3_mavsn
from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.cli import parse_options, run_cli
from sb3_mavsn.comm.autoencoder import DEFAULT_WEIGHTS as CODEC_WEIGHTS
from sb3_mavsn.evaluate import EpisodeRecord, evaluate, summarise, table_header
from sb3_mavsn.methods import SUITES, TABLES, Table, method, table
from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS

METRICS = ("SR", "SPL", "EI")
Cells = dict[str, dict[str, dict[str, float | None]]]
"""One method's figures: objects set -> N (as text) -> metric -> percent (``None``: undefined or missing)."""


ROWS = "rows"
"""The sub-folder of ``--out`` that keeps each evaluated cell (``<slug>/<objects>-N<n>-<digest>.json``)."""


def reproduce(
    entry: Table,
    agents: Sequence[int],
    objects: Sequence[str],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    folder: str | None = None,
    only: Sequence[str] | None = None,
    skipped: dict[str, str] | None = None,
    fresh: bool = False,
    log: Callable[[str], None] | None = None,
    **overrides: object,
) -> dict[str, Cells]:
    """Every row's cells in percent (``None`` for a cell that is not evaluated).

    Every row's controller is built first, with ``overrides``, so that bad options and weights
    that do not fit the suite fail before any episode runs. Each cell's episodes run on their own
    (N = 1 too, which EI needs) and are kept at once, so a stopped run loses one cell at most.

    :param folder: where each evaluated cell is kept (``folder/rows/<slug>/...``, with what made
        it: :func:`cell_key`); a later call with the same key reuses it instead of evaluating again,
        so a long table can be stopped and resumed, or built a few cells at a time.
    :param only: evaluate only these rows' (slugs') cells that are not kept; the others show their kept cells.
    :param skipped: when given, gets ``slug -> why`` for every row left without figures.
    :param fresh: evaluate again, reusing no kept cell.
    :param log: called with one line per row that reuses kept cells.
    :raises ValueError: for weights that do not fit the suite, bad options or a slug of ``only``
        that is not a row of the table.
    """
    for slug in only or ():
        if slug not in entry.rows:
            raise ValueError(f"row {slug!r} is not in {entry.name}; expected some of {list(entry.rows)}")
    specs = {slug: method(slug).spec(entry.suite, overrides) for slug in entry.rows}
    why = {} if skipped is None else skipped
    counts = sorted({1, *agents})
    out: dict[str, Cells] = {}
    for slug, spec in specs.items():
        evaluating = spec is not None and (only is None or slug in only)
        records: list[EpisodeRecord] = []
        reused = 0
        for objects_set in objects:
            for n in counts:
                key = cell_key(entry.suite, slug, objects_set, n, episodes, seed, overrides)
                kept = None if fresh or spec is None else _kept_cell(folder, key)
                if kept is not None:
                    records += kept
                    reused += 1
                elif evaluating:
                    options = {**method(slug).options, **overrides}
                    start = time.perf_counter()
                    cell = evaluate(
                        SUITES[entry.suite],
                        spec,
                        [n],
                        [objects_set],
                        episodes,
                        seed,
                        progress,
                        workers,
                        single=False,
                        **options,
                    )
                    seconds = round(time.perf_counter() - start, 1)
                    _keep_cell(folder, key, cell, {"seconds": seconds, "workers": workers})
                    records += cell
        if reused and log is not None:
            log(
                f"reused {reused} of {len(objects) * len(counts)} cells of {slug} kept in "
                f"{os.path.join(folder, ROWS, slug)} (same settings; --fresh evaluates again)"  # type: ignore[arg-type]
            )
        if not records:
            reason = (
                "no cell kept with these settings (--kept evaluates nothing)"
                if only is not None and not only
                else "not evaluated in this run (not in --rows, and no cell kept with these settings)"
            )
            why[slug] = method(slug).missing(entry.suite) or reason
        out[slug] = _cells(records, objects, agents)
    return out


def _keep_cell(
    folder: str | None, key: dict[str, object], records: Sequence[EpisodeRecord], timing: dict[str, object]
) -> None:
    """Write one cell's episodes to ``folder`` (when given), atomically, under its key, with how
    long they took (``timing``: wall ``seconds`` on ``workers`` processes; not part of the key)."""
    if folder is None:
        return
    path = _cell_path(folder, key)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    body = {"key": key, "timing": timing, "records": [asdict(r) for r in records]}
    atomic_write_bytes(path, json.dumps(body, indent=1, allow_nan=False).encode())


def _cells(records: Sequence[EpisodeRecord], objects: Sequence[str], agents: Sequence[int]) -> Cells:
    """SR, SPL and EI in percent per objects set and N from whatever cells ``records`` hold (``None``
    for a cell without episodes, and for EI without the N = 1 cell on the same objects)."""
    summary = summarise(records, agents)
    nothing = {n: dict.fromkeys(METRICS, math.nan) for n in agents}
    return {
        o: {str(n): {k: _percent(f[k]) for k in METRICS} for n, f in summary.get(o, nothing).items()} for o in objects
    }


def cell_key(
    suite: str,
    slug: str,
    objects: str,
    agents: int,
    episodes: int,
    seed: int,
    overrides: dict[str, object],
) -> dict[str, object]:
    """What one cell's episodes depend on: the suite, the row, the objects set and N, the tasks,
    seed, env options, the package version and the SHA-256 of the row's weights, of the shipped
    segmenter (the one ``segmentation`` names; ``"learned"``'s for the oracle) and of the map
    codec. (Code changes within a version are not seen: evaluate again with ``--fresh`` after
    changing the package.)"""
    row = method(slug)
    weights = row.weights_for(suite)
    options = {**row.options, **overrides}
    return {
        "suite": suite,
        "method": slug,
        "objects": objects,
        "agents": int(agents),
        "episodes": int(episodes),
        "seed": int(seed),
        "options": json.loads(json.dumps(dict(sorted(options.items())), default=str)),
        "version": sb3_mavsn.__version__,
        "weights_sha256": None if weights is None else _sha256(weights),
        "networks_sha256": {
            "segmenter": _sha256(LEARNED_WEIGHTS.get(str(options.get("segmentation")), LEARNED_WEIGHTS["learned"])),
            "codec": _sha256(CODEC_WEIGHTS),
        },
    }


@functools.lru_cache(maxsize=32)
def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _cell_path(folder: str, key: dict[str, object]) -> str:
    """Where ``folder`` keeps the cell made with ``key`` (the digest tells apart other settings)."""
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]
    return os.path.join(folder, ROWS, str(key["method"]), f"{key['objects']}-N{key['agents']}-{digest}.json")


def _kept_cell(folder: str | None, key: dict[str, object]) -> list[EpisodeRecord] | None:
    """The episodes of the cell kept in ``folder`` when it was made with ``key``, else ``None``."""
    if folder is None:
        return None
    try:
        body = json.loads(Path(_cell_path(folder, key)).read_text())
        if not isinstance(body, dict) or body.get("key") != key:
            return None
        return [EpisodeRecord(**r) for r in body["records"]]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return None


def _percent(value: float) -> float | None:
    """A fraction as a percent rounded to 0.01, ``None`` when undefined."""
    return None if math.isnan(value) else round(100 * value, 2)


def format_table(
    entry: Table, cells: dict[str, Cells], agents: Sequence[int], skipped: dict[str, str] | None = None
) -> str:
    """The paper's layout: per objects set, each row's figures and below it the paper's, then the notes.

    :param skipped: ``slug -> why`` of rows without figures (default: the rows the registry cannot build).
    """
    if skipped is None:
        skipped = {s: why for s in cells if (why := method(s).missing(entry.suite)) is not None}

    def values(figures: dict[str, dict[str, float | None]] | None, missing: bool) -> str:
        def cell(n: int) -> list[str]:
            f = None if missing or figures is None else figures[str(n)]
            if f is None or f["SR"] is None:  # no episodes (SR is defined for any): not evaluated
                return ["missing"] * len(METRICS)
            return ["-" if f[k] is None else f"{f[k]:.2f}" for k in METRICS]

        return " | ".join(v for n in agents for v in cell(n))

    lines = table_header(agents)
    for objects in next(iter(cells.values())):
        for slug, by_objects in cells.items():
            row = method(slug)
            setting = f"{objects.capitalize()} objects"
            lines.append(f"| {setting} | {row.name} | {values(by_objects[objects], slug in skipped)} |")
            paper = {str(n): entry.paper_cell(slug, objects, n) for n in agents}
            if None not in paper.values():
                lines.append(f"| {setting} | {row.name} (paper) | {values(paper, False)} |")  # type: ignore[arg-type]
    notes = [f"- {method(s).name} ({s}): missing, {why}" for s, why in skipped.items()]
    return "\n".join([*lines, "", *notes])


def csv_bytes(entry: Table, cells: dict[str, Cells]) -> bytes:
    """One line per method, objects set, N and metric: our figure and the paper's (empty: none)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["table", "method", "name", "objects", "N", "metric", "ours", "paper"])
    for slug, by_objects in cells.items():
        for objects, by_n in by_objects.items():
            for n, figures in by_n.items():
                paper = entry.paper_cell(slug, objects, int(n)) or {}
                for k in METRICS:
                    ours, theirs = figures[k], paper.get(k)
                    writer.writerow(
                        [
                            entry.name,
                            slug,
                            method(slug).name,
                            objects,
                            n,
                            k,
                            "" if ours is None else ours,
                            "" if theirs is None else theirs,
                        ]
                    )
    return buffer.getvalue().encode()


def figure_bytes(entry: Table, cells: dict[str, Cells], agents: Sequence[int]) -> bytes | None:
    """A PNG of SR, SPL and EI against N per evaluated method (the paper's dashed), ``None`` without matplotlib."""
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects_sets = list(next(iter(cells.values())))
    fig, axes = plt.subplots(len(objects_sets), 3, figsize=(13, 3.6 * len(objects_sets)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for row, objects in enumerate(objects_sets):
        for col, k in enumerate(METRICS):
            ax = axes[row][col]
            for index, (slug, by_objects) in enumerate(cells.items()):
                colour = colours[index % len(colours)]
                ours = [by_objects[objects][str(n)][k] for n in agents]
                if any(v is not None for v in ours):
                    ax.plot(
                        agents,
                        [math.nan if v is None else v for v in ours],
                        "o-",
                        color=colour,
                        label=method(slug).name,
                    )
                paper = [entry.paper_cell(slug, objects, n) for n in agents]
                if None not in paper:
                    theirs = [math.nan if p[k] is None else p[k] for p in paper]  # type: ignore[index]
                    ax.plot(agents, theirs, ".--", color=colour, alpha=0.6, label=f"{method(slug).name} (paper)")
            ax.set(title=f"{k} (%), {objects} objects", xlabel="N", xticks=list(agents))
    labels = {label: handle for ax in axes.flat for handle, label in zip(*ax.get_legend_handles_labels(), strict=True)}
    fig.legend(labels.values(), labels.keys(), fontsize=7, loc="center right")
    fig.suptitle(entry.caption)
    fig.tight_layout(rect=(0, 0, 0.82, 1))
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("table", help=f"one of {sorted(TABLES)}")
    parser.add_argument("--episodes", type=int, default=200, help="test tasks per (objects, N) cell (default 200)")
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3, 4, 5], help="numbers of agents N")
    parser.add_argument("--objects", nargs="+", default=["known", "unknown"], choices=["known", "unknown"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="processes the tasks are split over (same results)")
    parser.add_argument("--out", default=None, help="results folder (default runs/reproduce/<suite>)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="env options on top of every row's")
    parser.add_argument(
        "--rows", nargs="+", default=None, metavar="SLUG", help="evaluate only these rows; others kept or missing"
    )
    parser.add_argument("--fresh", action="store_true", help="evaluate again, reusing no cell kept in --out/rows")
    parser.add_argument(
        "--kept", action="store_true", help="evaluate nothing: the table of the cells kept in --out/rows"
    )
    args = parser.parse_args(argv)
    entry = table(args.table)
    if args.kept and (args.rows is not None or args.fresh):
        raise ValueError("--kept evaluates nothing; expected it without --rows and --fresh")
    for n in args.agents:
        if not 1 <= n <= 5:
            raise ValueError(f"--agents {n} is out of range; expected 1..5")
    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes} is out of range; expected at least 1")
    if not 1 <= args.workers <= 64:
        raise ValueError(f"--workers {args.workers} is out of range; expected 1..64")
    agents, objects = sorted(set(args.agents)), list(dict.fromkeys(args.objects))
    overrides = parse_options(args.set)
    folder = args.out or os.path.join("runs", "reproduce", entry.suite)
    skipped: dict[str, str] = {}
    rows = () if args.kept else args.rows
    cells = reproduce(
        entry, agents, objects, args.episodes, args.seed, args.workers, not args.json, folder, rows, skipped,
        args.fresh, functools.partial(print, file=sys.stderr), **overrides,
    )  # fmt: skip
    body = {"table": entry.name, "suite": entry.suite, "episodes": args.episodes, "seed": args.seed, "cells": cells}
    text = json.dumps(body, allow_nan=False)
    info = sys.stderr if args.json else sys.stdout
    if args.json:
        print(text)
    else:
        print(f"{entry.caption}: {SUITES[entry.suite]}, {args.episodes} test tasks per cell, seed {args.seed}, in %")
        print(format_table(entry, cells, agents, skipped))
    os.makedirs(folder, exist_ok=True)
    name = os.path.join(folder, entry.name)
    atomic_write_bytes(f"{name}.json", text.encode())
    atomic_write_bytes(f"{name}.csv", csv_bytes(entry, cells))
    png = figure_bytes(entry, cells, agents)
    if png is None:
        print(f"note: matplotlib is not installed, so no {entry.name}.png (pip install 'sb3-mavsn[plots]')", file=info)
    else:
        atomic_write_bytes(f"{name}.png", png)
    print(f"wrote {name}.csv, {entry.name}.json{'' if png is None else f' and {entry.name}.png'}", file=info)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
