"""Scenes: seeded, within the documented ranges, appearance pools disjoint."""

from __future__ import annotations

import json

import numpy as np
import pytest

from xbg.sim import appearance as ap
from xbg.sim.scene import EPISODE_S, SEQUENCE_LENGTH, WARMUP_S, Scene
from xbg.spec.behaviours import BEHAVIOURS


@pytest.mark.parametrize("behaviour", [*BEHAVIOURS, "sequence"])
def test_same_seed_same_scene_and_json_round_trip(behaviour: str) -> None:
    a, b = Scene.sample(behaviour, 11), Scene.sample(behaviour, 11)
    assert a == b
    assert a != Scene.sample(behaviour, 12)
    assert json.loads(json.dumps(a.to_json()))["seed"] == 11


def test_start_positions_and_timeline_are_in_range() -> None:
    for seed in range(40):
        for behaviour in BEHAVIOURS:
            scene = Scene.sample(behaviour, seed)
            seg = scene.segments[0]
            assert seg.start_xy_m is not None
            if behaviour != "passerby":
                r = np.hypot(*seg.start_xy_m)
                assert 1.5 - 1e-9 <= r <= 3.0 + 1e-9
                assert abs(np.degrees(np.arctan2(seg.start_xy_m[1], seg.start_xy_m[0]))) <= 45.0 + 1e-9
            assert scene.duration_s >= EPISODE_S[behaviour] - 1e-9
            assert seg.start_s + WARMUP_S <= seg.approach_start_s <= seg.cue_s < scene.duration_s
            if seg.uses_payload:
                assert seg.cue_s < seg.release_s < scene.duration_s


def test_sequence_chains_segments_back_to_back() -> None:
    scene = Scene.sample("sequence", 5)
    assert len(scene.segments) >= 3
    for prev, nxt in zip(scene.segments, scene.segments[1:], strict=False):
        assert nxt.start_s == pytest.approx(prev.end_s)
        assert nxt.start_xy_m is None  # starts where the previous segment left the person
    assert scene.segment_at(scene.segments[1].start_s + 0.01) is scene.segments[1]


def test_sequence_places_every_behaviour_anywhere() -> None:
    """Chained demonstrations show each behaviour, the payload ones included, before another
    request (with payload reception only last, none showed a request after a carry)."""
    seen: set[tuple[str, int]] = set()
    for seed in range(200):
        names = [s.behaviour for s in Scene.sample("sequence", seed).segments]
        assert len(names) == SEQUENCE_LENGTH == len(set(names)) and set(names) <= set(BEHAVIOURS)
        seen |= {(name, i) for i, name in enumerate(names)}
    assert seen == {(name, i) for name in BEHAVIOURS for i in range(SEQUENCE_LENGTH)}


def test_a_walk_with_payload_followed_by_more_ends_with_the_box_taken_back() -> None:
    # Without a take-back the box fell when the next behaviour lowered the arms.
    middle, last = Scene.chain(["walk_with_payload", "handshake", "walk_with_payload"], 4).segments[::2]
    assert middle.walk_end_s < middle.return_s < middle.takeback_s < middle.end_s - 4.0
    assert last.return_s == last.takeback_s == 0.0
    single = Scene.sample("walk_with_payload", 4).segments[0]  # single scenes are as before
    assert single.return_s == single.takeback_s == 0.0


def test_chain_is_exactly_the_given_behaviours_back_to_back() -> None:
    names = ["walk", "handwave", "payload_reception", "handwave", "handshake"]
    scene = Scene.chain(names, 3, appearance="heldout")
    assert [s.behaviour for s in scene.segments] == names and scene == Scene.chain(names, 3, appearance="heldout")
    assert scene.behaviour == "sequence" and scene.passerby is None and scene.appearance.pool == "heldout"
    assert scene.segments[0].start_s == 0.0 and scene.duration_s == pytest.approx(scene.segments[-1].end_s)
    for prev, nxt in zip(scene.segments, scene.segments[1:], strict=False):
        assert nxt.start_s == pytest.approx(prev.end_s) and nxt.start_xy_m is None
    with pytest.raises(ValueError, match="chain needs"):
        Scene.chain(["handwave", "dance"], 0)


def test_train_and_heldout_pools_share_nothing() -> None:
    train, held = ap._POOLS["train"], ap._POOLS["heldout"]
    for a, b in zip(train, held, strict=True):
        assert not set(a) & set(b)
    look = Scene.sample("handwave", 3, appearance="heldout").appearance
    assert look.pool == "heldout" and look.human_scale in ap._HELDOUT_SCALES
    assert look.shirt_rgb in ap._HELDOUT_CLOTHES and look.skin_rgb in ap._HELDOUT_SKIN


def test_randomised_pool_keeps_its_margin_from_every_heldout_colour() -> None:
    from xbg.cli.sim import APPEARANCE_POOLS

    assert APPEARANCE_POOLS == ap.POOL_NAMES
    looks = [Scene.sample("handwave", seed, appearance="randomised").appearance for seed in range(200)]
    slots = {"shirt_rgb": ap._HELDOUT_CLOTHES, "trousers_rgb": ap._HELDOUT_CLOTHES, "shoes_rgb": ap._HELDOUT_CLOTHES,
             "skin_rgb": ap._HELDOUT_SKIN, "wall_rgb": ap._HELDOUT_ROOM}
    for slot, heldout in slots.items():
        colours = np.array([getattr(look, slot) for look in looks])
        nearest = np.min(np.linalg.norm(colours[:, None, :] - np.array(heldout)[None], axis=-1), axis=1)
        assert nearest.min() >= ap.HELDOUT_MARGIN_RGB
        # Wide, not a palette: every channel spans most of [0, 1], and some colour lies near each held-out one.
        assert np.all(colours.min(axis=0) < 0.1) and np.all(colours.max(axis=0) > 0.9)
        assert len({tuple(c) for c in colours}) == len(looks)
        to_heldout = np.linalg.norm(np.array(heldout)[:, None, :] - colours[None], axis=-1)
        assert np.all(to_heldout.min(axis=1) < 2 * ap.HELDOUT_MARGIN_RGB)
    scales = {look.human_scale for look in looks}
    assert ap._HELDOUT_SCALES[0] not in scales and min(scales) == 0.9 and max(scales) == 1.15 and len(scales) == 10
    assert all(look.pool == "randomised" for look in looks)
    assert Scene.sample("walk", 7, appearance="randomised") == Scene.sample("walk", 7, appearance="randomised")


def test_unknown_names_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown behaviour"):
        Scene.sample("dance", 0)
    with pytest.raises(ValueError, match="unknown appearance pool"):
        ap.Appearance.sample(np.random.default_rng(0), "nope")
