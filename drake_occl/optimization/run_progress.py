"""What a run tells while it runs and keeps of it: the progress lines (the budgets,
each generation, the remaining time over all stages by RunClock) and the history,
one row per generation, that checkpoint.npz holds and history.csv is written from.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Collection, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.indicators.hv import HV

from drake_occl.config.optimizer_config import FULL_BUDGETS, OptimizerConfig
from drake_occl.optimization.densify import densify_generations

if TYPE_CHECKING:
    from drake_occl.optimization.placement import CameraPlacementProblem


def budgets_line(config: OptimizerConfig, scaled: Collection[str]) -> str:
    """The progress line that states the run's budgets and where they come from."""
    given = [key for key in FULL_BUDGETS if key not in scaled]
    return (f"budgets: {config.budget('candidates')} library cameras, "
            f"{config.budget('densify_cameras')} densify, "
            f"{config.budget('refine_cameras')} refinement"
            + (f" (scaled to population {config.population} x {config.generations} "
               f"generations and {config.num_cameras()} cameras"
               + (f"; given: {', '.join(given)})" if given else ")")
               if scaled else " (as given)"))


# The columns of every history row (history_row) that are finite numbers >= 0; a
# resumed run goes on from its checkpoint's last row.
FINITE_HISTORY_COLUMNS = ("generation", "evaluations", "elapsed_s", "cameras_rendered",
                          "hypervolume")


def history_columns(names: Sequence[str], unit: str = "pct") -> tuple[str, ...]:
    """The columns every history row (history_row) of a run of the objectives ``names``
    holds and a resumed run reads: FINITE_HISTORY_COLUMNS and each objective's best
    figure, ``best_NAME_UNIT`` (uncovered percent, "pct", or cycle time, "s"; NaN
    while no layout is feasible)."""
    return (*FINITE_HISTORY_COLUMNS, *(f"best_{name}_{unit}" for name in names))


def history_row(algorithm: Algorithm, problem: CameraPlacementProblem, generation: int,
                elapsed: float, rendered: int, reused: int,
                figures: dict[str, float] | None = None) -> dict[str, Any]:
    """The history's row of ``generation``: its counters and the front's figures
    (front_figures, computed here unless given)."""
    return {"generation": generation, "evaluations": algorithm.evaluator.n_eval,
            "elapsed_s": round(elapsed, 3), "feasible_front": len(_feasible(algorithm)),
            "cameras_rendered": rendered, "renders_reused": reused,
            **(front_figures(algorithm, problem) if figures is None else figures)}


def front_figures(algorithm: Algorithm, problem: CameraPlacementProblem) -> dict[str, float]:
    """The feasible front's best figure per objective (history_columns), its least
    cost where the cost is an objective, and its hypervolume."""
    feasible = _feasible(algorithm)
    F = problem.coverage(np.array([ind.F for ind in feasible]).reshape(-1, problem.n_obj))
    figures = {f"best_{name}_{problem.unit}": float(F[:, k].min()) if len(F) else float("nan")
               for k, name in enumerate(problem.objective_names)}
    if problem.has_cost:
        costs = [float(ind.F[-1]) for ind in feasible]
        figures["best_cost_usd"] = min(costs) if costs else float("nan")
    # Of the objectives without the cost: it has no common reference point with them.
    figures["hypervolume"] = float(HV(ref_point=problem.reference_point)(F)) if len(F) else 0.0
    return figures


def _feasible(algorithm: Algorithm) -> list:
    """algorithm.opt's feasible members (opt: the non-dominated solutions, the least
    infeasible where none is feasible)."""
    return [ind for ind in algorithm.opt if ind.feas]


def progress_line(history: Sequence[dict[str, Any]], generations: int, clock: RunClock,
                  elapsed: float, names: Sequence[str], unit: str = "pct") -> str:
    """The progress line of the history's last generation (objectives ``names``, their
    figures in ``unit``, history_columns')."""
    row = history[-1]
    best = ", ".join(f"{n} {row[f'best_{n}_{unit}']:.2f} {'%' if unit == 'pct' else unit}"
                     for n in names)
    return (f"generation {row['generation']}/{generations}  evaluations {row['evaluations']}  "
            f"cameras rendered {row['cameras_rendered']} (renders reused "
            f"{row['renders_reused']})  elapsed {hms(elapsed)}  "
            f"remaining {clock.remaining()} (all stages)  best: {best}")


class RunClock:
    """The estimate of a run's remaining time over all its stages: the cameras still
    to render (library, densify rounds, refinement budget) at the measured seconds
    per rendered camera, plus the NSGA-II generations left at their measured
    seconds apart from rendering. Stages report what they took (``rendered``,
    ``generation``); ``remaining`` is "?" until a rate is measured. After a densify
    round that rendered nothing (left out: its front stood still) the rounds left are
    counted as left out too, until one renders again."""

    def __init__(self, config: OptimizerConfig, library_rendered: bool = False,
                 generations_done: int = 0) -> None:
        self.config = config
        self.library_left = 0 if library_rendered else config.budget("candidates")
        self.refine_left = config.budget("refine_cameras")
        self.generations_done = generations_done
        self.render_s, self.renders = 0.0, 0
        self.search_s, self.searched = 0.0, 0
        self.densify_stale = False

    def rendered(self, count: int, seconds: float) -> None:
        """``count`` cameras rendered in ``seconds``."""
        self.render_s += seconds
        self.renders += count

    def generation(self, seconds: float, rendered: int, render_seconds: float) -> None:
        """One generation done in ``seconds``, of which ``render_seconds`` went to
        the ``rendered`` cameras of its densify round."""
        self.generations_done += 1
        if self.generations_done in densify_generations(self.config.generations):
            self.densify_stale = rendered == 0
        self.rendered(rendered, render_seconds)
        self.search_s += seconds - render_seconds
        self.searched += 1

    def remaining(self) -> str:
        """"~H:MM:SS" left, "?" before any camera was rendered; "+ NSGA-II" while
        no generation was measured."""
        config = self.config
        when = densify_generations(config.generations)
        densify_left = 0 if self.densify_stale else (
            config.budget("densify_cameras") // len(when)) * sum(
            w > self.generations_done for w in when)
        cameras = self.library_left + densify_left + self.refine_left
        generations = config.generations - self.generations_done
        if cameras and not self.renders:
            return "?"
        seconds = cameras * self.render_s / max(self.renders, 1)
        seconds += generations * self.search_s / max(self.searched, 1)
        return f"~{hms(seconds)}" + (" + NSGA-II" if generations and not self.searched else "")


def hms(seconds: float) -> str:
    """``seconds`` as H:MM:SS, for the progress lines."""
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def history_csv(history: Sequence[dict[str, Any]]) -> str:
    """history.csv's text of the history's rows (history_row's dicts)."""
    buffer = io.StringIO()
    # every column of every row: a resumed run's checkpoint may predate a column
    columns = list(dict.fromkeys(key for row in history for key in row))
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(history)
    return buffer.getvalue()
