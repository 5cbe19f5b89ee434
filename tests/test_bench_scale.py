"""tools/bench_scale.py: the growth exponent, the table and the rows of earlier runs."""

import json

import pytest

from tests.cells import load_tool


def row(cells, voxel_size, wall_s, **extra):
    return {"cells": cells, "cameras": 4 * cells, "voxel_size": voxel_size,
            "population": 20, "generations": 20, "wall_s": wall_s,
            "peak_rss_mb": 1000.0 * cells ** 0.5, "cameras_rendered": 100 * cells,
            "renders": 2100 * cells, "renders_reused": 10, "library_cameras": 100 * cells,
            "library_mb": 50.0 * cells, "camera_kib": 512.0, "budgets": "x",
            "below_manual_pct": {"ready": 20.0, "one_moves": 18.0}, **extra}


def test_the_growth_exponent_is_the_slope_over_the_5_cm_lines_only():
    bench = load_tool("bench_scale")
    rows = [row(n, 0.05, 100.0 * n ** 1.5) for n in (1, 2, 3, 6)] + [row(1, 0.02, 1e6)]
    assert bench.growth_exponent(rows) == pytest.approx(1.5)
    assert bench.growth_exponent(rows, "peak_rss_mb") == pytest.approx(0.5)
    assert bench.growth_exponent(rows[-2:]) is None  # one 5 cm line: no slope


def test_the_table_lists_lines_by_length_then_the_2_cm_cell():
    bench = load_tool("bench_scale")
    text = bench.figures_table([row(6, 0.05, 900.0), row(1, 0.02, 1500.0),
                                row(1, 0.05, 100.0)])
    lines = [line for line in text.splitlines() if line.startswith("| 1 cell") or
             line.startswith("| 6 cells")]
    assert [line.split(" | ")[:2] for line in lines] == [
        ["| 1 cell", "5 cm"], ["| 6 cells", "5 cm"], ["| 1 cell", "2 cm"]]
    assert "20.0 / 18.0 %" in lines[0]


def test_each_line_is_compared_with_the_cell_of_its_own_command():
    bench = load_tool("bench_scale")
    times = dict(cpu_s=150.0, render_s=80.0, geometries_drawn=2100 * 20)
    rows = [row(1, 0.05, 100.0, command="a", **times),
            row(1, 0.05, 50.0, command="b", **times),  # another run: another hour's speed
            row(6, 0.05, 900.0, command="a", cpu_s=1200.0, render_s=720.0,
                geometries_drawn=12600 * 30),
            row(3, 0.05, 300.0, command="c", cpu_s=1.0, render_s=1.0),  # no cell of its own
            row(1, 0.02, 1500.0, command="a", **times)]
    text = bench.cell_ratios(rows)
    assert ("- 6 cells: wall 9.0x, CPU 8.0x, drawing depth images 9.0x the cell's "
            "(57.1 ms and 30 geometries an image against 38.1 and 20);") in text
    assert "3 cells" not in text and "1 cell" not in text
    assert bench.cell_ratios([row(1, 0.05, 1.0), row(6, 0.05, 9.0)]) == ""  # not measured
    undrawn = dict(cpu_s=1.0, render_s=1.0)  # rows from before geometries were counted
    assert "(0.2 ms an image against 0.5);" in bench.cell_ratios(
        [row(1, 0.05, 1.0, **undrawn), row(2, 0.05, 2.0, **undrawn)])
    table_row = next(line for line in bench.figures_table(rows).splitlines()
                     if line.startswith("| 6 cells"))
    assert "| 1200 s (720 s) |" in table_row


def test_the_cpu_time_of_a_finished_child_is_counted(tmp_path):
    import subprocess
    import sys
    bench = load_tool("bench_scale")
    before = bench._children_cpu_s()
    subprocess.run([sys.executable, "-c", "import time\nt = time.process_time()\n"
                    "while time.process_time() - t < 0.3: pass"], check=True)
    assert bench._children_cpu_s() - before >= 0.3


def test_earlier_rows_join_the_table_with_their_command(tmp_path, monkeypatch):
    bench = load_tool("bench_scale")
    assert bench._command(["--cells", "1", "--keep", "/tmp/x", "--workers", "2"]) == \
        "--cells 1 --workers 2"
    written = {}
    monkeypatch.setattr(bench, "write_figures",
                        lambda name, body, note: written.update(body=body, note=note))
    earlier = tmp_path / "rows.json"
    earlier.write_text(json.dumps([row(3, 0.05, 500.0, command="--cells 3 --workers 2")]))
    assert bench.main(["--cells", "--no-fine", "--add-rows", str(earlier)]) == 0
    assert "| 3 cells | 5 cm |" in written["body"]
    assert "`python tools/bench_scale.py --cells 3 --workers 2`" in written["note"]
    assert "not run: 1 cell, 2 cells, 6 cells" in written["note"]


def test_memory_is_sampled_as_the_resident_and_the_proportional_sets_of_the_tree():
    import psutil
    bench = load_tool("bench_scale")
    process = psutil.Process()
    rss, pss = bench._tree_memory(process, True)
    # PSS splits the pages this process shares (its libraries): never more than RSS.
    assert 0 < pss <= rss
    assert bench._tree_memory(process, False)[1] == 0


def test_an_untimed_warm_up_runs_before_the_first_timed_row(tmp_path, monkeypatch):
    """numba compiles on first call: the first row must not pay for the others."""
    bench = load_tool("bench_scale")
    calls = []
    monkeypatch.setattr(bench, "run_optimize",
                        lambda scenario, out, voxel_size, flags: calls.append(("warm", voxel_size)))
    monkeypatch.setattr(bench, "measure", lambda cells, voxel_size, flags, folder, cold: (
        calls.append(("timed", voxel_size)), row(cells, voxel_size, 1.0))[1])
    monkeypatch.setattr(bench, "write_figures", lambda name, body, note: None)
    assert bench.main(["--cells", "1", "3", "--keep", str(tmp_path)]) == 0
    assert calls == [("warm", 0.1), ("timed", 0.05), ("timed", 0.05), ("timed", 0.02)]


def test_cold_runs_skip_the_warm_up_and_each_gets_an_empty_numba_cache(tmp_path, monkeypatch):
    bench = load_tool("bench_scale")
    calls = []
    monkeypatch.setattr(bench, "run_optimize", lambda scenario, out, voxel_size, flags,
                        cache=None: calls.append((voxel_size, cache)))
    monkeypatch.setattr(bench, "measure", lambda cells, voxel_size, flags, folder, cold: (
        calls.append(("timed", cold, flags[flags.index("--seed") + 1])),
        row(cells, voxel_size, 1.0))[1])
    monkeypatch.setattr(bench, "write_figures", lambda name, body, note: calls.append(note))
    assert bench.main(["--cells", "1", "--no-fine", "--cold", "--seed", "3"]) == 0
    assert calls[0] == ("timed", True, "3") and len(calls) == 2  # no warm-up run
    assert "seed 3, caches cold" in calls[1]


def test_the_stages_are_read_from_the_progress_lines_and_the_history():
    bench = load_tool("bench_scale")
    log = "\n".join([
        "budgets: 126 library cameras",
        "candidate library: 130 cameras rendered on 21 poses in 0:00:11 (23 MB); remaining ?",
        "greedy-and-swap seed (weights [1.0, 1.0, 1.0]): 2.6 / 2.7 / 2.8 % in 0:00:02",
        "greedy-and-swap seed (weights [1.0, 0.5, 0.5]): 2.5 / 2.9 / 3.0 % in 0:01:03",
        "refined start 1 (40 cameras in 0:00:07): 2.4 / 2.6 / 2.7 %; 200 of 253 left",
        "refined start 2 (12 cameras in 0:00:03): 2.4 / 2.6 / 2.7 %; 188 of 253 left"])
    history = "generation,elapsed_s\n1,4.5\n2,19.5\n"
    assert bench.stage_times(log, history, 120.0) == {
        "library": 11.0, "seeding": 65.0, "refinement": 10.0, "nsga2": 19.5, "rest": 14.5}
    assert bench.stage_times("", "generation,elapsed_s\n", 5.0)["rest"] == 5.0


def test_the_table_gives_the_stages_in_the_order_of_its_header():
    bench = load_tool("bench_scale")
    stages = {"library": 11.0, "seeding": 65.0, "refinement": 10.0, "nsga2": 19.5, "rest": 14.5}
    text = bench.figures_table([dict(row(1, 0.05, 60.0), stages_s=stages)])
    assert "library / seeding / NSGA-II / refinement / rest" in text
    assert "| 11 / 65 / 20 / 10 / 14 s |" in text  # NSGA-II 19.5 s, the refinement 10 s
