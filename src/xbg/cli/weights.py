"""``xbg weights import yolov8n.pt OUT.safetensors``: convert the released YOLOv8n weights once."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("weights", help="backbone weight files")
    actions = p.add_subparsers(dest="weights_command", required=True, metavar="ACTION")
    imp = actions.add_parser("import", help="convert ultralytics yolov8n.pt (pickle) to safetensors")
    imp.add_argument("pt", help="ultralytics checkpoint, e.g. yolov8n.pt (trusted file: it is a pickle)")
    imp.add_argument("out", help="output .safetensors file")
    imp.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.model.weights import import_yolov8_weights
    from xbg.spec.errors import XbgError

    try:
        report = import_yolov8_weights(args.pt, args.out)
    except XbgError as exc:
        print(f"error: {exc}")
        return 2
    print(
        f"wrote {report['out']}: {report['tensors']} tensors, SPPF cv1 SiLU={report['sppf_cv1_act']}, "
        f"max |native - ultralytics| = {report['max_abs_diff']:.2e}"
    )
    print(f"use it with: backbone.weights: {report['out']} (model config) or --backbone-weights {report['out']}")
    return 0
