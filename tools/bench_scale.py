"""How the cost of `optimize` grows: lines of N default cells at 5 cm, and the cell at 2 cm.

For each line (tools/make_line.py: N copies of scenarios/three_arm_cell.yaml along
x, 4N cameras, the manual layout replicated per cell as the warm start) it runs
``drake-occl optimize`` as a subprocess at one fixed budget (the flags below, the
same for every N) and reports its wall time, the cameras rendered, the depth images
rendered and reused, the peak memory of the process and its workers (psutil,
sampled every 0.1 s; else the largest child's ru_maxrss) twice: as the sum of their
resident sets (RSS, which counts the pages they share, Drake's, VTK's and LLVM's
libraries, once per process) and as the sum of their proportional sets (PSS, each
shared page split among its sharers: what the machine holds for them), the library's
size, and the selected layout against the replicated manual one. The growth
exponent is the slope of log(wall time) against log(N) over the 5 cm lines (1: cost
linear in the line's length). Left out, the library, densify and refinement budgets
are optimize's own, which follow the camera count (the ``budgets:`` progress line
each run prints is kept in its row). Writes docs/figures/bench_scale.md for docs/performance.md.

Each row says what its time means: the run's ``--seed`` (the candidate library and
every draw follow it, so two seeds are two searches), its caches (``warm``: an
untimed small run compiled numba's kernels into the cache first; ``cold``: the run
had an empty cache of its own, NUMBA_CACHE_DIR, and compiled them itself, as a
first run after an install or an edit does), and its stages' seconds from its
progress lines and history.csv (:func:`stage_times`): the library, the seeding,
NSGA-II with its densify rounds, the refinement, and the rest (start, loading,
compiling, results).

    python tools/bench_scale.py [--cells 1 2 3 6] [--no-fine] [--population 6]
        [--generations 3] [--candidates N] [--densify-cameras N]
        [--refine-cameras N] [--workers 1] [--seed 0] [--cold] [--json]
"""

import argparse
import csv
import io
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from figures import table, write_figures
from make_line import CELL, write_line

from drake_occl.common.atomic_files import write_atomic

try:
    import psutil
except ImportError:  # the fallback: the largest child's peak
    psutil = None

COARSE, FINE = 0.05, 0.02
SAMPLE_S = 0.1
PSS_EVERY = 5  # samples: reading a process's smaps takes milliseconds


def _tree_memory(process, pss: bool) -> tuple[int, int]:
    """(RSS, PSS) of a process and all its children [bytes], summed (PSS 0 unless
    ``pss``; both 0 once gone)."""
    try:
        members = [process, *process.children(recursive=True)]
    except psutil.Error:
        return 0, 0
    rss = proportional = 0
    for member in members:
        try:
            rss += member.memory_info().rss
            proportional += member.memory_full_info().pss if pss else 0
        except (psutil.Error, AttributeError):  # gone, or no PSS on this system
            pass
    return rss, proportional


def run_optimize(scenario: Path, out: Path, voxel_size: float, flags: list[str],
                 cache: Path | None = None) -> tuple[float, int, int, float]:
    """Runs optimize (with numba's cache in the empty folder ``cache``: cold, else the
    usual one); returns (wall time [s], peak RSS sum, peak PSS sum [bytes]; PSS 0
    where psutil cannot read it, CPU time [s]: user and system of it and its
    workers)."""
    command = [sys.executable, "-m", "drake_occl.cli", "optimize", str(scenario), "--out",
               str(out), "--voxel-size", str(voxel_size), *flags]
    env = None if cache is None else {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    started, used = time.perf_counter(), _children_cpu_s()
    log = out.parent / f"{out.name}.log"
    with log.open("w") as stderr:
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, env=env)
    peak = peak_pss = 0
    if psutil is not None:
        process = psutil.Process(child.pid)
        sample = 0
        while child.poll() is None:
            rss, pss = _tree_memory(process, sample % PSS_EVERY == 0)
            peak, peak_pss, sample = max(peak, rss), max(peak_pss, pss), sample + 1
            time.sleep(SAMPLE_S)
    if child.wait() != 0:
        raise SystemExit(f"optimize failed on {scenario} (exit {child.returncode}):\n"
                         + log.read_text()[-2000:])
    wall, cpu = time.perf_counter() - started, _children_cpu_s() - used
    if psutil is None:
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    return wall, peak, peak_pss, cpu


def _children_cpu_s() -> float:
    """User and system seconds of this process's children and theirs, all waited for
    so far (optimize waits for its workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def warm_up(folder: Path, workers: int) -> None:
    """A small untimed run of the default cell (10 cm voxels, a few cameras): numba
    compiles the kernels on their first call and caches them, so the first timed
    row would pay that (about 10 s) and the later ones not."""
    run_optimize(CELL, folder / "warm_up", 0.1,
                 ["--population", "4", "--generations", "2", "--workers", str(workers),
                  "--candidates", "8", "--densify-cameras", "4", "--refine-cameras", "4"])


# The progress lines a stage's seconds are read from (H:MM:SS, run_progress.hms).
STAGE_LINES = {"library": r"^candidate library: .* in (\d+):(\d\d):(\d\d) ",
               "seeding": r"^greedy-and-swap seed .* in (\d+):(\d\d):(\d\d)$",
               "refinement": r"^refined start \d+ \(\d+ cameras in (\d+):(\d\d):(\d\d)\)"}
# The stages in the order a run goes through them, as the table's column names them.
STAGES = ("library", "seeding", "nsga2", "refinement", "rest")


def stage_times(log: str, history: str, wall: float) -> dict[str, float]:
    """A run's seconds per stage: the library, the seeding (its seeds summed) and the
    refinement (its starts summed) from its progress lines ``log`` (to the second),
    NSGA-II (its densify rounds in it) as history.csv's last elapsed_s, and the rest
    of ``wall`` (the process's start, loading, compiling, writing the results)."""
    times = {stage: 0.0 for stage in (*STAGE_LINES, "nsga2")}
    for line in log.splitlines():
        for stage, pattern in STAGE_LINES.items():
            found = re.match(pattern, line)
            if found:
                hours, minutes, seconds = map(int, found.groups())
                times[stage] += 3600 * hours + 60 * minutes + seconds
    rows = list(csv.DictReader(io.StringIO(history)))
    times["nsga2"] = float(rows[-1]["elapsed_s"]) if rows else 0.0
    times["rest"] = max(0.0, wall - sum(times.values()))
    return {stage: round(seconds, 1) for stage, seconds in times.items()}


def measure(cells: int, voxel_size: float, flags: list[str], folder: Path,
            cold: bool = False) -> dict:
    """One line's figures (one cell: the default cell's own file); ``cold``: run with
    an empty numba cache of its own."""
    scenario = (CELL if cells == 1
                else write_line(cells, folder / f"line_{cells}_{voxel_size:g}")[0])
    out = folder / f"run_{cells}_{voxel_size:g}"
    cache = folder / f"numba_cache_{cells}_{voxel_size:g}" if cold else None
    if cache is not None:
        cache.mkdir(exist_ok=True)
    wall, peak, peak_pss, cpu = run_optimize(scenario, out, voxel_size, flags, cache)
    log = (out.parent / f"{out.name}.log").read_text()
    budgets = [line.split("budgets: ", 1)[1] for line in log.splitlines() if "budgets: " in line]
    pareto = json.loads((out / "pareto.json").read_text())
    selected = pareto["solutions"][pareto["selected"]]["uncovered_pct"]
    manual = next((b["uncovered_pct"] for b in pareto["baselines"]
                   if Path(b["file"]).name == f"manual_{pareto['cameras']}.yaml"), {})
    library = pareto["visibility_library"]
    return {"cells": cells, "cameras": pareto["cameras"], "voxel_size": voxel_size,
            "population": int(flags[flags.index("--population") + 1]),
            "generations": int(flags[flags.index("--generations") + 1]),
            "seed": int(flags[flags.index("--seed") + 1]), "caches": "cold" if cold else "warm",
            "wall_s": wall, "cpu_s": cpu,
            "stages_s": stage_times(log, (out / "history.csv").read_text(), wall),
            "render_s": pareto["renders"]["render_s"],
            "geometries_drawn": pareto["renders"]["geometries_drawn"],
            "peak_rss_mb": peak / 2**20,
            **({"peak_pss_mb": peak_pss / 2**20} if peak_pss else {}),
            "cameras_rendered": library["misses"],
            "renders": pareto["renders"]["renders"],
            "renders_reused": pareto["renders"]["renders_reused"],
            "library_cameras": library["cameras"], "library_mb": library["bytes"] / 2**20,
            "camera_kib": library["camera_bytes"] / 1024,
            "budgets": budgets[0].split(" (")[0] if budgets else "not printed",
            "below_manual_pct": {name: 100 * (1 - selected[name] / manual[name])
                                 for name in selected if manual.get(name)}}


def growth_exponent(rows: list[dict], key: str = "wall_s") -> float | None:
    """Slope of log(key) against log(cells) over the 5 cm rows (None with fewer than 2)."""
    coarse = [r for r in rows if r["voxel_size"] == COARSE]
    if len(coarse) < 2:
        return None
    return float(np.polyfit(np.log([r["cells"] for r in coarse]),
                            np.log([r[key] for r in coarse]), 1)[0])


def figures_table(rows: list[dict]) -> str:
    body = table(
        ["line", "voxels", "population x generations", "cameras", "seed, caches", "wall",
         "stages: library / seeding / NSGA-II / refinement / rest",
         "CPU (drawing depth images)", "cameras rendered",
         "renders (reused)", "peak memory: RSS sum (PSS sum)", "library",
         "selected below manual"],
        [[f"{r['cells']} cell" + ("s" if r["cells"] > 1 else ""), f"{100 * r['voxel_size']:g} cm",
          f"{r['population']} x {r['generations']}", str(r["cameras"]),
          f"{r['seed']}, {r['caches']}" if "caches" in r else "not recorded",
          f"{r['wall_s']:.0f} s",
          " / ".join(f"{r['stages_s'][stage]:.0f}" for stage in STAGES) + " s"
          if "stages_s" in r else "not measured",
          f"{r['cpu_s']:.0f} s ({r['render_s']:.0f} s)" if "cpu_s" in r else "not measured",
          f"{r['cameras_rendered']:,}",
          f"{r['renders']:,} ({r['renders_reused']:,})",
          f"{r['peak_rss_mb']:,.0f} MB" + (f" ({r['peak_pss_mb']:,.0f} MB)"
                                          if "peak_pss_mb" in r else " (not measured)"),
          f"{r['library_cameras']:,} cameras, {r['library_mb']:,.0f} MB "
          f"({r['camera_kib']:,.0f} KiB each)",
          " / ".join(f"{v:.1f}" for v in r["below_manual_pct"].values()) + " %"]
         for r in sorted(rows, key=lambda r: (-r["voxel_size"], r["cells"]))])
    exponents = [(key, growth_exponent(rows, key)) for key in ("wall_s", "peak_rss_mb")]
    if exponents[0][1] is not None:
        body += ("\nGrowth over the 5 cm lines (slope of log against log N): wall time "
                 f"N^{exponents[0][1]:.2f}, peak memory N^{exponents[1][1]:.2f}.\n")
    return body + cell_ratios(rows)


def cell_ratios(rows: list[dict]) -> str:
    """Each 5 cm line's wall time, CPU time and drawing time against the cell's of the
    same command (a run's rows share the machine's speed of the hour): the CPU
    ratio is what the wall ratio would be with every core busy in both runs, the
    drawing ratio what the depth images alone ask for. Empty without such rows."""
    lines = []
    for row in rows:
        cell = next((r for r in rows if r["cells"] == 1 and r["voxel_size"] == COARSE
                     and r.get("command") == row.get("command") and "cpu_s" in r), None)
        if row["cells"] == 1 or row["voxel_size"] != COARSE or cell is None or "cpu_s" not in row:
            continue
        ms = [1e3 * r["render_s"] / max(1, r["renders"]) for r in (row, cell)]
        drawn = [r.get("geometries_drawn", 0) / max(1, r["renders"]) for r in (row, cell)]
        lines.append(f"{row['cells']} cells: wall {row['wall_s'] / cell['wall_s']:.1f}x, "
                     f"CPU {row['cpu_s'] / cell['cpu_s']:.1f}x, drawing depth images "
                     f"{row['render_s'] / cell['render_s']:.1f}x the cell's ({ms[0]:.1f} ms"
                     + (f" and {drawn[0]:.0f} geometries" if all(drawn) else "")
                     + f" an image against {ms[1]:.1f}"
                     + (f" and {drawn[1]:.0f}" if all(drawn) else "") + ")")
    if not lines:
        return ""
    return ("\nAgainst the cell in the same run (its cameras 1/N of the line's):\n\n"
            + "".join(f"- {line};\n" for line in lines))


def _command(argv: list[str]) -> str:
    """The script's arguments as a row records them: --keep and its folder left out."""
    kept = [a for i, a in enumerate(argv) if a != "--keep" and (i == 0 or argv[i - 1] != "--keep")]
    return " ".join(kept)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="*", default=[1, 2, 3, 6],
                        help="line lengths to run at 5 cm")
    parser.add_argument("--no-fine", action="store_true",
                        help="leave out the default cell at 2 cm")
    parser.add_argument("--population", type=int, default=6)
    parser.add_argument("--generations", type=int, default=3)
    parser.add_argument("--fine-population", type=int,
                        help="the 2 cm run's population (default: --population)")
    parser.add_argument("--fine-generations", type=int,
                        help="the 2 cm run's generations (default: --generations)")
    parser.add_argument("--candidates", type=int,
                        help="default: optimize's, scaled to the cameras")
    parser.add_argument("--densify-cameras", type=int,
                        help="default: optimize's, scaled to the cameras")
    parser.add_argument("--refine-cameras", type=int,
                        help="default: optimize's, scaled to the cameras")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0, help="optimize's --seed")
    parser.add_argument("--cold", action="store_true",
                        help="no warm-up: each run compiles numba's kernels into an empty "
                             "cache of its own")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--add-rows", type=Path, nargs="+", default=[],
                        help="rows.json files of earlier runs (--keep) to put in the table "
                             "too, with the command of each")
    parser.add_argument("--keep", type=Path,
                        help="keep the lines, runs and logs in this folder (default: a "
                             "temporary one)")
    args = parser.parse_args(argv)
    given = {"--candidates": args.candidates, "--densify-cameras": args.densify_cameras,
             "--refine-cameras": args.refine_cameras}
    flags = ["--population", str(args.population), "--generations", str(args.generations),
             "--workers", str(args.workers), "--seed", str(args.seed),
             *[str(v) for flag, value in given.items() if value is not None
               for v in (flag, value)]]
    runs = [(n, COARSE) for n in args.cells] + ([] if args.no_fine else [(1, FINE)])
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        if runs and not args.cold:
            warm_up(folder, args.workers)
        for cells, voxel_size in runs:
            fine = {"--population": args.fine_population,
                    "--generations": args.fine_generations} if voxel_size == FINE else {}
            run_flags = [str(fine.get(flags[i - 1]) or v) if i and flags[i - 1] in fine
                         else v for i, v in enumerate(flags)]
            rows.append(dict(measure(cells, voxel_size, run_flags, folder, args.cold),
                             command=_command(sys.argv[1:] if argv is None else argv)))
            if args.keep:
                write_atomic(args.keep / "rows.json", json.dumps(rows, indent=1) + "\n")
            if not args.json:
                print(json.dumps(rows[-1]), flush=True)
    earlier = [row for path in args.add_rows for row in json.loads(path.read_text())]
    shown = rows + earlier
    budget = ("population x generations as in the table, 4 cameras per cell, "
              + ("library / densify / refinement cameras "
                 + " / ".join(str(v) for v in given.values())
                 if any(v is not None for v in given.values())
                 else "optimize's budgets, scaled to the cameras ("
                 + "; ".join(f"{r['cells']} x {100 * r['voxel_size']:g} cm: {r['budgets']}"
                             for r in shown) + ")")
              + (f", {args.workers} worker(s), seed {args.seed}, caches "
                 + ("cold (each run compiled numba's kernels into an empty cache)" if args.cold
                    else "warm (an untimed small run compiled numba's kernels first)")
                 if rows else ""))
    left_out = [f"{n} cell{'s' * (n > 1)}" for n in (1, 2, 3, 6)
                if n not in [r["cells"] for r in shown if r["voxel_size"] == COARSE]]
    write_figures("bench_scale", figures_table(shown), f"; {budget}"
                  + ("; rows from earlier runs: " + ", ".join(
                      sorted({f"`python tools/bench_scale.py {r['command']}`" for r in earlier}))
                     if earlier else "")
                  + (f"; not run: {', '.join(left_out)}" if left_out else ""))
    if args.json:
        print(json.dumps({"rows": rows, "wall_exponent": growth_exponent(rows),
                          "memory_exponent": growth_exponent(rows, "peak_rss_mb")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
