"""The scripted human partner: a kinematic CMU humanoid driven by the scene's timeline.

Every tick ``HumanPuppet.update`` poses the human (root on the floor, gait, arms by IK to
gesture targets, head), moves the payload grip and switches the payload weld. It reads the
robot's base pose, like a person who walks up to the robot, but never its arms: the timing
of a request is fixed by the scene, so a late robot fails. Human frame: forward, left, up
(metres) from the point on the floor under the pelvis.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from xbg.sim.ik import IkChain, IkConfig, solve_site_positions
from xbg.sim.min_jerk import min_jerk
from xbg.sim.scene import TURN_AWAY_S, Scene, Segment
from xbg.sim.world import HUMAN_PREFIX, PAYLOAD_SIZE_M

ROOT_HEIGHT_M = 0.89  # pelvis above the floor at scale 1
FRAME_DT_S = 1.0 / 30.0
SPINE = ("lowerbackrx", "upperbackrx", "thoraxrx")
SHAKE_POINT_ROBOT_M = (0.29, -0.05, 0.86)
"""Where the human offers its right hand, in the robot frame (x forward, y left, z up)."""
OFFER_POINT_ROBOT_M = (0.25, 0.0, 0.82)
"""Where the human holds the payload centre before releasing it, robot frame."""
RETURN_STAND_M = 0.6  # where the person stops in front of the robot to take the box back


def _arm_joints(side: str) -> list[str]:
    names = [f"{side}clavicle{ax}" for ax in ("rz", "ry")] + [f"{side}humerus{ax}" for ax in ("rz", "ry", "rx")]
    return [HUMAN_PREFIX + n for n in [*names, f"{side}radiusrx"]]


def robot_to_world(pose: np.ndarray, p: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """Points ``p`` (..., 3) in the frame of a robot (or the room) at base pose ``(x, y, yaw)``
    -> world (..., 3)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    q = np.asarray(p, np.float64)
    return np.stack([pose[0] + c * q[..., 0] - s * q[..., 1], pose[1] + s * q[..., 0] + c * q[..., 1], q[..., 2]], axis=-1)


def yaw_quat(yaw_rad: float) -> np.ndarray:
    """The quaternion (4,) [w, x, y, z] of a turn by ``yaw_rad`` about +z."""
    return np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True, kw_only=True)
class HumanState:
    """What the puppet did this tick (for the trial log and the expert)."""

    root_xy_m: np.ndarray  # (2,)
    heading_rad: float
    box_held: bool
    walking: bool


class HumanPuppet:
    def __init__(self, model: mujoco.MjModel, scene: Scene) -> None:
        self.model = model
        self.scene = scene
        self.scale = scene.appearance.human_scale
        root = model.joint(HUMAN_PREFIX + "root")
        self.root_adr = int(root.qposadr[0])
        self.root_dof = int(root.dofadr[0])
        self.human_qpos = np.arange(self.root_adr, self.root_adr + 7 + 56)
        self.human_dof = np.arange(self.root_dof, self.root_dof + 6 + 56)
        self.chain = IkChain.from_joints(
            model, [HUMAN_PREFIX + j for j in SPINE] + _arm_joints("r") + _arm_joints("l"),
            stiffness={"back": 10.0, "thorax": 10.0, "clavicle": 5.0},
        )  # the spine and clavicles bend only when the arms cannot reach
        # The CMU humerus ranges (set for its physics) keep the left hand below the head; the
        # puppet is kinematic and the posture pull keeps the arms natural, so they are opened.
        humerus = np.array(["humerus" in model.joint(int(j)).name for j in self._joint_ids(model)])
        self.chain = dataclasses.replace(self.chain, lo_rad=np.where(humerus, -np.pi, self.chain.lo_rad),
                                         hi_rad=np.where(humerus, np.pi, self.chain.hi_rad))  # fmt: skip
        self.palms = [model.site(HUMAN_PREFIX + "rpalm").id, model.site(HUMAN_PREFIX + "lpalm").id]
        self.q = {name: int(model.joint(HUMAN_PREFIX + name).qposadr[0]) for name in (
            "lfemurrx", "rfemurrx", "ltibiarx", "rtibiarx", "upperneckry", "headry", "lowerbackrx")}  # fmt: skip
        self.grip_mocap = int(model.body("grip").mocapid[0])
        self.weld = model.equality("payload_grip").id
        self.payload_adr = int(model.joint("payload").qposadr[0])
        self.ik_config = IkConfig(iterations=4, posture_weight=0.005)
        self.q_pref = np.zeros(len(self.chain.qpos_adr))

    def _joint_ids(self, model: mujoco.MjModel) -> list[int]:
        """Joint ids of the IK chain, in chain order."""
        by_adr = {int(model.jnt_qposadr[j]): j for j in range(model.njnt)}
        return [by_adr[int(a)] for a in self.chain.qpos_adr]

    # -- setup ---------------------------------------------------------------------------------
    def reset(self, data: mujoco.MjData, robot_pose: np.ndarray) -> None:
        first = self.scene.segments[0]
        assert first.start_xy_m is not None
        self.anchor = np.asarray(robot_pose, np.float64).copy()
        self.xy = robot_to_world(robot_pose, (*first.start_xy_m, 0.0))[:2]
        self.heading = self._face_robot(robot_pose) if first.behaviour != "passerby" else self._travel_heading(first, robot_pose)
        self.gait_phase = 0.0
        self.segment: Segment | None = None
        self.seg_from = self.xy.copy()
        self.walk_heading = self.heading
        self.box_held = False
        self.grip_target = np.zeros(3)
        self.takeback_from: np.ndarray | None = None
        self.return_from: np.ndarray | None = None  # where a walk with payload's return began
        self.return_to = np.zeros(2)
        data.qpos[self.human_qpos] = self.model.qpos0[self.human_qpos]
        self._pose_root(data, walking=False)
        # Rest posture: arms hanging, solved once from the T-pose, then the IK's preferred pose.
        n = len(SPINE)
        c = self.chain
        # Rest posture: arms hanging, solved once from the T-pose; its arm configuration (with
        # an upright spine) is the IK's preferred pose afterwards. Solving from the T-pose with
        # the whole chain lands in an arm configuration from which the reaches converge.
        rest = self._rest_targets(walking=False)
        for _ in range(10):
            solve_site_positions(self.model, data, self.palms, rest, c, q_pref_rad=self.model.qpos0[c.qpos_adr],
                                 config=IkConfig(iterations=5, posture_weight=0.002))  # fmt: skip
        self.q_pref = data.qpos[c.qpos_adr].copy()
        self.q_pref[:n] = 0.0
        data.qpos[c.qpos_adr[:n]] = 0.0
        if first.uses_payload:
            self._grab_box(data, self._carry_point())
        else:
            self._park_box(data)

    def _park_box(self, data: mujoco.MjData) -> None:
        data.qpos[self.payload_adr : self.payload_adr + 7] = [-4.5, -4.5, PAYLOAD_SIZE_M[2], 1, 0, 0, 0]
        data.eq_active[self.weld] = 0
        self.box_held = False

    def _grab_box(self, data: mujoco.MjData, centre: np.ndarray) -> None:
        quat = yaw_quat(self.heading)
        data.qpos[self.payload_adr : self.payload_adr + 7] = [*centre, *quat]
        data.mocap_pos[self.grip_mocap] = centre
        data.mocap_quat[self.grip_mocap] = quat
        self.grip_target = centre.copy()
        data.eq_active[self.weld] = 1
        self.box_held = True

    # -- geometry helpers ------------------------------------------------------------------------
    def _frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = np.array([np.cos(self.heading), np.sin(self.heading), 0.0])
        left = np.array([-f[1], f[0], 0.0])
        return f, left, np.array([0.0, 0.0, 1.0])

    def _human_point(self, fwd: float, left: float, up: float) -> np.ndarray:
        f, l, u = self._frame()
        return np.array([*self.xy, 0.0]) + fwd * f + left * l + up * u

    def _face_robot(self, robot_pose: np.ndarray) -> float:
        return float(np.arctan2(robot_pose[1] - self.xy[1], robot_pose[0] - self.xy[0]))

    def _turn_towards_robot(self, robot_pose: np.ndarray) -> None:
        """Turn a fifth of the way to facing the robot (per frame: settles within ~0.5 s)."""
        self.heading = _wrap(self.heading + 0.2 * _wrap(self._face_robot(robot_pose) - self.heading))

    def _travel_heading(self, seg: Segment, robot_pose: np.ndarray) -> float:
        goal = robot_to_world(self.anchor, (*seg.stand_xy_m, 0.0))[:2]
        start = self.xy
        return float(np.arctan2(goal[1] - start[1], goal[0] - start[0]))

    def _carry_point(self) -> np.ndarray:
        return self._human_point(0.34 * self.scale, 0.0, 0.98 * self.scale)

    def _rest_targets(self, *, walking: bool) -> np.ndarray:
        """(2, 3) world targets of [right, left] palm: hanging by the hips, swinging when walking."""
        s = self.scale
        a = 0.08 * np.sin(self.gait_phase) if walking else 0.0
        # Hands by the hips, elbows slightly bent (a straight arm would reach 0.80 * s).
        return np.stack([self._human_point(0.1 * s - a, -0.2 * s, 0.86 * s), self._human_point(0.1 * s + a, 0.2 * s, 0.86 * s)])

    # -- per tick ------------------------------------------------------------------------------
    def update(self, data: mujoco.MjData, time_s: float, robot_pose: np.ndarray) -> HumanState:
        seg = self.scene.segment_at(time_s)
        if seg is not self.segment:
            self._begin_segment(data, seg, robot_pose)
        walking = self._locomotion(seg, time_s, robot_pose)
        self._pose_root(data, walking=walking)
        self._pose_arms(data, seg, time_s, robot_pose, walking=walking)
        self._pose_head(data, seg, time_s)
        return HumanState(root_xy_m=self.xy.copy(), heading_rad=self.heading, box_held=self.box_held, walking=walking)

    def _begin_segment(self, data: mujoco.MjData, seg: Segment, robot_pose: np.ndarray) -> None:
        self.segment = seg
        self.anchor = np.asarray(robot_pose, np.float64).copy()
        self.seg_from = self.xy.copy()
        self.takeback_from = None
        self.walk_started = False
        self.return_from = None
        if seg.start_s > 0.0:
            if seg.uses_payload and not self.box_held:
                self._grab_box(data, self._carry_point())  # the box appears in the hands (documented)
            elif not seg.uses_payload and self.box_held:
                self._park_box(data)

    def _locomotion(self, seg: Segment, t: float, robot_pose: np.ndarray) -> bool:
        """Update ``xy``/``heading``; returns whether the human is walking."""
        stand = robot_to_world(self.anchor, (*seg.stand_xy_m, 0.0))[:2]
        travel = stand - self.seg_from
        dist = float(np.linalg.norm(travel))
        prev = self.xy.copy()
        walking = False
        if seg.walk_s > 0 and t >= seg.walk_start_s:
            e = t - seg.walk_start_s
            if not self.walk_started:
                self.walk_started = True
                self.walk_turn_from = self.heading
                self.walk_heading = _wrap(self._face_robot(robot_pose) + np.pi + seg.walk_heading_rad)
            turn_s, total = TURN_AWAY_S, TURN_AWAY_S + seg.walk_s
            away = self.walk_heading + seg.walk_turn_rate_rad_s * max(e - turn_s, 0.0)
            if e < turn_s:
                start = self.walk_turn_from
                self.heading = _wrap(start + min_jerk(e / turn_s) * _wrap(away - start))
                walking = True
            elif e < total:
                ramp = min((e - turn_s) / 0.5, 1.0, (total - e) / 0.5)
                self.heading = _wrap(away)
                self.xy = self.xy + ramp * seg.walk_speed_m_s * FRAME_DT_S * np.array([np.cos(away), np.sin(away)])
                walking = True
            elif seg.return_s > 0 and t >= seg.return_s:
                walking = self._return_to_robot(seg, t, robot_pose)
            else:
                face = self._face_robot(robot_pose)
                self.heading = _wrap(away + min_jerk((e - total) / 1.0) * _wrap(face - away))
        elif t >= seg.approach_start_s and dist > 0.05:
            u = (t - seg.approach_start_s) / seg.approach_s
            self.xy = self.seg_from + min_jerk(u) * travel
            walking = 0.0 < u < 1.0
            go = float(np.arctan2(travel[1], travel[0]))
            if seg.behaviour == "passerby":
                self.heading = go
            elif seg.start_xy_m is None:
                # A person already by the robot (a chained interaction) steps to the next place
                # facing it, backwards when stepping back. Turning the back and walking off is the
                # walk's cue: a policy followed such steps in 17 of the 30 interactions it failed
                # in two blending chains (observed).
                self._turn_towards_robot(robot_pose)
            else:
                face = self._face_robot(robot_pose)
                self.heading = _wrap(go + min_jerk((u - 0.75) / 0.25) * _wrap(face - go))
        elif seg.behaviour != "passerby":
            self._turn_towards_robot(robot_pose)
        step_m = float(np.linalg.norm(self.xy - prev))
        self.gait_phase += 2 * np.pi * step_m / (1.1 * self.scale)  # one stride = 1.1 m
        return walking or step_m > 0.004

    def _return_to_robot(self, seg: Segment, t: float, robot_pose: np.ndarray) -> bool:
        """Walk back up to the robot (to where a payload is handed over), facing it; returns
        whether still walking. Paced to arrive within 3 s (0.8 m/s, at least 1 s)."""
        if self.return_from is None:
            self.return_from = self.xy.copy()
            self.return_to = robot_to_world(robot_pose, (RETURN_STAND_M, 0.0, 0.0))[:2]
        travel = self.return_to - self.return_from
        u = (t - seg.return_s) / float(np.clip(np.linalg.norm(travel) / 0.8, 1.0, 3.0))
        self.xy = self.return_from + min_jerk(u) * travel
        self.heading = _wrap(self.heading + 0.2 * _wrap(self._face_robot(robot_pose) - self.heading))
        return u < 1.0

    def _pose_root(self, data: mujoco.MjData, *, walking: bool) -> None:
        s = self.scale
        bob = 0.015 * abs(np.sin(self.gait_phase)) if walking else 0.0
        # CMU root: body y is up and body z forward; its heading 0 faces world -y.
        h = self.heading + np.pi / 2
        qz = yaw_quat(h)
        qx = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qz, qx)
        data.qpos[self.root_adr : self.root_adr + 7] = [*self.xy, ROOT_HEIGHT_M * s - bob, *quat]
        swing = 0.35 * np.sin(self.gait_phase) if walking else 0.0
        data.qpos[self.q["rfemurrx"]] = -swing - (0.05 if walking else 0.0)
        data.qpos[self.q["lfemurrx"]] = swing - (0.05 if walking else 0.0)
        data.qpos[self.q["rtibiarx"]] = 0.05 + (0.5 * max(0.0, np.sin(self.gait_phase + 0.6)) if walking else 0.0)
        data.qpos[self.q["ltibiarx"]] = 0.05 + (0.5 * max(0.0, -np.sin(self.gait_phase + 0.6)) if walking else 0.0)

    def _pose_head(self, data: mujoco.MjData, seg: Segment, t: float) -> None:
        look = seg.look_amp_rad * np.sin(2 * np.pi * 0.2 * (t - seg.start_s)) if seg.behaviour == "idle" else 0.0
        data.qpos[self.q["upperneckry"]] = 0.5 * look
        data.qpos[self.q["headry"]] = 0.5 * look

    def _pose_arms(self, data: mujoco.MjData, seg: Segment, t: float, robot_pose: np.ndarray, *, walking: bool) -> None:
        s = self.scale
        rest = self._rest_targets(walking=walking)
        targets = rest.copy()
        if seg.behaviour == "handwave" and t >= seg.cue_s:
            e = t - seg.cue_s
            up = min_jerk(e / 0.6) * (1.0 - min_jerk((e - seg.gesture_s) / 0.8))
            osc = seg.wave_amp_m * np.sin(2 * np.pi * seg.wave_freq_hz * max(e - 0.6, 0.0))
            for k, side in ((0, "right"), (1, "left")):
                if seg.hand in (side, "both"):
                    sign = -1.0 if k == 0 else 1.0
                    raised = self._human_point(0.12 * s, sign * (0.3 * s) + osc, 1.62 * s)
                    targets[k] = rest[k] + up * (raised - rest[k])
        elif seg.behaviour == "handshake" and t >= seg.cue_s:
            e = t - seg.cue_s
            point = robot_to_world(robot_pose, SHAKE_POINT_ROBOT_M)
            if e > 2.5:
                point[2] += 0.012 * np.sin(2 * np.pi * 2.0 * (e - 2.5))
            w = min_jerk(e / 1.0) * (1.0 - min_jerk((e - 1.0 - seg.gesture_s) / 0.8))
            targets[0] = rest[0] + w * (point - rest[0])
        if seg.beckon_s > 0 and seg.beckon_s <= t < seg.walk_start_s + 2.0:
            e = t - seg.beckon_s
            w = min_jerk(e / 0.5) * (1.0 - min_jerk((t - seg.walk_start_s - 1.5) / 0.5))
            beckon = self._human_point((0.28 + 0.08 * np.sin(2 * np.pi * 1.5 * e)) * s, -0.22 * s, 1.2 * s)
            targets[0] = rest[0] + w * (beckon - rest[0])
        if seg.uses_payload:
            targets = self._payload(data, seg, t, robot_pose, targets)
        # The whole chain, spine included: its preferred pose is upright and stiff (see the
        # chain's stiffness), so it bends only when the arms alone cannot reach.
        solve_site_positions(self.model, data, self.palms, targets, self.chain, q_pref_rad=self.q_pref, config=self.ik_config)

    def _payload(self, data: mujoco.MjData, seg: Segment, t: float, robot_pose: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Carry, offer, release and (payload_reception) take back the box; returns palm targets."""
        _, left, _ = self._frame()
        half = PAYLOAD_SIZE_M[1] + 0.015
        offer = robot_to_world(robot_pose, OFFER_POINT_ROBOT_M)
        if self.box_held and t < seg.release_s:
            centre = self._carry_point()
            if t >= seg.cue_s:
                centre = centre + min_jerk((t - seg.cue_s) / 1.5) * (offer - centre)
            self._move_grip(data, centre)
            return np.stack([centre - half * left, centre + half * left])
        if self.box_held and t >= seg.release_s and (seg.takeback_s == 0.0 or t < seg.takeback_s):
            data.eq_active[self.weld] = 0  # release onto the robot's forearms
            self.box_held = False
        box = data.qpos[self.payload_adr : self.payload_adr + 3].copy()
        if seg.takeback_s > 0 and t >= seg.takeback_s:
            e = t - seg.takeback_s
            if not self.box_held and e < 1.0:
                sides = np.stack([box - half * left, box + half * left])
                w = min_jerk(e / 1.0)
                return targets + w * (sides - targets)
            if not self.box_held:
                self._grab_box_at(data, box)
                self.takeback_from = box
            assert self.takeback_from is not None
            centre = self.takeback_from + min_jerk((e - 1.0) / 1.5) * (self._carry_point() - self.takeback_from)
            self._move_grip(data, centre)
            return np.stack([centre - half * left, centre + half * left])
        if t < seg.release_s + 1.0:
            # Hands let go and drop back to the rest pose.
            sides = np.stack([box - (half + 0.05) * left, box + (half + 0.05) * left])
            w = min_jerk((t - seg.release_s) / 1.0)
            return sides + w * (targets - sides)
        return targets

    def _grab_box_at(self, data: mujoco.MjData, centre: np.ndarray) -> None:
        data.mocap_pos[self.grip_mocap] = centre
        data.mocap_quat[self.grip_mocap] = data.qpos[self.payload_adr + 3 : self.payload_adr + 7]
        data.eq_active[self.weld] = 1
        self.box_held = True

    def _move_grip(self, data: mujoco.MjData, centre: np.ndarray) -> None:
        data.mocap_pos[self.grip_mocap] = centre
        if self.takeback_from is None:
            data.mocap_quat[self.grip_mocap] = yaw_quat(self.heading)
