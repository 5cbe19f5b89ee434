"""The budgets a run states and the remaining time its progress lines tell."""

from tests.optimization.runs import optimize


def test_budgets_scale_with_the_run_and_given_ones_win(write_cell, optimization_cell_yaml,
                                                       tmp_path):
    from drake_occl.config.optimizer_config import FULL_BUDGETS, default_budgets
    assert default_budgets(40, 100) == FULL_BUDGETS == {
        "candidates": 400, "densify_cameras": 600, "refine_cameras": 800}
    assert default_budgets(80, 200) == FULL_BUDGETS
    assert default_budgets(8, 3) == {"candidates": 31, "densify_cameras": 46,
                                     "refine_cameras": 62}
    # In proportion to the camera count, the least budgets as the floor.
    assert default_budgets(40, 100, 12) == {"candidates": 1200, "densify_cameras": 1800,
                                            "refine_cameras": 2400}
    assert default_budgets(8, 3, 8) == {"candidates": 62, "densify_cameras": 93,
                                        "refine_cameras": 124}
    assert default_budgets(8, 3, 1) == {"candidates": 24, "densify_cameras": 30,
                                        "refine_cameras": 40}
    cell = write_cell(optimization_cell_yaml(optimizer="{population: 4, generations: 2, seed: 1}"))
    lines = []
    pareto = optimize(cell, tmp_path / "a", progress=lines.append, refine_cameras=10)
    assert pareto["candidates"] == 24 and pareto["refine_cameras"] == 10
    assert pareto["densify_cameras"] == 30
    assert lines[0] == ("budgets: 24 library cameras, 30 densify, 10 refinement (scaled to "
                        "population 4 x 2 generations and 2 cameras; given: refine_cameras)")
    library = next(line for line in lines if line.startswith("candidate library"))
    assert "remaining ~" in library and "+ NSGA-II" in library
    generations = [line for line in lines if line.startswith("generation ")]
    assert len(generations) == 2 and all("(all stages)" in line for line in generations)
    assert "remaining ~0:00:00" in [line for line in lines if line.startswith("refined")][-1]
    assert pareto["visibility_library"]["misses"] <= 24 + 2 + 30 + 10 + 8  # a batch over
    # Every row holds the columns a resumed run's checkpoint is checked to hold.
    from drake_occl.optimization.run_folder import load_checkpoint
    from drake_occl.optimization.run_progress import FINITE_HISTORY_COLUMNS, history_columns
    rows = load_checkpoint(tmp_path / "a").history
    assert len(rows) == 2 and all(set(history_columns(["ready", "moving"])) <= set(row)
                                  for row in rows)
    assert all(row[column] >= 0 for row in rows for column in FINITE_HISTORY_COLUMNS)


def test_the_clock_and_the_densify_schedule():
    from drake_occl.config.optimizer_config import OptimizerConfig
    from drake_occl.optimization.densify import densify_generations
    from drake_occl.optimization.run_progress import RunClock, hms
    assert hms(3725.4) == "1:02:05" and hms(59.6) == "0:01:00"
    assert densify_generations(3) == [1, 2, 3]
    assert densify_generations(100) == list(range(10, 101, 10))
    config = OptimizerConfig(population=4, generations=2, candidates=10, densify_cameras=0,
                             refine_cameras=10)
    clock = RunClock(config)
    assert clock.remaining() == "?"  # nothing rendered yet
    clock.rendered(10, 20.0)  # 2 s a camera
    clock.library_left = 0
    assert clock.remaining() == "~0:00:20 + NSGA-II"  # the refinement's 10 cameras
    clock.generation(5.0, 0, 0.0)
    assert clock.remaining() == "~0:00:25"  # and one more generation of 5 s


def test_the_clock_counts_no_densify_rounds_while_they_are_left_out():
    from drake_occl.config.optimizer_config import OptimizerConfig
    from drake_occl.optimization.run_progress import RunClock
    config = OptimizerConfig(population=4, generations=4, candidates=10, densify_cameras=20,
                             refine_cameras=10)  # a round each generation, 5 cameras each
    clock = RunClock(config)
    clock.rendered(10, 10.0)  # 1 s a camera
    clock.library_left = 0
    assert clock.remaining() == "~0:00:30 + NSGA-II"  # 4 rounds of 5 and 10 to refine
    clock.generation(5.0, 5, 5.0)  # a round rendered: 3 rounds left
    assert clock.remaining() == "~0:00:25"
    clock.generation(0.0, 0, 0.0)  # left out: so are the next ones, as it stands
    assert clock.remaining() == "~0:00:10"
    clock.generation(5.0, 5, 5.0)  # the front moved again: 1 round left
    assert clock.remaining() == "~0:00:15"
