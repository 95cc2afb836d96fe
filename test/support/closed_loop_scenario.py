"""A closed-loop run that visits every path of the controller step (helper of the tests).

The simple plant (:mod:`simple_plant`) under a roll-and-heave demand, with on the way:
saturation (a large heave step), rejected demands (non-finite, malformed, beyond the stroke,
too close to a singularity for a lowered limit), no demand, non-finite, malformed and missing
leg measurements until they are stale, compensation switched on and off and over all DOFs,
model switches (``none``, ``rigid``, ``enhanced``, ``exact``), gain changes, and time going
back, and lengths no pose has (the forward kinematics fails). Run as a script it writes the
per-step records to an ``.npz`` file (the compiled step is compared with the same run under
``NUMBA_DISABLE_JIT=1``).
"""
from __future__ import annotations

import math
import sys
from typing import Callable, Dict, List

import numpy as np

from support.simple_plant import SimplePlant

DT_S = 1.0e-3
STEPS = 900


def _demand(t_s: float):
    q = np.zeros(6)
    v = np.zeros(6)
    a = np.zeros(6)
    w = 2.0 * math.pi * 1.0
    q[3] = 0.1 * math.sin(w * t_s)
    v[3] = 0.1 * w * math.cos(w * t_s)
    a[3] = -0.1 * w * w * math.sin(w * t_s)
    q[2] = 0.05 * (1.0 - math.cos(w * t_s))
    v[2] = 0.05 * w * math.sin(w * t_s)
    a[2] = 0.05 * w * w * math.cos(w * t_s)
    return q, v, a


def run(platform, params, controller_cls, config_cls, demand_cls, legs_cls,
        steps: int = STEPS) -> Dict[str, np.ndarray]:
    """Records of every step: the command fields as arrays, the events as one string."""
    ctrl = controller_cls(platform, config_cls.from_params(
        params, feedforward_model='enhanced', coupling_compensation=True,
        legstate_timeout_s=0.01))
    plant = SimplePlant(platform)
    rec: Dict[str, List] = {}
    events: List[str] = []
    t_s = 0.0
    schedule: Dict[int, Callable[[], None]] = {
        100: lambda: ctrl.reconfigure(feedforward_model='rigid'),
        200: lambda: ctrl.reconfigure(compensation_dofs='all', kp_a_per_m=1200.0),
        260: lambda: ctrl.reconfigure(feedforward_model='exact'),
        275: lambda: ctrl.reconfigure(feedforward_model='enhanced'),
        300: lambda: ctrl.reconfigure(coupling_compensation=False),
        400: lambda: ctrl.reconfigure(coupling_compensation=True, compensation_dofs='undemanded'),
        450: lambda: ctrl.reconfigure(demand_condition_limit=2.5),
        500: lambda: ctrl.reconfigure(demand_condition_limit=100.0, feedforward_model='none'),
        550: lambda: ctrl.reconfigure(feedforward_model='enhanced', stale_action='zero'),
        700: lambda: ctrl.reconfigure(integral_limit_a=0.5, stale_action='feedforward'),
    }
    for k in range(steps):
        if k in schedule:
            schedule[k]()
        t_s = (k - 820) * DT_S + 0.3 if k >= 820 else k * DT_S     # time goes back at 820
        q, v, a = _demand(t_s)
        demand = demand_cls(q, v, a)
        if 150 <= k < 160:
            demand = demand_cls(q + np.array([0, 0, 0.6, 0, 0, 0]), v, a)   # beyond the stroke
        elif k == 170:
            demand = demand_cls(np.array([0.0, math.nan, 0, 0, 0, 0]), v, a)
        elif k == 171:
            demand = demand_cls(np.zeros(5))
        elif 180 <= k < 185:
            demand = None
        elif 600 <= k < 640:
            demand = demand_cls(q + np.array([0, 0, 0.25, 0, 0, 0]), v, a)  # saturating step
        length, rate, force = plant.legs()
        legs = legs_cls(length, rate, force)
        if 320 <= k < 340:
            legs = None                                  # stale after 10 ms
        elif k == 345:
            legs = legs_cls(np.full(6, math.nan), rate, force)
        elif k == 346:
            legs = legs_cls(np.zeros(4), rate, force)
        elif 350 <= k < 353:                             # not assemblable: FK fails
            legs = legs_cls(length + np.array([1.5, 0, 0, 0, 0, 0]), rate, force)
        elif 560 <= k < 580:
            legs = None                                  # stale with stale_action 'zero'
        cmd = ctrl.step(t_s, demand, legs)
        plant.step(cmd.total_a, DT_S)
        est = cmd.pose_estimate
        for name, value in (
                ('total_a', cmd.total_a), ('feedforward_a', cmd.feedforward_a),
                ('feedback_a', cmd.feedback_a), ('saturated', cmd.saturated),
                ('demanded_length_m', cmd.demanded_length_m),
                ('demanded_velocity_m_s', cmd.demanded_velocity_m_s),
                ('demanded_force_n', cmd.demanded_force_n),
                ('length_correction_m', cmd.length_correction_m),
                ('pose_correction', cmd.pose_correction),
                ('compensated_dofs', cmd.compensated_dofs), ('demand_pose', cmd.demand.pose),
                ('demand_twist', cmd.demand.twist), ('demand_accel', cmd.demand.accel),
                ('pid_integral_a', cmd.pid_integral_a), ('estimate_pose', est.pose),
                ('scalars', [cmd.demand_valid, cmd.legs_fresh, est.converged, est.iterations,
                             est.residual_m, est.jacobian_condition, est.valid,
                             cmd.saturation_events, cmd.rejected_demands])):
            rec.setdefault(name, []).append(np.asarray(value, dtype=float))
        events.append(' | '.join(cmd.events))
    out = {k: np.array(v) for k, v in rec.items()}
    out['events'] = np.array(events)
    return out


def main() -> int:
    """``python -m support.closed_loop_scenario out.npz (from test/)``: run with the installed controller."""
    from stewart_control.controller import Controller, ControllerConfig, Demand, LegMeasurement
    from stewart_model import default_params, build_platform
    params = default_params()
    records = run(build_platform(params), params, Controller, ControllerConfig, Demand,
                  LegMeasurement)
    np.savez(sys.argv[1], **records)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
