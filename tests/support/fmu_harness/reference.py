"""The independent docs/model.md solution on a communication grid, inputs held (ZOH).

A Co-Simulation FMU sees each input as a constant over a communication step,
so the reference integrates step by step with the inputs sampled at the
start of the step. DOP853 at rtol 1e-11 (the issue's setting), atol 1e-13.
"""

import numpy as np
from scipy.integrate import solve_ivp

import support.spec_reference as spec

RTOL, ATOL = 1e-11, 1e-13


def zoh_solution(time, params=spec.PAPER, u=0.0, tau_ext=0.0, f_tip=(0.0, 0.0),
                 x0=(0.0, 0.0, 0.0)):
    """States (q, qd, z) at ``time`` (an evenly spaced grid from its first point).

    ``u``, ``tau_ext`` (scalars) and ``f_tip`` ((Fx, Fy)) may be callables of t;
    they are held constant over each interval of the grid.
    """
    def value(v, t):
        return v(t) if callable(v) else v

    x = np.empty((len(time), 3))
    x[0] = x0
    constant = not any(callable(v) for v in (u, tau_ext, f_tip))
    if constant:
        sol = solve_ivp(spec.rhs, (time[0], time[-1]), x0, method="DOP853", rtol=RTOL,
                        atol=ATOL, dense_output=True, args=(params, u, tau_ext, f_tip))
        assert sol.success, sol.message
        return sol.sol(time).T
    for i in range(len(time) - 1):
        t0, t1 = time[i], time[i + 1]
        args = (params, value(u, t0), value(tau_ext, t0), value(f_tip, t0))
        sol = solve_ivp(spec.rhs, (t0, t1), x[i], method="DOP853", rtol=RTOL, atol=ATOL,
                        args=args)
        assert sol.success, sol.message
        x[i + 1] = sol.y[:, -1]
    return x
