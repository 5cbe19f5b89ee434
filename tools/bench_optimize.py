"""Benchmark of one optimizer candidate and of a generation, on the default cell.

Prints, as medians over repeated runs, with 4 cameras (the manual layout as the
candidate) at 5 cm and 2 cm voxels: the time of one candidate evaluation (all 21
poses of the three scenarios), split into rendering (RgbdSensor depth images,
min-pooled) and classification (voxel projection once per candidate, then
Algorithm 1 and the statistics per pose); the same candidate with the cameras
rendering directly at the detection resolution (116x87, no pooling: faster, but
thin objects between pixel centres are missed, so not equivalent); then the time
of one generation of --population candidates in 1 and 2 worker processes, and
evaluations per second.

    python tools/bench_optimize.py [--repeats N] [--population P] [--json]
"""

import argparse
import json
import multiprocessing
import statistics
import time
from pathlib import Path

import numpy as np
from pymoo.parallelization import StarmapParallelization

from drake_occl.evaluation import LayoutEvaluator
from drake_occl.layout import camera_transform, load_layout
from drake_occl.occlusion_kernel import FixedCameraClassifier
from drake_occl.placement import CameraPlacementProblem, RimSampling, shared_evaluator
from drake_occl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "three_arm_cell.yaml"


def candidate_times(evaluator, X_WCs):
    """(render_s, classify_s) of one candidate evaluation."""
    cell, context = evaluator.cell, evaluator.context
    render = classify = 0.0
    start = time.perf_counter()
    cell.set_camera_poses(context, X_WCs)
    classifier = FixedCameraClassifier(evaluator.grid, cell.camera_model, X_WCs,
                                       evaluator.tolerance)
    classify += time.perf_counter() - start
    for poses in evaluator.poses.values():
        for pose in poses:
            start = time.perf_counter()
            cell.set_positions(context, pose.q)
            depths = cell.pooled_depths(context)
            middle = time.perf_counter()
            evaluator.coverage.stats(classifier.classify(depths), evaluator.occupied(pose.q))
            render += middle - start
            classify += time.perf_counter() - middle
    return render, classify


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    layout = load_layout(ROOT / "scenarios" / "layouts" / "manual_4.yaml")
    X_WCs = [camera_transform(c) for c in layout.cameras]

    figures = {}
    for label, voxel_size in (("5cm", 0.05), ("2cm", 0.02)):
        evaluator = shared_evaluator(SCENARIO, voxel_size, len(X_WCs))
        candidate_times(evaluator, X_WCs)  # warm up: compiled kernels, occupancy
        runs = [candidate_times(evaluator, X_WCs) for _ in range(args.repeats)]
        figures[f"candidate_ms_{label}"] = 1e3 * statistics.median([r + c for r, c in runs])
        figures[f"render_ms_{label}"] = 1e3 * statistics.median([r for r, _ in runs])
        figures[f"classify_ms_{label}"] = 1e3 * statistics.median([c for _, c in runs])
    low = load_scenario(filename=SCENARIO, voxel_size=0.05)
    low.camera.width, low.camera.height = low.downsample
    evaluator = LayoutEvaluator(low, len(X_WCs))
    candidate_times(evaluator, X_WCs)
    runs = [candidate_times(evaluator, X_WCs) for _ in range(args.repeats)]
    figures["candidate_ms_5cm_rendered_at_detection_size"] = 1e3 * statistics.median(
        [r + c for r, c in runs])
    figures["render_ms"] = figures["render_ms_5cm"]
    figures["classify_ms"] = figures["classify_ms_5cm"]
    figures["poses"] = sum(len(p) for p in evaluator.poses.values())

    problem = CameraPlacementProblem(SCENARIO, len(X_WCs), 0.05)
    X = RimSampling().do(problem, args.population, random_state=np.random.default_rng(0)).get("X")
    for workers in (1, 2):
        pool = None
        if workers > 1:
            pool = multiprocessing.get_context("spawn").Pool(workers)
            problem = CameraPlacementProblem(
                SCENARIO, len(X_WCs), 0.05,
                elementwise_runner=StarmapParallelization(pool.starmap))
            problem.evaluate(X[:workers * 2])  # warm up: each worker builds its diagram
        start = time.perf_counter()
        problem.evaluate(X)
        seconds = time.perf_counter() - start
        if pool is not None:
            pool.terminate()
        figures[f"generation_s_{workers}_workers"] = seconds
        figures[f"evaluations_per_s_{workers}_workers"] = args.population / seconds

    if args.json:
        print(json.dumps(figures))
        return
    print(f"default cell, 4 cameras, {figures['poses']} poses, medians of {args.repeats} runs")
    for label, target in (("5cm", 250), ("2cm", 1000)):
        print(f"candidate at {label}: {figures[f'candidate_ms_{label}']:7.1f} ms "
              f"(render {figures[f'render_ms_{label}']:.1f} ms + classify "
              f"{figures[f'classify_ms_{label}']:.1f} ms; target <= {target} ms)")
    print(f"candidate at 5cm rendered at 116x87 (not equivalent): "
          f"{figures['candidate_ms_5cm_rendered_at_detection_size']:7.1f} ms")
    for workers in (1, 2):
        print(f"generation of {args.population}, {workers} worker(s): "
              f"{figures[f'generation_s_{workers}_workers']:6.1f} s = "
              f"{figures[f'evaluations_per_s_{workers}_workers']:.2f} evaluations/s")


if __name__ == "__main__":
    main()
