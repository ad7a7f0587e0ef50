"""``xbg serve --policy P.json``: a policy file's network served over ``xbg-policy-1``."""

from __future__ import annotations

import argparse
from pathlib import Path

from xbg.cli.arguments import COUNT, device, whole
from xbg.spec.robot import ROBOTS


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "serve", help="serve a policy file's network over the xbg-policy-1 protocol (for xbg eval --policy-server)",
        description="Each connection gets its own runner of the policy file's checkpoints (and schedule); the "
        "safety gate is the client's. Runs until Ctrl-C.",
    )  # fmt: skip
    p.add_argument("--policy", type=Path, required=True, help="policy file (or a directory holding policy.json)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default %(default)s; 0.0.0.0: every interface)")
    p.add_argument("--port", type=whole(0, 65535), default=5555, help="TCP port (default %(default)s; 0: any free one)")
    p.add_argument("--robot", default="icub_sim", choices=ROBOTS, help="robot spec the clients drive (default %(default)s)")
    p.add_argument("--device", default="cpu", type=device, help="torch device for the network")
    p.add_argument("--threads", type=COUNT, default=None, help="torch CPU threads (default: torch's own); as xbg eval "
                   "--threads, for results equal to an in-process evaluation's")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.evaluate.experiment import check_loadable, image_size_of, network_policy
    from xbg.remote.server import PolicyHandler, serve
    from xbg.runtime.policy_spec import load_policy

    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    loaded = load_policy(args.policy)
    size = image_size_of(loaded.spec.checkpoint)
    check_loadable([loaded.spec], robot=args.robot)  # every checkpoint loads before the first client

    def handler() -> PolicyHandler:
        return PolicyHandler(network_policy(loaded.spec, args.device, args.robot), image_size=size)

    def ready(host: str, port: int) -> None:
        print(f"serving {loaded.spec.label} [policy {loaded.sha256[:12]}] at {host}:{port} "
              f"({size} px frames); Ctrl-C stops", flush=True)  # fmt: skip

    serve(handler, args.host, args.port, ready=ready)
    return 0
