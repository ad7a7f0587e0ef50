"""Command-line argument types, validated in one place: argparse ``type=`` callables that
refuse a value outside its range in argparse's own one-line error (exit 2), before a command
runs. A wrong number must never reach a loop or an allocation (an image size of 0 divided by
zero; one of 100000 made an ingest worker allocate about 11 GB), nor a device the torch build
lacks reach the first ``.to(device)`` (a CUDA device on a CPU build ended in a traceback)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence

IMAGE_SIZE_PX = (16, 1024)
"""The image sizes a camera stream, a dataset or a network may have [px]."""


def whole(lo: int = 0, hi: int | None = None) -> Callable[[str], int]:
    """An integer in ``[lo, hi]`` (``hi`` None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} is outside {lo}..{'' if hi is None else hi}")
        return value

    parse.__name__ = "whole number"  # what argparse names in its messages
    return parse


def real(lo: float, hi: float = math.inf, *, above: bool = False, below: bool = False) -> Callable[[str], float]:
    """A finite number in ``[lo, hi]``; ``above``/``below`` exclude the bound itself."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        inside = (value > lo if above else value >= lo) and (value < hi if below else value <= hi)
        if not math.isfinite(value) or not inside:
            span = f"{'(' if above else '['}{lo:g}, {hi:g}{')' if below or math.isinf(hi) else ']'}"
            raise argparse.ArgumentTypeError(f"{text} is outside {span}")
        return value

    parse.__name__ = "number"
    return parse


COUNT = whole(1)
"""At least one: episodes, trials, workers, threads, epochs, steps."""
NONNEGATIVE = whole(0)
"""Zero or more: seeds, rounds, optional counts that 0 turns off."""
IMAGE_SIZE = whole(*IMAGE_SIZE_PX)
FRACTION = real(0.0, 1.0)
POSITIVE = real(0.0, above=True)
"""Greater than zero: durations, rates, learning rates, weights."""


def name_list(known: Sequence[str]) -> Callable[[str], tuple[str, ...]]:
    """A comma list of names from ``known``, or "all" (every one of them)."""

    def parse(text: str) -> tuple[str, ...]:
        if text == "all":
            return tuple(known)
        names = tuple(n.strip() for n in text.split(",") if n.strip())
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise argparse.ArgumentTypeError(f"unknown {', '.join(map(repr, unknown)) or 'empty list'}; "
                                             f"known: all, {', '.join(known)}")  # fmt: skip
        return names

    parse.__name__ = "name list"
    return parse


def address(text: str) -> str:
    """``HOST:PORT`` with a port in 1-65535."""
    from xbg.remote.protocol import parse_address

    try:
        parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def device(text: str) -> str:
    """A torch device this machine has: "cpu", "cuda" or "cuda:N" ("auto" where a command
    takes it: the GPU if there is one)."""
    if text == "auto" or text == "cpu":
        return text
    kind, _, index = text.partition(":")
    if kind != "cuda" or (index and not index.isdigit()):
        raise argparse.ArgumentTypeError(f"expected cpu, cuda or cuda:N, got {text!r}")
    import torch

    if not torch.cuda.is_available():
        build = "a CPU build of torch" if torch.version.cuda is None else "no CUDA device visible"
        raise argparse.ArgumentTypeError(f"{text}: {build} on this machine; use --device cpu")
    if index and int(index) >= torch.cuda.device_count():
        raise argparse.ArgumentTypeError(f"{text}: only {torch.cuda.device_count()} CUDA device(s)")
    return text


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose refusals are one line on stderr (exit 2), naming the
    command's ``--help`` instead of printing the whole usage."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_depth_model_argument(p: argparse.ArgumentParser, *, of_network: bool = False, unrecorded: str = "exact") -> None:
    """``--depth-model {exact,realsense}``: the head camera's depth (``xbg.sim.depth_model``);
    ``of_network``: where a network drives, its default is the one it was trained on (None),
    and ``unrecorded`` says what a network that records none gets."""
    from xbg.spec.depth import DEFAULT_DEPTH_MODEL, DEPTH_MODELS

    default = f"the network's demonstrations' ({unrecorded} when it records none)" if of_network else DEFAULT_DEPTH_MODEL
    p.add_argument("--depth-model", choices=DEPTH_MODELS, default=None if of_network else DEFAULT_DEPTH_MODEL,
                   help="the head camera's depth: exact (as rendered) or realsense (a D450's noise, growing with the square "
                        f"of the distance, and its holes); default {default}")  # fmt: skip


__all__ = ["COUNT", "FRACTION", "IMAGE_SIZE", "IMAGE_SIZE_PX", "NONNEGATIVE", "OneLineParser", "POSITIVE", "add_depth_model_argument", "device",
           "name_list", "real", "whole"]
