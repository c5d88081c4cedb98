"""Static obstacles in a square arena: geometry, ray casting, the occupancy grid and scenario sampling.

Pure functions on arrays, compiled, shared by the navigation task (collisions, the range sensor,
scenario sampling), the baseline planner (its distance field) and the tests.

An obstacle is a row of ``OBSTACLE_SIZE`` floats: ``[kind, x, y, a, b, cos, sin, bound]``:
a circle (``CIRCLE``) of radius ``a`` (``b = a``), or a box (``BOX``) of half-length ``a`` along its
axis at angle ``atan2(sin, cos)`` and half-width ``b``; ``bound`` is the radius of the disc around
``(x, y)`` that holds the shape. The arena is the square ``|x|, |y| <= half_arena`` with walls on its
four sides.

Reachability. A scenario's goal must be reachable by a disc of radius ``R`` (the robot). On a grid of
square cells of side ``cell`` over the arena, a cell is free when its centre is farther than
``R + cell / sqrt(2)`` from every obstacle and wall. Every point of the segment between the centres of two
4-neighbouring free cells lies within ``cell / 2`` of one of them, so a disc of radius ``R`` moving along
a chain of free cells touches nothing: a chain from the start's cell to the goal's proves that the goal
is reachable. The check is conservative (a passage a little wider than ``2 R`` may read as closed), never
the other way.
"""

from __future__ import annotations

import math

import numpy as np

from omni3_gym.codes import BOX, CIRCLE, GOAL_BLOCKED, NO_SCENARIO, OUT_OF_UNIFORMS, START_BLOCKED
from omni3_gym.jit import as_int, compiled, helper, inlined, larger, smaller

KIND, X, Y, A, B, COS, SIN, BOUND = range(8)
OBSTACLE_SIZE = 8

NO_HIT = math.inf

MAX_LAYOUTS = 20  # obstacle layouts tried before a sampler gives up
MAX_STARTS = 20  # starts tried per layout
MAX_GOALS = 50  # goals tried per start


def circle(x: float, y: float, radius: float) -> np.ndarray:
    """An obstacle row (OBSTACLE_SIZE,) for a circle, m."""
    return np.array([CIRCLE, x, y, radius, radius, 1.0, 0.0, radius])


def box(x: float, y: float, half_length: float, half_width: float, angle: float) -> np.ndarray:
    """An obstacle row (OBSTACLE_SIZE,) for a box centred at (x, y) m, its long axis at ``angle`` rad."""
    return np.array(
        [BOX, x, y, half_length, half_width, math.cos(angle), math.sin(angle), math.hypot(half_length, half_width)]
    )


@helper
def shape_distance(ob, px, py):  # pragma: no cover - compiled
    """Signed distance (m) from the point (px, py) to obstacle row ``ob``'s surface (negative inside) and the
    unit normal (nx, ny) pointing from the surface to the point."""
    vx, vy = px - ob[X], py - ob[Y]
    if ob[KIND] == CIRCLE:
        d = math.sqrt(vx * vx + vy * vy)
        if d > 0.0:
            return d - ob[A], vx / d, vy / d
        return -ob[A], 1.0, 0.0
    c, s = ob[COS], ob[SIN]
    lx, ly = c * vx + s * vy, -s * vx + c * vy
    qx, qy = abs(lx) - ob[A], abs(ly) - ob[B]
    sx = 1.0 if lx >= 0.0 else -1.0
    sy = 1.0 if ly >= 0.0 else -1.0
    if qx > 0.0 or qy > 0.0:
        ox, oy = larger(qx, 0.0), larger(qy, 0.0)
        d = math.sqrt(ox * ox + oy * oy)
        nlx, nly = sx * ox / d, sy * oy / d
    elif qx > qy:  # inside: out through the nearer pair of faces
        d, nlx, nly = qx, sx, 0.0
    else:
        d, nlx, nly = qy, 0.0, sy
    return d, c * nlx - s * nly, s * nlx + c * nly


@compiled
def nearest_surface(obstacles, n, half_arena, px, py):  # pragma: no cover - compiled
    """Distance (m) from (px, py) to the nearest of the first ``n`` obstacles and the four walls, and the
    unit normal (nx, ny) from that surface towards the point (into the free space)."""
    best, nx, ny = half_arena - px, -1.0, 0.0
    if half_arena + px < best:
        best, nx, ny = half_arena + px, 1.0, 0.0
    if half_arena - py < best:
        best, nx, ny = half_arena - py, 0.0, -1.0
    if half_arena + py < best:
        best, nx, ny = half_arena + py, 0.0, 1.0
    for j in range(n):
        ob = obstacles[j]
        # the bounding disc first: most obstacles are far
        dx, dy = px - ob[X], py - ob[Y]
        if dx * dx + dy * dy >= (best + ob[BOUND]) ** 2:
            continue
        d, ux, uy = shape_distance(ob, px, py)
        if d < best:
            best, nx, ny = d, ux, uy
    return best, nx, ny


@inlined
def ray_shape(ob, px, py, dx, dy):  # pragma: no cover - compiled
    """Distance (m) along the unit ray from (px, py) in direction (dx, dy) to obstacle ``ob``'s surface;
    0 from inside it, ``NO_HIT`` when the ray misses."""
    vx, vy = px - ob[X], py - ob[Y]
    if ob[KIND] == CIRCLE:
        # |v + t d|^2 = a^2: t^2 + 2 (v.d) t + |v|^2 - a^2 = 0
        half_b = vx * dx + vy * dy
        c0 = vx * vx + vy * vy - ob[A] * ob[A]
        if c0 <= 0.0:
            return 0.0
        disc = half_b * half_b - c0
        if half_b >= 0.0 or disc < 0.0:
            return NO_HIT
        return -half_b - math.sqrt(disc)
    # the box's frame, then the slab method
    c, s = ob[COS], ob[SIN]
    ox, oy = c * vx + s * vy, -s * vx + c * vy
    ux, uy = c * dx + s * dy, -s * dx + c * dy
    t_near, t_far = -NO_HIT, NO_HIT
    for origin, direction, half in ((ox, ux, ob[A]), (oy, uy, ob[B])):
        if direction == 0.0:
            if abs(origin) > half:
                return NO_HIT
            continue
        t1 = (-half - origin) / direction
        t2 = (half - origin) / direction
        if t1 > t2:
            t1, t2 = t2, t1
        t_near = larger(t_near, t1)
        t_far = smaller(t_far, t2)
    if t_near > t_far or t_far < 0.0:
        return NO_HIT
    return larger(t_near, 0.0)


@inlined
def ray_walls(px, py, dx, dy, half_arena):  # pragma: no cover - compiled
    """Distance (m) along the unit ray from (px, py) inside the arena to its walls."""
    t = NO_HIT
    if dx > 0.0:
        t = smaller(t, (half_arena - px) / dx)
    elif dx < 0.0:
        t = smaller(t, (-half_arena - px) / dx)
    if dy > 0.0:
        t = smaller(t, (half_arena - py) / dy)
    elif dy < 0.0:
        t = smaller(t, (-half_arena - py) / dy)
    return larger(t, 0.0)


def grid_size(half_arena: float, cell: float) -> int:
    """Cells per side of the occupancy grid."""
    return max(1, math.ceil(2.0 * half_arena / cell - 1e-9))


def reachability_scratch(half_arena: float, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid (G, G) uint8, distance field (G * G,) int32 and queue (G * G,) int32 that ``sample_scenario``
    works in: allocated by the caller, once, rather than at each call (whose allocations in compiled code
    cost a compilation per array type on first use)."""
    g = grid_size(half_arena, cell)
    return np.empty((g, g), dtype=np.uint8), np.empty(g * g, dtype=np.int32), np.empty(g * g, dtype=np.int32)


@compiled
def free_cells(obstacles, n, half_arena, cell, radius, grid):  # pragma: no cover - compiled
    """Fill ``grid`` (G, G) uint8: 1 where the cell (ix, iy) is free for a disc of ``radius`` (see the module
    docstring), its centre at (-half_arena + (ix + 1/2) cell, -half_arena + (iy + 1/2) cell)."""
    g = grid.shape[0]
    inflate = radius + cell * math.sqrt(0.5)
    # the walls: the rows and columns of cells whose centre lies within ``inflate`` of a side (loops rather
    # than slice assignments, whose broadcasting numba compiles at length)
    for ix in range(g):
        centre_x = (ix + 0.5) * cell
        wall_x = smaller(centre_x, 2.0 * half_arena - centre_x) <= inflate
        for iy in range(g):
            centre_y = (iy + 0.5) * cell
            grid[ix, iy] = 0 if wall_x or smaller(centre_y, 2.0 * half_arena - centre_y) <= inflate else 1
    for j in range(n):
        ob = obstacles[j]
        reach = ob[BOUND] + inflate
        lo_x = larger(0, as_int(math.floor((ob[X] - reach + half_arena) / cell)))
        hi_x = smaller(g - 1, as_int(math.floor((ob[X] + reach + half_arena) / cell)))
        lo_y = larger(0, as_int(math.floor((ob[Y] - reach + half_arena) / cell)))
        hi_y = smaller(g - 1, as_int(math.floor((ob[Y] + reach + half_arena) / cell)))
        for ix in range(lo_x, hi_x + 1):
            cx = -half_arena + (ix + 0.5) * cell
            for iy in range(lo_y, hi_y + 1):
                if grid[ix, iy] == 0:
                    continue
                cy = -half_arena + (iy + 0.5) * cell
                # outside the bounding disc grown by the margin: free of this obstacle, no exact distance needed
                if (cx - ob[X]) ** 2 + (cy - ob[Y]) ** 2 > reach * reach:
                    continue
                if shape_distance(ob, cx, cy)[0] <= inflate:
                    grid[ix, iy] = 0


@inlined
def cell_of(px, py, half_arena, cell, g):  # pragma: no cover - compiled
    """The flat index ix * g + iy of the cell holding (px, py), clipped to the grid."""
    ix = smaller(g - 1, larger(0, as_int(math.floor((px + half_arena) / cell))))
    iy = smaller(g - 1, larger(0, as_int(math.floor((py + half_arena) / cell))))
    return ix * g + iy


@helper
def distance_field(grid, source, out, queue):  # pragma: no cover - compiled
    """Breadth-first distance in cells from the flat cell ``source`` over 4-neighbour moves into free cells of
    ``grid`` (G, G): ``out`` (G * G,) int32, -1 where unreachable. The source itself need not be free (a
    robot placed by hand may stand closer to an obstacle than the grid's margin). ``queue`` is (G * G,)
    int32 scratch. Returns the number of cells reached."""
    g = grid.shape[0]
    for j in range(out.shape[0]):
        out[j] = -1
    out[source] = 0
    queue[0] = source
    head, tail = 0, 1
    while head < tail:
        k = queue[head]
        head += 1
        ix, iy = k // g, k % g
        for step in range(4):
            jx = ix + (1 if step == 0 else -1 if step == 1 else 0)
            jy = iy + (1 if step == 2 else -1 if step == 3 else 0)
            if jx < 0 or jy < 0 or jx >= g or jy >= g:
                continue
            j = jx * g + jy
            if out[j] >= 0 or grid[jx, jy] == 0:
                continue
            out[j] = out[k] + 1
            queue[tail] = j
            tail += 1
    return tail


@inlined
def reached_near(field, g, k):  # pragma: no cover - compiled
    """Whether flat cell ``k`` or one of its 8 neighbours was reached in ``field`` (a goal placed by hand may
    lie in a cell the grid's margin closes)."""
    ix, iy = k // g, k % g
    for jx in range(larger(0, ix - 1), smaller(g, ix + 2)):
        for jy in range(larger(0, iy - 1), smaller(g, iy + 2)):
            if field[jx * g + jy] >= 0:
                return True
    return False


@compiled
def sample_scenario(
    u, obstacles, n_given, half_arena, count_range, box_fraction, circle_radius, box_half, radius, clearance,
    min_goal_distance, cell, start_given, goal_given, start, goal, grid, field, queue,
):  # pragma: no cover  # fmt: skip
    """One navigation scenario from the uniforms ``u`` (U,) in [0, 1).

    Obstacles: when ``n_given >= 0`` the first ``n_given`` rows of ``obstacles`` (M, OBSTACLE_SIZE) are the
    layout; otherwise a layout is drawn into them: a count uniform in ``count_range`` (2,) (at most M), each
    obstacle a box with probability ``box_fraction`` (half-sides uniform in ``box_half`` (2,), axis uniform in
    [0, pi)) or else a circle (radius uniform in ``circle_radius`` (2,)), centred anywhere in the arena.

    Start (x, y, theta) and goal (x, y) are drawn uniform, at least ``radius + clearance`` from every surface,
    the goal at least ``min_goal_distance`` from the start and reachable from it (module docstring).
    ``start_given`` (3,) and ``goal_given`` (2,) replace the draws unless their first entry is NaN; a given
    one must be at least ``radius`` from every surface, and with both given reachability is the caller's.
    Layouts, starts and goals are redrawn until all hold, at most ``MAX_LAYOUTS`` x ``MAX_STARTS`` x
    ``MAX_GOALS`` times. Writes ``start`` and ``goal``; ``grid``, ``field`` and ``queue`` are the scratch of
    ``reachability_scratch(half_arena, cell)``.

    Returns (count of obstacles, uniforms used) on success, or (status, 0) with a negative status:
    ``OUT_OF_UNIFORMS``, ``START_BLOCKED`` or ``GOAL_BLOCKED`` (a given pose inside a given layout's
    obstacles), ``NO_SCENARIO``.
    """
    size = u.shape[0]
    capacity = obstacles.shape[0]
    g = grid.shape[0]
    fixed_start = not math.isnan(start_given[0])
    fixed_goal = not math.isnan(goal_given[0])
    keep_out = radius + clearance
    span = half_arena - keep_out
    k = 0
    for _layout in range(1 if n_given >= 0 else MAX_LAYOUTS):
        if n_given >= 0:
            n = n_given
        else:
            if k + 1 > size:
                return OUT_OF_UNIFORMS, 0
            lo, hi = as_int(count_range[0]), as_int(count_range[1])
            n = smaller(capacity, lo + smaller(hi - lo, as_int(u[k] * (hi - lo + 1))))
            k += 1
            if k + 6 * n > size:
                return OUT_OF_UNIFORMS, 0
            for j in range(n):
                ob = obstacles[j]
                ob[X] = -half_arena + 2.0 * half_arena * u[k + 1]
                ob[Y] = -half_arena + 2.0 * half_arena * u[k + 2]
                if u[k] < box_fraction:
                    a = box_half[0] + (box_half[1] - box_half[0]) * u[k + 3]
                    b = box_half[0] + (box_half[1] - box_half[0]) * u[k + 4]
                    th = math.pi * u[k + 5]
                    ob[KIND], ob[A], ob[B] = BOX, a, b
                    ob[COS], ob[SIN], ob[BOUND] = math.cos(th), math.sin(th), math.sqrt(a * a + b * b)
                else:
                    r = circle_radius[0] + (circle_radius[1] - circle_radius[0]) * u[k + 3]
                    ob[KIND], ob[A], ob[B] = CIRCLE, r, r
                    ob[COS], ob[SIN], ob[BOUND] = 1.0, 0.0, r
                k += 6
        if fixed_start and nearest_surface(obstacles, n, half_arena, start_given[0], start_given[1])[0] < radius:
            if n_given >= 0:
                return START_BLOCKED, 0
            continue
        if fixed_goal and nearest_surface(obstacles, n, half_arena, goal_given[0], goal_given[1])[0] < radius:
            if n_given >= 0:
                return GOAL_BLOCKED, 0
            continue
        free_cells(obstacles, n, half_arena, cell, radius, grid)
        for _start in range(1 if fixed_start else MAX_STARTS):
            if fixed_start:
                sx, sy, sth = start_given[0], start_given[1], start_given[2]
            else:
                if k + 3 > size:
                    return OUT_OF_UNIFORMS, 0
                sx = -span + 2.0 * span * u[k]
                sy = -span + 2.0 * span * u[k + 1]
                sth = -math.pi + 2.0 * math.pi * u[k + 2]
                k += 3
                source = cell_of(sx, sy, half_arena, cell, g)
                if grid[source // g, source % g] == 0:
                    continue
                if nearest_surface(obstacles, n, half_arena, sx, sy)[0] < keep_out:
                    continue
            if fixed_start and fixed_goal:
                start[0], start[1], start[2] = sx, sy, sth
                goal[0], goal[1] = goal_given[0], goal_given[1]
                return n, k
            distance_field(grid, cell_of(sx, sy, half_arena, cell, g), field, queue)
            for _goal in range(1 if fixed_goal else MAX_GOALS):
                if fixed_goal:
                    gx, gy = goal_given[0], goal_given[1]
                    if not reached_near(field, g, cell_of(gx, gy, half_arena, cell, g)):
                        continue
                else:
                    if k + 2 > size:
                        return OUT_OF_UNIFORMS, 0
                    gx = -span + 2.0 * span * u[k]
                    gy = -span + 2.0 * span * u[k + 1]
                    k += 2
                    if (gx - sx) ** 2 + (gy - sy) ** 2 < min_goal_distance**2:
                        continue
                    if field[cell_of(gx, gy, half_arena, cell, g)] < 0:
                        continue
                    if nearest_surface(obstacles, n, half_arena, gx, gy)[0] < keep_out:
                        continue
                start[0], start[1], start[2] = sx, sy, sth
                goal[0], goal[1] = gx, gy
                return n, k
    return NO_SCENARIO, 0


@compiled
def sample_scenarios(
    uniforms, rows, obstacles, half_arena, count_range, box_fraction, circle_radius, box_half, radius, clearance,
    min_goal_distance, cell, start_given, goal_given, starts, goals, statuses, grid, field, queue,
):  # pragma: no cover  # fmt: skip
    """``sample_scenario`` for many rows, each drawing its layout: row ``rows[k]`` of ``obstacles``
    (N, M, OBSTACLE_SIZE) is cleared and drawn from ``uniforms[k]`` (R, U), writing ``starts[k]`` (R, 3),
    ``goals[k]`` (R, 2) and ``statuses[k]`` (R,), the count of obstacles or a negative status. ``start_given``
    (3,) and ``goal_given`` (2,) are ``sample_scenario``'s, for every row (first entry NaN: drawn)."""
    for r in range(rows.shape[0]):
        layout = obstacles[rows[r]]
        layout[:] = 0.0
        statuses[r] = sample_scenario(
            uniforms[r], layout, -1, half_arena, count_range, box_fraction, circle_radius, box_half, radius,
            clearance, min_goal_distance, cell, start_given, goal_given, starts[r], goals[r], grid, field, queue,
        )[0]  # fmt: skip
