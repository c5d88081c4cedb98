"""Top-down drawing of the robot, its wheels and its target, with pygame (imported on first use)."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable

import numpy as np

from omni3_gym.params import RobotParams

BACKGROUND = (245, 245, 240)
GRID = (225, 225, 218)
BODY = (70, 110, 170)
BODY_EDGE = (30, 50, 90)
WHEEL = (40, 40, 40)
DRIVE_POSITIVE = (200, 60, 40)
DRIVE_NEGATIVE = (40, 150, 70)
HEADING = (250, 250, 250)
GOAL = (220, 140, 30)
PATH = (120, 120, 120)
TRAIL = (90, 150, 220)
TEXT = (40, 40, 40)
OBSTACLE = (150, 140, 130)
OBSTACLE_EDGE = (90, 80, 70)
WALL = (90, 80, 70)
BEAM = (235, 120, 120)
BEAM_HIT = (200, 30, 30)
FOOTPRINT = (70, 110, 170)

# each wheel's rolling direction in the robot frame: the (x, y) part of its row of J_R (eq. 2.4),
# r psi_dot_k = d_k . v - L w
WHEEL_DRIVE_DIRECTIONS = np.array([[math.sqrt(3) / 2, -0.5], [0.0, 1.0], [-math.sqrt(3) / 2, -0.5]])


def wheel_positions(L: float) -> np.ndarray:
    """Wheel contact points (3, 2) in the robot frame, m (at 60°, 180° and 300°).

    The rim speed is the contact point's velocity along the drive direction,
    ``d . (v + w × p) = d . v - L w`` (eq. 2.4), which places wheel k at ``L (-d_y, d_x)``.
    """
    d = WHEEL_DRIVE_DIRECTIONS
    return L * np.stack([-d[:, 1], d[:, 0]], axis=1)


HEADLESS_DRIVERS = ("dummy", "offscreen")
"""SDL video drivers that show nothing: a ``human`` window on them is drawn off-screen."""


class Renderer:
    """Draws frames of ``size`` × ``size`` pixels; ``mode`` "rgb_array" or "human"."""

    def __init__(self, size: int, mode: str, fps: float) -> None:
        try:
            import pygame
        except ImportError as error:  # pragma: no cover - depends on the installation
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                'pygame is not installed; rendering needs it: pip install "omni3_gym[render]" '
                "(or pip install pygame-ce)"
            ) from error
        self.pygame = pygame
        self.size = size
        self.mode = mode
        self.fps = fps
        if mode == "human":
            pygame.display.init()
            driver = pygame.display.get_driver()
            if driver in HEADLESS_DRIVERS:
                sys.stderr.write(
                    f"omni3_gym: render_mode='human' has no screen here (SDL video driver {driver!r}): the window "
                    "is drawn off-screen; use render_mode='rgb_array' to get the frames\n"
                )
            self.window = pygame.display.set_mode((size, size))
            pygame.display.set_caption("omni3_gym")
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface((size, size))
        pygame.font.init()
        self.font = pygame.font.Font(None, max(14, size // 32))

    def draw(
        self,
        params: RobotParams,
        state: np.ndarray,
        torque: np.ndarray,
        targets: dict[str, np.ndarray],
        trail: Iterable[tuple[float, float]],
        half_width: float,
    ) -> np.ndarray:
        pg = self.pygame
        surf = self.surface
        size = self.size
        scale = size / (2.0 * half_width)

        def to_px(x: float, y: float) -> tuple[int, int]:
            return int(round((x + half_width) * scale)), int(round((half_width - y) * scale))

        surf.fill(BACKGROUND)
        step = 0.5 if half_width > 1.0 else 0.1
        g = -math.floor(half_width / step) * step
        while g <= half_width:
            pg.draw.line(surf, GRID, to_px(g, -half_width), to_px(g, half_width))
            pg.draw.line(surf, GRID, to_px(-half_width, g), to_px(half_width, g))
            g += step

        if "path" in targets:
            pts = [to_px(x, y) for x, y in targets["path"]]
            pg.draw.lines(surf, PATH, True, pts, 2)
            pg.draw.circle(surf, PATH, pts[0], max(3, size // 120))
        if "obstacles" in targets:
            self._draw_obstacles(targets["obstacles"], to_px, scale, float(targets["half_arena"]))
        if "ranges" in targets:
            x0, y0, th0 = float(state[0]), float(state[1]), float(state[2])
            hit_px = max(2, size // 170)
            for distance, angle in zip(targets["ranges"], targets["beam_angles"], strict=True):
                a = th0 + float(angle)
                end = to_px(x0 + distance * math.cos(a), y0 + distance * math.sin(a))
                pg.draw.line(surf, BEAM, to_px(x0, y0), end, 1)
                pg.draw.circle(surf, BEAM_HIT, end, hit_px)
        if "goal_position" in targets:
            gx, gy = targets["goal_position"]
            radius_px = max(4, int(float(targets.get("robot_radius", params.L)) * scale))
            pg.draw.circle(surf, GOAL, to_px(gx, gy), radius_px, 2)
            pg.draw.line(surf, GOAL, to_px(gx - 0.05, gy), to_px(gx + 0.05, gy), 2)
            pg.draw.line(surf, GOAL, to_px(gx, gy - 0.05), to_px(gx, gy + 0.05), 2)
        if "goal" in targets:
            gx, gy, gth = targets["goal"]
            radius_px = max(4, int(params.L * scale))
            pg.draw.circle(surf, GOAL, to_px(gx, gy), radius_px, 2)
            tip = (gx + 1.6 * params.L * math.cos(gth), gy + 1.6 * params.L * math.sin(gth))
            pg.draw.line(surf, GOAL, to_px(gx, gy), to_px(*tip), 3)

        trail_points = [to_px(x, y) for x, y in trail]
        if len(trail_points) > 1:
            pg.draw.lines(surf, TRAIL, False, trail_points, 2)

        x, y, th = float(state[0]), float(state[1]), float(state[2])
        c, s = math.cos(th), math.sin(th)

        def body_to_px(bx: float, by: float) -> tuple[int, int]:
            return to_px(x + c * bx - s * by, y + s * bx + c * by)

        if "robot_radius" in targets:  # the disc that collides
            pg.draw.circle(surf, FOOTPRINT, to_px(x, y), max(3, int(float(targets["robot_radius"]) * scale)), 1)
        # a robot smaller than about 24 px is drawn magnified (about its centre) so its wheels stay visible
        magnify = max(1.0, 24.0 / (params.L * scale))
        body_radius = params.L * 1.15 * magnify
        pg.draw.circle(surf, BODY, to_px(x, y), max(3, int(body_radius * scale)))
        pg.draw.circle(surf, BODY_EDGE, to_px(x, y), max(3, int(body_radius * scale)), 2)
        pg.draw.line(surf, HEADING, to_px(x, y), body_to_px(body_radius * 0.9, 0.0), 3)

        half_len, half_w = params.r * magnify, params.r * 0.45 * magnify
        for k, (p, d) in enumerate(zip(wheel_positions(params.L * magnify), WHEEL_DRIVE_DIRECTIONS, strict=True)):
            n = np.array([d[1], -d[0]])
            corners = [p + a * d * half_len + b * n * half_w for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
            pg.draw.polygon(surf, WHEEL, [body_to_px(*corner) for corner in corners])
            # the drive arrow: direction of positive wheel rotation, length by the applied torque
            fraction = float(torque[k]) / params.tau_max
            if abs(fraction) > 1e-3:
                colour = DRIVE_POSITIVE if fraction > 0 else DRIVE_NEGATIVE
                tip = p + d * fraction * 2.5 * params.L * magnify
                pg.draw.line(surf, colour, body_to_px(*p), body_to_px(*tip), 3)
                pg.draw.circle(surf, colour, body_to_px(*tip), 3)

        # scale bar: the largest of 0.1, 0.5, 1 m that fits a quarter of the view
        bar = max(v for v in (0.05, 0.1, 0.25, 0.5, 1.0) if v <= half_width / 2)
        x0, y0 = int(size * 0.05), int(size * 0.95)
        pg.draw.line(surf, TEXT, (x0, y0), (x0 + int(bar * scale), y0), 3)
        label = self.font.render(f"{bar:g} m", True, TEXT)
        surf.blit(label, (x0, y0 - label.get_height() - 2))

        if self.mode == "human":
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
        return np.transpose(pg.surfarray.array3d(surf), (1, 0, 2)).copy()

    def _draw_obstacles(self, obstacles: np.ndarray, to_px, scale: float, half_arena: float) -> None:  # noqa: ANN001
        """Circles and boxes (``omni3_gym.tasks.obstacles`` rows) and the arena's walls."""
        from omni3_gym.tasks.obstacles import CIRCLE, COS, KIND, SIN, A, B, X, Y

        pg = self.pygame
        surf = self.surface
        corners_px = [to_px(-half_arena, -half_arena), to_px(half_arena, -half_arena),
                      to_px(half_arena, half_arena), to_px(-half_arena, half_arena)]  # fmt: skip
        pg.draw.lines(surf, WALL, True, corners_px, 4)
        for ob in obstacles:
            if ob[KIND] == CIRCLE:
                centre, radius = to_px(ob[X], ob[Y]), max(2, int(ob[A] * scale))
                pg.draw.circle(surf, OBSTACLE, centre, radius)
                pg.draw.circle(surf, OBSTACLE_EDGE, centre, radius, 2)
                continue
            c, s = ob[COS], ob[SIN]
            points = [
                to_px(ob[X] + c * u * ob[A] - s * v * ob[B], ob[Y] + s * u * ob[A] + c * v * ob[B])
                for u, v in ((1, 1), (1, -1), (-1, -1), (-1, 1))
            ]
            pg.draw.polygon(surf, OBSTACLE, points)
            pg.draw.polygon(surf, OBSTACLE_EDGE, points, 2)

    def close(self) -> None:
        if self.mode == "human":
            self.pygame.display.quit()
