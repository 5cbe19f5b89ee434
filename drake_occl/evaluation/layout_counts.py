"""A layout's coverage counts, for evaluating a move of one of its cameras locally.

The searches around NSGA-II (seeding, refinement) try many layouts that differ
from one layout in one camera: moved, or added. :class:`LayoutCounts` keeps, per
pose, how many of the layout's cameras cover each voxel, as bit-sliced levels
(level j: the voxels covered by at least j + 1 cameras); a trial layout's figures
then follow from those levels and the words the old and the new camera reach
(their frustum ranges in the library), subtracting the old camera and adding the
new one word by word. The figures are exactly what a full count of the trial
layout gives (:func:`~drake_occl.evaluation.layout_queries.layout_volumes`,
:func:`~drake_occl.evaluation.layout_queries.region_ratios`): the same integer
bit counts and the same sums of partial voxel volumes in the same order.
"""

from __future__ import annotations

from collections.abc import Hashable

import numba
import numpy as np
from numpy.typing import NDArray

from drake_occl.evaluation.layout_queries import PoseIndices, VoxelWeights, _region_span
from drake_occl.evaluation.visibility_library import VisibilityLibrary, _decode, _decode_span
from drake_occl.evaluation.voxel_bitsets import popcount


class LayoutCounts:
    """Per pose, the voxels a layout's cameras cover at least 1, ..., L times.

    ``slots``: (M,) int64, the layout's cameras in ``library`` (sets of ``poses`` poses
    over ``words`` words); ``levels``: L >= 2, one more than the most cameras a
    critical region asks for (a move changes a voxel's count by at most one).
    Attributes: ``levels`` (L, P, words) uint64 bit sets; ``counts`` (P,) int64,
    the covered voxels per pose (level 0's bits). They hold no slot: the library may
    give up the layout's cameras and compute them again meanwhile.
    """

    def __init__(self, library: VisibilityLibrary, slots: NDArray[np.int64], levels: int,
                 poses: int, words: int) -> None:
        slots = np.asarray(slots, dtype=np.int64)
        if len(slots) and (library.poses, library.words) != (poses, words):
            raise ValueError(f"the library's sets are of {library.poses} poses over "
                             f"{library.words} words, not {poses} over {words}")
        self.levels = np.zeros((max(2, levels), poses, words), dtype=np.uint64)
        self.counts = np.zeros(poses, dtype=np.int64)
        _count_levels(library.arena, library.index, *library.blocks(slots), library.poses,
                      self.levels, self.counts)
        self._unmoved: dict[Hashable, NDArray[np.float64]] = {}

    def unmoved_ratios(self, key: Hashable, library: VisibilityLibrary, old: int,
                       region_indices: NDArray[np.int64], region_weights: NDArray[np.float64],
                       pose_indices: PoseIndices, min_cameras: int = 1) -> NDArray[np.float64]:
        """(K,) float64: :func:`region_ratios` over ``pose_indices`` of the counted layout
        without the camera in slot ``old`` (-1: the layout itself), computed once per
        ``key`` (which should name that camera: a library slot may change hands):
        exactly what :meth:`moved_ratios` gives for any new camera whose frustum holds
        none of the region's voxels (VisibilityLibrary.frusta_meet_words of its
        region_bits). A covered set lies in its frustum: such a camera changes no bit
        :func:`region_ratios` reads, whatever its other words."""
        if key not in self._unmoved:
            self._unmoved[key] = self.moved_ratios(
                library, old, -1, region_indices, region_weights, pose_indices, min_cameras)
        return self._unmoved[key]

    def moved_volumes(self, library: VisibilityLibrary, old: int, new: int,
                      weights: VoxelWeights, pose_indices: PoseIndices) -> NDArray[np.float64]:
        """(K,) float64 [m3]: per pose of ``pose_indices`` the covered volume of the
        layout with the camera in slot ``old`` replaced by the one in slot ``new``
        (``old`` -1: ``new`` added)."""
        return self.moved_volumes_many(library, old, np.array([new]), weights,
                                       pose_indices)[0]

    def moved_volumes_many(self, library: VisibilityLibrary, old: int, news: NDArray[np.int64],
                           weights: VoxelWeights, pose_indices: PoseIndices
                           ) -> NDArray[np.float64]:
        """(L, K) float64 [m3]: :meth:`moved_volumes` for each slot of ``news`` (L,)
        int64 in turn, in one call (a search scores hundreds of trials per base)."""
        out = np.empty((len(news), len(pose_indices)))
        _moved_volumes(self.levels, self.counts, library.arena, library.index, library.poses,
                       *_block(library, old), *_blocks(library, news),
                       np.asarray(pose_indices, dtype=np.int64),
                       weights.full, weights.offsets, weights.bits, weights.delta,
                       weights.partial_words, out)
        return out

    def moved_ratios(self, library: VisibilityLibrary, old: int, new: int,
                     region_indices: NDArray[np.int64], region_weights: NDArray[np.float64],
                     pose_indices: PoseIndices, min_cameras: int = 1) -> NDArray[np.float64]:
        """(K,) float64: :func:`region_ratios` of the layout with the camera in slot
        ``old`` replaced by the one in slot ``new`` (``old`` -1: ``new`` added)."""
        return self.moved_ratios_many(library, old, np.array([new]), region_indices,
                                      region_weights, pose_indices, min_cameras)[0]

    def moved_ratios_many(self, library: VisibilityLibrary, old: int, news: NDArray[np.int64],
                          region_indices: NDArray[np.int64], region_weights: NDArray[np.float64],
                          pose_indices: PoseIndices, min_cameras: int = 1
                          ) -> NDArray[np.float64]:
        """(L, K) float64: :meth:`moved_ratios` for each slot of ``news`` (L,) int64."""
        if max(1, min_cameras) + 1 > len(self.levels):
            raise ValueError(f"counts of {len(self.levels)} levels cannot tell a move's "
                             f"coverage by {min_cameras} cameras")
        out = np.empty((len(news), len(pose_indices)))
        _moved_ratios(self.levels, library.arena, library.index, library.poses,
                      *_block(library, old), *_blocks(library, news),
                      np.asarray(pose_indices, dtype=np.int64),
                      np.asarray(region_indices, dtype=np.int64), region_weights,
                      max(1, int(min_cameras)), out)
        return out

    def changed_since(self, other: LayoutCounts) -> NDArray[np.uint64]:
        """(words,) uint64: the voxels whose count, below the top level, differs from
        ``other``'s (counts of another layout on the same library) in some pose. A
        camera's addition reads the counts below the top inside its frustum only:
        where its frustum holds none of these, it changes both layouts' figures alike."""
        if self.levels.shape != other.levels.shape:
            raise ValueError(f"counts of shape {self.levels.shape} and "
                             f"{other.levels.shape} cannot be compared")
        words = self.levels.shape[2]
        return np.bitwise_or.reduce(
            (self.levels[:-1] ^ other.levels[:-1]).reshape(-1, words), axis=0)

    def lost_since(self, other: LayoutCounts, pose_indices: PoseIndices) -> NDArray[np.uint64]:
        """(K, words) uint64: per pose of ``pose_indices``, the voxels ``other`` covers
        and these counts do not."""
        poses = np.asarray(pose_indices, dtype=np.int64)
        return other.levels[0, poses] & ~self.levels[0, poses]

    def sole_sets(self, library: VisibilityLibrary, old: int, pose_indices: PoseIndices
                  ) -> tuple[int, NDArray[np.uint64]]:
        """(first, words): per pose of ``pose_indices``, the voxels that the camera in
        slot ``old`` alone covers, as bit sets (K, n) uint64 over its block's words
        [first, first + n). Only there do its removal and another camera's addition
        interact: a trial camera's covered volume past the sum of the two changes is
        at most what its frustum holds of them (frustum_overlaps)."""
        offset, first, length = _block(library, old)
        poses = np.asarray(pose_indices, dtype=np.int64)
        out = np.zeros((len(poses), length), dtype=np.uint64)
        if length:
            _sole_sets(self.levels, library.arena, library.index, library.poses, offset,
                       first, length, poses, out)
        return first, out


def frustum_overlaps(library: VisibilityLibrary, first: int, words: NDArray[np.uint64],
                     slots: NDArray[np.int64]) -> NDArray[np.int64]:
    """(L, K) int64: how many voxels of each of the sets ``words`` (K, n) uint64 over the
    grid's words [first, first + n) the frustum of each camera in ``slots`` (L,) int64
    holds. The sets' nonzero words alone are read (the sets of a move are sparse)."""
    rows, columns = np.nonzero(words)
    starts = np.searchsorted(rows, np.arange(len(words) + 1)).astype(np.int64)
    out = np.zeros((len(slots), len(words)), dtype=np.int64)
    _frustum_overlaps(library.arena, first + columns.astype(np.int64), words[rows, columns],
                      starts, *_blocks(library, slots), out)
    return out


def _blocks(library: VisibilityLibrary, slots: NDArray[np.int64]
            ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """(offset, first, length) of the slots' blocks, each (L,) int64; empty blocks
    for slots -1."""
    slots = np.asarray(slots, dtype=np.int64)
    blocks = [np.zeros(len(slots), dtype=np.int64) for _ in range(3)]
    real = slots >= 0
    for out, array in zip(blocks, (library.offset, library.first, library.length)):
        out[real] = array[slots[real]]
    return blocks[0], blocks[1], blocks[2]


def _block(library: VisibilityLibrary, slot: int) -> tuple[int, int, int]:
    """(offset, first, length) of a slot's block; an empty block for slot -1."""
    if slot < 0:
        return 0, 0, 0
    return int(library.offset[slot]), int(library.first[slot]), int(library.length[slot])


@numba.njit(cache=True, boundscheck=False)
def _count_levels(arena, index, offsets, firsts, lengths, library_poses, levels, counts):
    """levels[j, p]: the voxels in at least j + 1 of the blocks' covered sets in pose
    p (levels past the last one dropped); counts[p]: level 0's bits."""
    top, poses, words = levels.shape
    scratch = np.empty(max(1, lengths.max()) if lengths.size else 1, dtype=np.uint64)
    for p in range(poses):
        for c in range(offsets.size):
            n, f = lengths[c], firsts[c]
            row = scratch[:n]  # views: vectorized loops
            _decode(arena, index, offsets[c], n, library_poses, 1 + p, row)
            for j in range(min(c, top - 1), 0, -1):
                into, below = levels[j, p, f:f + n], levels[j - 1, p, f:f + n]
                for w in range(n):
                    into[w] |= below[w] & row[w]
            into = levels[0, p, f:f + n]
            for w in range(n):
                into[w] |= row[w]
        count = 0
        for w in range(words):
            count += np.int64(popcount(levels[0, p, w]))
        counts[p] = count


@numba.njit(cache=True, boundscheck=False)
def _sole_sets(levels, arena, index, library_poses, offset, first, length, poses, out):
    """out[k]: the bits of the block's covered row in pose poses[k] that level 1
    (covered twice) lacks, over the block's words [first, first + length)."""
    for k in range(poses.size):
        p = poses[k]
        row = out[k]
        _decode(arena, index, offset, length, library_poses, 1 + p, row)
        above = levels[1, p, first:first + length]
        for j in range(length):
            row[j] &= ~above[j]


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _frustum_overlaps(arena, at, values, starts, offsets, firsts, lengths, out):
    """out[c, k]: the bits set k (its nonzero words ``values[starts[k]:starts[k + 1]]``
    at the grid's words ``at``, ascending) shares with block c's in-frustum words
    (the first of its block)."""
    for c in numba.prange(offsets.size):  # trials apart: each thread its own row
        lo, hi, b = firsts[c], firsts[c] + lengths[c], offsets[c] - firsts[c]
        for k in range(starts.size - 1):
            j = starts[k] + np.searchsorted(at[starts[k]:starts[k + 1]], lo)
            count = 0
            while j < starts[k + 1] and at[j] < hi:
                count += np.int64(popcount(values[j] & arena[b + at[j]]))
                j += 1
            out[c, k] = count


@numba.njit(cache=True, inline="always")
def _word(row, first, length, w):
    """Word w of the grid in a decoded row over words [first, first + length) (0
    outside it)."""
    j = w - first
    if j < 0 or j >= length:
        return np.uint64(0)
    return row[j]


@numba.njit(cache=True, inline="always")
def _moved_level(levels, k, p, w, o, n):
    """Word w of level k - 1 (count >= k) in pose p once bits ``o`` leave and bits
    ``n`` join: a voxel leaving needs k + 1 before, one joining k - 1 (always, for
    k = 1), one that stays k."""
    same = ~(o ^ n)
    leaving = o & ~n
    joining = n & ~o
    below = levels[k - 2, p, w] if k >= 2 else ~np.uint64(0)
    return (levels[k - 1, p, w] & same) | (levels[k, p, w] & leaving) | (below & joining)


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _moved_volumes(levels, counts, arena, index, library_poses, o_offset, o_first, o_length,
                   n_offsets, n_firsts, n_lengths, poses, full, offsets, bits, delta,
                   partial_words, out):
    """out[c, k]: the covered volume in pose poses[k] of the counted layout with block
    o's camera replaced by block c of the n blocks: the bit count corrected over the
    words the two reach (each block's range, not the gap between them), then the
    partial voxels' volumes summed in word order."""
    olds = np.empty((poses.size, o_length), dtype=np.uint64)  # o's rows, decoded once
    for k in range(poses.size):
        _decode(arena, index, o_offset, o_length, library_poses, 1 + poses[k], olds[k])
    for c in numba.prange(n_offsets.size):  # trials apart: each thread its own row
        n_offset, n_first, n_length = n_offsets[c], n_firsts[c], n_lengths[c]
        new = np.empty(max(1, n_length), dtype=np.uint64)
        a0, a1, b0, b1 = _reached((o_first, o_length), (n_first, n_length))
        for k in range(poses.size):
            p = poses[k]
            old = olds[k]
            _decode(arena, index, n_offset, n_length, library_poses, 1 + p, new[:n_length])
            count = counts[p]
            for segment in range(2):
                for w in range(a0 if segment == 0 else b0, a1 if segment == 0 else b1):
                    o = _word(old, o_first, o_length, w)
                    n = _word(new, n_first, n_length, w)
                    if o == n:  # nothing leaves or joins: the count stays
                        continue
                    count += np.int64(popcount(_moved_level(levels, 1, p, w, o, n)))
                    count -= np.int64(popcount(levels[0, p, w]))
            correction = 0.0
            for i in range(partial_words.size):
                w = partial_words[i]
                # Outside both blocks o = n = 0, and the moved word is level 0's.
                word = _moved_level(levels, 1, p, w, _word(old, o_first, o_length, w),
                                    _word(new, n_first, n_length, w))
                if word == 0:
                    continue
                for j in range(offsets[w], offsets[w + 1]):
                    if (word >> np.uint64(bits[j])) & np.uint64(1):
                        correction += delta[j]
            out[c, k] = count * full + correction


@numba.njit(cache=True)
def _reached(o_block, n_block):
    """The words two blocks (first, length) reach as two ranges [a0, a1), [b0, b1),
    apart (the second empty when the blocks overlap or touch, or one is empty)."""
    (o_first, o_length), (n_first, n_length) = o_block, n_block
    if o_length == 0:
        return n_first, n_first + n_length, 0, 0
    if n_length == 0:
        return o_first, o_first + o_length, 0, 0
    a0, a1, b0, b1 = o_first, o_first + o_length, n_first, n_first + n_length
    if b0 < a0:
        a0, a1, b0, b1 = b0, b1, a0, a1
    if b0 <= a1:
        return a0, max(a1, b1), 0, 0
    return a0, a1, b0, b1


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _moved_ratios(levels, arena, index, library_poses, o_offset, o_first, o_length, n_offsets,
                  n_firsts, n_lengths, poses, indices, weights, min_cameras, out):
    """out[c, k]: _region_ratios in pose poses[k] of the counted layout with block o's
    camera replaced by block c of the n blocks, voxel by voxel in the region's order."""
    lo, hi = _region_span(indices)
    olds = np.empty((poses.size, hi - lo), dtype=np.uint64)  # o's region words, per pose
    for k in range(poses.size):
        _decode_span(arena, index, o_offset, o_first, o_length, library_poses, 1 + poses[k],
                     lo, hi, olds[k])
    for c in numba.prange(n_offsets.size):  # trials apart: each thread its own row
        new = np.empty(hi - lo, dtype=np.uint64)
        for k in range(poses.size):
            p = poses[k]
            _decode_span(arena, index, n_offsets[c], n_firsts[c], n_lengths[c], library_poses,
                         1 + p, lo, hi, new)
            seen = 0.0
            total = 0.0
            for r in range(indices.size):
                weight = weights[k, r]
                if weight == 0.0:
                    continue
                total += weight
                i = indices[r]
                w, b = i >> 6, np.uint64(i & 63)
                moved = _moved_level(levels, min_cameras, p, w, olds[k, w - lo], new[w - lo])
                if (moved >> b) & np.uint64(1):
                    seen += weight
            out[c, k] = seen / total if total > 0.0 else 1.0
