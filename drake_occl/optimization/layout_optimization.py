"""Running the placement optimization, and the files a user reads afterwards.

A run (:func:`run_optimization` of a loaded Scenario and an
:class:`~drake_occl.config.optimizer_config.OptimizerConfig`, returning an
:class:`~drake_occl.optimization.optimization_results.OptimizationResult`) has four
stages, every one on the same cached per-camera visibilities
(:mod:`drake_occl.evaluation.visibility_library`):
1. the candidate library: ``optimizer.candidates`` cameras (mostly on the rim,
   facing inward, and the manual layouts' cameras) rendered up front, in parallel;
2. seeding: greedy-and-swap layouts from the library (from the candidates it holds,
   when they are more than its memory limit), for the worst objective and for each
   objective alone, join the manual layouts in the first population
   (:mod:`~drake_occl.optimization.seeding`, stages 1 and 2);
3. NSGA-II (a GA for one scenario) with the paper's operators, its offspring
   moved to the nearest library cameras (NearestCandidate), so that a generation
   renders nothing; ten times during the run the library grows by neighbours of
   the best layouts' cameras (``optimizer.densify_cameras`` in all, a round left
   out where the front has not moved for two rounds,
   :mod:`~drake_occl.optimization.densify`);
4. refinement: a pattern search moves one camera of a layout at a time, anywhere,
   rendering only the moved camera, from one basin after another (the
   population's distinct best layouts, then the best with a camera relocated)
   until ``optimizer.refine_cameras`` are spent
   (:mod:`~drake_occl.optimization.refinement`).
This module drives them, telling its progress (:mod:`~drake_occl.optimization.run_progress`).
The cycle_time objective (``optimizer.plan``) renders the plan's path samples as
poses of the same visibility library (evaluation/cycle_time.py) and seeds from the
scenarios' coverage; the stages are the same.

A run holds its folder locked (:mod:`drake_occl.optimization.run_folder`) and writes into it:
- ``checkpoint.npz`` after every generation: the population, the random
  generator's state, the counters, the NearestCandidate library and the history,
  as data (loading it runs no code), with the run's identity (the scenario's and
  its files' SHA-256, the settings); ``resume=True`` continues from it, refuses
  another run's checkpoint, and ends exactly where an uninterrupted run ends;
- ``history.csv``, ``pareto.json``, ``selected.yaml``, ``solutions/NNN.yaml``,
  ``pareto.png`` and ``convergence.png`` when it is done, all moved in together
  (``pareto.json`` last), never over a file the run did not write; resuming a
  finished run changes nothing, even files a user edited since.
"""


import dataclasses
import hashlib
import io
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.termination import get_termination

from drake_occl.assets.model_resolution import load_plan
from drake_occl.common.atomic_files import json_text, out_folder
from drake_occl.common.errors import InputError
from drake_occl.config.layout import Layout, layout_to_yaml, load_layout
from drake_occl.config.optimizer_config import OptimizerConfig, plan_file
from drake_occl.config.scenario import Scenario, check_scenario
from drake_occl.config.sensors import check_cost_prices, layout_cost
from drake_occl.evaluation.cycle_time import evaluators_with_plan, penalized
from drake_occl.evaluation.drop_one import drop_one_figures, worst_failure
from drake_occl.optimization.camera_encoding import camera_encoding
from drake_occl.optimization.checkpoint_checks import CheckpointShape
from drake_occl.optimization.densify import densify
from drake_occl.optimization.optimization_results import (
    Baseline,
    OptimizationResult,
    ParetoMember,
)
from drake_occl.optimization.placement import (
    OBJECTIVE_UNITS,
    CameraPlacementProblem,
    NearestCandidate,
    RimSampling,
    objective_names,
)
from drake_occl.optimization.refinement import refined_front
from drake_occl.optimization.run_folder import RunFolder, restore_checkpoint, run_identity
from drake_occl.optimization.run_progress import (
    FINITE_HISTORY_COLUMNS,
    RunClock,
    budgets_line,
    front_figures,
    history_columns,
    history_csv,
    history_row,
    progress_line,
)
from drake_occl.optimization.seeding import seed_layouts
from drake_occl.parallel.scenario_bundle import (
    bundle_loaded_scenario,
    bundle_scenario,
    edits_since_loading,
)
from drake_occl.parallel.visibility_workers import VisibilityWorkers


def make_algorithm(single: bool, population: int, seeds: list[np.ndarray] | tuple = (),
                   library: NearestCandidate | None = None) -> GA | NSGA2:
    """The paper's settings: SBX (0.9, eta 15), polynomial mutation (0.33, eta 20);
    a GA where ``single`` (one scenario, or the cycle time alone), else NSGA-II.

    The paper's mutation probability 0.33 is per variable (pymoo's ``prob_var``).
    ``seeds``: decision vectors that join the initial population (RimSampling);
    ``library``: the NearestCandidate repair that moves every new individual's
    cameras to rendered ones; the rest of the first population is drawn from it.
    """
    operators = dict(pop_size=population,
                     sampling=RimSampling(seeds, None if library is None else library.cameras),
                     crossover=SBX(prob=0.9, eta=15), mutation=PM(prob=1.0, prob_var=0.33, eta=20),
                     eliminate_duplicates=True)
    if library is not None:
        operators["repair"] = library
    return GA(**operators) if single else NSGA2(**operators)


class OptimizationSession:
    """What the runs of one process share: the evaluator with its visibility
    library, and the workers that render new cameras (``config.workers``
    processes, or the Dask cluster at ``config.dask``); for the cycle_time
    objective the CycleTimeEvaluator of ``config.plan`` (else None), whose path
    samples the evaluator, and so the workers, render after the scenarios' poses."""

    def __init__(self, scenario: Scenario, config: OptimizerConfig | None = None) -> None:
        config = scenario.optimizer if config is None else config
        path = plan_file(config, scenario.source)
        plan = None if path is None else load_plan(path, scenario.packages)
        self.evaluator, self.cycle_time = evaluators_with_plan(
            scenario, plan, path, max_bytes=int(config.library_mb * 2**20))
        # Workers load the scenario from a bundle of it and its files: a Dask worker
        # elsewhere sees neither our working directory nor the scenario's folder.
        in_process = config.workers == 1 and config.dask is None
        bundle = (bundle_scenario(scenario.source, scenario.packages) if in_process
                  else bundle_loaded_scenario(scenario))
        self.workers = VisibilityWorkers(bundle, scenario.workspace.voxel_size,
                                         self.evaluator.positions(), config.workers, config.dask,
                                         chunk=self.evaluator.renderer.chunk_cameras)
        self.evaluator.compute_with(self.workers.compute_many)

    def close(self) -> None:
        self.workers.close()


def run_optimization(scenario: Scenario, config: OptimizerConfig | None = None, *,
                     out: Path | str, resume: bool = False,
                     progress: Callable[[str], None] = print,
                     session: OptimizationSession | None = None) -> OptimizationResult:
    """Runs (or, with ``resume``, continues) an optimization of the loaded
    ``scenario`` and writes its folder ``out``, held locked while it runs.

    ``config``: the run's settings, by default the scenario's ``optimizer``
    (override fields with ``dataclasses.replace(scenario.optimizer, ...)``);
    ``progress`` is told each stage and generation; ``session``: an
    OptimizationSession to share (run_minimum_cameras), else one is made and
    closed here. A finished run's folder is reported, not written again. The
    scenario is checked as its file was (config.scenario.check_scenario), and ``out``
    refused where it is a file, before any work.
    """
    check_scenario(scenario, "run_optimization")
    out = out_folder(out, "run_optimization", "out")
    config, scaled = (scenario.optimizer if config is None else config).resolved(
        scenario.placement.count, scenario.pose_set_names())
    check_cost_prices(scenario)  # before any render
    plan = plan_file(config, scenario.source)
    if plan is not None:
        load_plan(plan, scenario.packages)  # refused before any work
    manual = manual_layouts(scenario, config.num_cameras(), progress)  # before the long part
    # The generation budget may grow (and the budgets scaled with it) and the workers
    # change: none of them changes the run.
    identity = _run_identity(scenario, config, scaled)
    same_run = {k: v for k, v in identity.items() if k not in ("generations", *scaled)}
    folder = RunFolder(out, run_identity(scenario.source, same_run,
                                         [path for path, _ in manual]
                                         + ([] if plan is None else [plan])))
    with folder.lock:
        checkpoint = folder.start(resume, checkpoint_shape(scenario, config))
        changed = folder.changed_since_finished()
        if (checkpoint is not None and checkpoint.generations_done >= config.generations
                and changed is not None):
            if "pareto.json" in changed:  # what the summary is read from
                raise InputError(folder.path / "pareto.json", None, "was changed or removed "
                                 "since the run finished, and a finished run is never written "
                                 "again: restore it, or run again in another folder")
            progress(f"{folder.path}: the run finished after {checkpoint.generations_done} "
                     "generations; nothing to do" + (
                         f" ({', '.join(changed)} changed since, left as is)"
                         if changed else ""))
            summary = json.loads((folder.path / "pareto.json").read_text())
            return OptimizationResult.from_json(folder.path, summary)
        folder.check_writable()
        own_session = OptimizationSession(scenario, config) if session is None else None
        try:
            return _run(session or own_session, config, scaled, identity, progress, manual,
                        folder, checkpoint)
        finally:
            if own_session is not None:
                own_session.close()


def checkpoint_shape(scenario: Scenario, config: OptimizerConfig) -> CheckpointShape:
    """What the checkpoint of a run of ``scenario`` with the resolved ``config`` holds:
    the cameras of the scenario's encoding, the population, up to ``generations``
    generations, the history of its objectives (checked before any work on resume)."""
    encoding = camera_encoding(scenario)
    names = objective_names(config.objective, [config.single] if config.single else
                            [s.name for s in scenario.scenarios])
    return CheckpointShape(config.num_cameras(), encoding.lo, encoding.hi, config.population,
                           config.generations,
                           history_columns(names, OBJECTIVE_UNITS[config.objective]),
                           FINITE_HISTORY_COLUMNS)


def _run_identity(scenario, config, scaled) -> dict:
    """The resolved settings as pareto.json and the run identity name them."""
    plan = plan_file(config, scenario.source)
    settings = {"scenario": str(Path(scenario.source).resolve()),
                "voxel_size": scenario.workspace.voxel_size,
                **dataclasses.asdict(config), "scaled": list(scaled),
                "plan": None if plan is None else str(plan.resolve())}
    for key in ("workers", "dask", "library_mb"):  # how, not what, is computed
        del settings[key]
    edits = edits_since_loading(scenario)  # what the files' hashes miss
    if edits is not None:
        settings["scenario_yaml_sha256"] = hashlib.sha256(edits.encode()).hexdigest()
    return settings


def _run(session, config, scaled, settings, progress, manual, folder, checkpoint):
    """run_optimization's work in its locked folder, from ``checkpoint`` (None: new).
    Returns the result, as written to pareto.json."""
    problem = CameraPlacementProblem(session.evaluator, config.num_cameras(),
                                     [config.single] if config.single else None,
                                     config.objective, session.cycle_time)
    single = bool(config.single) or problem.n_obj == 1
    termination = get_termination("n_gen", config.generations)
    clock = RunClock(config, library_rendered=checkpoint is not None,
                     generations_done=checkpoint.generations_done if checkpoint else 0)
    if checkpoint is None:
        progress(budgets_line(config, scaled))
        seeds, candidates = seed_layouts(problem, config, manual, progress, clock)
        algorithm = make_algorithm(single, config.population, seeds,
                                   NearestCandidate(candidates, problem.encoding))
        algorithm.setup(problem, termination=termination, seed=config.seed)
        history = []
    else:
        algorithm = make_algorithm(single, config.population, (),
                                   NearestCandidate(checkpoint.extra["library"],
                                                    problem.encoding))
        algorithm.setup(problem, termination=termination, seed=config.seed)
        history = restore_checkpoint(algorithm, checkpoint)  # refused in one line if unfit
        progress(budgets_line(config, scaled))
    library = session.evaluator.library
    started = time.monotonic()
    # A resumed run's elapsed time and cameras rendered go on from its checkpoint's
    # (the cameras it needs are rendered again, and counted).
    elapsed_before = history[-1]["elapsed_s"] if history else 0.0
    checkpoint_rendered = history[-1]["cameras_rendered"] if history else 0
    rendered = library.misses if history else 0
    checkpoint_reused = history[-1].get("renders_reused", 0) if history else 0
    reused = session.evaluator.renders_reused if history else 0
    while algorithm.has_next():
        generation_started = time.monotonic()
        algorithm.next()
        misses_before, densify_started = library.misses, time.monotonic()
        figures = front_figures(algorithm, problem)
        densify(problem, algorithm, config, len(history) + 1, progress, history, figures)
        history.append(history_row(
            algorithm, problem, len(history) + 1,
            elapsed_before + time.monotonic() - started,
            checkpoint_rendered + library.misses - rendered,
            checkpoint_reused + session.evaluator.renders_reused - reused, figures))
        folder.save(algorithm, history, extra={"library": algorithm.repair.cameras})
        clock.generation(time.monotonic() - generation_started,
                         library.misses - misses_before, time.monotonic() - densify_started)
        progress(progress_line(history, config.generations, clock,
                               time.monotonic() - started, problem.objective_names,
                               problem.unit))
    front = refined_front(problem, algorithm, config, progress, clock)
    return _write_results(folder, front, problem, history, settings, manual, library)


def select_solution(F: np.ndarray | list) -> int:
    """Index of the minimax solution of a front: the least uncovered percent in its
    worst scenario, ties broken by the mean over the scenarios (the least cycle time,
    where that is the one objective). The objectives share one unit (percent of the
    same work space), so they compare as they are, and a safety system is as good as
    its worst scenario."""
    F = np.asarray(F, dtype=float)
    return int(np.lexsort((F.mean(axis=1), F.max(axis=1)))[0])


SELECTION_RULE = ("minimax: the feasible solution whose worst scenario leaves the least "
                  "uncovered percent, ties broken by the mean over the scenarios")
# The same rule where the cycle time is the one objective besides a cost.
CYCLE_SELECTION_RULE = ("the feasible solution with the least cycle time (a protective stop "
                        "penalized: CycleTimeEvaluator.penalized_cycle)")


def _write_results(folder, front, problem, history, settings, manual, library):
    """Publishes the solution files, pareto.json, history.csv and the pictures into a
    RunFolder; returns the result pareto.json holds. ``front``: [(x, F, G)] of the final
    solutions; ``settings``: the run's resolved settings (_run_identity)."""
    members, files = [], {}
    for i, (x, _, G) in enumerate(front):
        layout = problem.layout(x)
        uncovered, critical = problem.layout_figures(layout)  # every scenario
        members.append(ParetoMember(
            layout, uncovered, critical, bool(np.all(G <= 0)),
            folder.path / f"solutions/{i:03d}.yaml",
            layout_cost(problem.evaluator.scenario, layout) if problem.has_cost else None,
            worst_failure(drop_one_figures(problem.evaluator, layout))
            if problem.objective == "drop_one" else None, _cycle_json(problem, layout)))
        files[f"solutions/{i:03d}.yaml"] = layout_to_yaml(layout)
    feasible = [i for i, m in enumerate(members) if m.feasible]
    candidates = feasible or list(range(len(members)))
    # The uncovered percents (intact or one camera down) or the cycle time, not the cost.
    F = [problem.coverage(front[i][1]) for i in candidates]
    selected = candidates[select_solution(F)]
    files["selected.yaml"] = files[f"solutions/{selected:03d}.yaml"]
    result = OptimizationResult(
        folder.path, scenario=settings["scenario"], cameras=settings["cameras"],
        algorithm="GA" if settings["single"] or problem.n_obj == 1 else "NSGA-II",
        population=settings["population"], generations=settings["generations"],
        seed=settings["seed"], voxel_size=settings["voxel_size"],
        candidates=settings["candidates"], densify_cameras=settings["densify_cameras"],
        refine_cameras=settings["refine_cameras"],
        objective=settings["objective"], objectives=problem.all_objective_names,
        regions=problem.region_names, plan=settings["plan"],
        front=members, selected_index=selected,
        selection_rule=SELECTION_RULE if problem.cycle_time is None else CYCLE_SELECTION_RULE,
        baselines=_baselines(manual, problem),
        visibility_library=library.statistics(),
        renders=problem.evaluator.render_counts())
    pareto = result.as_json()
    files["history.csv"] = history_csv(history)
    from drake_occl.visualization.optimization_plots import save_convergence_plot, save_pareto_plot
    for name, save in (("pareto.png", lambda f: save_pareto_plot(f, pareto)),
                       ("convergence.png", lambda f: save_convergence_plot(
                           f, history, problem.objective_names, problem.unit))):
        picture = io.BytesIO()
        save(picture)
        files[name] = picture.getvalue()
    files["pareto.json"] = json_text(pareto, folder.path / "pareto.json", indent=1)
    folder.publish(files)
    return result


def manual_layouts(scenario: Scenario, num_cameras: int,
                   progress: Callable[[str], None] | None = None) -> list[tuple[Path, Layout]]:
    """(path, Layout) of the layout files next to the scenario (``layouts/*.yaml``) with
    that many cameras; files there that are no valid layouts are passed over, and
    ``progress`` is told why."""
    found = []
    for path in sorted((Path(scenario.source).parent / "layouts").glob("*.yaml")):
        try:
            layout = load_layout(path)
        except InputError as error:
            if progress is not None:
                progress(f"not a warm start, passed over: {error}")
            continue
        if len(layout.cameras) == num_cameras:
            found.append((path, layout))
    return found


def _baselines(manual, problem):
    """The manual layouts' figures, to compare the solutions with."""
    baselines = []
    for path, layout in manual:
        uncovered, critical = problem.layout_figures(layout)
        baselines.append(Baseline(path, uncovered, critical, _cycle_json(problem, layout)))
    return baselines


def _cycle_json(problem, layout):
    """A layout's cycle time as pareto.json lists it, with the cycle_time objective:
    CycleTimeResult.as_json() and ``penalized_cycle_s`` (the objective's value); None
    with another objective."""
    if problem.cycle_time is None:
        return None
    result = problem.cycle_time.evaluate(layout)
    return {**result.as_json(), "penalized_cycle_s": penalized(result)}

