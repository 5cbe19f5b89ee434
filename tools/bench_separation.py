"""What speed and separation monitoring costs on the default cell (issue 32).

At 5 cm voxels on scenarios/three_arm_cell.yaml, in one process, medians of CPU
time (time.process_time: on a loaded machine wall time mostly measures the others):

- a frame's separation decision for the three arms (what the SeparationMonitor
  computes per frame from the labels and the positions: per arm the robots' solid
  voxels and its shell, the space that may hold a person, its distance and the speed
  it allows; the fixtures' solid voxels once), split into the voxels of the geometry
  and the rest, against a plain reference: the regions labelled on the whole grid and
  the distance by a distance transform of the whole grid, per arm; on frames as
  rendered and on the same frames with nothing hidden within CLEAR_M of an arm;
- one layout's cycle time (CycleTimeEvaluator.evaluate) from cached cameras, per 100
  path samples, for manual_4 and manual_6 on each shipped plan, against the plain
  version: per sample the geometry's voxels, the regions on the grid and a whole-grid
  distance transform (no work done once per plan);
- what a plan costs once (the evaluator, its samples' solid voxels, shells, distance
  fields and speeds; cameras not counted) and the cycle each layout gets;
- with ``--optimize``, ``optimize --objective cycle_time`` on all_clear at the
  scenario's budget (long: each layout is a cycle time).

Writes docs/figures/bench_separation.md.

    python tools/bench_separation.py [--repeats 5] [--optimize [--population P]
        [--generations G]] [--json]
"""

import argparse
import dataclasses
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_timing import median_seconds
from figures import table, write_figures
from pydrake.multibody.tree import ModelInstanceIndex
from scipy import ndimage

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.config.layout import load_layout
from drake_occl.evaluation.cycle_time import CycleTimeEvaluator
from drake_occl.evaluation.layout_queries import layout_labels
from drake_occl.perception.occlusion_kernel import COVERED
from drake_occl.perception.separation_distance import (
    SeparationLimits,
    nearest_person,
)
from drake_occl.perception.voxel_occupancy import VoxelOccupancy

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "scenarios" / "three_arm_cell.yaml"
PLANS = ("all_clear", "person_hides_path")
LAYOUTS = ("manual_4", "manual_6")
ROBOTS = ("arm_a", "arm_b", "arm_c")


class Decision:
    """A frame's separation decision for every robot, the monitor's way (``plain``:
    the reference's way): (d [m], allowed speed [m/s]) per robot from labels (N,)
    uint8 and the plant's positions."""

    def __init__(self, evaluator: CycleTimeEvaluator, plain: bool = False) -> None:
        cell, self.grid = evaluator.evaluator.cell, evaluator.grid
        plant, inspector = cell.plant, cell.scene_graph.model_inspector()
        fixed = [plant.GetModelInstanceName(ModelInstanceIndex(i))
                 for i in range(plant.num_model_instances())]
        fixed = [name for name in fixed if name not in ROBOTS]
        q0 = evaluator.trajectory.positions(0.0)
        self.fixed = VoxelOccupancy(self.grid, plant, inspector, fixed).near(q0, 0.0)
        self.robots = VoxelOccupancy(self.grid, plant, inspector, ROBOTS)
        self.shells = {r: VoxelOccupancy(self.grid, plant, inspector, [r]) for r in ROBOTS}
        separation, fps = evaluator.scenario.separation, evaluator.scenario.camera.fps
        self.limits = {r: SeparationLimits.of_robot(separation, r, fps) for r in ROBOTS}
        self.edge = separation.min_body_part_m
        self.plain = plain
        self.geometry_s = 0.0

    def __call__(self, labels: np.ndarray, q: np.ndarray) -> dict[str, tuple[float, float]]:
        started = time.process_time()
        free_of_solids = ~(self.fixed | self.robots.near(q, 0.0))
        shells = {r: shell.near(q, self.grid.size) for r, shell in self.shells.items()}
        self.geometry_s += time.process_time() - started
        hidden = (labels != COVERED) & free_of_solids
        out = {}
        for robot, shell in shells.items():
            mine = hidden & ~shell
            if self.plain:
                d = plain_nearest(plain_person(mine, self.grid, self.edge), shell, self.grid)
            else:
                d, _ = nearest_person(mine, shell, self.grid, self.edge)
            out[robot] = (d, float(self.limits[robot].allowed_speed(d)))
        return out


def plain_person(hidden, grid, edge):
    """possible_person the plain way: the regions labelled on the whole grid."""
    n = math.ceil(round(edge / grid.size, 9))
    volume = hidden.reshape(grid.shape)
    labels, count = ndimage.label(volume)
    # The cubes' centres: an erosion by the n-cube; every region holding one counts.
    cubes = ndimage.binary_erosion(volume, np.ones((max(n, 1),) * 3, dtype=bool))
    keep = np.zeros(count + 1, dtype=bool)
    keep[labels[cubes]] = True
    keep[0] = False
    return keep[labels].ravel()


def plain_nearest(counted, shell, grid):
    """nearest_hidden's d the plain way: a distance transform of the whole grid."""
    if not counted.any() or not shell.any():
        return math.inf
    distance = ndimage.distance_transform_edt(~counted.reshape(grid.shape), sampling=grid.size)
    return max(0.0, float(distance.ravel()[shell].min()) - grid.size)


def plain_cycle(evaluator: CycleTimeEvaluator, decision: Decision, layout) -> list[float]:
    """The plain per-sample version of a layout's cycle time: d per path sample of each
    motion, each from the labels, the geometry's voxels and the plain functions."""
    library, first = evaluator.evaluator.library, evaluator._first
    slots = library.slots(layout.cameras)
    out = []
    for row, pose in enumerate(evaluator.evaluator.pose_list[first:]):
        labels = layout_labels(library, slots, first + row, evaluator.grid.count)
        robot = pose.name.split("/", 1)[0]
        out.append(decision(labels, pose.q)[robot][0])
    return out


def fresh(evaluator: CycleTimeEvaluator) -> CycleTimeEvaluator:
    """The evaluator without its last result kept (each timed call evaluates)."""
    evaluator._last = None
    return evaluator


def median_ms(work, repeats: int) -> float:
    """The median CPU milliseconds of ``repeats`` calls of ``work()`` after one warm-up."""
    return 1e3 * median_seconds(work, repeats, warmup=1, clock=time.process_time)


def decision_figures(evaluator: CycleTimeEvaluator, layout, repeats: int) -> dict:
    """Per-frame decision figures on the plan's first 20 path samples as frames, as
    rendered ("near") and with every voxel within CLEAR_M of an arm's shell taken as
    seen ("far": each arm's hidden space farther, near where a moving
    robot's speed limit lies)."""
    library, first = evaluator.evaluator.library, evaluator._first
    slots = library.slots(layout.cameras)
    frames = [(layout_labels(library, slots, first + k, evaluator.grid.count), pose.q)
              for k, pose in enumerate(evaluator.evaluator.pose_list[first:first + 20])]
    ours, plain = Decision(evaluator), Decision(evaluator, True)
    far = [(seen_near_arms(ours, labels, q), q) for labels, q in frames]
    figures = {}
    for case, chosen in (("near", frames), ("far", far)):
        entry: dict = {}
        for name, decide in (("monitor", ours), ("plain", plain)):
            per_frame = [median_ms(lambda f=f, d=decide: d(*f), repeats) for f in chosen]
            decide.geometry_s = 0.0
            for frame in chosen:
                decide(*frame)
            entry[name] = {"ms": statistics.median(per_frame),
                           "geometry_ms": 1e3 * decide.geometry_s / len(chosen)}
        d = [[v[0] for v in ours(*f).values()] for f in chosen]
        entry["same"] = all(np.allclose(mine, [v[0] for v in plain(*f).values()], atol=1e-9)
                            for mine, f in zip(d, chosen))
        entry["median_d"] = float(np.median(d))
        figures[case] = entry
    return figures


# The far frames' clearance [m]: every voxel this near an arm's shell counts as seen.
CLEAR_M = 0.8


def seen_near_arms(decide: Decision, labels: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N,) uint8: ``labels`` with every voxel within CLEAR_M of an arm's shell at
    ``q`` covered."""
    grid = decide.grid
    shells = np.logical_or.reduce([s.near(q, grid.size) for s in decide.shells.values()])
    near = ndimage.distance_transform_edt(~shells.reshape(grid.shape), sampling=grid.size)
    out = labels.copy()
    out[near.ravel() <= CLEAR_M] = COVERED
    return out


def optimize_figures(scenario_path: Path, budget: dict) -> dict:
    """optimize --objective cycle_time on all_clear at the scenario's budget, or with
    ``budget``'s fields (population, generations) where given."""
    from drake_occl.optimization.layout_optimization import run_optimization
    scenario = load_scenario(filename=scenario_path)
    config = dataclasses.replace(scenario.optimizer, objective="cycle_time",
                                 plan=str(ROOT / "scenarios" / "plans" / "all_clear.yaml"),
                                 **{k: v for k, v in budget.items() if v is not None})
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = run_optimization(scenario, config, out=out, progress=lambda line: None)
        seconds = time.perf_counter() - started
        chosen = result.selected_member
    return {"s": seconds, "population": config.population,
            "generations": config.generations, "cycle_time": chosen.cycle_time}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per figure")
    parser.add_argument("--optimize", action="store_true",
                        help="also run optimize --objective cycle_time (long)")
    parser.add_argument("--population", type=int, help="with --optimize, instead of the "
                        "scenario's")
    parser.add_argument("--generations", type=int, help="with --optimize, instead of the "
                        "scenario's")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    scenario = load_scenario(filename=CELL, data="scenarios: [{name: ready, poses: [ready]}]")
    layouts = {name: load_layout(ROOT / "scenarios" / "layouts" / f"{name}.yaml")
               for name in LAYOUTS}
    figures: dict = {"plans": {}}
    for plan in PLANS:
        started = time.process_time()
        evaluator = CycleTimeEvaluator(scenario, ROOT / "scenarios" / "plans" / f"{plan}.yaml")
        setup_s = time.process_time() - started
        samples = len(evaluator.evaluator.pose_list) - evaluator._first
        entry = {"samples": samples, "setup_s": setup_s, "layouts": {}}
        for name, layout in layouts.items():
            evaluator.evaluate(layout)  # its cameras rendered
            ms = median_ms(lambda c=evaluator, chosen=layout: fresh(c).evaluate(chosen),
                           args.repeats)
            result = evaluator.evaluate(layout)
            decide = Decision(evaluator, plain=True)
            started = time.process_time()
            plain = plain_cycle(evaluator, decide, layout)
            plain_ms = 1e3 * (time.process_time() - started)
            ours = np.concatenate([m.distances for m in result.motions])
            entry["layouts"][name] = {
                "ms_per_100": 100 * ms / samples, "plain_ms_per_100": 100 * plain_ms / samples,
                "same_d": bool(np.allclose(ours, plain, atol=1e-9)),
                "cycle_s": result.cycle_s, "nominal_cycle_s": result.nominal_cycle_s,
                "stops": result.stops, "motions": len(result.motions)}
        if plan == PLANS[0]:
            figures["decision"] = decision_figures(evaluator, layouts["manual_6"], args.repeats)
        figures["plans"][plan] = entry
    if args.optimize:
        figures["optimize"] = optimize_figures(CELL, {"population": args.population,
                                                      "generations": args.generations})
    body = report(figures)
    write_figures("bench_separation", body, f"; 5 cm voxels, medians of {args.repeats} calls")
    print(json.dumps(figures) if args.json else body)
    return 0


def report(figures: dict) -> str:
    """The figures as markdown tables."""
    rows = []
    for case, d in figures["decision"].items():
        label = ("as rendered" if case == "near" else
                 f"nothing hidden within {CLEAR_M:g} m of an arm")
        rows.append([f"{label} (median d {d['median_d']:.2f} m)", f"{d['monitor']['ms']:.1f}",
                     f"{d['monitor']['geometry_ms']:.1f}", f"{d['plain']['ms']:.1f}",
                     f"{d['plain']['ms'] / d['monitor']['ms']:.0f}x",
                     "yes" if d["same"] else "NO"])
    decision = table(["a frame's separation decision, three arms (20 frames of all_clear, "
                      "manual_6)", "CPU ms (target 5)", "of it the geometry's voxels, ms",
                      "plain ms", "plain / ours", "the same d"], rows)
    rows = []
    for plan, entry in figures["plans"].items():
        for name, f in entry["layouts"].items():
            cycle = ("stop" if f["cycle_s"] is None else f"{f['cycle_s']:.2f} s")
            rows.append([plan, name, f"{entry['samples']}", f"{entry['setup_s']:.1f}",
                         f"{f['ms_per_100']:.0f}", f"{f['plain_ms_per_100']:.0f}",
                         f"{f['plain_ms_per_100'] / f['ms_per_100']:.0f}x"
                         + ("" if f["same_d"] else " (NOT the same d)"),
                         f"{cycle} of {f['nominal_cycle_s']:.2f} s ({f['stops']} of "
                         f"{f['motions']} motions stop)"])
    cycle = table(["plan", "layout", "samples", "plan set-up CPU s",
                   "cycle time CPU ms / 100 samples (target 50)", "plain ms / 100 samples",
                   "plain / ours", "cycle"], rows)
    text = decision + "\n" + cycle
    if "optimize" in figures:
        o = figures["optimize"]
        text += (f"\noptimize --objective cycle_time (all_clear, {o['population']} x "
                 f"{o['generations']}): {o['s']:.0f} s wall, selected cycle "
                 f"{o['cycle_time']['cycle_s']}\n")
    return text


if __name__ == "__main__":
    sys.exit(main())
