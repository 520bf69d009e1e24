"""Batches of headless approaches, run on Dask (``dask.distributed``) or in this process.

A :class:`Job` is one approach: a :class:`rfid_eval.evaluate.Scenario`, a tag position and a
seed. Its result depends on these three only (the evaluator draws every random stream from the
seed), so a batch gives the same results in this process, on a local pool of any size or on
any Dask cluster, whatever the order the runs finish in. :func:`run_batch` returns them in job
order.

Where a batch runs:

- ``client``: a ``distributed.Client`` the caller owns (kept open; for many batches in a row,
  :func:`batch_client` opens one and closes it after);
- ``scheduler``: the address of a running Dask scheduler (``tcp://host:port``); its workers
  must import the same rfid_eval (same sources, same numpy);
- else ``workers``: 1 runs in this process, without Dask; more start a ``LocalCluster`` of
  that many single-threaded worker processes, bound to 127.0.0.1, without a dashboard, for
  this batch only (default: one per core this process may use).

Every worker builds an :class:`rfid_eval.evaluate.Evaluator` once per scenario and keeps it
(:func:`run_one`); the scenarios reach each worker once per batch (scattered), the jobs travel
as (scenario index, target, seed) in chunks of a few runs.

A run that raises stops the batch with :class:`RunFailed`: which run (index, label, target,
seed) and the worker's exception and traceback; a worker process that dies (the cluster
retries its runs elsewhere first) is reported the same way, for the chunk it was running.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
import contextlib
from dataclasses import dataclass
import logging
import math
import os
import sys
import time
import traceback
from typing import Any, TextIO, TYPE_CHECKING

from rfid_eval.evaluate import Evaluator, RunResult, Scenario

if TYPE_CHECKING:
    from distributed import Client

#: ``progress``: None (a bar when stderr is a terminal and the batch has 20 runs or more),
#: True (always: a bar on a terminal, a line every few seconds otherwise), False (never), or a
#: callable given (done, total) after every chunk.
ProgressArg = bool | Callable[[int, int], None] | None


@dataclass(frozen=True)
class Job:
    """One approach: the scenario, the tag (world frame, m) and the run's seed.

    ``label`` names the run for people (e.g. the strategy), in progress and error messages.
    """

    scenario: Scenario
    target: tuple[float, float]
    seed: int
    label: str = ''

    def describe(self, index: int) -> str:
        name = f' ({self.label})' if self.label else ''
        x, y = self.target
        return f'run {index}{name}, target ({x:.3f}, {y:.3f}) m, seed {self.seed}'


class RunFailed(RuntimeError):
    """A run of a batch failed: ``index`` and ``job`` say which, ``error`` what it raised
    (``ExceptionType: message``), ``details`` the worker's traceback."""

    def __init__(self, index: int, job: Job, error: str, details: str = '') -> None:
        super().__init__(f'{job.describe(index)} failed: {error}'
                         + (f'\n{details.rstrip()}' if details else ''))
        self.index = index
        self.job = job
        self.error = error
        self.details = details


# -- on a worker (or in this process) ------------------------------------------------------

#: Evaluators of the scenarios a process has run, most recent last (each holds a codebook of
#: a few MB: a long sweep keeps only the latest).
_EVALUATORS: OrderedDict[Scenario, Evaluator] = OrderedDict()
EVALUATOR_CACHE = 32


def run_one(scenario: Scenario, target: tuple[float, float], seed: int) -> RunResult:
    """One approach, without its per-window log (an evaluator is kept per scenario)."""
    ev = _EVALUATORS.get(scenario)
    if ev is None:
        ev = _EVALUATORS[scenario] = Evaluator(scenario)
        while len(_EVALUATORS) > EVALUATOR_CACHE:
            _EVALUATORS.popitem(last=False)
    else:
        _EVALUATORS.move_to_end(scenario)
    r = ev.run(target, seed)
    r.log = []
    return r


@dataclass(frozen=True)
class _Failure:
    """What a chunk returns when one of its runs raised (exceptions of any type pickle badly:
    the text travels, not the object)."""

    index: int
    error: str
    details: str


_Item = tuple[int, int, tuple[float, float], int]   # job index, scenario index, target, seed


def _run_chunk(scenarios: Sequence[Scenario], items: Sequence[_Item]
               ) -> list[tuple[int, RunResult]] | _Failure:
    out = []
    for index, k, target, seed in items:
        try:
            out.append((index, run_one(scenarios[k], target, seed)))
        except Exception as err:   # any failure of a run is reported, with the run
            return _Failure(index, f'{type(err).__name__}: {err}', traceback.format_exc())
    return out


# -- the caller's side ---------------------------------------------------------------------

def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:   # not Linux
        return max(1, os.cpu_count() or 1)


class ProgressLine:
    """Progress of a batch on a stream (stderr): a bar redrawn in place on a terminal, else a
    line every ``every`` seconds (and the first and the last); with the rate since this
    object was made (start-up included) and the time left."""

    def __init__(self, unit: str = 'runs', stream: TextIO | None = None,
                 every: float = 10.0) -> None:
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._t0 = time.monotonic()
        self._last: float | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        final = done >= total
        if not final and self._last is not None and \
                now - self._last < (0.2 if self.tty else self.every):
            return
        self._last = now
        elapsed = now - self._t0
        text = f'{done}/{total} {self.unit}, {elapsed:.0f} s'
        if elapsed > 0 and done > 0:
            rate = done / elapsed
            text += f', {rate:.1f}/s' + ('' if final else
                                          f', about {(total - done) / rate:.0f} s left')
        if self.tty:
            k = int(30 * done / max(total, 1))
            self.stream.write(f'\r[{"#" * k}{"." * (30 - k)}] {text}\033[K'
                              + ('\n' if final else ''))
        else:
            self.stream.write(text + '\n')
        self.stream.flush()


def _progress_of(progress: ProgressArg, total: int) -> Callable[[int, int], None] | None:
    if callable(progress):
        return progress
    if progress is None:
        return ProgressLine() if total >= 20 and sys.stderr.isatty() else None
    return ProgressLine() if progress else None


def local_cluster_kwargs(workers: int) -> dict[str, Any]:
    """The LocalCluster of a batch: processes of one thread (the runs are Python-bound: the
    GIL would serialise threads), every port on 127.0.0.1 and chosen by the system, no
    dashboard (the scheduler's HTTP server, health and metrics only, still listens: on
    127.0.0.1, not on 8787, which another cluster may hold). The workers log only CRITICAL:
    on a loaded machine a heartbeat racing the cluster's shutdown logs a traceback at ERROR
    after every batch, and what a batch must hear of (a run that raised, a worker lost)
    reaches it as an exception, not through the logs."""
    return {'n_workers': workers, 'threads_per_worker': 1, 'processes': True,
            'host': '127.0.0.1', 'scheduler_port': 0, 'dashboard_address': None,
            'scheduler_kwargs': {'dashboard_address': '127.0.0.1:0'},
            'silence_logs': logging.CRITICAL}


#: Worker settings of the batches' LocalCluster. A nanny starts its worker with
#: MALLOC_TRIM_THRESHOLD_=65536, and setting it also fixes glibc's mmap threshold at 128 KiB:
#: every larger numpy array of a run (the fused localizer's grids) is then mapped and zeroed
#: anew. Measured in one process, 20 approaches: 1.7 million page faults, 2.35 s in the kernel
#: and 3.2 s in user code, against 25 faults, 0.03 s and 2.8 s unset; on a LocalCluster of 2,
#: 50 approaches took 23 s of CPU time against 11 s. Unset, glibc keeps its adaptive
#: thresholds. The statistical profiler (each worker thread sampled every 10 ms) feeds a
#: dashboard a batch has not got. The workers of another cluster (``scheduler``) want the same:
#: ``distributed: nanny: pre-spawn-environ: MALLOC_TRIM_THRESHOLD_: null`` in the Dask
#: configuration (a YAML file) of the machines that start them, or ``dask worker --no-nanny``.
WORKER_CONFIG: dict[str, Any] = {
    'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_': None,
    'distributed.worker.profile.enabled': False,
}


@contextlib.contextmanager
def batch_client(scheduler: str | None = None, workers: int | None = None,
                 connect_timeout: float = 30.0) -> Iterator[Client]:
    """A Dask client for batches: connected to ``scheduler``, or on a LocalCluster of
    ``workers`` processes (default: one per core) started here; closed (and the cluster
    stopped) on exit."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout=connect_timeout) as client:
            client.wait_for_workers(1, timeout=connect_timeout)
            yield client
        return
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ValueError(f'workers must be >= 1, got {n}')
    with dask.config.set(WORKER_CONFIG), \
            LocalCluster(**local_cluster_kwargs(n)) as cluster, Client(cluster) as client:
        yield client


def chunk_size(jobs: int, workers: int) -> int:
    """Runs per task: a few, so that the per-task cost (some ms) stays small against runs of
    about 0.1 s, while 16 or more tasks per worker keep the last ones short."""
    return max(1, min(8, math.ceil(jobs / (16 * max(1, workers)))))


def run_batch(jobs: Sequence[Job], *, client: Client | None = None,
              scheduler: str | None = None, workers: int | None = None,
              progress: ProgressArg = None, timeout: float | None = None
              ) -> list[RunResult]:
    """Run every job; the results in job order, the same wherever they ran.

    ``client``, ``scheduler``, ``workers``: where (see the module docstring); ``progress``:
    see :data:`ProgressArg`; ``timeout``: seconds the whole batch may take on Dask
    (TimeoutError naming the runs not done), None for no bound. Raises :class:`RunFailed`
    for the first run found failing (the others are cancelled).
    """
    if client is not None and scheduler is not None:
        raise ValueError('give a client or a scheduler address, not both')
    if workers is not None and workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    jobs = list(jobs)
    report = _progress_of(progress, len(jobs))
    scenarios: list[Scenario] = []
    index_of: dict[Scenario, int] = {}
    items: list[_Item] = []
    for i, job in enumerate(jobs):
        k = index_of.get(job.scenario)
        if k is None:
            k = index_of[job.scenario] = len(scenarios)
            scenarios.append(job.scenario)
        items.append((i, k, (float(job.target[0]), float(job.target[1])), int(job.seed)))
    out: list[RunResult | None] = [None] * len(jobs)
    if not jobs:
        return []
    if client is None and scheduler is None and (workers or default_workers()) == 1:
        _run_here(jobs, scenarios, items, out, report)
    elif client is not None:
        _run_on(client, jobs, scenarios, items, out, report, timeout)
    else:
        with batch_client(scheduler, workers) as own:
            _run_on(own, jobs, scenarios, items, out, report, timeout)
    return out  # type: ignore[return-value]  # every slot is filled, or we raised


def _fail(jobs: Sequence[Job], f: _Failure) -> RunFailed:
    return RunFailed(f.index, jobs[f.index], f.error, f.details)


def _run_here(jobs, scenarios, items, out, report) -> None:
    for done, item in enumerate(items, 1):
        r = _run_chunk(scenarios, [item])
        if isinstance(r, _Failure):
            raise _fail(jobs, r)
        out[item[0]] = r[0][1]
        if report:
            report(done, len(items))


def _run_on(client: Client, jobs, scenarios, items, out, report, timeout) -> None:
    from distributed import as_completed

    nworkers = max(1, sum(client.nthreads().values()))
    size = chunk_size(len(items), nworkers)
    chunks = [items[i:i + size] for i in range(0, len(items), size)]
    # Once to every worker: a scenario holding a model object would otherwise arrive as a new
    # object with every chunk, miss the worker's evaluator cache and build its codebook again.
    [shared] = client.scatter([scenarios], broadcast=True, hash=False)
    futures = [client.submit(_run_chunk, shared, chunk, pure=False) for chunk in chunks]
    chunk_of = {f.key: c for f, c in zip(futures, chunks, strict=True)}
    done = 0
    try:
        for future in as_completed(futures, timeout=timeout):
            try:
                r = future.result()
            except Exception as err:   # a worker died (KilledWorker), a run did not unpickle
                chunk = chunk_of[future.key]
                first = chunk[0][0]
                raise RunFailed(first, jobs[first],
                                f'{type(err).__name__}: {err} (the chunk of runs '
                                f'{first} to {chunk[-1][0]})') from err
            if isinstance(r, _Failure):
                raise _fail(jobs, r)
            for index, result in r:
                out[index] = result
            done += len(r)
            if report:
                report(done, len(items))
    except TimeoutError as err:
        left = [i for i, r in enumerate(out) if r is None]
        raise TimeoutError(f'{len(left)} of {len(items)} runs not done after {timeout} s '
                           f'(first: {jobs[left[0]].describe(left[0])})') from err
    finally:
        client.cancel(futures + [shared])
