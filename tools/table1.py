"""Reproduces Table I of the paper on the default cell.

For 4, 5 and 6 cameras: the manual layout (scenarios/layouts/manual_N.yaml), a
single-scenario GA on ``ready`` (the paper's single scenario optimization) and the
multi-scenario NSGA-II; then ``report`` on all nine layouts with 25 unseen random
poses. Writes into --out: ``table1.md`` (our table beside the paper's), one run
folder per optimization (each resumable: rerunning the tool continues or reuses
them) and coverage maps of every layout's worst poses.

    python tools/table1.py [--out out/table1] [--workers 2] [--paper]

Quick settings by default (population 20, 12 generations: about 15 minutes on two
cores); ``--paper`` uses the paper's population 40 and 100 generations.
"""

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path

from drake_occl.cli import main as drake_occl
from drake_occl.optimization import OptimizationSettings, run_optimization

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "three_arm_cell.yaml"

# Table I of the paper: uncovered % in scenarios 1-3 and on 25 random poses.
PAPER = {
    ("manual", 4): (2.2, 2.7, 3.4, 2.3), ("manual", 5): (1.4, 1.9, 1.7, 1.8),
    ("manual", 6): (1.2, 1.3, 1.2, 1.6), ("single", 4): (0.8, 1.4, 1.5, 1.5),
    ("single", 5): (0.6, 1.1, 1.0, 1.3), ("single", 6): (0.6, 0.9, 0.9, 1.3),
    ("multi", 4): (0.8, 1.0, 1.0, 1.5), ("multi", 5): (0.6, 0.9, 0.9, 1.3),
    ("multi", 6): (0.7, 0.8, 0.7, 1.2),
}


def optimized_layout(out, method, cameras, settings):
    """Runs (or resumes, or reuses) one optimization; returns its selected layout file."""
    folder = out / "runs" / f"{method}_{cameras}"
    if (folder / "pareto.json").exists():
        print(f"{folder.name}: reusing the finished run", file=sys.stderr)
        return folder / "selected.yaml"
    resume = (folder / "checkpoint.pkl").exists()
    run_optimization(OptimizationSettings(
        str(SCENARIO), str(folder), cameras=cameras, resume=resume,
        single="ready" if method == "single" else None, **settings),
        progress=lambda line: print(f"{folder.name}: {line}", file=sys.stderr))
    return folder / "selected.yaml"


def capture(args):
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        status = drake_occl(args)
    if status != 0:
        sys.exit(f"drake-occl {' '.join(args)} failed with status {status}")
    return buffer.getvalue()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "out" / "table1"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--paper", action="store_true",
                        help="the paper's settings: population 40, 100 generations")
    args = parser.parse_args()
    out = Path(args.out)
    (out / "maps").mkdir(parents=True, exist_ok=True)
    settings = dict(population=40 if args.paper else 20, generations=100 if args.paper else 12,
                    seed=0, workers=args.workers)
    started = time.monotonic()
    rows = []
    for cameras in (4, 5, 6):
        rows.append(("manual", cameras, ROOT / "scenarios" / "layouts" / f"manual_{cameras}.yaml"))
        for method in ("single", "multi"):
            rows.append((method, cameras, optimized_layout(out, method, cameras, settings)))
    layout_args = [arg for _, _, path in rows for arg in ("--layout", str(path))]
    report = json.loads(capture(["report", str(SCENARIO), *layout_args, "--random-poses", "25",
                                 "--json"]))
    for method, cameras, path in rows:
        capture(["detect", str(SCENARIO), "--layout", str(path),
                 "--map", str(out / "maps" / f"{method}_{cameras}.png")])
    (out / "table1.md").write_text(table_markdown(rows, report, settings, started))
    print((out / "table1.md").read_text())


def table_markdown(rows, report, settings, started):
    names = ["ready", "one_moves", "all_move", "random"]
    lines = [
        f"Default cell, {settings['population']} x {settings['generations']} generations "
        f"(seed {settings['seed']}), 5 cm voxels, 25 random unseen poses (seed 2024); "
        f"{(time.monotonic() - started) / 60:.0f} min on this machine.", "",
        "| method | cameras | " + " | ".join(f"{n} m3 / % (paper %)" for n in names) + " |",
        "|---|---|" + "---|" * len(names)]
    for (method, cameras, _), row in zip(rows, report["layouts"]):
        cells = [f"{row['scenarios'][n]['uncovered_m3']:.2f} / "
                 f"{row['scenarios'][n]['uncovered_pct']:.2f} ({paper})"
                 for n, paper in zip(names, PAPER[(method, cameras)])]
        lines.append(f"| {method} | {cameras} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
