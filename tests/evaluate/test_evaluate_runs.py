"""Across-run summaries: pooling a run's split reports, the spread between runs, refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from xbg.cli.main import main
from xbg.dataset.atomic import write_json_atomic
from xbg.evaluate.report import build_report
from xbg.evaluate.runs import load_runs, summarise_runs
from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import INTERACTIVE
from xbg.spec.errors import DataError

T_975_DF2 = 4.302652729911275  # Student t, 97.5 % quantile, 2 degrees of freedom (tables)


def _trials(successes: dict[str, int], n: int = 4) -> list[TrialResult]:
    out = []
    for b, k in successes.items():
        for i in range(n):
            ok = i < k
            out.append(TrialResult(behaviour=b, seed=1000 * len(out) + i, success=ok, reason="success" if ok else "late",
                                   response_time_s=1.0 if ok else None, duration_s=10.0, policy="p"))  # fmt: skip
    return out


def _write(path: Path, trials: list[TrialResult], checkpoint: str) -> Path:
    report = build_report(trials, policy="p", checkpoints=[checkpoint],
                          selection={"rule": "one", "candidates": [], "selected": checkpoint})  # fmt: skip
    path.mkdir(parents=True)
    write_json_atomic(path / "eval_report.json", report)
    return path / "eval_report.json"


def test_split_reports_pool_and_runs_spread(tmp_path: Path) -> None:
    per_run = {"a": 4, "b": 2, "c": 3}  # successes out of 4 in every interactive behaviour
    for name, k in per_run.items():
        trials = _trials({b: k for b in INTERACTIVE} | {"idle": 4})
        half = len(trials) // 2  # one run evaluated by two processes
        _write(tmp_path / name / "p1", trials[:half], f"run_{name}/epoch_4")
        _write(tmp_path / name / "p2", trials[half:], f"run_{name}/epoch_4")
    runs = load_runs([tmp_path])
    assert sorted(runs) == ["run_a/epoch_4", "run_b/epoch_4", "run_c/epoch_4"]
    assert all(len(t) == 4 * (len(INTERACTIVE) + 1) for t in runs.values())
    summary = summarise_runs(runs)
    means = {row["run"]: row["mean_rate"] for row in summary["runs"]}
    assert means == {"run_a/epoch_4": 1.0, "run_b/epoch_4": 0.5, "run_c/epoch_4": 0.75}
    across = summary["across"]
    assert across["n_runs"] == 3 and across["mean"] == pytest.approx(0.75)
    assert across["sd"] == pytest.approx(0.25)  # sample SD of 1.0, 0.5, 0.75
    half_width = T_975_DF2 * 0.25 / math.sqrt(3)
    assert across["t95"] == pytest.approx([0.75 - half_width, 1.0])  # clipped to [0, 1]
    assert across["pooled"]["handwave"]["successes"] == 9 and across["pooled"]["handwave"]["trials"] == 12
    assert summary["runs"][0]["false_trigger_rate"] == 0.0


def test_a_trial_counted_twice_is_refused(tmp_path: Path) -> None:
    trials = _trials({"handwave": 2})
    _write(tmp_path / "x", trials, "run/epoch_1")
    _write(tmp_path / "y", trials[:1], "run/epoch_1")
    with pytest.raises(DataError, match="also in") as info:
        load_runs([tmp_path / "x", tmp_path / "y"])
    assert "x/eval_report.json" in str(info.value) and "y" in str(info.value)


def test_a_walking_network_makes_another_run_of_the_same_checkpoint(tmp_path: Path) -> None:
    trials = _trials({"handwave": 2})
    _write(tmp_path / "alone", trials, "run/epoch_4")
    split = json.loads(_write(tmp_path / "split", trials, "run/epoch_4").read_text())
    write_json_atomic(tmp_path / "split" / "eval_report.json", {**split, "config": {"walking_checkpoint": "w/epoch_4"}})
    assert sorted(load_runs([tmp_path])) == ["run/epoch_4", "run/epoch_4 + walking w/epoch_4"]
    # A policy file's walking network (xbg eval --policy P.json) is in its spec, not the config.
    spec = {"walking_checkpoint": {"path": "w2/epoch_4", "sha256": "0" * 64}, "walk_start_agree": 0.2}
    write_json_atomic(tmp_path / "split" / "eval_report.json", {**split, "config": {"policy_spec": spec}})
    assert sorted(load_runs([tmp_path])) == ["run/epoch_4", "run/epoch_4 + walking w2/epoch_4"]


def test_an_ensemble_is_named_by_all_its_networks(tmp_path: Path) -> None:
    trials = _trials({"handwave": 2})
    _write(tmp_path / "alone", trials, "run/epoch_4")
    report = json.loads(_write(tmp_path / "mean", trials, "run/epoch_4").read_text())
    spec = {"ensemble_checkpoints": [{"path": "run_1/epoch_4", "sha256": "0" * 64}]}
    write_json_atomic(tmp_path / "mean" / "eval_report.json", {**report, "config": {"policy_spec": spec}})
    assert sorted(load_runs([tmp_path])) == ["run/epoch_4", "run/epoch_4 + run_1/epoch_4"]


def test_runs_of_different_behaviours_are_not_compared(tmp_path: Path) -> None:
    _write(tmp_path / "a", _trials({"handwave": 2, "walk": 1}), "a")
    _write(tmp_path / "b", _trials({"handwave": 2}), "b")
    with pytest.raises(DataError, match="different interactive behaviours"):
        summarise_runs(load_runs([tmp_path]))


def test_bad_paths_and_files_name_the_source(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such report"):
        load_runs([tmp_path / "missing.json"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no eval_report.json"):
        load_runs([tmp_path / "empty"])
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DataError, match="bad.json"):
        load_runs([tmp_path / "bad.json"])
    (tmp_path / "other.json").write_text(json.dumps({"schema": "something/1"}))
    with pytest.raises(DataError, match="schema"):
        load_runs([tmp_path / "other.json"])
    report = json.loads(_write(tmp_path / "r", _trials({"handwave": 1}), "r").read_text())
    report["trials"][2] = {"behaviour": "handwave", "seed": 7}  # a row cut short
    (tmp_path / "cut.json").write_text(json.dumps(report))
    with pytest.raises(DataError, match=r"cut.json.*trial 2 is not a trial row"):
        load_runs([tmp_path / "cut.json"])


def test_cli_prints_and_writes_the_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path / "a", _trials({"handwave": 4, "handshake": 2}), "a/epoch_4")
    _write(tmp_path / "b", _trials({"handwave": 2, "handshake": 2}), "b/epoch_4")
    assert main(["eval-runs", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "across 2 runs: mean 62.5 %" in out and "a/epoch_4" in out
    assert json.loads((tmp_path / "s.json").read_text())["across"]["n_runs"] == 2
    assert main(["eval-runs", str(tmp_path / "nothing")]) == 1
    assert "nothing" in capsys.readouterr().err


def _network(rates: dict[str, float], n: int, rng: object, *, swing_m: float = 0.0,
             response_s: float | None = None) -> list[TrialResult]:
    """One network's trials: ``n`` per behaviour, each a success with the behaviour's rate;
    with ``response_s``, successes respond after about that long."""
    out = []
    for b, p in rates.items():
        for i in range(n):
            ok = bool(rng.random() < p)  # type: ignore[attr-defined]
            response = response_s + 0.01 * i if ok and response_s is not None else None
            out.append(TrialResult(behaviour=b, seed=i, success=ok, reason="success" if ok else "late", response_time_s=response,
                                   duration_s=10.0, policy="p", measures={"palm_swing_m": swing_m + 0.01 * i}))  # fmt: skip
    return out


def test_the_network_level_interval_covers_a_known_difference_about_95_percent_of_the_time() -> None:
    import numpy as np

    from xbg.evaluate.runs import welch_interval

    # Networks drawn around a recipe's mean with a network SD of 10 points, 4 per group; the
    # interval of the difference of means must hold the true difference (8 points) ~95 % of the time.
    rng = np.random.default_rng(0)
    covered = 0
    for _ in range(2000):
        a, b = rng.normal(0.70, 0.10, 4), rng.normal(0.78, 0.10, 4)
        t = welch_interval(a.tolist(), b.tolist())
        covered += t["low"] <= 0.08 <= t["high"]
    assert 0.93 <= covered / 2000 <= 0.98


def test_groups_compare_network_by_network_and_say_when_it_is_not_resolved() -> None:
    import numpy as np

    from xbg.evaluate.runs import compare_groups

    rng = np.random.default_rng(1)
    low = {f"a{i}": _network({b: 0.5 for b in INTERACTIVE}, 40, rng) for i in range(4)}
    high = {f"b{i}": _network({b: 0.95 for b in INTERACTIVE}, 40, rng, swing_m=0.05) for i in range(4)}
    far = compare_groups(low, high, resamples=2000)
    r = far["mean_rate"]
    assert far["n"] == [4, 4] and r["resolved"] and r["t95"][0] < 0.45 < r["t95"][1] and r["bootstrap95"][0] < 0.45 < r["bootstrap95"][1]
    assert far["measures"]["palm_swing_m"]["diff"] == pytest.approx(0.05) and far["measures"]["palm_swing_m"]["resolved"]
    # The same recipe twice: the interval straddles zero.
    same = {f"c{i}": _network({b: 0.5 for b in INTERACTIVE}, 40, rng) for i in range(4)}
    near = compare_groups(low, same, resamples=2000)["mean_rate"]
    assert not near["resolved"] and near["t95"][0] < 0 < near["t95"][1]


def test_a_comparison_with_one_network_a_side_is_refused() -> None:
    import numpy as np

    from xbg.evaluate.runs import compare_groups

    rng = np.random.default_rng(2)
    with pytest.raises(DataError, match="at least 2 networks per group"):
        compare_groups({"a": _network({"handwave": 0.5}, 5, rng)}, {"b": _network({"handwave": 0.5}, 5, rng),
                                                                   "c": _network({"handwave": 0.5}, 5, rng)})  # fmt: skip


def test_eval_runs_against_prints_the_comparison(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name, k in {"a1": 1, "a2": 2, "b1": 4, "b2": 3}.items():
        _write(tmp_path / name[0] / name, _trials({b: k for b in INTERACTIVE}), f"run_{name}/epoch_4")
    assert main(["eval-runs", str(tmp_path / "a"), "--against", str(tmp_path / "b"), "--out", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "+50.0 points of mean success (87.5 vs 37.5 %, 2 vs 2 networks)" in out
    saved = json.loads((tmp_path / "s.json").read_text())
    assert saved["comparison"]["mean_rate"]["diff"] == pytest.approx(0.5) and saved["comparison"]["n"] == [2, 2]


def test_the_network_level_ablation_pools_each_variant_and_judges_the_papers_ordering() -> None:
    import numpy as np

    from xbg.evaluate.runs import ablation_runs, format_ablation_runs

    rng = np.random.default_rng(3)
    groups = {
        "rgb": {f"rgb{i}": _network({b: 0.6 for b in INTERACTIVE}, 10, rng) for i in range(4)},
        "depth": {f"d{i}": _network({b: 0.6 for b in INTERACTIVE}, 10, rng) for i in range(4)},  # ties RGB
        "rgbd": {f"x{i}": _network({b: 1.0 for b in INTERACTIVE}, 10, rng) for i in range(4)},
    }
    result = ablation_runs(groups, resamples=2000)
    rows = {row["label"]: row for row in result["table"]["rows"]}
    pooled = result["variants"]["rgbd"]["pooled"]["handwave"]
    assert pooled["trials"] == 40 and rows["RGB-D (sim, 4 networks x 10 trials)"]["rates"]["handwave"] == pooled["rate"] == 1.0
    assert rows["Depth (paper, 10 trials)"]["rates"]["walk"] == 0.0  # the paper's rows stay beside the measured ones
    verdicts = {(p["higher"], p["lower"]): p["verdict"] for p in result["ordering"]}
    assert verdicts == {("rgbd", "rgb"): "as the paper", ("rgbd", "depth"): "as the paper",
                        ("rgb", "depth"): "not resolved"}  # equal recipes: the strict > is not shown  # fmt: skip
    swapped = ablation_runs({"rgb": groups["rgbd"], "rgbd": groups["rgb"]}, resamples=2000)
    assert [p["verdict"] for p in swapped["ordering"]] == ["reversed"]  # only the pair with both variants
    text = format_ablation_runs(result)
    assert "RGB-D >= RGB:" in text and "RGB > Depth:" in text and "over 4 networks" in text
    # Groups of other sizes: each row says its own; one network leaves its pairs untested.
    uneven = ablation_runs({"rgbd": groups["rgbd"], "depth": {"d0": groups["depth"]["d0"]}}, resamples=2000)
    labels = [row["label"] for row in uneven["table"]["rows"] if row["source"] == "measured"]
    assert labels == ["Depth (sim, 10 trials)", "RGB-D (sim, 4 networks x 10 trials)"]
    assert uneven["ordering"][0]["comparison"] is None and uneven["ordering"][0]["verdict"].startswith("not tested")
    assert "RGB-D > Depth: not tested" in format_ablation_runs(uneven) and "(one network: no spread)" in format_ablation_runs(uneven)


def test_the_network_level_ablation_refuses_what_it_cannot_compare() -> None:
    import numpy as np

    from xbg.evaluate.runs import ablation_runs

    rng = np.random.default_rng(5)
    nets = {f"x{i}": _network({b: 0.5 for b in INTERACTIVE}, 10, rng) for i in range(2)}
    with pytest.raises(DataError, match="walking network"):
        ablation_runs({"rgbd": {"x + walking w/epoch_4": nets["x0"], "x1": nets["x1"]}})
    with pytest.raises(DataError, match="in both the rgb and the rgbd group"):
        ablation_runs({"rgb": nets, "rgbd": nets})
    with pytest.raises(DataError, match="no interactive behaviour"):
        ablation_runs({"rgbd": nets, "rgb": {"i": _network({"idle": 0.5}, 10, rng)}})
    with pytest.raises(DataError, match=r"\[5, 10\] trials per behaviour"):
        ablation_runs({"rgbd": nets, "rgb": {"r": _network({b: 0.5 for b in INTERACTIVE}, 5, rng)}})


def test_eval_runs_ablation_groups_exclude_plain_reports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name, k in {"r1": 1, "r2": 2, "x1": 4, "x2": 3}.items():
        _write(tmp_path / name[0] / name, _trials({b: k for b in INTERACTIVE}), f"run_{name}/epoch_4")
    assert main(["eval-runs", "--rgb", str(tmp_path / "r"), "--rgbd", str(tmp_path / "x"), "--out", str(tmp_path / "t.json")]) == 0
    assert "RGB-D >= RGB: +50.0 points" in capsys.readouterr().out
    assert json.loads((tmp_path / "t.json").read_text())["ordering"][0]["higher"] == "rgbd"
    assert main(["eval-runs", str(tmp_path / "r"), "--rgbd", str(tmp_path / "x")]) == 2
    assert main(["eval-runs", "--against", str(tmp_path / "r"), "--rgbd", str(tmp_path / "x")]) == 2
    assert main(["eval-runs"]) == 2
    assert "needs REPORTS" in capsys.readouterr().err


def test_response_times_are_compared_per_behaviour_over_the_trials_that_responded() -> None:
    import numpy as np

    from xbg.evaluate.runs import compare_groups

    rng = np.random.default_rng(4)
    rates = {"handshake": 0.8, "walk": 0.8}
    slow = {f"s{i}": _network(rates, 10, rng, response_s=2.0 + 0.05 * i) for i in range(4)}
    quick = {f"q{i}": _network(rates, 10, rng, response_s=1.5 + 0.05 * i) for i in range(4)}
    measures = compare_groups(slow, quick, resamples=500)["measures"]
    for b in rates:
        m = measures[f"response_time_s[{b}]"]
        assert m["diff"] == pytest.approx(-0.5, abs=0.03) and m["resolved"]
    silent = {f"n{i}": _network(rates, 10, rng) for i in range(2)}  # no response time: no such measure
    assert not any(k.startswith("response_time_s") for k in compare_groups(slow, silent, resamples=500)["measures"])


def _ensemble_report(path: Path, trials: list[TrialResult], networks: list[str], walking: str | None = None) -> Path:
    """A report of the ensemble of ``networks`` (``xbg policy --checkpoint A B ...``)."""
    report = json.loads(_write(path, trials, networks[0]).read_text())
    spec = {"ensemble_checkpoints": [{"path": n, "sha256": "0" * 64} for n in networks[1:]]}
    write_json_atomic(path / "eval_report.json", {**report, "config": {"policy_spec": spec, "walking_checkpoint": walking}})
    return path / "eval_report.json"


def test_each_ensemble_is_paired_with_its_own_networks(tmp_path: Path) -> None:
    from xbg.evaluate.runs import compare_ensembles, format_ensembles

    # Three ensembles of two; each network succeeds k of 4 in every interactive behaviour.
    plan = {("a0", "a1"): (1, 3, 4), ("b0", "b1"): (2, 2, 3), ("c0", "c1"): (0, 2, 3)}  # (net, net, ensemble)
    for (x, y), (kx, ky, ke) in plan.items():
        for name, k in ((x, kx), (y, ky)):
            _write(tmp_path / "alone" / name, _trials({b: k for b in INTERACTIVE}), name)
        _ensemble_report(tmp_path / "mean" / x, _trials({b: ke for b in INTERACTIVE}), [x, y])
    result = compare_ensembles(load_runs([tmp_path / "alone"]), load_runs([tmp_path / "mean"]), resamples=2000)
    gains = [0.5, 0.25, 0.5]  # 4/4 - (1/4 + 3/4)/2, 3/4 - 2/4, 3/4 - (0 + 2/4)/2
    assert [r["gain"] for r in result["ensembles"]] == pytest.approx(gains)
    assert result["ensembles"][0]["networks"] == ["a0", "a1"] and result["n"] == 3 and result["shared"] == []
    half = T_975_DF2 * 0.25 / math.sqrt(3) / math.sqrt(3)  # the gains' SD is 0.25 / sqrt(3)
    g = result["gain"]
    assert g["mean"] == pytest.approx(5 / 12) and g["t95"] == pytest.approx([5 / 12 - half, 5 / 12 + half]) and g["resolved"]
    assert result["behaviours"]["handwave"] == {"ensembles": [10, 12], "networks": [pytest.approx(5.0), 12]}  # 2 + 2 + 1
    text = format_ensembles(result)
    assert "over 3 ensembles: +41.7 points" in text and ": resolved" in text


def test_an_ensemble_no_better_than_its_networks_is_not_resolved() -> None:
    import numpy as np

    from xbg.evaluate.runs import compare_ensembles

    rng = np.random.default_rng(6)
    rates = {b: 0.6 for b in INTERACTIVE}
    networks = {f"n{i}": _network(rates, 10, rng) for i in range(8)}
    ensembles = {f"n{2 * i} + n{2 * i + 1}": _network(rates, 10, rng) for i in range(4)}
    g = compare_ensembles(networks, ensembles, resamples=2000)["gain"]
    assert not g["resolved"] and g["t95"][0] < 0 < g["t95"][1]


def test_ensembles_refuse_what_cannot_be_paired(tmp_path: Path) -> None:
    import numpy as np

    from xbg.evaluate.runs import compare_ensembles, format_ensembles

    rng = np.random.default_rng(7)
    rates = {b: 0.5 for b in INTERACTIVE}
    nets = {n: _network(rates, 5, rng) for n in ("a", "b", "c")}
    with pytest.raises(DataError, match="averages c, evaluated alone in none"):
        compare_ensembles({"a": nets["a"]}, {"a + c": nets["a"], "a + b": nets["a"]})
    with pytest.raises(DataError, match="is one network, not an ensemble"):
        compare_ensembles(nets, {"a": nets["a"]})
    with pytest.raises(DataError, match="at least 2 ensembles"):
        compare_ensembles(nets, {"a + b": _network(rates, 5, rng)})
    with pytest.raises(DataError, match="b was evaluated on other trials"):
        compare_ensembles({**nets, "b": _network(rates, 4, rng)}, {"a + b": _network(rates, 5, rng)})
    # A network in two ensembles: said, since the two are then not independent samples.
    shared = compare_ensembles(nets, {"a + b": _network(rates, 5, rng), "a + c": _network(rates, 5, rng)}, resamples=200)
    assert shared["shared"] == ["a"] and "not independent samples" in format_ensembles(shared)


def test_an_ensemble_with_a_walking_network_pairs_with_its_networks_under_the_same(tmp_path: Path) -> None:
    from xbg.evaluate.runs import compare_ensembles, ensemble_networks

    assert ensemble_networks("a + b + walking w/epoch_4") == (["a", "b"], " + walking w/epoch_4")
    assert ensemble_networks("a + b") == (["a", "b"], "")
    trials = _trials({b: 2 for b in INTERACTIVE})
    for name in ("a", "b", "c", "d"):
        report = json.loads(_write(tmp_path / "alone" / name, trials, name).read_text())
        write_json_atomic(tmp_path / "alone" / name / "eval_report.json", {**report, "config": {"walking_checkpoint": "w"}})
    _ensemble_report(tmp_path / "mean" / "ab", _trials({b: 3 for b in INTERACTIVE}), ["a", "b"], walking="w")
    _ensemble_report(tmp_path / "mean" / "cd", _trials({b: 4 for b in INTERACTIVE}), ["c", "d"], walking="w")
    result = compare_ensembles(load_runs([tmp_path / "alone"]), load_runs([tmp_path / "mean"]), resamples=200)
    assert [r["networks"] for r in result["ensembles"]] == [["a + walking w", "b + walking w"], ["c + walking w", "d + walking w"]]
    assert [r["gain"] for r in result["ensembles"]] == pytest.approx([0.25, 0.5])


def test_eval_runs_ensembles_prints_the_paired_gain(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for x, y, ke in (("a0", "a1", 4), ("b0", "b1", 3)):
        for name in (x, y):
            _write(tmp_path / "alone" / name, _trials({b: 2 for b in INTERACTIVE}), name)
        _ensemble_report(tmp_path / "mean" / x, _trials({b: ke for b in INTERACTIVE}), [x, y])
    argv = ["eval-runs", str(tmp_path / "alone"), "--ensembles", str(tmp_path / "mean"), "--out", str(tmp_path / "e.json")]
    assert main(argv) == 0
    assert "over 2 ensembles: +37.5 points of mean success against their own networks (87.5 vs 50.0 %)" in capsys.readouterr().out
    assert json.loads((tmp_path / "e.json").read_text())["gain"]["mean"] == pytest.approx(0.375)
    assert main(["eval-runs", str(tmp_path / "alone"), "--ensembles", str(tmp_path / "mean"), "--against", str(tmp_path / "alone")]) == 2
    assert main(["eval-runs", str(tmp_path / "mean"), "--ensembles", str(tmp_path / "mean")]) == 1  # its networks are not there
    assert "evaluated alone in none" in capsys.readouterr().err
