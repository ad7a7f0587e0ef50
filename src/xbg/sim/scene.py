"""Seeded scene descriptions: what the human does, when, and how the world looks.

A ``Scene`` is a pure, frozen description; ``Scene.sample(behaviour, seed)`` draws every
random choice from ``numpy.random.default_rng(seed)``, so a seed names a scene exactly. A
scene is one or more ``Segment``s (a "sequence" scene chains several behaviours for the
paper's behaviour blending). All positions are in the robot's start frame (x forward, y left,
metres); all times are seconds from the start of the episode.

Every segment has a ``cue_s``: the moment the human's request becomes visible (the wave
starts, the hand or the box is extended, the person turns to walk away). Success predicates
measure the robot's response from it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xbg.sim.appearance import Appearance, AppearancePool
from xbg.spec.behaviours import BEHAVIOURS, PAYLOAD_BEHAVIOURS
from xbg.spec.timing import TIMING

WARMUP_S = TIMING.first_command_s  # a learned policy's first command is due

EPISODE_S: dict[str, float] = {
    "handwave": 12.0,
    "handshake": 12.0,
    "payload_reception": 18.0,
    "walk": 18.0,
    "walk_with_payload": 22.0,
    "idle": 9.0,
    "passerby": 9.0,
}
"""Episode length per behaviour, seconds (a single-behaviour scene lasts exactly this long)."""

TURN_AWAY_S = 0.8
"""A walking behaviour's person turns away for this long before walking ``walk_s`` seconds."""

SEQUENCE_LENGTH = 4
"""Behaviours in a ``"sequence"`` scene: distinct, drawn in random order from ``BEHAVIOURS``."""


@dataclass(frozen=True, kw_only=True)
class Segment:
    """One behaviour of the human, from ``start_s`` for ``duration_s`` seconds.

    Unused fields for a behaviour keep their defaults. ``hand`` is "left", "right" or "both".
    Times are absolute (episode seconds): ``cue_s`` the request, ``release_s`` / ``takeback_s``
    the payload hand-over and take-back (0 = none), ``beckon_s`` / ``walk_start_s`` the beckon
    and the walk-away of the walking behaviours (``walk_s`` seconds at ``walk_speed_m_s``).
    A walk with payload followed by another segment has ``return_s``: the person turns back
    and walks up to the robot, then takes the box back at ``takeback_s``; else both are 0.
    Human positions ``start_xy_m`` / ``stand_xy_m`` are where the person starts and where it
    stops to interact; ``None`` start = wherever the previous segment left it.
    """

    behaviour: str
    start_s: float
    duration_s: float
    start_xy_m: tuple[float, float] | None
    stand_xy_m: tuple[float, float]
    approach_start_s: float
    approach_s: float
    cue_s: float
    hand: str = "right"
    wave_amp_m: float = 0.15
    wave_freq_hz: float = 1.5
    gesture_s: float = 4.0
    release_s: float = 0.0
    takeback_s: float = 0.0
    beckon_s: float = 0.0
    walk_start_s: float = 0.0
    walk_heading_rad: float = 0.0
    walk_speed_m_s: float = 0.4
    walk_turn_rate_rad_s: float = 0.0
    walk_s: float = 0.0
    return_s: float = 0.0
    look_amp_rad: float = 0.3

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    @property
    def walk_end_s(self) -> float:
        """When the person stops walking away (walking behaviours only)."""
        return self.walk_start_s + TURN_AWAY_S + self.walk_s

    @property
    def uses_payload(self) -> bool:
        return self.behaviour in PAYLOAD_BEHAVIOURS


@dataclass(frozen=True, kw_only=True)
class PasserbyPath:
    """The background passer-by: walks from ``y0`` to ``-y0`` at distance ``x_m``."""

    start_s: float
    x_m: float
    y0_m: float
    speed_m_s: float


@dataclass(frozen=True, kw_only=True)
class Scene:
    behaviour: str  # a BEHAVIOURS name, or "sequence"
    seed: int
    appearance: Appearance
    segments: tuple[Segment, ...]
    passerby: PasserbyPath | None
    duration_s: float

    @staticmethod
    def sample(behaviour: str, seed: int, appearance: AppearancePool = "train") -> Scene:
        """Draw a single-behaviour scene (``behaviour`` in BEHAVIOURS) or a ``"sequence"``."""
        rng = np.random.default_rng([int(seed), 0x5CE7E])
        look = Appearance.sample(rng, appearance)
        if behaviour == "sequence":
            # Any behaviour at any place, the payload ones included: with payload reception
            # only last, no demonstration showed a request after a carry, and a policy trained
            # on them held the carry pose through a blending chain (observed). A walk with
            # payload that is not last ends with the person taking the box back (``return_s``).
            names = [BEHAVIOURS[int(i)] for i in rng.choice(len(BEHAVIOURS), size=SEQUENCE_LENGTH, replace=False)]
        elif behaviour in BEHAVIOURS:
            names = [behaviour]
        else:
            raise ValueError(f"unknown behaviour {behaviour!r}; known: {', '.join(BEHAVIOURS)}, sequence")
        segments = _chain_segments(rng, names)
        t = segments[-1].end_s
        passerby = None
        if behaviour != "passerby" and rng.random() < 0.25:
            passerby = PasserbyPath(
                start_s=float(rng.uniform(0.0, max(t - 6.0, 0.5))), x_m=float(rng.uniform(3.0, 4.5)),
                y0_m=float(rng.choice([-3.0, 3.0])), speed_m_s=float(rng.uniform(0.8, 1.3)),
            )  # fmt: skip
        return Scene(behaviour=behaviour, seed=int(seed), appearance=look, segments=segments,
                     passerby=passerby, duration_s=t)  # fmt: skip

    @staticmethod
    def chain(behaviours: Sequence[str], seed: int, appearance: AppearancePool = "train") -> Scene:
        """A ``"sequence"`` scene of exactly ``behaviours``, one after another without resets
        (the paper's behaviour blending); segments drawn by the same rules as every scene,
        no background passer-by (the chain itself is the test)."""
        unknown = sorted(set(behaviours) - set(BEHAVIOURS))
        if unknown or not behaviours:
            raise ValueError(f"chain needs >= 1 behaviours from {', '.join(BEHAVIOURS)}; got {list(behaviours)}")
        rng = np.random.default_rng([int(seed), 0xB1E4D])
        look = Appearance.sample(rng, appearance)
        segments = _chain_segments(rng, behaviours)
        return Scene(behaviour="sequence", seed=int(seed), appearance=look, segments=segments,
                     passerby=None, duration_s=segments[-1].end_s)  # fmt: skip

    def segment_at(self, time_s: float) -> Segment:
        for seg in self.segments:
            if time_s < seg.end_s:
                return seg
        return self.segments[-1]

    @property
    def n_frames(self) -> int:
        return int(round(self.duration_s * 30.0))

    def to_json(self) -> dict[str, Any]:
        """Every parameter of the scene (JSON-serialisable), for episode metadata."""
        return dataclasses.asdict(self)


def _chain_segments(rng: np.random.Generator, behaviours: Sequence[str]) -> tuple[Segment, ...]:
    segments: list[Segment] = []
    for i, name in enumerate(behaviours):
        start_s = segments[-1].end_s if segments else 0.0
        segments.append(_sample_segment(rng, name, start_s=start_s, first=i == 0, last=i == len(behaviours) - 1))
    return tuple(segments)


def _polar(rng: np.random.Generator, r: tuple[float, float], angle_deg: float) -> tuple[float, float]:
    d = rng.uniform(*r)
    a = np.deg2rad(rng.uniform(-angle_deg, angle_deg))
    return float(d * np.cos(a)), float(d * np.sin(a))


RETURN_AFTER_WALK_S = 1.8
"""A chained walk with payload's person sets off back to the robot this long after its walk
ends (it turns to face the robot in the first second)."""
TAKEBACK_AFTER_RETURN_S = 3.5
"""...and takes the box back this long after setting off (the walk back takes at most 3 s)."""


def _sample_segment(rng: np.random.Generator, name: str, *, start_s: float, first: bool, last: bool) -> Segment:
    length = EPISODE_S[name]
    start_xy = _polar(rng, (1.5, 3.0), 45.0) if first else None
    stand_r = {"handwave": (1.4, 2.2), "handshake": (0.58, 0.64), "payload_reception": (0.58, 0.63),
               "walk": (1.2, 1.6), "walk_with_payload": (0.58, 0.63), "idle": (1.5, 2.8),
               "passerby": (1.5, 3.0)}[name]  # fmt: skip
    close = name in ("handshake", "payload_reception", "walk_with_payload")
    stand_xy = _polar(rng, stand_r, 4.0 if close else 15.0)
    if name == "handshake":
        # People shaking right hands stand offset to each other's right (robot's right = -y).
        stand_xy = (stand_xy[0], stand_xy[1] - 0.15)
    delay = float(rng.uniform(0.3, 1.2))
    if first:
        # The person sets off only once a learned policy is running (its warm-up, 1.5 s). With
        # requests right after the start, the demonstrations taught that a still window at the
        # start predicts a request (observed: a policy waved at an idle person when it started).
        delay += WARMUP_S
        length += WARMUP_S
    dist = 2.0 if start_xy is None else float(np.hypot(start_xy[0] - stand_xy[0], start_xy[1] - stand_xy[1]))
    approach_s = float(np.clip(dist / rng.uniform(0.6, 1.0), 1.0, 4.0))
    if name == "passerby":
        # Walk across the view: from one side to the other, not towards the robot.
        side = float(rng.choice([-1.0, 1.0]))
        x = stand_xy[0]
        start_xy = (x, 2.6 * side) if first else None
        stand_xy = (x, -2.6 * side)
        approach_s = float(5.2 / rng.uniform(0.7, 1.1))
    arrive = start_s + delay + approach_s
    cue = arrive + float(rng.uniform(0.3, 0.9))
    hand = str(rng.choice(["right", "left", "both"], p=[0.45, 0.3, 0.25])) if name == "handwave" else "right"
    common: dict[str, Any] = dict(
        behaviour=name, start_s=start_s, start_xy_m=start_xy, stand_xy_m=stand_xy,
        approach_start_s=start_s + delay, approach_s=approach_s, cue_s=cue, hand=hand,
        wave_amp_m=float(rng.uniform(0.10, 0.20)), wave_freq_hz=float(rng.uniform(1.0, 2.0)),
        look_amp_rad=float(rng.uniform(0.2, 0.5)),
    )  # fmt: skip
    if name == "handwave":
        common.update(gesture_s=float(rng.uniform(3.0, 5.0)))
    elif name == "handshake":
        common.update(gesture_s=float(rng.uniform(3.5, 4.5)))
    elif name in PAYLOAD_BEHAVIOURS:
        release = cue + 1.5 + float(rng.uniform(1.0, 1.5))
        common.update(release_s=release, takeback_s=release + float(rng.uniform(3.5, 5.0)))
    if name in ("walk", "walk_with_payload"):
        # walk: the person beckons at cue_s, then walks away; walk_with_payload: the box is
        # handed over first (cue_s = offer, release_s), then the beckon and the walk.
        beckon_from = cue if name == "walk" else common["release_s"] + 0.8
        walk_from = beckon_from + float(rng.uniform(1.5, 2.5))
        common.update(
            beckon_s=beckon_from, walk_start_s=walk_from, takeback_s=0.0,
            walk_heading_rad=float(np.deg2rad(rng.uniform(-30, 30))), walk_speed_m_s=float(rng.uniform(0.3, 0.42)),
            walk_turn_rate_rad_s=float(rng.uniform(-0.08, 0.08)), walk_s=float(rng.uniform(6.0, 8.0)),
        )  # fmt: skip
        length = max(length, walk_from + common["walk_s"] + 3.0 - start_s)
        if name == "walk_with_payload" and not last:
            # Without a take-back the box fell when the next behaviour lowered the arms, and
            # chained demonstrations taught dropping it (observed, 3 of 6 scenes).
            back = walk_from + TURN_AWAY_S + common["walk_s"] + RETURN_AFTER_WALK_S
            common.update(return_s=back, takeback_s=back + TAKEBACK_AFTER_RETURN_S)
            length = common["takeback_s"] + 4.5 - start_s  # lifted by +2.5 s, the arms down by ~+4.2 s
    duration = length if name in ("idle", "passerby", "walk", "walk_with_payload") else max(length, cue + 7.0 - start_s)
    if name == "payload_reception":
        duration = max(duration, common["takeback_s"] + 3.0 - start_s)
    return Segment(duration_s=float(duration), **common)
