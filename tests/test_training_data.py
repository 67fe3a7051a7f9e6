"""Training-data options: augmentation and the named procedural sets of the generation config."""

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from explorekit.nn.render import frame_map_image, read_map_image
from training.artefacts import MIXED_FAN_SHARE, draw_artefacts
from training.buildings import buildings_of
from training.data import augment


def _dihedral(image):
    out = []
    for k in range(4):
        turned = np.rot90(image, k)
        out += [turned, turned[:, ::-1]]
    return out


def test_augment_draws_a_dihedral_transform_and_is_seeded():
    images = np.random.default_rng(1).integers(0, 255, (6, 32, 32), dtype=np.uint8)
    out = augment(images, np.random.default_rng(5))
    assert out.shape == images.shape and out.dtype == np.uint8
    for image, augmented in zip(images, out):
        assert any(np.array_equal(augmented, t) for t in _dihedral(image))
    assert np.array_equal(out, augment(images, np.random.default_rng(5)))


def test_zoom_out_shrinks_the_map_onto_an_unknown_canvas():
    images = np.full((8, 64, 64), 254, dtype=np.uint8)
    out = augment(images, np.random.default_rng(0), zoom_probability=1.0, zoom_range=(0.5, 0.5))
    for image in out:
        free = np.argwhere(image == 254)
        assert len(free) == 32 * 32
        assert (free.max(axis=0) - free.min(axis=0) == 31).all()
        assert np.count_nonzero(image == 205) == 64 * 64 - 32 * 32


def test_zoom_with_thin_walls_lets_a_broken_wall_fade_that_keep_walls_draws_whole():
    images = np.full((4, 80, 80), 254, dtype=np.uint8)
    images[:, ::2, 40] = 0  # a dotted wall: one wall pixel in every other row
    kept = augment(images, np.random.default_rng(0), zoom_probability=1.0, zoom_range=(0.4, 0.4), keep_walls=True, levels=True)
    thin = augment(images, np.random.default_rng(0), zoom_probability=1.0, zoom_range=(0.4, 0.4), keep_walls=True, levels=True,
                   zoom_thin_walls=1.0)
    for with_walls, thinned in zip(kept, thin):
        assert np.count_nonzero(with_walls == 0) == 32  # a whole wall line across the shrunk map
        assert np.count_nonzero(thinned == 0) <= 16  # at most half of it
        assert set(np.unique(thinned)) <= {0, 205, 254}


def test_procedural_sets_are_named_groups_with_their_own_options():
    section = {"procedural": 2, "procedural_sets": [{"name": "long", "count": 3, "seed_start": 10, "options": {"min_side_m": 14.0}}]}
    buildings = buildings_of("train", section, 0, 0.0)
    assert [b.building_id for b in buildings] == ["procedural_0", "procedural_1", "procedural_long_10", "procedural_long_11",
                                                  "procedural_long_12"]
    assert buildings[2].options == (("min_side_m", 14.0),) and buildings[0].options == ()
    small_set = {"name": "x", "count": 1, "options": {"min_side_m": 14.0, "max_side_m": 16.0}}
    (small,) = buildings_of("train", {"procedural_sets": [small_set]}, 0, 0.0)
    assert max(small.load({}).grid.shape) <= (16.0 + 2 * 5.0) / 0.1 + 4  # a side of at most 16 m plus the 5 m margins


def _published_map() -> np.ndarray:
    """A framed explored map of the published collection at 256 px, three grey levels."""
    source = Path(__file__).resolve().parents[2] / "shared" / "maps" / "published_kth_mit"
    rows = [r for r in csv.DictReader((source / "manifest.csv").open(newline="")) if r["label"] == "explored"]
    return frame_map_image(read_map_image(source / rows[0]["file"]), 256, 0.1, "levels").image


def test_artefacts_speck_the_free_space_and_ray_into_the_unknown_without_breaking_walls():
    image = _published_map()
    rng = np.random.default_rng(3)
    drawn = [draw_artefacts(image, rng) for _ in range(20)]
    for out in drawn:
        assert set(np.unique(out)) <= {0, 205, 254}
        assert np.all(out[image == 0] == 0)  # walls stay whole
        changed = out != image
        assert np.all((image[changed] == 254) | ((image[changed] == 205) & (out[changed] == 254)))
    assert any(np.count_nonzero((image == 254) & (out == 0)) > 100 for out in drawn)
    assert any(np.count_nonzero((image == 254) & (out == 205)) > 100 for out in drawn)
    assert any(np.count_nonzero((image == 205) & (out == 254)) > 10 for out in drawn)
    assert np.array_equal(draw_artefacts(image, np.random.default_rng(3)), drawn[0])


def test_ray_fans_reach_far_into_the_unknown_and_open_only_a_few_windows():
    image = _published_map()
    known = (image != 205).astype(np.uint8)
    distance = cv2.distanceTransform(1 - known, cv2.DIST_L2, 3)
    reach = []
    for seed in range(20):
        out = draw_artefacts(image, np.random.default_rng(seed), rays="fans")
        assert set(np.unique(out)) <= {0, 205, 254}
        assert np.count_nonzero((image == 0) & (out != 0)) <= 0.01 * np.count_nonzero(image == 0)  # a few windows
        ray = (image == 205) & (out == 254)
        reach.append(float(distance[ray].max()) if ray.any() else 0.0)
    single = [draw_artefacts(image, np.random.default_rng(seed)) for seed in range(20)]
    single_reach = [float(distance[(image == 205) & (out == 254)].max(initial=0.0)) for out in single]
    assert max(reach) > 0.1 * image.shape[0] and np.median(reach) > np.median(single_reach)
    with pytest.raises(ValueError, match="rays='beams'"):
        draw_artefacts(image, np.random.default_rng(0), rays="beams")


def test_mixed_rays_draw_fans_on_some_images_and_lone_rays_on_the_others():
    image = _published_map()
    styles = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        style = "fans" if rng.random() < MIXED_FAN_SHARE else "single"
        assert np.array_equal(draw_artefacts(image, np.random.default_rng(seed), rays="mixed"), draw_artefacts(image, rng, rays=style))
        styles.append(style)
    assert 5 <= styles.count("fans") <= 15


def test_augment_draws_artefacts_on_the_given_share_of_images():
    images = np.repeat(_published_map()[None], 40, axis=0)
    clean = augment(images, np.random.default_rng(0))
    specked = augment(images, np.random.default_rng(0), artefact_probability=0.5)
    differs = [not np.array_equal(np.sort(a.ravel()), np.sort(b.ravel())) for a, b in zip(clean, specked)]
    assert 8 <= sum(differs) <= 32
