"""``xbg ingest`` + ``xbg inspect --json`` on a log written without this project's writer.

The file below is built directly with h5py the way MATLAB/matio lay out a v7.3 struct
(no userblock here, references under ``#refs#`` with MATLAB-style short names, a nested
``walking`` struct, a channel without ``elements_names``, a ``log`` struct array), to make
sure the reader depends on the documented layout only.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image

from xbg.cli.main import main
from xbg.ingest.blf_layout import LOGGER_JOINTS

NAME = "robot_logger_device_2023_11_13_19_05_59"


def _cellstr(f: h5py.File, group: h5py.Group, key: str, items: list[str]) -> None:
    refs = f.require_group("#refs#")
    out = np.empty((1, len(items)), dtype=h5py.ref_dtype)
    for i, s in enumerate(items):
        name = f"r{len(refs)}"
        refs[name] = np.frombuffer(s.encode("utf-16-le"), np.uint16).reshape(-1, 1)
        out[0, i] = refs[name].ref
    group[key] = out


def _leaf(f: h5py.File, path: str, t: np.ndarray, data: np.ndarray, names: list[str] | None) -> None:
    g = f.require_group(f"robot_logger_device/{path}")
    g["data"] = data.reshape(len(t), 1, -1)
    g["timestamps"] = t.reshape(-1, 1)
    if names is not None:
        _cellstr(f, g, "elements_names", names)


def write_foreign_log(root: Path) -> Path:
    rec = root / NAME
    (rec / f"{NAME}_realsense_rgb").mkdir(parents=True)
    (rec / f"{NAME}_realsense_depth").mkdir()
    t0 = 1_699_900_000.0
    ts = t0 + np.arange(300) / 100.0
    tc = t0 + 0.005 + np.arange(80) / 30.0
    with h5py.File(rec / f"{NAME}.mat", "w") as f:
        _cellstr(f, f.require_group("robot_logger_device"), "description_list", list(LOGGER_JOINTS))
        q = np.zeros((300, 43))
        q[:, LOGGER_JOINTS.index("l_elbow")] = 0.5
        q[:, LOGGER_JOINTS.index("r_elbow")] = 0.6
        q[:, LOGGER_JOINTS.index("l_shoulder_roll")] = 0.3
        q[:, LOGGER_JOINTS.index("r_shoulder_roll")] = 0.3
        _leaf(f, "joints_state/positions", ts, q, list(LOGGER_JOINTS))
        _leaf(f, "motors_state/currents", ts, np.ones((300, 43)), list(LOGGER_JOINTS))
        _leaf(f, "camera/realsense/rgb", tc, tc, ["timestamp"])
        _leaf(f, "camera/realsense/depth", tc, tc, ["timestamp"])
        _leaf(f, "walking/planner/steps", ts[::10], np.zeros((30, 2)), ["l", "r"])
        _leaf(f, "joypad", ts[50::5], np.tile([0.4, 0.0, 0.0], (50, 1)), None)
        log = f.require_group("robot_logger_device/log")
        log["level"] = np.zeros((1, 2))
    for k in range(80):
        Image.fromarray(np.full((48, 64, 3), [10, 20, 30], np.uint8)).save(rec / f"{NAME}_realsense_rgb/img_{k}.png")
        Image.fromarray(np.full((48, 64), 2222, np.uint16)).save(rec / f"{NAME}_realsense_depth/img_{k}.png")
    return rec


def test_ingest_then_inspect_json_on_a_foreign_log(tmp_path: Path, capsys) -> None:
    write_foreign_log(tmp_path / "logs")
    out = tmp_path / "ds"
    assert main(["ingest", str(tmp_path / "logs"), str(out), "--behaviour", "walk", "--image-size", "32"]) == 0
    capsys.readouterr()
    assert main(["inspect", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_episodes"] == 1 and summary["behaviours"] == {"walk": {"episodes": 1, "duration_s": 2.633}}
    ep = summary["episodes"][0]
    assert ep["episode_id"] == NAME and ep["n_frames"] == 80 and ep["frame_labels"] == {"walk": 80}
    report = ep["sync_report"]
    assert report["frames_before_first_walk_goal"] == 15 and report["camera_gaps"] == []
    assert ep["ranges"]["walk_goal"]["max"][0] == 0.4
    assert ep["depth_mm_middle_frame"]["min"] == 2222
    assert main(["inspect", str(out), "--plot", str(tmp_path / "plot.png")]) == 0
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    text_code = main(["inspect", str(out)])
    assert text_code == 0 and NAME in capsys.readouterr().out


def test_inspect_refuses_a_non_dataset(tmp_path: Path, capsys) -> None:
    assert main(["inspect", str(tmp_path)]) == 2
    assert "not an xbg dataset" in capsys.readouterr().err


def test_a_misspelt_behaviour_is_one_line_whether_a_flag_or_in_a_record(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["ingest", str(tmp_path), str(tmp_path / "ds"), "--behaviour", "handwav"])
    assert done.value.code == 2 and "invalid choice: 'handwav'" in capsys.readouterr().err
    assert main(["ingest", str(tmp_path), str(tmp_path / "ds"), "--record", "rec@1@2:handwav"]) == 2
    assert "record 'rec@1@2': unknown behaviour 'handwav'" in capsys.readouterr().err
