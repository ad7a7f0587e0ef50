"""``check_expert``: the scripted operator scored as a policy, with the settings it is given."""

from __future__ import annotations

from xbg.sim.expert import ExpertConfig
from xbg.sim.expert_check import ExpertCheckConfig, check_expert


def test_the_check_runs_the_operator_it_is_given_and_reports_how_far_the_person_got() -> None:
    # Walk scene 101: the default operator keeps the person within 1.8 m; one that pauses
    # once while following lets them get past 1.9 m, then catches up (still a success).
    default = check_expert(ExpertCheckConfig(behaviours=("walk", "idle"), seeds=1, first_seed=101))
    pausing = check_expert(ExpertCheckConfig(behaviours=("walk",), seeds=1, first_seed=101,
                                             operator=ExpertConfig(catch_up_fraction=1.0)))  # fmt: skip
    assert default["walk"]["success_rate"] == pausing["walk"]["success_rate"] == 1.0
    ((near_m,),), ((far_m,),) = (default["walk"]["farthest_follow_m"],), (pausing["walk"]["farthest_follow_m"],)
    assert near_m < 1.8 < 1.9 < far_m
    assert default["idle"]["farthest_follow_m"] == []  # no walk, nothing to measure
