"""Appearance of the human partner and the room, drawn from named, disjoint pools.

``train`` and ``heldout`` share no clothing palette, skin tone, body height or room colour,
so an evaluation with ``appearance="heldout"`` shows the policy people and rooms it never
saw in training. ``randomised`` is domain randomisation for pretraining the visual encoder
(``xbg backbone pretrain``): every colour uniform in RGB but at least ``HELDOUT_MARGIN_RGB``
from each held-out colour of its slot, heights on a grid that skips the held-out one, a wider
range of light, so that held-out people and rooms lie among what it shows without being drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

AppearancePool = Literal["train", "heldout", "randomised"]
RGB = tuple[float, float, float]

_TRAIN_CLOTHES: tuple[RGB, ...] = (
    (0.80, 0.10, 0.10), (0.10, 0.20, 0.70), (0.15, 0.55, 0.20), (0.90, 0.85, 0.80),
    (0.15, 0.15, 0.15), (0.95, 0.60, 0.10), (0.45, 0.25, 0.55), (0.30, 0.45, 0.60),
)  # fmt: skip
_HELDOUT_CLOTHES: tuple[RGB, ...] = (
    (0.95, 0.90, 0.20), (0.10, 0.60, 0.60), (0.85, 0.40, 0.60), (0.50, 0.35, 0.20),
)  # fmt: skip
_TRAIN_SKIN: tuple[RGB, ...] = ((0.96, 0.80, 0.69), (0.55, 0.38, 0.26), (0.85, 0.64, 0.50), (0.36, 0.23, 0.15))
_HELDOUT_SKIN: tuple[RGB, ...] = ((0.72, 0.52, 0.38), (0.98, 0.87, 0.78))
_TRAIN_SCALES: tuple[float, ...] = (0.95, 1.0, 1.1)
_HELDOUT_SCALES: tuple[float, ...] = (1.05,)
_TRAIN_ROOM: tuple[RGB, ...] = ((0.80, 0.80, 0.75), (0.65, 0.70, 0.80), (0.75, 0.68, 0.60))
_HELDOUT_ROOM: tuple[RGB, ...] = ((0.60, 0.75, 0.62), (0.85, 0.78, 0.85))
_POOLS = {
    "train": (_TRAIN_CLOTHES, _TRAIN_SKIN, _TRAIN_SCALES, _TRAIN_ROOM),
    "heldout": (_HELDOUT_CLOTHES, _HELDOUT_SKIN, _HELDOUT_SCALES, _HELDOUT_ROOM),
}
POOL_NAMES: tuple[str, ...] = (*_POOLS, "randomised")
HELDOUT_MARGIN_RGB = 0.15  # Euclidean distance in RGB [0, 1]^3: each held-out colour excludes 1.4 % of the cube
# A grid, not a continuum: each height compiles a world of its own, cached per simulator.
_RANDOMISED_SCALES: tuple[float, ...] = tuple(
    round(0.9 + 0.025 * i, 3) for i in range(11) if abs(0.9 + 0.025 * i - _HELDOUT_SCALES[0]) > 0.01
)


def _colour_away_from(rng: np.random.Generator, avoid: tuple[RGB, ...]) -> RGB:
    """A uniform RGB colour at least ``HELDOUT_MARGIN_RGB`` from every colour in ``avoid``."""
    while True:
        c = rng.random(3)
        if min(float(np.linalg.norm(c - np.asarray(a))) for a in avoid) >= HELDOUT_MARGIN_RGB:
            return (float(c[0]), float(c[1]), float(c[2]))


@dataclass(frozen=True, kw_only=True)
class Appearance:
    """Colours are RGB in [0, 1]; ``human_scale`` scales the CMU humanoid (1.0 ~ 1.6 m tall)."""

    pool: str
    human_scale: float
    skin_rgb: RGB
    shirt_rgb: RGB
    trousers_rgb: RGB
    shoes_rgb: RGB
    wall_rgb: RGB
    floor_rgb: RGB
    light_intensity: float
    light_azimuth_rad: float
    clutter_xy_m: tuple[tuple[float, float], ...]
    clutter_size_m: tuple[tuple[float, float, float], ...]
    clutter_rgb: tuple[RGB, ...]

    @staticmethod
    def sample(rng: np.random.Generator, pool: str = "train", *, n_clutter: int = 6) -> Appearance:
        if pool not in POOL_NAMES:
            raise ValueError(f"unknown appearance pool {pool!r}; known: {sorted(POOL_NAMES)}")
        if pool == "randomised":
            return Appearance._randomised(rng, n_clutter=n_clutter)
        clothes, skins, scales, rooms = _POOLS[pool]

        def pick(options: tuple[RGB, ...]) -> RGB:
            return options[int(rng.integers(len(options)))]

        shirt, trousers = (clothes[int(i)] for i in rng.choice(len(clothes), size=2, replace=False))
        clutter_xy = _clutter_xy_m(rng, n_clutter)
        floor = tuple(float(c) for c in 0.35 + 0.3 * rng.random(3))
        scale = float(scales[int(rng.integers(len(scales)))])
        skin, shoes, wall = pick(skins), pick(((0.1, 0.1, 0.1), (0.9, 0.9, 0.9), (0.4, 0.25, 0.15))), pick(rooms)
        light, azimuth = float(rng.uniform(0.5, 1.0)), float(rng.uniform(-np.pi, np.pi))
        sizes, colours = _clutter_shapes(rng, n_clutter)
        return Appearance(
            pool=pool, human_scale=scale, skin_rgb=skin, shirt_rgb=shirt, trousers_rgb=trousers, shoes_rgb=shoes,
            wall_rgb=wall, floor_rgb=(floor[0], floor[1], floor[2]), light_intensity=light, light_azimuth_rad=azimuth,
            clutter_xy_m=clutter_xy, clutter_size_m=sizes, clutter_rgb=colours,
        )  # fmt: skip

    @staticmethod
    def _randomised(rng: np.random.Generator, *, n_clutter: int) -> Appearance:
        scale = _RANDOMISED_SCALES[int(rng.integers(len(_RANDOMISED_SCALES)))]
        clutter_xy = _clutter_xy_m(rng, n_clutter)
        floor = tuple(float(c) for c in 0.1 + 0.8 * rng.random(3))
        skin, shirt, trousers = (_colour_away_from(rng, heldout) for heldout in (_HELDOUT_SKIN, _HELDOUT_CLOTHES, _HELDOUT_CLOTHES))
        shoes, wall = _colour_away_from(rng, _HELDOUT_CLOTHES), _colour_away_from(rng, _HELDOUT_ROOM)
        light, azimuth = float(rng.uniform(0.3, 1.2)), float(rng.uniform(-np.pi, np.pi))
        sizes, colours = _clutter_shapes(rng, n_clutter)
        return Appearance(
            pool="randomised", human_scale=scale, skin_rgb=skin, shirt_rgb=shirt, trousers_rgb=trousers,
            shoes_rgb=shoes, wall_rgb=wall, floor_rgb=(floor[0], floor[1], floor[2]), light_intensity=light,
            light_azimuth_rad=azimuth, clutter_xy_m=clutter_xy, clutter_size_m=sizes, clutter_rgb=colours,
        )  # fmt: skip


def _clutter_xy_m(rng: np.random.Generator, n: int) -> tuple[tuple[float, float], ...]:
    """Where the ``n`` clutter boxes stand: along the walls, beyond 3 m, so they are background
    and never in the way."""
    xy = []
    for _ in range(n):
        angle = rng.uniform(-np.pi, np.pi)
        radius = rng.uniform(3.5, 5.5)
        xy.append((float(radius * np.cos(angle)), float(radius * np.sin(angle))))
    return tuple(xy)


def _clutter_shapes(rng: np.random.Generator, n: int) -> tuple[tuple[tuple[float, float, float], ...], tuple[RGB, ...]]:
    """The ``n`` clutter boxes' sizes [m] and colours."""
    sizes = tuple(tuple(float(v) for v in rng.uniform([0.15, 0.15, 0.2], [0.5, 0.5, 0.9])) for _ in range(n))
    colours = tuple(tuple(float(v) for v in rng.random(3)) for _ in range(n))
    return sizes, colours  # type: ignore[return-value]


def body_part(human_body_name: str) -> str:
    """Which clothing region a CMU humanoid body belongs to: skin, shirt, trousers or shoes."""
    name = human_body_name.removeprefix("human_")
    if any(k in name for k in ("head", "neck", "hand", "finger", "thumb", "wrist")):
        return "skin"
    if any(k in name for k in ("foot", "toes")):
        return "shoes"
    if any(k in name for k in ("femur", "tibia", "hipjoint", "root")):
        return "trousers"
    return "shirt"
