"""Several trainings at once, each in its own process with a share of the CPU threads.

Small networks use two cores badly: on the demo's data, its network and its walking network
(2 epochs each) took 499 s one after the other on two threads and 335 s side by side on one
thread each (1.49x; ``benchmarks/train_concurrent.py``). A training's result depends on its
thread count (float rounding), not on what runs beside it: each equals the same config
trained alone on that many threads (tested).
"""

from __future__ import annotations

import multiprocessing
import threading
from concurrent.futures import FIRST_EXCEPTION, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path

from xbg.train.config import TrainConfig

POLL_S = 2.0
"""How often the progress bar counts the epochs written [s]."""


def _train_on(config: TrainConfig, threads: int) -> Path:
    import torch

    from xbg.train.loop import train

    torch.set_num_threads(threads)
    return train(config)


def epochs_done(configs: list[TrainConfig]) -> int:
    """Epoch checkpoints written so far, over every run directory."""
    return sum(len(list(Path(c.out).glob("epoch_*/checkpoint.json"))) for c in configs)


def train_concurrently(configs: list[TrainConfig], *, workers: int, progress: bool = True) -> list[Path]:
    """Train every config, ``workers`` at a time ("spawn" processes, each with the parent's
    torch threads divided among them, at least one); returns the run directories in order.
    One config, or ``workers`` = 1, trains in this process as ``xbg.train.loop.train`` does."""
    import torch
    from tqdm import tqdm

    from xbg.train.loop import TrainingError, train

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(configs) <= 1:
        return [train(c) for c in configs]
    n = min(workers, len(configs))
    threads = max(1, torch.get_num_threads() // n)
    # Each process's own bar would overwrite the others' line: one bar here counts epochs. A
    # thread lock: tqdm's default multiprocessing lock leaks a semaphore with "spawn" processes.
    tqdm.set_lock(threading.RLock())
    bar = tqdm(total=sum(c.epochs for c in configs), initial=epochs_done(configs), unit="epoch",
               desc=f"training {len(configs)} networks, {n} at a time on {threads} thread{'s' * (threads > 1)} each",
               disable=not progress)  # fmt: skip
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures: list[Future[Path]] = [pool.submit(_train_on, replace(c, progress=False), threads) for c in configs]
        while True:
            done, running = wait(futures, timeout=POLL_S, return_when=FIRST_EXCEPTION)
            bar.update(epochs_done(configs) - bar.n)
            if not running or any(f.exception() is not None for f in done):
                break
        bar.close()
        failed = [(c, f.exception()) for c, f in zip(configs, futures, strict=True) if f.done() and f.exception()]
        if failed:
            for future in futures:
                future.cancel()  # those not started; the running ones finish and keep their epochs
            config, error = failed[0]
            why = " (a training process was killed, or ran out of memory?)" if isinstance(error, BrokenProcessPool) else ""
            raise TrainingError(f"training into {config.out} failed{why}: {error!r}; the epochs written are kept") from error
        return [f.result() for f in futures]
