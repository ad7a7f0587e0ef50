"""Head-camera renders per second with llvmpipe's default thread pool against one thread.

Mesa's software renderer (llvmpipe, what ``MUJOCO_GL=egl`` gives on a machine without a GPU)
rasterises on ``LP_NUM_THREADS`` threads, one per core unless set. Evaluation and generation
run one simulator per worker process, as many processes as cores, each rendering a 96 px image
per frame. Measured in the same run, each setting in fresh processes (Mesa reads the variable
when it creates its screen):

  * ``default`` (baseline): ``LP_NUM_THREADS`` unset;
  * ``one``: ``LP_NUM_THREADS=1``, rendering in the process's own thread;

each with ``--processes`` processes rendering at once (default: one per core) and with one
process alone. A process renders ``--frames`` frames of a hand-wave scene after a warm-up,
stepping the simulator between renders, and hashes every image: the two settings must render
the same bytes. The last line is one JSON object with frames/s per process, total frames/s,
CPU ms per frame and the ratios one / default.

    MUJOCO_GL=egl python benchmarks/render_threads.py [--frames 300] [--size 96] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def _child(size: int, frames: int) -> None:
    """Render ``frames`` frames and print ``{"frames_per_s", "cpu_ms_per_frame", "sha256"}``."""
    import hashlib

    import numpy as np

    from xbg.sim.env import SimEnv
    from xbg.sim.scene import Scene

    scene = Scene.sample("handwave", 0)
    env = SimEnv(scene, image_size=size)
    env.reset(scene)
    zero_walk = np.zeros(3)
    for _ in range(30):
        env.step(env.q_ref, zero_walk)
    camera = next(iter(env._cameras.values()))
    digest = hashlib.sha256()
    render_s = 0.0
    cpu0 = time.process_time()
    for _ in range(frames):
        env.step(env.q_ref, zero_walk)  # the scene moves between renders, as in a trial
        t0 = time.perf_counter()
        rgb, depth_m = camera.render(env.data)
        render_s += time.perf_counter() - t0
        digest.update(rgb.tobytes())
        digest.update(depth_m.tobytes())
    cpu_s = time.process_time() - cpu0
    env.close()
    print(json.dumps({"frames_per_s": frames / render_s, "cpu_ms_per_frame": 1e3 * cpu_s / frames,
                      "sha256": digest.hexdigest()}))  # fmt: skip


def _run(threads: str | None, processes: int, size: int, frames: int) -> list[dict[str, float | str]]:
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if threads is not None:
        env["LP_NUM_THREADS"] = threads
    cmd = [sys.executable, __file__, "--child", "--size", str(size), "--frames", str(frames)]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    results = []
    for proc in procs:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"a rendering process failed (exit {proc.returncode})")
        results.append(json.loads(out.strip().splitlines()[-1]))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--size", type=int, default=96)
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each setting")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.size, args.frames)
        return
    import numpy as np

    figures: dict[str, dict[str, float]] = {}
    hashes: set[str] = set()
    for label, processes in (("alone", 1), ("parallel", args.processes)):
        runs: dict[str, list[list[dict[str, float | str]]]] = {"default": [], "one": []}
        for _ in range(args.repeats):  # alternate, so drifting load falls on both
            runs["default"].append(_run(None, processes, args.size, args.frames))
            runs["one"].append(_run("1", processes, args.size, args.frames))
        for setting, repeats in runs.items():
            per_process = [float(r["frames_per_s"]) for rep in repeats for r in rep]
            hashes.update(str(r["sha256"]) for rep in repeats for r in rep)
            figures[f"{label}_{setting}"] = {
                "frames_per_s_per_process": round(float(np.median(per_process)), 1),
                "frames_per_s_total": round(float(np.median([sum(float(r["frames_per_s"]) for r in rep) for rep in repeats])), 1),
                "cpu_ms_per_frame": round(float(np.median([float(r["cpu_ms_per_frame"]) for rep in repeats for r in rep])), 2),
            }
        print(f"{label} ({processes} process{'es' if processes > 1 else ''}): "
              f"default {figures[f'{label}_default']}, LP_NUM_THREADS=1 {figures[f'{label}_one']}")  # fmt: skip
    result: dict[str, object] = {"benchmark": "render_threads", "image_size": args.size, "frames": args.frames,
                                 "processes": args.processes, "repeats": args.repeats, **figures}  # fmt: skip
    for label in ("alone", "parallel"):
        result[f"{label}_speedup"] = round(figures[f"{label}_one"]["frames_per_s_total"]
                                           / figures[f"{label}_default"]["frames_per_s_total"], 2)  # fmt: skip
    result["same_images"] = len(hashes) == 1
    print(json.dumps(result))


if __name__ == "__main__":
    main()
