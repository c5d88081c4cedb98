"""The navigation baseline's planners: a potential field on the range scan, and a wavefront on the map.

Both give each robot a waypoint; the controller drives to it as to a pose whose heading is the robot's
own (``controllers.BaselinePolicy``): an omnidirectional base need not turn to go sideways.

``PotentialField`` (the default baseline) sees what a policy sees: the goal and the range scan. It
sums a unit pull towards the goal and, from every beam whose clearance ``c`` (its range less the
robot's radius) is within ``influence``, a push ``gain (1/c - 1/influence) / c²`` away along the beam,
and heads ``step`` m that way (less near the goal). It has the local minima of its kind: a concave
obstacle across the line to the goal can hold it.

``GridPlanner`` knows the map. At the start of each episode it computes, on the task's occupancy grid
(``obstacles``: cells free for the robot's disc with a margin), the breadth-first distance of every cell
to the goal's cell.
Each step it walks down that field from the robot's cell, at most ``lookahead`` cells, and aims at the
farthest cell of the walk in straight line of sight through free cells (the goal itself once in
sight). Knowing the map, it is a privileged reference, not a competitor of policies that see only their
range scans.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from omni3_gym.jit import as_int, compiled, helper, inlined, larger, smaller
from omni3_gym.tasks.obstacles import cell_of, distance_field, free_cells, grid_size

DEFAULT_LOOKAHEAD = 8  # cells: 0.8 m on the default 0.1 m grid
PLANNERS = ("potential_field", "grid")
NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1))


@inlined
def centre_of(k, g, half_arena, cell):  # pragma: no cover - compiled
    return -half_arena + (k // g + 0.5) * cell, -half_arena + (k % g + 0.5) * cell


@helper
def line_of_sight(grid, half_arena, cell, x0, y0, x1, y1):  # pragma: no cover - compiled
    """Whether the segment (x0, y0) -> (x1, y1) crosses only free cells, sampled every half cell; the cell
    of its start is exempt (a robot may stand within the grid's margin of a surface)."""
    g = grid.shape[0]
    first = cell_of(x0, y0, half_arena, cell, g)
    length = math.hypot(x1 - x0, y1 - y0)
    samples = as_int(math.ceil(length / (0.5 * cell))) + 1
    for s in range(1, samples + 1):
        f = s / samples
        k = cell_of(x0 + f * (x1 - x0), y0 + f * (y1 - y0), half_arena, cell, g)
        if k != first and grid[k // g, k % g] == 0:
            return False
    return True


@compiled
def plan_fields(obstacles, counts, goal, half_arena, cell, radius, rows, grids, fields, queue):  # pragma: no cover
    """For each row ``i`` in ``rows``: its free grid into ``grids[i]`` (G, G) and its distance to the goal
    ``goal[i]`` (2,) into ``fields[i]`` (G * G,) int32 (``obstacles.distance_field``)."""
    g = grids.shape[1]
    for i in rows:
        free_cells(obstacles[i], counts[i], half_arena, cell, radius, grids[i])
        distance_field(grids[i], cell_of(goal[i, 0], goal[i, 1], half_arena, cell, g), fields[i], queue)


@compiled
def waypoints(grids, fields, goal, position, half_arena, cell, lookahead, out):  # pragma: no cover - compiled
    """``out[i]`` (2,) m: the point row ``i`` at ``position[i]`` (2,) aims at (module docstring)."""
    g = grids.shape[1]
    for i in range(position.shape[0]):
        grid, field = grids[i], fields[i]
        px, py = position[i, 0], position[i, 1]
        k = cell_of(px, py, half_arena, cell, g)
        if field[k] < 0:  # off the field (within the margin of a surface): the nearest reached cell around
            best = -1
            for radius in range(1, 4):
                ix, iy = k // g, k % g
                for jx in range(larger(0, ix - radius), smaller(g, ix + radius + 1)):
                    for jy in range(larger(0, iy - radius), smaller(g, iy + radius + 1)):
                        j = jx * g + jy
                        if field[j] >= 0 and (best < 0 or field[j] < field[best]):
                            best = j
                if best >= 0:
                    break
            if best < 0:  # nothing reachable nearby: head for the goal
                out[i, 0], out[i, 1] = goal[i, 0], goal[i, 1]
            else:
                out[i, 0], out[i, 1] = centre_of(best, g, half_arena, cell)
            continue
        tx, ty = px, py
        for _ in range(lookahead):
            if field[k] == 0:  # the goal's cell: the goal itself, if in sight
                if line_of_sight(grid, half_arena, cell, px, py, goal[i, 0], goal[i, 1]):
                    tx, ty = goal[i, 0], goal[i, 1]
                break
            ix, iy = k // g, k % g
            down = -1
            for dx, dy in NEIGHBOURS:
                jx, jy = ix + dx, iy + dy
                if 0 <= jx < g and 0 <= jy < g and field[jx * g + jy] == field[k] - 1:
                    down = jx * g + jy
                    break
            if down < 0:
                break
            cx, cy = centre_of(down, g, half_arena, cell)
            if not line_of_sight(grid, half_arena, cell, px, py, cx, cy):
                if tx == px and ty == py:  # the first step is never skipped
                    tx, ty = cx, cy
                break
            tx, ty, k = cx, cy, down
        out[i, 0], out[i, 1] = tx, ty


class GridPlanner:
    """Waypoints for the robots of a navigation batch, re-planned when a row's scenario changes.

    Args:
        task: the ``Navigation`` task (its arena, grid cell and robot radius).
        n: the number of robots.
        lookahead: the cells walked down the distance field per step.
    """

    def __init__(self, task: Any, n: int, lookahead: int = DEFAULT_LOOKAHEAD) -> None:
        self.task = task
        self.lookahead = int(lookahead)
        self.g = grid_size(task.half_arena, task.grid_cell)
        self.grids = np.zeros((n, self.g, self.g), dtype=np.uint8)
        self.fields = np.full((n, self.g * self.g), -1, dtype=np.int32)
        self._queue = np.empty(self.g * self.g, dtype=np.int32)
        self._goal = np.full((n, 2), np.nan)
        self._obstacles = np.full((n, task.capacity, 8), np.nan)
        self._counts = np.full(n, -1, dtype=np.int64)

    def waypoints(self, buffers: dict[str, np.ndarray], pose: np.ndarray) -> np.ndarray:
        """(N, 2) m: where each robot at measured ``pose`` (N, >= 3) should head now."""
        position = pose[:, :2]
        obstacles, counts, goal = buffers["obstacles"], buffers["n_obstacles"], buffers["goal"]
        changed = (
            (counts != self._counts)
            | np.any(goal != self._goal, axis=1)
            | np.any(obstacles != self._obstacles, axis=(1, 2))
        )
        if changed.any():
            rows = np.flatnonzero(changed)
            task = self.task
            plan_fields(
                obstacles, counts, goal, task.half_arena, task.grid_cell, task.robot_radius, rows, self.grids,
                self.fields, self._queue,
            )  # fmt: skip
            self._goal[rows], self._obstacles[rows], self._counts[rows] = goal[rows], obstacles[rows], counts[rows]
        out = np.empty((position.shape[0], 2))
        waypoints(
            self.grids, self.fields, goal, np.ascontiguousarray(position), self.task.half_arena, self.task.grid_cell,
            self.lookahead, out,
        )  # fmt: skip
        return out


@compiled
def field_waypoints(
    ranges, angles, position, heading, goal, radius, influence, gain, step, floor, out
):  # pragma: no cover  # fmt: skip
    """``out[i]`` (2,) m: the potential field's waypoint of row ``i`` (module docstring); ``ranges`` (N, B) m
    along ``angles`` (B,) rad from each robot's ``heading`` (N,) at ``position`` (N, 2); clearances below
    ``floor`` m count as ``floor``."""
    for i in range(position.shape[0]):
        gx, gy = goal[i, 0] - position[i, 0], goal[i, 1] - position[i, 1]
        distance = math.sqrt(gx * gx + gy * gy)
        fx, fy = (gx / distance, gy / distance) if distance > 0.0 else (0.0, 0.0)
        for b in range(ranges.shape[1]):
            clearance = larger(ranges[i, b] - radius, floor)
            if clearance >= influence:
                continue
            push = gain * (1.0 / clearance - 1.0 / influence) / (clearance * clearance)
            a = heading[i] + angles[b]
            fx -= push * math.cos(a)
            fy -= push * math.sin(a)
        norm = math.sqrt(fx * fx + fy * fy)
        reach = smaller(step, distance)
        if norm > 0.0:
            out[i, 0] = position[i, 0] + reach * fx / norm
            out[i, 1] = position[i, 1] + reach * fy / norm
        else:
            out[i, 0], out[i, 1] = position[i, 0], position[i, 1]


class PotentialField:
    """Waypoints from each robot's measured pose, its goal and its last range scan (module docstring).

    Args:
        task: the ``Navigation`` task (robot radius, beam angles).
        influence: m of clearance within which a beam pushes.
        gain: m², the push's scale against the goal's unit pull.
        step: m, the distance to the waypoint.
    """

    def __init__(self, task: Any, influence: float = 0.5, gain: float = 0.004, step: float = 0.4) -> None:
        self.task = task
        self.influence, self.gain, self.step = float(influence), float(gain), float(step)
        self.angles = task.sensor.beam_angles()

    def waypoints(self, buffers: dict[str, np.ndarray], pose: np.ndarray) -> np.ndarray:
        """(N, 2) m: where each robot at measured ``pose`` (N, >= 3) should head now."""
        out = np.empty((pose.shape[0], 2))
        field_waypoints(
            buffers["ranges"], self.angles, np.ascontiguousarray(pose[:, :2]), np.ascontiguousarray(pose[:, 2]),
            buffers["goal"], self.task.robot_radius, self.influence, self.gain, self.step, 0.02, out,
        )  # fmt: skip
        return out
