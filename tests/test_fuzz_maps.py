"""Issue 6: the map_server reader and the image loader under hypothesis-generated bad input.

Every malformed input must raise MapFormatError (or a subclass) naming the file and the field,
never a traceback from deep inside yaml, OpenCV or numpy.
"""

from pathlib import Path

import cv2
import numpy as np
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from explorekit.engine.maps import MapFormatError, load_map_server
from explorekit.nn.render import MapImageError, load_map_image

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

GOOD = {"image": "m.png", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}
yaml_values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_subnormal=False),
                        st.text(max_size=20), st.lists(st.floats(allow_nan=True, allow_subnormal=False), max_size=4),
                        st.dictionaries(st.text(max_size=5), st.integers(), max_size=2))


def folder_with_png(tmp: Path) -> Path:
    cv2.imwrite(str(tmp / "m.png"), np.full((8, 8), 254, np.uint8))
    return tmp


def assert_clean(exc: MapFormatError, path: Path) -> None:
    assert str(path) in str(exc) and exc.field


@SETTINGS
@given(data=st.binary(max_size=400))
def test_random_bytes_as_yaml(tmp_path, data):
    path = folder_with_png(tmp_path) / "m.yaml"
    path.write_bytes(data)
    try:
        load_map_server(path)
    except MapFormatError as exc:
        assert_clean(exc, path)


@SETTINGS
@given(key=st.sampled_from(sorted(GOOD)), value=yaml_values)
@example(key="image", value="\x00")  # a NUL in a path made pathlib raise ValueError, not a MapFormatError
def test_wrong_types_and_values_for_each_key(tmp_path, key, value):
    path = folder_with_png(tmp_path) / "m.yaml"
    path.write_text(yaml.safe_dump({**GOOD, key: value}))
    try:
        load_map_server(path)
    except MapFormatError as exc:
        assert_clean(exc, path)
        assert exc.field in (key, "image", "free_thresh")


@SETTINGS
@given(missing=st.sets(st.sampled_from(sorted(GOOD)), min_size=1),
       extra=st.dictionaries(st.text(min_size=1, max_size=8), st.integers(), max_size=2))
def test_missing_and_extra_keys(tmp_path, missing, extra):
    doc = {k: v for k, v in GOOD.items() if k not in missing}
    doc.update({k: v for k, v in extra.items() if k not in GOOD})
    path = folder_with_png(tmp_path) / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        load_map_server(path)
    except MapFormatError as exc:
        assert_clean(exc, path)


@SETTINGS
@given(cut=st.integers(0, 200), noise=st.binary(max_size=64))
def test_truncated_and_corrupted_pngs(tmp_path, cut, noise):
    image = np.random.default_rng(cut).integers(0, 255, (30, 40), dtype=np.uint8)
    ok, encoded = cv2.imencode(".png", image)
    data = encoded.tobytes()
    (tmp_path / "m.png").write_bytes(data[: min(cut, len(data) - 1)] + noise)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    try:
        load_map_server(path)
    except MapFormatError as exc:
        assert_clean(exc, path)
        assert exc.field == "image"
    try:
        load_map_image(tmp_path / "m.png", size=64)
    except MapImageError as exc:
        assert "m.png" in str(exc)


def test_huge_dimensions_outside_folder_non_utf8_and_zero_resolution(tmp_path):
    header = cv2.imencode(".png", np.zeros((1, 1), np.uint8))[1].tobytes()
    huge = bytearray(header)
    huge[16:24] = (100000).to_bytes(4, "big") + (100000).to_bytes(4, "big")  # IHDR width × height
    (tmp_path / "m.png").write_bytes(bytes(huge))
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    try:
        load_map_server(path)
        raise AssertionError("a 10^10-pixel header must be refused")
    except MapFormatError as exc:
        assert exc.field == "image"
    for doc, field in (({**GOOD, "image": "/etc/passwd"}, "image"), ({**GOOD, "resolution": 0.0}, "resolution")):
        path.write_text(yaml.safe_dump(doc))
        try:
            load_map_server(path)
            raise AssertionError(doc)
        except MapFormatError as exc:
            assert exc.field == field
    path.write_bytes("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n# caf\xe9\n".encode("latin-1"))
    try:
        load_map_server(path)
        raise AssertionError("latin-1 YAML must be refused")
    except MapFormatError as exc:
        assert "UTF-8" in str(exc)
