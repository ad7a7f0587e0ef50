"""On-policy relabelling: a trained policy drives, the scripted operator labels what it would do.

DAgger with the simulator's operator as the expert. A policy file drives fresh training-pool
scenes closed loop, exactly as ``xbg eval`` and ``xbg run`` run it (``rollout.drive``: the
runtime's runner, safety gate and loop). Every ``every_frames`` frames the world and the
standing-by operator are copied and the operator takes over the copy, unrendered, for one
lookahead (``xbg.sim.branch.operator_label``); its states 0.1 ... 1.0 s later are that
frame's label, and the policy drives on from the untouched world. The episode stores the
policy's own frames (its images, joints, currents, walking) with a label stream
(``relabel_at``, ``relabel_target``): training windows then have the inputs a policy meets
closed loop and the operator's answer to them as targets (``window_index(labelled=...)``).
Relabelled episodes go into a demonstration dataset beside its episodes; each round draws
its own scenes, so rounds aggregate.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from xbg.dataset import Episode, EpisodeWriter, create_dataset
from xbg.dataset.schema import RELABEL_AT_FIELD, relabel_target_field
from xbg.spec.behaviours import BEHAVIOURS, SCENE_TYPES
from xbg.spec.errors import DataError
from xbg.spec.process import die_with_parent
from xbg.spec.robot import ICUB_SIM
from xbg.spec.timing import TIMING
if TYPE_CHECKING:
    from xbg.sim.generate import EpisodeJob


@dataclass(frozen=True, kw_only=True)
class RelabelConfig:
    """One relabelling round.

    ``policy`` is a policy file (``xbg policy``); ``out`` the dataset it extends (usually the
    demonstrations it was trained on); ``episodes`` per entry of ``scenes`` (a behaviour or
    "sequence"); ``round`` names the episodes and, with ``seed``, draws their scenes, so each
    round meets new scenes. ``every_frames``: a branch label at every this many frames (3 =
    10 Hz; each costs one unrendered lookahead of physics, 30 frames). ``operator``: the
    scripted operator whose labelling variant labels (``xbg.sim.branch.labelling_operator``).
    ``depth_model``: the head camera's depth (``xbg.sim.depth_model``); None: the one the
    policy's demonstrations had (``trained_depth_model``); when its network records none, the
    one of the simulated episodes ``out`` holds, and exact for a dataset without any. Episodes
    of another depth than ``out``'s are refused (``check_depth_model``).
    """

    policy: Path
    out: Path
    scenes: tuple[str, ...] = BEHAVIOURS
    episodes: int = 1
    seed: int = 0
    round: int = 0
    every_frames: int = TIMING.stride_frames
    appearance: str = "train"
    workers: int = 1
    device: str = "cpu"
    progress: bool = True
    operator: Any = None  # ExpertConfig | None
    depth_model: str | None = None

    def __post_init__(self) -> None:
        from xbg.sim.depth_model import depth_sensor

        if self.depth_model is not None:
            depth_sensor(self.depth_model)  # a known name, else ValueError
        unknown = set(self.scenes) - set(SCENE_TYPES)
        if unknown:
            raise ValueError(f"unknown scenes {sorted(unknown)}; known: {', '.join(SCENE_TYPES)}")
        if self.episodes < 1 or self.workers < 1 or self.every_frames < 1 or self.round < 0:
            raise ValueError("episodes, workers and every_frames must be >= 1, round >= 0")


def relabel_jobs(config: RelabelConfig) -> list[EpisodeJob]:
    """The round's episodes, scenes seeded by ``episode_seed(..., relabel_round=config.round)``."""
    from xbg.sim.generate import EpisodeJob, episode_seed

    return [EpisodeJob(episode_id=f"relabel-r{config.round}-{name}-{i:05d}", behaviour=name,
                       scene_seed=episode_seed(config.seed, name, i, relabel_round=config.round))
            for name in config.scenes for i in range(config.episodes)]  # fmt: skip


def label_gap(states: np.ndarray, at: np.ndarray, labels: np.ndarray, *, stride: int) -> dict[str, float | None]:
    """How far the policy went from what the operator would have done, over the labelled
    frames whose 1 s horizon the episode holds: ``arms_rad``, the mean over those frames of the
    RMS over the arm joints of (the policy's state - the label) 1 s later; ``walk_forward``, the
    mean absolute difference of the forward walking value then. None without such a frame.

    Args:
        states: (T, Y) the episode's ``[joint_pos_rad, walk_goal]``; at: (T,) bool labelled
            frames; labels: (T, L, Y) branch labels, row j ``(j + 1) * stride`` frames ahead.
    """
    from xbg.evaluate.offline import target_groups

    ahead = labels.shape[1] * stride
    frames = np.flatnonzero(at)
    frames = frames[frames + ahead < len(states)]
    if not len(frames):
        return {"arms_rad": None, "walk_forward": None}
    gap = states[frames + ahead] - labels[frames, -1]
    arms = target_groups(ICUB_SIM)["arms"]
    return {"arms_rad": round(float(np.sqrt((gap[:, arms] ** 2).mean(axis=1)).mean()), 4),
            "walk_forward": round(float(np.abs(gap[:, ICUB_SIM.n_joints]).mean()), 4)}  # fmt: skip


def relabel_episode(root: Path, job: EpisodeJob, config: RelabelConfig) -> dict[str, Any]:
    """Drive ``job``'s scene with the policy, label it, write the episode; returns a summary
    (frames, labelled frames, the policy's outcome in the scene, its ``label_gap``)."""
    import torch

    from xbg.evaluate.experiment import image_size_of, network_policy
    from xbg.evaluate.rollout import drive, n_steps
    from xbg.evaluate.sim_adapter import SimAdapter
    from xbg.runtime.loop import Tick
    from xbg.runtime.policy_spec import load_policy
    from xbg.sim.branch import labelling_operator, operator_label
    from xbg.sim.expert import Expert
    from xbg.sim.generate import frame_record, operator_settings, sim_fields, simulator_meta
    from xbg.sim.scene import Scene

    loaded = load_policy(config.policy)
    sim = SimAdapter(ICUB_SIM, image_size=image_size_of(loaded.spec.checkpoint), depth_model=config.depth_model)
    policy = network_policy(loaded.spec, config.device, ICUB_SIM.name)
    steps, stride = policy.window.lookahead_steps, policy.window.stride  # type: ignore[attr-defined]
    scene = Scene.sample(job.behaviour, job.scene_seed, config.appearance)  # type: ignore[arg-type]
    operator = Expert(scene, config=labelling_operator(config.operator))
    label_field = relabel_target_field(steps, ICUB_SIM.n_joints + ICUB_SIM.n_walk)
    last_labelled = n_steps(sim, scene) - steps * stride  # the loop reads frames 0 ... n_steps; a label stays inside
    writer: EpisodeWriter | None = None
    labelled = 0
    states, ats, labels = [], [], []

    def record(tick: Tick) -> None:
        nonlocal writer, labelled
        if tick.obs is None:  # a failed read: no frame to record (the simulator's never fail)
            return
        env = sim.env
        operator.observe(env)
        frame = frame_record(env, rgb=tick.obs.rgb, depth_mm=tick.obs.depth_mm)
        at = env.frame % config.every_frames == 0 and env.frame <= last_labelled
        label = operator_label(env, operator, steps=steps, stride=stride) if at else np.zeros(label_field.shape, np.float32)
        labelled += int(at)
        states.append(np.concatenate([frame["joint_pos_rad"], frame["walk_goal"]]))
        ats.append(at)
        labels.append(label)
        if writer is None:
            fields = {**sim_fields(frame), RELABEL_AT_FIELD.name: RELABEL_AT_FIELD, label_field.name: label_field}
            writer = EpisodeWriter(root, job.episode_id, spec=ICUB_SIM, extra_fields=fields)
        writer.append(**frame, **{RELABEL_AT_FIELD.name: np.bool_(at), label_field.name: label})

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # batch-1 ticks of a small network are fastest on one; workers are the parallelism
    try:
        drive(sim, policy, scene, gate=loaded.spec.gate, on_tick=record)
        outcome = sim.score()
        gap = label_gap(np.stack(states), np.array(ats), np.stack(labels), stride=stride)
        assert writer is not None
        writer.close(
            source="sim", behaviour=job.behaviour, seed=job.scene_seed, appearance=config.appearance, scene=scene.to_json(),
            relabel={"policy": str(config.policy), "policy_sha256": loaded.sha256, "round": config.round,
                     "stride": stride, "steps": steps, "every_frames": config.every_frames,
                     "operator": operator_settings(labelling_operator(config.operator)),
                     "policy_success": outcome.success, "policy_reason": outcome.reason, "label_gap": gap},
            simulator=simulator_meta(sim.env.image_size, config.depth_model),
        )  # fmt: skip
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        sim.close()
        torch.set_num_threads(threads)
    return {"episode_id": job.episode_id, "frames": writer.n_frames, "labelled": labelled,
            "policy_success": outcome.success, "policy_reason": outcome.reason, "label_gap": gap}  # fmt: skip


def check_kept(path: Path, job: EpisodeJob, config: RelabelConfig, policy_sha256: str) -> None:
    """Refuse to keep a relabelled episode ``path`` of another scene seed or policy."""
    meta = Episode(path).meta
    recorded = meta.get("relabel") or {}
    if meta.get("seed") != job.scene_seed or recorded.get("policy_sha256") != policy_sha256 \
            or recorded.get("every_frames") != config.every_frames:  # fmt: skip
        raise DataError(f"kept relabelled episode has seed {meta.get('seed')}, policy {str(recorded.get('policy_sha256'))[:12]}, "
                        f"every {recorded.get('every_frames')} frames; this round: seed {job.scene_seed}, policy "
                        f"{policy_sha256[:12]}, every {config.every_frames}. Relabel as another --round, or delete it",
                        source=str(path))  # fmt: skip


def _worker(args: tuple[str, EpisodeJob, RelabelConfig]) -> dict[str, Any]:
    root, job, config = args
    return relabel_episode(Path(root), job, config)


def relabel_depth_model(checkpoint: Path, dataset: Path) -> tuple[str, str]:
    """The depth a round renders unless told, and why: the one the network's demonstrations
    had (``trained_depth_model``); for a network that records none, the one depth of the
    simulated episodes of ``dataset``, which the round joins; else exact."""
    from xbg.runtime.policy_spec import trained_depth_model
    from xbg.sim.generate import dataset_depth_models

    recorded = trained_depth_model(checkpoint)
    if recorded is not None:
        return recorded, "as the network's demonstrations"
    in_dataset = sorted(dataset_depth_models(dataset))
    if len(in_dataset) == 1:
        return in_dataset[0], "the network records none: as the dataset's episodes"
    return "exact", "the network records none"


def relabel(config: RelabelConfig) -> list[dict[str, Any]]:
    """Write every relabelled episode of ``config`` into ``config.out`` (kept ones are checked
    and skipped); one summary per new episode, sorted by id."""
    from tqdm import tqdm

    from xbg.evaluate.experiment import image_size_of
    from xbg.runtime.policy_spec import load_policy
    from xbg.sim.generate import check_depth_model

    root = Path(config.out)
    loaded = load_policy(config.policy)  # refused here, before any scene, if unreadable
    if config.depth_model is None:
        depth_model, why = relabel_depth_model(loaded.spec.checkpoint, root)
        config = replace(config, depth_model=depth_model)
        print(f"[relabel] depth model: {depth_model} ({why})", flush=True)
    create_dataset(root, ICUB_SIM, image_size=image_size_of(loaded.spec.checkpoint))
    check_depth_model(root, config.depth_model)
    todo = []
    for job in relabel_jobs(config):
        path = root / "episodes" / job.episode_id
        if path.exists():
            check_kept(path, job, config, loaded.sha256)
        else:
            todo.append(job)
    args = [(str(root), job, config) for job in todo]
    results: list[dict[str, Any]] = []
    with tqdm(total=len(args), unit="episode", desc="relabel", disable=not config.progress) as bar:
        if config.workers == 1:
            for a in args:
                results.append(_worker(a))
                bar.update(1)
        else:
            with multiprocessing.get_context("spawn").Pool(config.workers, initializer=die_with_parent) as pool:
                for r in pool.imap_unordered(_worker, args):
                    results.append(r)
                    bar.update(1)
                pool.close()
                pool.join()
    return sorted(results, key=lambda r: r["episode_id"])


def relabel_summary(results: Sequence[dict[str, Any]]) -> str:
    """One line: episodes, frames, labels and how often the policy succeeded in them."""
    frames = sum(r["frames"] for r in results)
    labels = sum(r["labelled"] for r in results)
    ok = sum(bool(r["policy_success"]) for r in results)
    arms = [r["label_gap"]["arms_rad"] for r in results if r["label_gap"]["arms_rad"] is not None]
    gap = f"; 1 s after a label the arms were {np.mean(arms):.3f} rad (RMS) from it" if arms else ""
    return f"relabelled {len(results)} episodes: {frames} frames, {labels} branch labels; the policy succeeded in {ok}/{len(results)}{gap}"


__all__ = ["RelabelConfig", "relabel", "relabel_depth_model", "relabel_episode", "relabel_jobs", "relabel_summary"]
