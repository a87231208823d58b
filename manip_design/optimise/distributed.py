"""Brute force on a Dask cluster (dask.distributed): the grid's design ranges as tasks.

What parallelises, and what does not:

- Brute force (Algorithm 1) splits the grid's flat index into ranges of about
  `task_evaluations` (design, point) pairs. Each task runs the serial brute force over its
  range, with the same grid kernel, and returns its best design, its min_J and its
  evaluation count; the client keeps the best, ties to the lowest index, so the result
  equals the serial run's to the bit (design, value, ties, evaluations), in whatever order
  the tasks finish. Tasks are pure functions of their range: a task whose worker is lost
  is run again elsewhere by Dask and returns the same answer.
- Culling (Algorithm 2) stays serial. After its first row sweep, which column is evaluated
  next and which columns survive depend on every value computed before; distributing its
  row sweeps (a few ms each on the report's grid, under a second on the largest) would
  cost more in task latency than it saves, and the column-by-column loop cannot be split.
  Nelder-Mead and the epigraph method are sequential too.

The cluster is an embedded LocalCluster (worker processes on this machine, bound to the
loopback interface only) or an existing scheduler given by its address. Workers of an
existing cluster need manip_design installed, the same version as the client.
"""

from __future__ import annotations

from concurrent.futures import CancelledError
import contextlib
from dataclasses import dataclass, replace
import importlib
import logging
import math
import queue
import re
import signal
import threading
import time
from typing import Any, Iterator

import numpy as np

from .brute import brute_force, design_values, grid_search_result, search_matrix
from .grid import DesignGrid
from .matrix import JMatrix
from .results import (GridSearch, ignore_progress, Method, never_stop, OptimisationResult,
                      Phase, Progress, ProgressCallback, ranked, shortlist_size, StopRequest)
from ..criteria.criterion import criterion_sites
from ..errors import ClusterError, ParameterError
from ..model.params import ModelParams
from ..validation import positive_number, whole_number

# (design, point) pairs per task: a fraction of a second of work, so that the load
# balances and a stop or a lost worker costs little.
DEFAULT_TASK_EVALUATIONS = 4_000_000
# At least this many tasks per worker, where the grid has the designs for them.
TASKS_PER_WORKER = 4
# How long to wait for a scheduler, and for its first worker, by default (s).
DEFAULT_CONNECT_TIMEOUT_S = 10.0
MAX_CONNECT_TIMEOUT_S = 600.0
# Embedded clusters of more workers than this make no sense on one machine.
MAX_LOCAL_WORKERS = 256
# How often a run asks should_stop() while its tasks run (s).
POLL_INTERVAL_S = 0.05
# glibc's malloc in the workers of a local cluster: keep freed memory for the next block
# instead of returning it to the system (Dask's default trims at 64 KiB, which fixes the mmap
# threshold at 128 KiB); a task allocates and frees the same few MB over and over, and
# faulting them in again cost a third of its time. The workers of another cluster gain from
# the same environment variables.
WORKER_MALLOC = {'MALLOC_MMAP_THRESHOLD_': 1 << 26, 'MALLOC_TRIM_THRESHOLD_': 1 << 28}
_ADDRESS = re.compile(r'^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$')


@dataclass(frozen=True)
class ClusterSpec:
    """Where brute force runs its tasks.

    Attributes
    ----------
    workers : int
        Start an embedded LocalCluster of this many single-threaded worker processes,
        listening on 127.0.0.1 only; 0 when `scheduler` is given.
    scheduler : str
        Address of the scheduler of a running cluster, 'tcp://HOST:PORT'; '' when
        `workers` is given.
    connect_timeout_s : float
        How long to wait for the scheduler and for its first worker (s).
    task_evaluations : int
        (design, point) pairs per task, about.
    """

    workers: int = 0
    scheduler: str = ''
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
    task_evaluations: int = DEFAULT_TASK_EVALUATIONS

    def __post_init__(self) -> None:
        workers = whole_number('workers', self.workers)
        scheduler = self.scheduler
        if not isinstance(scheduler, str):
            raise ParameterError(f'the scheduler address must be a string, got {scheduler!r}')
        if (workers > 0) == bool(scheduler):
            raise ParameterError('give either a number of workers (at least 1) or a '
                                 'scheduler address, not both')
        if workers > MAX_LOCAL_WORKERS:
            raise ParameterError(f'at most {MAX_LOCAL_WORKERS} local workers, got {workers}')
        if scheduler:
            scheduler = scheduler_address(scheduler)
        timeout = positive_number('connect timeout', self.connect_timeout_s)
        if timeout > MAX_CONNECT_TIMEOUT_S:
            raise ParameterError(f'the connect timeout must be at most '
                                 f'{MAX_CONNECT_TIMEOUT_S:g} s, got {timeout:g}')
        object.__setattr__(self, 'workers', workers)
        object.__setattr__(self, 'scheduler', scheduler)
        object.__setattr__(self, 'connect_timeout_s', timeout)
        object.__setattr__(self, 'task_evaluations',
                           whole_number('task_evaluations', self.task_evaluations, minimum=1))


def scheduler_address(text: str) -> str:
    """Return a scheduler address 'tcp://HOST:PORT' ('HOST:PORT' means tcp); else raise."""
    address = text.strip()
    if '://' not in address:
        address = 'tcp://' + address
    match = _ADDRESS.match(address)
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise ParameterError(f'not a scheduler address: {text!r} (expected tcp://HOST:PORT)')
    return address


class SweepCluster:
    """A client of a Dask cluster for grid sweeps; use as a context manager or close().

    Parameters
    ----------
    spec : ClusterSpec

    Raises
    ------
    ClusterError
        If dask.distributed is not installed, the local cluster cannot start, or the
        scheduler cannot be reached, or shows no worker, within the spec's timeout.
    """

    def __init__(self, spec: ClusterSpec) -> None:
        try:
            import distributed
        except ImportError:
            raise ClusterError('dask.distributed is not installed: pip install '
                               '"manip_design[distributed]"') from None
        self.spec = spec
        self._cluster = None
        self._distributed = distributed
        if spec.workers:
            self.client = self._start_local(spec)
        else:
            self.client = self._connect(spec)
        self.description = (f'{spec.workers} local Dask workers' if spec.workers
                            else f'the Dask cluster at {spec.scheduler}')
        self._prepare_workers()

    def _prepare_workers(self) -> None:
        # Import the kernel on every worker now, not in the first task of a timed run; a
        # worker of another cluster without manip_design installed fails here.
        try:
            self.client.run(importlib.import_module, __name__)
        except ImportError as error:
            self.close()
            raise ClusterError(f'the workers of {self.description} cannot import '
                               f'manip_design: {error}') from None

    @property
    def address(self) -> str:
        """The scheduler's address, 'tcp://HOST:PORT'."""
        return self.client.scheduler.address

    def _start_local(self, spec: ClusterSpec) -> Any:
        import dask
        distributed = self._distributed
        environ = {f'distributed.nanny.pre-spawn-environ.{name}': value
                   for name, value in WORKER_MALLOC.items()}
        try:
            # Loopback only, the dashboard off: nothing of it is reachable from elsewhere.
            with dask.config.set(environ), _ctrl_c_ignored():
                self._cluster = distributed.LocalCluster(
                    n_workers=spec.workers, threads_per_worker=1, processes=True,
                    host='127.0.0.1', dashboard_address=None,
                    scheduler_kwargs={'dashboard_address': '127.0.0.1:0'},
                    silence_logs=logging.ERROR)
            return distributed.Client(self._cluster, set_as_default=False,
                                      timeout=spec.connect_timeout_s)
        except (OSError, RuntimeError) as error:
            self.close()
            raise ClusterError(f'cannot start a local Dask cluster of {spec.workers} '
                               f'workers: {error}') from None

    def _connect(self, spec: ClusterSpec) -> Any:
        distributed, address = self._distributed, spec.scheduler
        try:
            client = distributed.Client(address, timeout=spec.connect_timeout_s,
                                        set_as_default=False)
        except OSError:  # TimeoutError is one
            raise ClusterError(f'cannot reach the Dask scheduler at {address} within '
                               f'{spec.connect_timeout_s:g} s') from None
        try:
            client.wait_for_workers(1, timeout=spec.connect_timeout_s)
        except OSError:
            client.close()
            raise ClusterError(f'the Dask scheduler at {address} has no worker after '
                               f'{spec.connect_timeout_s:g} s') from None
        return client

    @property
    def workers(self) -> int:
        """Number of workers the scheduler knows now."""
        return len(self.client.scheduler_info(n_workers=-1)['workers'])

    def brute_force(self, grid: DesignGrid, params: ModelParams, chunk_evaluations: int,
                    on_progress: ProgressCallback | None = None,
                    should_stop: StopRequest | None = None,
                    top: int = 1) -> OptimisationResult:
        """Run Algorithm 1 on `grid` with its tasks on the cluster.

        Parameters
        ----------
        grid : DesignGrid
        params : ModelParams
        chunk_evaluations : int
            Pairs per vectorised call inside a task (as for the serial brute force).
        on_progress : callable(Progress), optional
            Called as tasks complete.
        should_stop : callable() -> bool, optional
            Asked every POLL_INTERVAL_S; on True the tasks not yet done are cancelled and
            the best design of the tasks done so far is returned.
        top : int
            How many of the best designs to return (each task returns its own shortlist;
            the client merges them in brute force's order).

        Returns
        -------
        OptimisationResult
            The serial run's result (design, min_J, evaluations, shortlist), but for
            `seconds`.

        Raises
        ------
        ClusterError
            If the cluster fails during the run (the connection is lost, or tasks keep
            losing their workers).
        """
        started = time.perf_counter()
        search = self.search(grid, params, chunk_evaluations, on_progress, should_stop, top)
        result = grid_search_result(Method.BRUTE, grid, params, search,
                                    time.perf_counter() - started)
        return replace(result, message=f'{result.message} on {self.description}')

    def search(self, grid: DesignGrid, params: ModelParams, chunk_evaluations: int,
               on_progress: ProgressCallback | None = None,
               should_stop: StopRequest | None = None, top: int = 1) -> GridSearch:
        """Return the GridSearch of brute force over `grid` (see `brute_force`)."""
        on_progress = on_progress or ignore_progress
        should_stop = should_stop or never_stop
        top = shortlist_size(top)
        # The criterion's points: the workspace grid, or a task path's samples.
        n_points = len(criterion_sites(params.criterion))
        best = GridSearch(grid.center_index, -math.inf, 0, cancelled=False)
        if should_stop():
            return replace(best, cancelled=True)
        ranges = self.ranges(grid.size, n_points)
        tasks = [(grid, params, start, stop, chunk_evaluations, top) for start, stop in ranges]
        done = 0
        for found in self.task_results(search_designs, tasks, should_stop):
            done += 1
            best = _better(best, found, top)
            on_progress(Progress(Phase.BRUTE_FORCE, best.evaluations,
                                 tuple(grid.optimised_values(best.index).tolist()),
                                 best.min_J))
        return replace(best, cancelled=done < len(tasks))

    def ranges(self, n_designs: int, n_points: int) -> list[tuple[int, int]]:
        """Return the design ranges of the tasks over a grid of `n_designs` (task_ranges)."""
        return task_ranges(n_designs, n_points, self.spec.task_evaluations,
                           max(1, self.workers))

    def task_results(self, function: Any, tasks: list[tuple[Any, ...]],
                     should_stop: StopRequest) -> Iterator[Any]:
        """Yield function(*arguments) of every task as it completes, in any order.

        Asks should_stop() every POLL_INTERVAL_S; on True it returns early, the tasks not yet
        done cancelled (so do they when the caller stops iterating). A task is a pure function
        of its arguments: one whose worker is lost is run again elsewhere.

        Raises
        ------
        ClusterError
            If the cluster fails during the run.
        """
        finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
        pending = set()
        for arguments in tasks:
            future = self.client.submit(function, *arguments, pure=False)
            future.add_done_callback(finished.put)
            pending.add(future)
        try:
            while pending:
                if should_stop():
                    return
                try:
                    future = finished.get(timeout=POLL_INTERVAL_S)
                except queue.Empty:
                    continue
                pending.discard(future)
                yield self._result(future)
        finally:
            if pending:
                self.client.cancel(list(pending))

    def _result(self, future: Any) -> Any:
        try:
            return future.result()
        except self._distributed.scheduler.KilledWorker as error:
            raise ClusterError(f'a task kept losing its workers: {error}') from None
        except (OSError, CancelledError) as error:
            raise ClusterError(f'lost the Dask cluster during the run: {error}') from None

    def close(self) -> None:
        """Disconnect; shut an embedded cluster down."""
        client = getattr(self, 'client', None)
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self) -> SweepCluster:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


@contextlib.contextmanager
def _ctrl_c_ignored() -> Iterator[None]:
    """Start processes that ignore SIGINT, as they inherit it from here.

    In a terminal, Ctrl-C reaches the whole process group; the client itself stops the run
    and closes the cluster.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def task_ranges(n_designs: int, n_points: int, task_evaluations: int,
                workers: int) -> list[tuple[int, int]]:
    """Return the design ranges [(start, stop), ...] of the tasks over a grid, in order."""
    n_tasks = max(math.ceil(n_designs * n_points / task_evaluations),
                  min(n_designs, TASKS_PER_WORKER * workers))
    bounds = np.linspace(0, n_designs, min(n_tasks, n_designs) + 1).round().astype(int)
    return list(zip(bounds[:-1].tolist(), bounds[1:].tolist()))


def search_designs(grid: DesignGrid, params: ModelParams, start: int, stop: int,
                   chunk_evaluations: int, top: int = 1) -> GridSearch:
    """Run the serial brute force over designs start .. stop - 1 of `grid` (one task).

    Returns
    -------
    GridSearch
        Its index and shortlist hold the grid's flat indices.
    """
    search = brute_force(_DesignRange(search_matrix(grid, params), start, stop),
                         chunk_evaluations, top=top)
    return replace(search, index=search.index + start, shortlist=tuple(
        (index + start, value) for index, value in search.shortlist))


def _better(best: GridSearch, found: GridSearch, top: int = 1) -> GridSearch:
    """Return the GridSearch of both: the larger min_J, then the lower index; counts add.

    The shortlists merge in the same order, the `top` best of both kept.
    """
    evaluations = best.evaluations + found.evaluations
    entries = best.shortlist + found.shortlist
    if not entries:
        return replace(best, evaluations=evaluations)
    indices, values = ranked(np.array([index for index, _ in entries], dtype=np.int64),
                             np.array([value for _, value in entries]), top)
    shortlist = tuple(zip(indices.tolist(), values.tolist()))
    return replace(best, index=shortlist[0][0], min_J=shortlist[0][1],
                   evaluations=evaluations, shortlist=shortlist)


@dataclass(frozen=True)
class _DesignRange:
    """Designs start .. stop - 1 of a grid's J matrix, as a J matrix of their own."""

    matrix: JMatrix
    start: int
    stop: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.stop - self.start, self.matrix.shape[1])

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        return self.matrix.values(np.asarray(design_index) + self.start, point_index)

    def design_values(self, design_index: np.ndarray) -> np.ndarray:
        return design_values(self.matrix, np.asarray(design_index) + self.start,
                             np.arange(self.matrix.shape[1]))

    def design(self, design_index: int) -> tuple[float, ...]:
        return self.matrix.design(design_index + self.start)
