"""Open-loop predictions of a checkpoint on recorded episodes (real robot data, no simulator).

Each episode is streamed frame by frame through the runtime's ``PolicyRunner`` (the robot's
own inference path) with the *recorded* proprioception fed back (teacher forcing), and each
prediction is paired with the recorded target ``lookahead`` frames later, as in training.
``xbg.evaluate.offline`` turns the pairs into metrics.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xbg.evaluate.offline import aggregate, episode_metrics
from xbg.spec.errors import DataError
from xbg.spec.timing import TIMING


def predict_episode(runner: Any, episode: Any, *, lookahead_frames: int = TIMING.lookahead_frames) -> tuple[np.ndarray, np.ndarray]:
    """``(pred (N, 24), target (N, 24))`` over the frames with a full window and a target.

    Physical units (rad, walk values); frames in warm-up or without a recorded target
    ``lookahead_frames`` later (in the same segment) are left out. In a relabelled episode
    the target is the operator's branch label of the frame, and only labelled frames count
    (as in training, ``window_index``).
    """
    from xbg.runtime.runner import RunnerFrame

    fields = ("timestamp_s", "joint_pos_rad", "motor_current", "walk_goal", "segment")
    data = {name: episode.load(name) for name in fields}
    relabels = episode.relabels()
    rgb, depth = episode["rgb"], episode["depth_mm"]
    n = len(data["timestamp_s"])
    target_all = np.concatenate([data["joint_pos_rad"], data["walk_goal"]], axis=1).astype(np.float64)
    preds, targets = [], []
    runner.reset()
    for t in range(n):
        if t > 0 and data["segment"][t] != data["segment"][t - 1]:
            runner.reset()  # windows never cross segments
        runner.push(RunnerFrame(
            time_s=float(data["timestamp_s"][t]), rgb=np.asarray(rgb[t]), depth_mm=np.asarray(depth[t]),
            motor_current=data["motor_current"][t], joint_pos_rad=data["joint_pos_rad"][t], walk_goal=data["walk_goal"][t],
        ))  # fmt: skip
        out = runner.latest_output  # the output for t + lookahead, whatever the runner's schedule
        k = t + lookahead_frames
        if out is None:
            continue
        if relabels is not None:
            at, label = relabels
            if at[t]:
                preds.append(out)
                targets.append(label[t, lookahead_frames // episode.meta["relabel"]["stride"] - 1].astype(np.float64))
        elif k < n and data["segment"][k] == data["segment"][t]:
            preds.append(out)
            targets.append(target_all[k])
    if not preds:
        raise DataError(f"no frame has both a full window and a target {lookahead_frames} frames later", source=str(episode))
    return np.stack(preds), np.stack(targets)


def offline_metrics(checkpoint: Path, dataset: Path, *, episode_ids: Sequence[str] | None = None,
                    device: str = "cpu") -> dict[str, Any]:  # fmt: skip
    """Metrics of ``checkpoint`` on ``episode_ids`` (default: its own validation episodes)."""
    from xbg.dataset.reader import Dataset
    from xbg.runtime.runner import PolicyRunner, RunnerConfig

    runner = PolicyRunner.from_checkpoint(Path(checkpoint), config=RunnerConfig(device=device))
    ds = Dataset(Path(dataset))
    info = json.loads((Path(checkpoint) / "checkpoint.json").read_text())
    if episode_ids is None:
        episode_ids = info.get("val_episodes", [])
    if not episode_ids:
        raise DataError("no held-out episodes: the checkpoint lists no validation episodes and none were given", source=str(checkpoint))
    window = info.get("window")
    lookahead = TIMING.lookahead_frames if window is None else int(window["stride"]) * int(window["lookahead_steps"])
    per_episode = {}
    for eid in episode_ids:
        pred, target = predict_episode(runner, ds.episode(eid), lookahead_frames=lookahead)
        per_episode[eid] = episode_metrics(pred, target, runner.spec, dt_s=TIMING.frame_dt_s)
    return {"checkpoint": str(checkpoint), "dataset": str(dataset), "episodes": per_episode,
            "overall": aggregate(list(per_episode.values()))}  # fmt: skip
