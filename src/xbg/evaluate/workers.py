"""Closed-loop trials in worker processes: ``evaluate_policy``'s trials, in its order, N at a time.

Each worker is a "spawn" process (its own EGL context, as generation's workers) that builds
its simulator and then its policy once, from picklable factories, then takes trials from a
shared queue and sends each scored ``TrialResult`` back. A trial depends only on its scene
seed (``drive`` resets the simulator and the policy first), so the results equal one process's
(tested, on the real simulator too). A worker that raises or dies stops the evaluation with
an error naming it; nothing is reported from a part of the trials.
"""

from __future__ import annotations

import multiprocessing
import queue
import threading
import traceback
from collections.abc import Callable
from typing import Any

from xbg.evaluate.rollout import EvalConfig, PolicyFactory, Simulation, run_trial, trial_seeds
from xbg.evaluate.trial import TrialResult
from xbg.runtime.gate_config import GateConfig
from xbg.spec.errors import XbgError
from xbg.spec.process import die_with_parent

POLL_S = 1.0
"""How often the parent, waiting for a result, checks that its workers are alive [s]."""


class WorkerError(XbgError):
    """An evaluation worker raised, or exited before its trials were done."""


def _work(worker: int, make_sim: Callable[[], Simulation], make_policy: PolicyFactory, gate: GateConfig,
          config: EvalConfig, threads: int | None, tasks: Any, results: Any) -> None:
    """A worker's life: build, then run trials until the ``None`` that ends its share."""
    die_with_parent()
    try:
        if threads is not None:
            import torch

            torch.set_num_threads(threads)
        sim = make_sim()
        policy = make_policy(sim)
        while (task := tasks.get()) is not None:
            index, behaviour, seed = task
            results.put(("trial", index, run_trial(sim, policy, behaviour=behaviour, seed=seed, config=config, gate=gate)))
    except BaseException:  # noqa: BLE001 - sent to the parent, which raises it with the worker's name
        results.put(("error", worker, traceback.format_exc()))


def evaluate_in_workers(make_sim: Callable[[], Simulation], make_policy: PolicyFactory, config: EvalConfig, *,
                        gate: GateConfig, workers: int, threads: int | None = 1,
                        progress: bool = True) -> list[TrialResult]:
    """The trials of ``evaluate_policy(sim := make_sim(), make_policy(sim), config, gate=gate)``
    run by ``workers`` processes, each with ``threads`` torch threads (None: torch's default),
    in the same order."""
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    jobs = trial_seeds(config)
    ctx = multiprocessing.get_context("spawn")
    tasks, results = ctx.Queue(), ctx.Queue()
    n = min(workers, len(jobs))
    for index, (behaviour, seed) in enumerate(jobs):
        tasks.put((index, behaviour, seed))
    for _ in range(n):
        tasks.put(None)
    procs = [ctx.Process(target=_work, args=(k, make_sim, make_policy, gate, config, threads, tasks, results), daemon=True)
             for k in range(n)]  # fmt: skip
    done: dict[int, TrialResult] = {}
    # A thread lock: tqdm's default multiprocessing lock leaks a semaphore with "spawn" processes.
    tqdm.set_lock(threading.RLock())
    bar = tqdm(total=len(jobs), desc=f"eval ({n} workers)", unit="trial", disable=not progress)
    try:
        for p in procs:
            p.start()
        ended_polls = 0
        while len(done) < len(jobs):
            try:
                kind, index, payload = results.get(timeout=POLL_S)
            except queue.Empty:
                # A result can still be in the pipe when its worker has just exited: one more poll.
                ended_polls = ended_polls + 1 if _check_alive(procs) else 0
                if ended_polls > 1:
                    raise WorkerError(f"every evaluation worker ended but only {len(done)} of {len(jobs)} "
                                      "trials came back") from None
                continue
            if kind == "error":
                raise WorkerError(f"evaluation worker {index} failed; {len(done)} of {len(jobs)} trials were done "
                                  f"and none is reported:\n{payload}")
            done[index] = payload
            bar.set_postfix_str(f"{payload.behaviour} {payload.reason}")
            bar.update()
    finally:
        bar.close()
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    return [done[i] for i in range(len(jobs))]


def _check_alive(procs: list[Any]) -> bool:
    """Raise if a worker died (killed, out of memory); True when every worker has ended."""
    dead = [(k, p.exitcode) for k, p in enumerate(procs) if p.exitcode not in (None, 0)]
    if dead:
        k, code = dead[0]
        raise WorkerError(f"evaluation worker {k} exited with code {code} (killed, or out of memory?); "
                          "none of its trials is reported")
    return all(p.exitcode == 0 for p in procs)
