"""What a branch label costs: one ``operator_label`` (copy the world and the operator, drive the
copy unrendered for 1 s) against its baseline, the same 30 unrendered frames stepped by the
operator in the world itself, measured in the same run on one core.

The ratio is the copy's overhead; labels / s on one core sizes a relabelling round (a label
every third frame: a 14.5 s hand-wave scene holds about 140). The last line is one JSON object.

    MUJOCO_GL=egl python benchmarks/branch_label.py [--labels 40] [--behaviour handshake]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    from xbg.sim.branch import labelling_operator, operator_label
    from xbg.sim.env import SimEnv
    from xbg.sim.expert import Expert
    from xbg.sim.scene import Scene
    from xbg.spec.timing import TIMING

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--labels", type=int, default=40)
    parser.add_argument("--behaviour", default="handshake")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    steps, stride = TIMING.lookahead_steps, TIMING.stride_frames

    scene = Scene.sample(args.behaviour, args.seed)
    env = SimEnv(render=False)
    env.reset(scene)
    operator = Expert(scene, config=labelling_operator())
    while env.time_s < scene.segments[0].cue_s + 0.5:  # into the interaction
        env.step(*operator.act(env))
    t0 = time.perf_counter()
    for _ in range(args.labels):
        operator_label(env, operator, steps=steps, stride=stride)
    label_s = (time.perf_counter() - t0) / args.labels
    t0 = time.perf_counter()
    for _ in range(args.labels):  # the baseline: the same frames, no copy
        for _ in range(steps * stride):
            env.step(*operator.act(env))
    plain_s = (time.perf_counter() - t0) / args.labels
    print(f"a branch label: {1e3 * label_s:.1f} ms; the same {steps * stride} unrendered frames in place (baseline): "
          f"{1e3 * plain_s:.1f} ms")  # fmt: skip
    print(json.dumps({"benchmark": "branch_label", "behaviour": args.behaviour, "labels": args.labels,
                      "label_ms": round(1e3 * label_s, 2), "in_place_ms_baseline": round(1e3 * plain_s, 2),
                      "ratio_label_over_in_place": round(label_s / plain_s, 3),
                      "labels_per_s_one_core": round(1.0 / label_s, 2)}))  # fmt: skip


if __name__ == "__main__":
    main()
