"""Benchmark of the detection kernel against a plain numpy Algorithm 1.

Runs on the default cell (scenarios/three_arm_cell.yaml) at 2 cm voxels with
depth images rendered by Drake from the manual 6-camera layout, and prints, as
medians over repeated runs:
- voxel-camera tests per second of the numpy reference (written below) and of
  our kernel with cameras moving (projection fused, nothing stored), and their ratio;
- the time of one frame of a deployed cell (6 fixed cameras, projection precomputed);
- the peak memory of the deployed detector.
The labels of every method are checked against the reference first.

    python tools/bench_detection.py [--repeats N] [--voxel-size S] [--json]
"""

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from drake_occl.evaluation import LayoutEvaluator
from drake_occl.layout import camera_transform, load_layout
from drake_occl.occlusion_kernel import (
    COVERED,
    OCCLUDED,
    OUT_OF_SIGHT,
    FixedCameraClassifier,
    camera_arrays,
    classify_voxels,
    depth_thresholds,
)
from drake_occl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def numpy_reference(centres, model, X_WCs, depths, tolerance):
    """Algorithm 1 in plain numpy, one camera at a time over all voxels.

    centres: (N, 3) float64. Returns (N,) uint8 labels.
    """
    R_CW, p_CW = camera_arrays(X_WCs)
    seen = np.zeros(len(centres), bool)
    covered = np.zeros(len(centres), bool)
    for R, p, depth in zip(R_CW, p_CW, depths):
        p_C = centres @ R.T + p
        z = p_C[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = model.fx * p_C[:, 0] / z + model.cx
            v = model.fy * p_C[:, 1] / z + model.cy
        inside = ((z >= model.z_near) & (z <= model.z_far) & (u >= 0) & (u < model.width)
                  & (v >= 0) & (v < model.height))
        pixel = np.where(inside, v.astype(np.int64) * model.width + u.astype(np.int64), 0)
        thresholds = depth_thresholds(depth, model, tolerance)
        seen |= inside
        covered |= inside & (z.astype(np.float32) <= thresholds[pixel])
    return np.where(covered, COVERED, np.where(seen, OCCLUDED, OUT_OF_SIGHT)).astype(np.uint8)


def median_seconds(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--voxel-size", type=float, default=0.02)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    scenario = load_scenario(ROOT / "scenarios" / "three_arm_cell.yaml", args.voxel_size)
    layout = load_layout(ROOT / "scenarios" / "layouts" / "manual_6.yaml")
    X_WCs = [camera_transform(c) for c in layout.cameras]
    evaluator = LayoutEvaluator(scenario, len(X_WCs))
    grid, model, tol = evaluator.grid, evaluator.cell.camera_model, evaluator.tolerance
    evaluator.cell.set_camera_poses(evaluator.context, X_WCs)
    evaluator.cell.set_positions(evaluator.context, evaluator.poses["ready"][0].q)
    depths = evaluator.cell.pooled_depths(evaluator.context)
    tests = grid.count * len(X_WCs)

    # The deployed detector first, so that the peak memory is its own.
    rss_before = peak_rss_mb()
    deployed = FixedCameraClassifier(grid, model, X_WCs, tol)
    deployed_labels = deployed.classify(depths)
    deployed_peak_mb = peak_rss_mb()

    centres = grid.centres()
    reference = numpy_reference(centres, model, X_WCs, depths, tol)
    for name, labels in (("moving", classify_voxels(grid, model, X_WCs, depths, tol)),
                         ("deployed", deployed_labels)):
        if not np.array_equal(labels, reference):
            sys.exit(f"{name} labels differ from the numpy reference")

    reference_s = median_seconds(
        lambda: numpy_reference(centres, model, X_WCs, depths, tol), max(3, args.repeats // 3))
    kernel_s = median_seconds(
        lambda: classify_voxels(grid, model, X_WCs, depths, tol), args.repeats)
    deployed_s = median_seconds(lambda: deployed.classify(depths), args.repeats)

    figures = {
        "voxel_size": grid.size, "voxels": grid.count, "cameras": len(X_WCs),
        "reference_tests_per_s": tests / reference_s,
        "kernel_tests_per_s": tests / kernel_s,
        "kernel_ratio": reference_s / kernel_s,
        "deployed_frame_ms": 1e3 * deployed_s,
        "deployed_peak_mb": deployed_peak_mb,
        "deployed_added_mb": deployed_peak_mb - rss_before,
    }
    if args.json:
        print(json.dumps(figures))
        return
    print(f"default cell, {grid.count} voxels of {grid.size * 100:g} cm, {len(X_WCs)} cameras "
          f"({model.width}x{model.height}), medians of {args.repeats} runs")
    print(f"numpy reference      {figures['reference_tests_per_s'] / 1e6:9.1f} M tests/s "
          f"({1e3 * reference_s:.1f} ms per frame)")
    print(f"kernel, moving       {figures['kernel_tests_per_s'] / 1e6:9.1f} M tests/s "
          f"({1e3 * kernel_s:.1f} ms per frame)  ratio {figures['kernel_ratio']:.1f}x "
          "(target >= 20x)")
    print(f"deployed frame       {figures['deployed_frame_ms']:9.2f} ms (target <= 10 ms)")
    print(f"deployed peak memory {figures['deployed_peak_mb']:9.0f} MB resident "
          f"({figures['deployed_added_mb']:.0f} MB for the detector; target <= 1024 MB)")


if __name__ == "__main__":
    main()
