"""Rendered RGB-D simulator steps per second at the network's image size (224x224) on one core.

Measures, in the same run and on the same scene driven by the expert:
  * ``hidden``: the simulator as shipped (robot meshes other than forearms/hands hidden from
    the head camera, one render pass for colour + depth);
  * ``visible`` (baseline): every robot mesh drawn in the head camera;
  * ``physics``: no rendering at all (what scoring-only runs cost).
The last line is one JSON object: steps/s of each and the ratio hidden / visible.

    MUJOCO_GL=egl python benchmarks/sim_fps.py [--steps 300] [--size 224] [--behaviour handshake]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def _rate(*, behaviour: str, seed: int, size: int, steps: int, render: bool, show_robot: bool) -> float:
    from xbg.sim.env import SimEnv
    from xbg.sim.expert import Expert
    from xbg.sim.scene import Scene

    scene = Scene.sample(behaviour, seed)
    env = SimEnv(image_size=size, render=render, show_robot_in_head_camera=show_robot)
    env.reset(scene)
    expert = Expert(scene)
    # Warm up past the approach, into the interaction (the hands are in view).
    start_frame = max(int(scene.segments[0].cue_s * 30) - steps // 2, 0)
    for _ in range(start_frame):
        env.step(*expert.act(env))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(*expert.act(env))
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    from xbg.spec.timing import TIMING

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--size", type=int, default=TIMING.image_size)
    parser.add_argument("--behaviour", default="handshake")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    common = dict(behaviour=args.behaviour, seed=args.seed, size=args.size, steps=args.steps)
    hidden = _rate(render=True, show_robot=False, **common)  # type: ignore[arg-type]
    visible = _rate(render=True, show_robot=True, **common)  # type: ignore[arg-type]
    physics = _rate(render=False, show_robot=False, **common)  # type: ignore[arg-type]
    print(f"hidden robot meshes: {hidden:.1f} steps/s; all meshes (baseline): {visible:.1f}; physics only: {physics:.1f}")
    print(json.dumps({
        "benchmark": "sim_fps", "image_size": args.size, "behaviour": args.behaviour, "steps": args.steps,
        "steps_per_s_hidden": round(hidden, 1), "steps_per_s_visible_baseline": round(visible, 1),
        "steps_per_s_physics_only": round(physics, 1), "ratio_hidden_vs_visible": round(hidden / visible, 2),
        "cpu_count": os.cpu_count(),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
