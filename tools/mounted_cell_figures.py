"""The figures of scenarios/mounted_cell.yaml (docs/own-cell.md, "Mounts and sensors").

0. a short optimize (population 6 x 3 generations, 16 library cameras) on the default
   cell and on the mounted cell: seconds of CPU and of wall clock;
1. the cheapest layout (run_minimum_cameras) that reaches manual_4's worst-scenario
   uncovered percent on the default cell (detect of scenarios/layouts/manual_4.yaml),
   with each allowed sensor alone and with all of them (the scenario's ``sensors``):
   how many cameras, of which sensors, at what price; or the bound of the largest
   candidate pool where none reaches it;
2. the best 4-camera layout per allowed sensor (the scenario's ``sensors`` set to
   that one sensor), its worst-scenario uncovered percent and its price.

Figures 1 and 2 from a small run (``--population``, ``--generations``, the budgets
scaled to them), into ``--out``; figure 0 after an untimed short run (numba's kernels
compiled). Writes docs/figures/mounted_cell.md and ``--out``/figures.json and prints the
figures as JSON; ``--resume`` takes the searches a run into the same ``--out`` finished
over (the shorts are timed again).

    python tools/mounted_cell_figures.py [--population 16] [--generations 10]
        [--max-cameras 6] [--out DIR] [--resume]
"""

import argparse
import copy
import dataclasses
import json
import tempfile
import time
from pathlib import Path

from figures import table, write_figures

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.common.atomic_files import write_atomic
from drake_occl.common.errors import InputError
from drake_occl.config.layout import load_layout
from drake_occl.evaluation.bill_of_materials import bill_of_materials
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.optimization.layout_optimization import run_optimization
from drake_occl.optimization.minimum_cameras import run_minimum_cameras
from drake_occl.optimization.run_folder import CHECKPOINT_FILE

ROOT = Path(__file__).resolve().parents[1]
SHORT = dict(population=6, generations=3, candidates=16, densify_cameras=6, refine_cameras=6)


def short_run_seconds(name: str) -> tuple[float, float]:
    """(CPU, wall) seconds of a SHORT optimize of scenarios/NAME.yaml (into a new
    folder, left out)."""
    scenario = load_scenario(filename=ROOT / "scenarios" / f"{name}.yaml")
    with tempfile.TemporaryDirectory() as out:
        cpu, wall = time.process_time(), time.monotonic()
        run_optimization(scenario, dataclasses.replace(scenario.optimizer, **SHORT), out=out,
                         progress=lambda line: None)
        return time.process_time() - cpu, time.monotonic() - wall


def with_sensors(scenario, sensors: list[str]):
    """A copy of ``scenario`` that allows only ``sensors`` (and prices only those: a
    price for a sensor it no longer lists is refused)."""
    one = copy.deepcopy(scenario)
    one.sensors = list(sensors)
    one.sensor_prices = {k: v for k, v in scenario.sensor_prices.items() if k in sensors}
    return one


def cheapest_layout(scenario, config, target: float, max_cameras: int, out: Path,
                    resume: bool) -> dict:
    """run_minimum_cameras's answer at ``target`` %: the cameras needed (None: not
    reached, with why), the bill of materials and worst uncovered percent, seconds
    (of this call: a ``resume`` of a finished search takes its pool's renders only)."""
    started, cpu = time.monotonic(), time.process_time()
    try:
        minimum = run_minimum_cameras(scenario, config, target_pct=target,
                                      max_cameras=max_cameras, out=out, resume=resume,
                                      progress=lambda line: None)
        found: dict = {"cameras_needed": minimum.cameras_needed}
    except InputError as error:
        if "cannot be reached" not in error.message:
            raise
        # no pool of candidates reaches it: the pool's bound
        minimum, found = None, {"cameras_needed": None, "unreachable": error.message}
    if minimum is not None and minimum.selected is not None:
        found.update(
            worst_uncovered_pct=max(r.uncovered_pct for r in
                                    LayoutEvaluator(scenario).evaluate_layout(minimum.selected)),
            bill_of_materials=bill_of_materials(minimum.selected, scenario),
            cameras=[dataclasses.asdict(c) for c in minimum.selected.cameras])
    found.update(seconds=round(time.monotonic() - started, 1),
                 cpu_seconds=round(time.process_time() - cpu, 1))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--generations", type=int, default=10)
    parser.add_argument("--max-cameras", type=int, default=6)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--resume", action="store_true",
                        help="take the searches finished in --out over (their seconds from "
                             "its figures.json), measure the short runs again")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="mounted_cell_"))
    earlier = (json.loads((out / "figures.json").read_text())
               if args.resume and (out / "figures.json").exists() else None)
    short_run_seconds("three_arm_cell")  # untimed: numba's kernels compiled, caches warm
    timing = {name: short_run_seconds(name) for name in ("three_arm_cell", "mounted_cell")}
    default = load_scenario(filename=ROOT / "scenarios" / "three_arm_cell.yaml")
    manual = LayoutEvaluator(default).evaluate_layout(
        load_layout(ROOT / "scenarios" / "layouts" / "manual_4.yaml"))
    target = max(r.uncovered_pct for r in manual)
    scenario = load_scenario(filename=ROOT / "scenarios" / "mounted_cell.yaml")
    config = dataclasses.replace(scenario.optimizer, population=args.population,
                                 generations=args.generations)
    figures: dict = {"settings": {"population": args.population,
                                  "generations": args.generations,
                                  "max_cameras": args.max_cameras, "out": str(out)},
                     "short_run_cpu_wall_s": timing,
                     "manual_4_worst_uncovered_pct": target,
                     "cheapest": {}}
    for sensors in [[s] for s in scenario.sensors] + [list(scenario.sensors)]:
        name = " + ".join(sensors)
        found = cheapest_layout(with_sensors(scenario, sensors), config, target,
                                args.max_cameras, out / ("minimum_" + "_".join(sensors)),
                                args.resume)
        before = (earlier or {}).get("cheapest", {}).get(name)
        if before is not None and before["cameras_needed"] == found["cameras_needed"]:
            found.update(seconds=before["seconds"], cpu_seconds=before["cpu_seconds"])
        figures["cheapest"][name] = found
    figures["per_sensor"] = {}
    for sensor in scenario.sensors:
        one = with_sensors(scenario, [sensor])
        folder = out / f"four_{sensor}"
        run = run_optimization(one, dataclasses.replace(config, cameras=4), out=folder,
                               resume=args.resume and (folder / CHECKPOINT_FILE).exists(),
                               progress=lambda line: None)
        member = run.selected_member
        figures["per_sensor"][sensor] = {
            "worst_uncovered_pct": max(member.uncovered_pct.values()),
            "total_usd": bill_of_materials(member.layout, one)["total_usd"]}
    write_atomic(out / "figures.json", json.dumps(figures, indent=1))
    print(json.dumps(figures, indent=1))
    write_figures("mounted_cell", _table(figures))


def _table(figures: dict) -> str:
    timing = figures["short_run_cpu_wall_s"]
    rows = [[f"short optimize on {name} (population 6 x 3, 16 library cameras)",
             f"{cpu:.1f} s CPU, {wall:.1f} s wall"] for name, (cpu, wall) in timing.items()]
    target = figures["manual_4_worst_uncovered_pct"]
    most = figures["settings"]["max_cameras"]
    for sensors, cheapest in figures["cheapest"].items():
        label = (f"cheapest layout at most {target:.2f} % uncovered (manual_4's worst), "
                 f"{sensors}")
        if cheapest["cameras_needed"] is None:
            result = ("not reached: " + cheapest["unreachable"] if "unreachable" in cheapest
                      else f"not reached with up to {most} cameras")
        else:
            bom = ", ".join(f"{i['count']} x {i['sensor']}"
                            for i in cheapest["bill_of_materials"]["items"])
            result = (f"{cheapest['cameras_needed']} cameras ({bom}), "
                      f"{cheapest['bill_of_materials']['total_usd']:.0f} USD, worst "
                      f"{cheapest['worst_uncovered_pct']:.2f} %")
        rows.append([label, f"{result} ({cheapest['cpu_seconds'] / 60:.1f} min CPU)"])
    for sensor, f in figures["per_sensor"].items():
        rows.append([f"best 4-camera layout, all {sensor}",
                     f"worst {f['worst_uncovered_pct']:.2f} % uncovered, "
                     f"{f['total_usd']:.0f} USD"])
    settings = figures["settings"]
    return table([f"mounted_cell (search: population {settings['population']} x "
                  f"{settings['generations']} generations)", "result"], rows)


if __name__ == "__main__":
    main()
