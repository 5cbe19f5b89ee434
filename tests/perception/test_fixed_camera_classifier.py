"""FixedCameraClassifier: event-driven updates equal a full classification."""

import dataclasses

import numpy as np
import pytest

from drake_occl.config.layout import camera_pose_in_world
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.perception.fixed_camera_classifier import (
    SAMPLE,
    FixedCameraClassifier,
    _prefix_lengths,
)
from drake_occl.perception.occlusion_kernel import (
    COVERED,
    OCCLUDED,
    OUT_OF_SIGHT,
    classify_voxels_numpy,
    project_voxels,
    threshold_rows,
)
from drake_occl.perception.voxel_grid import VoxelGrid


class TestEventDrivenUpdates:
    """update() revisits only what changed and must equal a full classification."""

    def test_random_frames(self, d435_model):
        """Depths anywhere, NaN, 0, inf and past z_far, with a depth error's margin."""
        model = dataclasses.replace(d435_model(), margin=(0.011, 0.001, 0.005))
        grid = VoxelGrid([0, 0, 0], [3.0, 2.5, 2.0], 0.05)
        X_WCs = [camera_pose_in_world([-0.3, -0.3, 2.2], np.radians(40), np.radians(35)),
                 camera_pose_in_world([3.2, 2.8, 2.2], np.radians(-140), np.radians(40)),
                 camera_pose_in_world([1.5, 1.25, 2.3], 0.0, np.pi / 2)]
        classifier = FixedCameraClassifier(grid, model, X_WCs, 0.025)
        rng = np.random.default_rng(0)
        depths = [rng.uniform(0.5, 4.5, (87, 116)).astype(np.float32) for _ in X_WCs]
        np.testing.assert_array_equal(classifier.update(depths), classifier.classify(depths))
        special = np.array([np.inf, 0.0, np.nan, 0.05, 7.0], np.float32)
        for fraction in (0.05, 0.05, 0.3, 0.0, 1.0):
            for d in depths:
                changed = rng.random(d.shape) < fraction
                d[changed] = rng.uniform(0.2, 5.0, changed.sum())
                odd = changed & (rng.random(d.shape) < 0.1)
                d[odd] = rng.choice(special, odd.sum())
            labels = classifier.update(depths)
            np.testing.assert_array_equal(labels, classifier.classify(depths))
            assert not labels.flags.writeable
            np.testing.assert_array_equal(classifier.state.thresholds[:-1], threshold_rows(
                depths, classifier.models, 0.025).reshape(-1))

    def test_a_stream_of_frames_at_and_beside_the_voxel_depths(self, d435_model):
        """With no tolerance and no margin a pixel's threshold is its measured depth. Over
        40 frames a random fifth of the pixels each measure exactly a voxel depth on their
        ray, one float32 nearer or farther, a random depth, too far (beyond z_far, inf),
        too close (below z_near, 0) or NaN, so that prefixes grow and shrink onto, just
        short of and just past a voxel: every update equals a full classification, every
        covered prefix is searchsorted "right" of its ray, and every tenth frame is
        the numpy reference's."""
        model = d435_model()
        assert model.margin == (0.0, 0.0, 0.0)
        grid = VoxelGrid([0, 0, 0], [3.0, 2.5, 2.0], 0.05)
        X_WCs = [camera_pose_in_world([-0.3, -0.3, 2.2], np.radians(40), np.radians(35)),
                 camera_pose_in_world([3.2, 2.8, 2.2], np.radians(-140), np.radians(40))]
        classifier = FixedCameraClassifier(grid, model, X_WCs, 0.0)
        rng = np.random.default_rng(7)
        depths = [rng.uniform(0.5, 4.5, (87, 116)).astype(np.float32) for _ in X_WCs]
        classifier.update(depths)
        offsets, _, ray_depths, _ = classifier._rays
        rays = np.split(ray_depths, offsets[1:-1])
        state = classifier.state
        beside = {"at": lambda d: d, "nearer": lambda d: np.nextafter(d, np.float32(0)),
                  "farther": lambda d: np.nextafter(d, np.float32(np.inf))}
        for frame in range(40):
            for c, d in enumerate(depths):
                flat = d.reshape(-1)
                for p in np.flatnonzero(rng.random(flat.size) < 0.2):
                    ray = rays[c * classifier.num_pixels + p]
                    kind = rng.choice(["at", "nearer", "farther", "random", "odd"])
                    if kind in beside and ray.size:
                        flat[p] = beside[kind](rng.choice(ray))
                    elif kind == "odd":
                        flat[p] = rng.choice(np.float32([np.inf, 6.0, 0.05, 0.0, np.nan]))
                    else:
                        flat[p] = rng.uniform(0.2, 5.0)
            labels = classifier.update(depths)
            assert classifier.changed_pixels > 0.1 * classifier.none
            np.testing.assert_array_equal(labels, classifier.classify(depths))
            np.testing.assert_array_equal(state.lengths, [
                np.searchsorted(ray, t, "right") for ray, t in zip(rays, state.thresholds)])
            np.testing.assert_array_equal(state.thresholds[:-1], threshold_rows(
                depths, classifier.models, 0.0).reshape(-1))  # the full frame's, exactly
            if frame % 10 == 0:
                np.testing.assert_array_equal(labels, classify_voxels_numpy(
                    grid.centres(), model, X_WCs, depths, 0.0))

    def test_depth_images_of_the_wrong_shape_are_refused(self, d435_model):
        """A flat image or a transposed one, in the first frame or a later one; a refused
        frame leaves the stream as it stood."""
        model = d435_model()
        classifier = FixedCameraClassifier(VoxelGrid([0, 0, 0], [2, 2, 2], 0.2), model,
                                           [camera_pose_in_world([1, 1, 2.5], 0, np.pi / 2)],
                                           0.05)
        image = np.full((model.height, model.width), 2.0, np.float32)
        for _ in range(2):
            for bad in (image.reshape(-1), image.T):
                with pytest.raises(ValueError, match=r"depths\[0\]: expected shape \(87, 116\)"):
                    classifier.update([bad])
            classifier.update([image])
        assert classifier.state.frames == 2
        assert classifier.changed_pixels == 0  # the second frame was event-driven

    def test_a_stream_whose_update_raised_starts_again_in_full(self, d435_model, monkeypatch):
        """An update that fails half way leaves counts and labels half moved: the stream's
        next frame is classified from scratch, not from them."""
        import drake_occl.perception.fixed_camera_classifier as module
        model = d435_model()
        grid = VoxelGrid([0, 0, 0], [3.0, 2.5, 2.0], 0.1)
        classifier = FixedCameraClassifier(
            grid, model, [camera_pose_in_world([1.5, 1.25, 2.3], 0.0, np.pi / 2)], 0.05)
        far = [np.full((model.height, model.width), 2.5, np.float32)]
        near = [np.full((model.height, model.width), 1.0, np.float32)]  # 1.3 m above the floor
        classifier.update(far)

        def fails_half_way(*args):
            labels = args[-1]
            labels[:labels.size // 2] = COVERED
            raise MemoryError
        with monkeypatch.context() as patch:
            patch.setattr(module, "_update_changed", fails_half_way)
            with pytest.raises(MemoryError):
                classifier.update(near)
        assert classifier.state.frames == -1
        assert not classifier.state.labels.flags.writeable  # the labels given out, half moved
        labels = classifier.update(near)
        assert classifier.changed_pixels is None and classifier.state.frames == 1
        np.testing.assert_array_equal(labels, classifier.classify(near))
        assert np.count_nonzero(labels == OCCLUDED) > 0

    def test_robot_motion_frames(self, load_cell, cell_yaml):
        scenario = load_cell(cell_yaml(scenarios="""
          - name: path
            poses: [{arm: [0, 0, 0, 0, 0, 0]}, {arm: [0.1, 0, 0, 0, 0, 0]},
                    {arm: [0.3, 0.2, 0, 0, 0.5, 0]}, {arm: [1.2, 0.5, 0.3, 0, 1.0, 0]},
                    {arm: [1.2, 0.5, 0.3, 0, 1.0, 0]}, {arm: [0, 0, 0, 0, 0, 0]}]"""),
                             voxel_size=0.04)
        evaluator = LayoutEvaluator(scenario)
        X_WCs = [camera_pose_in_world([0, 0, 2.2], np.radians(45), np.radians(40)),
                 camera_pose_in_world([2, 2, 2.2], np.radians(-135), np.radians(40))]
        classifier = FixedCameraClassifier(evaluator.grid, evaluator.cell.camera_model, X_WCs,
                                           evaluator.tolerance)
        for pose in evaluator.poses["path"]:
            depths = [evaluator.renderer.depth(X_WC, pose.q) for X_WC in X_WCs]
            np.testing.assert_array_equal(classifier.update(depths), classifier.classify(depths))


class TestPrecomputedRows:
    """The rows (nearest camera first, global pixels) and the sampled prefix search."""

    def test_voxels_exactly_at_the_threshold_are_covered(self, d435_model):
        """Each pixel measures exactly the stored depth of one voxel on its ray (no
        tolerance, no margin: the threshold is that depth): that voxel and the nearer
        ones are covered, the farther ones occluded, in a full frame, in an update and in
        the numpy reference; one float32 nearer, the voxel is occluded."""
        model = d435_model()
        grid = VoxelGrid([0.5, -1.2, -0.9], [3.5, 1.2, 0.9], 0.05)
        X_WC = camera_pose_in_world([0.0, 0.0, 0.0], 0.0, 0.0)
        pixels = np.empty((grid.count, 1), np.int32)
        depths = np.empty((grid.count, 1), np.float32)
        project_voxels(grid, model, [X_WC], pixels, depths)
        pixel, depth = pixels[:, 0], depths[:, 0]
        seen = np.flatnonzero(pixel >= 0)
        rng = np.random.default_rng(2)
        chosen = rng.permutation(seen)  # one voxel of each seen pixel: the last written wins
        image = np.full(model.pixels, np.inf, np.float32)
        image[pixel[chosen]] = depth[chosen]
        ties = seen[depth[seen] == image[pixel[seen]]]
        assert ties.size >= np.unique(pixel[seen]).size  # every seen pixel has its tie
        classifier = FixedCameraClassifier(grid, model, [X_WC], 0.0)
        classifier.update([np.full((model.height, model.width), np.inf, np.float32)])
        for frame in (image, np.nextafter(image, np.float32(0.0))):
            expected = np.full(grid.count, OUT_OF_SIGHT)
            expected[seen] = np.where(depth[seen] <= frame[pixel[seen]], COVERED, OCCLUDED)
            frames = [frame.reshape(model.height, model.width)]
            np.testing.assert_array_equal(
                classify_voxels_numpy(grid.centres(), model, [X_WC], frames, 0.0), expected)
            np.testing.assert_array_equal(classifier.classify(frames), expected)
            np.testing.assert_array_equal(classifier.update(frames), expected)
            assert np.all(expected[ties] == (COVERED if frame is image else OCCLUDED))

    def test_the_sampled_search_is_numpys_searchsorted(self):
        """Per pixel, the covered prefix's length is searchsorted "right" on rays of
        every length around the sample stride, with thresholds on, between and past the
        sampled depths, ties included."""
        rng = np.random.default_rng(5)
        lengths = [0, 1, 2, SAMPLE - 1, SAMPLE, SAMPLE + 1, 2 * SAMPLE, 3 * SAMPLE + 5, 200]
        rays = [np.sort(rng.choice(np.float32([0.5, 1.0, 1.5, 2.0, 2.5]), n).astype(np.float32)
                        + np.float32(rng.integers(0, 3)) * np.float32(0.25))
                for n in lengths for _ in range(12)]
        offsets = np.concatenate([[0], np.cumsum([r.size for r in rays])]).astype(np.int64)
        ray_depths = np.concatenate(rays).astype(np.float32)
        samples = ray_depths[::SAMPLE].copy()
        for trial in range(6):
            thresholds = np.array([
                rng.choice([*r, -np.inf, np.inf, 0.75, 3.0]) if r.size else np.float32(1.0)
                for r in rays], np.float32)
            if trial == 5:  # just below each ray's sampled depths
                thresholds = np.nextafter(thresholds, np.float32(-np.inf))
            found = np.empty(len(rays), np.int32)
            _prefix_lengths(offsets, ray_depths, samples, thresholds, found)
            np.testing.assert_array_equal(
                found, [np.searchsorted(r, t, "right") for r, t in zip(rays, thresholds)])

    def test_global_pixels_past_16_bits(self, d435_model):
        """Seven cameras of 116 x 87 pixels have 70,644 global pixels: the rows are
        uint32 and every form still equals the numpy reference."""
        model = d435_model()
        grid = VoxelGrid([0, 0, 0], [3.0, 2.5, 2.0], 0.1)
        rng = np.random.default_rng(4)
        X_WCs = [camera_pose_in_world([rng.uniform(-0.5, 3.5), rng.uniform(-0.5, 3.0), 2.3],
                                      rng.uniform(-np.pi, np.pi), np.radians(40))
                 for _ in range(7)]
        classifier = FixedCameraClassifier(grid, model, X_WCs, 0.05)
        assert classifier.rows.dtype == np.uint32
        for _ in range(3):
            depths = [rng.uniform(0.5, 4.5, (model.height, model.width)).astype(np.float32)
                      for _ in X_WCs]
            reference = classify_voxels_numpy(grid.centres(), model, X_WCs, depths, 0.05)
            assert np.count_nonzero(reference == COVERED) > 0.1 * grid.count
            np.testing.assert_array_equal(classifier.classify(depths), reference)
            np.testing.assert_array_equal(classifier.update(depths), reference)

    def test_no_camera_is_refused(self, d435_model):
        with pytest.raises(ValueError, match="X_WCs: 1 to 255 cameras"):
            FixedCameraClassifier(VoxelGrid([0, 0, 0], [1, 1, 1], 0.5), d435_model(), [], 0.05)
