"""Computing camera visibilities in parallel: a process pool or a Dask cluster.

Rendering is what a new camera costs, and cameras are independent, so the
optimizer hands each batch of unseen cameras to workers. A worker builds its own
:class:`~drake_occl.evaluation.visibility_renderer.VisibilityRenderer` once, from a bundle of
the scenario file and every file it references (scenario_bundle: a Dask worker
may see neither our working directory nor the scenario's folder) and the run's
pose positions, and returns packed bit sets, so results are
identical to computing in the main process. A worker process that dies (one
segfaulted under VTK in some 15,000 cameras rendered here) costs the chunks of its
batch not handed back yet being rendered again by new workers, not the run.
Ctrl-C is the main process's alone: a worker process starts with SIGINT blocked
and then ignores it (the terminal sends it to every process of the group, and one
interrupted while its interpreter starts prints a "Fatal Python error"), and the
workers of a batch given up are terminated.
"""

import contextlib
import hashlib
import multiprocessing.context
import os
import signal
import sys
import threading
import typing
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from drake_occl.common.errors import InputError
from drake_occl.parallel.scenario_bundle import ScenarioBundle, bundle_loaded_scenario

if typing.TYPE_CHECKING:
    from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
    from drake_occl.evaluation.visibility_library import ComputeMany

# A worker process's state, set by the pool's initializer (_pool_init) or built on
# a Dask worker's first task: module globals on purpose, since a process pool
# hands its initializer's arguments to the worker process only, and a function
# run there finds them nowhere else. The main process never writes them.
# In a worker: (bundle digest, voxel size, positions digest) -> renderer.
_RENDERERS: dict[tuple, typing.Any] = {}
_POOL_SPEC = None  # in a pool's worker: the spec (bundle, voxel size, positions)
# A batch whose workers die is rendered again by new ones this many times at most.
POOL_RESTARTS = 3


def _renderer(spec):
    bundle, voxel_size, positions = spec
    key = (bundle.digest, voxel_size, hashlib.sha1(positions.tobytes()).hexdigest())
    if key not in _RENDERERS:
        from drake_occl.evaluation.visibility_renderer import VisibilityRenderer
        # The main process checked the voxel budget already.
        scenario = bundle.load(voxel_size=voxel_size, max_voxels=None)
        _RENDERERS[key] = VisibilityRenderer(scenario, positions)
    return _RENDERERS[key]


def _pool_init(spec):
    global _POOL_SPEC
    _POOL_SPEC = spec
    # Started with SIGINT blocked (_WorkerProcess): ignored from here on, and one that
    # came while the worker started is dropped. The main process handles Ctrl-C.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    # The pool has a process per core: Mesa's software rasterizer (llvmpipe) in each
    # would start a thread per core too, and the oversubscribed cores render slower
    # (tools/bench_optimize.py). A value the user set stands.
    os.environ.setdefault("LP_NUM_THREADS", "1")
    # So would numba's parallel loops (a camera's voxel projection): a loop waits for its
    # last thread, and on a core another worker holds that is a time slice. The spawned
    # process imported numba already (the main module comes first), so the variable
    # would come too late: the threads are set here, where the user set none.
    if "NUMBA_NUM_THREADS" not in os.environ:
        import numba
        numba.set_num_threads(1)


def _pool_compute(cameras):
    return _renderer(_POOL_SPEC).compute_many(cameras)


def _dask_compute(cameras, spec):
    return _renderer(spec).compute_many(cameras)


class _WorkerProcess(multiprocessing.context.SpawnProcess):
    """A spawned process that starts with SIGINT blocked (a signal mask is inherited
    across exec: multiprocessing starts its resource tracker so), so that a Ctrl-C
    sent to the process group while its interpreter starts does nothing there. In the
    main process the Ctrl-C is held until the child is started and handed its
    arguments (raised halfway, it would leave the child reading a cut-off pickle)."""

    def start(self) -> None:
        held: list[int] = []
        main = threading.current_thread() is threading.main_thread()
        handler = signal.signal(signal.SIGINT, lambda number, _: held.append(number)) \
            if main else None
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            super().start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # one sent meanwhile comes now
            if main:
                signal.signal(signal.SIGINT, handler)
        if held:
            raise KeyboardInterrupt


class _WorkerContext(multiprocessing.context.SpawnContext):
    """The spawn start method with _WorkerProcess, each process it made kept
    (``started``: a pool does not record one whose start Ctrl-C ended)."""

    def __init__(self) -> None:
        super().__init__()
        self.started: list[_WorkerProcess] = []

    def Process(self, *args, **kwargs) -> _WorkerProcess:  # type: ignore[override]
        process = _WorkerProcess(*args, **kwargs)
        self.started.append(process)
        return process

    def terminate(self) -> None:
        """Terminates the processes that are still running, and waits for them."""
        running = [process for process in self.started if process.is_alive()]
        for process in running:
            process.terminate()
        for process in running:
            process.join()


def _chunks(cameras: list, workers: int, size: int) -> list[list]:
    """The cameras in consecutive chunks of at most ``size`` (chunk_cameras), of
    len(cameras) / workers rounded up when that is less: a worker renders a chunk
    together (VisibilityRenderer.compute_many), and the library hands cameras over
    in render order, so a chunk is neighbours."""
    size = max(1, min(size, -(-len(cameras) // max(1, workers))))
    return [cameras[k:k + size] for k in range(0, len(cameras), size)]


class VisibilityWorkers:
    """``compute_many`` for a VisibilityLibrary, in ``workers`` processes or on Dask.

    ``positions``: (P, num_positions) float64, the evaluator's pose list;
    ``chunk``: the most cameras a worker renders and sends back together
    (VisibilityRenderer.chunk_cameras; None: RENDER_CHUNK). With one worker and no Dask address,
    ``compute_many`` is None: compute in process.
    """

    def __init__(self, bundle: ScenarioBundle, voxel_size: float | None, positions: np.ndarray,
                 workers: int = 1, dask_address: str | None = None,
                 chunk: int | None = None) -> None:
        """``bundle``: the ScenarioBundle of the run's scenario."""
        from drake_occl.evaluation.visibility_renderer import RENDER_CHUNK
        self.spec = (bundle, voxel_size, np.ascontiguousarray(positions))
        self.pool = self.client = None
        self._context = _WorkerContext()
        self._batch_open = False  # a batch's last chunk is not back yet
        self.workers, self.chunk = workers, chunk or RENDER_CHUNK
        if dask_address:
            self.client = _connect_dask(dask_address)
            self._spec_future = self.client.scatter([self.spec], broadcast=True)[0]
        elif workers > 1:
            self.pool = self._start_pool()

    def _start_pool(self):
        return ProcessPoolExecutor(self.workers, mp_context=self._context,
                                   initializer=_pool_init, initargs=(self.spec,))

    @property
    def compute_many(self) -> "ComputeMany | None":
        if self.client is not None:
            return self._compute_dask
        if self.pool is not None:
            return self._compute_pool
        return None

    def _compute_pool(self, cameras):
        """Yields the cameras' visibilities in order, chunk by chunk as the workers
        finish them; chunks not handed over yet when a worker dies are rendered
        again by new workers."""
        if self.pool is None:  # a bound method kept past close() or a batch given up
            raise RuntimeError("the render workers are closed, or were given up after they "
                               "died on an earlier batch: start new VisibilityWorkers")
        chunks, done = _chunks(cameras, self.workers, self.chunk), 0
        self._batch_open = bool(chunks)
        for restart in range(POOL_RESTARTS + 1):
            try:
                for visibilities in self.pool.map(_pool_compute, chunks[done:]):
                    done += 1
                    self._batch_open = done < len(chunks)
                    yield from visibilities
                return
            except BrokenProcessPool:
                self.pool.shutdown(wait=True, cancel_futures=True)
                if restart == POOL_RESTARTS:
                    self.pool = None
                    raise RuntimeError(f"render workers died {POOL_RESTARTS + 1} times on one "
                                       f"batch of {len(cameras)} cameras") from None
                print(f"a render worker died; {self.workers} new workers render the "
                      f"{len(chunks) - done} chunks of the batch not done yet again",
                      file=sys.stderr)
                self.pool = self._start_pool()

    def _compute_dask(self, cameras):
        """Yields the cameras' visibilities in order, chunk by chunk."""
        workers = len(self.client.scheduler_info()["workers"])
        futures = self.client.map(_dask_compute, _chunks(cameras, workers, self.chunk),
                                  spec=self._spec_future, pure=False)
        while futures:  # each chunk's sets let go on the cluster once handed over
            yield from futures.pop(0).result()

    def close(self) -> None:
        """Lets the workers go: they finish and exit, or, where a batch was given up
        before its last chunk came back (Ctrl-C, an error), they are terminated: what
        they render is not wanted, and they ignore Ctrl-C."""
        if self.pool is not None:
            if self._batch_open:
                self._context.terminate()
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None
        if self.client is not None:
            self.client.close()
            self.client = None


def available_processors() -> int:
    """The processors this process may run on (its CPU affinity where known)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def rendering_workers(evaluator: "LayoutEvaluator", workers: int) -> Iterator[None]:
    """While the block runs, ``evaluator`` (a LayoutEvaluator) renders new cameras
    in ``workers`` processes, as the optimizer does; with one, in this process."""
    if workers == 1:
        yield
        return
    scenario = evaluator.scenario
    pool = VisibilityWorkers(bundle_loaded_scenario(scenario), scenario.workspace.voxel_size,
                             evaluator.positions(), workers,
                             chunk=evaluator.renderer.chunk_cameras)
    evaluator.compute_with(pool.compute_many)
    try:
        yield
    finally:
        evaluator.compute_with(None)
        pool.close()


def _connect_dask(address):
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("VisibilityWorkers", "dask_address", "needs dask.distributed (pip install "
                         "'drake-occl[dask]')") from None
    try:
        return Client(address, timeout=10)
    except Exception as error:  # OSError, TimeoutError, ValueError by address form
        raise InputError("VisibilityWorkers", "dask_address", f"cannot reach the Dask "
                         f"scheduler at '{address}': {type(error).__name__}") from None
