"""Benchmark of the detection kernel against a plain numpy Algorithm 1.

Runs on the default cell (scenarios/three_arm_cell.yaml) at 2 cm voxels with
depth images rendered by Drake from the manual 6-camera layout, and prints, as
medians with their interquartile range over repeated runs after two warm-up runs:
- voxel-camera tests per second of the numpy reference (classify_voxels_numpy) and of
  our kernel with cameras moving (projection fused, nothing stored), and their ratio;
- the time of one frame of a deployed cell (6 fixed cameras, projection precomputed),
  in full (over at least DEPLOYED_RUNS runs, so that its median is steady on a shared
  machine) and event-driven (frames in which 5 % of the pixels change, each frame's
  labels copied as the detector publishes them, the copy dropped or every copy kept;
  and a frame of a robot moving; also their CPU time, which leaves out the other jobs'
  turns on the core), with the labels checked against a full classification; and the
  random frames through the OcclusionDetector, a Drake system (state, published copy);
- the peak memory of the deployed detector (projection and ray lists).
Each frame's time is also given as a ratio to the numpy reference's frame in the same
run, which moves less with the load of a shared machine than the time does. The labels
of every method are checked against the reference first.

    python tools/bench_detection.py [--repeats N] [--voxel-size S] [--json]
"""

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
from bench_timing import Spread, spread_seconds
from figures import table, write_figures

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.config.layout import camera_transform, load_layout
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.perception.depth_camera import depth_image
from drake_occl.perception.fixed_camera_classifier import FixedCameraClassifier
from drake_occl.perception.occlusion_kernel import classify_voxels, classify_voxels_numpy
from drake_occl.systems.occlusion_detector import OcclusionDetector

ROOT = Path(__file__).resolve().parents[1]
DEPLOYED_RUNS = 201  # the full frame's runs at least, so that its median is steady


class Clock:
    """The wall and CPU times [s] of the calls made through it; the CPU time is the
    process's, all its threads together, and leaves out other jobs' turns on a core."""

    def __init__(self):
        self.wall, self.cpu = [], []

    def __call__(self, function, *args):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = function(*args)
        self.wall.append(time.perf_counter() - start)
        self.cpu.append(time.process_time() - start_cpu)
        return result

    def spreads(self):
        """The Spreads of the wall and the CPU times after the first two (warm-up) calls."""
        return Spread.of(self.wall[2:]), Spread.of(self.cpu[2:])


def changed_share(deployed: FixedCameraClassifier) -> float:
    """The share of the cameras' detection pixels the last update found changed."""
    return deployed.changed_pixels / sum(model.pixels for model in deployed.models)


def random_frames(depths, repeats):
    """Frames in which a random 5 % of the pixels changed (something 0.3-1 m nearer, or
    appearing at 1-4 m where nothing was seen), each followed by the rendered frame:
    2 * (repeats + 1) lists of depth images."""
    rng = np.random.default_rng(1)
    frames = []
    for _ in range(repeats + 1):  # the first two updates warm the caches
        frame = [d.copy() for d in depths]
        for d in frame:
            changed = rng.random(d.shape) < 0.05
            nearer = np.maximum(d[changed] - rng.uniform(0.3, 1.0, changed.sum()), 0.2)
            d[changed] = np.where(np.isfinite(nearer), nearer, rng.uniform(1, 4, changed.sum()))
        frames += [frame, depths]
    return frames


def stream_state(deployed):
    """Copies of the arrays of ``deployed``'s own FrameState."""
    state = deployed.state
    return [a.copy() for a in (state.thresholds, state.lengths, state.counts, state.labels)]


def incremental_frames(deployed, depths, frames):
    """The Spreads of update times and CPU times over ``frames`` (random_frames), each
    frame's labels copied and the copy dropped, as the OcclusionDetector publishes them;
    the Spread of the times when every copy is kept instead (each lands in memory of its
    own, which cools the caches); and the share of pixels changed. ``frames`` end where
    they start (checked, outside the timing), so the second pass replays the first and
    its labels, checked after the timing, are the first pass's too."""
    deployed.update(depths)
    start = stream_state(deployed)
    dropped = Clock()
    for frame in frames:
        dropped(deployed.update, frame).copy()
    if not all(np.array_equal(a, b) for a, b in zip(start, stream_state(deployed))):
        sys.exit("the random frames did not end where they started")
    kept, results = Clock(), []
    for frame in frames:
        results.append(kept(deployed.update, frame).copy())
        share = changed_share(deployed)
    # Checked after the timing, so that full classifications do not cool the caches.
    for frame, labels in zip(frames, results):
        if not np.array_equal(labels, deployed.classify(frame)):
            sys.exit("event-driven labels differ from a full classification")
    deployed.update(depths)
    return *dropped.spreads(), kept.spreads()[0], share


def detector_frames(grid, model, X_WCs, tolerance, deployed, depths, frames):
    """The Spreads of the wall and CPU times of the OcclusionDetector's frame in Drake over
    ``frames`` (random_frames) given as images at detection size: a forced update event,
    which takes the images, updates the labels event-driven and publishes a copy of them.
    Between the timed frames only the next six images are fixed on the inputs. The
    stream starts at the rendered ``depths``, where ``frames`` end, so a replay of them
    after the timing is the same stream: it checks each frame's published labels against
    a full classification, and both passes must have run event-driven on one stream."""
    detector = OcclusionDetector(grid, model, [(f"c{i}", X) for i, X in enumerate(X_WCs)],
                                 tolerance=tolerance)
    context = detector.CreateDefaultContext()
    images = [[depth_image(depth) for depth in frame] for frame in [depths, *frames]]

    def take(frame_images, clock=None):
        for i, image in enumerate(frame_images):
            detector.depth_image_input_port(i).FixValue(context, image)
        if clock is None:
            detector.ExecuteForcedEvents(context)
        else:
            clock(detector.ExecuteForcedEvents, context)

    take(images[0])
    clock = Clock()
    for frame_images in images[1:]:
        take(frame_images, clock)
    for frame, frame_images in zip(frames, images[1:]):
        take(frame_images)
        if not np.array_equal(detector.labels_output_port().Eval(context),
                              deployed.classify(frame)):
            sys.exit("the detector's labels differ from a full classification")
    state = detector.state(context)
    if not state.frames_taken == state.frame.frames == 1 + 2 * len(frames):
        sys.exit("the detector's frames did not run on one stream")
    return clock.spreads()


def robot_motion_frame(evaluator, X_WCs, deployed, depths, repeats):
    """The Spreads of update times and CPU times from the ready pose to arm_a turned by
    10 degrees about axis 1 (after two warm-up updates), and the share of pixels
    changed."""
    plant = evaluator.cell.plant
    q = evaluator.poses["ready"][0].q.copy()
    arm = plant.GetModelInstanceByName("arm_a")
    joints = plant.GetPositionsFromArray(arm, q)
    joints[0] += np.radians(10)
    plant.SetPositionsInArray(arm, joints, q)
    moved = [evaluator.renderer.depth(X_WC, q) for X_WC in X_WCs]
    clock = Clock()
    for _ in range(repeats + 2):
        deployed.update(depths)
        labels = clock(deployed.update, moved).copy()
    if not np.array_equal(labels, deployed.classify(moved)):
        sys.exit("event-driven labels differ from a full classification")
    share = changed_share(deployed)
    return *clock.spreads(), share


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(args):
    """Every figure of the benchmark (a dict; times in ms), the labels checked first."""
    scenario = load_scenario(filename=ROOT / "scenarios" / "three_arm_cell.yaml",
                             voxel_size=args.voxel_size)
    layout = load_layout(ROOT / "scenarios" / "layouts" / "manual_6.yaml")
    X_WCs = [camera_transform(c) for c in layout.cameras]
    evaluator = LayoutEvaluator(scenario)
    grid, model, tol = evaluator.grid, evaluator.cell.camera_model, evaluator.tolerance
    depths = [evaluator.renderer.depth(X_WC, evaluator.poses["ready"][0].q) for X_WC in X_WCs]
    tests = grid.count * len(X_WCs)

    # The deployed detector first, so that the peak memory is its own.
    rss_before = peak_rss_mb()
    deployed = FixedCameraClassifier(grid, model, X_WCs, tol)
    deployed_labels = deployed.classify(depths)
    deployed.update(depths)  # builds the event-driven state
    deployed_peak_mb = peak_rss_mb()
    frames = random_frames(depths, args.repeats)
    incremental, incremental_cpu, kept, changed = incremental_frames(deployed, depths, frames)
    motion, motion_cpu, motion_changed = robot_motion_frame(evaluator, X_WCs, deployed, depths,
                                                            args.repeats)

    centres = grid.centres()
    reference = classify_voxels_numpy(centres, model, X_WCs, depths, tol)
    for name, labels in (("moving", classify_voxels(grid, model, X_WCs, depths, tol)),
                         ("deployed", deployed_labels)):
        if not np.array_equal(labels, reference):
            sys.exit(f"{name} labels differ from the numpy reference")

    reference_s = spread_seconds(
        lambda: classify_voxels_numpy(centres, model, X_WCs, depths, tol),
        max(3, args.repeats // 5), warmup=0)  # numpy: nothing to compile
    kernel_s = spread_seconds(lambda: classify_voxels(grid, model, X_WCs, depths, tol),
                              args.repeats)
    detector, detector_cpu = detector_frames(grid, model, X_WCs, tol, deployed, depths, frames)
    clock = Clock()
    for _ in range(max(DEPLOYED_RUNS, args.repeats) + 2):
        clock(deployed.classify, depths)
    deployed_s, deployed_cpu = clock.spreads()
    figures = {
        "voxel_size": grid.size, "voxels": grid.count, "cameras": len(X_WCs),
        "width": model.width, "height": model.height, "repeats": args.repeats,
        "deployed_runs": max(DEPLOYED_RUNS, args.repeats),
        "reference_frame_ms": 1e3 * reference_s.median,
        "reference_tests_per_s": tests / reference_s.median,
        "kernel_tests_per_s": tests / kernel_s.median,
        "kernel_ratio": reference_s.median / kernel_s.median,
        "incremental_changed_pixels": changed,
        "robot_motion_changed_pixels": motion_changed,
        "deployed_peak_mb": deployed_peak_mb,
        "deployed_added_mb": deployed_peak_mb - rss_before,
    }
    for name, spread in (("deployed_frame", deployed_s), ("incremental_frame", incremental),
                         ("robot_motion_frame", motion), ("detector_frame", detector),
                         ("incremental_kept_frame", kept)):
        figures[f"{name}_ms"] = 1e3 * spread.median
        figures[f"{name}_iqr_ms"] = [1e3 * spread.q25, 1e3 * spread.q75]
        figures[f"{name}_ratio"] = reference_s.median / spread.median
    for name, spread in (("deployed_frame", deployed_cpu), ("incremental_frame", incremental_cpu),
                         ("robot_motion_frame", motion_cpu), ("detector_frame", detector_cpu)):
        figures[f"{name}_cpu_ms"] = 1e3 * spread.median
    return figures


def frame(figures, name):
    """A frame's figure: '**4.21 ms** (IQR 4.02-4.60)', with '; CPU 4.10 ms' where
    its CPU time was measured."""
    q25, q75 = figures[f"{name}_iqr_ms"]
    cpu = f"; CPU {figures[f'{name}_cpu_ms']:.2f} ms" if f"{name}_cpu_ms" in figures else ""
    return f"**{figures[f'{name}_ms']:.2f} ms** (IQR {q25:.2f}-{q75:.2f}{cpu})"


def report(figures, args):
    """Writes docs/figures/bench_detection.md and prints the figures (or their JSON)."""
    ratio = "{:,.0f}x".format
    write_figures("bench_detection", table(["figure", "measured", "x the reference", "target"], [
        ["numpy reference of Algorithm 1 (vectorized, one camera at a time)",
         f"{figures['reference_tests_per_s'] / 1e6:.0f} M voxel-camera tests/s "
         f"({figures['reference_frame_ms']:,.0f} ms a frame)", "1x", ""],
        ["our kernel, cameras moving (numba, fused projection)",
         f"{figures['kernel_tests_per_s'] / 1e6:.0f} M tests/s",
         f"**{ratio(figures['kernel_ratio'])}**", ">= 20x"],
        [f"deployed frame: full re-classification, {figures['cameras']} fixed cameras, "
         f"projection precomputed ({figures['deployed_runs']} runs)",
         frame(figures, "deployed_frame"),
         ratio(figures["deployed_frame_ratio"]), "<= 10 ms"],
        ["event-driven frame, an arm turning 10° "
         f"({100 * figures['robot_motion_changed_pixels']:.1f} % of the pixels change)",
         frame(figures, "robot_motion_frame"), ratio(figures["robot_motion_frame_ratio"]),
         "<= 1 ms"],
        ["event-driven frame, a random "
         f"{100 * figures['incremental_changed_pixels']:.0f} % of the pixels change (each "
         "frame's labels copied, the copy dropped, as the detector does)",
         frame(figures, "incremental_frame"), ratio(figures["incremental_frame_ratio"]),
         "<= 1 ms"],
        ["the same, every frame's copy kept (each in memory of its own)",
         frame(figures, "incremental_kept_frame"),
         ratio(figures["incremental_kept_frame_ratio"]), "<= 1 ms"],
        ["the same frames through the OcclusionDetector, a Drake system, as depth images "
         "at detection size (a forced update event: the labels updated, a copy published)",
         frame(figures, "detector_frame"), ratio(figures["detector_frame_ratio"]), ""],
        ["deployed detector memory (projection, ray lists, counts)",
         f"{figures['deployed_added_mb']:.0f} MB ({figures['deployed_peak_mb']:.0f} MB "
         "resident with Drake)", "", "<= 1 GB"],
    ]), f"; {figures['voxels']:,} voxels of {figures['voxel_size'] * 100:g} cm, medians "
        f"(interquartile range) of {args.repeats} runs after 2 warm-up runs")
    if args.json:
        print(json.dumps(figures))
        return
    print(f"default cell, {figures['voxels']} voxels of {figures['voxel_size'] * 100:g} cm, "
          f"{figures['cameras']} cameras ({figures['width']}x{figures['height']}), medians "
          f"(IQR) of {args.repeats} runs; x: the numpy reference's frame over the figure")
    print(f"numpy reference      {figures['reference_tests_per_s'] / 1e6:9.1f} M tests/s "
          f"({figures['reference_frame_ms']:.1f} ms per frame)")
    print(f"kernel, moving       {figures['kernel_tests_per_s'] / 1e6:9.1f} M tests/s  "
          f"{figures['kernel_ratio']:.1f}x (target >= 20x)")
    for name, label, target in (("deployed_frame", "deployed frame      ", "10 ms"),
                                ("robot_motion_frame", "arm turning frame   ", "1 ms"),
                                ("incremental_frame", "5 % random frame    ", "1 ms"),
                                ("incremental_kept_frame", "  copies kept       ", "1 ms"),
                                ("detector_frame", "  in the detector   ", None)):
        q25, q75 = figures[f"{name}_iqr_ms"]
        cpu = f", CPU {figures[f'{name}_cpu_ms']:.2f}" if f"{name}_cpu_ms" in figures else ""
        aim = f" (target <= {target})" if target else ""
        print(f"{label} {figures[f'{name}_ms']:9.2f} ms (IQR {q25:.2f}-{q75:.2f}{cpu})  "
              f"{figures[f'{name}_ratio']:,.0f}x{aim}")
    print(f"changed pixels: {100 * figures['robot_motion_changed_pixels']:.1f} % (arm), "
          f"{100 * figures['incremental_changed_pixels']:.1f} % (random)")
    print(f"deployed peak memory {figures['deployed_peak_mb']:9.0f} MB resident "
          f"({figures['deployed_added_mb']:.0f} MB for the detector; target <= 1024 MB)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=31,
                        help="timed runs of each figure (default 31), after 2 warm-up runs")
    parser.add_argument("--voxel-size", type=float, default=0.02)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.repeats < 2:
        parser.error("--repeats: at least 2 (an interquartile range needs two runs)")
    report(measure(args), args)


if __name__ == "__main__":
    main()
