"""``python -m sb3_mavsn.perception {train,eval}``: train the learned segmenter, or score it.

- ``train [--frames N --epochs E --out PATH --seed S --scenes train|generated --extents --faces]`` renders N
  frames in the TRAINING scenes of both families, or in generated scenes outside every train
  and test scene (a quarter of them with other agents in view), reduces them to region
  graphs, trains the network (from scratch, or further from ``--start`` weights, with ``--average``
  their mean over the epochs) with a progress bar, and writes the weights
  atomically (a plain dict of tensors and metadata that loads with
  ``torch.load(weights_only=True)``).
- ``eval [--weights PATH --frames N --seed S --held-out --region-bound]`` prints per-class IoU and mIoU on N
  frames of each family's TEST scenes (a quarter of them with other agents in view), beside
  the nearest-colour baseline's mIoU (on its own 150 test frames of the same scenes without
  other agents: it labels pixel by pixel, too slow for more);
  with ``--held-out``, on frames of generated scenes that no training reaches instead (the
  set to choose between candidate weights on); with ``--region-bound``, also the mIoU of the
  weights' regions each labelled with its majority true label (what the regions allow).
- ``calibrate [--weights PATH --frames N --seed S --sweeps K --out PATH]`` fits one offset per
  label to the logits of the weights on N new views of the generated training scenes, so that
  their region-level mIoU (the mean of both families') is highest, and writes the weights with
  the offsets in the classifier's bias (:mod:`sb3_mavsn.perception.calibration`).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shlex
import sys
import time

import numpy as np
import torch

from sb3_mavsn.cli import integer, parse_options, positive_int, run_cli
from sb3_mavsn.perception.calibration import family_scores, fit_offsets, offset_miou, with_offsets
from sb3_mavsn.perception.learned import DEFAULT_WEIGHTS, LearnedSegmenter
from sb3_mavsn.perception.nearest_colour import nearest_colour_miou
from sb3_mavsn.perception.network import NetConfig, RegionNet, save_weights
from sb3_mavsn.perception.scores import iou_per_class, mean_iou
from sb3_mavsn.perception.training import (
    AGENTS_IN_VIEW,
    HELD_OUT_SCENES,
    SOFT_WEIGHT,
    TEST_FRAMES,
    check_descriptors,
    family_frames,
    gather_graphs,
    region_bound_confusion,
    scoring_frames,
    segmented_confusion,
    teacher_probabilities,
    train_regionnet,
)
from sb3_mavsn.scenes.families import FAMILIES, GENERATED
from sb3_mavsn.world.labels import CATALOG_DIGEST, LABEL_NAMES, NUM_LABELS


def _seed(text: str) -> int:
    value = integer(text, "a seed (an integer >= 0)")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is not a seed; expected an integer >= 0 (frame seeds)")
    return value


AGENTS_HELP = "share of frames that show other agents (the Agent label)"


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; expected a probability in 0..1") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{value} is not a probability in 0..1")
    return value


def _file_record(path: str) -> dict[str, str]:
    """A teacher's file name and SHA-256, so that distilled weights name the weights they learnt from."""
    with open(path, "rb") as handle:
        return {"file": os.path.basename(path), "sha256": hashlib.sha256(handle.read()).hexdigest()}


def _load_teachers(args: argparse.Namespace) -> list[RegionNet]:
    """The ``--teachers`` networks, checked against the descriptors this run gathers before its
    frames are rendered (which takes minutes), so that a mismatch fails at once.

    :raises ValueError: for a teacher that reads other descriptors, or ``--soft-weight`` without teachers.
    """
    if not args.teachers:
        if args.soft_weight is not None:
            raise ValueError(f"--soft-weight {args.soft_weight} needs --teachers; expected both or neither")
        return []
    teachers = [LearnedSegmenter.from_file(path).net for path in args.teachers]
    for path, teacher in zip(args.teachers, teachers, strict=True):
        check_descriptors(teacher.config, args, f"teacher {path!r}")
    return teachers


def _load_start(args: argparse.Namespace, config: NetConfig) -> RegionNet | None:
    """The ``--start`` network, checked against the architecture the run's options name before
    its frames are rendered.

    :raises ValueError: for a start of another architecture, naming each option that differs.
    """
    if args.start is None:
        return None
    net = LearnedSegmenter.from_file(args.start).net
    differ = [
        f"{name}={getattr(net.config, name)} (this run: {getattr(config, name)})"
        for name in config.to_dict()
        if getattr(net.config, name) != getattr(config, name)
    ]
    if differ:
        raise ValueError(
            f"--start {args.start!r} has {', '.join(differ)}; expected the architecture of the run's options"
        )
    return net


def _check_out_dir(path: str) -> None:
    out_dir = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")


def _command(args: argparse.Namespace) -> str:
    """The command line that ran, for the weights' metadata."""
    return "python -m sb3_mavsn.perception " + shlex.join(sys.argv[1:] if args.argv is None else args.argv)


def _train(args: argparse.Namespace) -> int:
    _check_out_dir(args.out)
    shares = parse_options(args.share) if args.share else None
    teachers = _load_teachers(args)
    config = NetConfig(
        NUM_LABELS,
        args.hidden,
        args.rounds,
        upright=args.upright,
        floor=args.floor,
        extents=args.extents,
        message=args.message,
        faces=args.faces,
    )
    start_net = _load_start(args, config)
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    data = gather_graphs(
        args.frames,
        args.scenes,
        args.seed,
        args.resolution,
        True,
        agents_in_view=args.agents_in_view,
        upright=args.upright,
        floor=args.floor,
        extents=args.extents,
        faces=args.faces,
        workers=args.workers,
        shares=shares,
    )
    render_s = time.perf_counter() - start
    soft_targets = teacher_probabilities(data, teachers) if teachers else None
    net, summary = train_regionnet(
        data,
        config,
        args.epochs,
        args.batch_frames,
        args.lr,
        args.seed,
        progress=True,
        soft_targets=soft_targets,
        soft_weight=SOFT_WEIGHT if args.soft_weight is None else args.soft_weight,
        start=start_net,
        average=args.average,
    )
    meta: dict[str, object] = {
        **summary,
        "num_labels": NUM_LABELS,
        "catalog_digest": CATALOG_DIGEST,
        "resolution": args.resolution,
        "families": sorted(FAMILIES),
        "split": args.scenes,
        "agents_in_view": args.agents_in_view,
        "threads": args.threads,
        "render_workers": args.workers,
        "family_frames": family_frames(args.frames, shares),
        "render_seconds": round(render_s, 1),
        **({"teachers": [_file_record(path) for path in args.teachers]} if args.teachers else {}),
        **({"start": _file_record(args.start)} if args.start else {}),
        "wall_seconds": round(time.perf_counter() - start, 1),
        "command": _command(args),
    }
    save_weights(args.out, net, meta)
    print(f"wrote {args.out} ({os.path.getsize(args.out) / 1e6:.2f} MB) after {meta['wall_seconds']} s")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    _check_out_dir(args.out)
    segmenter = LearnedSegmenter.from_file(args.weights)
    net, meta = segmenter.net, segmenter.meta
    if "calibration" in meta:
        raise ValueError(f"--weights {args.weights!r} are calibrated already; expected the weights they came from")
    resolution = meta.get("resolution", 128)
    if not isinstance(resolution, int) or resolution < 1:
        raise ValueError(f"--weights {args.weights!r} record resolution {resolution!r}; expected a positive integer")
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    data = gather_graphs(
        args.frames,
        GENERATED,
        args.seed,
        resolution,
        True,
        agents_in_view=args.agents_in_view,
        upright=net.config.upright,
        floor=net.config.floor,
        extents=net.config.extents,
        faces=net.config.faces,
        workers=args.workers,
    )
    scores = family_scores(data, net, family_frames(args.frames))
    offsets, history = fit_offsets(list(scores.values()), args.sweeps)
    region_miou = {
        family: [round(offset_miou([s], np.zeros_like(offsets)), 4), round(offset_miou([s], offsets), 4)]
        for family, s in scores.items()
    }
    calibration = {
        "source": _file_record(args.weights),
        "frames": args.frames,
        "seed": args.seed,
        "scenes": "new views of the generated training scenes",
        "agents_in_view": args.agents_in_view,
        "objective": [round(v, 4) for v in history],
        "region_miou_before_after": region_miou,
        "offsets": [round(float(v), 2) for v in offsets],
        "seconds": round(time.perf_counter() - start, 1),
        "command": _command(args),
    }
    save_weights(args.out, with_offsets(net, offsets), {**meta, "calibration": calibration})
    for family, (before, after) in region_miou.items():
        print(f"{family}: region mIoU on the calibration frames {before:.3f} -> {after:.3f}")
    print(f"wrote {args.out} after {calibration['seconds']} s; score it with: eval --weights {args.out}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    segmenter = LearnedSegmenter.from_file(args.weights)
    torch.set_num_threads(args.threads)
    ious, summary = {}, []
    for family in sorted(FAMILIES):
        test = scoring_frames(family, args.frames, args.seed, args.agents_in_view, args.held_out)
        matrix = segmented_confusion(segmenter.segment_arrays, test)
        ious[family] = np.where(matrix.sum(axis=1) > 0, iou_per_class(matrix), np.nan)
        line = f"{family}: mIoU {mean_iou(matrix):.3f}"
        if args.baseline and not args.held_out:
            line += f" (nearest colour {nearest_colour_miou(family):.3f} on its own frames)"
        if args.region_bound:
            bound = region_bound_confusion(segmenter.net.config, test)
            line += f"; its regions with their majority true labels {mean_iou(bound):.3f}"
        where = f"held-out generated scenes from {HELD_OUT_SCENES}" if args.held_out else "test scenes"
        summary.append(f"{line}, {args.frames} frames of {where}, seed {args.seed}")
    families = sorted(FAMILIES)
    print(f"{'label':<16}" + "".join(f"{f:>12}" for f in families))
    for k in range(NUM_LABELS):
        if all(np.isnan(ious[f][k]) for f in families):
            continue
        print(f"{LABEL_NAMES[k]:<16}" + "".join(f"{ious[f][k]:>12.3f}" for f in families))
    print("\n".join(summary))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.perception", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train the learned segmenter (from scratch, or further from --start)")
    train.add_argument("--frames", type=positive_int, default=40_000, help="training frames (see --share)")
    train.add_argument("--epochs", type=positive_int, default=20)
    train.add_argument("--batch-frames", type=positive_int, default=64, help="frames per optimisation step")
    train.add_argument("--lr", type=float, default=2e-3, help="peak learning rate (one-cycle schedule)")
    train.add_argument("--hidden", type=positive_int, default=256, help="width of the region embeddings")
    train.add_argument("--rounds", type=int, default=2, help="message-passing rounds between adjacent regions")
    train.add_argument(
        "--message",
        type=positive_int,
        default=0,
        help="width of the messages between adjacent regions (a projection of the embedding; default: the embedding)",
    )
    train.add_argument("--seed", type=_seed, default=0)
    train.add_argument(
        "--scenes",
        choices=("train", GENERATED),
        default="train",
        help="frames from the families' training scenes, or from generated scenes outside every train and test scene",
    )
    train.add_argument("--resolution", type=positive_int, default=128, help="frame side in pixels")
    train.add_argument(
        "--flat",
        dest="upright",
        action="store_false",
        help="heights along the image's vertical, not the world's (the network then ignores the camera horizon)",
    )
    train.add_argument(
        "--floor-heights",
        dest="floor",
        action="store_true",
        help="heights above the floor (the camera's height added), not above the camera",
    )
    train.add_argument(
        "--extents",
        action="store_true",
        help="the network also reads each region's exact lateral and forward extents and its occluded boundary share",
    )
    train.add_argument(
        "--faces",
        action="store_true",
        help="regions also split where the surface turns between level and upright (a ceiling from a wall)",
    )
    train.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    train.add_argument("--workers", type=positive_int, default=1, help="processes rendering frames (same frames)")
    train.add_argument("--agents-in-view", type=_probability, default=AGENTS_IN_VIEW, help=AGENTS_HELP)
    train.add_argument(
        "--share",
        nargs="+",
        metavar="FAMILY=FRACTION",
        help="each family's share of the training frames, e.g. apartments=0.7 rooms=0.3 (default: half each)",
    )
    train.add_argument(
        "--teachers",
        nargs="+",
        metavar="WEIGHTS",
        help="distil: also learn the mean probabilities of these segmenters (their descriptors must match)",
    )
    train.add_argument(
        "--soft-weight",
        type=_probability,
        help=f"with --teachers, the share of the loss against their probabilities (default {SOFT_WEIGHT})",
    )
    train.add_argument(
        "--start",
        metavar="WEIGHTS",
        help="train these weights further instead of a new network (same architecture options)",
    )
    train.add_argument(
        "--average",
        action="store_true",
        help="constant learning rate --lr; write the mean of the weights at the epochs' ends (SWA)",
    )
    train.add_argument("--out", default="segmenter.pt", help="weights file to write")
    ev = sub.add_parser("eval", help="per-class IoU and mIoU on the test scenes of both families")
    ev.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="weights file (default: the shipped one)")
    ev.add_argument("--frames", type=positive_int, default=TEST_FRAMES, help="test frames per family")
    ev.add_argument("--seed", type=_seed, default=1, help="frame seed")
    ev.add_argument(
        "--held-out",
        action="store_true",
        help=f"frames of generated scenes {HELD_OUT_SCENES} and on (no training reaches them), for choosing weights",
    )
    ev.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    ev.add_argument("--agents-in-view", type=_probability, default=AGENTS_IN_VIEW, help=AGENTS_HELP)
    ev.add_argument("--no-baseline", dest="baseline", action="store_false", help="skip the nearest-colour figure")
    ev.add_argument(
        "--region-bound",
        action="store_true",
        help="also score the weights' regions each labelled with its majority true label (the most they allow)",
    )
    cal = sub.add_parser("calibrate", help="fit per-label logit offsets that raise mIoU; write weights with them")
    cal.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="weights file (default: the shipped one)")
    cal.add_argument("--frames", type=positive_int, default=6000, help="new views of generated training scenes")
    cal.add_argument("--seed", type=_seed, default=2, help="frame seed (choose one the weights were not trained on)")
    cal.add_argument("--sweeps", type=positive_int, default=3, help="passes over the labels of the ascent")
    cal.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    cal.add_argument("--workers", type=positive_int, default=1, help="processes rendering frames (same frames)")
    cal.add_argument("--agents-in-view", type=_probability, default=AGENTS_IN_VIEW, help=AGENTS_HELP)
    cal.add_argument("--out", default="segmenter-calibrated.pt", help="weights file to write")
    args = parser.parse_args(argv)
    args.argv = argv
    if args.command == "train":
        if args.rounds < 0:
            raise ValueError(f"rounds is {args.rounds}; expected 0 or more")
        if args.floor and not args.upright:
            raise ValueError("--floor-heights measures heights along the world's vertical; it cannot go with --flat")
        if args.faces and not args.upright:
            raise ValueError(
                "--faces tells level from upright surfaces by the world's vertical; it cannot go with --flat"
            )
        return _train(args)
    return _calibrate(args) if args.command == "calibrate" else _eval(args)


if __name__ == "__main__":
    sys.exit(run_cli(main))
