"""Every sub-command refuses bad arguments in one line and exit 2, before it runs: a corpus
generated from the parser itself (each numeric flag with values outside its range or not a
number, each choice flag with an unknown choice, an unknown flag), never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from xbg.cli.main import build_parser, main
from xbg.cli.arguments import IMAGE_SIZE_PX, device, real, whole

NOT_NUMBERS = ("abc", "", "1,5", "0x10", "nan", "inf", "-inf", "1e999", "1_0_x")


def _leaves(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every (sub-command path, parser) that runs something."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return [(path, parser)]
    return [leaf for name, child in subs[0].choices.items() for leaf in _leaves(child, (*path, name))]


def _needed(parser: argparse.ArgumentParser) -> list[str]:
    """Placeholder values for the positional arguments and required flags."""
    out: list[str] = []
    for a in parser._actions:
        if not a.option_strings and not isinstance(a, argparse._SubParsersAction) and a.nargs != 0:
            out.append("placeholder")
        elif a.option_strings and a.required:
            out += [a.option_strings[0], "placeholder"]
    return out


def _bad_values(kind: object) -> list[str]:
    name = getattr(kind, "__name__", "")
    if name == "whole number":
        lo = kind("0") if _accepts(kind, "0") else 1  # type: ignore[operator]
        return ["-1", "1.5", "-1000000", *(["0"] if lo == 1 else []), *NOT_NUMBERS]
    if name == "number":
        return ["-1", "-0.5", "1e300", *NOT_NUMBERS]
    if name == "name list":
        return ["foo", "handwave,foo", ",", "Handwave"]
    if name == "device":
        return ["gpu", "cuda:x", "cuda", "cuda:99", "", "CPU"]
    if name == "address":
        return ["localhost", "localhost:", ":5555", "localhost:0", "localhost:65536", "localhost:http"]
    return []


def _accepts(kind: object, text: str) -> bool:
    try:
        kind(text)  # type: ignore[operator]
        return True
    except argparse.ArgumentTypeError:
        return False


def corpus() -> list[list[str]]:
    cases: list[list[str]] = []
    for path, parser in _leaves(build_parser()):
        base = [*path, *_needed(parser)]
        cases.append([*base, "--no-such-flag"])
        for a in parser._actions:
            if not a.option_strings or a.nargs == 0:
                continue
            flag = a.option_strings[0]
            if a.choices is not None:
                cases.append([*base, flag, "no-such-choice"])
            for value in _bad_values(a.type):
                if a.type is not None and _accepts(a.type, value):
                    continue  # in range for this flag (e.g. 1e300 as an upper-unbounded duration)
                cases.append([*base, f"{flag}={value}"])
    return cases


CORPUS = corpus()


def test_the_corpus_covers_every_subcommand_and_is_large() -> None:
    commands = {case[0] for case in CORPUS}
    assert commands == {"ingest", "export", "inspect", "sim", "train", "backbone", "model", "weights", "augment-preview", "policy",
                        "eval", "eval-runs", "view", "run", "serve", "demo"}  # fmt: skip
    assert len(CORPUS) >= 500


@pytest.mark.parametrize("argv", CORPUS, ids=lambda argv: " ".join(argv)[:80])
def test_a_bad_invocation_is_one_line_and_exit_2(argv: list[str]) -> None:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), pytest.raises(SystemExit) as done:
        main(argv)
    lines = err.getvalue().strip().splitlines()
    assert done.value.code == 2, (argv, err.getvalue())
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in err.getvalue(), (argv, err.getvalue())


def test_numbers_name_the_range_they_refuse() -> None:
    size = whole(*IMAGE_SIZE_PX)
    with pytest.raises(argparse.ArgumentTypeError, match="100000 is outside 16..1024"):
        size("100000")
    assert size("96") == 96
    with pytest.raises(argparse.ArgumentTypeError, match=r"-1 is outside \(0, inf\)"):
        real(0.0, above=True)("-1")
    with pytest.raises(argparse.ArgumentTypeError, match="outside"):
        real(0.0, 1.0)("nan")


def test_a_cuda_device_on_a_cpu_build_is_refused_before_anything_runs() -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(argparse.ArgumentTypeError, match="cuda: a CPU build of torch on this machine; use --device cpu"
                       if torch.version.cuda is None else "no CUDA device visible"):  # fmt: skip
        device("cuda")
    assert device("cpu") == "cpu" and device("auto") == "auto"


def test_xbg_run_refuses_a_negative_duration_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["run", "--policy", "p.json", "--duration-s", "-1"])
    assert done.value.code == 2
    assert capsys.readouterr().err.strip() == ("xbg run: error: argument --duration-s: -1 is outside (0, inf) "
                                               "(see xbg run --help)")  # fmt: skip
