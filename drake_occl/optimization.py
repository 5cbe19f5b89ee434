"""Running the placement optimization: NSGA-II (or a GA for one scenario), with
checkpoints, parallel evaluation and the files a user reads afterwards.

A run writes into its folder (every file atomically):
- ``checkpoint.pkl`` after every generation: the pymoo algorithm (with its random
  generator) and the history so far, pickled with dill as pymoo advises (its
  operators hold closures that pickle cannot take); ``resume=True`` continues from it and ends
  exactly where an uninterrupted run ends;
- ``history.csv``, ``pareto.json``, ``selected.yaml``, ``solutions/NNN.yaml``,
  ``pareto.png`` and ``convergence.png`` when it is done.
"""

import csv
import dataclasses
import io
import json
import multiprocessing
import time
from pathlib import Path

import dill
import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.problem import LoopedElementwiseEvaluation
from pymoo.decomposition.asf import ASF
from pymoo.indicators.hv import HV
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.parallelization import DaskParallelization, StarmapParallelization
from pymoo.termination import get_termination

from drake_occl.atomic_files import write_atomic
from drake_occl.errors import InputError
from drake_occl.layout import layout_to_yaml, load_layout
from drake_occl.placement import (
    CameraPlacementProblem,
    RimSampling,
    layout_from_vector,
    vector_from_layout,
)
from drake_occl.scenario import load_scenario

RUN_FILES = ("checkpoint.pkl", "pareto.json", "history.csv", "selected.yaml")


@dataclasses.dataclass
class OptimizationSettings:
    """What ``drake-occl optimize`` was asked; None means the scenario file's value."""

    scenario: str
    out: str
    cameras: int | None = None
    generations: int | None = None
    population: int | None = None
    seed: int | None = None
    voxel_size: float | None = None
    workers: int = 1
    dask: str | None = None
    resume: bool = False
    single: str | None = None
    warm_start: bool = True


def make_algorithm(single, population, seeds=()):
    """The paper's settings: SBX (0.9, eta 15), polynomial mutation (0.33, eta 20).

    The paper's mutation probability 0.33 is per variable (pymoo's ``prob_var``).
    ``seeds``: decision vectors that join the initial population (RimSampling).
    """
    operators = dict(pop_size=population, sampling=RimSampling(seeds),
                     crossover=SBX(prob=0.9, eta=15), mutation=PM(prob=1.0, prob_var=0.33, eta=20),
                     eliminate_duplicates=True)
    return GA(**operators) if single else NSGA2(**operators)


class _Runner:
    """The evaluation runner of a run: in process, a process pool, or Dask."""

    def __init__(self, workers, dask_address):
        self.pool = self.client = None
        if dask_address:
            self.client = _connect_dask(dask_address)
            self.runner = DaskParallelization(self.client)
        elif workers > 1:
            self.pool = multiprocessing.get_context("spawn").Pool(workers)
            self.runner = StarmapParallelization(self.pool.starmap)
        else:
            self.runner = None

    def close(self):
        if self.pool is not None:
            self.pool.terminate()
        if self.client is not None:
            self.client.close()


def _connect_dask(address):
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--dask", None, "needs dask.distributed (pip install "
                         "'drake-occl[dask]')") from None
    try:
        return Client(address, timeout=10)
    except Exception as error:  # OSError, TimeoutError, ValueError by address form
        raise InputError("--dask", None, f"cannot reach the Dask scheduler at '{address}': "
                         f"{type(error).__name__}") from None


def run_optimization(settings, progress=print):
    """Runs (or resumes) an optimization and writes its folder. Returns the pareto dict."""
    scenario = load_scenario(filename=settings.scenario, voxel_size=settings.voxel_size)
    config = _resolved_config(settings, scenario)
    manual = manual_layouts(scenario, config["cameras"])  # read before the long part
    out = Path(settings.out)
    checkpoint_path = out / "checkpoint.pkl"
    state = _start_or_resume(settings, config, out, checkpoint_path)
    runner = _Runner(settings.workers, settings.dask)
    try:
        problem = CameraPlacementProblem(
            settings.scenario, config["cameras"], settings.voxel_size,
            [settings.single] if settings.single else None,
            elementwise_runner=runner.runner or LoopedElementwiseEvaluation())
        if state is None:
            seeds = ([vector_from_layout(layout) for _, layout in manual]
                     if config["warm_start"] else [])
            algorithm = make_algorithm(settings.single, config["population"], seeds)
            algorithm.setup(problem, termination=get_termination("n_gen", config["generations"]),
                            seed=config["seed"])
            history = []
        else:
            algorithm, history = state["algorithm"], state["history"]
            algorithm.problem = problem
        algorithm.termination = get_termination("n_gen", config["generations"])
        started = time.monotonic()
        done_before = len(history)
        while algorithm.has_next():
            algorithm.next()
            history.append(_history_row(algorithm, problem, len(history) + 1,
                                        time.monotonic() - started))
            write_atomic(checkpoint_path, dill.dumps(
                {"config": config, "algorithm": algorithm, "history": history}))
            progress(_progress_line(history, config["generations"], done_before,
                                    time.monotonic() - started, problem.objective_names))
        pareto = _write_results(out, algorithm, problem, history, scenario, config, manual)
    finally:
        runner.close()
    return pareto


def _resolved_config(settings, scenario):
    opt = scenario.optimizer
    config = {
        "scenario": str(Path(settings.scenario).resolve()),
        "cameras": _given(settings.cameras, scenario.placement.count),
        "population": _given(settings.population, opt.population),
        "generations": _given(settings.generations, opt.generations),
        "seed": _given(settings.seed, opt.seed),
        "voxel_size": scenario.workspace.voxel_size,
        "single": settings.single,
        "warm_start": settings.warm_start,
    }
    for key, least in (("cameras", 1), ("population", 2), ("generations", 1)):
        if config[key] < least:
            raise InputError(f"--{key}", None, f"must be at least {least}, got {config[key]}")
    if settings.workers < 1:
        raise InputError("--workers", None, f"must be at least 1, got {settings.workers}")
    return config


def _given(value, default):
    """A command-line value, or the scenario file's when the option was not given."""
    return default if value is None else value


def _start_or_resume(settings, config, out, checkpoint_path):
    """The checkpoint state to resume from, or None for a fresh run."""
    taken = [name for name in RUN_FILES if (out / name).exists()]
    if not settings.resume:
        if taken:
            raise InputError(out, None, f"holds another run's files ({', '.join(taken)}); "
                             "pass --resume to continue it or choose another folder")
        out.mkdir(parents=True, exist_ok=True)
        return None
    if not checkpoint_path.exists():
        raise InputError(checkpoint_path, None, "no checkpoint to resume from")
    try:
        state = dill.loads(checkpoint_path.read_bytes())
    except Exception as error:  # a truncated or foreign file: whatever unpickling raises
        raise InputError(checkpoint_path, None, f"is not a readable checkpoint "
                         f"({type(error).__name__}); start a new run in another folder") from None
    saved = dict(state["config"], generations=config["generations"])
    if saved != config:
        changed = sorted(k for k in config if saved.get(k) != config[k])
        raise InputError(checkpoint_path, None, f"was made with other settings ({changed}); "
                         "resume with the same ones")
    return state


def _history_row(algorithm, problem, generation, elapsed):
    # algorithm.opt: the feasible non-dominated solutions (the least infeasible if none).
    feasible = [ind for ind in algorithm.opt if ind.feas]
    F = np.array([ind.F for ind in feasible]).reshape(-1, problem.n_obj)
    row = {"generation": generation, "evaluations": algorithm.evaluator.n_eval,
           "elapsed_s": round(elapsed, 3), "feasible_front": len(feasible)}
    for k, name in enumerate(problem.objective_names):
        row[f"best_{name}_pct"] = float(F[:, k].min()) if len(F) else float("nan")
    row["hypervolume"] = float(HV(ref_point=np.full(problem.n_obj, 100.0))(F)) if len(F) else 0.0
    return row


def _progress_line(history, generations, done_before, elapsed, names):
    row = history[-1]
    done_now = len(history) - done_before
    remaining = elapsed / done_now * (generations - len(history))
    best = ", ".join(f"{n} {row[f'best_{n}_pct']:.2f} %" for n in names)
    return (f"generation {row['generation']}/{generations}  evaluations {row['evaluations']}  "
            f"elapsed {_clock(elapsed)}  remaining ~{_clock(remaining)}  best: {best}")


def _clock(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def select_solution(F):
    """Index of the balanced compromise of a front: equal-weight ASF on objectives
    normalized to the front's ideal and nadir (pymoo's decomposition)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 1:
        return 0
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    span = np.where(nadir - ideal > 0, nadir - ideal, 1.0)
    weights = np.full(F.shape[1], 1.0 / F.shape[1])
    return int(np.argmin(ASF().do((F - ideal) / span, weights)))


SELECTION_RULE = ("balanced compromise: the feasible solution minimizing the equal-weight "
                  "achievement scalarizing function (pymoo ASF) of the objectives normalized "
                  "to the front's ideal and nadir points")


def _write_results(out, algorithm, problem, history, scenario, config, manual):
    front = sorted(algorithm.opt, key=lambda ind: tuple(ind.F))
    solutions = []
    (out / "solutions").mkdir(exist_ok=True)
    for stale in (out / "solutions").glob("*.yaml"):  # from an earlier end of this run
        stale.unlink()
    for i, ind in enumerate(front):
        layout = layout_from_vector(problem.placement, ind.X)
        figures = ind.get("figures")
        if set(figures["uncovered_pct"]) != {s.name for s in scenario.scenarios}:
            uncovered, critical = problem.layout_figures(layout)  # every scenario
            figures = {"uncovered_pct": uncovered, "critical": critical}
        solutions.append({"layout": dataclasses.asdict(layout), **figures,
                          "feasible": bool(ind.feas), "file": f"solutions/{i:03d}.yaml"})
        write_atomic(out / "solutions" / f"{i:03d}.yaml", layout_to_yaml(layout))
    feasible = [i for i, s in enumerate(solutions) if s["feasible"]]
    candidates = feasible or list(range(len(solutions)))
    F = [[solutions[i]["uncovered_pct"][n] for n in problem.objective_names] for i in candidates]
    selected = candidates[select_solution(F)]
    write_atomic(out / "selected.yaml", (out / solutions[selected]["file"]).read_text())
    pareto = {
        "scenario": config["scenario"], "cameras": config["cameras"],
        "algorithm": "GA" if config["single"] else "NSGA-II",
        "population": config["population"], "generations": config["generations"],
        "seed": config["seed"], "voxel_size": config["voxel_size"],
        "objectives": problem.objective_names, "regions": problem.region_names,
        "solutions": solutions, "selected": selected, "selection_rule": SELECTION_RULE,
        "baselines": _baselines(manual, problem),
    }
    write_atomic(out / "pareto.json", json.dumps(pareto, indent=1))
    write_atomic(out / "history.csv", _history_csv(history))
    from drake_occl.optimization_plots import save_convergence_plot, save_pareto_plot
    save_pareto_plot(out / "pareto.png", pareto)
    save_convergence_plot(out / "convergence.png", history, problem.objective_names)
    return pareto


def manual_layouts(scenario, num_cameras):
    """(path, Layout) of the layout files next to the scenario (``layouts/*.yaml``) with
    that many cameras; files there that are no layouts are passed over."""
    found = []
    for path in sorted((Path(scenario.source).parent / "layouts").glob("*.yaml")):
        try:
            layout = load_layout(path)
        except InputError:
            continue
        if len(layout.cameras) == num_cameras:
            found.append((path, layout))
    return found


def _baselines(manual, problem):
    """The manual layouts' figures, to compare the solutions with."""
    baselines = []
    for path, layout in manual:
        uncovered, critical = problem.layout_figures(layout)
        baselines.append({"file": str(path), "uncovered_pct": uncovered, "critical": critical})
    return baselines


def _history_csv(history):
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(history[0]))
    writer.writeheader()
    writer.writerows(history)
    return buffer.getvalue()
