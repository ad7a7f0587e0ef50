"""Demonstration generation: the expert drives the simulator, episodes go to a dataset.

Each episode is one scene, seeded from ``(seed, behaviour, index)`` only, so a dataset is
bit-reproducible from its seed whatever the number of workers. Per frame it stores the
standard fields (``behaviour_id`` = the current scene segment's behaviour) plus the
simulator state ``sim_qpos`` / ``sim_qvel``, from which (with the scene in ``meta.json``)
any frame can be re-rendered. Workers are separate processes ("spawn": every process opens
its own EGL context), each writing whole episodes atomically.

Takeover rollouts (``GenerateConfig.takeover_policy``, the simulator's HG-DAgger): a learned
policy drives each scene until the operator takes over at a random time, and the episode
records which frames the operator commanded (``OPERATOR_FIELD``). Training then sees the
states the policy itself drives into, with the operator's way out of them as targets.
"""

from __future__ import annotations

import json
import multiprocessing
import threading
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from xbg.dataset import Episode, EpisodeWriter, FrameField, create_dataset
from xbg.dataset.schema import OPERATOR_FIELD
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.errors import DataError
from xbg.spec.robot import ICUB_SIM
from xbg.spec.timing import TIMING

if TYPE_CHECKING:
    from xbg.sim.expert import ExpertConfig

TAKEOVER_TAIL_S = 2.0
"""The operator takes over at least this long before a takeover scene ends, so the episode
has operator-commanded windows (a window needs its 1 s lookahead)."""


@dataclass(frozen=True, kw_only=True)
class GenerateConfig:
    """``out`` is the dataset directory (created or extended; episodes already there are kept,
    after checking they were generated with the same settings: ``check_kept_episode``);
    ``episodes`` is per behaviour (or the number of sequence scenes when ``scene="sequence"``).

    ``takeover_policy``: a picklable zero-argument factory of a policy (``reset(scene=, env=)``,
    ``act(obs) -> (joint_ref_rad, walk_goal)``, ``name``) that drives each scene until the
    operator takes over, at a time drawn uniformly between the policy's first command and
    ``TAKEOVER_TAIL_S`` before the end. Those episodes are ``sim-takeover-*``, on scene seeds
    of their own. None: the operator drives throughout.

    ``operator``: the scripted operator's settings (None: ``ExpertConfig()``'s defaults),
    recorded in every episode's metadata.
    """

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
    takeover_policy: Callable[[], Any] | None = None
    operator: ExpertConfig | None = None

    def __post_init__(self) -> None:
        unknown = set(self.behaviours) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours {sorted(unknown)}; known: {', '.join(BEHAVIOURS)}")
        if self.scene not in ("single", "sequence") or self.format not in ("zarr", "blf"):
            raise ValueError(f"scene must be single|sequence and format zarr|blf, got {self.scene!r}, {self.format!r}")
        if self.episodes < 1 or self.workers < 1:
            raise ValueError("episodes and workers must be >= 1")
        if self.takeover_policy is not None and self.format != "zarr":
            raise ValueError("takeover rollouts are written as zarr datasets only")


@dataclass(frozen=True, kw_only=True)
class EpisodeJob:
    episode_id: str
    behaviour: str  # a BEHAVIOURS name or "sequence"
    scene_seed: int
    takeover: bool = False
    operator: ExpertConfig | None = None  # None: ExpertConfig()


def episode_seed(seed: int, behaviour: str, index: int, *, takeover: bool = False) -> int:
    """The scene seed of episode ``index`` of ``behaviour`` in a dataset generated with ``seed``
    (takeover scenes draw from a stream of their own)."""
    tag = (BEHAVIOURS + ("sequence",)).index(behaviour)
    key = [int(seed), tag, int(index)] + ([1] if takeover else [])
    return int(np.random.SeedSequence(key).generate_state(1)[0])


def jobs(config: GenerateConfig) -> list[EpisodeJob]:
    names = ("sequence",) if config.scene == "sequence" else config.behaviours
    takeover = config.takeover_policy is not None
    prefix = "sim-takeover" if takeover else "sim"
    return [
        EpisodeJob(episode_id=f"{prefix}-{name}-{i:05d}", behaviour=name, takeover=takeover,
                   scene_seed=episode_seed(config.seed, name, i, takeover=takeover), operator=config.operator)
        for name in names
        for i in range(config.episodes)
    ]  # fmt: skip


def operator_settings(operator: ExpertConfig | None = None) -> dict[str, Any]:
    """The scripted operator's settings (``operator``, or ``ExpertConfig()``) as the episode
    metadata records them."""
    from xbg.sim.expert import ExpertConfig

    return json.loads(json.dumps(asdict(operator or ExpertConfig())))


def check_kept_episode(source: Path, recorded: dict[str, Any], job: EpisodeJob, *, appearance: str) -> None:
    """Refuse to extend a dataset whose episode ``source`` (already there, so kept) records
    another scene seed, appearance pool or operator than ``job`` would be generated with:
    kept, it would mix two datasets without a trace (an older xbg's operator, another
    ``--seed``). ``recorded`` holds ``seed``, ``appearance`` and ``operator`` as written."""
    wanted = {"seed": job.scene_seed, "appearance": appearance, "operator": operator_settings(job.operator)}
    problems = []
    for key, want in wanted.items():
        have = recorded.get(key)
        if have is None:
            problems.append(f"no {key} recorded (an older xbg wrote it)")
        elif key == "operator" and isinstance(have, dict):
            problems += [f"operator {name}={have.get(name)!r}, now {want.get(name)!r}"
                         for name in sorted(set(have) | set(want)) if have.get(name) != want.get(name)]  # fmt: skip
        elif have != want:
            problems.append(f"{key}={have!r}, now {want!r}")
    if problems:
        raise DataError(f"kept episode was generated with other settings: {'; '.join(problems)}. Generate into a new "
                        f"directory, or delete the episodes to regenerate them", source=str(source))  # fmt: skip


def takeover_frame(scene_seed: int, n_frames: int) -> int:
    """The frame from which the operator commands a takeover scene of ``n_frames`` frames."""
    first = int(np.ceil(TIMING.first_command_s * TIMING.camera_hz))
    last = max(first, n_frames - int(TAKEOVER_TAIL_S * TIMING.camera_hz))
    return int(np.random.default_rng([scene_seed, 5]).integers(first, last + 1))


def rollout(job: EpisodeJob, *, image_size: int, appearance: str, render: bool = True,
            policy: Any = None) -> Iterator[tuple[dict[str, np.ndarray], Any]]:
    """Run the expert on the job's scene, or ``policy`` until the operator takes over (a
    takeover job); yields ``(frame_fields, env)`` per 30 Hz frame."""
    from xbg.sim.env import SimEnv
    from xbg.sim.expert import Expert
    from xbg.sim.scene import Scene

    scene = Scene.sample(job.behaviour, job.scene_seed, appearance=appearance)  # type: ignore[arg-type]
    if job.takeover and policy is None:
        raise ValueError(f"{job.episode_id}: a takeover episode needs a policy")
    env = SimEnv(image_size=image_size, render=render)
    obs = env.reset(scene)
    expert = Expert(scene, config=job.operator)
    handover = takeover_frame(job.scene_seed, scene.n_frames) if job.takeover else 0
    try:
        if job.takeover:
            policy.reset(scene=scene, env=env)
        for i in range(scene.n_frames):
            if i > 0:
                if i < handover:
                    q_ref, walk = policy.act(obs)
                else:
                    if i == handover:
                        expert.take_over(obs.joint_pos_rad, obs.walk_goal)
                    q_ref, walk = expert.act(env)
                obs = env.step(np.asarray(q_ref, np.float64), np.asarray(walk, np.float64))
            qpos, qvel = env.sim_state()
            frame = {
                "timestamp_s": np.float64(obs.time_s), "rgb": obs.rgb, "depth_mm": obs.depth_mm,
                "joint_pos_rad": obs.joint_pos_rad.astype(np.float32),
                "motor_current": obs.motor_current.astype(np.float32),
                "walk_goal": obs.walk_goal.astype(np.float32), "behaviour_id": np.int16(obs.behaviour_id),
                "segment": np.int32(0), "sim_qpos": qpos, "sim_qvel": qvel,
            }  # fmt: skip
            if job.takeover:
                # Frame i shows the command applied during it, the policy's before the handover.
                frame[OPERATOR_FIELD.name] = np.bool_(i >= handover)
            yield frame, env
    finally:
        env.close()


def write_episode(root: Path, job: EpisodeJob, *, image_size: int, appearance: str,
                  policy: Any = None) -> dict[str, Any]:
    """Generate and write one episode; returns a summary (frames, expert outcome)."""
    import mujoco

    from xbg.sim.expert import Expert
    from xbg.sim.predicates import score

    writer: EpisodeWriter | None = None
    env = None
    for frame, env in rollout(job, image_size=image_size, appearance=appearance, policy=policy):
        if writer is None:
            extra = {
                "sim_qpos": FrameField(name="sim_qpos", dtype="float64", shape=frame["sim_qpos"].shape, unit="MuJoCo qpos",
                                       doc="simulator generalised positions (re-render with the scene in meta)"),
                "sim_qvel": FrameField(name="sim_qvel", dtype="float64", shape=frame["sim_qvel"].shape, unit="MuJoCo qvel",
                                       doc="simulator generalised velocities"),
            }  # fmt: skip
            if job.takeover:
                extra[OPERATOR_FIELD.name] = OPERATOR_FIELD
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
        "expert": {"reaction_s": Expert(env.scene, config=job.operator).delay_s, "success": outcome.success, "reason": outcome.reason,
                   "response_time_s": outcome.response_time_s, "config": operator_settings(job.operator)},
        "simulator": {"engine": f"mujoco {mujoco.__version__}", "robot_model": "icub-models iCubGazeboV2_7",
                      "human_model": "dm_control suite/humanoid_CMU.xml", "image_size": image_size},
    }  # fmt: skip
    if job.takeover:
        handover = takeover_frame(job.scene_seed, env.scene.n_frames)
        meta["takeover"] = {"frame": handover, "time_s": handover / TIMING.camera_hz, "policy": str(policy.name)}
    writer.close(**meta)
    return {"episode_id": job.episode_id, "frames": writer.n_frames, "success": outcome.success, "reason": outcome.reason}


def _worker(args: tuple[str, EpisodeJob, int, str, Callable[[], Any] | None]) -> dict[str, Any]:
    root, job, image_size, appearance, make_policy = args
    policy = None if make_policy is None else make_policy()
    return write_episode(Path(root), job, image_size=image_size, appearance=appearance, policy=policy)


def generate(config: GenerateConfig) -> list[dict[str, Any]]:
    """Write every episode of ``config`` into ``config.out``; one summary dict per new episode."""
    from tqdm import tqdm

    root = Path(config.out)
    progress = config.progress
    if config.format == "blf":
        from xbg.sim.blf_export import generate_blf

        return generate_blf(root, config)
    create_dataset(Path(root), ICUB_SIM, image_size=config.image_size)
    todo = []
    for job in jobs(config):
        path = root / "episodes" / job.episode_id
        if not path.exists():
            todo.append(job)
            continue
        meta = Episode(path).meta
        recorded = {"seed": meta.get("seed"), "appearance": meta.get("appearance"), "operator": meta.get("expert", {}).get("config")}
        check_kept_episode(path, recorded, job, appearance=config.appearance)
    args = [(str(root), j, config.image_size, config.appearance, config.takeover_policy) for j in todo]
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
            # Let the workers exit on their own: the pool's exit alone terminates them, and a
            # "leaked semaphore" warning was seen at the end of some demos (not reproduced at will).
            pool.close()
            pool.join()
    bar.close()
    return sorted(results, key=lambda r: r["episode_id"])
