"""Writes the model report (model_report.md) and its figures from a fresh run: section 2.3.3 of the thesis, done.

Usage: python bench/report.py [--quick] [--out DIR]      (default: runs/model_report, which git ignores)
       python bench/report.py --refresh-docs             (rewrites the tracked docs/model_report.md)

Every number and figure comes from the package's own code in this run; nothing is
edited by hand. ``--quick`` shortens the runs (used by the tests).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import formulations  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from omni3_gym import RobotParams, Simulator, make_state  # noqa: E402
from omni3_gym.baselines.controllers import torques_for  # noqa: E402
from omni3_gym.params import FRICTION_MODELS  # noqa: E402
from omni3_gym.reference import dynamics as dyn
from omni3_gym.reference.kinematics import body_to_world, world_jacobian  # noqa: E402

P = RobotParams()
FRICTIONLESS = P.replace(friction="none")
MODELS = [name for name in FRICTION_MODELS if name != "none"]  # every friction law, in the package's order


def reference_rollout(
    params: RobotParams, start: np.ndarray, torques: np.ndarray, dt: float, coupling: bool = True
) -> np.ndarray:
    """DOP853 at rtol 1e-12 of eq. 2.15 (optionally without the wheel-inertia coupling term), held torques."""

    def rhs(_t: float, q: np.ndarray, torque: np.ndarray) -> np.ndarray:
        acc = dyn.forward_dynamics(params, q[:3], q[3:6], torque)
        if not coupling:  # remove (3 I1 / 2 r²) theta_dot [-y_dot, x_dot, 0] / X
            acc = acc - params.coupling_inertia * q[5] * np.array([-q[4], q[3], 0.0]) / params.reduced_inertia
        return np.concatenate([q[3:6], acc, world_jacobian(q[2], params.L) @ q[3:6] / params.r])

    states = [np.asarray(start, dtype=float)]
    for torque in torques:
        sol = solve_ivp(rhs, (0.0, dt), states[-1], method="DOP853", rtol=1e-12, atol=1e-13, args=(torque,))
        states.append(sol.y[:, -1])
    return np.array(states)


def manoeuvres(quick: bool) -> dict[str, Any]:
    sim = Simulator(robot=FRICTIONLESS)
    steps = 50 if quick else 100
    t = np.arange(steps + 1) * sim.dt
    tau = 0.3
    cases = {
        "all wheels equal (spin in place)": np.array([tau, tau, tau]),
        "wheels 1 and 3 opposed (straight along wheel 2's axle)": np.array([tau, 0.0, -tau]),
        "wheel 1 alone": np.array([tau, 0.0, 0.0]),
    }
    x11, x33 = P.reduced_inertia[0], P.reduced_inertia[2]
    out: dict[str, Any] = {"t": t, "cases": {}}
    for name, torque in cases.items():
        states = sim.rollout(make_state([0.0, 0.0, 0.0]), np.tile(torque, (steps, 1)))
        analytic = np.zeros_like(states)
        if name.startswith("all"):
            alpha = -3 * P.L * tau / (P.r * x33)
            analytic[:, 2], analytic[:, 5] = 0.5 * alpha * t**2, alpha * t
            label = "analytic: theta_ddot = -3 L tau / (r X33)"
        elif name.startswith("wheels"):
            a = np.sqrt(3) * tau / (P.r * x11)
            analytic[:, 0], analytic[:, 3] = 0.5 * a * t**2, a * t
            label = "analytic: x_ddot = sqrt(3) tau / (r X11)"
        else:
            analytic = reference_rollout(FRICTIONLESS, make_state([0.0, 0.0, 0.0]), np.tile(torque, (steps, 1)), sim.dt)
            label = "reference: DOP853, rtol 1e-12"
        out["cases"][name] = {
            "states": states,
            "analytic": analytic,
            "label": label,
            "wheel_speed": sim.wheel_speeds(states),
            "analytic_wheel_speed": sim.wheel_speeds(analytic),
            "max_pose_error": float(np.abs(states[:, :3] - analytic[:, :3]).max()),
        }
    return out


def coupling_effect(quick: bool) -> dict[str, Any]:
    seconds = 5.0
    dt = 0.02
    steps = int(seconds / dt)
    start = make_state([0.0, 0.0, 0.0], [0.5, 0.0, 6.0])
    zero = np.zeros((steps, 3))
    with_term = Simulator(robot=FRICTIONLESS).rollout(start, zero)
    without = reference_rollout(FRICTIONLESS, start, zero, dt, coupling=False)
    return {
        "with": with_term,
        "without": without,
        "seconds": seconds,
        "position_difference": float(np.hypot(*(with_term[-1, :2] - without[-1, :2]))),
        "heading_of_velocity_change_deg": float(np.degrees(np.arctan2(with_term[-1, 4], with_term[-1, 3]))),
    }


def friction_study(quick: bool) -> dict[str, Any]:
    speed = 0.5
    decel = (P.f2 + np.sqrt(3) * P.f1 / P.r) / P.reduced_inertia[0]
    analytic = {"distance": speed**2 / (2 * decel), "time": speed / decel}
    coast, hold, heading = {}, {}, {}
    seconds = 3.0
    for model in MODELS:
        sim = Simulator(robot=P.replace(friction=model))
        state = make_state([0, 0, 0], [speed, 0, 0])[None]
        xs, vs = [0.0], [speed]
        stop_time = None
        for k in range(int(seconds / sim.dt)):
            sim.step_inplace(state, np.zeros((1, 3)))
            xs.append(state[0, 0])
            vs.append(state[0, 3])
            if stop_time is None and abs(state[0, 3]) < 1e-3:
                stop_time = (k + 1) * sim.dt
        coast[model] = {"x": np.array(xs), "v": np.array(vs), "distance": float(state[0, 0]), "time": stop_time,
                        "residual_speed": float(np.abs(vs[-20:]).max())}  # fmt: skip
        state = make_state([0, 0, 0])[None]
        torque = np.array([[0.05, 0.0, -0.05]])  # 2.17 N along x against 3.07 N of sliding friction
        xs, vs = [0.0], [0.0]
        for _ in range(int(5.0 / sim.dt)):
            sim.step_inplace(state, torque)
            xs.append(state[0, 0])
            vs.append(state[0, 3])
        v = np.array(vs)
        sign_changes = int(np.sum(np.diff(np.sign(v[v != 0])) != 0))
        if np.abs(v).max() == 0.0:
            verdict = "sticks"
        elif sign_changes > 10:
            verdict = "chatters"
        else:
            verdict = "creeps"
        hold[model] = {"x": np.array(xs), "v": v, "displacement": float(state[0, 0]), "sign_changes": sign_changes,
                       "verdict": verdict, "final_speed": float(v[-1])}  # fmt: skip
    for model in ("implicit", "implicit_isotropic"):
        sim = Simulator(robot=P.replace(friction=model))
        heading[model] = {}
        for deg in (0.0, 45.0):
            a = np.radians(deg)
            state = make_state([0, 0, a], [speed * np.cos(a), speed * np.sin(a), 0.0])[None]
            for _ in range(int(seconds / sim.dt)):
                sim.step_inplace(state, np.zeros((1, 3)))
            heading[model][deg] = float(np.hypot(state[0, 0], state[0, 1]))
    return {
        "analytic": analytic,
        "coast": coast,
        "hold": hold,
        "heading": heading,
        "turning": turning_coast(),
        "dt": 0.02,
    }


TURNING_LAWS = ("implicit_isotropic", "implicit_limit_surface")


def turning_coast(speed: float = 0.5, yaw_rate: float = 3.0, seconds: float = 3.0) -> dict[str, dict[str, float]]:
    """A coast from ``speed`` m/s along x while turning at ``yaw_rate`` rad/s, under the laws that differ in
    how translation and yaw friction combine: when each motion stops (s; the first step below 1 mm/s or
    0.01 rad/s) and how far the robot slides (m)."""
    out: dict[str, dict[str, float]] = {}
    for model in TURNING_LAWS:
        sim = Simulator(robot=P.replace(friction=model))
        state = make_state([0, 0, 0], [speed, 0, yaw_rate])[None]
        stopped: dict[str, float] = {}
        for k in range(int(seconds / sim.dt)):
            sim.step_inplace(state, np.zeros((1, 3)))
            t = (k + 1) * sim.dt
            if "slide" not in stopped and np.hypot(state[0, 3], state[0, 4]) < 1e-3:
                stopped["slide"] = t
            if "turn" not in stopped and abs(state[0, 5]) < 1e-2:
                stopped["turn"] = t
        out[model] = {"slide_stop": stopped.get("slide", math.nan), "turn_stop": stopped.get("turn", math.nan),
                      "distance": float(np.hypot(state[0, 0], state[0, 1])), "turned": float(state[0, 2])}  # fmt: skip
    return out


def energy_study(quick: bool) -> dict[str, Any]:
    steps = 500 if quick else 1000
    torques = np.random.default_rng(7).uniform(-P.tau_max, P.tau_max, size=(steps, 3))
    out: dict[str, Any] = {}
    for params in (P, FRICTIONLESS):
        sim = Simulator(robot=params)
        states = sim.rollout(make_state([0, 0, 0]), torques)
        energy = dyn.kinetic_energy(params, states[:, :3], states[:, 3:6])
        motor = np.concatenate([[0.0], np.cumsum(np.einsum("ti,ti->t", torques, np.diff(states[:, 6:], axis=0)))])
        friction = energy - energy[0] - motor
        speeds = sim.wheel_speeds(states)
        residual = params.r * speeds - (world_jacobian(states[:, 2], params.L) @ states[:, 3:6, None])[..., 0]
        out[params.friction] = {
            "t": np.arange(steps + 1) * sim.dt,
            "energy": energy,
            "motor_work": motor,
            "friction_work": friction,
            "friction_work_increases": int(np.sum(np.diff(friction) > 1e-9)),
            "balance_residual": float(np.abs(friction).max() / max(energy.max(), 1e-12)),
            "constraint_residual": float(np.abs(residual).max()),
        }
    return out


def integrator_study(quick: bool) -> dict[str, Any]:
    seconds = 2.0 if quick else 10.0
    steps = int(seconds / 0.02)
    torques = np.random.default_rng(0).uniform(-P.tau_max, P.tau_max, size=(steps, 3))
    start = make_state([0.0, 0.0, 0.3], [0.1, -0.2, 1.0])
    reference = reference_rollout(FRICTIONLESS, start, torques, 0.02)
    substeps = [1, 2, 4, 8] if quick else [1, 2, 4, 8, 16, 32]
    rng = np.random.default_rng(1)
    batch = make_state(rng.normal(size=(1024, 3)), rng.normal(scale=0.3, size=(1024, 3)))
    batch_torque = rng.uniform(-0.5, 0.5, size=(1024, 3))
    out: dict[str, Any] = {"seconds": seconds, "substeps": substeps, "results": {}}
    for integrator in ("rk4", "semi_implicit_euler"):
        rows = []
        for n in substeps:
            sim = Simulator(robot=FRICTIONLESS, substeps=n, integrator=integrator)
            states = sim.rollout(start, torques)
            error = float(np.abs(states[:, :2] - reference[:, :2]).max())
            timed = Simulator(substeps=n, integrator=integrator)
            s = batch.copy()
            cost = common.median_seconds(lambda sim_=timed, s_=s: sim_.step_inplace(s_, batch_torque), 5, 3) / 1024
            rows.append({"substeps": n, "error": error, "ns_per_robot_step": cost * 1e9})
        errors = np.array([r["error"] for r in rows])
        out["results"][integrator] = {"rows": rows, "orders": np.log2(errors[:-1] / errors[1:]).tolist()}
    return out


def kinematic_study(quick: bool) -> dict[str, Any]:
    dt = 0.02
    phases = [(1.5, [0.8, 0.0, 0.0]), (1.5, [0.0, 0.8, 2.0]), (1.5, [0.0, 0.0, 0.0])]
    command = np.concatenate([np.tile(np.array(v, dtype=float), (int(d / dt), 1)) for d, v in phases])
    sim = Simulator()
    state = make_state([0, 0, 0])
    kinematic = np.zeros(3)
    dynamic_log, kinematic_log, achieved = [state[:3].copy()], [kinematic.copy()], [np.zeros(3)]
    gain = 20.0  # 1/s, velocity loop of the computed-torque tracker
    for body_command in command:
        world_command = body_to_world(state[2], body_command)
        acc = gain * (world_command - state[3:6])
        torque = torques_for(P, state[None, :3], state[None, 3:6], acc[None], world_command[None])[0]
        state = sim.step(state, torque)
        kinematic = kinematic + dt * body_to_world(kinematic[2], body_command)  # the velocity-command model
        dynamic_log.append(state[:3].copy())
        kinematic_log.append(kinematic.copy())
        achieved.append(np.array([np.cos(state[2]) * state[3] + np.sin(state[2]) * state[4],
                                  -np.sin(state[2]) * state[3] + np.cos(state[2]) * state[4], state[5]]))  # fmt: skip
    achieved = np.array(achieved)
    t = np.arange(len(achieved)) * dt
    first = int(phases[0][0] / dt)
    rise = np.argmax(achieved[1:first, 0] >= 0.9 * 0.8) * dt + dt
    overshoot = float(achieved[1:first, 0].max() / 0.8 - 1.0)
    dyn_pose, kin_pose = np.array(dynamic_log), np.array(kinematic_log)
    return {
        "t": t, "command": np.vstack([command[:1] * 0, command]), "achieved": achieved,
        "dynamic": dyn_pose, "kinematic": kin_pose, "rise_time_90": float(rise), "overshoot": overshoot,
        "final_position_difference": float(np.hypot(*(dyn_pose[-1, :2] - kin_pose[-1, :2]))),
        "max_position_difference": float(np.max(np.hypot(*(dyn_pose[:, :2] - kin_pose[:, :2]).T))),
    }  # fmt: skip


def compute(quick: bool = False) -> dict[str, Any]:
    """Every number and curve of the report."""
    return {
        "formulations": formulations.measure(quick),
        "manoeuvres": manoeuvres(quick),
        "coupling": coupling_effect(quick),
        "friction": friction_study(quick),
        "energy": energy_study(quick),
        "integrators": integrator_study(quick),
        "kinematic": kinematic_study(quick),
    }


# --- figures ------------------------------------------------------------------------------------


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def figures(data: dict[str, Any], folder: Path) -> dict[str, str]:
    folder.mkdir(parents=True, exist_ok=True)
    names: dict[str, str] = {}

    m = data["manoeuvres"]
    t = m["t"]
    fig, axes = plt.subplots(3, 3, figsize=(13, 10))
    for row, (name, case) in enumerate(m["cases"].items()):
        s, a = case["states"], case["analytic"]
        ax = axes[row, 0]
        ax.plot(s[:, 0], s[:, 1], label="simulation")
        ax.plot(a[:, 0], a[:, 1], "k--", label=case["label"])
        ax.set(xlabel="x (m)", ylabel="y (m)", title=name)
        ax.set_aspect("equal", adjustable="box")
        span = max(0.05, float(np.abs(s[:, :2]).max()) * 1.1)  # a spin in place has no extent to autoscale to
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax = axes[row, 1]
        for k, lab in enumerate(["x_dot (m/s)", "y_dot (m/s)", "theta_dot (rad/s)"]):
            ax.plot(t, s[:, 3 + k], label=f"{lab}")
            ax.plot(t, a[:, 3 + k], "k--", lw=1)
        ax.set(
            xlabel="time (s)",
            ylabel="velocity (m/s, rad/s)",
            title="velocities (dashed: " + case["label"].split(":")[0] + ")",
        )
        ax = axes[row, 2]
        for k in range(3):
            ax.plot(t, case["wheel_speed"][:, k], label=f"wheel {k + 1}")
            ax.plot(t, case["analytic_wheel_speed"][:, k], "k--", lw=1)
        ax.set(xlabel="time (s)", ylabel="wheel speed psi_dot (rad/s)", title="wheel speeds")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    names["manoeuvres"] = _save(fig, folder / "manoeuvres.png")

    c = data["coupling"]
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(c["with"][:, 0], c["with"][:, 1], label="with wheel-inertia coupling (eq. 2.15)")
    ax.plot(c["without"][:, 0], c["without"][:, 1], "--", label="coupling term left out")
    ax.set(
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"coasting at 0.5 m/s while spinning at 6 rad/s, {c['seconds']:g} s, no friction",
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    names["coupling"] = _save(fig, folder / "coupling.png")

    f = data["friction"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for model, run in f["coast"].items():
        tt = np.arange(len(run["v"])) * f["dt"]
        axes[0].plot(tt, run["v"], label=model)
    ta = np.linspace(0, f["analytic"]["time"], 50)
    axes[0].plot(ta, 0.5 - ta * 0.5 / f["analytic"]["time"], "k--", label="analytic (constant deceleration)")
    axes[0].set(xlabel="time (s)", ylabel="speed x_dot (m/s)", title="coast-down from 0.5 m/s")
    for model, run in f["hold"].items():
        tt = np.arange(len(run["x"])) * f["dt"]
        axes[1].plot(tt, 1000 * run["x"], label=f"{model}: {run['verdict']}")
    axes[1].set(xlabel="time (s)", ylabel="x (mm)", title="sub-breakaway torque from rest (2.17 N vs 3.07 N friction)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    names["friction"] = _save(fig, folder / "friction.png")

    e = data["energy"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for ax, key, title in ((axes[0], "implicit", "default friction (implicit)"), (axes[1], "none", "friction off")):
        run = e[key]
        ax.plot(run["t"], run["energy"], label="kinetic energy T (J)")
        ax.plot(run["t"], run["motor_work"], label="motor work ∫ tau·psi_dot dt (J)")
        ax.plot(run["t"], run["friction_work"], label="friction work T - T0 - W_motor (J)")
        note = " (T and the motor work coincide)" if key == "none" else ""
        ax.set(xlabel="time (s)", ylabel="energy (J)", title=f"random torques, {title}{note}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    names["energy"] = _save(fig, folder / "energy.png")

    g = data["integrators"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for integrator, res in g["results"].items():
        rows = res["rows"]
        h = [0.02 / r["substeps"] for r in rows]
        axes[0].loglog(h, [r["error"] for r in rows], "o-", label=integrator)
        axes[1].loglog([r["ns_per_robot_step"] for r in rows], [r["error"] for r in rows], "o-", label=integrator)
    default = next(r for r in g["results"]["rk4"]["rows"] if r["substeps"] == 2)
    axes[0].loglog([0.01], [default["error"]], "r*", markersize=16, label="default: rk4, dt 0.02 s, 2 substeps")
    axes[1].loglog([default["ns_per_robot_step"]], [default["error"]], "r*", markersize=16, label="default")
    hs = np.array([0.02, 0.02 / 32])
    axes[0].loglog(hs, default["error"] * (hs / 0.01) ** 4, "k:", lw=1, label="slope 4")
    axes[0].loglog(
        hs, g["results"]["semi_implicit_euler"]["rows"][0]["error"] * (hs / 0.02), "k--", lw=1, label="slope 1"
    )
    axes[0].set(
        xlabel="substep h (s)",
        ylabel=f"max position error over {g['seconds']:g} s (m)",
        title="accuracy vs DOP853 (friction off)",
    )
    axes[1].set(
        xlabel="cost (ns per robot-step, batch of 1,024)", ylabel="max position error (m)", title="accuracy vs cost"
    )
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    names["integrators"] = _save(fig, folder / "integrators.png")

    k = data["kinematic"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    labels = ["forward (m/s)", "lateral (m/s)", "yaw rate (rad/s)"]
    for j in range(3):
        line = axes[0].plot(k["t"], k["achieved"][:, j], label=f"dynamic model: {labels[j]}")[0]
        axes[0].step(
            k["t"],
            k["command"][:, j],
            "--",
            where="post",
            color=line.get_color(),
            lw=1,
            label=f"command = kinematic model: {labels[j]}",
        )
    axes[0].set(xlabel="time (s)", ylabel="body velocity (m/s, rad/s)", title="commanded vs achieved body velocity")
    axes[1].plot(k["kinematic"][:, 0], k["kinematic"][:, 1], "--", label="kinematic (velocity-command) model")
    axes[1].plot(k["dynamic"][:, 0], k["dynamic"][:, 1], label="dynamic model, torque-limited tracking")
    axes[1].set(xlabel="x (m)", ylabel="y (m)", title="trajectory")
    axes[1].set_aspect("equal", adjustable="datalim")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    names["kinematic"] = _save(fig, folder / "kinematic_vs_dynamic.png")
    return names


# --- the report -----------------------------------------------------------------------------------


def headline(data: dict[str, Any]) -> dict[str, float]:
    """The numbers the README quotes."""
    rows = {r["formulation"]: r for r in data["formulations"]}
    kkt = rows["Lagrange multipliers, 9x9 KKT solve (NumPy)"]
    fast = rows["robot fast path (compiled closed form)"]
    generic = rows["generic theorem 2.1 embedding (NumPy)"]
    return {
        "max_difference": max(r["max_relative_difference_to_kkt"] for r in data["formulations"]),
        "fast_vs_kkt_batch": kkt["batch_ns_per_robot"] / fast["batch_ns_per_robot"],
        "generic_vs_kkt_batch": kkt["batch_ns_per_robot"] / generic["batch_ns_per_robot"],
        "generic_vs_kkt_one": kkt["one_robot_us"] / generic["one_robot_us"],
        "fast_batch_ns": fast["batch_ns_per_robot"],
        "kkt_batch_ns": kkt["batch_ns_per_robot"],
        "coupling_error": data["coupling"]["position_difference"],
        "coast_error_implicit": abs(
            data["friction"]["coast"]["implicit"]["distance"] - data["friction"]["analytic"]["distance"]
        ),
        "default_error": next(r for r in data["integrators"]["results"]["rk4"]["rows"] if r["substeps"] == 2)["error"],
        "kinematic_final_difference": data["kinematic"]["final_position_difference"],
    }


def markdown(data: dict[str, Any], figs: dict[str, str], seconds: float) -> str:
    f, e, g, k, c = data["friction"], data["energy"], data["integrators"], data["kinematic"], data["coupling"]
    h = headline(data)
    lines = [
        "# Simulation results and comparison of formulations (section 2.3.3)",
        "",
        "Written by `python bench/report.py` from the package's own code; every number and figure below is",
        f"from that run ({seconds:.0f} s on {common.machine()}). Robot: the default `RobotParams()`",
        f"(m1 = {P.m1} kg, I1 = {P.I1} kg·m², r = {P.r} m, m2 = {P.m2} kg, I2 = {P.I2} kg·m², L = {P.L} m,",
        f"f1 = {P.f1} N·m, f2 = {P.f2} N, f3 = {P.f3} N·m, tau_max = {P.tau_max} N·m). The model is restated in",
        "[model.md](model.md).",
        "",
        "## 1. Four formulations of the same dynamics",
        "",
        "The same accelerations of 4,096 random states (Coulomb friction of eq. 2.13, random torques), computed",
        "by the generic theorem-2.1 embedding, by the robot's closed-form fast path, by a Lagrange-multiplier",
        "(KKT) solve of the full six-coordinate system and by Newton-Euler from the wheel contact forces",
        "(`omni3_gym/reference/newton_euler.py`, which uses neither M, A, b nor J). Measured side by side in this run:",
        "",
        formulations.table(data["formulations"]),
        "",
        f'All agree to {h["max_difference"]:.1e} relative. On remark 1 ("lower dimension, higher computational',
        'efficiency"): implemented generically, the embedding is no clear gain over the KKT solve it avoids. In',
        f"this run the KKT solve costs {h['generic_vs_kkt_one']:.2f}× the embedding for one robot and",
        f"{h['generic_vs_kkt_batch']:.2f}× per robot in a batch (either side of 1 from run to run): it trades one 9×9",
        "solve for two 3×3 solves and several 3×3 products, and in NumPy the extra calls cost about what the smaller",
        "solves save. The gain is real once the embedding is carried out by hand for this robot: X is constant and",
        "diagonal (J^T J = diag(3/2, 3/2, 3 L²)), so the accelerations are a closed form; compiled, it costs",
        f"{h['fast_batch_ns']:.0f} ns per robot against {h['kkt_batch_ns']:.0f} ns for the KKT solve ({h['fast_vs_kkt_batch']:.0f}×).",
        "",
        "## 2. Standard manoeuvres from rest (friction off, torque 0.3 N·m)",
        "",
        f"![manoeuvres](figures/{figs['manoeuvres']})",
        "",
        "| manoeuvre | expectation | largest pose error of the simulation |",
        "|---|---|---:|",
    ]
    for name, case in data["manoeuvres"]["cases"].items():
        lines.append(f"| {name} | {case['label']} | {case['max_pose_error']:.1e} |")
    lines += [
        "",
        "Equal torques turn the robot in place with no translation; opposed torques on wheels 1 and 3 drive it",
        "straight along the axle of wheel 2, which does not turn; one wheel alone both translates and turns the",
        "robot, and its path curves as the heading changes the direction of the wheel's drive.",
        "",
        "## 3. The wheel-inertia coupling term",
        "",
        "The term (3 I1 / 2 r²) theta_dot [-y_dot, x_dot] of eq. 2.15 (K^T M11 A1^-1 b) acts perpendicular to the",
        "velocity: it does no work but turns the velocity of a spinning robot.",
        "",
        f"![coupling](figures/{figs['coupling']})",
        "",
        f"A robot coasting at 0.5 m/s while spinning at 6 rad/s (no friction): after {c['seconds']:g} s the model",
        f"without the term is {100 * c['position_difference']:.1f} cm away from the full model, whose velocity has turned",
        f"by {c['heading_of_velocity_change_deg']:.1f}°.",
        "",
        "## 4. Friction models",
        "",
        f"![friction](figures/{figs['friction']})",
        "",
        "Coast-down from 0.5 m/s along world x at heading 0 (wheels 1 and 3 slide, wheel 2 does not spin): the analytic",
        f"deceleration (f2 + sqrt(3) f1 / r) / X11 gives a stopping distance of {100 * f['analytic']['distance']:.2f} cm after",
        f"{f['analytic']['time']:.3f} s. A torque of 0.05 N·m on wheels 1 and 3 (opposed) pushes with 2.17 N, below the",
        "3.07 N of sliding friction, for 5 s from rest.",
        "",
        "| model | stopping distance (cm) | error (mm) | stopping time (s) | residual speed (m/s) | sub-breakaway torque | displacement after 5 s (mm) |",
        "|---|---:|---:|---:|---:|---|---:|",
    ]
    for model in MODELS:
        co, ho = f["coast"][model], f["hold"][model]
        stop = "-" if co["time"] is None else f"{co['time']:.2f}"
        lines.append(
            f"| {model} | {100 * co['distance']:.2f} | {1000 * (co['distance'] - f['analytic']['distance']):+.2f} | {stop} | "
            f"{co['residual_speed']:.1e} | {ho['verdict']} | {1000 * ho['displacement']:.2f} |"
        )
    hd = f["heading"]
    lines += [
        "",
        "The seed's translational friction acts per world axis; the isotropic variant opposes the velocity. The same",
        "body-frame coast (along the robot's x axis) with the robot facing 0° and 45°:",
        "",
        "| model | stopping distance at 0° (cm) | at 45° (cm) |",
        "|---|---:|---:|",
        f"| implicit (seed, per axis) | {100 * hd['implicit'][0.0]:.2f} | {100 * hd['implicit'][45.0]:.2f} |",
        f"| implicit_isotropic | {100 * hd['implicit_isotropic'][0.0]:.2f} | {100 * hd['implicit_isotropic'][45.0]:.2f} |",
        "",
        "At 45° the per-axis law brakes with sqrt(2) f2: the seed's robot stops sooner when it moves diagonally to",
        "the world axes. The simulation default is `implicit`: the seed's law, exactly its forces while a term slides,",
        "and the only one of these that holds the robot at rest without chattering.",
        "",
        "`implicit_limit_surface` couples the body's translation and yaw friction (the friction wrench on the ellipse",
        "(|F| / f2)² + (tau / f3)² = 1 while the body slides). Alone, a slide meets f2 and a turn f3, as under the",
        "other laws: its coast above is `implicit_isotropic`'s. Combined they share the ellipse, so each is braked",
        "less. A coast from 0.5 m/s along x while turning at 3 rad/s:",
        "",
        "| model | slide stops after (s) | turn stops after (s) | distance slid (cm) | angle turned (rad) |",
        "|---|---:|---:|---:|---:|",
    ]
    for model, tc in f["turning"].items():
        lines.append(
            f"| {model} | {tc['slide_stop']:.2f} | {tc['turn_stop']:.2f} | {100 * tc['distance']:.2f} | {tc['turned']:.3f} |"
        )
    lines += [
        "",
        "## 5. Energy and the constraint",
        "",
        f"![energy](figures/{figs['energy']})",
        "",
        f"Random torques for {e['none']['t'][-1]:.0f} s. With friction off the kinetic energy equals the motor work to",
        f"{e['none']['balance_residual']:.1e} of the largest energy (motor work counted as tau · Δpsi per step under held",
        "torques). With the default friction the friction work T - T0 - W_motor never increases (steps where it rose by",
        f"more than 1e-9 J: {e['implicit']['friction_work_increases']}). The constraint r psi_dot = J q2_dot holds to",
        f"{max(e['none']['constraint_residual'], e['implicit']['constraint_residual']):.1e} m/s over both runs: wheel speeds",
        "are a function of the pose velocity, not a separately integrated state.",
        "",
        "## 6. Integrator accuracy and cost",
        "",
        f"![integrators](figures/{figs['integrators']})",
        "",
        f"Largest position error over {g['seconds']:g} s of random torques (friction off) against DOP853 at rtol 1e-12, and",
        "the cost of one robot-step (dt = 0.02 s) in a batch of 1,024 with the default friction:",
        "",
        "| integrator | substeps | error (m) | ns per robot-step |",
        "|---|---:|---:|---:|",
    ]
    for integrator, res in g["results"].items():
        for r in res["rows"]:
            mark = " (default)" if integrator == "rk4" and r["substeps"] == 2 else ""
            lines.append(f"| {integrator}{mark} | {r['substeps']} | {r['error']:.1e} | {r['ns_per_robot_step']:.0f} |")
    lines += [
        "",
        "Observed orders (log2 of successive error ratios): rk4 "
        + ", ".join(f"{o:.2f}" for o in g["results"]["rk4"]["orders"])
        + "; semi-implicit Euler "
        + ", ".join(f"{o:.2f}" for o in g["results"]["semi_implicit_euler"]["orders"])
        + ".",
        "",
        "## 7. What a kinematic (velocity-command) model misses",
        "",
        f"![kinematic](figures/{figs['kinematic']})",
        "",
        "Other robot environments move the base by commanded velocities. The same command profile (0.8 m/s forward,",
        "then 0.8 m/s sideways while turning at 2 rad/s, then stop) given to the dynamic model through a torque-limited",
        "computed-torque velocity loop (gain 20 1/s): the forward speed reaches 90 % of the command after",
        f"{k['rise_time_90']:.2f} s (overshoot {100 * k['overshoot']:.1f} %), the robot is up to",
        f"{100 * k['max_position_difference']:.1f} cm from the kinematic model's pose on the way and ends",
        f"{100 * k['final_position_difference']:.1f} cm from it.",
        "",
    ]
    return "\n".join(lines)


ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "runs" / "model_report"
"""Where the report goes unless ``--refresh-docs`` asks for the tracked docs/model_report.md (git ignores runs/)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the folder to write into")
    where.add_argument("--refresh-docs", action="store_true", help="write docs/model_report.md, which git tracks")
    args = parser.parse_args()
    if args.refresh_docs:
        args.out = ROOT / "docs"
    args.out.mkdir(parents=True, exist_ok=True)
    common.pin_one_core()
    start = time.perf_counter()
    data = compute(args.quick)
    figs = figures(data, args.out / "figures")
    seconds = time.perf_counter() - start
    (args.out / "model_report.md").write_text(markdown(data, figs, seconds))
    h = headline(data)
    print(f"wrote {args.out / 'model_report.md'} and {len(figs)} figures in {seconds:.0f} s")
    for key, value in h.items():
        print(f"{key}: {value:.3g}")


if __name__ == "__main__":
    main()
