"""Several trainings at once, each in its own process with a share of the CPU threads.

Small networks use two cores badly: on the demo's data, its network and its walking network
(2 epochs each) took 499 s one after the other on two threads and 335 s side by side on one
thread each (1.49x; ``benchmarks/train_concurrent.py``). A training's result depends on its
thread count (float rounding), not on what runs beside it: each equals the same config
trained alone on that many threads (tested).

Each training is a plain "spawn" process, and the parent waits on the processes' sentinels:
a process that raises sends its traceback, and one that is killed (the OOM killer's SIGKILL)
is seen by its exit code within one poll (tested). ``ProcessPoolExecutor`` did not always
notice a killed worker, and the run hung.
"""

from __future__ import annotations

import multiprocessing
import threading
import traceback
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from xbg.spec.process import die_with_parent
from xbg.train.config import TrainConfig

POLL_S = 2.0
"""How often the progress bar counts the epochs written [s]."""


def _train_on(config: TrainConfig, threads: int, overwrite: bool, errors: Connection) -> None:
    """A training process: train, or send the traceback and exit with code 1."""
    die_with_parent()
    try:
        import torch

        from xbg.train.loop import train

        torch.set_num_threads(threads)
        train(config, overwrite=overwrite)
    except BaseException:  # noqa: BLE001 - sent to the parent, which raises it naming the run
        errors.send(traceback.format_exc())
        raise SystemExit(1) from None


def epochs_done(configs: list[TrainConfig]) -> int:
    """Epoch checkpoints written so far, over every run directory."""
    return sum(len(list(Path(c.out).glob("epoch_*/checkpoint.json"))) for c in configs)


@dataclass
class _Running:
    """One training process and the read end of its error pipe (None once it is closed)."""

    index: int
    process: Any
    errors: Connection | None
    error: str | None = None


def train_concurrently(configs: list[TrainConfig], *, workers: int, progress: bool = True,
                       overwrite: bool = False) -> list[Path]:
    """Train every config, ``workers`` at a time ("spawn" processes, each with the parent's
    torch threads divided among them, at least one); returns the run directories in order.
    One config, or ``workers`` = 1, trains in this process as ``xbg.train.loop.train`` does
    (``overwrite`` as there).

    Fails fast, as ``torchrun`` does: when one training raises or its process dies, the others
    are stopped (their epochs written are kept; ``xbg train --resume`` continues one) and
    ``TrainingError`` names the failed run with its traceback or exit code."""
    import torch
    from tqdm import tqdm

    from xbg.train.loop import TrainingError, train

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(configs) <= 1:
        return [train(c, overwrite=overwrite) for c in configs]
    n = min(workers, len(configs))
    threads = max(1, torch.get_num_threads() // n)
    ctx = multiprocessing.get_context("spawn")
    # Each process's own bar would overwrite the others' line: one bar here counts epochs. A
    # thread lock: tqdm's default multiprocessing lock leaks a semaphore with "spawn" processes.
    tqdm.set_lock(threading.RLock())
    bar = tqdm(total=sum(c.epochs for c in configs), initial=epochs_done(configs), unit="epoch",
               desc=f"training {len(configs)} networks, {n} at a time on {threads} thread{'s' * (threads > 1)} each",
               disable=not progress)  # fmt: skip
    waiting, running = list(range(len(configs))), list[_Running]()
    failure: str | None = None
    try:
        while (waiting or running) and failure is None:
            while waiting and len(running) < n:
                index = waiting.pop(0)
                receive, send = ctx.Pipe(duplex=False)
                process = ctx.Process(target=_train_on, args=(replace(configs[index], progress=False), threads, overwrite, send),
                                      name=f"xbg-train-{index}")  # fmt: skip
                process.start()
                send.close()  # the child holds its own end
                running.append(_Running(index, process, receive))
            pipes = [r.errors for r in running if r.errors is not None]
            ready = wait([r.process.sentinel for r in running] + pipes, timeout=POLL_S)
            bar.update(epochs_done(configs) - bar.n)
            for run in list(running):
                if run.errors is not None and run.errors in ready:
                    # Read before the exit: a traceback longer than the pipe's buffer blocks the child.
                    try:
                        run.error = run.errors.recv()
                    except EOFError:  # the child ended without an error
                        pass
                    run.errors.close()
                    run.errors = None
                if run.process.sentinel in ready:
                    run.process.join()
                    running.remove(run)
                    if run.process.exitcode != 0 and failure is None:
                        why = run.error or f"its process exited with code {run.process.exitcode} (killed, or out of memory?)"
                        failure = f"training into {configs[run.index].out} failed: {why}"
    finally:
        bar.close()
        for run in running:  # after a failure or an interrupt: stop the others
            run.process.terminate()
            run.process.join()
    if failure is not None:
        stopped = [configs[r.index].out for r in running]
        raise TrainingError(failure + (f"\nstopped: {', '.join(map(str, stopped))}" if stopped else "")
                            + "\nthe epochs written are kept")  # fmt: skip
    return [Path(c.out) for c in configs]
