"""The range sensor against an independent analytic ray-circle and ray-segment intersection."""

import math

import numpy as np
import pytest

from omni3_gym.sensing.range_sensor import RangeSensorParams, scan_rows
from omni3_gym.tasks import obstacles as geometry


def ray_circle(origin, direction, centre, radius):
    """Smallest t >= 0 with |o + t d - c| = r (d a unit vector), or inf."""
    oc = origin - centre
    b = oc @ direction
    c = oc @ oc - radius**2
    disc = b * b - c
    if disc < 0:
        return math.inf
    roots = [t for t in (-b - math.sqrt(disc), -b + math.sqrt(disc)) if t >= 0]
    return min(roots) if roots else math.inf


def ray_segment(origin, direction, a, b):
    """t >= 0 where the ray meets segment a-b: o + t d = a + s (b - a), 0 <= s <= 1 (Cramer's rule), or inf."""
    e = b - a
    det = direction[0] * (-e[1]) - direction[1] * (-e[0])
    if abs(det) < 1e-15:
        return math.inf
    rhs = a - origin
    t = (rhs[0] * (-e[1]) - rhs[1] * (-e[0])) / det
    s = (direction[0] * rhs[1] - direction[1] * rhs[0]) / det
    return t if t >= 0 and -1e-12 <= s <= 1 + 1e-12 else math.inf


def box_segments(x, y, a, b, angle):
    c, s = math.cos(angle), math.sin(angle)
    corners = [
        np.array([x + c * u * a - s * v * b, y + s * u * a + c * v * b])
        for u, v in ((1, 1), (1, -1), (-1, -1), (-1, 1))
    ]
    return [(corners[k], corners[(k + 1) % 4]) for k in range(4)]


def analytic_ranges(sensor, pose, circles, boxes, half):
    """Every beam against every shape and the four walls as segments."""
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    walls = [(np.array(corners[k]), np.array(corners[(k + 1) % 4])) for k in range(4)]
    segments = walls + [seg for box in boxes for seg in box_segments(*box)]
    out = []
    for angle in sensor.beam_angles():
        d = np.array([math.cos(pose[2] + angle), math.sin(pose[2] + angle)])
        o = np.array(pose[:2])
        t = min(
            [ray_segment(o, d, p, q) for p, q in segments] + [ray_circle(o, d, np.array(c[:2]), c[2]) for c in circles]
        )
        out.append(min(t, sensor.max_range))
    return np.array(out)


def layout(rng, n_circles, n_boxes, half):
    circles = [(rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(0.1, 0.5)) for _ in range(n_circles)]
    boxes = [
        (*rng.uniform(-half, half, 2), rng.uniform(0.05, 0.5), rng.uniform(0.05, 0.5), rng.uniform(0, np.pi))
        for _ in range(n_boxes)
    ]
    rows = [geometry.circle(*c) for c in circles] + [geometry.box(*b) for b in boxes]
    return circles, boxes, np.array(rows).reshape(1, -1, geometry.OBSTACLE_SIZE)


def free_pose(rng, rows, half):
    while True:
        pose = np.array(
            [rng.uniform(-half + 0.05, half - 0.05), rng.uniform(-half + 0.05, half - 0.05), rng.uniform(-20, 20)]
        )
        if geometry.nearest_surface(rows[0], rows.shape[1], half, pose[0], pose[1])[0] > 1e-3:
            return pose


@pytest.mark.parametrize(
    "sensor",
    [
        RangeSensorParams(),
        RangeSensorParams(beams=7, fov=math.radians(120), max_range=2.0),
        RangeSensorParams(beams=181, max_range=6.0),
    ],
)
def test_scan_equals_the_analytic_intersections(sensor):
    rng = np.random.default_rng(0)
    half = 2.5
    for _ in range(60):
        circles, boxes, rows = layout(rng, int(rng.integers(0, 8)), int(rng.integers(0, 8)), half)
        pose = free_pose(rng, rows, half)
        got = scan_rows(sensor, rows, [rows.shape[1]], half, pose[None])[0]
        np.testing.assert_allclose(got, analytic_ranges(sensor, pose, circles, boxes, half), rtol=0, atol=1e-9)


def test_a_circle_straight_ahead_reads_its_near_surface():
    sensor = RangeSensorParams(beams=4)
    rows = geometry.circle(1.5, 0.0, 0.5)[None, None]
    ranges = scan_rows(sensor, rows, [1], 10.0, np.array([[0.0, 0.0, 0.0]]))[0]
    # beam 0 ahead hits the circle at x = 1; the others run to the range limit (the walls are 10 m away)
    np.testing.assert_allclose(ranges, [1.0, 4.0, 4.0, 4.0])


def test_beam_layouts():
    np.testing.assert_allclose(RangeSensorParams(beams=4).beam_angles(), [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    np.testing.assert_allclose(RangeSensorParams(beams=3, fov=np.pi).beam_angles(), [-np.pi / 2, 0, np.pi / 2])
    np.testing.assert_allclose(RangeSensorParams(beams=1, fov=1.0).beam_angles(), [0.0])


def test_noise_and_dropout():
    rows = np.zeros((2000, 1, geometry.OBSTACLE_SIZE))
    pose = np.zeros((2000, 3))
    exact = scan_rows(RangeSensorParams(beams=8), rows, np.zeros(2000), 2.0, pose)
    np.testing.assert_allclose(exact[0, ::2], 2.0)
    rng_state = np.arange(2000, dtype=np.uint64) * np.uint64(7919)
    noisy = scan_rows(RangeSensorParams(beams=8, noise_std=0.02), rows, np.zeros(2000), 2.0, pose, rng_state.copy())
    error = (noisy - exact)[:, ::2]  # the axis beams read 2 m, well inside [0, max_range]
    assert abs(error.mean()) < 0.02 * 4 / math.sqrt(error.size)
    assert error.std() == pytest.approx(0.02, rel=0.05)
    again = scan_rows(RangeSensorParams(beams=8, noise_std=0.02), rows, np.zeros(2000), 2.0, pose, rng_state.copy())
    np.testing.assert_array_equal(noisy, again)  # each row's stream: the same seed, the same noise
    # a dropped beam reads max_range (4 m) where the walls would read 2 m (axes) or 2.83 m (diagonals)
    dropped = scan_rows(RangeSensorParams(beams=8, dropout=0.3), rows, np.zeros(2000), 2.0, pose, rng_state.copy())
    assert np.mean(dropped == 4.0) == pytest.approx(0.3, abs=0.01)
    assert set(np.unique(dropped).round(6)) == {2.0, round(2 * math.sqrt(2), 6), 4.0}
    # each beam alike and independently of the others: every beam's share within 4 sigma of 0.3, and the
    # dropped beams of a scan binomial (variance 8 * 0.3 * 0.7 = 1.68)
    per_beam = np.mean(dropped == 4.0, axis=0)
    np.testing.assert_allclose(per_beam, 0.3, atol=4 * math.sqrt(0.3 * 0.7 / 2000))
    assert np.var(np.sum(dropped == 4.0, axis=1)) == pytest.approx(1.68, rel=0.1)
    every = scan_rows(RangeSensorParams(beams=8, dropout=1.0), rows, np.zeros(2000), 2.0, pose, rng_state.copy())
    np.testing.assert_array_equal(every, 4.0)
    almost_none = RangeSensorParams(beams=8, dropout=1e-300)
    np.testing.assert_array_equal(scan_rows(almost_none, rows, np.zeros(2000), 2.0, pose, rng_state.copy()), exact)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"beams": 0}, "beams must be an integer >= 1"),
        ({"fov": 7.0}, r"fov must be in \(0, 2 pi\]"),
        ({"max_range": -1.0}, "max_range must be > 0"),
        ({"noise_std": float("nan")}, "noise_std must be a finite real number"),
        ({"dropout": 1.5}, r"dropout must be in \[0, 1\]"),
    ],
)
def test_bad_sensor_parameters_are_named(fields, message):
    with pytest.raises(ValueError, match=message):
        RangeSensorParams(**fields)


def test_scan_rows_names_arrays_that_do_not_fit_its_robots():
    """The compiled scan checks no bounds: counts, obstacles or streams for fewer robots than ``pose`` were
    read past their end (a count beyond the obstacle rows too)."""
    sensor = RangeSensorParams()
    obstacles = np.zeros((2, 3, geometry.OBSTACLE_SIZE))
    obstacles[:, 0] = geometry.circle(1.0, 0.0, 0.3)
    pose = np.zeros((2, 3))
    assert scan_rows(sensor, obstacles, [1, 1], 2.5, pose)[:, 0] == pytest.approx([0.7, 0.7])
    for args, message in [
        ((obstacles, [1], 2.5, pose), r"counts must be 2 integers in \[0, 3\]"),
        ((obstacles, [5, 5], 2.5, pose), r"counts must be 2 integers in \[0, 3\]"),
        ((obstacles, [1.5, 1], 2.5, pose), "counts must be 2 integers"),
        ((obstacles, [1, 1], 2.5, np.zeros((2, 2))), r"pose must have shape \(N, 3\), got \(2, 2\)"),
        ((obstacles[:1], [1, 1], 2.5, pose), r"obstacles must have shape \(2, M, 8\), got \(1, 3, 8\)"),
        ((obstacles, [1, 1], -1.0, pose), "half_arena must be a finite number > 0"),
    ]:
        with pytest.raises(ValueError, match=message):
            scan_rows(sensor, *args)
    with pytest.raises(ValueError, match=r"rng_state must be \(2,\) uint64"):
        scan_rows(sensor.replace(noise_std=0.01), obstacles, [1, 1], 2.5, pose, np.zeros(1, dtype=np.uint64))
