"""``SimEnv``: the HRI world stepped at 30 Hz through XBG's interface (21 joints + 3 walk values).

``reset(scene)`` builds (or reuses) the world for the scene's human, applies its appearance
and returns the first ``SimObservation``; ``step(joint_ref_rad, walk_goal)`` holds the joint
references and the walking goal for 1/30 s (10 physics steps of 1/300 s; motor currents are
sampled every 3 physics steps = 100 Hz and low-passed) and returns the next observation.
References are clamped to the joint limits of both ``ICUB_SIM`` and the loaded URDF.
With ``render=False`` the images are a flat grey frame at a constant 2 m (scoring-only runs are
~10x faster); not all-zero, which the runtime's watchdog rightly takes for a dead camera.
``depth=StereoDepth()`` turns the renderer's exact depth into a RealSense's (noise growing with
the square of the distance, holes; ``xbg.sim.depth_model``), from a generator of its own seeded
by the scene, so the rest of the world steps as with exact depth.
At the start of each segment of a chained scene the room is placed around the robot again
(``room_pose``, ``_place_room``), so walks never take the robot out of it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from xbg.dataset.image import depth_m_to_mm
from xbg.sim.appearance import body_part
from xbg.sim.currents import MotorCurrentModel
from xbg.sim.depth_model import StereoDepth
from xbg.sim.human import HumanPuppet, robot_to_world, yaw_quat
from xbg.sim.render import HeadCamera
from xbg.sim.robot_model import BASE_JOINTS, robot_joint_ids, urdf_limits_rad
from xbg.sim.scene import Scene
from xbg.sim.trial_log import TrialLog, TrialRecorder
from xbg.sim.walking import WalkingCoordinator, world_velocity
from xbg.sim.world import HUMAN_PREFIX, N_CLUTTER, PHYSICS_DT_S, WorldConfig, compiled_world
from xbg.spec.behaviours import behaviour_id
from xbg.spec.errors import DataError
from xbg.spec.robot import ICUB_SIM, RobotSpec
from xbg.spec.timing import TIMING

SUBSTEPS = int(round(TIMING.frame_dt_s / PHYSICS_DT_S))  # 10
CURRENT_EVERY = int(round(1.0 / TIMING.state_hz / PHYSICS_DT_S))  # 3

REST_POSE_DEG = {
    "l_shoulder_pitch": -15.0, "l_shoulder_roll": 20.0, "l_elbow": 25.0,
    "r_shoulder_pitch": -15.0, "r_shoulder_roll": 20.0, "r_elbow": 25.0,
}  # fmt: skip
"""The robot's initial posture (degrees; unlisted joints 0): arms relaxed at the sides."""


@dataclass(frozen=True)
class PayloadContacts:
    """The geoms the box can touch (ids in one compiled world), read from a state's contacts."""

    payload: int
    floor: int
    robot_arms: frozenset[int]  # the forearm and hand colliders

    @staticmethod
    def of(model: mujoco.MjModel) -> PayloadContacts:
        return PayloadContacts(payload=model.geom("payload").id, floor=model.geom("floor").id,
                               robot_arms=frozenset(model.geom(f"{s}_{p}_col").id for s in "lr" for p in ("forearm", "hand")))  # fmt: skip

    def touching(self, data: mujoco.MjData) -> tuple[bool, bool]:
        """(the box touches the robot's arms, the box touches the floor) in ``data.contact``."""
        on_robot = on_floor = False
        for c in data.contact[: data.ncon]:
            pair = {int(c.geom1), int(c.geom2)}
            if self.payload in pair:
                other = (pair - {self.payload}) or {self.payload}
                on_robot |= bool(other & self.robot_arms)
                on_floor |= self.floor in other
        return on_robot, on_floor


def rest_pose_rad(spec: RobotSpec = ICUB_SIM) -> np.ndarray:
    """(21,) rest posture in rad, spec joint order."""
    return np.deg2rad([REST_POSE_DEG.get(name, 0.0) for name in spec.joint_names])


@dataclass(frozen=True, kw_only=True)
class SimObservation:
    """One 30 Hz frame. ``rgb`` uint8 (S, S, 3) RGB, ``depth_mm`` uint16 (S, S); ``joint_pos_rad``
    float64 (21,) measured; ``motor_current`` float64 (8,) low-passed, A; ``walk_goal`` float64 (3,)
    as applied (clipped to [-1, 1]); ``behaviour`` is the current scene segment's label."""

    time_s: float
    rgb: np.ndarray
    depth_mm: np.ndarray
    joint_pos_rad: np.ndarray
    motor_current: np.ndarray
    walk_goal: np.ndarray
    behaviour: str
    behaviour_id: int


class SimEnv:
    def __init__(
        self, scene: Scene | None = None, *, image_size: int = TIMING.image_size, render: bool = True,
        spec: RobotSpec = ICUB_SIM, show_robot_in_head_camera: bool = False, depth: StereoDepth | None = None,
    ) -> None:  # fmt: skip
        self.spec = spec
        self.depth = depth
        self.image_size = image_size
        self.render_enabled = render
        self.show_robot = show_robot_in_head_camera
        self._models: dict[float, mujoco.MjModel] = {}
        self._cameras: dict[float, HeadCamera] = {}
        self.scene = scene
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None

    # -- setup ---------------------------------------------------------------------------------
    def _model_for(self, scale: float) -> mujoco.MjModel:
        if scale not in self._models:
            self._models[scale] = copy.copy(compiled_world(WorldConfig(human_scale=scale)))
        return self._models[scale]

    def reset(self, scene: Scene | None = None) -> SimObservation:
        if scene is not None:
            self.scene = scene
        if self.scene is None:
            raise ValueError("SimEnv.reset needs a scene (Scene.sample(behaviour, seed))")
        sc = self.scene
        self.model = m = self._model_for(sc.appearance.human_scale)
        self.data = d = mujoco.MjData(m)
        self.q_adr, self.dof_adr = robot_joint_ids(m, self.spec)
        self._index(m)
        self._apply_appearance(m)
        self.q_ref = rest_pose_rad(self.spec)
        d.qpos[self.q_adr] = self.q_ref
        d.ctrl[self.pos_act] = self.q_ref
        self.rng = np.random.default_rng([sc.seed, 1])
        self.depth_rng = np.random.default_rng([sc.seed, 2])
        self.currents = MotorCurrentModel(self.spec.n_currents, self.rng)
        self.walking = WalkingCoordinator(self.spec)
        self.human = HumanPuppet(m, sc)
        self.human.reset(d, self.robot_pose)
        self.human_qpos = d.qpos[self.human.human_qpos].copy()
        self.time_s = 0.0
        self.frame = 0
        self._substep = 0
        self.recorder = TrialRecorder()
        # 100 Hz robot-logger style samples: (time_s, joint positions (21,), raw currents (8,)).
        self.state_samples: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._room_segment = sc.segments[0]
        self._place_room(np.zeros(3))
        self._update_passerby(0.0)
        mujoco.mj_forward(m, d)
        if self.render_enabled and sc.appearance.human_scale not in self._cameras:
            self._cameras[sc.appearance.human_scale] = HeadCamera(m, self.image_size, show_robot=self.show_robot)
        return self._observe()

    def _index(self, m: mujoco.MjModel) -> None:
        self.pos_act = np.asarray([m.actuator(f"pos_{n}").id for n in self.spec.model_joint_names])
        self.base_act = np.asarray([m.actuator(f"vel_{n}").id for n in BASE_JOINTS])
        self.current_dof = self.dof_adr[[self.spec.joint_names.index(j) for j in self.spec.current_joints]]
        lo_u, hi_u = urdf_limits_rad(m, self.spec)
        lo_s, hi_s = self.spec.limits_rad()
        self.lo_rad, self.hi_rad = np.maximum(lo_u, lo_s), np.minimum(hi_u, hi_s)
        self.palm = [m.site("l_palm").id, m.site("r_palm").id]
        self.shoulder = [m.site("l_shoulder_site").id, m.site("r_shoulder_site").id]
        self.payload_contacts = PayloadContacts.of(m)
        self.payload_adr = int(m.joint("payload").qposadr[0])
        self.passerby_mocap = int(m.body("passerby").mocapid[0])
        self.neck = (self.spec.joint_names.index("neck_roll"), self.spec.joint_names.index("neck_pitch"))
        self.room_mocap = int(m.body("room").mocapid[0])
        self.clutter_mocap = np.array([m.body(f"clutter{i}").mocapid[0] for i in range(N_CLUTTER)])

    def _apply_appearance(self, m: mujoco.MjModel) -> None:
        look = self.scene.appearance  # type: ignore[union-attr]
        colour = {"skin": look.skin_rgb, "shirt": look.shirt_rgb, "trousers": look.trousers_rgb, "shoes": look.shoes_rgb}
        for g in range(m.ngeom):
            body = m.body(m.geom_bodyid[g]).name
            if body.startswith(HUMAN_PREFIX):
                m.geom_rgba[g, :3] = colour[body_part(body)]
        for i in range(4):
            m.geom_rgba[m.geom(f"wall{i}").id, :3] = look.wall_rgb
        m.geom_rgba[m.geom("floor").id, :3] = look.floor_rgb
        key, fill = m.light("key").id, m.light("fill").id
        m.light_diffuse[key] = look.light_intensity
        m.light_pos[key] = [2.0 * np.cos(look.light_azimuth_rad), 2.0 * np.sin(look.light_azimuth_rad), 3.0]
        m.light_diffuse[fill] = 0.5 * (1.2 - look.light_intensity)
        for i in range(N_CLUTTER):
            g = m.geom(f"clutter{i}").id
            m.geom_size[g] = look.clutter_size_m[i]
            m.geom_rgba[g, :3] = look.clutter_rgb[i]
        # (N_CLUTTER, 3) m in the room's frame: along its walls.
        self.clutter_room_m = np.array([(*look.clutter_xy_m[i], look.clutter_size_m[i][2]) for i in range(N_CLUTTER)])

    def _place_room(self, pose: np.ndarray) -> None:
        """Stand the room (floor, walls, lights, side camera: one mocap body; the clutter; the
        passer-by's path) at ``pose`` (x m, y m, yaw rad).

        Every scene starts with the robot at the centre of the 12 m room (``ROOM_HALF_M``),
        facing +x. A chained scene walks the robot on from wherever its last interaction left
        it, and the first blending chain walked it 17 m: out through a wall, into a world
        without floor or walls, where the demo's policy answered none of the interactions from
        the twelfth on and the scripted operator carried a box into a wall (observed). So at
        the start of each segment after the first, ``step`` places the room at the base pose,
        as at a scene's start. The camera sees the background change once, between two
        interactions; a scene of one behaviour never moves its room.
        """
        d = self.data
        assert d is not None
        self.room_pose = np.asarray(pose, np.float64).copy()
        d.mocap_pos[self.room_mocap] = [self.room_pose[0], self.room_pose[1], 0.0]
        d.mocap_quat[self.room_mocap] = yaw_quat(self.room_pose[2])
        self.clutter_m = robot_to_world(self.room_pose, self.clutter_room_m)

    # -- state ---------------------------------------------------------------------------------
    @property
    def robot_pose(self) -> np.ndarray:
        """(x m, y m, yaw rad) of the robot base."""
        assert self.data is not None
        return self.data.qpos[:3].copy()

    def sim_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(qpos (nq,), qvel (nv,)) float64: enough, with the scene and ``room_pose`` (the base
        pose at the current segment's start, ``_place_room``), to re-render the frame."""
        assert self.data is not None
        return self.data.qpos.copy(), self.data.qvel.copy()

    def branch(self) -> SimEnv:
        """A copy of the world as it is now, for a what-if rollout (``xbg.sim.branch``): the
        same compiled model, its own physics state (``mj_copyData``: the solver's warm start
        too, so it steps exactly as this env would), human, walking and current noise; no
        camera (flat frames) and an empty trial log. Stepping it leaves this env untouched."""
        if self.model is None or self.data is None:
            raise RuntimeError("SimEnv.branch before reset")
        other = copy.copy(self)
        other.render_enabled = False
        other._cameras = {}
        other.data = mujoco.MjData(self.model)
        mujoco.mj_copyData(other.data, self.model, self.data)
        memo: dict[int, object] = {id(m): m for m in self._models.values()}  # models are shared, not copied
        other.rng = copy.deepcopy(self.rng, memo)
        other.currents = copy.deepcopy(self.currents, memo)  # draws from ``other.rng`` via the memo
        other.walking = copy.deepcopy(self.walking, memo)
        other.human = copy.deepcopy(self.human, memo)
        other.q_ref, other.human_qpos = self.q_ref.copy(), self.human_qpos.copy()
        other.recorder = TrialRecorder()
        other.state_samples = []
        return other

    # -- stepping ------------------------------------------------------------------------------
    def step(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> SimObservation:
        if self.data is None or self.model is None:
            raise RuntimeError("SimEnv.step before reset")
        ref = np.asarray(joint_ref_rad, np.float64)
        goal = np.asarray(walk_goal, np.float64)
        if ref.shape != (self.spec.n_joints,) or goal.shape != (3,):
            raise DataError(f"expected joint_ref_rad ({self.spec.n_joints},) and walk_goal (3,), got {ref.shape}, {goal.shape}",
                            source="SimEnv.step", frame=self.frame)  # fmt: skip
        if not (np.isfinite(ref).all() and np.isfinite(goal).all()):
            raise DataError("non-finite command", source="SimEnv.step", frame=self.frame)
        m, d = self.model, self.data
        self.q_ref = np.clip(ref, self.lo_rad, self.hi_rad)
        self.walking.set_goal(goal)
        t_next = self.time_s + TIMING.frame_dt_s
        if (seg := self.scene.segment_at(t_next)) is not self._room_segment:  # type: ignore[union-attr]
            self._room_segment = seg
            self._place_room(self.robot_pose)
        self.human.update(d, t_next, self.robot_pose)
        self.human_qpos = d.qpos[self.human.human_qpos].copy()
        self._update_passerby(t_next)
        for k in range(SUBSTEPS):
            vel = self.walking.advance(PHYSICS_DT_S)
            roll, pitch = self.walking.head_sway_rad()
            ctrl = self.q_ref.copy()
            ctrl[self.neck[0]] += roll
            ctrl[self.neck[1]] += pitch
            d.ctrl[self.pos_act] = ctrl
            d.ctrl[self.base_act] = world_velocity(vel, float(d.qpos[2]))
            d.qpos[self.human.human_qpos] = self.human_qpos
            d.qvel[self.human.human_dof] = 0.0
            mujoco.mj_step(m, d)
            self._substep += 1
            if self._substep % CURRENT_EVERY == 0:
                # qfrc_actuator, not actuator_force: it includes the gravity compensation
                # the servos feed forward (ServoConfig.gravity_compensation), which a motor supplies.
                self.currents.sample(d.qfrc_actuator[self.current_dof])
                t_sample = self.time_s + (k + 1) * PHYSICS_DT_S
                self.state_samples.append((t_sample, d.qpos[self.q_adr].copy(), self.currents.latest_raw.copy()))
        d.qpos[self.human.human_qpos] = self.human_qpos
        d.qvel[self.human.human_dof] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        self.time_s = t_next
        self.frame += 1
        return self._observe()

    def _update_passerby(self, t: float) -> None:
        d = self.data
        assert d is not None and self.scene is not None
        d.mocap_pos[self.clutter_mocap] = self.clutter_m
        p = self.scene.passerby
        pos = np.array([0.0, 0.0, -5.0])  # parked under the floor
        if p is not None and t >= p.start_s:
            y = p.y0_m - np.sign(p.y0_m) * p.speed_m_s * (t - p.start_s)
            if abs(y) <= abs(p.y0_m):  # its path is the room's
                pos = robot_to_world(self.room_pose, (p.x_m, y, 0.0))
        d.mocap_pos[self.passerby_mocap] = pos

    def _observe(self) -> SimObservation:
        m, d, sc = self.model, self.data, self.scene
        assert m is not None and d is not None and sc is not None
        seg = sc.segment_at(self.time_s)
        if self.render_enabled:
            camera = self._cameras[sc.appearance.human_scale]
            rgb, depth_m = camera.render(d)
            if self.depth is not None:
                depth_m = self.depth.apply(depth_m, self.depth_rng, fovy_deg=camera.fovy_deg)
            depth = depth_m_to_mm(depth_m)
        else:
            rgb = np.full((self.image_size, self.image_size, 3), 128, np.uint8)
            depth = np.full((self.image_size, self.image_size), 2000, np.uint16)
        on_robot, on_floor = self.payload_contacts.touching(d)
        joint_pos = d.qpos[self.q_adr].copy()
        self.recorder.add(
            time_s=self.time_s, base_pose=self.robot_pose, robot_palm=d.site_xpos[self.palm].copy(),
            robot_shoulder=d.site_xpos[self.shoulder].copy(), human_xy=self.human.xy.copy(),
            human_heading=self.human.heading, human_palm=d.site_xpos[self.human.palms].copy(),
            box_pos=d.qpos[self.payload_adr : self.payload_adr + 3].copy(), box_held=self.human.box_held,
            box_on_robot=on_robot, box_on_floor=on_floor, walk_goal=self.walking.applied_goal.copy(),
            joint_pos_rad=joint_pos,
        )  # fmt: skip
        return SimObservation(
            time_s=self.time_s, rgb=rgb, depth_mm=depth, joint_pos_rad=joint_pos,
            motor_current=self.currents.latest.copy(), walk_goal=self.walking.applied_goal.copy(),
            behaviour=seg.behaviour, behaviour_id=behaviour_id(seg.behaviour),
        )  # fmt: skip

    def trial_log(self) -> TrialLog:
        """Everything recorded since the last reset (the predicates' input)."""
        return self.recorder.log()

    def close(self) -> None:
        for cam in self._cameras.values():
            cam.close()
        self._cameras.clear()
