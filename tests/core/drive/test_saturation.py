"""The saturated simulation against a reference written here, independently of core.drive.simulate.

The reference model, from the equations (states w_m, w_l, theta, tau, xi and, for the
m-IPD, the controller output u itself, Td u' = -u + Ki xi - Kp w_m - Kd w_m'):
    Jm w_m' = tau - T_s,   Jl w_l' = T_s - bl w_l - T_L,   theta' = w_m - w_l,
    T_s = Ks theta + cs (w_m - w_l),   T_lag tau' = sat(u) - tau   (the limit on the command),
and for the PI baseline u = kt r - kp w_m + ki xi. The integrator xi' = r - w_m, except:
  * back-calculation: xi' = r - w_m + (sat(u) - u)/(ki T_t) while saturated, T_t = kt/ki;
  * clamp: xi' = 0 while saturated with sign(r - w_m) = sign(u); where neither 0 nor
    r - w_m keeps u on the limit, u slides on it with the rate that holds it there:
    PI: u' = -kp w_m' + ki xi' = 0, so xi' = kp w_m'/ki;
    m-IPD: Td u' = 0 held, so Ki xi' = Kp w_m' + Kd w_m'' (w_m'' from the mechanics).
    The m-IPD reaches the slide through switchings of shrinking length (u' halves its
    distance to 0 at each); the reference resolves them one by one until |u'| is below
    1e-8 of Kp w_m', then slides.
solve_ivp (DOP853, rtol 1e-12) stops at each switching event (terminal events) and
restarts in the next mode; the mode logic is written here as a plain state machine.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_response import sampled_step_metrics
from cdm_cli.core.drive.baseline import pi_controller
from cdm_cli.core.drive.simulate import Scenario, default_step, simulate
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd

JM, JL, KS = 4.016e-3, 2.4e-3, 39.2
GAINS = design_mipd(TwoMassPlant(JM, JL, KS)).physical_gains
PLANT = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4)


class Reference:
    """The drive with lag, limit and controller as a hybrid ODE (module docstring)."""

    def __init__(self, plant, kind, anti_windup, R, limit, alpha=30.0):
        self.p, self.kind, self.aw, self.R, self.L = plant, kind, anti_windup, R, limit
        J = plant.Jm + plant.Jl
        self.kp, self.ki, self.kt = 2 * alpha * J, alpha**2 * J, alpha * J  # the PI baseline

    def mech(self, x, command):
        p = self.p
        wm, wl, th, tau = x[:4]
        Ts = p.Ks * th + p.cs * (wm - wl)
        return np.array([(tau - Ts) / p.Jm, (Ts - p.bl * wl) / p.Jl, wm - wl, (command - tau) / p.torque_lag_s])

    def u(self, x):
        return x[5] if self.kind == "mipd" else self.kt * self.R - self.kp * x[0] + self.ki * x[4]

    def slide_rate(self, x, side):
        """xi' that holds u on side * L."""
        dm = self.mech(x, side * self.L)
        if self.kind == "pi":
            return self.kp * dm[0] / self.ki
        p = self.p
        dTs = p.Ks * dm[2] + p.cs * (dm[0] - dm[1])
        wm2 = (dm[3] - dTs) / p.Jm
        return (GAINS.Kp * dm[0] + GAINS.Kd * wm2) / GAINS.Ki

    def rhs(self, mode, x):
        side, integ = mode
        u = self.u(x)
        command = u if side == 0 else side * self.L
        dm = self.mech(x, command)
        e = self.R - x[0]
        dxi = {"on": e, "frozen": 0.0, "track": e + (command - u) / self.kt}.get(integ)
        if integ == "slide":
            dxi = self.slide_rate(x, side)
        out = np.concatenate((dm, [dxi]))
        if self.kind == "mipd":
            du = 0.0 if integ == "slide" else (-u + GAINS.Ki * x[4] - GAINS.Kp * x[0] - GAINS.Kd * dm[0]) / GAINS.Td
            out = np.append(out, du)
        return out

    def guards(self, mode):
        side, integ = mode
        L, R = self.L, self.R
        if side == 0:
            return [lambda t, x: L - self.u(x), lambda t, x: L + self.u(x)]
        if integ == "slide":
            return [
                lambda t, x: side * self.slide_rate(x, side),
                lambda t, x: side * (R - x[0] - self.slide_rate(x, side)),
            ]
        out = [lambda t, x: side * self.u(x) - L]
        if self.aw == "clamp":
            out.append((lambda t, x: side * (R - x[0])) if integ == "frozen" else (lambda t, x: -side * (R - x[0])))
        return out

    def next_mode(self, mode, which, x):
        side, integ = mode
        e = self.R - x[0]
        if side == 0:
            side = 1 if which == 0 else -1
            if self.aw != "clamp":
                return side, ("track" if self.aw == "back-calculation" else "on")
            if side * e <= 0:
                return side, "on"
            return self.frozen_or_slide(side, x)
        if integ == "slide":
            return (side, "frozen") if which == 0 else (0, "on")
        if which == 1:  # the sign of e changed
            return (side, "on") if integ == "frozen" else self.frozen_or_slide(side, x)
        if integ == "frozen" and self.slides(side, x):
            return side, "slide"
        return 0, "on"

    @staticmethod
    def after(guard, start):
        """The guard as a terminal event that ignores its own zero at the segment's start (the
        switch just made; within 1e-12 s, far below the step)."""

        def event(t, x):
            value = guard(t, x)
            return abs(value) + 1e-300 if t - start < 1e-12 else value

        event.terminal, event.direction = True, -1
        return event

    def put_on_limit(self, x, side):
        """Set u = side * L exactly where an event found it there to rounding: u is a state of
        the m-IPD; for the PI xi is moved by the rounding of the event's u."""
        if self.kind == "mipd":
            x[5] = side * self.L
        else:
            x[4] = (side * self.L - self.kt * self.R + self.kp * x[0]) / self.ki

    def frozen_or_slide(self, side, x):
        if self.kind == "pi" and side * (-self.kp * self.mech(x, side * self.L)[0]) < 0:
            return side, "slide"
        return side, "frozen"

    def slides(self, side, x):
        """Back on the limit from the frozen mode: does the linear mode push u out again?"""
        if self.kind == "pi":
            return side * (-self.kp * self.mech(x, side * self.L)[0] + self.ki * (self.R - x[0])) > 0
        rate = self.rhs((side, "frozen"), x)[5]
        return abs(rate) <= 1e-8 * abs(GAINS.Kp * self.mech(x, side * self.L)[0])

    def run(self, t_end):
        n = 6 if self.kind == "mipd" else 5
        x, t, mode, pieces = np.zeros(n), 0.0, None, []
        mode = (0, "on")
        if abs(self.u(x)) > self.L:
            mode = self.next_mode(mode, 0 if self.u(x) > 0 else 1, x)
        while t < t_end:
            events = [self.after(g, t) for g in self.guards(mode)]
            sol = solve_ivp(
                lambda s, y, mode=mode: self.rhs(mode, y),
                (t, t_end),
                x,
                method="DOP853",
                rtol=1e-12,
                atol=1e-12,
                dense_output=True,
                events=events,
            )
            pieces.append((t, sol.t[-1], sol.sol))
            x, t = sol.y[:, -1].copy(), sol.t[-1]
            if sol.status == 1:
                which = next(i for i, te in enumerate(sol.t_events) if te.size)
                if mode[1] != "slide" and (mode[0] == 0 or which == 0):  # put u on the limit it reached
                    self.put_on_limit(x, 1 if (mode[0] == 0 and which == 0) or mode[0] == 1 else -1)
                mode = self.next_mode(mode, which, x)
            assert len(pieces) < 5000, "the reference does not leave the switching"
        return pieces, len(pieces) - 1


def sample(pieces, t, index):
    out = np.empty(t.size)
    for i, s in enumerate(t):
        for a, b, sol in pieces:
            if a <= s <= b:
                out[i] = sol(s)[index]
                break
    return out


def crossing(pieces, level, index=1):
    for a, b, sol in pieces:
        if sol(b)[index] >= level:
            return brentq(lambda s, sol=sol: sol(s)[index] - level, a, b, xtol=1e-15)
    return math.nan


CASES = [
    ("mipd", "none", SpeedController.from_gains(GAINS)),
    ("pi", "back-calculation", pi_controller(PLANT, 30.0)),
    ("pi", "clamp", pi_controller(PLANT, 30.0)),
    ("pi", "none", pi_controller(PLANT, 30.0)),
]


@pytest.mark.parametrize("kind, anti_windup, ctrl", CASES, ids=[f"{k}-{a}" for k, a, _ in CASES])
def test_saturated_run_against_the_switching_reference(kind, anti_windup, ctrl):
    """At the default step the samples agree to 1e-8 of R and the 10-90 % rise and 2 % settling
    times to 1e-5 relative (the reference's crossings by brentq on its dense output)."""
    R, limit, t_end = 100.0, 2.0, 1.2
    h = default_step(PLANT)
    trace = simulate(PLANT, ctrl, Scenario(reference=R, torque_max=limit, anti_windup=anti_windup), t_end, step=h)
    pieces, switchings = Reference(PLANT, kind, anti_windup, R, limit).run(trace.t[-1])
    assert switchings >= 1 and trace.saturated.any()
    every = 7
    exact = sample(pieces, trace.t[::every], 1)
    np.testing.assert_allclose(trace.load_speed[::every], exact, rtol=0, atol=1e-8 * R)
    torque = sample(pieces, trace.t[::every], 3)
    # the PI's u = kt r - kp w_m + ki xi cancels terms of some 40 N m after the windup: 1e-6 of the limit
    np.testing.assert_allclose(trace.motor_torque[::every], torque, rtol=0, atol=1e-6 * limit)
    assert np.max(np.abs(trace.motor_torque)) <= limit * (1 + 1e-12)
    m = sampled_step_metrics(trace.t, trace.load_speed, R)
    rise = crossing(pieces, 0.9 * R) - crossing(pieces, 0.1 * R)
    assert m.rise_time_s == pytest.approx(rise, rel=1e-5)
    fine = np.linspace(0.0, trace.t[-1], 60_001)
    error = np.abs(sample(pieces, fine, 1) / R - 1.0)
    last = np.nonzero(error > 0.02)[0][-1]
    if last + 1 < fine.size:
        a, b = fine[last], fine[last + 1]
        settle = brentq(lambda s: abs(sample(pieces, np.array([s]), 1)[0] / R - 1.0) - 0.02, a, b, xtol=1e-15)
        assert m.settling_time_s == pytest.approx(settle, rel=1e-5)
    else:
        assert m.settling_time_s == math.inf


def test_mipd_clamp_converges_in_the_step():
    """The m-IPD with clamping reaches its slide on the limit through switchings of shrinking
    length (module docstring); the reference above does not resolve them, so here the runs at
    the default step and at an eighth of it agree: samples to 3e-6 of R (the slide is taken
    where the switchings would end within h/8), metrics to 1e-5."""
    R, limit = 100.0, 2.0
    h = default_step(PLANT)
    ctrl = SpeedController.from_gains(GAINS)
    runs = [simulate(PLANT, ctrl, Scenario(reference=R, torque_max=limit), 8000 * h, step=step) for step in (h, h / 8)]
    coarse, fine = runs
    assert coarse.events > 2 and coarse.saturated.any()
    np.testing.assert_allclose(coarse.load_speed, fine.load_speed[::8], rtol=0, atol=3e-6 * R)
    a, b = (sampled_step_metrics(r.t, r.load_speed, R) for r in runs)
    assert a.rise_time_s == pytest.approx(b.rise_time_s, rel=1e-5)
    assert a.settling_time_s == pytest.approx(b.settling_time_s, rel=1e-5)
    assert np.max(np.abs(coarse.motor_torque)) <= limit * (1 + 1e-12)


def test_the_limit_is_on_the_command_before_the_lag():
    """Without anti-windup, from rest, the command jumps over the limit; the lag's output then
    rises as limit (1 - e^(-t/T)) exactly while saturated (closed form of T tau' = L - tau)."""
    ctrl = SpeedController(ki=1.0, kp=10.0, kr=10.0)  # u(0) = kr r = 1000 N m
    trace = simulate(PLANT, ctrl, Scenario(reference=100.0, torque_max=2.0, anti_windup="none"), 0.002, step=1e-5)
    t = trace.t[trace.saturated]
    t = t[t < 0.001]
    np.testing.assert_allclose(
        trace.motor_torque[: t.size], 2.0 * (1 - np.exp(-t / PLANT.torque_lag_s)), rtol=0, atol=1e-12
    )


def test_streamed_json_and_csv_are_the_whole_text():
    """The JSON streamed a block at a time is byte for byte to_json of the whole report, and the
    CSV has one row per sample with the trace's values (repr of the doubles)."""
    import cdm_cli.report.drive as drive_report
    from cdm_cli.api import simulate as simulate_api
    from cdm_cli.report.encode import to_json

    spec = "specs/measured-drive.yaml"
    report = simulate_api(spec, reference=100.0, baseline="pi", alpha=50.0, duration=0.5)
    old = drive_report._TRACE_ROWS
    drive_report._TRACE_ROWS = 1000  # several blocks, one of them short
    try:
        streamed = "".join(report.json_blocks())
        csv_text = "".join(report.csv_blocks())
    finally:
        drive_report._TRACE_ROWS = old
    assert streamed == to_json(report.to_dict())
    lines = csv_text.splitlines()
    assert len(lines) == 1 + report.run.trace.t.size
    assert [float(v) for v in lines[-1].split(",")[:3]] == [
        report.run.trace.t[-1],
        100.0,
        report.run.trace.motor_speed[-1],
    ]


def test_out_of_memory_is_exit_3_naming_the_limit(tmp_path):
    """Under an address-space cap of 100 MB above what the process holds, a 5,000,000-sample
    run cannot allocate its trace: exit 3, and the message names the sample limit."""
    import subprocess
    import sys

    script = (
        "import resource, sys\n"
        "from cdm_cli.cli import app\n"
        "import cdm_cli.api, cdm_cli.core.drive.simulate, cdm_cli.core.drive.as_built_response, numpy, scipy.linalg\n"
        "size = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmSize')][0] * 1024\n"
        "resource.setrlimit(resource.RLIMIT_AS, (size + 100 * 2**20, resource.RLIM_INFINITY))\n"
        "sys.argv = ['cdm', 'simulate', 'specs/measured-drive.yaml', '--step', '5e-5', '--duration', '249.99',\n"
        "            '--no-limit', '-f', 'json', '-o', sys.argv[1]]\n"
        "app()\n"
    )
    out = tmp_path / "sim.json"
    done = subprocess.run(
        [sys.executable, "-c", script, str(out)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "PYTHONPATH": "."},
    )
    assert done.returncode == 3, done.stderr
    assert "5000000" in done.stderr and "memory" in done.stderr
    assert not out.exists()
