"""Seeding and refinement on cached camera visibilities, on the small optimization cell."""

import numpy as np
import pytest

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.evaluation.visibility_library import camera_key
from drake_occl.optimization import layout_search
from drake_occl.optimization.camera_encoding import camera_distances, layout_from_vector
from drake_occl.optimization.layout_search import (
    candidate_cameras,
    greedy_swap,
    refine,
    relocated,
    swap_search,
)
from drake_occl.optimization.move_scoring import SCREEN_TOLERANCE, MoveScorer, chebyshev_score
from drake_occl.optimization.placement import CameraPlacementProblem
from tests.cells import load_tool


@pytest.fixture
def problem(write_cell, optimization_cell_yaml):
    evaluator = LayoutEvaluator(load_scenario(filename=write_cell(optimization_cell_yaml())))
    return CameraPlacementProblem(evaluator, 2)


@pytest.fixture(scope="module")
def line_problem(tmp_path_factory):
    """Four cameras over a line of two default cells, and 16 rendered candidates: four
    looking straight down near the line's ends (their frusta share no voxel with the
    other end's), then 12 on the rim."""
    scenario, _ = load_tool("make_line").write_line(2, tmp_path_factory.mktemp("line"))
    problem = CameraPlacementProblem(LayoutEvaluator(load_scenario(filename=scenario)), 4)
    down = [[0.5, 1.6, 90, 0], [7.5, 1.6, 90, 0], [1.0, 1.2, 90, 0], [7.0, 2.0, 90, 0]]
    return problem, rendered(problem, np.concatenate([down, candidate_cameras(problem, 12, 2)]))


def score(problem, x):
    return chebyshev_score(*problem.objectives_of(layout_from_vector(problem.placement, x)))


def rendered(problem, cameras):
    problem.evaluator.library.ensure(
        layout_from_vector(problem.placement, cameras.ravel()).cameras)
    return cameras


def test_camera_distances_weigh_a_metre_as_20_degrees_and_wrap_yaw():
    a = np.array([[0.0, 0.0, 30.0, 179.0]])
    b = np.array([[0.0, 0.0, 30.0, -179.0], [3.0, 4.0, 30.0, 179.0], [0.0, 0.0, 50.0, 179.0]])
    assert camera_distances(a, b)[0] == pytest.approx([0.1, 5.0, 1.0])


def test_swap_search_takes_the_better_library_camera_and_never_worsens(problem):
    candidates = rendered(problem, candidate_cameras(problem, 12, 3))
    # Both cameras in one corner, looking out of the cell: little is seen.
    bad = np.array([0.0, 0.0, 10.0, -135.0, 0.05, 0.0, 10.0, -135.0])
    rendered(problem, bad.reshape(-1, 4))
    swapped = swap_search(problem, bad, candidates)
    assert score(problem, swapped) < score(problem, bad) - 10
    kept = {tuple(c) for c in candidates} | {tuple(c) for c in bad.reshape(-1, 4)}
    assert all(tuple(c) in kept for c in swapped.reshape(-1, 4))
    # From its own result it finds nothing better: the same layout comes back.
    assert np.array_equal(swap_search(problem, swapped, candidates), swapped)


def test_relocated_moves_one_camera_at_least_the_distance_away(problem):
    candidates = rendered(problem, candidate_cameras(problem, 12, 3))
    x = np.concatenate(candidates[:2])
    moved = relocated(problem, x, 1, candidates, 0.5)
    assert np.array_equal(moved[:4], x[:4])
    assert camera_distances(moved[4:], x[4:])[0, 0] >= 0.5
    # Among the far candidates, the one placed is the best for the layout.
    far = [c for c in candidates if camera_distances(c, x[4:])[0, 0] >= 0.5]
    best = min(score(problem, np.concatenate([x[:4], c])) for c in far)
    assert score(problem, moved) == best
    assert relocated(problem, x, 1, candidates, 100.0) is None


def test_relocated_chooses_among_the_far_cameras_the_library_holds(problem):
    """Only half the candidates rendered: it picks the best far one of those and
    renders nothing; given only cameras never rendered, it renders them."""
    candidates = candidate_cameras(problem, 12, 3)
    held, never = rendered(problem, candidates[:6]), candidates[6:]
    x = np.concatenate(held[:2])
    library = problem.evaluator.library
    misses = library.misses
    moved = relocated(problem, x, 1, candidates, 0.5)
    assert library.misses == misses
    far = [c for c in held if camera_distances(c, x[4:])[0, 0] >= 0.5]
    assert len(far) and any(np.array_equal(moved[4:], c) for c in far)
    assert score(problem, moved) == min(score(problem, np.concatenate([x[:4], c])) for c in far)
    moved = relocated(problem, x, 1, never, 0.5)
    assert library.misses > misses and any(np.array_equal(moved[4:], c) for c in never)


def test_refine_never_worsens_and_renders_at_most_its_budget_and_a_round(problem):
    start = rendered(problem, candidate_cameras(problem, 2, 5)).ravel()
    library = problem.evaluator.library
    before = library.misses
    x, best = refine(problem, start, 20)
    spent = library.misses - before
    assert 0 < spent <= 20 + 8  # a round renders at most 8 moved cameras
    assert best == score(problem, x) <= score(problem, start)


def refine_round_by_round(problem, x, budget):
    """The reference refine: each round's trials (refine's own) rendered alone and
    counted in full."""
    encoding, library = problem.encoding, problem.evaluator.library
    steps, least = encoding.refine_start_steps.copy(), encoding.refine_min_steps
    best, spent, camera, stalled = score(problem, x), 0, 0, 0
    while spent < budget and np.any(steps >= least):
        trials = layout_search._refine_trials(problem, x, camera, steps)
        before = library.misses
        library.ensure([layout_from_vector(problem.placement, t).cameras[camera] for t in trials])
        spent += library.misses - before
        scores = [score(problem, t) for t in trials]
        if min(scores) < best - 1e-12:
            x, best, stalled = trials[int(np.argmin(scores))], min(scores), 0
        else:
            stalled += 1
            if stalled == problem.num_cameras:
                steps, stalled = steps / 2, 0
        camera = (camera + 1) % problem.num_cameras
    return x, best, spent


@pytest.mark.parametrize("budget", ["first round", 40])
def test_refine_renders_rounds_ahead_and_searches_as_round_by_round(
        write_cell, optimization_cell_yaml, budget):
    """Two fresh problems, the reference and refine: the same layout, score and renders,
    where the budget is what the first round renders (rendering ahead must not begin
    the second) and where it is larger (refine renders rounds together)."""
    def fresh():
        evaluator = LayoutEvaluator(load_scenario(filename=write_cell(optimization_cell_yaml())))
        return CameraPlacementProblem(evaluator, 2)

    reference, searched = fresh(), fresh()
    start = rendered(reference, candidate_cameras(reference, 2, 5)).ravel()
    rendered(searched, start.reshape(2, -1))
    if budget == "first round":
        budget = refine_round_by_round(fresh(), start, 1)[2]
    x_ref, best_ref, spent_ref = refine_round_by_round(reference, start, budget)
    library = searched.evaluator.library
    batches, compute_many = [], library.compute_many
    library.compute_many = lambda cameras: (batches.append(len(cameras)), compute_many(cameras))[1]
    before = library.misses
    x, best = refine(searched, start, budget)
    assert np.array_equal(x, x_ref) and best == best_ref
    assert library.misses - before == spent_ref
    assert max(batches) > 8 if budget == 40 else batches == [budget]

@pytest.mark.parametrize("objective", ["uncovered", "drop_one"])
def test_move_scorer_scores_as_a_full_count(problem, objective):
    problem.objective = objective
    candidates = rendered(problem, candidate_cameras(problem, 8, 7))
    x = np.concatenate(candidates[:2])
    scorer = MoveScorer(problem, x, np.array([1.0, 0.5]))
    trials = [np.concatenate([c, candidates[1]]) for c in candidates[2:5]]  # first moved
    trials += [np.concatenate([candidates[0], c]) for c in candidates[5:]]  # second moved
    trials += [np.concatenate([x, c]) for c in candidates[2:]]  # one added
    trials += [x, np.concatenate(candidates[4:6]), candidates[3]]  # none, both, one fewer
    for trial in trials:
        assert scorer.score(trial) == chebyshev_score(*problem.objectives_of(
            layout_from_vector(problem.placement, trial)), np.array([1.0, 0.5]))
    assert (scorer.counts is None) == (objective == "drop_one")
    empty = MoveScorer(problem, np.empty(0))
    assert empty.score(candidates[6]) == score(problem, candidates[6])


@pytest.mark.parametrize("objective", ["uncovered", "drop_one"])
def test_move_scorer_scores_many_trials_at_once_as_full_counts(problem, objective):
    problem.objective = objective
    candidates = rendered(problem, candidate_cameras(problem, 8, 5))
    x = np.concatenate(candidates[:2])
    cameras = layout_from_vector(problem.placement, candidates.ravel()).cameras
    scorer = MoveScorer(problem, x, np.array([0.5, 1.0]))
    for index in (0, 1, 2):  # the first moved, the second moved, one added
        # Every candidate: the base's own cameras (no move, a duplicate) among them.
        expected = [chebyshev_score(*problem.objectives_of(layout_from_vector(
            problem.placement, np.concatenate([*x.reshape(2, -1)[:index], c,
                                               *x.reshape(2, -1)[index + 1:]]))),
            np.array([0.5, 1.0])) for c in candidates]
        assert scorer.scores(index, cameras).tolist() == expected
    assert len(set(expected)) > 4  # the trials differ: the test could fail


@pytest.mark.parametrize("block", [3, 64])
def test_swap_search_takes_the_first_improving_candidate_as_a_trial_by_trial_search(
        problem, monkeypatch, block):
    """The reference: every trial counted in full, in turn, the base renewed on each
    improvement (the search before trials were scored in blocks)."""
    monkeypatch.setattr(layout_search, "SWAP_BLOCK", block)
    candidates = rendered(problem, candidate_cameras(problem, 14, 11))
    start = np.concatenate(candidates[[4, 9]])
    chosen, best, moves = list(start.reshape(2, -1)), score(problem, start), 0
    for _ in range(4):
        improved = False
        for i in range(2):
            for candidate in candidates:
                trial = chosen[:i] + [candidate] + chosen[i + 1:]
                trial_score = score(problem, np.concatenate(trial))
                if trial_score < best - 1e-12:
                    best, chosen, improved, moves = trial_score, trial, True, moves + 1
        if not improved:
            break
    assert moves >= 2  # more than one swap: the blocks and the restarts matter
    assert np.array_equal(swap_search(problem, start, candidates), np.concatenate(chosen))


def test_seeding_from_more_candidates_than_the_library_holds_picks_the_same(problem):
    candidates = candidate_cameras(problem, 12, 3)
    cameras = layout_from_vector(problem.placement, candidates.ravel()).cameras
    rendered(problem, candidates)
    expected = greedy_swap(problem, candidates, 2)
    library = problem.evaluator.library
    small = LayoutEvaluator(problem.evaluator.scenario,
                            max_bytes=int(5 * library.camera_bytes) + 1)
    small.library.min_capacity = 2
    tight = CameraPlacementProblem(small, 2)
    small.library.ensure(cameras)  # in batches: the first ones give way to the last
    assert len(small.library) <= 5 and small.library.evictions >= 7
    assert cameras[-1] in small.library and cameras[0] not in small.library
    assert np.array_equal(greedy_swap(tight, candidates, 2), expected)
    assert small.library.nbytes <= small.library.max_bytes


def test_screens_lie_within_the_tolerance_where_frusta_do_not_meet_and_bound_the_rest(
        line_problem):
    problem, candidates = line_problem
    cameras = layout_from_vector(problem.placement, candidates.ravel()).cameras
    base = [0, 1, 6, 11]  # both ends looking down, two on the rim
    weights = np.array([1.0, 0.5, 0.5])
    scorer = MoveScorer(problem, np.concatenate(candidates[base]), weights)
    threshold = chebyshev_score(*problem.objectives_of(
        layout_from_vector(problem.placement, np.concatenate(candidates[base]))), weights)
    pruned = 0
    for index in (0, 1, 2, 4):  # an end moved, the other end moved, a rim one, one added
        screened, exact, lower = scorer.screen(index, cameras)
        counted = scorer.scores(index, cameras)
        known = np.isfinite(screened)
        assert np.array_equal(screened[exact], counted[exact])
        assert np.abs(screened[known] - counted[known]).max() <= SCREEN_TOLERANCE
        assert np.all(lower <= counted)
        assert len(set(counted.tolist())) > 8  # the trials differ: the test could fail
        pruned += int(np.sum(~known & (lower >= threshold)))
        if index < 2:  # bounded where the frusta share a voxel: the camera's own, its end's
            assert not known[base[index]] and not known[2 + index] and known[3 - index]
        else:
            assert known.any()
    assert pruned  # some trial is left uncounted by its bound alone
    # A base one swap away at the first end keeps what the other end's cameras add as
    # it was, and what the first end's add up to a slack: bounds still, exact once counted.
    after = MoveScorer(problem, np.concatenate(candidates[[2, 1, 6, 11]]), weights, scorer)
    assert after._gains[camera_key(cameras[3])][2] is None
    assert after._gains[camera_key(cameras[0])][2] is not None
    for threshold in (-np.inf, np.inf):  # the slack kept, then counted again
        screened, exact, lower = after.screen(1, cameras, threshold)
        counted = after.scores(1, cameras)
        known = np.isfinite(screened)
        assert np.all(np.abs(screened[known] - counted[known]) <= SCREEN_TOLERANCE)
        assert np.all(lower <= counted) and not exact.any()
        assert known[0] == (threshold == np.inf)


def test_seeding_on_a_line_picks_as_with_every_trial_counted(line_problem, monkeypatch):
    problem, candidates = line_problem
    expected = greedy_swap(problem, candidates, 4, np.array([0.5, 1.0, 0.5]))
    def counted(self, index, cameras, threshold=np.inf):
        scores = self.scores(index, cameras)
        return scores, np.ones(len(cameras), dtype=bool), scores

    monkeypatch.setattr(MoveScorer, "screen", counted)
    assert np.array_equal(greedy_swap(problem, candidates, 4, np.array([0.5, 1.0, 0.5])),
                          expected)
