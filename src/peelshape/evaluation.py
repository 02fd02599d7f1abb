"""Runners: where the peels of a batch run (serial, a process pool, a Dask cluster).

A runner has one method, ``map(fn, items) -> list`` (results in the order of ``items``), and
``close()``; every runner is a context manager. ``fn`` must be a module-level function and the
items small picklable values: the peel problems ship :func:`peelshape.problems.peel.peel_design`
with one :class:`~peelshape.problems.peel.PeelJob` per design, never the problem itself.

One thread per peel. A peel is a sequential Newton path; the parallelism is across designs, so
every worker (and a serial run) limits BLAS / OpenMP / numba to one thread: otherwise two
workers on two cores would each start a thread pool and fight over the cores. Environment
variables (:data:`THREAD_VARIABLES`) act only on libraries loaded after they are set: the
process pool therefore spawns its workers with them in the environment (``spawn`` start
method) and the Dask nannies set them before spawning (``distributed.nanny.pre-spawn-environ``);
in addition every worker, and the serial runner around each ``map``, applies
``threadpoolctl.threadpool_limits(1)``. peelshape's compiled kernels are serial (no numba
``parallel``), so numba's thread pool is never started: ``NUMBA_NUM_THREADS`` is set only in
fresh workers, never toggled in a running process (numba refuses a change once its threading
layer is up). The same seed gives bit-identical results with every runner
(tests/test_evaluation.py).

This module imports nothing from the rest of peelshape, and Dask only when a
:class:`DaskRunner` is made.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

__all__ = [
    "THREAD_VARIABLES",
    "limit_threads",
    "single_thread_environ",
    "Runner",
    "SerialRunner",
    "ProcessRunner",
    "DaskRunner",
    "make_runner",
    "cpu_cores",
    "max_local_workers",
    "OversubscriptionWarning",
    "one_thread_plugin",
    "worker_initialised",
]

#: Environment variables that size the thread pools of OpenMP, OpenBLAS and MKL (set while
#: peeling) and numba (set in new workers only).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
WORKER_VARIABLES = THREAD_VARIABLES + ("NUMBA_NUM_THREADS",)

_ONE_THREAD = {name: "1" for name in THREAD_VARIABLES}


@contextlib.contextmanager
def single_thread_environ():
    """Set :data:`THREAD_VARIABLES` to 1 in ``os.environ``; restore them on exit.

    Affects libraries loaded afterwards and child processes started meanwhile.
    """
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update(_ONE_THREAD)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _threadpool_limits():
    """``threadpoolctl.threadpool_limits(1)`` (a context manager), or None without it."""
    try:
        import threadpoolctl
    except ImportError:
        return None
    return threadpoolctl.threadpool_limits(limits=1)


@contextlib.contextmanager
def limit_threads():
    """One thread for BLAS / OpenMP inside the block (the serial runner's setting).

    Sets :data:`THREAD_VARIABLES` (for libraries loaded inside the block) and applies
    ``threadpoolctl`` limits (for BLAS / OpenMP already loaded); restored on exit.
    """
    limits = _threadpool_limits()
    with single_thread_environ():
        try:
            yield
        finally:
            if limits is not None:
                limits.unregister()


#: threadpoolctl limits applied in a worker process, kept alive for the process lifetime.
_WORKER_LIMITS = []


#: Seconds between two looks of a pool worker at its parent.
PARENT_POLL_S = 0.5


def _exit_with_parent(parent_pid, interval=PARENT_POLL_S):
    """Daemon thread of a pool worker: exit the process as soon as its parent is gone.

    A parent killed with SIGKILL cannot stop its pool; an orphan is re-parented (to init or
    a subreaper), so ``os.getppid()`` changes, and the worker ends itself (``os._exit``: no
    clean-up that could wait on the dead parent).
    """
    import threading

    def watch():
        while os.getppid() == parent_pid:
            threading.Event().wait(interval)
        os._exit(1)

    threading.Thread(target=watch, name="peelshape-parent-watch", daemon=True).start()


def _init_worker(parent_pid=None, sensitivities=True):
    """Initializer of every worker process: one thread for BLAS / OpenMP / numba, for good,
    and the numba kernels loaded (:func:`peelshape.simulate.warm_kernels`: the cost of a
    value-and-gradient evaluation, measured in the workers, leaves the first call out).

    In a pool worker (``parent_pid`` given) also: exit when the parent dies
    (:func:`_exit_with_parent`), and ignore SIGINT and SIGTERM, which the parent handles (a
    Ctrl-C or a batch system's SIGTERM reaches the whole process group; the parent stops the
    run, keeps its checkpoint and closes the pool).
    """
    os.environ.update({name: "1" for name in WORKER_VARIABLES})
    limits = _threadpool_limits()
    if limits is not None:
        _WORKER_LIMITS.append(limits)
    if parent_pid is not None:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        _exit_with_parent(parent_pid)
    from peelshape.simulate import warm_kernels

    warm_kernels(sensitivities)


def worker_initialised():
    """Whether :func:`_init_worker` ran in this process (for checks on the workers)."""
    return bool(_WORKER_LIMITS) and all(os.environ.get(n) == "1" for n in WORKER_VARIABLES)


#: Name of the worker plugin a :class:`DaskRunner` registers (one per scheduler).
WORKER_PLUGIN_NAME = "peelshape-one-thread"


def one_thread_plugin():
    """A :class:`distributed.WorkerPlugin` that runs :func:`_init_worker` on every worker.

    Registered with ``client.register_plugin``, it runs on the workers already connected and
    on every worker that joins later (a SLURM / PBS cluster's workers start as their batch
    jobs do, after the client has connected). The class is made here so that this module
    imports Dask only when a Dask runner is made; it travels to the workers by value
    (cloudpickle) and calls :func:`_init_worker` by reference.
    """
    from distributed import WorkerPlugin

    class OneThreadPlugin(WorkerPlugin):
        name = WORKER_PLUGIN_NAME
        idempotent = True

        def setup(self, worker):
            _init_worker()

    return OneThreadPlugin()


class Runner:
    """Base of the runners: ``map``, ``close`` and the context-manager protocol."""

    #: Number of designs evaluated at the same time.
    n_workers = 1

    def map(self, fn, items):
        """``[fn(item) for item in items]``, in order.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function of one argument.
        items : iterable

        Returns
        -------
        list
        """
        raise NotImplementedError

    def close(self):
        """Release workers, pools or clients (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _started(i):
    """A no-op task (:meth:`ProcessRunner.start`)."""
    return i


def _refuse_pickle(self):
    raise TypeError(f"{type(self).__name__} cannot be pickled: attach it to the problem in the "
                    "process that runs the optimisation (problem.attach_runner)")


class SerialRunner(Runner):
    """Evaluate in this process, one item after the other, with :func:`limit_threads`."""

    def map(self, fn, items):
        with limit_threads():
            return [fn(item) for item in items]

    def __repr__(self):
        return "SerialRunner()"


class OversubscriptionWarning(UserWarning):
    """More worker processes than CPU cores: peels share cores (no faster, more memory)."""


def cpu_cores():
    """CPU cores this process may run on (its affinity where the OS tells, else the count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


#: Local worker processes per CPU core at most: more only share the cores (no faster) while
#: each holds its own interpreter and peel in memory.
MAX_WORKERS_PER_CORE = 2


def max_local_workers():
    """The most worker processes a runner starts on this machine
    (:data:`MAX_WORKERS_PER_CORE` per CPU core)."""
    return MAX_WORKERS_PER_CORE * cpu_cores()


def check_workers(name, value, local=False):
    """``value`` as a worker count (an integer >= 1; ``local``: at most
    :func:`max_local_workers`), else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if local and value > max_local_workers():
        raise ValueError(f"{name} must be at most {max_local_workers()} ({MAX_WORKERS_PER_CORE} "
                         f"per CPU core, this machine gives {cpu_cores()}: more processes "
                         f"only share the cores, each with a peel in memory), got {value!r}")
    return value


def _warn_oversubscribed(n_workers):
    cores = cpu_cores()
    if n_workers > cores:
        warnings.warn(f"{n_workers} workers on {cores} CPU cores: they share the cores, no "
                      f"faster than {cores} workers and with more memory",
                      OversubscriptionWarning, stacklevel=3)


class ProcessRunner(Runner):
    """A :class:`concurrent.futures.ProcessPoolExecutor` of ``n_workers`` processes.

    Workers are started with the ``spawn`` method (a fresh interpreter: no state forked from
    a parent that may run threads, and the one-thread environment takes effect before numpy
    loads BLAS), lazily on the first ``map``, which sets :data:`THREAD_VARIABLES` while it
    submits; each worker runs :func:`_init_worker` first, which also makes it exit when this
    process dies (even by SIGKILL) and leave SIGINT / SIGTERM to this process. Scripts that
    use it need the usual ``if __name__ == "__main__":`` guard.

    Parameters
    ----------
    n_workers : int
        Worker processes (>= 1, at most :func:`max_local_workers`).
    warm_sensitivities : bool
        Whether the workers load the sensitivity kernels too before their first peel (a run
        that asks for gradients; else they compile on first use).
    """

    def __init__(self, n_workers=2, warm_sensitivities=True):
        self.n_workers = check_workers("n_workers", n_workers, local=True)
        _warn_oversubscribed(self.n_workers)
        self._pool = ProcessPoolExecutor(
            max_workers=self.n_workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker, initargs=(os.getpid(), bool(warm_sensitivities)))

    def start(self):
        """Start every worker now (each loads the kernels), so that a run's first timed batch
        does not include it; returns the runner."""
        self.map(_started, range(self.n_workers))
        return self

    def map(self, fn, items):
        if self._pool is None:
            raise RuntimeError("the ProcessRunner is closed")
        # workers are spawned on demand inside submit: they inherit this environment
        with single_thread_environ():
            futures = [self._pool.submit(fn, item) for item in items]
        try:
            return [f.result() for f in futures]
        except BaseException as exc:
            for f in futures:
                f.cancel()
            if isinstance(exc, KeyboardInterrupt):
                self._stop_workers()
            raise

    def _stop_workers(self):
        """End the workers at once (Ctrl-C or SIGTERM in this process: they ignore both, and a
        long peel would otherwise run to its end before the pool closes); the batch's results
        are not wanted, the run's checkpoint is its last generation's."""
        for p in list(getattr(self._pool, "_processes", {}).values()):
            try:
                p.terminate()
            except (OSError, AttributeError):
                pass

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    __getstate__ = _refuse_pickle

    def __repr__(self):
        return f"ProcessRunner(n_workers={self.n_workers})"


class DaskRunner(Runner):
    """Evaluate on a Dask cluster through a :class:`distributed.Client`.

    With ``address=None`` a :class:`distributed.LocalCluster` of ``n_workers`` single-threaded
    worker processes is started (and closed by :meth:`close`); otherwise the runner connects to
    the running scheduler at ``address`` (and only closes its client).

    On a SLURM cluster, dask-jobqueue starts the workers as batch jobs::

        from dask_jobqueue import SLURMCluster
        cluster = SLURMCluster(
            cores=1, processes=1, memory="2GB", walltime="12:00:00",
            job_script_prologue=["export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 "
                                 "MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1"])
        cluster.scale(jobs=32)           # 32 single-core workers
        runner = DaskRunner(address=cluster.scheduler_address)

    (``cluster.scheduler_address`` is a string such as ``"tcp://10.0.0.5:8786"``; the same
    string works as ``make_runner(dask="tcp://10.0.0.5:8786")`` or the CLI's ``--dask``
    option; docs/studies.md has the whole recipe.) Without dask-jobqueue, start
    ``dask scheduler --scheduler-file sched.json`` in one job step and
    ``dask worker --scheduler-file sched.json --nthreads 1 --nworkers 1`` in each of the others
    (srun), then read the address from ``sched.json``. The workers must be able to import
    peelshape (same environment). Every worker, connected already or joining later, runs the
    one-thread initializer (:func:`_init_worker`) through a worker plugin
    (:func:`one_thread_plugin`, registered with ``client.register_plugin``).

    ``n_workers`` is the number of workers seen: the largest count of connected workers at any
    :meth:`map` (or at connection, before the first), so a run on a cluster that grows records
    the workers it got, not 1.

    Parameters
    ----------
    address : str or None
        Scheduler address; None: a local cluster.
    n_workers : int
        Workers of the local cluster (ignored with an address).
    connect_timeout : float
        Seconds to wait for the scheduler at ``address``.

    Raises
    ------
    ConnectionError
        If no scheduler answers at ``address`` within ``connect_timeout``.
    """

    def __init__(self, address=None, n_workers=2, connect_timeout=5.0):
        from distributed import Client

        self.address = address
        self._cluster = None
        if address is None:
            import dask
            from distributed import LocalCluster

            _warn_oversubscribed(check_workers("n_workers", n_workers, local=True))
            environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
            environ.update({name: "1" for name in WORKER_VARIABLES})
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
                self._cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            if not isinstance(address, str) or not address:
                raise ValueError(f"address must be a scheduler address string or None, "
                                 f"got {address!r}")
            try:
                self._client = Client(address, timeout=f"{connect_timeout:g}s")
            except OSError as exc:  # TimeoutError included
                raise ConnectionError(f"no Dask scheduler answered at {address!r} within "
                                      f"{connect_timeout:g} s ({exc})") from None
        # on the workers there now and on every worker that joins later
        self._client.register_plugin(one_thread_plugin())
        self._seen = 0
        self._count_workers()

    def _count_workers(self):
        n = len(self._client.scheduler_info().get("workers", {}))
        self._seen = max(self._seen, n)
        return n

    @property
    def n_workers(self):
        """Workers seen: the largest number connected at any ``map`` (at least 1)."""
        return max(1, self._seen)

    @property
    def client(self):
        """The :class:`distributed.Client`."""
        return self._client

    def map(self, fn, items):
        if self._client is None:
            raise RuntimeError("the DaskRunner is closed")
        items = list(items)
        if not items:
            return []
        # pure=False: every item is a task of its own, even if two designs coincide
        futures = self._client.map(fn, items, pure=False)
        try:
            return self._client.gather(futures)
        finally:
            for f in futures:
                f.release()
            self._count_workers()  # a cluster that scales up while the batch runs

    def close(self):
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    __getstate__ = _refuse_pickle

    def __repr__(self):
        where = "local" if self.address is None else repr(self.address)
        return f"DaskRunner({where}, n_workers={self.n_workers})"


def make_runner(workers=1, dask=None, warm_sensitivities=True):
    """The runner of a run's settings (CLI ``--workers`` / ``--dask``).

    Parameters
    ----------
    workers : int
        Processes (without ``dask``: 1 = serial) or local Dask workers (``dask="local"``).
    dask : str or None
        None: no Dask; ``"local"``: a :class:`DaskRunner` on a local cluster of ``workers``
        processes; any other string: the address of a running scheduler.
    warm_sensitivities : bool
        Process-pool workers load the sensitivity kernels before their first peel
        (:class:`ProcessRunner`).

    Returns
    -------
    Runner
    """
    check_workers("workers", workers, local=dask is None or dask == "local")
    if dask is None:
        return (SerialRunner() if workers == 1
                else ProcessRunner(workers, warm_sensitivities=warm_sensitivities))
    if not isinstance(dask, str) or not dask:
        raise ValueError(f"dask must be None, 'local' or a scheduler address, got {dask!r}")
    if dask == "local":
        return DaskRunner(n_workers=workers)
    return DaskRunner(address=dask)
