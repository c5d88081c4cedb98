"""High-accuracy reference integration for the tests (scipy DOP853, tight tolerances)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from omni3_gym.params import RobotParams
from omni3_gym.reference.dynamics import forward_dynamics
from omni3_gym.reference.kinematics import world_jacobian


def reference_rollout(params: RobotParams, state: np.ndarray, torques: np.ndarray, dt: float) -> np.ndarray:
    """States (T + 1, 9) of one robot under torques (T, 3) held per dt, integrated by DOP853.

    Only valid for smooth friction laws (``none``, ``tanh``): the sgn laws need event handling.
    """

    def rhs(_t: float, q: np.ndarray, torque: np.ndarray) -> np.ndarray:
        out = np.empty(9)
        out[:3] = q[3:6]
        out[3:6] = forward_dynamics(params, q[:3], q[3:6], torque)
        out[6:] = world_jacobian(q[2], params.L) @ q[3:6] / params.r
        return out

    states = [np.asarray(state, dtype=np.float64)]
    for torque in torques:
        sol = solve_ivp(rhs, (0.0, dt), states[-1], method="DOP853", rtol=1e-12, atol=1e-13, args=(torque,))
        states.append(sol.y[:, -1])
    return np.array(states)
