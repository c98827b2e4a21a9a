import numpy as np
import pytest

from lattice_sim.terrain import (
    ImageTerrainOptions,
    excess_green,
    load_mask,
    read_image,
    save_mask,
    synthetic_terrain,
    terrain_from_image,
)


def lag1_correlation(m: np.ndarray) -> float:
    x = m.astype(float) - m.mean()
    return float((x[:, :-1] * x[:, 1:]).mean() / x.var())


def test_synthetic_terrain_is_binary_and_seeded():
    a = synthetic_terrain(128, 3, rng=11)
    b = synthetic_terrain(128, 3, rng=11)
    c = synthetic_terrain(128, 3, rng=12)
    assert a.dtype == np.uint8 and set(np.unique(a)) <= {0, 1}
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_larger_cluster_radius_gives_more_spatial_correlation():
    r0 = np.mean([lag1_correlation(synthetic_terrain(200, 0, rng=s)) for s in range(3)])
    r5 = np.mean([lag1_correlation(synthetic_terrain(200, 5, rng=s)) for s in range(3)])
    assert abs(r0) < 0.05  # white noise
    assert r5 > 0.9
    assert r0 < r5


def test_excess_green_on_chromatic_coordinates():
    rgb = np.array([[[0, 255, 0], [100, 100, 100], [0, 0, 0]]], dtype=np.uint8)
    np.testing.assert_allclose(excess_green(rgb), [[2.0, 0.0, 0.0]])


def synthetic_field_photo():
    """Soil-coloured field with two green patches, inside a black no-data border."""
    img = np.zeros((260, 260, 3), dtype=np.uint8)
    img[30:230, 30:230] = (150, 120, 90)  # soil, ExG < 0
    img[50:110, 60:140] = (60, 150, 50)  # vegetation patch 1
    img[150:210, 130:200] = (70, 170, 60)  # vegetation patch 2
    truth = np.zeros((200, 200), dtype=np.uint8)
    truth[20:80, 30:110] = 1
    truth[120:180, 100:170] = 1
    return img, truth


def test_exg_pipeline_recovers_known_green_patches_and_drops_the_black_border():
    img, truth = synthetic_field_photo()
    got = terrain_from_image(img, 100, ImageTerrainOptions(smoothing_sigma_cells=1.0))
    expect = truth.reshape(100, 2, 100, 2).mean(axis=(1, 3)) > 0.5
    iou = np.logical_and(got, expect).sum() / np.logical_or(got, expect).sum()
    assert iou > 0.95
    assert got.shape == (100, 100)


def test_crop_uses_the_ground_sampling_distance():
    img, _ = synthetic_field_photo()
    # 0.1 m pixels and a 10 m field: a centred 100-pixel square of the valid region.
    got = terrain_from_image(
        img, 50, ImageTerrainOptions(field_size_m=10.0, gsd_m=0.1, smoothing_sigma_cells=0)
    )
    assert got.shape == (50, 50)
    with pytest.raises(ValueError, match="background"):
        terrain_from_image(np.zeros((20, 20, 3), np.uint8), 10)


def test_shipped_geotiff_reads_with_its_ground_sampling_distance():
    from pathlib import Path

    path = Path(__file__).parents[2] / "missions" / "data" / "neon-osbs029-10cm.tif"
    rgb, gsd = read_image(path)
    assert rgb.shape == (400, 400, 3)
    assert gsd == pytest.approx(0.1)
    frac = terrain_from_image(rgb, 400, ImageTerrainOptions(gsd_m=gsd)).mean()
    assert 0.3 < frac < 0.42  # the data README gives 0.36 at ExG > 0.08


@pytest.mark.parametrize("suffix", [".npy", ".png"])
def test_mask_round_trip(tmp_path, suffix):
    m = synthetic_terrain(64, 2, rng=0)
    save_mask(tmp_path / f"m{suffix}", m)
    np.testing.assert_array_equal(load_mask(tmp_path / f"m{suffix}"), m)


def test_missing_files_raise_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.png"):
        load_mask(tmp_path / "nope.png")
    with pytest.raises(FileNotFoundError, match=r"nope\.tif"):
        read_image(tmp_path / "nope.tif")
    (tmp_path / "junk.png").write_text("not an image")
    with pytest.raises(ValueError, match="cannot read"):
        read_image(tmp_path / "junk.png")
