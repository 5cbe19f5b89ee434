import numpy as np
import pytest

from drake_occl.config.sensor_catalog import load_sensor_catalog
from drake_occl.perception.depth_camera import DepthError, depth_image


def test_field_of_view_is_kept_at_low_resolution(d435_model):
    model = d435_model()
    assert model.fx != model.fy
    # The image edges sit at +-40 and +-29 degrees from the optical axis.
    np.testing.assert_allclose(model.cx / model.fx, np.tan(np.radians(40)), rtol=1e-9)
    np.testing.assert_allclose(model.cy / model.fy, np.tan(np.radians(29)), rtol=1e-9)
    assert (model.width, model.height) == (116, 87)
    assert (model.z_near, model.z_far) == (0.1, 5.0)


def test_min_pool_keeps_the_nearest_surface_of_every_block(d435_model):
    model = d435_model()
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 4.0, size=(480, 640)).astype(np.float32)
    pooled = model.pool(depth)
    assert pooled.shape == (87, 116)
    # Independently: a rendered pixel's centre ray falls in low-res pixel
    # floor((u + 0.5) * w / W); that pixel must hold no more than the rendered one.
    rows = ((np.arange(480) + 0.5) * 87 / 480).astype(int)
    cols = ((np.arange(640) + 0.5) * 116 / 640).astype(int)
    assert np.all(pooled[rows[:, None], cols[None, :]] <= depth)
    # And every pooled value is the depth of some rendered pixel of its block.
    for v, u in [(0, 0), (40, 57), (86, 115)]:
        rows = slice(v * 480 // 87, -(-(v + 1) * 480 // 87))
        cols = slice(u * 640 // 116, -(-(u + 1) * 640 // 116))
        block = depth[rows, cols]
        assert pooled[v, u] == block.min()


def test_min_pool_reports_missing_measurements(d435_model):
    model = d435_model()
    depth = np.full((480, 640), 2.0, np.float32)
    depth[100, 200] = np.nan
    depth[300:, :] = np.inf
    pooled = model.pool(depth)
    assert pooled[int(100.5 * 87 / 480), int(200.5 * 116 / 640)] == 0.0
    assert np.isinf(pooled[-1, 0]) and pooled[0, 0] == 2.0


def test_an_image_at_detection_size_is_kept_with_missing_measurements_as_0(d435_model):
    model = d435_model()
    depth = np.random.default_rng(4).uniform(0.5, 4.0, (87, 116, 1)).astype(np.float32)
    depth[3, 5, 0], depth[7, 9, 0], depth[8, 1, 0] = np.nan, np.inf, -np.inf
    expected = np.where(np.isnan(depth[:, :, 0]), np.float32(0), depth[:, :, 0])
    pooled = model.pool(depth)
    np.testing.assert_array_equal(pooled, expected)
    assert np.isnan(depth[3, 5, 0])  # the image given is left as it was
    with pytest.raises(ValueError, match="depth image is 87x116, expected 640x480 or 116x87"):
        model.pool(depth[:, :, 0].T)


def test_a_depth_image_holds_the_matrix_it_was_made_of():
    depth = np.arange(12, dtype=np.float32).reshape(3, 4)
    image = depth_image(depth)
    assert (image.width(), image.height()) == (4, 3)
    np.testing.assert_array_equal(image.data[:, :, 0], depth)


def test_vendor_error_figures_become_the_error_model():
    catalog = load_sensor_catalog()
    # Intel: RMS <= 2 % at 2 m (D435), at 4 m (D455): sigma = k z^2.
    assert DepthError.of_sensor(catalog["d435"]).sigma_per_m2 == pytest.approx(0.02 / 2.0)
    assert DepthError.of_sensor(catalog["d455"]).sigma_per_m2 == pytest.approx(0.02 / 4.0)
    # Microsoft: sigma <= 17 mm, systematic < 11 mm + 0.1 % of the distance.
    tof = DepthError.of_sensor(catalog["azure_kinect_nfov"])
    assert (tof.sigma_m, tof.bias_m, tof.bias_fraction, tof.sigma_per_m2) == pytest.approx(
        (0.017, 0.011, 0.001, 0.0))
    c0, c1, c2 = tof.margin_coefficients(2.0)
    assert (c0, c1, c2) == pytest.approx((2 * 0.017 + 0.011, 0.001, 0.0))
