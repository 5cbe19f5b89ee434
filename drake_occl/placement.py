"""The camera placement problem (Section IV) as a pymoo ``ElementwiseProblem``.

Decision vector: per camera ``[x, y, pitch_deg, yaw_deg]`` inside the scenario's
``placement`` bounds, at the fixed height and roll. It is kept in the layout
file's own units so that a candidate and the layout file written for it go
through the one conversion (``camera_transform``) that ``detect`` uses too: the
figures the optimizer reports are exactly those ``detect`` gives.

Objectives: per scenario, the uncovered share of the work space in percent,
aggregated over its poses by its ``aggregate`` rule. Constraints (pymoo's
convention, positive = violated): per scenario and critical region, how far the
region's covered ratio in the scenario's least covered pose for it falls short
of the region's ``min_covered``.
"""

import warnings

import numpy as np
from pymoo.core.problem import ElementwiseProblem
from pymoo.core.sampling import Sampling

from drake_occl.errors import InputError
from drake_occl.evaluation import LayoutEvaluator
from drake_occl.layout import CameraPose, Layout
from drake_occl.scenario import load_scenario

# Covered ratios are sums of float volumes: allow their rounding in G <= 0.
COVERAGE_SLACK = 1e-9

_EVALUATORS = {}


def shared_evaluator(scenario_path, voxel_size, num_cameras) -> LayoutEvaluator:
    """This process's LayoutEvaluator for a scenario file: built once, then reused.

    Worker processes (``--workers``, Dask) get the problem by pickling, without
    an evaluator, and build their own here on first use.
    """
    key = (str(scenario_path), voxel_size, num_cameras)
    if key not in _EVALUATORS:
        _EVALUATORS[key] = LayoutEvaluator(
            load_scenario(filename=scenario_path, voxel_size=voxel_size), num_cameras)
    return _EVALUATORS[key]


def placement_bounds(placement, num_cameras):
    """(xl, xu): (4 * num_cameras,) float64 bounds of the decision vector."""
    lo = [placement.x[0], placement.y[0], placement.pitch_deg[0], placement.yaw_deg[0]]
    hi = [placement.x[1], placement.y[1], placement.pitch_deg[1], placement.yaw_deg[1]]
    return np.tile(lo, num_cameras).astype(float), np.tile(hi, num_cameras).astype(float)


def layout_from_vector(placement, x) -> Layout:
    """The layout of a decision vector (4 * num_cameras,)."""
    x = np.asarray(x, dtype=float).reshape(-1, 4)
    return Layout([
        CameraPose(name=f"cam{i}", position=[float(px), float(py), float(placement.height)],
                   yaw_deg=float(yaw), pitch_deg=float(pitch), roll_deg=float(placement.roll_deg))
        for i, (px, py, pitch, yaw) in enumerate(x)])


def vector_from_layout(layout) -> np.ndarray:
    """The decision vector of a layout (its heights and rolls are dropped)."""
    return np.array([[c.position[0], c.position[1], c.pitch_deg, c.yaw_deg]
                     for c in layout.cameras], dtype=float).ravel()


def scenario_figures(results, region_names):
    """Per scenario: uncovered percent (its aggregate) and, per region, the lowest
    covered ratio over its poses. Returns (uncovered {name: pct}, critical {name: {region: r}})."""
    uncovered = {r.name: r.summary.uncovered_pct for r in results}
    critical = {r.name: {region: min(p.stats.critical[region] for p in r.poses)
                         for region in region_names} for r in results}
    return uncovered, critical


class CameraPlacementProblem(ElementwiseProblem):
    """Where to put ``num_cameras`` cameras so that the given scenarios stay covered.

    ``objectives``: the names of the scenarios to optimize (all by default); a
    single name gives the paper's single-scenario problem. Evaluation needs only
    the scenario file's path, so the problem pickles to worker processes.
    """

    def __init__(self, scenario_path, num_cameras, voxel_size=None, objectives=None,
                 **kwargs):
        scenario = load_scenario(filename=scenario_path, voxel_size=voxel_size)
        if num_cameras < 1:
            raise InputError("--cameras", None, f"needs at least one camera, got {num_cameras}")
        names = [s.name for s in scenario.scenarios]
        if not names:
            raise InputError(scenario.source, "scenarios", "there is no scenario to optimize")
        objectives = list(names if objectives is None else objectives)
        for name in objectives:
            if name not in names:
                raise InputError("--single", None,
                                 f"unknown scenario '{name}' (the file has {names})")
        if len(objectives) > 3:
            warnings.warn(f"{len(objectives)} objectives: NSGA-II works best with up to three "
                          "(the paper keeps three); consider aggregating scenarios",
                          stacklevel=2)
        self.scenario_path = str(scenario_path)
        self.voxel_size = voxel_size
        self.num_cameras = num_cameras
        self.placement = scenario.placement
        self.objective_names = objectives
        self.region_names = [r.name for r in scenario.critical_regions]
        self.region_minimum = {r.name: r.min_covered for r in scenario.critical_regions}
        xl, xu = placement_bounds(scenario.placement, num_cameras)
        super().__init__(n_var=4 * num_cameras, n_obj=len(objectives),
                         n_ieq_constr=len(objectives) * len(self.region_names),
                         xl=xl, xu=xu, **kwargs)

    def evaluator(self) -> LayoutEvaluator:
        return shared_evaluator(self.scenario_path, self.voxel_size, self.num_cameras)

    def layout_figures(self, layout, scenarios=None):
        """(uncovered, critical) of scenario_figures for a layout, on the named
        scenarios (every scenario by default)."""
        evaluator = self.evaluator()
        return scenario_figures(
            evaluator.evaluate_layout(layout, pose_sets=evaluator.pose_sets(scenarios)),
            self.region_names)

    def _evaluate(self, x, out, *args, **kwargs):
        # Only the objectives' scenarios: a single-scenario run renders its own poses.
        uncovered, critical = self.layout_figures(layout_from_vector(self.placement, x),
                                                  self.objective_names)
        out["figures"] = {"uncovered_pct": uncovered, "critical": critical}
        out["F"] = np.array([uncovered[name] for name in self.objective_names])
        out["G"] = np.array([self.region_minimum[region] - critical[name][region]
                             - COVERAGE_SLACK
                             for name in self.objective_names for region in self.region_names])


class RimSampling(Sampling):
    """Initial layouts: the given ``seeds`` first, then cameras on the rim of the
    placement area, facing inward.

    ``seeds``: decision vectors to start from (the user's manual layouts: a warm
    start, so the search refines what the user has), moved into the bounds.

    Our addition to the paper (which samples uniformly): mounting points at the
    cell's edge looking in are where coverage is usually found, so the search
    starts there and the first generations are not spent on cameras that look
    out of the cell or straight at a wall. Yaw is aimed at the area's centre
    with +-30 degrees of noise, pitch is uniform in 25-60 degrees (where the
    bounds allow); everything stays inside the bounds.
    """

    def __init__(self, seeds=()):
        super().__init__()
        self.seeds = [np.asarray(s, dtype=float) for s in seeds]

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        xl, xu = problem.xl.reshape(-1, 4), problem.xu.reshape(-1, 4)
        X = np.empty((n_samples, problem.n_var))
        seeds = self.seeds[:n_samples]
        for k, seed in enumerate(seeds):
            seed = seed.reshape(-1, 4).copy()
            seed[:, 3] = [_wrap_into(yaw, lo, hi) for yaw, lo, hi in zip(seed[:, 3], xl[:, 3],
                                                                          xu[:, 3])]
            X[k] = np.clip(seed, xl, xu).ravel()
        for k in range(len(seeds), n_samples):
            row = []
            for lo, hi in zip(xl, xu):
                x, y = _rim_point(lo[:2], hi[:2], random_state)
                centre = 0.5 * (lo[:2] + hi[:2])
                aim = np.degrees(np.arctan2(centre[1] - y, centre[0] - x))
                yaw = _wrap_into(aim + random_state.uniform(-30, 30), lo[3], hi[3])
                pitch_lo, pitch_hi = max(lo[2], 25.0), min(hi[2], 60.0)
                if pitch_lo > pitch_hi:
                    pitch_lo, pitch_hi = lo[2], hi[2]
                pitch = random_state.uniform(pitch_lo, pitch_hi)
                row += [x, y, pitch, yaw]
            X[k] = row
        return X


def _rim_point(lo, hi, random_state):
    """A point uniform on the boundary of the rectangle [lo, hi]."""
    w, h = hi - lo
    if w + h == 0:
        return lo
    s = random_state.uniform(0, 2 * (w + h))
    if s < w:
        return np.array([lo[0] + s, lo[1]])
    if s < w + h:
        return np.array([hi[0], lo[1] + s - w])
    if s < 2 * w + h:
        return np.array([hi[0] - (s - w - h), hi[1]])
    return np.array([lo[0], hi[1] - (s - 2 * w - h)])


def _wrap_into(angle, lo, hi):
    """An angle in degrees moved by whole turns into [lo, hi], or clipped to it."""
    for turns in (0, -360, 360):
        if lo <= angle + turns <= hi:
            return angle + turns
    return float(np.clip(angle, lo, hi))
