"""Serve a LeRobot policy to ``xbg eval --policy-server HOST:PORT`` for a closed-loop score.

Run it in the environment where the policy was trained (lerobot 0.4 or later, its torch):

    pip install --no-deps xbg          # the protocol and server need only numpy
    python lerobot_policy_server.py --policy outputs/train/act_xbg/checkpoints/last/pretrained_model \
        --port 5555 [--device cuda] [--task handwave]

then, where xbg runs: ``xbg eval --policy-server HOST:5555 --server-timeout-s 0.1``.

The policy is expected to be trained on ``xbg export lerobot`` data: ``observation.state``
(32 values, xbg's state order), ``observation.images.head_rgb`` and, if the policy uses it,
``observation.images.head_depth``, predicting ``action`` (24 values: the next frame's 21 joint
positions and 3 walking values). xbg's test suite exercises the protocol and ``serve`` with a
small policy process; this file's LeRobot part cannot be tested there (lerobot needs Python 3.12
and torch below 2.12), so check it against your lerobot version.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from xbg.remote.server import serve


class LeRobotHandler:
    """One connection's LeRobot policy: its pre- and post-processors around ``select_action``."""

    def __init__(self, path: str, device: str, task: str, image_size: int) -> None:
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        config = PreTrainedConfig.from_pretrained(path)
        config.device = device
        self.policy = get_policy_class(config.type).from_pretrained(path, config=config).eval()
        self.pre, self.post = make_pre_post_processors(config, pretrained_path=path)
        self.device, self.task, self.image_size = device, task, image_size
        self.inputs = set(config.input_features)

    def hello(self, client: dict[str, Any]) -> dict[str, Any]:
        return {"name": f"lerobot {type(self.policy).__name__}", "image_size": self.image_size}

    def reset(self) -> None:
        self.policy.reset()  # ACT, diffusion and the VLAs keep an action queue

    def act(self, observation: dict[str, np.ndarray], time_s: float) -> np.ndarray | None:
        import torch

        state = np.concatenate([observation["motor_current"], observation["joint_pos_rad"], observation["walk_goal"]])
        batch: dict[str, Any] = {"observation.state": torch.from_numpy(state.astype(np.float32)), "task": self.task}
        if "observation.images.head_rgb" in self.inputs:  # (3, H, W) float in [0, 1], as LeRobot decodes video
            batch["observation.images.head_rgb"] = torch.from_numpy(observation["rgb"].copy()).permute(2, 0, 1).float() / 255
        if "observation.images.head_depth" in self.inputs:  # (1, H, W) millimetres, as stored
            batch["observation.images.head_depth"] = torch.from_numpy(observation["depth_mm"].astype(np.float32))[None]
        with torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return action.squeeze(0).float().cpu().numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="a LeRobot pretrained_model directory")
    parser.add_argument("--host", default="0.0.0.0")
    parser.add_argument("--port", type=int, default=5555)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--task", default="", help="language instruction for VLA policies")
    parser.add_argument("--image-size", type=int, default=224, help="square camera size to ask xbg for, px")
    args = parser.parse_args()
    serve(lambda: LeRobotHandler(args.policy, args.device, args.task, args.image_size), args.host, args.port,
          ready=lambda host, port: print(f"serving {args.policy} at {host}:{port}", flush=True))


if __name__ == "__main__":
    main()
