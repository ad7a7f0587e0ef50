"""Fixture: one torch thread for batch-1 inference of tiny nets (OpenMP threads spin-wait
badly when four test runs share two cores; measured 2 ms vs 900 ms per frame)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
