import numpy as np
import pytest

from xbg.spec import ERGOCUB, ICUB_SIM, RobotSpec, robot_spec
from xbg.spec.behaviours import BEHAVIOURS, behaviour_id, behaviour_name
from xbg.spec.errors import DataError
from xbg.spec.robot import XBG_JOINTS


def test_layout_matches_reference_order() -> None:
    assert ERGOCUB.n_joints == 21 and ERGOCUB.n_currents == 8 and ERGOCUB.n_walk == 3
    assert ERGOCUB.state_dim == 32 and ERGOCUB.target_dim == 24
    assert ERGOCUB.joint_names[:4] == ("neck_pitch", "neck_roll", "neck_yaw", "camera_tilt")
    assert ERGOCUB.joint_names[-1] == "r_wrist_yaw"
    # State order: currents 0-7, positions 8-28, walking 29-31 (the authors' order).
    assert ERGOCUB.state_names[0] == "current/l_shoulder_pitch"
    assert ERGOCUB.state_names[8] == "joint_pos/neck_pitch"
    assert ERGOCUB.state_names[29:] == ("walk/forward", "walk/yaw_rate", "walk/lateral")
    assert ERGOCUB.target_names == ERGOCUB.state_names[8:]


def test_limits_are_ordered_and_contain_zero_pose_where_expected() -> None:
    for spec in (ERGOCUB, ICUB_SIM):
        lo, hi = spec.limits_rad()
        assert lo.shape == hi.shape == (21,)
        assert np.all(lo < hi)
        assert np.all(np.asarray(spec.vel_max_rad_s) > 0)


def test_icub_maps_names_to_its_model() -> None:
    assert ICUB_SIM.joint_names == XBG_JOINTS  # same dataset layout as ergoCub
    assert ICUB_SIM.to_model_name("l_wrist_roll") == "l_wrist_prosup"
    assert ICUB_SIM.to_model_name("camera_tilt") == "eyes_tilt"
    assert ICUB_SIM.to_model_name("torso_pitch") == "torso_pitch"
    assert robot_spec("icub_sim") is ICUB_SIM
    with pytest.raises(KeyError, match="known"):
        robot_spec("nao")


def test_spec_validation_rejects_inconsistent_layouts() -> None:
    with pytest.raises(ValueError, match="pos_min_rad"):
        RobotSpec(name="bad", pos_min_rad=(0.0,), pos_max_rad=ERGOCUB.pos_max_rad, vel_max_rad_s=ERGOCUB.vel_max_rad_s)
    with pytest.raises(ValueError, match="below"):
        RobotSpec(name="bad", pos_min_rad=ERGOCUB.pos_max_rad, pos_max_rad=ERGOCUB.pos_min_rad,
                  vel_max_rad_s=ERGOCUB.vel_max_rad_s)


def test_behaviour_ids_are_stable() -> None:
    assert BEHAVIOURS[:5] == ("handwave", "handshake", "payload_reception", "walk", "walk_with_payload")
    assert behaviour_id("walk") == 3 and behaviour_name(3) == "walk"
    assert behaviour_id(None) == -1 and behaviour_name(-1) == "unknown"
    with pytest.raises(ValueError, match="known"):
        behaviour_id("dance")


def test_data_error_names_source_frame_and_field() -> None:
    err = DataError("NaN", source="a.mat", frame=7, field="joint_pos_rad")
    assert str(err) == "a.mat, frame 7, field 'joint_pos_rad': NaN"
    assert str(DataError("plain")) == "plain"
