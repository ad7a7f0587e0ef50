"""``xbg sim``'s ``--operator KEY=VALUE`` settings: typed by the field's default, refused clearly."""

from __future__ import annotations

import argparse

import pytest

from xbg.cli.sim import operator_config, operator_setting
from xbg.sim.expert import ExpertConfig


def test_operator_settings_take_the_type_of_the_field_they_set() -> None:
    settings = [operator_setting(s) for s in ("catch_up_fraction=1", "catch_up_from_m=[2, 2.5]", "follow_m=0.9")]
    assert settings == [("catch_up_fraction", 1.0), ("catch_up_from_m", (2.0, 2.5)), ("follow_m", 0.9)]
    assert operator_config(settings) == ExpertConfig(catch_up_fraction=1.0, catch_up_from_m=(2.0, 2.5), follow_m=0.9)
    assert operator_config([]) is None  # the defaults, recorded as ExpertConfig()


@pytest.mark.parametrize(("text", "message"), [
    ("catch_up=0.5", "KEY one of .*catch_up_fraction"),
    ("catch_up_fraction", "expected KEY=VALUE"),
    ("follow_m=true", "follow_m takes a value like 1.1"),
    ("follow_m=near", "follow_m takes a value like 1.1, got 'near'"),
    ("glance_while_following=true", "KEY one of"),  # a setting no longer: the operator never glances while following
    ("catch_up_from_m=[2]", r"catch_up_from_m takes a value like \[1.5, 1.7\]"),
    ("catch_up_fraction=1.5", r"catch_up_fraction must be in \[0, 1\]"),
])  # fmt: skip
def test_a_bad_operator_setting_is_refused_naming_the_field(text: str, message: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        operator_setting(text)
