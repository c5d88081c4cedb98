"""Obstacle geometry, the occupancy grid and scenario sampling, against brute force and an independent check."""

import math

import numpy as np
import pytest
from scipy import ndimage

from omni3_gym.tasks import obstacles as geometry

NAN3, NAN2 = np.full(3, np.nan), np.full(2, np.nan)


def boundary_points(row, k=4000):
    """Points on an obstacle's outline, dense."""
    if row[geometry.KIND] == geometry.CIRCLE:
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        return row[geometry.X] + row[geometry.A] * np.cos(t), row[geometry.Y] + row[geometry.A] * np.sin(t)
    a, b, c, s = row[geometry.A], row[geometry.B], row[geometry.COS], row[geometry.SIN]
    u = np.linspace(-1, 1, k // 4)
    local = np.concatenate(
        [
            np.stack([a + 0 * u, b * u]),
            np.stack([-a + 0 * u, b * u]),
            np.stack([a * u, b + 0 * u]),
            np.stack([a * u, -b + 0 * u]),
        ],
        axis=1,
    )  # noqa: E501
    return row[geometry.X] + c * local[0] - s * local[1], row[geometry.Y] + s * local[0] + c * local[1]


def inside(row, px, py):
    vx, vy = px - row[geometry.X], py - row[geometry.Y]
    if row[geometry.KIND] == geometry.CIRCLE:
        return math.hypot(vx, vy) < row[geometry.A]
    c, s = row[geometry.COS], row[geometry.SIN]
    return abs(c * vx + s * vy) < row[geometry.A] and abs(-s * vx + c * vy) < row[geometry.B]


@pytest.mark.parametrize("shape", ["circle", "box"])
def test_signed_distance_and_normal_match_the_outline(shape):
    rng = np.random.default_rng(1)
    for _ in range(200):
        row = (
            geometry.circle(0.3, -0.2, 0.4)
            if shape == "circle"
            else geometry.box(0.3, -0.2, 0.5, 0.2, rng.uniform(0, np.pi))
        )
        px, py = rng.uniform(-1.5, 1.5, 2)
        d, nx, ny = geometry.nearest_surface(row[None], 1, 100.0, px, py)
        bx, by = boundary_points(row)
        nearest = np.argmin(np.hypot(bx - px, by - py))
        expected = np.hypot(bx[nearest] - px, by[nearest] - py)
        assert abs(d) == pytest.approx(expected, abs=2e-3)
        assert (d < 0) == inside(row, px, py)
        # the normal points from the nearest surface point to the point, outwards
        np.testing.assert_allclose([bx[nearest] + d * nx, by[nearest] + d * ny], [px, py], atol=3e-3)
        assert math.hypot(nx, ny) == pytest.approx(1.0)


def test_walls_are_surfaces():
    d, nx, ny = geometry.nearest_surface(np.zeros((0, 8)), 0, 2.5, 2.3, 0.1)
    assert d == pytest.approx(0.2) and (nx, ny) == (-1.0, 0.0)


def fine_free_mask(rows, n, half, radius, step=0.025):
    """Positions on a fine lattice where the robot's disc touches nothing: an independent, brute-force map."""
    xs = np.arange(-half + step / 2, half, step)
    free = np.zeros((xs.size, xs.size), dtype=bool)
    for i, x in enumerate(xs):
        for j, y in enumerate(xs):
            free[i, j] = geometry.nearest_surface(rows, n, half, x, y)[0] >= radius
    return xs, free


def sample(u, capacity=12, counts=(8.0, 12.0), min_goal=2.0, start=NAN3, goal=NAN2, obstacles=None, n_given=-1):
    rows = np.zeros((capacity, 8)) if obstacles is None else obstacles
    s, g = np.zeros(3), np.zeros(2)
    status, used = geometry.sample_scenario(
        u, rows, n_given, 2.5, np.array(counts), 0.5, np.array([0.15, 0.35]), np.array([0.1, 0.4]), 0.185, 0.1,
        min_goal, 0.1, start, goal, s, g, *geometry.reachability_scratch(2.5, 0.1),
    )  # fmt: skip
    return status, used, rows, s, g


def test_sampled_scenarios_are_free_far_apart_and_reachable():
    rng = np.random.default_rng(0)
    for _ in range(25):
        n, used, rows, start, goal = sample(rng.random(256), counts=(16.0, 24.0))
        assert n == 12 and used > 0  # 16-24 asked, clipped to the capacity of 12
        for point in (start[:2], goal):
            assert geometry.nearest_surface(rows, n, 2.5, *point)[0] >= 0.185 + 0.1 - 1e-12
        assert math.dist(start[:2], goal) >= 2.0
        xs, free = fine_free_mask(rows, n, 2.5, 0.185)
        labels, _ = ndimage.label(free)
        cell = lambda p: (int((p[0] + 2.5) / 0.025), int((p[1] + 2.5) / 0.025))  # noqa: E731
        assert labels[cell(start)] != 0 and labels[cell(start)] == labels[cell(goal)]


def test_an_enclosed_goal_is_refused():
    # a ring of boxes around (1.5, 0): the goal inside it cannot be reached from outside
    ring = [
        geometry.box(1.5 + 0.6 * math.cos(a), 0.6 * math.sin(a), 0.35, 0.06, a + math.pi / 2)
        for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ]  # noqa: E501
    rows = np.array(ring + [np.zeros(8)] * 4)
    status, *_ = sample(
        np.random.default_rng(0).random(4096), obstacles=rows, n_given=8, goal=np.array([1.5, 0.0]), min_goal=0.5
    )
    assert status == geometry.NO_SCENARIO
    # and the same ring with the goal outside it is fine
    status, _, _, start, goal = sample(
        np.random.default_rng(0).random(4096), obstacles=rows, n_given=8, goal=np.array([-1.5, 0.0]), min_goal=0.5
    )
    assert status == 8 and math.dist(start[:2], (1.5, 0.0)) > 0.6


def test_given_poses_in_an_obstacle_are_named():
    rows = np.array([geometry.circle(0.0, 0.0, 0.5)] + [np.zeros(8)] * 3)
    assert (
        sample(np.random.default_rng(0).random(256), obstacles=rows, n_given=1, start=np.array([0.4, 0.0, 0.0]))[0]
        == geometry.START_BLOCKED
    )
    assert (
        sample(np.random.default_rng(0).random(256), obstacles=rows, n_given=1, goal=np.array([0.0, 0.6]))[0]
        == geometry.GOAL_BLOCKED
    )


def test_running_out_of_uniforms_is_reported():
    assert sample(np.random.default_rng(0).random(10))[0] == geometry.OUT_OF_UNIFORMS


def test_the_grid_marks_cells_near_surfaces_occupied():
    rows = np.array([geometry.circle(0.0, 0.0, 0.5)])
    g = geometry.grid_size(2.5, 0.1)
    grid = np.empty((g, g), dtype=np.uint8)
    geometry.free_cells(rows, 1, 2.5, 0.1, 0.185, grid)
    centres = -2.5 + (np.arange(g) + 0.5) * 0.1
    x, y = np.meshgrid(centres, centres, indexing="ij")
    margin = 0.185 + 0.1 / math.sqrt(2)
    expected = (np.hypot(x, y) - 0.5 > margin) & (2.5 - np.maximum(abs(x), abs(y)) > margin)
    np.testing.assert_array_equal(grid.astype(bool), expected)
