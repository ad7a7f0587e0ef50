"""Shared fixtures: tiny generated data only, nothing fetched.

Tiny tensors run fastest on one thread: with two OpenMP threads on a shared 2-core machine
the per-op barriers dominate (measured: 17 ms vs 280 ms for one tiny training step).
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
