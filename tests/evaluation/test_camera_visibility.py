"""Per-camera visibility: unions of cached cameras against the plain pipeline."""

import dataclasses
import re
import time
from pathlib import Path

import numpy as np
import pytest

from drake_occl.config.layout import camera_transform
from drake_occl.config.scenario import load_scenario
from drake_occl.evaluation.camera_visibility import (
    CameraVisibility,
    VisibilityLibrary,
    VoxelWeights,
    block_words,
    layout_volumes,
    region_ratios,
    unpack,
    word_count,
)
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.optimization.camera_encoding import layout_from_vector
from drake_occl.perception.coverage import CoverageCalculator
from drake_occl.perception.occlusion_kernel import (
    COVERED,
    OCCLUDED,
    OUT_OF_SIGHT,
    FixedCameraClassifier,
)
from drake_occl.perception.voxel_grid import VoxelGrid
from drake_occl.perception.voxel_occupancy import VoxelOccupancy
from drake_occl.systems.cell_diagram import build_cell_diagram

ROOT = Path(__file__).parents[2]


@pytest.fixture(scope="module")
def default_cell():
    scenario = load_scenario(filename=ROOT / "scenarios" / "three_arm_cell.yaml")
    return scenario, LayoutEvaluator(scenario)


def plain_pipeline(scenario, evaluator, layout):
    """Per pose: labels and stats the first version's way, all cameras in one diagram."""
    cell = build_cell_diagram(scenario, [c.name for c in layout.cameras])
    context = cell.create_context()
    X_WCs = [camera_transform(c) for c in layout.cameras]
    cell.set_camera_poses(context, X_WCs)
    classifier = FixedCameraClassifier(evaluator.grid, cell.camera_model, X_WCs,
                                       evaluator.tolerance)
    coverage = CoverageCalculator(evaluator.grid, scenario.critical_regions)
    solids = VoxelOccupancy(evaluator.grid, cell.plant, cell.scene_graph.model_inspector())
    results = []
    for pose in evaluator.pose_list:
        cell.set_positions(context, pose.q)
        labels = classifier.classify(cell.pooled_depths(context))
        solid = solids.near(pose.q, 0.0)
        occupied = [solid[indices] for _, indices, _, _ in coverage.regions()]
        results.append((labels, coverage.stats(labels, occupied)))
    return results


@pytest.mark.parametrize("seed, cameras", [(1, 3), (2, 5)])
def test_random_layouts_on_the_default_cell_equal_the_plain_pipeline(default_cell, seed,
                                                                     cameras):
    scenario, evaluator = default_cell
    rng = np.random.default_rng(seed)
    lo, hi = [0, 0, 10, -180], [4, 3.35, 80, 180]
    layout = layout_from_vector(scenario.placement,
                                rng.uniform(np.tile(lo, cameras), np.tile(hi, cameras)))
    ours = [p for r in evaluator.evaluate_layout(layout, keep_labels=True) for p in r.poses]
    plain = plain_pipeline(scenario, evaluator, layout)
    assert len(ours) == len(plain) == 21
    assert_equal_to_dense(evaluator, layout)
    for pose, (labels, stats) in zip(ours, plain):
        np.testing.assert_array_equal(pose.labels, labels)
        for field in ("covered_m3", "occluded_m3", "out_of_sight_m3"):
            assert getattr(pose.stats, field) == pytest.approx(getattr(stats, field), abs=1e-9)
        assert pose.stats.critical == pytest.approx(stats.critical, abs=1e-12)
    uncovered, critical = evaluator.layout_figures(layout)
    for result in evaluator.evaluate_layout(layout):
        assert uncovered[result.name] == pytest.approx(result.summary.uncovered_pct, abs=1e-9)
        lowest = min(p.stats.critical["shared_table"] for p in result.poses)
        assert critical[result.name]["shared_table"] == pytest.approx(lowest, abs=1e-12)


def long_cell_file(folder: Path) -> Path:
    """The default cell twice as long (8 m along x): its robots, table and bins
    copied 4 m along x (names ending in _2), with the work space, the placement
    area and the named poses grown to match."""
    text = (ROOT / "scenarios" / "three_arm_cell.yaml").read_text()
    head, rest = text.split("workspace:", 1)
    copies = []
    for entry in head.split("\n  - ")[1:]:
        if "floor" in entry:
            continue
        entry = re.sub(r"(name: |child: )(\w+)", r"\1\2_2", entry)
        copies.append(re.sub(r"translation: \[([-\d.]+),",
                             lambda m: f"translation: [{float(m.group(1)) + 4.0},", entry))
    rest = rest.replace("max: [4.0, 3.35, 2.0]", "max: [8.0, 3.35, 2.0]")
    rest = rest.replace("x: [0.0, 4.0]", "x: [0.0, 8.0]")
    rest = re.sub(r"    (arm_\w): (\[.*\])", r"    \1: \2\n    \1_2: \2", rest)
    path = folder / "long_cell.yaml"
    path.write_text(head.rstrip("\n") + "".join("\n  - " + c.rstrip("\n") for c in copies)
                    + "\nworkspace:" + rest)
    return path


def dense_figures(evaluator, layout):
    """Per pose (labels, covered m3, in-sight m3, coverage depth (M,)) from each
    camera's sets over the whole grid (the path before the sets followed the
    frustum): voxel by voxel, volumes summed in voxel order."""
    grid, library = evaluator.grid, evaluator.library
    slots = library.slots(layout.cameras)
    volumes = grid.volumes()
    full = float(grid.size ** 3)

    def volume(mask):
        correction = 0.0
        for d in (volumes - full)[mask & (np.abs(volumes - full) > 1e-9 * full)]:
            correction += d
        return int(mask.sum()) * full + correction

    in_sight = np.zeros(grid.count, dtype=bool)
    for slot in slots:
        in_sight |= unpack(library.row(slot, 0), grid.count)
    results = []
    for p in range(len(evaluator.pose_list)):
        counts = sum(unpack(library.row(slot, 1 + p), grid.count).astype(int) for slot in slots)
        labels = np.where(counts > 0, COVERED, np.where(in_sight, OCCLUDED, OUT_OF_SIGHT))
        results.append((labels, volume(counts > 0), volume(in_sight),
                        [volume(counts >= k) for k in range(1, len(slots) + 1)]))
    return results


def assert_equal_to_dense(evaluator, layout):
    ours = [p for r in evaluator.evaluate_layout(layout, keep_labels=True) for p in r.poses]
    dense = dense_figures(evaluator, layout)
    for pose, (labels, covered, in_sight, depth) in zip(ours, dense):
        assert np.array_equal(pose.labels, labels)
        assert pose.stats.covered_m3 == covered
        assert pose.stats.occluded_m3 == in_sight - covered
        assert list(pose.depth) == depth


@pytest.mark.slow
def test_sets_over_the_frustum_give_the_dense_figures_on_a_cell_twice_as_long(tmp_path):
    scenario = load_scenario(filename=long_cell_file(tmp_path))
    evaluator = LayoutEvaluator(scenario)
    assert evaluator.cell.plant.num_positions() == 6 * 6  # six six-joint arms
    rng = np.random.default_rng(3)
    lo, hi = [0, 0, 10, -180], [8, 3.35, 80, 180]
    layout = layout_from_vector(scenario.placement, rng.uniform(np.tile(lo, 4), np.tile(hi, 4)))
    assert_equal_to_dense(evaluator, layout)
    labels = evaluator.evaluate_layout(layout, keep_labels=True)[0].poses[0].labels
    X_WCs = [camera_transform(c) for c in layout.cameras]
    np.testing.assert_array_equal(labels, evaluator.reference_labels(
        X_WCs, evaluator.pose_list[0].q))
    library = evaluator.library
    assert library.nbytes < len(library) * library.dense_camera_bytes


def test_weighted_counts_match_voxel_volumes_on_a_grid_with_partial_voxels():
    grid = VoxelGrid([0, 0, 0], [1.03, 0.5, 0.47], 0.1)  # partial voxels on every far face
    weights = VoxelWeights(grid)
    rng = np.random.default_rng(0)
    words = word_count(grid.count)
    bits = rng.random((3, grid.count)) < 0.3
    packed = np.zeros((3, 1, words), dtype=np.uint64)
    for c in range(3):
        padded = np.zeros(words * 64, dtype=bool)
        padded[:grid.count] = bits[c]
        packed[c, 0] = np.packbits(padded, bitorder="little").view(np.uint64)
    library = stored_library([CameraVisibility.from_dense(packed[c, 0], packed[c])
                              for c in range(3)])
    covered, in_sight = layout_volumes(library, np.array([0, 2]), weights, np.array([0]))
    expected = grid.volumes()[bits[0] | bits[2]].sum()
    assert covered[0] == pytest.approx(expected, rel=1e-12)
    assert in_sight == pytest.approx(expected, rel=1e-12)
    everything = np.full(words, np.iinfo(np.uint64).max, dtype=np.uint64)
    everything[-1] = np.uint64((1 << (grid.count % 64)) - 1) if grid.count % 64 else \
        everything[-1]
    library = stored_library([CameraVisibility.from_dense(everything, everything[None])])
    covered, _ = layout_volumes(library, np.array([0]), weights, np.array([0]))
    assert covered[0] == pytest.approx(grid.volume, rel=1e-12)


def stored_library(visibilities, **kwargs):
    """A library holding the given visibilities in slots 0, 1, ... (in that order)."""
    library = VisibilityLibrary(lambda cameras: visibilities[:len(cameras)], **kwargs)
    library.slots(layout_from_vector(type("P", (), {"height": 2.0, "roll_deg": 0.0}),
                                     np.tile([0, 0, 0, 0], len(visibilities))
                                     + np.repeat(np.arange(len(visibilities)), 4)).cameras)
    return library


@pytest.mark.parametrize("words, first", [(100, 30), (70000, 69900)])
def test_a_block_keeps_the_poses_as_their_changes_from_a_base_row_and_reads_back_every_word(
        words, first):
    """Random sets where each word changes in at most 4 of the 9 poses: every row
    reads back bit for bit, whole (row) and word by word (region_ratios of
    one-voxel regions), and the block takes the words block_words says for the
    changes from the value most poses share (16-bit indices on a grid of 100
    words, 32-bit on one of 70,000), under the dense rows."""
    rng = np.random.default_rng(7)
    poses, n = 9, 40
    in_frustum = rng.integers(0, 2**63, n, dtype=np.uint64)
    covered = np.repeat(rng.integers(0, 2**63, (1, n), dtype=np.uint64), poses, axis=0)
    for j in range(n):  # pose 0 among the changed ones too
        changed = rng.choice(poses, size=rng.integers(0, 5), replace=False)
        covered[changed, j] = rng.integers(0, 2**63, len(changed), dtype=np.uint64)
    visibility = CameraVisibility(words, first, in_frustum, covered)
    library = VisibilityLibrary(lambda cameras: [visibility for _ in cameras])
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    slot = library.slots(layout_from_vector(placement, [0, 0, 1, 2]).cameras)
    majority = np.array([np.unique(column, return_counts=True)[0][np.argmax(
        np.unique(column, return_counts=True)[1])] for column in covered.T])
    changes = int(np.count_nonzero(covered != majority))
    assert library.index.itemsize == (2 if words <= 2**16 else 4)
    assert library.nbytes == 8 * block_words(n, poses, changes, library.index.itemsize)
    assert library.nbytes < visibility.nbytes
    for row, expected in enumerate([in_frustum, *covered]):
        dense = np.zeros(words, dtype=np.uint64)
        dense[first:first + n] = expected
        np.testing.assert_array_equal(library.row(slot[0], row), dense)
    # One-voxel regions inside the range and around it.
    voxels = rng.choice(np.arange(64 * (first - 5), 64 * min(words, first + n + 5)), size=300,
                        replace=False)
    bits = np.stack([unpack(library.row(slot[0], 1 + p), 64 * words)[voxels]
                     for p in range(poses)])
    for r, voxel in enumerate(voxels):
        ratios = region_ratios(library, slot, [voxel], np.ones((poses, 1)), np.arange(poses))
        np.testing.assert_array_equal(ratios, bits[:, r].astype(float))


def test_library_evicts_the_least_recent_camera_and_recomputes_it_exactly():
    computed = []

    def compute_many(cameras):
        computed.extend(cameras)
        return [CameraVisibility.from_dense(np.full(2, c.yaw_deg, np.uint64),
                                            np.full((1, 2), c.pitch_deg, np.uint64))
                for c in cameras]

    layouts = [layout_from_vector(type("P", (), {"height": 2.0, "roll_deg": 0.0}),
                                  [0, 0, pitch, yaw]) for pitch, yaw in ((1, 2), (3, 4), (5, 6))]
    per_camera = 8 * block_words(2, 1, 0)  # two words over one pose
    library = VisibilityLibrary(compute_many, max_bytes=2 * per_camera, min_capacity=1)
    for layout in layouts:
        library.slots(layout.cameras)
    assert len(library) == 2 and library.evictions == 1 and len(computed) == 3
    assert layouts[0].cameras[0] not in library and layouts[2].cameras[0] in library
    slot = library.slots(layouts[0].cameras)[0]  # evicted: computed again, same sets
    assert len(computed) == 4 and library.row(slot, 1)[0] == 1
    assert library.row(slot, 0)[0] == 2
    assert library.nbytes <= library.max_bytes


def test_a_layout_the_library_cannot_hold_is_refused_and_a_long_list_is_not():
    def compute_many(cameras):
        return [CameraVisibility(4, 1, np.full(2, 1, np.uint64), np.full((1, 2), 1, np.uint64))
                for _ in cameras]

    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    cameras = layout_from_vector(placement, np.repeat(np.arange(10), 4)).cameras
    library = VisibilityLibrary(compute_many, max_bytes=3 * 8 * block_words(2, 1, 0),
                                min_capacity=2)
    library.ensure(cameras)  # ten cameras, three fit: the last three stay
    assert len(library) == 3 and library.evictions == 7 and library.misses == 10
    assert all(c in library for c in cameras[-3:])
    assert library.row(library.slots(cameras[-1:])[0], 1).tolist() == [0, 1, 1, 0]
    with pytest.raises(MemoryError, match="one layout's cameras"):
        library.slots(cameras[:4])


def test_cameras_rendered_together_pose_by_pose_equal_algorithm_1(default_cell):
    """compute_many poses the robots once per pose for all its cameras (per sensor):
    each camera's covered sets still equal Algorithm 1 on a fresh render of that
    camera alone."""
    scenario, _ = default_cell
    evaluator = LayoutEvaluator(dataclasses.replace(scenario, sensors=["d435"]))
    renderer = evaluator.renderer
    cameras = layout_from_vector(evaluator.scenario.placement, np.array(
        [0.0, 0.0, 90, 45, 4.0, 3.35, 30, -135, 2.0, 0.0, 45, 90])).cameras
    cameras[2] = dataclasses.replace(cameras[2], sensor="d435")  # a second sensor's diagram
    before = renderer.renders, renderer.renders_reused
    started = time.perf_counter()
    visibilities = renderer.compute_many(cameras)
    elapsed = time.perf_counter() - started
    reused = sum(v.renders_reused for v in visibilities)
    assert reused >= 3  # the corner camera shares images between poses
    assert renderer.renders_reused - before[1] == reused
    assert renderer.renders - before[0] == 3 * len(renderer.poses) - reused
    # Each camera's drawing time is its own, counted once: a part of the call's; it
    # drew at least one geometry per image rendered, at most every geometry of the cell.
    assert min(v.render_s for v in visibilities) > 0
    assert sum(v.render_s for v in visibilities) < elapsed
    renderer.culling().show()
    every = renderer.culling().shown_geometries  # an image draws at most all of them
    for v in visibilities:  # the still bodies' image comes once, on top of the poses'
        assert 0 < v.geometries_drawn <= (len(renderer.poses) - v.renders_reused + 1) * every
    for camera, visibility in zip(cameras, visibilities):
        X_WC = camera_transform(camera)
        for p in range(0, len(renderer.poses), 4):
            labels = evaluator.reference_labels([X_WC], renderer.poses[p], [camera.sensor])
            dense = np.zeros(visibility.words, dtype=np.uint64)
            dense[visibility.first:visibility.first + visibility.covered.shape[1]] = \
                visibility.covered[p]
            np.testing.assert_array_equal(unpack(dense, len(labels)), labels == COVERED)


def test_a_full_library_compacts_once_for_many_cameras():
    """Once full, making room frees an eighth of the arena too: the next cameras
    store without moving every block again, and the stored sets stay exact."""
    def compute_many(cameras):
        return [CameraVisibility.from_dense(np.full(1, c.yaw_deg, np.uint64),
                                            np.full((1, 1), c.pitch_deg, np.uint64))
                for c in cameras]

    per_camera = 8 * block_words(1, 1, 0)  # one word over one pose, no changes
    library = VisibilityLibrary(compute_many, max_bytes=64 * per_camera, min_capacity=1)
    compactions = []
    make_room = library._make_room
    library._make_room = lambda size, keep: (compactions.append(size), make_room(size, keep))
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    for k in range(1, 201):
        camera = layout_from_vector(placement, [0, 0, k, k]).cameras[0]
        slot = library.slots([camera])[0]
        assert library.row(slot, 0)[0] == k and library.row(slot, 1)[0] == k
    assert library.evictions == 200 - len(library)
    # 64 fit; each compaction frees 8 slots more than the one camera it stores.
    assert len(compactions) <= (200 - 64) // 8 + 1


@pytest.mark.parametrize("words, poses", [(3350, 21), (20100, 21), (52400, 21), (10**7, 21)])
def test_a_render_chunk_holds_at_most_chunk_bytes_of_sets(words, poses):
    from drake_occl.evaluation.camera_visibility import CHUNK_BYTES, RENDER_CHUNK, chunk_cameras
    n, camera = chunk_cameras(words, poses), 8 * words * (1 + poses)
    assert 1 <= n <= RENDER_CHUNK
    # As many as fit (one at least, however large), up to RENDER_CHUNK.
    assert n == 1 or n * camera <= CHUNK_BYTES
    assert n == RENDER_CHUNK or (n + 1) * camera > CHUNK_BYTES


def test_frusta_meet_where_their_in_frustum_sets_share_a_voxel():
    words = 8
    # (first, in-frustum words) of a; of b, over a's range without a common bit; of c,
    # sharing one bit with a; of d, past a's range; of e, empty.
    full = 2**64 - 1
    blocks = [(1, [0b0011, 0, 0b1]), (2, [0b1100, 0b10]), (3, [0b1]), (5, [full, full]),
              (0, [])]
    visibilities = [CameraVisibility(words, first, np.array(f, dtype=np.uint64),
                                     np.zeros((1, len(f)), dtype=np.uint64))
                    for first, f in blocks]
    library = VisibilityLibrary(lambda batch: [visibilities[int(c.pitch_deg)] for c in batch])
    placement = type("P", (), {"height": 2.0, "roll_deg": 0.0})
    slots = library.slots(layout_from_vector(placement, np.repeat(np.arange(5), 4)).cameras)
    assert library.frusta_meet(int(slots[0]), slots).tolist() == [True, False, True, False,
                                                                   False]
    assert library.frusta_meet(int(slots[3]), slots).tolist() == [False, False, False, True,
                                                                   False]
