"""``python -m sb3_mavsn.comm {train,eval}``: pretrain the map autoencoder, or score it.

- ``train [--scenes 20 --steps N --out PATH --seed S ...]`` gathers single-view and tour maps
  in TRAINING scenes (half rooms, half apartments), trains the autoencoder from scratch with a
  progress bar, tunes its decoding thresholds and writes the weights atomically (plain
  tensors and metadata; ``torch.load(weights_only=True)``). ``--card FILE`` also scores the
  result on TEST scenes and writes a model card.
- ``eval [--weights PATH --scenes N --json]`` prints the autoencoder IoU (pooled, per map kind
  and per channel group) and the compression ratios on maps from N TEST scenes.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time

import torch

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.cli import non_negative_int, positive_int, run_cli
from sb3_mavsn.comm.autoencoder import DEFAULT_WEIGHTS, FRAME_SHAPE, PATCH, CodecConfig, MapCodec, save_weights
from sb3_mavsn.comm.dataset import choose_scenes
from sb3_mavsn.comm.training import EVAL_SCENES, TrainConfig, eval_maps, evaluate, train


def _scores_table(scores: dict) -> str:
    lines = ["| measure | value |", "| --- | --- |"]
    lines += [f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in scores.items()]
    return "\n".join(lines)


def model_card(meta: dict, test: dict, weights_bytes: int, test_scenes: int) -> str:
    """The Markdown model card of a trained codec (``meta`` from training, ``test`` from :func:`evaluate`
    on :func:`eval_maps` of ``test_scenes`` scenes)."""
    names = ", ".join(f"{family}/{index}" for family, index in choose_scenes(test_scenes, "test"))
    cfg = meta["config"]
    codec = cfg["codec"]
    return f"""# Map autoencoder (`sb3_mavsn/comm/weights/autoencoder.pt`)

The paper's communication encoder/decoder (2 convolutions + 1 fully connected layer; 1 fully
connected layer + 2 upsampling convolutions; the fully connected layers act per 20 cm block),
pretrained on oracle semantic maps. See `sb3_mavsn/comm/autoencoder.py` for the layout, the
message and the decoding rule.

- **Command**: `{meta["command"]}`
- **Architecture**: 2 x 2 stride-2 convolutions to {codec["hidden"]} and {codec["width"]} channels, {codec["code"]}
  code numbers per {PATCH} x {PATCH}-cell block, sent as int8: {test["message_bytes_full_frame"]} bytes for a full
  {FRAME_SHAPE[0]} x {FRAME_SHAPE[1]}-cell map of 5 cm cells.
- **Weights**: {weights_bytes / 1e6:.2f} MB (float16 tensors).
- **Data**: {cfg["scenes"]} TRAINING scenes ({", ".join(meta["scenes"])}); per scene {cfg["views"]} single-view maps
  drawn from all reachable poses (grid point x 4 yaws x 4 horizons) and the tour maps of {cfg["walks"]}
  random walks of {cfg["walk_steps"]} steps (teams of 1-3 agents) at checkpoints, plus one full tour:
  {meta["maps"]["views"]} views and {meta["maps"]["tours"]} tours in all.
- **Budget**: {cfg["steps"]} steps of {cfg["batch"]} blocks (half from views, half from tours), class-cell weight
  {cfg["class_weight"]}, Adam lr {cfg["lr"]} (cosine decay), seed {cfg["seed"]}, {meta["threads"]} torch thread(s).
- **Wall time**: {meta["wall_s"]} s ({meta["gather_s"]} s gathering maps), on a shared 2-core CPU.
- **Loss** (tenths of the run): {", ".join(f"{v:.2e}" for v in meta["loss_curve"])}.
- **Decoding thresholds** (classes, occupied, explored): {meta["thresholds"]}, tuned on
  {meta["tuning_maps"]} training maps (IoU there {meta["train_iou"]:.3f}).

## Scores on TEST scenes ({test["maps"]} maps)

Maps of {test_scenes} TEST scenes ({names}): per scene 24 single views, the tour maps of 2
random walks of 400 steps at their checkpoints, and a full tour (`eval_maps`).
IoU = |decoded > 0 and original > 0| / |decoded > 0 or original > 0|, pooled over every
channel, every cell of each map's own extent and every map (`iou`), split by map kind and by
channel group; `iou_25cm` compares the two maps after max-pooling them onto the 0.25 m
navigation grid. Compression ratio = bytes of the raw dense uint8 map / bytes of its message
(full frame, and mean / min over the test maps' own shapes).

{_scores_table(test)}
"""


def _train(args: argparse.Namespace) -> int:
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    torch.set_num_threads(args.threads)
    codec_config = CodecConfig(hidden=args.hidden, width=args.width, code=args.code)
    config = TrainConfig(
        scenes=args.scenes, steps=args.steps, views=args.views, walks=args.walks, walk_steps=args.walk_steps,
        batch=args.batch_size, lr=args.lr, seed=args.seed, class_weight=args.class_weight, codec=codec_config,
    )  # fmt: skip
    codec, report = train(config, progress=not args.quiet)
    report["threads"] = args.threads
    report["command"] = "python -m sb3_mavsn.comm " + shlex.join(sys.argv[1:] if args.argv is None else args.argv)
    save_weights(args.out, codec.model, codec.thresholds, report)
    size = os.path.getsize(args.out)
    print(f"wrote {args.out} ({size / 1e6:.2f} MB) after {report['wall_s']} s; training IoU {report['train_iou']:.3f}")
    if args.card:
        start = time.perf_counter()
        test = evaluate(MapCodec.load(args.out), eval_maps(args.eval_scenes))
        card = model_card(report, test, size, args.eval_scenes)
        atomic_write_bytes(args.card, card.encode())
        print(f"wrote {args.card}; test IoU {test['iou']:.3f} ({time.perf_counter() - start:.0f} s)")
    return 0


def _eval(args: argparse.Namespace) -> int:
    codec = MapCodec.load(args.weights)
    torch.set_num_threads(args.threads)
    scores = evaluate(codec, eval_maps(args.scenes))
    if args.json:
        print(json.dumps(scores))
    else:
        for key, value in scores.items():
            print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.comm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    tr = sub.add_parser("train", help="pretrain the map autoencoder from scratch")
    defaults, codec_defaults = TrainConfig(), CodecConfig()
    tr.add_argument("--scenes", type=positive_int, default=defaults.scenes, help="training scenes (half rooms)")
    tr.add_argument("--steps", type=positive_int, default=defaults.steps, help="optimiser steps")
    tr.add_argument("--views", type=positive_int, default=defaults.views, help="single-view maps per scene")
    tr.add_argument("--walks", type=non_negative_int, default=defaults.walks, help="random walks per scene")
    tr.add_argument("--walk-steps", type=positive_int, default=defaults.walk_steps, help="steps per walk")
    tr.add_argument("--batch-size", type=positive_int, default=defaults.batch, help="blocks per step")
    tr.add_argument("--lr", type=float, default=defaults.lr, help="initial learning rate (cosine decay)")
    tr.add_argument("--seed", type=int, default=defaults.seed)
    tr.add_argument("--class-weight", type=float, default=defaults.class_weight, help="loss weight of class cells")
    tr.add_argument("--hidden", type=positive_int, default=codec_defaults.hidden, help="channels of the first conv")
    tr.add_argument("--width", type=positive_int, default=codec_defaults.width, help="channels of the second conv")
    tr.add_argument("--code", type=positive_int, default=codec_defaults.code, help="int8 message numbers per block")
    tr.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    tr.add_argument("--out", default="autoencoder.pt", help="weights file to write")
    tr.add_argument("--card", help="also score on TEST scenes and write this model card (Markdown)")
    tr.add_argument("--eval-scenes", type=positive_int, default=EVAL_SCENES, help="TEST scenes for --card")
    tr.add_argument("--quiet", action="store_true", help="no progress bars")
    ev = sub.add_parser("eval", help="autoencoder IoU and compression ratio on TEST scenes")
    ev.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="weights file (default: the shipped one)")
    ev.add_argument("--scenes", type=positive_int, default=EVAL_SCENES, help="TEST scenes to draw maps from")
    ev.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    args.argv = argv
    return _train(args) if args.command == "train" else _eval(args)


if __name__ == "__main__":
    sys.exit(run_cli(main))
