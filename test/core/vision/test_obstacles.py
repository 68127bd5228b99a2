"""Obstacle detection on rendered frames: outlines contain the obstacles (and not much more),
small obstacles are found, the robot is never an obstacle, specks do not persist, tracking ids."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from hierplan.geometry import ConvexPolygon
from hierplan.sim.worlds import min_width
from hierplan.vision import (
    Calibration,
    Localiser,
    ObstacleDetector,
    ObstacleTracker,
    Renderer,
    RenderOptions,
    VisionError,
    default_calibration,
    polygons_differ,
)
from hierplan.world import World, parse_world


def iou(a: ConvexPolygon, b: ConvexPolygon) -> float:
    pa, pb = Polygon(a.vertices), Polygon(b.vertices)
    return float(pa.intersection(pb).area / pa.union(pb).area)


def best_iou(truth: ConvexPolygon, found: list[ConvexPolygon]) -> float:
    return max((iou(truth, f) for f in found), default=0.0)


def outside(truth: ConvexPolygon, found: Sequence[ConvexPolygon]) -> float:
    """How far (m) the worst vertex of ``truth`` lies outside every polygon of ``found``
    (<= 0: every vertex is inside one)."""
    return max(-max((f.margin(v) for f in found), default=-math.inf) for v in truth.vertices)


def bound(cal: Calibration) -> float:
    """The detector's stated bound (m): how far a real obstacle may reach beyond its outline."""
    return ObstacleDetector(cal).outline_bound


def beyond(truth: ConvexPolygon, found: Sequence[ConvexPolygon]) -> float:
    """The over-approximation (m): the farthest vertex of the outline holding ``truth``'s
    centroid from ``truth`` (one-sided Hausdorff distance of the outline from the truth)."""
    (outline,) = [f for f in found if f.contains(truth.centroid)]
    pt = Polygon(truth.vertices)
    return max(pt.distance(Point(*v)) for v in outline.vertices)


@pytest.mark.parametrize(
    ("opts", "tilt", "over"),
    [
        (RenderOptions(), 0.0, 0.025),
        (RenderOptions(noise=5.0, blur=1.0), 0.0, 0.025),
        (RenderOptions(noise=3.0, blur=0.8, lighting=0.35, lighting_angle=-2.2), 0.0, 0.025),
        (RenderOptions(noise=5.0, blur=1.0, lighting=0.3), 0.3, 0.035),
    ],
)
def test_outlines_contain_the_obstacles_and_little_more(
    world: World, opts: RenderOptions, tilt: float, over: float
) -> None:
    cal = default_calibration(world.field_size, tilt=tilt)
    img = Renderer(world, cal, opts).render((0.3, 0.3, 0.7), np.random.default_rng(4))
    found = Localiser(cal).process(img).obstacles
    assert len(found) == len(world.obstacles)
    for truth in world.obstacles:
        assert outside(truth, found) <= bound(cal)
        assert beyond(truth, found) <= over
    for f in found:  # every vertex satisfies every half-plane: a valid convex polygon
        slack = f.b[:, None] - f.A @ f.vertices.T
        assert np.all(slack >= -1e-9)


def test_halfplanes_are_unit_outward_and_vertices_ccw(world: World) -> None:
    cal = default_calibration(world.field_size, tilt=0.2)
    img = Renderer(world, cal, RenderOptions(noise=3)).render(None, np.random.default_rng(1))
    for p in ObstacleDetector(cal).detect(img):
        ref = ConvexPolygon.from_vertices(p.vertices)
        np.testing.assert_allclose(p.A, ref.A, atol=1e-12)
        np.testing.assert_allclose(p.b, ref.b, atol=1e-12)
        assert p.contains(p.centroid)


def test_robot_body_and_markers_are_not_obstacles() -> None:
    empty = parse_world(
        {"field": [3.6576, 2.4384], "start": [1.0, 1.0, 0.0], "goal": [3.0, 2.0], "obstacles": []}
    )
    cal = default_calibration(empty.field_size)
    render = Renderer(empty, cal, RenderOptions(noise=5.0, blur=1.0, lighting=0.35))
    rng = np.random.default_rng(9)
    for pose in [(1.0, 1.0, 0.0), (0.12, 0.12, 2.0), (3.5, 2.3, -1.0), (1.8, 1.2, 3.0)]:
        result = Localiser(cal).process(render.render(pose, rng))
        assert result.obstacles == ()
        assert result.robot is not None


def test_robot_touching_an_obstacle_corner_keeps_the_corner(world: World) -> None:
    """The robot's top touches a corner of an obstacle (its centre on the corner's bisector,
    one radius and 2 mm out): the corner stays inside the outline grown by the bound."""
    cal = default_calibration(world.field_size)
    truth = world.obstacles[1]
    k = int(np.argmax(truth.vertices[:, 0]))
    corner = truth.vertices[k]
    prev, nxt = truth.vertices[k - 1], truth.vertices[(k + 1) % len(truth.vertices)]
    out = (corner - prev) / math.dist(corner, prev) + (corner - nxt) / math.dist(corner, nxt)
    centre = corner + out / np.hypot(*out) * (world.robot.radius + 0.002)
    img = Renderer(world, cal, RenderOptions(noise=3, blur=0.8)).render(
        (*centre, 0.0), np.random.default_rng(2)
    )
    result = Localiser(cal).process(img)
    assert result.robot is not None
    assert len(set(result.groups)) == len(world.obstacles)
    assert outside(truth, result.obstacles) <= bound(cal)


@pytest.mark.parametrize("seed", range(6))
def test_robot_touching_an_obstacle_does_not_become_one(world: World, seed: int) -> None:
    """The robot's top pressed against an obstacle's edge (the two blur into one dark-grey
    blob in the image): the outline still holds the obstacle, and none reaches the robot's
    centre or its far side."""
    cal = default_calibration(world.field_size)
    rng = np.random.default_rng(seed)
    truth = world.obstacles[seed % len(world.obstacles)]
    k = int(rng.integers(len(truth.vertices)))
    a, b = truth.vertices[k], truth.vertices[(k + 1) % len(truth.vertices)]
    mid = (a + b) / 2.0
    normal = np.array([b[1] - a[1], a[0] - b[0]]) / math.dist(a, b)  # outward (ccw polygon)
    r = world.robot.radius
    centre = mid + normal * (r + 0.002)
    opts = RenderOptions(noise=4.0, blur=1.0, lighting=0.2)
    img = Renderer(world, cal, opts).render((*centre, float(rng.uniform(-3, 3))), rng)
    result = Localiser(cal).process(img)
    assert result.robot is not None
    assert outside(truth, result.obstacles) <= bound(cal)
    for f in result.obstacles:
        assert f.margin(centre) < -r / 2  # the robot's centre half a radius clear
        assert f.margin(centre + normal * r * 0.9) < 0


def test_small_dark_regions_are_reported_and_contained(world: World) -> None:
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal, RenderOptions(noise=3)).render(None, np.random.default_rng(2))
    img[20:23, 150:153] = 20  # 3 x 3 px
    found = ObstacleDetector(cal).detect(img)
    assert len(found) == len(world.obstacles) + 1
    (speck,) = [f for f in found if f.contains(cal.pixel_to_world([[151, 21]])[0])]
    box = cal.pixel_to_world([[149.5, 19.5], [152.5, 19.5], [152.5, 22.5], [149.5, 22.5]])
    assert all(speck.margin(c) >= 0 for c in box)  # the pixels' corners are inside


@pytest.mark.parametrize("seed", range(4))
def test_a_4_by_2_cm_triangle_is_reported_and_contained(seed: int) -> None:
    """At the paper's resolution (1.17 cm per pixel) a 4 x 2 cm dark triangle, 1.7 px wide."""
    rng = np.random.default_rng(seed)
    cx, cy, phi = rng.uniform(0.5, 3.0), rng.uniform(0.5, 2.0), rng.uniform(0, math.pi)
    c, s = math.cos(phi), math.sin(phi)
    tri = np.array([[-0.02, -0.01], [0.02, -0.01], [0.0, 0.01]]) @ np.array([[c, s], [-s, c]])
    truth = ConvexPolygon.from_vertices(tri + np.array([cx, cy]))
    w = parse_world(
        {
            "field": [3.6576, 2.4384],
            "start": [0.3, 0.3, 0.0],
            "goal": [3.3, 2.1],
            "obstacles": [truth.vertices.tolist()],
        }
    )
    cal = default_calibration(w.field_size)
    img = Renderer(w, cal, RenderOptions(noise=2.0, blur=0.7)).render((0.3, 0.3, 0.0), rng)
    found = Localiser(cal).process(img).obstacles
    assert len(found) == 1
    assert outside(truth, found) <= bound(cal)


def test_noise_specks_do_not_persist_into_the_published_list(world: World) -> None:
    """A speck in one frame (elsewhere in the next) is detected but never confirmed by the
    tracker; the real obstacles are reported from the second frame on."""
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=3, blur=0.8))
    det, tr = ObstacleDetector(cal), ObstacleTracker()
    rng = np.random.default_rng(5)
    k = 0
    while k < 8:
        u, v = int(rng.integers(20, 290)), int(rng.integers(20, 210))
        xy = cal.pixel_to_world([[u + 1, v + 1]])[0]
        if any(p.margin(xy) > -0.1 for p in world.obstacles) or math.dist(xy, (0.3, 0.3)) < 0.3:
            continue  # on or beside an obstacle, or on the robot
        img = render.render((0.3, 0.3, 0.0), rng)
        img[v : v + 3, u : u + 3] = 20
        found = det.detect(img)
        assert len(found) == len(world.obstacles) + 1
        tracked = tr.update(found)
        assert len(tracked) == (0 if k == 0 else len(world.obstacles))
        k += 1


def test_outside_the_field_is_ignored(world: World) -> None:
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal).render(None)
    img[0:3, :] = 0  # a dark wall at the top of the image, outside the field
    assert len(ObstacleDetector(cal).detect(img)) == len(world.obstacles)


def _square(cx: float, cy: float, s: float = 0.2) -> ConvexPolygon:
    return ConvexPolygon.from_vertices(
        [[cx - s, cy - s], [cx + s, cy - s], [cx + s, cy + s], [cx - s, cy + s]]
    )


def test_tracker_keeps_ids_stable() -> None:
    tr = ObstacleTracker(match_distance=0.1, forget_after=2, confirm=1, window=1)
    first = tr.update([_square(1, 1), _square(2, 1)])
    assert [t.id for t in first] == [0, 1]
    # Jittered and reordered: same ids.
    second = tr.update([_square(2.01, 1.0), _square(0.99, 1.01)])
    by_id = {t.id: t.polygon.centroid for t in second}
    assert by_id[0] == pytest.approx([0.99, 1.01])
    assert by_id[1] == pytest.approx([2.01, 1.0])
    # A new one gets a new id; a missing one survives forget_after frames, then goes.
    third = tr.update([_square(2.0, 1.0), _square(3.0, 2.0)])
    assert [t.id for t in third] == [0, 1, 2]
    tr.update([_square(2.0, 1.0), _square(3.0, 2.0)])
    assert [t.id for t in tr.update([_square(2.0, 1.0), _square(3.0, 2.0)])] == [1, 2]
    # It returns later: a new id (ids are never reused).
    assert [t.id for t in tr.update([_square(1, 1), _square(2, 1), _square(3, 2)])] == [1, 2, 3]


def test_tracker_ids_stable_over_rendered_frames(world: World) -> None:
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=5, blur=1.0))
    det, tr = ObstacleDetector(cal), ObstacleTracker()
    rng = np.random.default_rng(0)
    seen = None
    for k in range(6):
        tracked = tr.update(det.detect(render.render((0.3 + 0.1 * k, 0.3, 0.0), rng)))
        ids = {t.id: tuple(np.round(t.polygon.centroid, 1)) for t in tracked}
        if k == 0:
            assert ids == {}  # confirmed from the second frame on
            continue
        if seen is None:
            seen = ids
        assert ids.keys() == seen.keys()
        for i, c in ids.items():
            assert math.dist(c, seen[i]) < 0.11


def _same(a: list[ConvexPolygon], b: list[ConvexPolygon]) -> bool:
    return len(a) == len(b) and all(
        p.vertices.shape == q.vertices.shape and np.array_equal(p.vertices, q.vertices)
        for p, q in zip(a, b, strict=True)
    )


def test_reuse_only_while_the_dark_mask_is_unchanged(world: World) -> None:
    """In a stream the detector reuses its outlines across noise and robot motion, and
    measures again as soon as an obstacle is covered, moved or added."""
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=6, blur=1.0, lighting=0.3))
    rng = np.random.default_rng(3)
    det = ObstacleDetector(cal, reuse=True)
    fresh = ObstacleDetector(cal)

    def at(x: float, y: float) -> tuple[float, float]:  # the robot's centre in pixels
        u, v = cal.world_to_pixel([[x, y]])[0]
        return float(u), float(v)

    first = det.detect(render.render((0.4, 1.0, 0.0), rng), robot_px=at(0.4, 1.0))
    assert (det.measured, det.reused) == (1, 0)
    for k in range(1, 8):  # new noise, the robot moves: the same polygons, not re-measured
        img = render.render((0.4 + 0.03 * k, 1.0, 0.1 * k), rng)
        again = det.detect(img, robot_px=at(0.4 + 0.03 * k, 1.0))
        assert _same(again, first)
        assert len(fresh.detect(img, robot_px=at(0.4 + 0.03 * k, 1.0))) == len(first)
    assert (det.measured, det.reused) == (1, 7)
    for truth in world.obstacles:
        assert outside(truth, again) <= bound(cal)
    # Part of an obstacle hidden (a floor-light patch over one corner): measured again.
    robot = at(0.4, 1.0)
    img = render.render((0.4, 1.0, 0.0), rng)
    truth = world.obstacles[0]
    u, v = cal.world_to_pixel(truth.vertices[:1])[0]
    img[int(v) - 4 : int(v) + 5, int(u) - 4 : int(u) + 5] = 200
    covered = det.detect(img, robot_px=robot)
    assert det.measured == 2
    assert not _same(covered, first)
    assert _same(covered, fresh.detect(img, robot_px=robot))
    # A new obstacle: measured again, and found.
    img = render.render((0.4, 1.0, 0.0), rng)
    img[200:206, 40:46] = 20
    added = det.detect(img, robot_px=robot)
    assert det.measured == 3
    assert len(added) == len(world.obstacles) + 1
    # Back to the plain scene: measured once more, then reused.
    det.detect(render.render((0.4, 1.0, 0.0), rng), robot_px=robot)
    det.detect(render.render((0.5, 1.0, 0.0), rng), robot_px=at(0.5, 1.0))
    assert (det.measured, det.reused) == (4, 8)


@pytest.mark.parametrize(
    ("opts", "tilt"),
    [
        (RenderOptions(noise=2.0, blur=0.7), 0.0),
        (RenderOptions(noise=5.0, blur=1.0, lighting=0.3), 0.3),
    ],
)
def test_native_kernel_gives_the_python_polygons(
    world: World, opts: RenderOptions, tilt: float
) -> None:
    """The C kernel (built on first use; this machine has a compiler) and the plain-Python
    reference give the same polygons, vertex for vertex, with the same half-planes."""
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts)
    rng = np.random.default_rng(8)
    native, python = ObstacleDetector(cal, native=True), ObstacleDetector(cal, native=False)
    for pose in [(0.3, 0.3, 0.7), None, (2.0, 1.2, -1.0)]:
        img = render.render(pose, rng)
        img[200:206, 40:46] = 20  # and a small extra obstacle
        a, b = native.detect_obstacles(img), python.detect_obstacles(img)
        assert [len(g) for g in a] == [len(g) for g in b]
        assert len(a) >= len(world.obstacles) + 1  # without its pose the robot may add one
        for p, q in zip((p for g in a for p in g), (q for g in b for q in g), strict=True):
            np.testing.assert_allclose(p.vertices, q.vertices, rtol=0, atol=1e-12)
            np.testing.assert_allclose(p.A, q.A, rtol=0, atol=1e-12)
            np.testing.assert_allclose(p.b, q.b, rtol=0, atol=1e-12)


def test_polygons_differ() -> None:
    a = _square(1, 1)
    assert not polygons_differ(a, _square(1.005, 1), 0.01)
    assert polygons_differ(a, _square(1.05, 1), 0.01)


def test_bad_detector_settings(world: World) -> None:
    cal = default_calibration(world.field_size)
    with pytest.raises(VisionError, match="dark_ratio"):
        ObstacleDetector(cal, dark_ratio=1.5)
    with pytest.raises(VisionError, match="floor_cell"):
        ObstacleDetector(cal, floor_cell=1)
    with pytest.raises(VisionError, match="match_distance"):
        ObstacleTracker(match_distance=0)


def test_calibration_without_field_still_works(world: World) -> None:
    """A real camera's calibration from four marked floor points, no ``field`` key."""
    from hierplan.vision import parse_calibration

    sim = default_calibration(world.field_size, tilt=0.15)
    corners = [[0.2, 0.2], [3.4, 0.3], [3.3, 2.2], [0.3, 2.1]]
    data = {
        "image_size": [320, 240],
        "points": [
            {"pixel": [float(c) for c in sim.world_to_pixel([w])[0]], "world": w} for w in corners
        ],
    }
    cal = parse_calibration(data)
    assert cal.field is None
    img = Renderer(world, sim, RenderOptions(noise=3, blur=0.8)).render(
        (2.9, 1.1, 0.3), np.random.default_rng(6)
    )
    result = Localiser(cal).process(img)
    assert result.robot is not None
    assert math.hypot(result.robot.x - 2.9, result.robot.y - 1.1) < 0.01
    assert len(result.obstacles) == len(world.obstacles)
    for truth in world.obstacles:
        assert outside(truth, result.obstacles) <= bound(sim)


def _triangle(rng: np.random.Generator, smallest: float, size: float) -> np.ndarray:
    """A triangle (m, centred on the origin, random rotation) whose smallest interior angle
    is ``smallest`` degrees, ``size`` m along its longest edge."""
    a = math.radians(smallest)
    b = math.radians(rng.uniform(smallest, 90 - smallest / 2))
    c = math.pi - a - b
    l0 = size * math.sin(b) / math.sin(c)
    tri = np.array([[0.0, 0.0], [size, 0.0], [l0 * math.cos(a), l0 * math.sin(a)]])
    phi = rng.uniform(0, 2 * math.pi)
    rot = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
    out: np.ndarray = (tri - tri.mean(axis=0)) @ rot
    return out


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(
    ("field_w", "smallest", "allowed"),
    [(3.6576, 40, 0.0), (3.6576, 30, 0.01), (7.5, 40, 0.02), (7.5, 30, 0.02)],
)
def test_sharp_triangles_and_thin_bars_are_contained(
    seed: int, field_w: float, smallest: float, allowed: float
) -> None:
    """The stated guarantee (ObstacleDetector): with blur 0.7-1.0, noise 2-4, lighting 0.2
    and perspective <= 0.1, at 1.17 cm/px no vertex of a triangle whose smallest angle is >=
    40 degrees, nor of a 4-6 cm bar, lies outside its outline grown by the bound, one of 30
    degrees at most 1 cm more; at 2.4 cm/px (obstacles of 4-10 px) at most 2 cm more."""
    rng = np.random.default_rng(100 + seed)
    fw, fh = field_w, field_w * 2 / 3
    obstacles = []
    for i in range(6):
        for j in range(3):
            centre = np.array([(i + 0.5) * fw / 6, (j + 0.5) * fh / 3])
            if (i + j) % 3 == 0:
                w, ln = rng.uniform(0.04, 0.06), rng.uniform(0.1, 0.3)
                bar = np.array([[-ln, -w], [ln, -w], [ln, w], [-ln, w]]) / 2
                phi = rng.uniform(0, math.pi)
                rot = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
                obstacles.append((bar @ rot + centre).tolist())
            else:
                size = rng.uniform(0.12, 0.3)
                obstacles.append((_triangle(rng, smallest, size) + centre).tolist())
    w = parse_world(
        {
            "field": [fw, fh],
            "start": [0.2, 0.2, 0.0],
            "goal": [fw - 0.2, fh - 0.2],
            "obstacles": obstacles,
        }
    )
    cal = default_calibration(w.field_size, 320, 240, float(rng.uniform(0, 0.1)))
    opts = RenderOptions(
        noise=float(rng.uniform(2, 4)),
        blur=float(rng.uniform(0.7, 1.0)),
        lighting=0.2,
        lighting_angle=float(rng.uniform(-3, 3)),
    )
    found = Localiser(cal).process(Renderer(w, cal, opts).render(w.start, rng)).obstacles
    for truth in w.obstacles:
        if min_width(cal.world_to_pixel(truth.vertices)) >= 3.0:
            assert outside(truth, found) <= bound(cal) + allowed


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


#: A U (opening up) and an L, each drawn as touching convex rectangles (m).
U_PARTS = [_rect(1.0, 1.0, 1.5, 1.08), _rect(1.0, 1.08, 1.08, 1.5), _rect(1.42, 1.08, 1.5, 1.5)]
L_PARTS = [_rect(2.2, 0.6, 2.8, 0.68), _rect(2.2, 0.68, 2.28, 1.2)]


@pytest.mark.parametrize("seed", range(3))
def test_a_u_and_an_l_are_convex_pieces_of_one_obstacle_each(seed: int) -> None:
    """Concave obstacles: each is one obstacle (one group) of convex pieces whose union holds
    it up to the bound, and the U stays open: the middle of its mouth is in no piece (its
    hull would close it)."""
    w = parse_world(
        {
            "field": [3.6576, 2.4384],
            "start": [0.3, 0.3, 0.0],
            "goal": [3.3, 2.1],
            "obstacles": U_PARTS + L_PARTS,
        }
    )
    cal = default_calibration(w.field_size, tilt=0.05 * seed)
    rng = np.random.default_rng(seed)
    opts = RenderOptions(noise=3.0, blur=0.7 + 0.15 * seed, lighting=0.2)
    result = Localiser(cal).process(Renderer(w, cal, opts).render((0.3, 0.3, 0.0), rng))
    assert len(set(result.groups)) == 2
    for parts in (U_PARTS, L_PARTS):
        centre = np.mean(parts[0], axis=0)
        (group,) = {
            g for p, g in zip(result.obstacles, result.groups, strict=True) if p.contains(centre)
        }
        mine = [p for p, g in zip(result.obstacles, result.groups, strict=True) if g == group]
        assert len(mine) >= 2
        for part in parts:
            assert outside(ConvexPolygon.from_vertices(part), mine) <= bound(cal)
    mouth = (1.25, 1.35)
    assert all(p.margin(mouth) < -0.1 for p in result.obstacles)


def test_tracker_gives_the_pieces_of_an_obstacle_one_id() -> None:
    tr = ObstacleTracker(confirm=1, window=1)
    pieces = [_square(1, 1, 0.1), _square(1.2, 1, 0.1), _square(3, 2)]
    first = tr.update(pieces, groups=[0, 0, 1])
    assert [t.id for t in first] == [0, 0, 1]
    again = tr.update(pieces[::-1], groups=[5, 7, 7])  # any labels, any order
    assert [t.id for t in again] == [0, 0, 1]
    with pytest.raises(VisionError, match="groups"):
        tr.update(pieces, groups=[0])


@pytest.mark.parametrize("blur", [0.7, 1.0])
def test_the_blur_is_measured_from_the_edges(world: World, blur: float) -> None:
    cal = default_calibration(world.field_size, tilt=0.1)
    img = Renderer(world, cal, RenderOptions(noise=3.0, blur=blur, lighting=0.2)).render(
        None, np.random.default_rng(3)
    )
    det = ObstacleDetector(cal)
    det.detect(img)
    assert det.blur_measured is not None
    # The image's blur: the optics' and one pixel's area (variance 1/12 px^2).
    assert det.blur_measured == pytest.approx(math.hypot(blur, math.sqrt(1 / 12)), rel=0.1)


def test_a_robot_driving_along_an_obstacle_it_touches_does_not_force_remeasuring(
    world: World,
) -> None:
    """In a stream the mask changes only inside the robot's top and ring as it drives along
    an obstacle it touches: the outlines are reused, and still hold the obstacle."""
    cal = default_calibration(world.field_size)
    truth = world.obstacles[0]
    a, b = truth.vertices[0], truth.vertices[1]
    normal = np.array([b[1] - a[1], a[0] - b[0]]) / math.dist(a, b)
    along = (b - a) / math.dist(a, b)
    start = (a + b) / 2.0 + normal * (world.robot.radius + 0.001)
    render = Renderer(world, cal, RenderOptions(noise=3.0, blur=0.8))
    rng = np.random.default_rng(4)
    loc = Localiser(cal, track=True)
    for k in range(12):
        x, y = start + along * 0.003 * k
        result = loc.process(render.render((x, y, 0.3), rng))
        assert result.robot is not None
        assert outside(truth, result.obstacles) <= bound(cal)
    assert loc.obstacles.measured <= 2
