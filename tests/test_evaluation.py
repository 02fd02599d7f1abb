"""Tests of the runners: order, one thread per worker, closing, and bit-identical optimisation."""

import os
import pickle

import numpy as np
import pytest

from peelshape.algorithms import PaperGA
from peelshape.evaluation import (
    THREAD_VARIABLES,
    DaskRunner,
    ProcessRunner,
    SerialRunner,
    limit_threads,
    make_runner,
)
from peelshape.geometry import DesignSpace
from peelshape.problems import WeightedPeelProblem

SPACE = DesignSpace(n_el_opt=10)
COARSE = dict(n_el_h=40, solver_options={"accuracy": 1e-2})  # the coarsest accuracy


def square(x):
    return x * x


def thread_environment(_):
    return {name: os.environ.get(name) for name in THREAD_VARIABLES}


def test_serial_runner_and_thread_limit():
    before = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    with SerialRunner() as runner:
        assert runner.map(square, [3, 1, 2]) == [9, 1, 4]
        assert runner.map(thread_environment, [0]) == [{n: "1" for n in THREAD_VARIABLES}]
    with limit_threads():
        assert all(os.environ[n] == "1" for n in THREAD_VARIABLES)
    assert {name: os.environ.get(name) for name in THREAD_VARIABLES} == before


def test_process_runner_order_environment_and_close():
    with ProcessRunner(2) as runner:
        assert runner.map(square, range(7)) == [i * i for i in range(7)]
        envs = runner.map(thread_environment, range(4))
        assert all(env == {n: "1" for n in THREAD_VARIABLES} for env in envs)
        assert runner.map(square, []) == []
        with pytest.raises(TypeError, match="pickled"):
            pickle.dumps(runner)
    with pytest.raises(RuntimeError, match="closed"):
        runner.map(square, [1])
    runner.close()  # idempotent


def test_make_runner_and_bad_settings():
    assert isinstance(make_runner(), SerialRunner)
    with make_runner(workers=2) as runner:
        assert isinstance(runner, ProcessRunner) and runner.n_workers == 2
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            make_runner(workers=bad)
    with pytest.raises(ValueError, match="dask"):
        make_runner(dask="")
    with pytest.raises(ValueError, match="n_workers"):
        ProcessRunner(0)


def run_paper_ga(runner, seed=7, generations=1):
    """A small PaperGA run on the coarse peel problem; returns the final (X, F)."""
    problem = WeightedPeelProblem(SPACE, runner=runner, **COARSE)
    algorithm = PaperGA(n_total=6, n_child=2, n_new=1, n_mut=1, seed=seed,
                        termination=("n_gen", generations + 1))
    algorithm.setup(problem)
    while algorithm.has_next():
        algorithm.next()
    pop = algorithm.pop
    return pop.get("X"), pop.get("F"), pop.get("status")


@pytest.fixture(scope="module")
def serial_run():
    return run_paper_ga(SerialRunner())


def test_same_seed_same_result_across_runners(serial_run):
    X, F, status = serial_run
    assert np.all(np.isfinite(F)) and np.any(status == 0)
    with ProcessRunner(2) as runner:
        Xp, Fp, _ = run_paper_ga(runner)
    np.testing.assert_array_equal(Xp, X)
    np.testing.assert_array_equal(Fp, F)


def test_dask_local_cluster_gives_the_same_result(serial_run):
    X, F, _ = serial_run
    with make_runner(workers=2, dask="local") as runner:
        assert isinstance(runner, DaskRunner) and runner.n_workers == 2
        assert runner.map(square, range(5)) == [0, 1, 4, 9, 16]
        envs = runner.map(thread_environment, range(2))
        assert all(env == {n: "1" for n in THREAD_VARIABLES} for env in envs)
        Xd, Fd, _ = run_paper_ga(runner)
        # a second runner connected to the running scheduler by its address
        with DaskRunner(address=runner.client.scheduler.address) as remote:
            assert remote.n_workers == 2 and remote.map(square, [4, 5]) == [16, 25]
        assert runner.map(square, [6]) == [36]  # closing the remote client kept the cluster
    np.testing.assert_array_equal(Xd, X)
    np.testing.assert_array_equal(Fd, F)


def test_more_workers_than_cores_warns():
    import warnings

    from peelshape.evaluation import OversubscriptionWarning, cpu_cores

    n = cpu_cores() + 1
    with pytest.warns(OversubscriptionWarning, match=f"{n} workers on {n - 1} CPU cores"):
        make_runner(n).close()  # the pool starts no process before the first map
    with warnings.catch_warnings():
        warnings.simplefilter("error", OversubscriptionWarning)
        make_runner(cpu_cores()).close()


def _initialised(*_):
    from peelshape.evaluation import worker_initialised

    return worker_initialised()


def test_dask_workers_that_join_after_connecting_are_initialised():
    """A cluster that grows after the client connected (as SLURM / PBS clusters do): the
    worker plugin initialises the late workers, and the runner records the workers it got."""
    import time

    from distributed import LocalCluster

    # no pre-spawn environment here: only the plugin can make the workers single-threaded
    with LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        with DaskRunner(address=cluster.scheduler_address) as runner:
            assert runner.n_workers == 1  # none yet: "at least 1"
            cluster.scale(2)
            runner.client.wait_for_workers(2, timeout=120)
            deadline = time.monotonic() + 60
            while True:  # the plugin runs as each worker registers
                done = runner.client.run(_initialised)
                if len(done) == 2 and all(done.values()) or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            assert len(done) == 2 and all(done.values()), done
            assert runner.map(square, range(4)) == [0, 1, 4, 9]
            assert runner.n_workers == 2
            envs = runner.map(thread_environment, range(2))
            assert all(env == {n: "1" for n in THREAD_VARIABLES} for env in envs)
