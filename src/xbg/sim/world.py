"""Assembly of the HRI world: robot, human partner, payload, passer-by, clutter, room, lights.

One compiled ``MjModel`` per human height (the CMU humanoid is scaled in the spec, so its
limbs keep their proportions); everything else that varies between scenes (colours, light,
clutter placement, poses) is set on the model/data at reset, so models are cached.

Collision filtering (contype/conaffinity bits): floor and walls 1/1, payload 1/3, robot
forearm and hand capsules 2/0, human, passer-by and clutter 0/0. So the payload rests on the
floor or the robot's arms, and nothing else computes contacts. While the human holds the
payload a weld constraint (``payload_grip``) ties it to the mocap body ``grip``, which the
human script moves with the human's hands.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from xbg.sim.assets import humanoid_xml
from xbg.sim.robot_model import build_robot_spec

HUMAN_PREFIX = "human_"
N_CLUTTER = 6
PAYLOAD_SIZE_M = (0.09, 0.16, 0.07)  # half sizes: 18 cm deep, 32 cm wide, 14 cm high
PAYLOAD_MASS_KG = 0.6
ROOM_HALF_M = 6.0
PHYSICS_DT_S = 1.0 / 300.0  # 10 steps per 30 Hz frame, 3 per 100 Hz current sample


@dataclass(frozen=True, kw_only=True)
class WorldConfig:
    """What goes into the compiled model. ``human_scale`` scales the CMU humanoid (1.0 ~ 1.76 m)."""

    human_scale: float = 1.0


def _human_spec(scale: float) -> mujoco.MjSpec:
    human = mujoco.MjSpec.from_file(str(humanoid_xml()))
    for actuator in list(human.actuators):  # the human is animated kinematically
        human.delete(actuator)
    for body in human.bodies:
        body.pos = np.asarray(body.pos) * scale
        for geom in body.geoms:
            geom.pos = np.asarray(geom.pos) * scale
            geom.size = np.asarray(geom.size) * scale
            geom.contype, geom.conaffinity, geom.group = 0, 0, 0
            geom.material = ""
            geom.rgba = [0.7, 0.6, 0.5, 1.0]
    for side in ("l", "r"):
        human.body(f"{side}hand").add_site(name=f"{side}palm", pos=[0, -0.05 * scale, 0], size=[0.01, 0, 0], group=4)
    human.body("head").add_site(name="face", pos=[0, 0.11 * scale, 0.1 * scale], size=[0.01, 0, 0], group=4)
    return human


def _add_room(spec: mujoco.MjSpec) -> None:
    # One mocap body holds the floor, walls, lights and side camera, so that
    # ``SimEnv._place_room`` can stand the whole room around the robot: MuJoCo does not re-read
    # the pose of a geom fixed to the world body once compiled.
    room = spec.worldbody.add_body(name="room", mocap=True)
    room.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[ROOM_HALF_M, ROOM_HALF_M, 0.1],
                  rgba=[0.55, 0.55, 0.5, 1], contype=1, conaffinity=1, friction=[1.0, 0.01, 0.001])  # fmt: skip
    for i, (x, y, sx, sy) in enumerate([(ROOM_HALF_M, 0, 0.05, ROOM_HALF_M), (-ROOM_HALF_M, 0, 0.05, ROOM_HALF_M),
                                        (0, ROOM_HALF_M, ROOM_HALF_M, 0.05), (0, -ROOM_HALF_M, ROOM_HALF_M, 0.05)]):
        room.add_geom(name=f"wall{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[x, y, 2.5], size=[sx, sy, 2.5],
                      rgba=[0.8, 0.8, 0.75, 1], contype=1, conaffinity=1)  # fmt: skip
    room.add_light(name="key", pos=[1.5, 0.5, 3.0], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    room.add_light(name="fill", pos=[-1.0, -2.0, 2.5], dir=[0.3, 0.6, -0.7], diffuse=[0.3, 0.3, 0.3], castshadow=False)
    room.add_camera(name="side_cam", pos=[0.8, -2.4, 1.4], xyaxes=[1, 0, 0, 0, 0.35, 1], fovy=55)
    for i in range(N_CLUTTER):
        body = spec.worldbody.add_body(name=f"clutter{i}", mocap=True, pos=[4.0, 3.0 - i, 0.4])
        body.add_geom(name=f"clutter{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.4],
                      rgba=[0.5, 0.3, 0.2, 1], contype=0, conaffinity=0)  # fmt: skip


def _add_payload(spec: mujoco.MjSpec) -> None:
    box = spec.worldbody.add_body(name="payload", pos=[1.0, 2.0, PAYLOAD_SIZE_M[2]])
    box.add_freejoint(name="payload")
    box.add_geom(name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PAYLOAD_SIZE_M), mass=PAYLOAD_MASS_KG,
                 rgba=[0.8, 0.55, 0.25, 1], contype=1, conaffinity=3, friction=[1.2, 0.02, 0.001],
                 condim=4)  # fmt: skip
    spec.worldbody.add_body(name="grip", mocap=True, pos=[1.0, 2.0, PAYLOAD_SIZE_M[2]])
    weld = spec.add_equality(name="payload_grip", type=mujoco.mjtEq.mjEQ_WELD, name1="payload", name2="grip")
    weld.objtype = mujoco.mjtObj.mjOBJ_BODY
    weld.active = False
    weld.solref = [0.02, 1.0]


def _add_passerby(spec: mujoco.MjSpec) -> None:
    """A cheap second person (capsules), walked across the view by the scene script."""
    body = spec.worldbody.add_body(name="passerby", mocap=True, pos=[5.0, 5.0, 0.0])
    parts = [("legs", [0, 0, 0.05], [0, 0, 0.85], 0.12), ("torso", [0, 0, 0.95], [0, 0, 1.4], 0.17),
             ("head", [0, 0, 1.6], [0, 0, 1.62], 0.11)]  # fmt: skip
    for name, a, b, r in parts:
        body.add_geom(name=f"passerby_{name}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[*a, *b], size=[r, 0, 0],
                      rgba=[0.3, 0.3, 0.6, 1], contype=0, conaffinity=0)  # fmt: skip


def build_world_spec(config: WorldConfig) -> mujoco.MjSpec:
    spec = build_robot_spec()
    spec.option.timestep = PHYSICS_DT_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    _add_room(spec)
    _add_payload(spec)
    _add_passerby(spec)
    human = _human_spec(config.human_scale)
    frame = spec.worldbody.add_frame(pos=[2.0, 0, 0])
    for part in (spec, human):  # the same on both, or attaching warns of a conflict
        part.visual.quality.offsamples = 0
        part.visual.quality.numslices = 14  # coarser capsules: fewer triangles for llvmpipe
        part.visual.quality.numstacks = 8
        part.visual.global_.offwidth = 640
        part.visual.global_.offheight = 480
        part.visual.map.znear = 0.001  # times stat.extent (25 m): 2.5 cm, the box on the forearms is close
        part.visual.map.zfar = 1.0  # 25 m, beyond the room
    frame.attach_body(human.worldbody.first_body(), HUMAN_PREFIX, "")
    return spec


@lru_cache(maxsize=8)
def compiled_world(config: WorldConfig) -> mujoco.MjModel:
    """The compiled model for ``config`` (cached per process; treat as read-only template)."""
    return build_world_spec(config).compile()
