"""Navigation among obstacles: reach a goal position in a cluttered arena, seen through a range sensor.

Each episode draws a layout of static obstacles (circles and boxes at any angle) in a square arena
with walls, a start and a goal free of collision, the goal at least ``min_goal_distance`` away and
reachable on the occupancy grid of ``obstacles`` (its module docstring gives the check). The robot is a
disc of ``robot_radius``; touching an obstacle or a wall is a collision, which ends the episode with a
penalty or, with ``collision="contact"``, stops the robot at the surface (``constrain``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from omni3_gym.codes import FIRST_TERM, RESET, REWARD, SKIP, SUCCESS, TERMINATED
from omni3_gym.jit import compiled, larger
from omni3_gym.params import Col, RobotParams, as_parameters, is_real_number
from omni3_gym.physics.geometry import row_of
from omni3_gym.sensing.range_sensor import RangeSensorParams, scan, scan_scratch
from omni3_gym.tasks import obstacles as geometry
from omni3_gym.tasks.base import (
    OBSERVATION_LIMIT,
    POSE_LIMIT,
    Task,
    check_positive,
    check_weights,
    option_vector,
    start_state,
    start_velocity,
    write_motion,
)

TERM_NAMES = ("progress", "time", "effort", "proximity", "speed", "success", "collision")
ERROR_NAMES = ("position_error", "clearance", "collision")

DENSE_WEIGHTS = {
    "progress": 10.0,  # per metre of distance to the goal gained
    "time": 0.0,  # per step
    "effort": 0.01,  # per unit of mean squared action, per step
    "proximity": 0.1,  # per step, times (1 - clearance / safety_distance) within safety_distance of a surface
    # per step, per m/s above speed_limit: the ideal drive has no top speed, and without this term PPO drove
    # at 2 m/s and hit obstacles 1 s into the episode
    "speed": 1.0,
    "success": 10.0,  # once, on reaching the goal
    # once per collision, five times the success bonus: PPO's collisions at 18 M steps (seed 0, 100
    # scenarios) fell from 10 % with -30 to 3 % with -50 (94 % success)
    "collision": 50.0,
}
# sparse: +1 on reaching the goal, -1 on a collision, 0 otherwise (a reward of -1 per step would make a
# collision that ends the episode a way out)
SPARSE_WEIGHTS = {name: 0.0 for name in TERM_NAMES} | {"success": 1.0, "collision": 1.0}
DEFAULT_TOLERANCES = {"position": 0.1}

DIFFICULTIES: dict[str, dict[str, Any]] = {
    # a few obstacles: the straight line to the goal is often free, the task is mostly driving
    "sparse": {"num_obstacles": (3, 5)},
    # about 10 obstacles in 25 m²: most straight lines to the goal are blocked, detours are short
    "medium": {"num_obstacles": (8, 12)},
    # 16-24 obstacles: narrow passages (down to the grid's margin over the robot's diameter) and dead ends
    "cluttered": {"num_obstacles": (16, 24)},
}
UNIFORMS = 256  # uniforms drawn per reset; a scenario uses about 75 on average at "medium"
MORE_UNIFORMS = 8192  # the rare scenario that needs more draws again, from the same generator
MAX_GRID_SIDE = 2000
"""Cells a side of the reachability grid at most (``arena_size / grid_cell``): its three arrays take 9 bytes
a cell, 36 MB at this size, held by the task and filled again at every reset."""
COLLISION_MODES = ("terminate", "contact")
CONTACT_PASSES = 3  # a robot wedged between surfaces is pushed out of each in turn
MOTION_SIZE = 6  # body velocity (2), yaw rate, rim speeds (3): ``write_motion``


@compiled
def resolve_contacts(state, obstacles, counts, half_arena, radius, mode, contact):  # pragma: no cover - compiled
    """Rows with ``mode[i] != SKIP`` that overlap a surface are moved out along its normal and lose the
    velocity into it (an inelastic, frictionless contact); ``contact[i]`` is 1.0 where that happened."""
    for i in range(state.shape[0]):
        if mode[i] == SKIP:
            continue
        contact[i] = 0.0
        for _ in range(CONTACT_PASSES):
            d, nx, ny = geometry.nearest_surface(obstacles[i], counts[i], half_arena, state[i, 0], state[i, 1])
            if d >= radius:
                break
            contact[i] = 1.0
            state[i, 0] += (radius - d) * nx
            state[i, 1] += (radius - d) * ny
            vn = state[i, 3] * nx + state[i, 4] * ny
            if vn < 0.0:
                state[i, 3] -= vn * nx
                state[i, 4] -= vn * ny


@compiled
def navigation_kernel(
    state, measured, exact, action, obstacles, counts, goal, last_distance, ranges, rng_state, contact, mode, table,
    weights, tolerance, half_arena, radius, safety_distance, speed_limit, first, spacing, wrap, max_range, noise_std,
    dropout, contact_mode, scratch, obs, metrics,
):  # pragma: no cover  # fmt: skip
    beams = ranges.shape[1]
    # the scans from the true poses first, for the whole batch: the sensor's own noise is all they add
    scan(obstacles, counts, half_arena, state, first, spacing, wrap, max_range, noise_std, dropout, rng_state, mode,
         scratch, ranges)  # fmt: skip
    n_terms = weights.shape[0]
    e0 = FIRST_TERM + n_terms
    for i in range(state.shape[0]):
        if mode[i] == SKIP:
            continue
        L = row_of(table, i)[Col.L]
        for b in range(beams):
            obs[i, b] = ranges[i, b] / max_range
        dx, dy = goal[i, 0] - state[i, 0], goal[i, 1] - state[i, 1]
        distance = math.sqrt(dx * dx + dy * dy)
        if exact:
            mdx, mdy, th = dx, dy, state[i, 2]
        else:
            mdx, mdy, th = goal[i, 0] - measured[i, 0], goal[i, 1] - measured[i, 1], measured[i, 2]
        c, s = math.cos(th), math.sin(th)
        obs[i, beams] = c * mdx + s * mdy  # the goal in the body frame, eq. 2.5
        obs[i, beams + 1] = -s * mdx + c * mdy
        write_motion(obs, i, beams + 2, c, s, measured[i], exact, L)
        clearance = geometry.nearest_surface(obstacles[i], counts[i], half_arena, state[i, 0], state[i, 1])[0] - radius
        collided = contact[i] > 0.0 if contact_mode else clearance < 0.0
        metrics[i, e0] = distance
        metrics[i, e0 + 1] = clearance
        metrics[i, e0 + 2] = 1.0 if collided and mode[i] != RESET else 0.0
        if mode[i] == RESET:
            last_distance[i] = distance
            for k in range(e0):
                metrics[i, k] = 0.0
            continue
        success = distance < tolerance
        effort = (action[i, 0] ** 2 + action[i, 1] ** 2 + action[i, 2] ** 2) / 3.0
        t = FIRST_TERM
        metrics[i, t] = weights[0] * (last_distance[i] - distance)
        metrics[i, t + 1] = -weights[1]
        metrics[i, t + 2] = -weights[2] * effort
        metrics[i, t + 3] = -weights[3] * larger(0.0, 1.0 - larger(clearance, 0.0) / safety_distance)
        metrics[i, t + 4] = -weights[4] * larger(0.0, math.hypot(state[i, 3], state[i, 4]) - speed_limit)
        metrics[i, t + 5] = weights[5] if success else 0.0
        metrics[i, t + 6] = -weights[6] if collided else 0.0
        total = 0.0
        for k in range(n_terms):
            total += metrics[i, t + k]
        metrics[i, REWARD] = total
        metrics[i, TERMINATED] = 1.0 if (success or (collided and not contact_mode)) else 0.0
        metrics[i, SUCCESS] = 1.0 if success else 0.0
        last_distance[i] = distance


def as_range(name: str, value: Any, integer: bool = False) -> tuple[float, float]:
    """``value`` as a (low, high) pair with 0 < low <= high (a single number is both), naming ``name``."""
    pair = (value, value) if is_real_number(value) else value
    if not isinstance(pair, (list, tuple)) or len(pair) != 2:
        raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}")
    for entry in pair:
        if not is_real_number(entry) or not math.isfinite(entry) or (integer and int(entry) != entry):
            kind = "an integer" if integer else "a finite number"
            raise ValueError(f"{name} entries must each be {kind}, got {value!r}")
    low, high = float(pair[0]), float(pair[1])
    if integer and low < 0 or not integer and low <= 0 or high < low:
        raise ValueError(f"{name} must satisfy {'0 <=' if integer else '0 <'} low <= high, got {value!r}")
    return low, high


class Navigation(Task):
    """Reach a goal position among static obstacles, observed through a range sensor.

    Args:
        params: the robot (from the environment).
        dt: the control period in s (from the environment).
        difficulty: ``"sparse"``, ``"medium"`` (default) or ``"cluttered"`` (``DIFFICULTIES``): the number of
            obstacles; any argument below given explicitly overrides the preset.
        num_obstacles: an integer, or a (low, high) range drawn uniformly per episode.
        circle_radius: (low, high) m, radius of a circular obstacle.
        box_half_size: (low, high) m, each half-side of a box.
        box_fraction: the probability that an obstacle is a box.
        arena_size: side of the square arena in m, centred on the origin, walled.
        robot_radius: m, the robot's footprint for collisions (the Robotino's chassis, 370 mm across).
        min_goal_distance: m, the straight-line distance from start to goal is at least this.
        start_clearance: m, sampled starts and goals keep this much more than ``robot_radius`` from surfaces.
        grid_cell: m, the cell of the occupancy grid on which reachability is checked.
        range_sensor: ``RangeSensorParams`` or a mapping of its fields (32 beams over 360°, 4 m, no noise).
        collision: ``"terminate"`` (default: a collision ends the episode) or ``"contact"`` (the robot
            stops at the surface and the episode goes on; every step in contact is a collision).
        reward_type: ``"dense"`` (default) or ``"sparse"`` (+1 success, -1 collision).
        reward_weights: overrides of the weights by term name (``DENSE_WEIGHTS``).
        tolerances: ``position`` (m): success is the centre within it of the goal.
        safety_distance: m, the proximity term grows as the clearance falls below it.
        speed_limit: m/s, the speed term grows with the speed above it (the Robotino's 0.8 m/s body-velocity
            scale); the drive itself sets no limit.
    """

    name = "navigation"
    term_names: tuple[str, ...] = TERM_NAMES
    error_names = ERROR_NAMES
    option_keys = frozenset({"pose", "velocity", "goal", "obstacles"})

    def __init__(
        self,
        params: RobotParams,
        dt: float,
        difficulty: str = "medium",
        num_obstacles: Any = None,
        circle_radius: Any = (0.15, 0.35),
        box_half_size: Any = (0.1, 0.4),
        box_fraction: float = 0.5,
        arena_size: float = 5.0,
        robot_radius: float = 0.185,
        min_goal_distance: float = 2.0,
        start_clearance: float = 0.1,
        grid_cell: float = 0.1,
        range_sensor: Any = None,
        collision: str = "terminate",
        reward_type: str = "dense",
        reward_weights: Mapping[str, float] | None = None,
        tolerances: Mapping[str, float] | None = None,
        safety_distance: float = 0.25,
        speed_limit: float = 0.8,
    ) -> None:
        super().__init__(params, dt)
        if difficulty not in DIFFICULTIES:
            raise ValueError(f"unknown difficulty {difficulty!r}; known: {sorted(DIFFICULTIES)}")
        self.difficulty = difficulty
        preset = DIFFICULTIES[difficulty]
        self.num_obstacles = as_range(
            "num_obstacles", preset["num_obstacles"] if num_obstacles is None else num_obstacles, integer=True
        )
        self.capacity = max(1, int(self.num_obstacles[1]))
        self.circle_radius = as_range("circle_radius", circle_radius)
        self.box_half_size = as_range("box_half_size", box_half_size)
        if not is_real_number(box_fraction) or not 0.0 <= box_fraction <= 1.0:
            raise ValueError(f"box_fraction must be a probability in [0, 1], got {box_fraction!r}")
        self.box_fraction = float(box_fraction)
        self.arena_size = check_positive("arena_size", arena_size)
        self.robot_radius = check_positive("robot_radius", robot_radius)
        self.grid_cell = check_positive("grid_cell", grid_cell)
        cells = geometry.grid_size(self.half_arena, self.grid_cell)
        if cells > MAX_GRID_SIDE:
            raise ValueError(
                f"arena_size {arena_size!r} m over grid_cell {grid_cell!r} m makes a reachability grid of {cells} "
                f"cells a side, more than {MAX_GRID_SIDE}; use a larger grid_cell (at least "
                f"{self.arena_size / MAX_GRID_SIDE:.3g} m) or a smaller arena"
            )
        self.safety_distance = check_positive("safety_distance", safety_distance)
        self.speed_limit = check_positive("speed_limit", speed_limit)
        if not is_real_number(start_clearance) or not 0.0 <= start_clearance < math.inf:
            raise ValueError(f"start_clearance must be a finite number >= 0 (m), got {start_clearance!r}")
        self.start_clearance = float(start_clearance)
        span = self.half_arena - self.robot_radius - self.start_clearance
        if span <= 0.0:
            raise ValueError(
                f"arena_size {arena_size!r} leaves no room for a robot of robot_radius {robot_radius!r} m "
                f"with start_clearance {start_clearance!r} m"
            )
        if not is_real_number(min_goal_distance) or not 0.0 <= min_goal_distance < 2.0 * span:
            raise ValueError(
                f"min_goal_distance must be in [0, {2.0 * span:g}) m for this arena and robot, "
                f"got {min_goal_distance!r}"
            )
        self.min_goal_distance = float(min_goal_distance)
        self.sensor = as_parameters(RangeSensorParams, range_sensor, "range_sensor")
        if collision not in COLLISION_MODES:
            raise ValueError(f"collision must be one of {COLLISION_MODES}, got {collision!r}")
        self.collision = collision
        if reward_type not in ("dense", "sparse"):
            raise ValueError(f"reward_type must be 'dense' or 'sparse', got {reward_type!r}")
        self.reward_type = reward_type
        base = DENSE_WEIGHTS if reward_type == "dense" else SPARSE_WEIGHTS
        self.reward_weights = check_weights("reward weight", reward_weights, base)
        self.tolerances = check_weights("tolerance", tolerances, DEFAULT_TOLERANCES)
        self.tolerance = check_positive("tolerances['position']", self.tolerances["position"])
        self._weights = np.array([self.reward_weights[n] for n in TERM_NAMES])
        self._beam_first, self._beam_spacing = self.sensor.beam_layout()
        self._counts = np.array(self.num_obstacles)
        self._circle = np.array(self.circle_radius)
        self._box = np.array(self.box_half_size)
        self._reachability = geometry.reachability_scratch(self.half_arena, self.grid_cell)

    @property
    def half_arena(self) -> float:
        return self.arena_size / 2.0

    @property
    def beams(self) -> int:
        return self.sensor.beams

    @property
    def observation_size(self) -> int:
        return self.beams + 2 + MOTION_SIZE

    def observation_space(self) -> spaces.Space:
        low = np.full(self.observation_size, -OBSERVATION_LIMIT, dtype=np.float32)
        high = -low
        low[: self.beams], high[: self.beams] = 0.0, 1.0  # ranges / max_range
        return spaces.Box(low, high, dtype=np.float32)

    def new_buffers(self, n: int) -> dict[str, np.ndarray]:
        return {
            "obstacles": np.zeros((n, self.capacity, geometry.OBSTACLE_SIZE)),
            "n_obstacles": np.zeros(n, dtype=np.int64),
            "goal": np.zeros((n, 2)),
            "last_distance": np.zeros(n),
            "ranges": np.zeros((n, self.beams)),
            "range_rng": np.zeros(n, dtype=np.uint64),
            "contact": np.zeros(n),
        }

    # --- reset -----------------------------------------------------------------------------------
    def _given_obstacles(self, options: Mapping[str, Any], out: np.ndarray) -> int:
        """Write ``options["obstacles"]`` into ``out`` (capacity, OBSTACLE_SIZE); their count, or -1 if absent."""
        if "obstacles" not in options or options["obstacles"] is None:
            return -1
        given = options["obstacles"]
        if not isinstance(given, (list, tuple, np.ndarray)):
            raise ValueError(
                "options['obstacles'] must be a list of circles (x, y, radius) and boxes "
                f"(x, y, half_length, half_width, angle), got {given!r}"
            )
        if len(given) > self.capacity:
            raise ValueError(
                f"options['obstacles'] has {len(given)} obstacles; this env holds at most {self.capacity} "
                "(the upper end of num_obstacles)"
            )
        for k, entry in enumerate(given):
            name = f"options['obstacles'][{k}]"
            size = len(entry) if isinstance(entry, Sequence | np.ndarray) and not isinstance(entry, str) else 0
            if size not in (3, 5):
                raise ValueError(
                    f"{name} must be a circle (x, y, radius) or a box (x, y, half_length, half_width, angle), "
                    f"got {entry!r}"
                )
            values = option_vector({"obstacle": entry}, "obstacle", size, name=name)
            assert values is not None  # the entry is there
            if abs(values[0]) > self.half_arena or abs(values[1]) > self.half_arena:
                raise ValueError(f"{name} = {entry!r} is centred outside the arena (|x|, |y| <= {self.half_arena} m)")
            if np.any(values[2:4] <= 0.0):
                raise ValueError(f"{name} = {entry!r}: sizes must be > 0 m")
            out[k] = geometry.circle(*values) if len(values) == 3 else geometry.box(*values)
        return len(given)

    def reset_row(
        self, rng: np.random.Generator, buffers: dict[str, np.ndarray], i: int, options: Mapping[str, Any]
    ) -> np.ndarray:
        # the draws come first and in a fixed number, whatever the options fix
        uniforms = rng.random(UNIFORMS)
        buffers["range_rng"][i] = np.uint64(rng.integers(0, 2**63))
        pose = option_vector(options, "pose", 3, (math.inf, math.inf, POSE_LIMIT))
        goal = option_vector(options, "goal", 2)
        velocity = start_velocity(options)
        for key, point in (("pose", pose), ("goal", goal)):
            limit = self.half_arena - self.robot_radius
            if point is not None and (abs(point[0]) > limit or abs(point[1]) > limit):
                raise ValueError(
                    f"options[{key!r}] = {point.tolist()} puts the robot through a wall (|x|, |y| <= {limit:g} m)"
                )
        obstacles = buffers["obstacles"][i]
        obstacles[:] = 0.0
        n_given = self._given_obstacles(options, obstacles)
        start = np.zeros(3)
        end = np.zeros(2)
        args = self._scenario_args(
            obstacles,
            n_given,
            np.full(3, np.nan) if pose is None else pose,
            np.full(2, np.nan) if goal is None else goal,
            start,
            end,
        )
        status, _ = geometry.sample_scenario(uniforms, *args)
        if status == geometry.OUT_OF_UNIFORMS:
            status, _ = geometry.sample_scenario(rng.random(MORE_UNIFORMS), *args)
        if status < 0:
            raise ValueError(self._explain(status, pose, goal, n_given))
        buffers["n_obstacles"][i] = status
        buffers["goal"][i] = end
        return start_state(start, velocity)

    def _scenario_args(
        self,
        obstacles: np.ndarray,
        n_given: int,
        start_given: np.ndarray,
        goal_given: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
    ) -> tuple[Any, ...]:
        """``geometry.sample_scenario``'s arguments after its uniforms, for this task's layouts."""
        return (
            obstacles, n_given, *self._layout_settings(), start_given, goal_given, start, goal, *self._reachability,
        )  # fmt: skip

    def _layout_settings(self) -> tuple[Any, ...]:
        """``sample_scenario``'s arguments from the arena's half-size to the grid cell."""
        return (
            self.half_arena, self._counts, self.box_fraction, self._circle, self._box, self.robot_radius,
            self.start_clearance, self.min_goal_distance, self.grid_cell,
        )  # fmt: skip

    def reset_rows(
        self,
        rngs: Sequence[np.random.Generator],
        rows: np.ndarray,
        buffers: dict[str, np.ndarray],
        options: Mapping[str, Any],
    ) -> np.ndarray:
        # a pose, goal or layout given as an option is checked row by row; and a single env keeps to
        # reset_row, which compiles no batched kernel
        if set(options) - {"velocity"} or buffers["n_obstacles"].shape[0] == 1:
            return super().reset_rows(rngs, rows, buffers, options)
        velocity = start_velocity(options)
        n = len(rows)
        uniforms = np.empty((n, UNIFORMS))
        for k, rng in enumerate(rngs):  # reset_row's draws, in its order
            rng.random(out=uniforms[k])
            buffers["range_rng"][rows[k]] = np.uint64(rng.integers(0, 2**63))
        starts, goals = np.zeros((n, 3)), np.zeros((n, 2))
        statuses = np.empty(n, dtype=np.int64)
        geometry.sample_scenarios(
            uniforms, rows, buffers["obstacles"], *self._layout_settings(), np.full(3, np.nan), np.full(2, np.nan),
            starts, goals, statuses, *self._reachability,
        )  # fmt: skip
        # the rare row whose layouts used up its uniforms: more from its generator, as reset_row draws them (the
        # first attempt, already made above, left the row's obstacles as reset_row's first attempt does)
        for late in np.flatnonzero(statuses == geometry.OUT_OF_UNIFORMS).tolist():
            args = self._scenario_args(
                buffers["obstacles"][rows[late]], -1, np.full(3, np.nan), np.full(2, np.nan), starts[late], goals[late]
            )
            statuses[late] = geometry.sample_scenario(rngs[late].random(MORE_UNIFORMS), *args)[0]
        if (statuses < 0).any():
            raise ValueError(self._explain(int(statuses[statuses < 0][0]), None, None, -1))
        buffers["n_obstacles"][rows] = statuses
        buffers["goal"][rows] = goals
        return start_state(starts, velocity)

    def _explain(self, status: int, pose: Any, goal: Any, n_given: int) -> str:
        if status == geometry.START_BLOCKED:
            return f"options['pose'] = {pose.tolist()} overlaps an obstacle of options['obstacles']"
        if status == geometry.GOAL_BLOCKED:
            return f"options['goal'] = {goal.tolist()} overlaps an obstacle of options['obstacles']"
        fixed = [name for name, value in (("pose", pose), ("goal", goal)) if value is not None]
        if n_given >= 0:
            fixed.append("obstacles")
        where = f" with the options {fixed}" if fixed else ""
        return (
            f"no scenario found{where}: no start and goal at least {self.min_goal_distance:g} m apart, free and "
            f"reachable on the {self.grid_cell:g} m grid, in {geometry.MAX_LAYOUTS} layouts; lower num_obstacles "
            "or min_goal_distance, or enlarge arena_size"
        )

    # --- step ------------------------------------------------------------------------------------
    def constrain_call(self, state, buffers, mode):
        if self.collision != "contact":
            return None
        return resolve_contacts, (
            state, buffers["obstacles"], buffers["n_obstacles"], self.half_arena, self.robot_radius, mode,
            buffers["contact"],
        )  # fmt: skip

    def evaluate_call(self, state, measured, action, table, buffers, mode, obs, metrics):
        return navigation_kernel, (
            state, measured, measured is state, action, buffers["obstacles"], buffers["n_obstacles"], buffers["goal"],
            buffers["last_distance"], buffers["ranges"], buffers["range_rng"], buffers["contact"], mode, table,
            self._weights, self.tolerance, self.half_arena, self.robot_radius, self.safety_distance, self.speed_limit,
            self._beam_first, self._beam_spacing, self.sensor.full_circle, self.sensor.max_range,
            self.sensor.noise_std, self.sensor.dropout, self.collision == "contact",
            scan_scratch(self.beams, self.capacity), obs, metrics,
        )  # fmt: skip

    def render_targets(self, buffers, i):
        n = int(buffers["n_obstacles"][i])
        return {
            "goal_position": buffers["goal"][i].copy(),
            "obstacles": buffers["obstacles"][i, :n].copy(),
            "ranges": buffers["ranges"][i].copy(),
            "beam_angles": self.sensor.beam_angles(),
            "robot_radius": np.array(self.robot_radius),
            "half_arena": np.array(self.half_arena),
        }

    def view_bounds(self, buffers, i) -> float:
        return self.half_arena + 0.15  # the walls in view
