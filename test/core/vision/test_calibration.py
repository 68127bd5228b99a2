"""Calibration: YAML loading and validation, the homography, the default simulated camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hierplan.vision import (
    Calibration,
    CalibrationError,
    VisionError,
    default_calibration,
    load_calibration,
    parse_calibration,
    save_calibration,
)
from hierplan.world import World

FIELD = (3.6576, 2.4384)


def good() -> dict[str, object]:
    return {
        "image_size": [320, 240],
        "points": [
            {"pixel": [4.0, 236.0], "world": [0.0, 0.0]},
            {"pixel": [316.0, 236.0], "world": [3.6, 0.0]},
            {"pixel": [316.0, 4.0], "world": [3.6, 2.4]},
            {"pixel": [4.0, 4.0], "world": [0.0, 2.4]},
        ],
    }


def test_default_calibration_puts_world_axes_the_right_way_round(world: World) -> None:
    cal = default_calibration(world.field_size)
    assert cal.image_size == (320, 240)
    corners = cal.world_to_pixel([[0, 0], [world.width, 0], [0, world.height]])
    origin, x_end, y_end = corners
    # x grows to the right in the image, y grows *up* (v decreases).
    assert x_end[0] > origin[0] + 300
    assert abs(x_end[1] - origin[1]) < 1e-6
    assert y_end[1] < origin[1] - 200
    assert abs(y_end[0] - origin[0]) < 1e-6
    # The whole field is inside the image, with a margin.
    w, h = cal.image_size
    all_c = cal.world_to_pixel([[0, 0], [world.width, 0], [world.width, world.height]])
    assert np.all(all_c >= 3.0)
    assert np.all(all_c[:, 0] <= w - 4)
    assert np.all(all_c[:, 1] <= h - 4)
    # ~1.17 cm per pixel at 320 x 240 over 3.66 m.
    assert cal.pixels_per_metre((1.8, 1.2)) == pytest.approx(312 / world.width, rel=1e-6)


def test_round_trip_and_jacobian() -> None:
    cal = default_calibration(FIELD, tilt=0.3)
    pts = np.array([[0.3, 0.4], [1.8, 1.2], [3.5, 2.3]])
    np.testing.assert_allclose(cal.pixel_to_world(cal.world_to_pixel(pts)), pts, atol=1e-9)
    uv = cal.world_to_pixel(pts[1:2])[0]
    j = cal.jacobian_pixel_to_world(uv)
    eps = 1e-4
    num = np.column_stack(
        [
            (
                cal.pixel_to_world([uv + np.array([eps, 0.0])])
                - cal.pixel_to_world([uv - np.array([eps, 0.0])])
            )[0],
            (
                cal.pixel_to_world([uv + np.array([0.0, eps])])
                - cal.pixel_to_world([uv - np.array([0.0, eps])])
            )[0],
        ]
    ) / (2 * eps)
    np.testing.assert_allclose(j, num, rtol=1e-5, atol=1e-9)


def test_tilt_makes_the_far_edge_shorter() -> None:
    flat = default_calibration(FIELD)
    tilted = default_calibration(FIELD, tilt=0.3)
    far = tilted.world_to_pixel([[0, FIELD[1]], [FIELD[0], FIELD[1]]])
    near = tilted.world_to_pixel([[0, 0], [FIELD[0], 0]])
    assert far[1, 0] - far[0, 0] == pytest.approx(0.7 * (near[1, 0] - near[0, 0]), rel=1e-6)
    assert tilted.pixels_per_metre((1.8, 2.3)) < flat.pixels_per_metre((1.8, 2.3))


def test_yaml_round_trip(tmp_path: Path) -> None:
    cal = default_calibration(FIELD, 640, 480, tilt=0.2)
    path = tmp_path / "calib.yaml"
    save_calibration(cal, path)
    back = load_calibration(path)
    assert back.image_size == (640, 480)
    assert back.field == pytest.approx(FIELD)
    np.testing.assert_allclose(back.H, cal.H, rtol=1e-4, atol=1e-6)


def test_more_than_four_points_least_squares() -> None:
    data = good()
    pts = data["points"]
    assert isinstance(pts, list)
    pts.append({"pixel": [160.3, 119.8], "world": [1.8, 1.2]})
    cal = parse_calibration(data)
    np.testing.assert_allclose(cal.world_to_pixel([[1.8, 1.2]])[0], [160, 120], atol=0.5)


def _with(mut: object) -> dict[str, object]:
    data = good()
    assert callable(mut)
    mut(data)
    return data


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (_with(lambda d: d.pop("points")), r"points: missing required key"),
        (_with(lambda d: d.pop("image_size")), r"image_size: missing required key"),
        (_with(lambda d: d["points"].pop()), r"at least 4 points, got 3"),
        (_with(lambda d: d["points"][1].pop("world")), r"points\[1\]\.world: missing"),
        (_with(lambda d: d["points"][2].update(pixel=[1.0])), r"points\[2\]\.pixel: expected two"),
        (
            _with(lambda d: d["points"][0].update(world=[float("nan"), 0.0])),
            r"points\[0\]\.world: NaN",
        ),
        (_with(lambda d: d.update(image_size=[320])), r"image_size: expected \[width, height\]"),
        (_with(lambda d: d.update(image_size=[0, 240])), r"image_size: must be two positive"),
        (_with(lambda d: d.update(points="x")), r"points: expected a list"),
        (
            # Three of four points on one line: no unique homography.
            _with(lambda d: d["points"][2].update(world=[1.8, 0.0])),
            r"degenerate",
        ),
        (
            _with(
                lambda d: [
                    p.update(world=[float(i), float(i)], pixel=[10.0 * i, 5.0 * i])
                    for i, p in enumerate(d["points"])
                ]
            ),
            r"degenerate",
        ),
        (
            # Swapped correspondences: the four points cannot be matched consistently.
            _with(lambda d: d["points"].append({"pixel": [10.0, 10.0], "world": [3.0, 0.2]})),
            r"inconsistent correspondences",
        ),
        ([1, 2, 3], r"expected a mapping"),
    ],
)
def test_bad_calibrations_are_refused(data: object, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        parse_calibration(data)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="cannot read calibration file"):
        load_calibration(tmp_path / "missing.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("points: [unclosed")
    with pytest.raises(CalibrationError, match="not valid YAML"):
        load_calibration(p)
    p.write_text(yaml.safe_dump({"image_size": [320, 240], "points": []}))
    with pytest.raises(CalibrationError, match=r"bad\.yaml: points: a homography needs"):
        load_calibration(p)
    p.write_text(
        "image_size: [320, 240]\npoints:\n" + "  - {pixel: [.nan, 1], world: [0, 0]}\n" * 4
    )
    with pytest.raises(CalibrationError, match="NaN"):
        load_calibration(p)


def test_default_calibration_arguments() -> None:
    with pytest.raises(CalibrationError, match="tilt must be in"):
        default_calibration(FIELD, tilt=0.9)
    with pytest.raises(CalibrationError, match="field size must be positive"):
        default_calibration((0.0, 1.0))
    assert issubclass(CalibrationError, VisionError)
    assert isinstance(default_calibration(FIELD), Calibration)
