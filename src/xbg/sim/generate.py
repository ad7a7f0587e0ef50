"""Demonstration generation: the expert drives the simulator, episodes go to a dataset.

Each episode is one scene, seeded from ``(seed, behaviour, index)`` only, so a dataset is
bit-reproducible from its seed whatever the number of workers. Per frame it stores the
standard fields (``behaviour_id`` = the current scene segment's behaviour) plus the
simulator state ``sim_qpos`` / ``sim_qvel``, from which (with the scene in ``meta.json``)
any frame can be re-rendered. Workers are separate processes ("spawn": every process opens
its own EGL context), each writing whole episodes atomically.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset import EpisodeWriter, FrameField, create_dataset
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.robot import ICUB_SIM


@dataclass(frozen=True, kw_only=True)
class GenerateConfig:
    """``out`` is the dataset directory (created or extended; episodes already there are kept);
    ``episodes`` is per behaviour (or the number of sequence scenes when ``scene="sequence"``)."""

    out: Path | str
    behaviours: tuple[str, ...] = BEHAVIOURS
    episodes: int = 1
    seed: int = 0
    workers: int = 1
    image_size: int = 224
    appearance: str = "train"
    scene: str = "single"  # "single" or "sequence"
    format: str = "zarr"  # "zarr" or "blf"
    progress: bool = True

    def __post_init__(self) -> None:
        unknown = set(self.behaviours) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours {sorted(unknown)}; known: {', '.join(BEHAVIOURS)}")
        if self.scene not in ("single", "sequence") or self.format not in ("zarr", "blf"):
            raise ValueError(f"scene must be single|sequence and format zarr|blf, got {self.scene!r}, {self.format!r}")
        if self.episodes < 1 or self.workers < 1:
            raise ValueError("episodes and workers must be >= 1")


@dataclass(frozen=True, kw_only=True)
class EpisodeJob:
    episode_id: str
    behaviour: str  # a BEHAVIOURS name or "sequence"
    scene_seed: int


def episode_seed(seed: int, behaviour: str, index: int) -> int:
    """The scene seed of episode ``index`` of ``behaviour`` in a dataset generated with ``seed``."""
    tag = (BEHAVIOURS + ("sequence",)).index(behaviour)
    return int(np.random.SeedSequence([int(seed), tag, int(index)]).generate_state(1)[0])


def jobs(config: GenerateConfig) -> list[EpisodeJob]:
    names = ("sequence",) if config.scene == "sequence" else config.behaviours
    return [
        EpisodeJob(episode_id=f"sim-{name}-{i:05d}", behaviour=name, scene_seed=episode_seed(config.seed, name, i))
        for name in names
        for i in range(config.episodes)
    ]


def rollout(job: EpisodeJob, *, image_size: int, appearance: str, render: bool = True) -> Iterator[tuple[dict[str, np.ndarray], Any]]:
    """Run the expert on the job's scene; yields ``(frame_fields, env)`` per 30 Hz frame."""
    from xbg.sim.env import SimEnv
    from xbg.sim.expert import Expert
    from xbg.sim.scene import Scene

    scene = Scene.sample(job.behaviour, job.scene_seed, appearance=appearance)  # type: ignore[arg-type]
    env = SimEnv(image_size=image_size, render=render)
    obs = env.reset(scene)
    expert = Expert(scene)
    try:
        for i in range(scene.n_frames):
            if i > 0:
                q_ref, walk = expert.act(env)
                obs = env.step(q_ref, walk)
            qpos, qvel = env.sim_state()
            yield {
                "timestamp_s": np.float64(obs.time_s), "rgb": obs.rgb, "depth_mm": obs.depth_mm,
                "joint_pos_rad": obs.joint_pos_rad.astype(np.float32),
                "motor_current": obs.motor_current.astype(np.float32),
                "walk_goal": obs.walk_goal.astype(np.float32), "behaviour_id": np.int16(obs.behaviour_id),
                "segment": np.int32(0), "sim_qpos": qpos, "sim_qvel": qvel,
            }, env  # fmt: skip
    finally:
        env.close()


def write_episode(root: Path, job: EpisodeJob, *, image_size: int, appearance: str) -> dict[str, Any]:
    """Generate and write one episode; returns a summary (frames, expert outcome)."""
    import mujoco

    from xbg.sim.expert import Expert
    from xbg.sim.predicates import score

    writer: EpisodeWriter | None = None
    env = None
    for frame, env in rollout(job, image_size=image_size, appearance=appearance):
        if writer is None:
            extra = {
                "sim_qpos": FrameField(name="sim_qpos", dtype="float64", shape=frame["sim_qpos"].shape, unit="MuJoCo qpos",
                                       doc="simulator generalised positions (re-render with the scene in meta)"),
                "sim_qvel": FrameField(name="sim_qvel", dtype="float64", shape=frame["sim_qvel"].shape, unit="MuJoCo qvel",
                                       doc="simulator generalised velocities"),
            }  # fmt: skip
            writer = EpisodeWriter(root, job.episode_id, spec=ICUB_SIM, extra_fields=extra)
        writer.append(**frame)
    assert writer is not None and env is not None
    outcome = score(env.scene, env.trial_log())
    meta = {
        "source": "sim",
        "behaviour": job.behaviour,
        "seed": job.scene_seed,
        "appearance": appearance,
        "scene": env.scene.to_json(),
        "expert": {"reaction_s": Expert(env.scene).delay_s, "success": outcome.success, "reason": outcome.reason,
                   "response_time_s": outcome.response_time_s},
        "simulator": {"engine": f"mujoco {mujoco.__version__}", "robot_model": "icub-models iCubGazeboV2_7",
                      "human_model": "dm_control suite/humanoid_CMU.xml", "image_size": image_size},
    }  # fmt: skip
    writer.close(**meta)
    return {"episode_id": job.episode_id, "frames": writer.n_frames, "success": outcome.success, "reason": outcome.reason}


def _worker(args: tuple[str, EpisodeJob, int, str]) -> dict[str, Any]:
    root, job, image_size, appearance = args
    return write_episode(Path(root), job, image_size=image_size, appearance=appearance)


def generate(config: GenerateConfig) -> list[dict[str, Any]]:
    """Write every episode of ``config`` into ``config.out``; one summary dict per new episode."""
    from tqdm import tqdm

    root = Path(config.out)
    progress = config.progress
    if config.format == "blf":
        from xbg.sim.blf_export import generate_blf

        return generate_blf(root, config)
    create_dataset(Path(root), ICUB_SIM, image_size=config.image_size)
    todo = [j for j in jobs(config) if not (Path(root) / "episodes" / j.episode_id).exists()]
    args = [(str(root), j, config.image_size, config.appearance) for j in todo]
    results: list[dict[str, Any]] = []
    # A thread lock: tqdm's default multiprocessing lock leaks a semaphore with "spawn" pools.
    tqdm.set_lock(threading.RLock())
    bar = tqdm(total=len(args), unit="episode", disable=not progress)
    if config.workers == 1:
        for a in args:
            results.append(_worker(a))
            bar.update(1)
    else:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(config.workers) as pool:
            for r in pool.imap_unordered(_worker, args):
                results.append(r)
                bar.update(1)
    bar.close()
    return sorted(results, key=lambda r: r["episode_id"])
