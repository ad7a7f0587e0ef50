"""Configuration of the safety gate: every bound in one frozen dataclass.

``protections`` lists what is switched on. Tests switch each one off in turn and check that
at least one fault scenario then fails (docs/safety.md R-28), so every entry here is backed
by a test that would notice its absence.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from xbg.spec.limits import VEL_FRACTION, WALK_DEADBAND, WALK_SLEW_PER_CYCLE
from xbg.spec.timing import TIMING

PROTECTIONS: tuple[str, ...] = (
    "finite",  # non-finite joint targets never pass; non-finite walking values -> 0
    "limits",  # joint targets clamped to spec limits minus a margin
    "step_cap",  # per-tick step cap, direction-preserving
    "walk_clip",  # walking goal clipped to [-1, 1]
    "walk_deadband",  # R-06 / paper: |v| < deadband -> 0
    "walk_slew",  # walking goal slew-limited per cycle
    "start_ramp",  # first command = measured position, then ramp
    "camera_fresh",  # camera (RGB and depth) age bound
    "joint_fresh",  # joint-state age bound
    "frozen_frame",  # camera timestamp unchanged for N cycles
    "depth_sync",  # FI-04: RGB and depth more than one frame apart
    "input_valid",  # FI-07/FI-09: shapes, dtypes, NaN, all-zero images, joints beyond limits
    "clock_sane",  # FI-10: loop clock going backwards, stamps from the future
    "deadline",  # R-10/FI-13: inference slower than the deadline -> result discarded
    "disarm",  # faults for longer than disarm_after_s -> disarm until re-armed
    "resume_hysteresis",  # FI-06: resume only after N consecutive good cycles
    "write_fail_hold",  # R-07/FI-23/FI-24: a failed or partial write -> HOLD all parts
)


WALK_DEADBAND_ON: tuple[str, ...] = ("value", "command")
"""What the walking dead-band applies to (``GateConfig.walk_deadband_on``)."""


@dataclass(frozen=True, kw_only=True)
class GateConfig:
    """Bounds of the gate. Defaults are the bounds of docs/safety.md.

    Attributes:
        dt_s: control period (30 Hz).
        margin_rad: distance kept from each spec position limit (R-02).
        vel_fraction: step cap = ``vel_fraction * spec.vel_max_rad_s * dt_s`` (R-03).
        walk_deadband: walking values with ``|v| <`` this become 0 (paper: 20 % of full scale).
        walk_deadband_on: "command" (default): the command as a whole, all three values 0
            while every one is under the dead-band, all passed once one is past it; "value"
            (the paper, the authors' code): each value under the dead-band 0 on its own. The
            operator turns a walking robot by 0.05-0.15 of full scale, which "value" always
            zeroes, so a network that learned those turns walked straight on while the person
            it followed turned away (docs/journal.md, 2026-12-21, "the dead-band on the command").
        walk_slew_per_cycle: largest change of a walking value per cycle (full scale in 0.5 s).
        camera_max_age_s / joint_max_age_s: freshness bounds (R-08).
        frozen_cycles: cycles with an unchanged camera timestamp that count as frozen (R-09).
        depth_sync_s: largest RGB-depth stamp difference accepted (one frame + 1 ms).
        inference_deadline_s: a tick whose inference ends later than this after the tick began
            is discarded and HOLDs; a tick that only overruns the period is counted (FI-12/13).
        disarm_after_s: continuous faults for this long disarm the policy (R-10).
        resume_cycles: consecutive good cycles needed to leave HOLD (FI-06).
        joint_limit_tolerance_rad: measured joints beyond the spec limits by more than this are
            an input fault (FI-09); the robot can sit slightly past a soft limit.
        protections: the protections switched on (see ``PROTECTIONS``).
    """

    dt_s: float = TIMING.frame_dt_s
    margin_rad: float = 0.05
    vel_fraction: float = VEL_FRACTION
    walk_deadband: float = WALK_DEADBAND
    walk_deadband_on: str = "command"
    walk_slew_per_cycle: float = WALK_SLEW_PER_CYCLE
    camera_max_age_s: float = 0.100
    joint_max_age_s: float = 0.050
    frozen_cycles: int = 3
    depth_sync_s: float = 1.0 / 30.0 + 1e-3
    inference_deadline_s: float = 0.100
    disarm_after_s: float = 1.0
    resume_cycles: int = 3
    joint_limit_tolerance_rad: float = 0.1
    protections: frozenset[str] = frozenset(PROTECTIONS)

    def __post_init__(self) -> None:
        unknown = set(self.protections) - set(PROTECTIONS)
        if unknown:
            raise ValueError(f"unknown protections {sorted(unknown)}; known: {', '.join(PROTECTIONS)}")
        for name in ("dt_s", "vel_fraction", "walk_slew_per_cycle", "camera_max_age_s", "joint_max_age_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.margin_rad < 0 or not 0 <= self.walk_deadband < 1:
            raise ValueError("margin_rad must be >= 0 and walk_deadband in [0, 1)")
        if self.walk_deadband_on not in WALK_DEADBAND_ON:
            raise ValueError(f"walk_deadband_on must be one of {', '.join(WALK_DEADBAND_ON)}, got {self.walk_deadband_on!r}")
        if self.frozen_cycles < 1 or self.resume_cycles < 1:
            raise ValueError("frozen_cycles and resume_cycles must be >= 1")

    def to_json(self) -> dict[str, object]:
        """Every setting; ``protections`` as a sorted list (policy files, evaluation reports)."""
        return {**asdict(self), "protections": sorted(self.protections)}

    @classmethod
    def from_json(cls, obj: dict[str, object]) -> GateConfig:
        """The settings ``to_json`` wrote (``protections`` absent: all on); ValueError names a
        setting this gate does not have."""
        known = {f.name for f in fields(cls)}
        unknown = set(obj) - known
        if unknown:
            raise ValueError(f"unknown gate settings {sorted(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**{**obj, "protections": frozenset(obj.get("protections", PROTECTIONS))})  # type: ignore[arg-type]

    def on(self, protection: str) -> bool:
        return protection in self.protections

    def without(self, protection: str) -> GateConfig:
        """This config with one protection switched off (for mutation tests)."""
        from dataclasses import replace

        if protection not in PROTECTIONS:
            raise ValueError(f"unknown protection {protection!r}")
        return replace(self, protections=self.protections - {protection})
