"""``check_expert``: the scripted operator scored as a policy, with the settings it is given."""

from __future__ import annotations

from xbg.sim.expert import ExpertConfig
from xbg.sim.expert_check import ExpertCheckConfig, check_expert


def test_the_check_runs_the_operator_it_is_given_and_reports_how_far_the_person_got() -> None:
    # Walk scene 101: an operator that never pauses keeps the person within 1.8 m; one that
    # pauses once while following lets them get past 1.9 m, then catches up (still a success).
    steady = check_expert(ExpertCheckConfig(behaviours=("walk", "idle"), seeds=1, first_seed=101,
                                             operator=ExpertConfig(catch_up_fraction=0.0)))
    far_resume = ExpertConfig(catch_up_fraction=1.0, catch_up_from_m=(1.7, 2.0))
    pausing = check_expert(ExpertCheckConfig(behaviours=("walk",), seeds=1, first_seed=101, operator=far_resume))
    assert steady["walk"]["success_rate"] == pausing["walk"]["success_rate"] == 1.0
    ((near_m,),), ((far_m,),) = (steady["walk"]["farthest_follow_m"],), (pausing["walk"]["farthest_follow_m"],)
    assert near_m < 1.8 < 1.9 < far_m
    assert steady["idle"]["farthest_follow_m"] == []  # no walk, nothing to measure
