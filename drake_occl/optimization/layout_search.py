"""Searches that work on cached camera visibilities: seeding and refinement.

With per-camera visibility a layout made of cameras seen before costs a union
(well under a millisecond), and a new camera costs only its own renders. Two
searches around NSGA-II use that:

- :func:`greedy_swap` picks, from a library of candidate cameras rendered up
  front, the camera that helps most, one at a time, then swaps cameras while
  that helps (the classic heuristic for maximum coverage): good seeds for the
  evolutionary search, at no rendering cost beyond the library;
  :func:`neighbour_cameras` grows that library around the best layouts' cameras.
- :func:`refine` moves one camera of a layout at a time, anywhere (a pattern
  search with shrinking steps), rendering only the moved camera: it polishes
  what NSGA-II found to mounting precision; :func:`relocated` moves one camera
  far away, to start the pattern search again in another basin.

Both minimize a scalar score of a layout's (F, G) (move_scoring.chebyshev_score).
Their trials differ from a layout in one camera, so move_scoring.MoveScorer counts a
trial on the words that camera's old and new frusta reach only, with the scores of
a full count, and bounds most trials without counting them.
"""

from collections.abc import Sequence

import numpy as np

from drake_occl.config.layout import CameraPose
from drake_occl.evaluation.visibility_library import CameraKey, VisibilityLibrary, camera_key
from drake_occl.optimization.camera_encoding import camera_distances
from drake_occl.optimization.move_scoring import SCREEN_TOLERANCE, MoveScorer, score_of
from drake_occl.optimization.placement import CameraPlacementProblem

# Trials swap_search scores together: the ones after a block's first improvement are
# scored again against the new base, so a block is a batch, not the whole list.
SWAP_BLOCK = 64
def candidate_cameras(problem: CameraPlacementProblem, count: int, seed: int) -> np.ndarray:
    """(count, width) float64 camera rows to render up front (the encoding's
    ``candidate``: on the plane, three in four on the rim of the placement area facing
    inward, RimSampling's rule, the rest anywhere in the bounds looking down 30-90
    degrees; on mounts, anywhere on them facing inward), rounded to mountable values
    (1 cm, 0.1 degree)."""
    rng = np.random.default_rng(seed)
    encoding = problem.encoding
    cameras = [encoding.candidate(k, rng) for k in range(count)]
    return np.array(cameras).reshape(-1, encoding.width)


def neighbour_cameras(problem: CameraPlacementProblem, cameras: np.ndarray, count: int,
                      scale: float = 1.0, known: np.ndarray | tuple = ()) -> np.ndarray:
    """Up to ``count`` cameras next to the given (K, width) ones, in their order, that
    are not ``known`` (L, width) already: each moved by plus and minus ``scale`` times
    the encoding's ``neighbour_steps`` (on the plane 0.1 m, 0.1 m, 3 and 6 degrees) in
    one variable."""
    encoding = problem.encoding
    found, seen = [], {tuple(c) for c in cameras} | {tuple(c) for c in known}
    for camera in cameras:
        for k in range(encoding.width):
            for sign in (1.0, -1.0):
                moved = np.array(camera, dtype=float)
                moved[k] += sign * scale * encoding.neighbour_steps[k]
                moved = encoding.mountable(moved)
                if tuple(moved) not in seen:
                    seen.add(tuple(moved))
                    found.append(moved)
                    if len(found) == count:
                        return np.array(found)
    return np.array(found).reshape(-1, encoding.width)


def greedy_swap(problem: CameraPlacementProblem, candidates: np.ndarray, num_cameras: int,
                weights: np.ndarray | None = None, max_passes: int = 4) -> np.ndarray:
    """A layout of ``num_cameras`` of the ``candidates`` (L, width), built greedily and
    improved by swaps (:func:`swap_search`). The candidates should be in the
    evaluator's library already; those it gave up (a library smaller than the
    candidates) are rendered again. Returns the decision vector (width * num_cameras,)."""
    chosen: list[np.ndarray] = []
    cameras = problem.layout(candidates.ravel()).cameras
    scorer = None
    for _ in range(num_cameras):
        scorer = MoveScorer(problem, np.concatenate([np.empty(0), *chosen]), weights, scorer)
        chosen.append(candidates[_argmin(problem.evaluator.library, cameras, scorer,
                                         len(chosen))])
    return swap_search(problem, np.concatenate(chosen), candidates, weights, max_passes)


def swap_search(problem: CameraPlacementProblem, x: np.ndarray, candidates: np.ndarray,
                weights: np.ndarray | None = None, max_passes: int = 4) -> np.ndarray:
    """Swaps single cameras of layout ``x`` (width * M,) for ``candidates`` (L, width)
    while that lowers the score, for at most ``max_passes`` passes over the cameras:
    camera i takes the first candidate, in order, that improves the layout, then the
    search goes on from the next candidate. The trials of one base are scored
    together (MoveScorer.screen). Returns the decision vector."""
    chosen = list(np.asarray(x, dtype=float).reshape(-1, problem.width))
    cameras = problem.layout(candidates.ravel()).cameras
    best = score_of(problem, np.concatenate(chosen), weights)
    scorer = MoveScorer(problem, np.concatenate(chosen), weights)
    for _ in range(max_passes):
        improved = False
        for i in range(len(chosen)):
            start = 0
            while start < len(candidates):  # a block of trials at a time
                found = _first_below(problem.evaluator.library,
                                     cameras[start:start + SWAP_BLOCK], scorer, i,
                                     best - 1e-12)
                if found is None:
                    start += SWAP_BLOCK
                    continue
                k, best = start + found[0], found[1]
                chosen[i], improved = candidates[k], True
                scorer = MoveScorer(problem, np.concatenate(chosen), weights, scorer)
                start = k + 1
        if not improved:
            break
    return np.concatenate(chosen)


def relocated(problem: CameraPlacementProblem, x: np.ndarray, camera: int,
              candidates: np.ndarray, min_distance: float) -> np.ndarray | None:
    """Layout ``x`` (width * M,) with camera ``camera`` moved to the best of the
    ``candidates`` (L, width) that lie at least ``min_distance`` (camera_distances)
    from where it was: a large move out of a local optimum. It chooses among those
    the library holds, and renders those it gave up again only when it holds none
    of them: a kick needs a far camera, not the best of every far one (at 2 cm, the
    NSGA-II library's thousand cameras outgrow the library).
    Returns the decision vector, or None when no candidate is that far."""
    encoding = problem.encoding
    library = problem.evaluator.library
    cameras = np.asarray(x, dtype=float).reshape(-1, encoding.width)
    far = candidates[camera_distances(cameras[camera], candidates, encoding.scale,
                                      encoding.yaw_index)[0] >= min_distance]
    if not len(far):
        return None
    far_cameras = problem.layout(far.ravel()).cameras
    held = [k for k, c in enumerate(far_cameras) if c in library]
    if held:
        far, far_cameras = far[held], [far_cameras[k] for k in held]
    best = _argmin(library, far_cameras, MoveScorer(problem, x), camera)
    return np.concatenate([*cameras[:camera], far[best], *cameras[camera + 1:]])


# Trials counted at a time where a screen leaves them in doubt.
ARGMIN_BATCH = 32


def _argmin(library: VisibilityLibrary, cameras: Sequence[CameraPose], scorer: MoveScorer,
            index: int) -> int:
    """The first of ``cameras`` with the least score at ``index`` (np.argmin of
    MoveScorer.scores): screened, then counted where a trial's lower bound lies
    within the tolerance of the least score known (those with the least bounds
    first, ARGMIN_BATCH at a time); counted in batches (_scores_in_batches) where
    the library does not hold them all."""
    if not _all_held(library, cameras, scorer, index):
        return int(np.argmin(_scores_in_batches(library, cameras, scorer, index)))
    scores, exact, lower = scorer.screen(index, cameras, None)
    while True:
        doubt = np.flatnonzero(~exact & (lower <= scores.min() + SCREEN_TOLERANCE))
        if not len(doubt):
            return int(np.argmin(scores))
        doubt = doubt[np.argsort(lower[doubt], kind="stable")[:ARGMIN_BATCH]]
        scores[doubt] = scorer.scores(index, [cameras[int(k)] for k in doubt])
        exact[doubt], lower[doubt] = True, scores[doubt]


def _first_below(library: VisibilityLibrary, cameras: Sequence[CameraPose],
                 scorer: MoveScorer, index: int, threshold: float
                 ) -> tuple[int, float] | None:
    """(k, score): the first of ``cameras`` whose score at ``index`` is below
    ``threshold``, as MoveScorer.scores would find it, or None: screened, then
    counted in order, ARGMIN_BATCH at a time, where a trial's lower bound lies below
    the threshold."""
    if not _all_held(library, cameras, scorer, index):
        scores = _scores_in_batches(library, cameras, scorer, index)
        exact, lower = np.ones(len(scores), dtype=bool), scores
    else:
        scores, exact, lower = scorer.screen(index, cameras, threshold)
    order = np.flatnonzero(lower < threshold)
    for start in range(0, len(order), ARGMIN_BATCH):
        batch = order[start:start + ARGMIN_BATCH]
        todo = batch[~exact[batch]]
        if len(todo):
            scores[todo] = scorer.scores(index, [cameras[int(k)] for k in todo])
        below = batch[scores[batch] < threshold]
        if len(below):
            return int(below[0]), float(scores[below[0]])
    return None


def _all_held(library: VisibilityLibrary, cameras: Sequence[CameraPose], scorer: MoveScorer,
              index: int) -> bool:
    """Whether the library holds the trial cameras and the camera they replace."""
    return all(camera in library for camera in [*cameras, *scorer.cameras[index:index + 1]])


def _scores_in_batches(library: VisibilityLibrary, cameras: Sequence[CameraPose],
                       scorer: MoveScorer, index: int) -> np.ndarray:
    """(len(cameras),) float64: MoveScorer.scores of camera ``index`` replaced by each
    camera: first of those the library holds, then of those it gave up (a library
    that holds fewer than all of them), rendered again in batches of half of what it
    holds rather than one by one, each round scoring the ones it holds then: the
    same scores, and never more cameras kept at once than the library held."""
    scores = np.empty(len(cameras))
    todo = list(range(len(cameras)))
    while todo:
        library.ensure(scorer.cameras[index:index + 1])  # the camera they replace
        held = [k for k in todo if cameras[k] in library]
        if held:
            scores[held] = scorer.scores(index, [cameras[k] for k in held])
            done = set(held)
            todo = [k for k in todo if k not in done]
        if todo:
            library.ensure([cameras[k] for k in todo[:max(1, len(library) // 2)]])
    return scores


def refine(problem: CameraPlacementProblem, x: np.ndarray, new_cameras: int
           ) -> tuple[np.ndarray, float]:
    """Moves one camera at a time while the score (chebyshev_score, the worst
    objective) improves, rendering at most ``new_cameras`` cameras. A round tries
    one camera moved by plus and minus the step in each variable and takes the best
    improving move; the cameras take turns, and the steps halve once no camera
    improves at the current steps. The steps are the encoding's (on the plane: from
    0.2 m, 0.2 m, 4 and 8 degrees down to 1 cm and 0.25 degrees).

    A camera's trials depend on its own variables only, and the steps hold until
    every camera has failed in turn: the trials of the rounds ahead are rendered in
    one batch (:func:`_render_ahead`), as many rounds as surely come before the
    steps halve or the budget runs out, so workers render large chunks of
    neighbours; each round counts the renders it would have made alone, and the
    search is the same as round by round.

    Returns (x, score): the refined decision vector and its score.
    """
    x = np.asarray(x, dtype=float).copy()
    library = problem.evaluator.library
    encoding = problem.encoding
    steps, min_steps = encoding.refine_start_steps.copy(), encoding.refine_min_steps
    best = score_of(problem, x)
    scorer = MoveScorer(problem, x)
    spent, camera, stalled = 0, 0, 0
    ahead: dict[int, int] = {}  # camera -> the renders of its round, rendered ahead
    while spent < new_cameras and np.any(steps >= min_steps):
        if camera not in ahead:
            ahead = _render_ahead(problem, x, camera, steps, new_cameras - spent,
                                  problem.num_cameras - stalled)
        trials = _refine_trials(problem, x, camera, steps)
        before = library.misses
        library.ensure([problem.layout(t).cameras[camera] for t in trials])
        scores = (scorer.scores(camera, [problem.layout(t).cameras[camera] for t in trials])
                  if trials else np.empty(0))  # in one count
        spent += ahead.pop(camera) + library.misses - before
        best_trial = int(np.argmin(scores)) if len(scores) else -1
        if best_trial >= 0 and scores[best_trial] < best - 1e-12:
            x, best, stalled = trials[best_trial], float(scores[best_trial]), 0
            scorer = MoveScorer(problem, x)
        else:
            stalled += 1
            if stalled == problem.num_cameras:
                steps, stalled = steps / 2, 0
        camera = (camera + 1) % problem.num_cameras
    return x, best


def _refine_trials(problem: CameraPlacementProblem, x: np.ndarray, camera: int,
                   steps: np.ndarray) -> list[np.ndarray]:
    """The layouts of a refine round: ``x`` with camera ``camera`` moved by plus and
    minus each step still at least the encoding's least, within bounds."""
    encoding = problem.encoding
    trials = []
    for k in np.flatnonzero(steps >= encoding.refine_min_steps):
        for sign in (1.0, -1.0):
            trial = x.copy()
            trial[encoding.width * camera + k] += sign * steps[k]
            trial = encoding.into_bounds(trial).ravel()
            if not np.array_equal(trial, x):
                trials.append(trial)
    return trials


def _render_ahead(problem: CameraPlacementProblem, x: np.ndarray, camera: int,
                  steps: np.ndarray, budget: int, rounds: int) -> dict[int, int]:
    """Renders in one batch the new trial cameras of the refine rounds of cameras
    ``camera``, ``camera`` + 1, ... (cyclic): at most ``rounds`` of them (the
    rounds before the steps may halve), each begun only while the renders of those
    before it stay below ``budget`` (as refine would begin it), and at most the
    library's batch. Returns {camera: the renders its round takes}."""
    library = problem.evaluator.library
    renders: dict[int, int] = {}
    batch: list[CameraPose] = []
    keys: set[CameraKey] = set()
    for r in range(rounds):
        moved = (camera + r) % problem.num_cameras
        if r and sum(renders.values()) >= budget:
            break
        new = []
        for trial in _refine_trials(problem, x, moved, steps):
            candidate = problem.layout(trial).cameras[moved]
            key = camera_key(candidate)
            if key not in keys and candidate not in library:
                keys.add(key)
                new.append(candidate)
        if r and len(batch) + len(new) > library.batch_cameras:
            break
        renders[moved] = len(new)
        batch += new
    library.ensure(batch)
    return renders
