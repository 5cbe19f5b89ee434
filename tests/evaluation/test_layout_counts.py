"""A move evaluated on a layout's counts gives a full count's figures, exactly."""

import numpy as np
import pytest

from drake_occl.evaluation.layout_counts import LayoutCounts, frustum_overlaps
from drake_occl.evaluation.layout_queries import (
    VoxelWeights,
    layout_volumes,
    region_bits,
    region_ratios,
)
from drake_occl.evaluation.visibility_library import VisibilityLibrary
from drake_occl.evaluation.visibility_sets import CameraVisibility
from drake_occl.evaluation.voxel_bitsets import pack, unpack, word_count
from drake_occl.optimization.camera_encoding import layout_from_vector
from drake_occl.perception.voxel_grid import VoxelGrid

POSES = 3


def reaches(library, old, new, region):
    """Whether the frustum of slot ``old`` or ``new`` (-1: none) holds a voxel of
    ``region`` (R,) int64, as MoveEvaluator.moved_pose_figures tests a move: only
    then may the region's ratios change."""
    return bool(library.frusta_meet_words(*region_bits(region), np.array([old, new])).any())


def random_library(grid, cameras, rng):
    """A library of ``cameras`` random cameras in slots 0, 1, ...: each over a random
    range of words, with random in-frustum and covered bits there."""
    words = word_count(grid.count)
    visibilities = []
    for _ in range(cameras):
        first = int(rng.integers(0, words))
        n = int(rng.integers(0, words - first + 1))
        bits = rng.random((1 + POSES, n * 64)) < rng.uniform(0.1, 0.9)
        packed = np.packbits(bits, axis=1, bitorder="little").view(np.uint64)
        visibilities.append(CameraVisibility(words, first, packed[0], packed[1:]))
    library = VisibilityLibrary(lambda batch: visibilities[:len(batch)])
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    library.slots(layout_from_vector(placement, np.repeat(np.arange(cameras), 4)).cameras)
    return library


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moved_and_added_cameras_count_as_a_full_count(seed):
    grid = VoxelGrid([0, 0, 0], [1.03, 0.5, 0.47], 0.02)  # partial voxels on every far face
    weights = VoxelWeights(grid)
    assert weights.partial_words.size
    rng = np.random.default_rng(seed)
    library = random_library(grid, 9, rng)
    region = np.sort(rng.choice(grid.count, 500, replace=False))
    region_weights = rng.uniform(0.0, 1e-6, (POSES, region.size)) * (rng.random((POSES, 500))
                                                                      < 0.8)
    poses = np.arange(POSES)
    for _ in range(8):
        layout = rng.choice(9, int(rng.integers(0, 5)), replace=False)
        counts = LayoutCounts(library, layout, 4, POSES, word_count(grid.count))
        others = np.setdiff1d(np.arange(9), layout)
        new = int(rng.choice(others))
        moves = [(-1, np.append(layout, new))]  # added
        if len(layout):
            index = int(rng.integers(len(layout)))
            moved = layout.copy()
            moved[index] = new
            moves.append((int(layout[index]), moved))
        for old, trial in moves:
            expected, _ = layout_volumes(library, trial, weights, poses)
            assert np.array_equal(counts.moved_volumes(library, old, new, weights, poses),
                                  expected)
            for min_cameras in (1, 2, 3):
                assert np.array_equal(
                    counts.moved_ratios(library, old, new, region, region_weights, poses,
                                        min_cameras),
                    region_ratios(library, trial, region, region_weights, poses, min_cameras))
    with pytest.raises(ValueError, match="levels"):
        counts.moved_ratios(library, -1, 0, region, region_weights, poses, 4)



@pytest.mark.parametrize("seed", [0, 1])
def test_sole_sets_overlaps_and_changes_are_those_of_the_voxels_counts(seed):
    """Against per-voxel camera counts: sole_sets holds the voxels one camera alone
    covers, frustum_overlaps how many of them each frustum holds, changed_since where
    two layouts' counts below the top level differ."""
    grid = VoxelGrid([0, 0, 0], [1.03, 0.5, 0.47], 0.02)
    words, n = word_count(grid.count), grid.count
    rng = np.random.default_rng(seed)
    library = random_library(grid, 9, rng)

    def covered(slot, pose):
        return unpack(library.row(slot, 1 + pose), n)

    def count(layout, pose):
        return sum((covered(int(s), pose).astype(int) for s in layout), np.zeros(n, int))

    layout = np.array([0, 1, 2, 3])  # distinct cameras (slots 4-7 repeat them)
    old = int(layout[np.argmax(library.length[layout])])
    counts = LayoutCounts(library, layout, 3, POSES, words)
    poses = np.array([0, 2])
    first, sole = counts.sole_sets(library, old, poses)
    assert sole.shape == (2, int(library.length[old]))
    for k, pose in enumerate(poses):
        expected = np.zeros(words, dtype=np.uint64)
        expected[first:first + sole.shape[1]] = sole[k]
        alone = covered(old, pose) & (count(layout, pose) == 1)
        assert np.array_equal(unpack(expected, n), alone) and alone.any()
        overlaps = frustum_overlaps(library, first, sole, np.arange(9))[:, k]
        assert np.array_equal(overlaps, [np.count_nonzero(alone & unpack(library.row(c, 0), n))
                                         for c in range(9)])
    moved = np.array([*layout[layout != old][:2], old, 8])
    other = LayoutCounts(library, moved, 3, POSES, words)
    changed = other.changed_since(counts)
    expected = np.zeros(n, dtype=bool)
    for pose in range(POSES):
        for level in (1, 2):  # the levels below the top (3 cameras)
            expected |= ((count(layout, pose) >= level)
                         != (count(moved, pose) >= level))
    assert np.array_equal(unpack(changed, n), expected) and expected.any()
    assert not counts.changed_since(counts).any()
    assert np.array_equal(pack(expected), changed)

def test_a_move_between_blocks_far_apart_counts_only_their_words():
    """Two narrow blocks at the grid's ends, a region in the gap between them and one
    under the new block: the region in the gap keeps its ratio (reaches is False, and
    unmoved_ratios gives moved_ratios' figures), the other one changes."""
    grid = VoxelGrid([0, 0, 0], [1.03, 0.5, 0.47], 0.02)
    words = word_count(grid.count)
    weights = VoxelWeights(grid)
    rng = np.random.default_rng(5)
    blocks = [(0, 6), (words - 6, 6), (words // 2 - 3, 6)]  # old, new, a third camera
    visibilities = []
    for first, n in blocks:
        packed = np.packbits(rng.random((1 + POSES, n * 64)) < 0.5, axis=1,
                             bitorder="little").view(np.uint64)
        visibilities.append(CameraVisibility(words, first, packed[0], packed[1:]))
    library = VisibilityLibrary(lambda batch: visibilities[:len(batch)])
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    library.slots(layout_from_vector(placement, np.repeat(np.arange(3), 4)).cameras)
    counts = LayoutCounts(library, np.array([0, 2]), 2, POSES, words)
    poses = np.arange(POSES)
    expected, _ = layout_volumes(library, np.array([1, 2]), weights, poses)
    assert np.array_equal(counts.moved_volumes(library, 0, 1, weights, poses), expected)
    gap = np.arange(64 * 10, 64 * 20)  # words 10-19: neither block's
    under_new = np.arange(64 * (words - 6), 64 * (words - 4))
    for region, reached in ((gap, False), (under_new, True)):
        assert reaches(library, 0, 1, region) == reached
        region_weights = np.full((POSES, region.size), 1e-6)
        moved = region_ratios(library, np.array([1, 2]), region, region_weights, poses)
        assert np.array_equal(counts.moved_ratios(library, 0, 1, region, region_weights,
                                                  poses), moved)
        before = region_ratios(library, np.array([0, 2]), region, region_weights, poses)
        if reached:
            assert not np.array_equal(moved, before)
        else:
            assert np.array_equal(moved, before)
            assert np.array_equal(counts.unmoved_ratios("gap", library, -1, region,
                                                        region_weights, poses), moved)


def test_a_frustum_that_holds_no_region_voxel_leaves_its_ratios_even_across_its_words():
    """A region whose voxels lie between the frustum's, inside the words of both
    cameras' blocks: reaches is False, and the moved ratios are the unmoved ones
    bit for bit; with one region voxel in the new frustum it is True."""
    grid = VoxelGrid([0, 0, 0], [1.03, 0.5, 0.47], 0.02)
    words = word_count(grid.count)
    rng = np.random.default_rng(7)
    region = np.arange(64 * 8, 64 * 16, 3)  # every third voxel of words 8-15
    outside = np.ones(words * 64, dtype=bool)
    outside[region] = False

    def camera(frustum):
        in_frustum = frustum & (np.arange(words * 64) < grid.count)
        covered = in_frustum & (rng.random((POSES, words * 64)) < 0.6)
        packed = np.packbits(np.vstack([in_frustum, covered]), axis=1,
                             bitorder="little").view(np.uint64)
        return CameraVisibility(words, 0, packed[0], packed[1:])

    one_voxel = outside.copy()
    one_voxel[region[5]] = True
    visibilities = [camera(outside & (rng.random(words * 64) < 0.8)) for _ in range(3)]
    visibilities.append(camera(one_voxel & (rng.random(words * 64) < 0.8)))
    library = VisibilityLibrary(lambda batch: visibilities[:len(batch)])
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    library.slots(layout_from_vector(placement, np.repeat(np.arange(4), 4)).cameras)
    region_weights = np.full((POSES, region.size), 1e-6)
    poses = np.arange(POSES)
    # The region: 84 of the 512 voxels of words 8-15, which both blocks cover.
    with_regions = LayoutCounts(library, np.array([0, 2]), 2, POSES, words)
    assert not reaches(library, 0, 1, region)
    moved = region_ratios(library, np.array([1, 2]), region, region_weights, poses)
    assert np.array_equal(with_regions.unmoved_ratios("r", library, 0, region, region_weights,
                                                      poses), moved)
    assert reaches(library, 0, 3, region)
    assert reaches(library, 3, -1, region)
    assert not reaches(library, -1, 1, region)
    # The old camera holds a region voxel, the new one none: the base's ratios without
    # the old camera, whatever the new one covers elsewhere.
    with_three = LayoutCounts(library, np.array([3, 2]), 2, POSES, words)
    without = region_ratios(library, np.array([2]), region, region_weights, poses)
    assert not np.array_equal(without, region_ratios(library, np.array([3, 2]), region,
                                                     region_weights, poses))
    for new in (0, 1):
        assert np.array_equal(with_three.moved_ratios(library, 3, new, region, region_weights,
                                                      poses), without)
    assert np.array_equal(with_three.unmoved_ratios("r", library, 3, region, region_weights,
                                                    poses), without)
