"""The teleoperator expert: a scripted operator with privileged access to the scene.

It reacts like a human operator (a reaction delay of 0.3-0.7 s drawn per scene), moves the
arms along minimum-jerk profiles (joint space for the wave and the reception posture,
damped least-squares IK on MuJoCo Jacobians to reach the human's hand), looks at the person
with the neck (lower while it carries the box, which keeps the box in view) and follows a
walking person at 0.9-1.8 m, on their distance and their pace. It commands the robot only
through the learned policy's interface: ``act(env) -> (joint_ref_rad (21,), walk_goal (3,))``
at 30 Hz, within the limits a policy meets there: still through the runtime's warm-up, no
faster than the safety gate's step cap and walking slew (``xbg.spec.limits``). It glances
away (not while it follows) and lapses now and then, and in half the walks lets the person
get 1.5-1.7 m ahead before it catches up, so the demonstrations also show the recoveries a
policy needs closed loop.
It reads the env's model and data (privileged), never writes them: IK runs on its own MjData.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from xbg.sim.env import SimEnv, rest_pose_rad
from xbg.sim.ik import IkChain, IkConfig, solve_site_positions
from xbg.sim.min_jerk import min_jerk
from xbg.sim.scene import TURN_AWAY_S, Scene, Segment
from xbg.sim.walking import JOYPAD_DEADZONE, joypad_goal
from xbg.spec.behaviours import WAVE
from xbg.spec.limits import WALK_SLEW_PER_CYCLE, step_cap_rad
from xbg.spec.robot import ICUB_SIM, RobotSpec
from xbg.spec.timing import TIMING

SWING_RAMP_FROM_S, SWING_RAMP_S = 0.3, 0.6  # the wave's amplitude ramps in from 0.3 s into its move, over 0.6 s
SWING_FROM_S = 0.6  # and its oscillation's phase counts from here (s)
TAKEOVER_BLEND_S = 0.3
"""After ``Expert.take_over`` the arms blend from the robot's pose into the scene's move this
fast (s), and a wave carries on in the phase of the robot's arm: the operator's answer to the
state a policy left, not a fresh start (``xbg.sim.branch``'s labels)."""
RECEIVE_POSE_DEG = {"shoulder_pitch": -50.0, "shoulder_roll": 12.0, "shoulder_yaw": 0.0, "elbow": 42.0, "wrist_roll": 0.0}
GAZE_HEIGHT = 1.0  # m (x the person's scale): between the chest and the hands of a hand-over


@dataclass(frozen=True, kw_only=True)
class ExpertConfig:
    reaction_s: tuple[float, float] = (0.3, 0.7)
    move_s: float = 0.9  # minimum-jerk duration of an arm move
    follow_m: float = 1.1  # distance the operator keeps to a walking person
    follow_gain_per_s: float = 0.5  # following speed (m/s) per metre beyond follow_m
    # Fraction of the person's speed away from the robot added to the following speed. On
    # distance alone (gain 0.9, 0.9 m), an operator who handed over a box at 0.6 m set off
    # 2.1-2.5 s after the person turned away (of the predicate's 3 s), and a policy behind the
    # gate's walk-start rule answered late. With the full pace it sets off 1.4-1.8 s after;
    # the lower gain keeps it from then following nearer (docs/journal.md, 2026-12-17/18).
    follow_feedforward: float = 1.0
    person_speed_tau_s: float = 0.2  # low-pass of the person's speed as the operator perceives it
    gaze_gain: float = 0.85  # fraction of the bearing the neck turns
    # Where the operator looks from the release until the arms lower again (m x the person's
    # scale; GAZE_HEIGHT otherwise). At GAZE_HEIGHT the box shows only as a thin band at the
    # bottom of the head camera; a policy whose neck pitch sat 0.05-0.09 rad above the
    # operator's lost it from view and lowered its arms once walking (9 of 10 walks with
    # payload dropped the box; with the operator's gaze swapped in, 2 of 6). At 0.7 the box
    # fills the bottom third of the image while carried: 0 such drops on the same data seed
    # (docs/journal.md). The gaze rises again only as the arms lower after a take-back, not
    # when the person grasps the box: a policy that missed that earlier rise kept looking low
    # with its arms up, as when carrying, and walked (7 of 10 payload receptions on one seed).
    carry_gaze_height: float = 0.7
    gaze_tau_s: float = 0.3
    # The learned policy holds still until its first output is due (warm-up, then the 1 s
    # lookahead); an operator who moved then would record openings the policy is never in.
    warmup_hold_s: float = TIMING.first_command_s
    # Glances away from the person, which the operator then corrects: without them the data
    # never shows an off-centre person followed by a re-centring gaze, and a policy whose gaze
    # drifted a few degrees in closed loop (observed: 7 deg) stayed there and missed the cue.
    # None while it walks after the person (from the walk's start to its end): there a glance
    # (0.1-0.3 rad) outweighs the bearing the neck follows (std 0.07 rad), and networks
    # predicted 5 % of the neck's variation in walks and under-turned: walks that under-turned
    # 9 of 60 with glances, 1 without (three data seeds; docs/journal.md, 2026-12-18).
    glance_rate_hz: float = 0.3
    glance_rad: tuple[float, float] = (0.1, 0.3)  # yaw offset; pitch gets half, either sign
    glance_s: tuple[float, float] = (0.4, 0.9)
    # Pauses: the arms freeze and walking stops, then the move resumes from where it stopped.
    # The data then shows a half-done or not-yet-begun move being carried on, the state a
    # policy that reads its own motion gets stuck in (observed: a wave stalled half-raised,
    # walking never started).
    lapse_rate_hz: float = 0.25
    lapse_s: tuple[float, float] = (0.3, 0.7)
    lapse_gap_s: float = 2.0  # between lapses: three in a row once made a handshake 3.8 s late
    # After a lapse the arms restart their move from the frozen pose, the wave's oscillation
    # from phase 0 (True), or carry on from where they stopped (False, the default): a restart
    # puts a phase reset inside the 1 s horizon of hand-wave windows, which a predictor cannot
    # foresee and may average into a smaller swing.
    lapse_restarts_move: bool = False
    # The wave's swing of the right shoulder yaw (a sine around WAVE.pose_deg), by default
    # WAVE's 17 deg at 0.45 Hz, under the step cap. Networks trained on demonstrations
    # regenerated at data seed 0, without lapse restarts unless said (docs/journal.md,
    # 2026-12-24 and 2026-12-25): 25 deg at 0.6 Hz with restarts, at the cap, swung the palm
    # 0.040-0.052 m; 20.5 deg at 0.37 Hz (the operator's palm 0.101 m) 0.080 m, failing the
    # predicate's 2 reversals within 3 s, which its 2.7 s period leaves little room for; 15
    # deg at 0.5 Hz 0.052 m: networks reproduce less of a faster swing. The default against
    # the earlier wave, eight RealSense networks each: 75.2 against 65.0 % (+10.3 points,
    # resolved), palm swing 0.054 against 0.040 m, hand waves 53 against 27 of 80.
    wave_yaw_amplitude_deg: float = WAVE.yaw_amplitude_deg
    wave_frequency_hz: float = WAVE.frequency_hz
    # A pause in following: in this fraction of walks the operator lets go of the stick once,
    # from 1 s into the person's walk to 3 s before they stop, while the person walks on (arms
    # and gaze carry on), and catches up once they are ``catch_up_from_m`` away (or stop).
    # Without it no demonstration showed a walking person past 1.6 m, and networks that set
    # off late met that state and stopped (without glances while following, walks that fell
    # behind past 2.5 m: 14 of 60 without pauses, 4 with). Resuming at 1.7-2.0 m left the
    # operator still catching up as the next interaction of a chained scene began (sequence
    # seed 9); at 1.5-1.7 m it passes every chained scene checked (docs/journal.md, 2026-12-18).
    catch_up_fraction: float = 0.5
    catch_up_from_m: tuple[float, float] = (1.5, 1.7)
    # The operator walks the robot with a joypad (dead-zone, then rescaled; walking.joypad_goal),
    # as on ergoCub. Until it had one, the simulator applied the runtime's 0.2 dead-band to the
    # operator too: it turned in pulses whenever the bearing passed 7.6 deg, 83 % of its
    # walking frames recorded no turn at all, and policies learned a turn rate of 0.01-0.06
    # for bearings of 10-40 deg, under the dead-band (docs/journal.md, 2026-12-18).
    joypad_deadzone: float = JOYPAD_DEADZONE

    def __post_init__(self) -> None:
        if not 0 <= self.catch_up_fraction <= 1:
            raise ValueError(f"catch_up_fraction must be in [0, 1], got {self.catch_up_fraction}")
        if self.wave_yaw_amplitude_deg <= 0 or self.wave_frequency_hz <= 0:
            raise ValueError(f"the wave's amplitude and frequency must be positive, got "
                             f"{self.wave_yaw_amplitude_deg} deg at {self.wave_frequency_hz} Hz")
        if not 0 <= self.joypad_deadzone < 1:
            raise ValueError(f"joypad_deadzone must be in [0, 1), got {self.joypad_deadzone}")


class Expert:
    def __init__(self, scene: Scene, *, spec: RobotSpec = ICUB_SIM, config: ExpertConfig | None = None) -> None:
        self.scene = scene
        self.spec = spec
        self.config = cfg = config or ExpertConfig()
        rng = np.random.default_rng([scene.seed, 2])
        self.delay_s = float(rng.uniform(*cfg.reaction_s))
        self.rest = rest_pose_rad(spec)
        self.j = {name: i for i, name in enumerate(spec.joint_names)}
        self._ik_data: mujoco.MjData | None = None
        self._last_ref = self.rest.copy()
        self._last_walk = np.zeros(3)
        self._arm_from = self.rest.copy()  # pose at the start of the current arm move
        self._arm_mode = "rest"
        # The current move's timeline: begun at ``_move_since_s`` (s), less the lapses it carried
        # on over (``_paused_s``); its blend from ``_arm_from`` takes ``_blend_s``. The wave's
        # oscillation runs ``_swing_lead_s`` ahead of it, from ``_swing_phase_rad``. Kept as
        # times, not sums of frames: the demonstrations stay bit for bit what they were.
        self._move_since_s = -1.0
        self._paused_s = 0.0
        self._blend_s = cfg.move_s
        self._swing_lead_s = 0.0
        self._swing_phase_rad = 0.0
        self._taken_over: tuple[np.ndarray, np.ndarray] | None = None  # (q rad, qdot rad/s) at ``take_over``
        self._in_lapse = False
        self._gaze = np.zeros(3)
        self._person_seen: tuple[float, np.ndarray] | None = None  # (time_s, world xy m)
        self._person_away_m_s = 0.0
        rng = np.random.default_rng([scene.seed, 3])
        span = dict(start_s=cfg.warmup_hold_s, end_s=scene.duration_s)
        self.glances = [(a, b, float(rng.choice([-0.5, 0.5]) * rng.uniform(*cfg.glance_rad)),
                         float(rng.choice([-1.0, 1.0]) * rng.uniform(*cfg.glance_rad)))
                        for a, b in _poisson_intervals(rng, rate_hz=cfg.glance_rate_hz, length_s=cfg.glance_s, **span)]  # fmt: skip
        # Drawn first and then dropped where they overlap a walk, so scenes without one keep all theirs.
        follows = [(g.walk_start_s, g.walk_end_s) for g in scene.segments if g.walk_s > 0]
        self.glances = [gl for gl in self.glances if not any(gl[0] < end and gl[1] > start for start, end in follows)]
        self.lapses = _poisson_intervals(rng, rate_hz=cfg.lapse_rate_hz, length_s=cfg.lapse_s, min_gap_s=cfg.lapse_gap_s, **span)
        rng = np.random.default_rng([scene.seed, 4])  # its own stream: glances and lapses stay as they were
        # {segment index: (pause start s, resume distance m)} for the walks that pause.
        self.pauses = {i: (seg.walk_start_s + TURN_AWAY_S + float(rng.uniform(1.0, seg.walk_s - 3.0)), float(rng.uniform(*cfg.catch_up_from_m)))
                       for i, seg in enumerate(scene.segments) if seg.walk_s > 0 and rng.random() < cfg.catch_up_fraction}  # fmt: skip
        self._resumed: set[int] = set()

    # -- joint-space helpers --------------------------------------------------------------------
    def _arm_pose(self, base: np.ndarray, sides: tuple[str, ...], table: dict[str, float]) -> np.ndarray:
        q = base.copy()
        for side in sides:
            for joint, deg in table.items():
                q[self.j[f"{side}_{joint}"]] = np.deg2rad(deg)
        return q

    def _mode(self, seg: Segment, t: float) -> str:
        """What the arms should be doing at time ``t`` (the operator's intent, delayed)."""
        d = self.delay_s
        if seg.behaviour == "handwave" and seg.cue_s + d <= t < seg.cue_s + seg.gesture_s + d:
            return "wave"
        if seg.behaviour == "handshake" and seg.cue_s + d <= t < seg.cue_s + 1.0 + seg.gesture_s + d:
            return "shake"
        if seg.uses_payload and t >= seg.cue_s + d:
            if seg.takeback_s > 0 and t >= seg.takeback_s + 2.6 + d:
                return "rest"
            return "receive"
        return "rest"

    def _wave_pose(self) -> np.ndarray:
        """(21,) rad: the raised right arm the wave swings around. One answer whatever hand the
        person waves with: with left / right / both alternatives a regressing policy learned
        their mean, a half-raised pose on both sides that is no wave (observed in closed loop)."""
        return self._arm_pose(self.rest, ("r",), dict(WAVE.pose_deg))

    def _target(self, env: SimEnv, seg: Segment, mode: str, elapsed_s: float) -> np.ndarray:
        """The arms' goal ``elapsed_s`` into the move into ``mode``."""
        if mode == "wave":
            q = self._wave_pose()
            swing_s = elapsed_s + self._swing_lead_s
            phase = 2 * np.pi * self.config.wave_frequency_hz * max(swing_s - SWING_FROM_S, 0.0) + self._swing_phase_rad
            ramp = min_jerk((swing_s - SWING_RAMP_FROM_S) / SWING_RAMP_S)
            q[self.j["r_shoulder_yaw"]] += np.deg2rad(self.config.wave_yaw_amplitude_deg) * np.sin(phase) * ramp
            return q
        if mode == "receive":
            return self._arm_pose(self.rest, ("l", "r"), RECEIVE_POSE_DEG)
        if mode == "shake":
            return self._reach_human_hand(env)
        return self.rest.copy()

    def _reach_human_hand(self, env: SimEnv) -> np.ndarray:
        """IK of the right arm so the robot's right palm meets the human's right palm."""
        m, d = env.model, env.data
        assert m is not None and d is not None
        if self._ik_data is None or self._ik_data.qpos.shape != d.qpos.shape:
            self._ik_data = mujoco.MjData(m)
            names = [self.spec.to_model_name(f"r_{j}") for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")]
            self._chain = IkChain.from_joints(m, names)
            self._chain_idx = [self.j[f"r_{j}"] for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")]
            self._ik_q = np.deg2rad([-45.0, 20.0, 0.0, 50.0])
        ik = self._ik_data
        ik.qpos[:] = d.qpos
        ik.qpos[self._chain.qpos_adr] = self._ik_q
        target = d.site_xpos[env.human.palms[0]].copy()
        solve_site_positions(m, ik, [m.site("r_palm").id], target[None], self._chain, q_pref_rad=np.deg2rad([-45.0, 20.0, 0.0, 50.0]),
                             config=IkConfig(iterations=8, posture_weight=0.002))  # fmt: skip
        self._ik_q = ik.qpos[self._chain.qpos_adr].copy()
        q = self.rest.copy()
        q[self._chain_idx] = self._ik_q
        return q

    # -- the operator -----------------------------------------------------------------------
    def take_over(self, joint_pos_rad: np.ndarray, walk_goal: np.ndarray, joint_vel_rad_s: np.ndarray | None = None) -> None:
        """Carry on from where another driver (a policy) left the robot: the next command
        steps from ``joint_pos_rad`` (21,) rad, the gaze and walking goal (3,) from theirs,
        and the arms blend within ``TAKEOVER_BLEND_S`` into whatever the scene asks for now; a
        wave continues from the phase of the arm's swing, read from its shoulder yaw and
        ``joint_vel_rad_s`` (21,) rad/s (None: at rest)."""
        q = np.asarray(joint_pos_rad, np.float64)
        qd = np.zeros_like(q) if joint_vel_rad_s is None else np.asarray(joint_vel_rad_s, np.float64)
        self._last_ref = q.copy()
        self._last_walk = np.asarray(walk_goal, np.float64).copy()
        self._gaze = q[[self.j["neck_pitch"], self.j["neck_yaw"], self.j["camera_tilt"]]].copy()
        self._arm_mode = "taken over"  # not a mode: the next ``act`` begins a move from q
        self._taken_over = (q.copy(), qd.copy())

    def branch(self) -> Expert:
        """A copy that carries on on its own (``xbg.sim.branch``). The IK scratch data is
        shared, not copied: every solve overwrites it first, and copying it copied the whole
        model (0.11 s, against 0.8 ms for the rest)."""
        shared = {} if self._ik_data is None else {id(self._ik_data): self._ik_data}
        return copy.deepcopy(self, shared)

    def observe(self, env: SimEnv) -> None:
        """Watch the scene without acting, as an operator standing by while a policy drives:
        what ``act`` reads of the past (the person's speed) stays current for a ``take_over``."""
        self._watch_person(env)

    def _begin_move(self, mode: str, t: float) -> None:
        """Start the arms' move into ``mode`` from the last command, at time ``t`` (s)."""
        self._arm_from = self._last_ref.copy()
        self._arm_mode = mode
        self._move_since_s, self._paused_s, self._blend_s = t, 0.0, self.config.move_s
        self._swing_lead_s, self._swing_phase_rad = 0.0, 0.0
        if self._taken_over is None:
            return
        q, qd = self._taken_over
        self._taken_over = None
        self._blend_s = TAKEOVER_BLEND_S
        if mode == "wave":  # the swing at full amplitude, in the phase of the robot's own
            yaw = self.j["r_shoulder_yaw"]
            omega = 2 * np.pi * self.config.wave_frequency_hz
            offset = q[yaw] - self._wave_pose()[yaw]
            self._swing_lead_s = SWING_RAMP_FROM_S + SWING_RAMP_S
            # offset = A sin(phase), on the rising or falling side as the arm moves: the
            # velocity's size says little, the step cap clips the swing's middle.
            rising = np.arcsin(np.clip(offset / np.deg2rad(self.config.wave_yaw_amplitude_deg), -1.0, 1.0))
            now = float(rising if qd[yaw] >= 0 else np.pi - rising)
            self._swing_phase_rad = now - omega * (self._swing_lead_s - SWING_FROM_S)

    def act(self, env: SimEnv) -> tuple[np.ndarray, np.ndarray]:
        """The next command: joint references (21,) rad and walking goal (3,) in [-1, 1]."""
        dt_s = TIMING.frame_dt_s
        self._watch_person(env)
        if env.time_s < self.config.warmup_hold_s - 0.5 * dt_s:
            return self.rest.copy(), np.zeros(3)
        t = env.time_s + dt_s  # the command is applied during the coming frame
        seg = self.scene.segment_at(t)
        mode = self._mode(seg, t)
        if mode != self._arm_mode:
            self._begin_move(mode, t)
        lapse = any(a <= t < b for a, b in self.lapses)
        if self._in_lapse and not lapse and self.config.lapse_restarts_move:  # a fresh move from the frozen pose
            self._arm_from = self._last_ref.copy()
            self._move_since_s = t
        self._in_lapse = lapse
        if lapse:  # frozen; without a restart the move's timeline pauses with it
            ref = self._last_ref.copy()
            if not self.config.lapse_restarts_move:
                self._paused_s += dt_s
        else:
            elapsed_s = t - self._move_since_s - self._paused_s
            goal_q = self._target(env, seg, mode, elapsed_s)
            w = min_jerk(elapsed_s / self._blend_s)
            ref = self._arm_from + w * (goal_q - self._arm_from)
        ref[:4] = self._gaze_ref(env, carrying=self._carrying(seg, t, mode))  # neck_pitch, neck_roll, neck_yaw, camera_tilt
        # No faster than the safety gate lets a policy move: a demonstration the gated policy
        # cannot reproduce sends it off the data (observed: the neck lagged the operator's
        # gaze, then settled off the person). Slower did not help either: at 0.4 of the top
        # speed against the gate's 0.5, 44 against 76 and 44 against 60 % on two data seeds.
        cap = step_cap_rad(self.spec.vel_max_rad_s, dt_s=dt_s)
        ref = self._last_ref + np.clip(ref - self._last_ref, -cap, cap)
        self._last_ref = ref.copy()
        paused = lapse or self._paused(env, seg, t)
        walk = np.zeros(3) if paused else joypad_goal(self._walk_goal(env, seg, t), self.config.joypad_deadzone)
        slew = WALK_SLEW_PER_CYCLE
        self._last_walk = self._last_walk + np.clip(walk - self._last_walk, -slew, slew)
        return ref, self._last_walk.copy()

    def _human_in_robot_frame(self, env: SimEnv) -> np.ndarray:
        pose = env.robot_pose
        rel = env.human.xy - pose[:2]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        return np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])

    def _watch_person(self, env: SimEnv) -> None:
        """Update the person's low-passed speed (m/s) along the line from the robot to them:
        positive when they walk away, whatever the robot itself does."""
        xy, now = env.human.xy.copy(), env.time_s
        if self._person_seen is not None and now > self._person_seen[0]:
            seen_s, seen_xy = self._person_seen
            line = xy - env.robot_pose[:2]
            away = float((xy - seen_xy) @ line) / max(float(np.linalg.norm(line)), 1e-6) / (now - seen_s)
            k = 1.0 - np.exp(-(now - seen_s) / self.config.person_speed_tau_s)
            self._person_away_m_s += k * (away - self._person_away_m_s)
        self._person_seen = (now, xy)

    def _carrying(self, seg: Segment, t: float, mode: str) -> bool:
        """The box has been released onto the arms (seen ``delay_s`` late) and the arms (in
        ``mode``, ``_mode(seg, t)``) have not yet left the reception pose after a take-back."""
        return seg.uses_payload and 0 < seg.release_s <= t - self.delay_s and mode == "receive"

    def _gaze_ref(self, env: SimEnv, *, carrying: bool) -> np.ndarray:
        """[neck_pitch, neck_roll, neck_yaw, camera_tilt]: look at the person, smoothed.

        The same point of the person whatever the interaction, while the arms hold the
        released box (``carrying``: then ``carry_gaze_height``). A gaze that dropped to the box or the
        hand at the *request* made the request visible to a learned policy only through the
        operator's own head motion (a causal shortcut it cannot take in closed loop: observed,
        the policy then never looked down and never received the box); after the release the
        box is already on the arms, in the policy's own state.
        """
        d = env.data
        assert d is not None
        pose = env.robot_pose
        height = self.config.carry_gaze_height if carrying else GAZE_HEIGHT
        point = np.array([*env.human.xy, height * self.scene.appearance.human_scale])
        eye = d.cam_xpos[env.model.camera("head_cam").id]  # type: ignore[union-attr]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rel = point - eye
        fwd, left = c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]
        yaw = self.config.gaze_gain * float(np.arctan2(left, max(fwd, 0.05)))
        elevation = self.config.gaze_gain * float(np.arctan2(rel[2], max(np.hypot(fwd, left), 0.05)))
        pitch = float(np.clip(elevation, np.deg2rad(-30), np.deg2rad(20)))
        tilt = float(np.clip(elevation - pitch, np.deg2rad(-25), np.deg2rad(25)))  # the eyes do the rest
        target = np.array([pitch, np.clip(yaw, np.deg2rad(-40), np.deg2rad(40)), tilt])
        target[:2] += self._glance_offset(env.time_s)
        self._gaze += (1.0 - np.exp(-TIMING.frame_dt_s / self.config.gaze_tau_s)) * (target - self._gaze)
        return np.array([self._gaze[0], 0.0, self._gaze[1], self._gaze[2]])

    def _glance_offset(self, t: float) -> np.ndarray:
        """(pitch, yaw) rad added to the gaze target during a glance, else zeros."""
        for start_s, end_s, pitch, yaw in self.glances:
            if start_s <= t < end_s:
                return np.array([pitch, yaw])
        return np.zeros(2)

    def _paused(self, env: SimEnv, seg: Segment, t: float) -> bool:
        """Whether ``seg``'s pause in following holds at ``t``: from its start until the
        person is first past its resume distance or stops walking."""
        i = self.scene.segments.index(seg)
        if i not in self.pauses or i in self._resumed or t < self.pauses[i][0]:
            return False
        if float(np.hypot(*self._human_in_robot_frame(env))) >= self.pauses[i][1] or t >= seg.walk_end_s:
            self._resumed.add(i)
            return False
        return True

    def _walk_goal(self, env: SimEnv, seg: Segment, t: float) -> np.ndarray:
        if seg.walk_s <= 0 or t < seg.walk_start_s + self.delay_s:
            return np.zeros(3)
        rel = self._human_in_robot_frame(env)
        dist = float(np.hypot(*rel))
        bearing = float(np.arctan2(rel[1], rel[0]))
        yaw = np.clip(1.5 * bearing, -1.0, 1.0)
        cfg = self.config
        pace = cfg.follow_gain_per_s * (dist - cfg.follow_m) + cfg.follow_feedforward * self._person_away_m_s
        speed = np.clip(pace, 0.0, 0.5) * max(np.cos(bearing), 0.0)
        return np.array([speed / self.spec.walk_goal_scaling[0], yaw, 0.0])


def _poisson_intervals(rng: np.random.Generator, *, start_s: float, end_s: float, rate_hz: float,
                       length_s: tuple[float, float], min_gap_s: float = 0.0) -> list[tuple[float, float]]:  # fmt: skip
    """Disjoint ``(start_s, end_s)`` intervals, onsets a Poisson process of ``rate_hz`` after
    a dead time of ``min_gap_s`` following each interval."""
    out: list[tuple[float, float]] = []
    t = start_s
    while rate_hz > 0:
        t += float(rng.exponential(1.0 / rate_hz))
        if t >= end_s:
            return out
        length = float(rng.uniform(*length_s))
        out.append((t, t + length))
        t += length + min_gap_s
    return out
