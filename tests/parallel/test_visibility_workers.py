"""Render workers: a batch survives a worker that dies; Ctrl-C while they start is the
main process's alone; a line's library on Dask."""

import dataclasses
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time

import numba
import numpy as np
import psutil
import pytest

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.config.layout import CameraPose
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.optimization.camera_encoding import layout_from_vector
from drake_occl.optimization.layout_optimization import run_optimization
from drake_occl.optimization.layout_search import candidate_cameras
from drake_occl.optimization.placement import CameraPlacementProblem
from drake_occl.parallel.scenario_bundle import bundle_scenario
from drake_occl.parallel.visibility_workers import VisibilityWorkers, _pool_init
from tests.cells import SCENARIO, load_tool


@pytest.mark.slow  # one of the longest of make test (4-21 s); make test-slow runs it
def test_a_worker_that_dies_in_the_middle_of_a_batch_costs_only_the_chunks_not_handed_over(
        write_cell, optimization_cell_yaml, capfd):
    """One camera to a chunk; a worker is killed once the first chunk is handed
    over: the rest are rendered by new workers, every set exact, none twice."""
    path = write_cell(optimization_cell_yaml())
    evaluator = LayoutEvaluator(load_scenario(filename=path))
    problem = CameraPlacementProblem(evaluator, 2)
    cameras = layout_from_vector(problem.placement,
                                 candidate_cameras(problem, 12, 1).ravel()).cameras
    workers = VisibilityWorkers(bundle_scenario(path), None, evaluator.positions(), 2, chunk=1)
    try:
        list(workers.compute_many(cameras[:2]))  # the worker processes are up
        batch = workers.compute_many(cameras)
        computed = [next(batch)]
        victim = next(iter(workers.pool._processes.values()))
        os.kill(victim.pid, signal.SIGKILL)
        computed += list(batch)
        held = workers.compute_many
    finally:
        workers.close()
    again = re.search(r"render the (\d+) chunks of the batch", capfd.readouterr().err)
    assert again and 1 <= int(again.group(1)) < len(cameras)  # not the first chunk
    assert len(computed) == len(cameras)
    for camera, visibility in zip(cameras, computed):
        expected = evaluator.renderer.compute(camera)
        assert np.array_equal(visibility.covered, expected.covered)
        assert np.array_equal(visibility.in_frustum, expected.in_frustum)
    with pytest.raises(RuntimeError, match="render workers are closed"):
        next(held(cameras[:1]))  # kept past close(): a clear error, not an AttributeError


def _waited(condition, timeout, step=0.01):
    """The first true value of ``condition()`` within ``timeout`` seconds, else None."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(step)
    return None


def _live_in_group(group):
    """The processes of the process group ``group`` still running (not zombies)."""
    live = []
    for process in psutil.process_iter(["status"]):
        try:
            if os.getpgid(process.pid) == group and process.info["status"] != "zombie":
                live.append(process)
        except (ProcessLookupError, psutil.Error):
            pass
    return live


@pytest.mark.parametrize("delay", [0.1, *(pytest.param(d, marks=pytest.mark.slow)
                                     for d in (0.5, 1.0))])
def test_ctrl_c_while_the_workers_start_ends_in_one_line_and_leaves_no_process(tmp_path,
                                                                               delay):
    """The terminal sends Ctrl-C to the whole process group: ``delay`` s after the
    first worker process appears (0.1: its interpreter starting, where it printed a
    "Fatal Python error"; 0.5 and 1: importing what its arguments need, where it
    printed a KeyboardInterrupt's traceback), no worker prints, the command says one
    line and exits 130, and no process of the group is left."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    cli = subprocess.Popen([sys.executable, "-m", "drake_occl.cli", "optimize", str(scenario),
                            "--out", str(tmp_path / "run"), "--workers", "2"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           cwd=tmp_path,
                           start_new_session=True)  # its own group: the signal spares pytest
    try:
        worker = _waited(lambda: [c for c in psutil.Process(cli.pid).children()
                                  if "spawn_main" in " ".join(c.cmdline())], timeout=120)
        assert worker, "no worker process started"
        time.sleep(delay)
        os.killpg(cli.pid, signal.SIGINT)
        _, err = cli.communicate(timeout=120)
    finally:
        if cli.poll() is None:
            os.killpg(cli.pid, signal.SIGKILL)
            cli.wait()
    assert cli.returncode == 130, err
    assert "Fatal Python error" not in err and "Traceback" not in err, err
    assert err.splitlines()[-1] == "drake-occl optimize: interrupted before the first " \
        "generation's checkpoint; run it again to start over", err
    # The resource tracker goes once the command has gone.
    assert _waited(lambda: not _live_in_group(cli.pid), timeout=10, step=0.1), \
        [p.cmdline() for p in _live_in_group(cli.pid)]


@pytest.mark.slow
def test_workers_render_each_camera_with_its_sensor(write_cell, optimization_cell_yaml):
    path = write_cell(optimization_cell_yaml() + "sensors: [d455, femto_bolt]\n")
    evaluator = LayoutEvaluator(load_scenario(filename=path))
    pose = CameraPose("c", [0.2, 0.2, 2.2], 45.0, 40.0)
    cameras = [dataclasses.replace(pose, sensor=s) for s in (None, "d455", "femto_bolt")]
    workers = VisibilityWorkers(bundle_scenario(path), None, evaluator.positions(), 2)
    try:
        computed = list(workers.compute_many(cameras))
    finally:
        workers.close()
    expected = [evaluator.renderer.compute(camera) for camera in cameras]
    for visibility, own in zip(computed, expected):
        assert np.array_equal(visibility.covered, own.covered)
        assert np.array_equal(visibility.in_frustum, own.in_frustum)
    # Three sensors, three different sets from one pose.
    assert len({e.covered.tobytes() for e in expected}) == 3


@pytest.mark.slow
def test_a_lines_library_rendered_on_a_dask_cluster_gives_the_in_process_front(tmp_path):
    from dask.distributed import LocalCluster
    scenario_path, _ = load_tool("make_line").write_line(2, tmp_path / "line")
    scenario = load_scenario(filename=scenario_path, voxel_size=0.1)
    config = dataclasses.replace(scenario.optimizer, population=4, generations=2,
                                 candidates=10, densify_cameras=4, refine_cameras=4)

    def run(name, **where):
        return run_optimization(scenario, dataclasses.replace(config, **where),
                                out=tmp_path / name, progress=lambda line: None).as_json()

    here = run("here")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        there = run("dask", dask=cluster.scheduler_address)
    assert [(s["layout"], s["uncovered_pct"]) for s in there["solutions"]] == \
        [(s["layout"], s["uncovered_pct"]) for s in here["solutions"]]
    assert here["cameras"] == 8 and here["visibility_library"]["misses"] >= 10
    # The workers reuse the same renders as this process, and report them, with the
    # seconds they spent drawing.
    counts = ("renders", "renders_reused")
    assert [there["renders"][k] for k in counts] == [here["renders"][k] for k in counts]
    assert there["renders"]["render_s"] > 0 and here["renders"]["render_s"] > 0


@pytest.mark.parametrize("environment, threads", [({}, 1), ({"NUMBA_NUM_THREADS": "2"}, 2)])
def test_a_pool_worker_runs_numba_on_one_thread_unless_told(monkeypatch, environment, threads):
    """A worker per core: numba's parallel loops in each would oversubscribe the cores."""
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    for key, value in environment.items():
        monkeypatch.setenv(key, value)
    with multiprocessing.get_context("spawn").Pool(1, _pool_init, (None,)) as pool:
        assert pool.apply(numba.get_num_threads) == threads
