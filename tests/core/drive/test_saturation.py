"""The saturated simulation against a reference written here, independently of core.drive.simulate.

The reference model, from the equations (states w_m, w_l, theta, tau, xi and, for the
m-IPD, the controller output u itself, Td u' = -u + Ki xi - Kp y - Kd y'), with the
measured speed y = w_m, or y(t) = w_m(t - T_m) with a measurement delay:
    Jm w_m' = tau - T_s,   Jl w_l' = T_s - bl w_l - T_L,   theta' = w_m - w_l,
    T_s = Ks theta + cs (w_m - w_l),   T_lag tau' = sat(u) - tau   (the limit on the command),
and for the PI baseline u = kt r - kp y + ki xi. The integrator xi' = r - y, except:
  * back-calculation: xi' = r - y + (sat(u) - u)/(ki T_t) while saturated, ki T_t = kt for
    the PI (T_t = kt/ki) and Kp for the m-IPD (T_t = Kp/Ki);
  * clamp: xi' = 0 while saturated with sign(r - y) = sign(u); where neither 0 nor
    r - y keeps u on the limit, u slides on it with the rate that holds it there:
    PI: u' = -kp y' + ki xi' = 0, so xi' = kp y'/ki;
    m-IPD: Td u' = 0 held, so Ki xi' = Kp y' + Kd y'' (y'' from the mechanics).
    The m-IPD reaches the slide through ever shorter cycles off and on the limit (the
    integrator running, then frozen); the reference resolves them one by one until a cycle
    lasts less than CYCLE = 3 us, then sets u' = 0 by xi and slides. With the delay, 1 us
    and 0.3 us instead changed the largest difference of the simulation from it by 5e-9 of
    R = 50 rad/s (and took 54 s and 105 s).
solve_ivp (DOP853, rtol 1e-12) stops at each switching event (terminal events) and
restarts in the next mode; the mode logic is written here as a plain state machine.
With the delay (DelayedReference) it runs by the method of steps.
"""

import bisect
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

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

    CYCLE = 3e-6  # s: the m-IPD slides once a cycle off and on the limit is shorter (module docstring)

    def __init__(self, plant, kind, anti_windup, R, limit, alpha=30.0, load=(0.0, math.inf)):
        self.p, self.kind, self.aw, self.R, self.L = plant, kind, anti_windup, R, limit
        self.load_torque, self.load_at = load
        J = plant.Jm + plant.Jl
        self.kp, self.ki, self.kt = 2 * alpha * J, alpha**2 * J, alpha * J  # the PI baseline
        self.pieces, self.load = [], 0.0

    def mech(self, t, x, command):
        """The mechanics and the lag; the load torque is the segment's (t None) or the one at t."""
        p = self.p
        wm, wl, th, tau = x[:4]
        Ts = p.Ks * th + p.cs * (wm - wl)
        TL = self.load if t is None else (self.load_torque if t > self.load_at else 0.0)
        return np.array([(tau - Ts) / p.Jm, (Ts - p.bl * wl - TL) / p.Jl, wm - wl, (command - tau) / p.torque_lag_s])

    def motor_accelerations(self, t, x, command):
        """w_m' and w_m'' from the mechanics (T_s' = Ks theta' + cs (w_m' - w_l'))."""
        p, dm = self.p, self.mech(t, x, command)
        dTs = p.Ks * dm[2] + p.cs * (dm[0] - dm[1])
        return dm[0], (dm[3] - dTs) / p.Jm

    def measured(self, t, x, command):
        """y, y', y'' of the measured speed: w_m itself without a delay."""
        return (x[0], *self.motor_accelerations(None, x, command))

    def u(self, t, x):
        if self.kind == "mipd":
            return x[5]
        return self.kt * self.R - self.kp * self.measured(t, x, 0.0)[0] + self.ki * x[4]

    def slide_rate(self, t, x, side):
        """xi' that holds u on side * L."""
        _, dy, ddy = self.measured(t, x, side * self.L)
        if self.kind == "pi":
            return self.kp * dy / self.ki
        return (GAINS.Kp * dy + GAINS.Kd * ddy) / GAINS.Ki

    def rhs(self, mode, t, x):
        side, integ = mode
        u = self.u(t, x)
        command = u if side == 0 else side * self.L
        dm = self.mech(None, x, command)
        y, dy, _ = self.measured(t, x, command)
        e = self.R - y
        # back-calculation: ki T_t = kt for the PI, Kp for the m-IPD (T_t = Kp/Ki, its integral time)
        tracking = self.kt if self.kind == "pi" else GAINS.Kp
        dxi = {"on": e, "frozen": 0.0, "track": e + (command - u) / tracking}.get(integ)
        if integ == "slide":
            dxi = self.slide_rate(t, x, side)
        if self.kind != "mipd":
            return np.array([*dm, dxi])
        du = 0.0 if integ == "slide" else (-u + GAINS.Ki * x[4] - GAINS.Kp * y - GAINS.Kd * dy) / GAINS.Td
        return np.array([*dm, dxi, du])

    def error(self, t, x):
        return self.R - self.measured(t, x, 0.0)[0]

    def guards(self, mode):
        side, integ = mode
        L = self.L
        if side == 0:
            return [lambda t, x: L - self.u(t, x), lambda t, x: L + self.u(t, x)]
        if integ == "slide":
            return [
                lambda t, x: side * self.slide_rate(t, x, side),
                lambda t, x: side * (self.error(t, x) - self.slide_rate(t, x, side)),
            ]
        out = [lambda t, x: side * self.u(t, x) - L]
        if self.aw == "clamp":
            if integ == "frozen":
                out.append(lambda t, x: side * self.error(t, x))
            else:
                out.append(lambda t, x: -side * self.error(t, x))
        return out

    def next_mode(self, mode, which, t, x):
        side, integ = mode
        e = self.error(t, x)
        if side == 0:
            side = 1 if which == 0 else -1
            if self.aw != "clamp":
                return side, ("track" if self.aw == "back-calculation" else "on")
            if side * e <= 0:
                return side, "on"
            return self.frozen_or_slide(side, t, x)
        if integ == "slide":
            return (side, "frozen") if which == 0 else (0, "on")
        if which == 1:  # the sign of e changed
            return (side, "on") if integ == "frozen" else self.frozen_or_slide(side, t, x)
        if integ == "frozen" and self.slides(side, t, x):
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

    def put_on_limit(self, t, x, side):
        """Set u = side * L exactly where an event found it there to rounding: u is a state of
        the m-IPD; for the PI xi is moved by the rounding of the event's u."""
        if self.kind == "mipd":
            x[5] = side * self.L
        else:
            x[4] = (side * self.L - self.kt * self.R + self.kp * self.measured(t, x, 0.0)[0]) / self.ki

    def frozen_or_slide(self, side, t, x):
        if self.kind == "pi" and side * (-self.kp * self.measured(t, x, side * self.L)[1]) < 0:
            return side, "slide"
        return side, "frozen"

    def slides(self, side, t, x):
        """Back on the limit from the frozen mode: does the linear mode push u out again?"""
        _, dy, _ = self.measured(t, x, side * self.L)
        if self.kind == "pi":
            return side * (-self.kp * dy + self.ki * self.error(t, x)) > 0
        if len(self.pieces) < 2 or t - self.pieces[-2][0] > self.CYCLE:
            return False
        x[4] = (x[5] + GAINS.Kp * self.measured(t, x, 0.0)[0] + GAINS.Kd * dy) / GAINS.Ki  # u' = 0
        return True

    def breaks(self, t, t_end):
        """Where the next segment must end at the latest (the load step)."""
        return self.load_at if t < self.load_at < t_end else t_end

    def run(self, t_end):
        n = 6 if self.kind == "mipd" else 5
        x, t, mode = np.zeros(n), 0.0, (0, "on")
        if abs(self.u(t, x)) > self.L:
            mode = self.next_mode(mode, 0 if self.u(t, x) > 0 else 1, t, x)
        while t < t_end:
            stop = self.breaks(t, t_end)
            self.load = self.load_torque if t >= self.load_at else 0.0
            events = [self.after(g, t) for g in self.guards(mode)]
            sol = solve_ivp(
                lambda s, y, mode=mode: self.rhs(mode, s, y),
                (t, stop),
                x,
                method="DOP853",
                rtol=1e-12,
                atol=1e-12,
                dense_output=True,
                events=events,
            )
            self.pieces.append((t, sol.t[-1], sol.sol))
            self.record(sol.sol)
            x, t = sol.y[:, -1].copy(), sol.t[-1]
            if sol.status == 1:
                which = next(i for i, te in enumerate(sol.t_events) if te.size)
                if mode[1] != "slide" and (mode[0] == 0 or which == 0):  # put u on the limit it reached
                    self.put_on_limit(t, x, 1 if (mode[0] == 0 and which == 0) or mode[0] == 1 else -1)
                mode = self.next_mode(mode, which, t, x)
                self.switched(t)
            assert len(self.pieces) < 50_000, "the reference does not leave the switching"
        return self.pieces, len(self.pieces) - 1

    def switched(self, t):
        pass

    def record(self, sol):
        pass


class DelayedReference(Reference):
    """The same loop with the measurement y(t) = w_m(t - T_m), by the method of steps: segments
    of at most T_m, so that y is read off segments already solved (0 before t = T_m). Each
    DOP853 step's dense output is a polynomial of degree 7, so y, y' and y'' (from the
    mechanics, with the realized command sat(u) for the lag) are polynomials of degree 7 over
    it too: they are fitted through 8 points of it once, exact to rounding, and read by Horner.
    Segments also end T_m after each switching, where y's derivatives jump, and at the load step."""

    NODES = 0.5 - 0.5 * np.cos(np.pi * (np.arange(8) + 0.5) / 8)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.T = self.p.delay_s
        self.kinks, self.steps, self.step_starts, self.last = [], [], [], (None, None)
        self.fit = np.linalg.inv(np.vander(self.NODES, 8, increasing=True))

    def history(self, s):
        if s <= 0:
            return 0.0, 0.0, 0.0
        if self.kind == "pi":
            return (*self._horner(s, 2), math.nan)
        return self._horner(s, 3)

    def _horner(self, s, count):
        k = bisect.bisect_right(self.step_starts, s) - 1
        start, width, rows = self.steps[k]
        assert s <= start + width * (1 + 1e-12), "the delayed speed is read from a segment not yet solved"
        tau = (s - start) / width
        out = []
        for row in rows[:count]:
            value = 0.0
            for c in row:
                value = value * tau + c
            out.append(value)
        return tuple(out)

    def record(self, sol):
        p = self.p
        for step in sol.interpolants:
            width = step.t - step.t_old
            if width <= 0:
                continue
            x = step(step.t_old + self.NODES * width)
            Ts = p.Ks * x[2] + p.cs * (x[0] - x[1])
            dwm, dwl = (x[3] - Ts) / p.Jm, (Ts - p.bl * x[1] - self.load) / p.Jl
            if self.kind == "mipd":
                dtau = (np.clip(x[5], -self.L, self.L) - x[3]) / p.torque_lag_s
                ddwm = (dtau - p.Ks * (x[0] - x[1]) - p.cs * (dwm - dwl)) / p.Jm
                rows = self.fit @ np.array([x[0], dwm, ddwm]).T
            else:  # the PI's slide reads y' only
                rows = self.fit @ np.array([x[0], dwm]).T
            self.steps.append((step.t_old, width, rows.T[:, ::-1].tolist()))
            self.step_starts.append(step.t_old)

    def measured(self, t, x, command):
        if t != self.last[0]:  # rhs, u and the guards read y at the same t several times
            self.last = (t, self.history(t - self.T))
        return self.last[1]

    def breaks(self, t, t_end):
        ends = [t_end, t + self.T, super().breaks(t, t_end)]
        ends += [k for k in (self.T, 2 * self.T, 3 * self.T, *self.kinks) if k > t + 1e-15]
        return min(ends)

    def switched(self, t):
        self.kinks.append(t + self.T)


def sample(pieces, t, index):
    """The reference at the instants t (ascending), each from the segment that holds it."""
    starts = np.array([a for a, _, _ in pieces])
    which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)
    out = np.empty(t.size)
    # t ascending: each segment's instants are one run of t, read as a slice
    runs = [0, *(np.flatnonzero(np.diff(which)) + 1), t.size]
    for a, b in zip(runs[:-1], runs[1:]):
        out[a:b] = pieces[which[a]][2](t[a:b])[index]
    return out


def crossing(pieces, level, index=1):
    for a, b, sol in pieces:
        if sol(b)[index] >= level:
            return brentq(lambda s, sol=sol: sol(s)[index] - level, a, b, xtol=1e-15)
    return math.nan


CASES = [
    ("mipd", "none", SpeedController.from_gains(GAINS)),
    ("mipd", "clamp", SpeedController.from_gains(GAINS)),
    ("pi", "back-calculation", pi_controller(PLANT, 30.0)),
    ("pi", "clamp", pi_controller(PLANT, 30.0)),
    ("pi", "none", pi_controller(PLANT, 30.0)),
]


@pytest.mark.parametrize("kind, anti_windup, ctrl", CASES, ids=[f"{k}-{a}" for k, a, _ in CASES])
def test_saturated_run_against_the_switching_reference(kind, anti_windup, ctrl):
    """At the default step the samples agree to 1e-8 of R (1e-7 for the m-IPD with clamping) and
    the 10-90 % rise and 2 % settling times to 1e-5 relative (the reference's crossings by
    brentq on its dense output)."""
    R, limit, t_end = 100.0, 2.0, 1.2
    h = default_step(PLANT)
    trace = simulate(PLANT, ctrl, Scenario(reference=R, torque_max=limit, anti_windup=anti_windup), t_end, step=h)
    pieces, switchings = Reference(PLANT, kind, anti_windup, R, limit).run(trace.t[-1])
    assert switchings >= 1 and trace.saturated.any()
    every = 7
    exact = sample(pieces, trace.t[::every], 1)
    # the m-IPD's entry onto its slide is second order in h (test_delayed_saturated_figures...):
    # simulate slides once its cycles off and on the limit would end within h/8, the reference
    # at 3 us, and the lag's output differs by up to 7e-6 N m while they chatter there
    sliding = (kind, anti_windup) == ("mipd", "clamp")
    np.testing.assert_allclose(trace.load_speed[::every], exact, rtol=0, atol=(1e-7 if sliding else 1e-8) * R)
    torque = sample(pieces, trace.t[::every], 3)
    # the PI's u = kt r - kp w_m + ki xi cancels terms of some 40 N m after the windup: 1e-6 of the limit
    np.testing.assert_allclose(trace.motor_torque[::every], torque, rtol=0, atol=(1e-5 if sliding else 1e-6) * limit)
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
    """The m-IPD with clamping reaches its slide on the limit through ever shorter cycles off and
    on it (module docstring), which simulate and the reference cut short by different rules;
    besides the reference, the runs at the default step and at an eighth of it agree: samples
    to 3e-6 of R (the slide is taken where the cycles would end within h/8), metrics to 1e-5."""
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


def exact_figures(pieces, index, R, t_load, t_end):
    """Rise 10-90 %, 2 % settling and overshoot before the load step, and the load step's peak
    deviation and 2 % recovery, of the reference's dense output: the crossings by brentq, the
    peaks by a bounded minimization about the largest of 20,001 points (the definitions of
    core.drive.as_built_response: the recovery band is 2 % of the peak deviation)."""

    def value(s):
        return float(sample(pieces, np.array([s]), index)[0])

    def peak(lo, hi, f):
        grid = np.linspace(lo, hi, 20_001)
        on_grid = f(sample(pieces, grid, index))
        k = int(np.argmax(on_grid))
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        best = minimize_scalar(lambda s: -f(value(s)), bounds=(a, b), method="bounded", options={"xatol": 1e-13})
        return max(f(value(float(best.x))), float(on_grid[k]))

    def last_exit(lo, hi, excess):
        grid = np.linspace(lo, hi, 20_001)
        outside = np.nonzero(excess(sample(pieces, grid, index)) > 0)[0]
        k = int(outside[-1])
        if k + 1 == grid.size:
            return math.inf  # still outside at the end, as the sampled figure says then
        return brentq(lambda s: excess(value(s)), grid[k], grid[k + 1], xtol=1e-15)

    rise = crossing(pieces, 0.9 * R, index) - crossing(pieces, 0.1 * R, index)
    settling = last_exit(0.0, t_load, lambda y: np.abs(y / R - 1.0) - 0.02)
    overshoot = 100 * max(peak(0.0, t_load, lambda y: y / R) - 1.0, 0.0)
    deviation = peak(t_load, t_end, lambda y: np.abs(y - R))
    recovery = last_exit(t_load, t_end, lambda y: np.abs(y - R) - 0.02 * deviation) - t_load
    return rise, settling, overshoot, deviation, recovery


DELAYED = dataclasses.replace(PLANT, delay_s=5e-4)
DELAYED_CASES = [
    ("mipd", "back-calculation"),
    ("mipd", "none"),
    ("mipd", "clamp"),
    ("pi", "back-calculation"),
    ("pi", "clamp"),
]


@pytest.mark.parametrize("kind, anti_windup", DELAYED_CASES, ids=[f"{k}-{a}" for k, a in DELAYED_CASES])
def test_delayed_saturated_figures_against_the_method_of_steps(kind, anti_windup):
    """With a 0.5 ms measurement delay and the lag, at the default step: the figures `cdm
    simulate` reports (run_metrics) agree with those of the DelayedReference to 1e-5 relative,
    for the load and the motor speed; the samples to 1e-8 of R (1e-7 for the m-IPD with
    clamping); the IAE to 1e-7 against the trapezoid of the reference on the same grid (the
    same quadrature: the simulation alone)."""
    from cdm_cli.core.drive.as_built_response import run_metrics

    R, limit, load, t_end = 50.0, 2.0, 0.5, 0.6
    ctrl = SpeedController.from_gains(GAINS) if kind == "mipd" else pi_controller(PLANT, 30.0)
    scenario = Scenario(R, load, 0.35, limit, anti_windup)
    trace = simulate(DELAYED, ctrl, scenario, t_end)
    assert trace.step_s == default_step(DELAYED) and trace.saturated.any()
    pieces, switchings = DelayedReference(DELAYED, kind, anti_windup, R, limit, load=(load, trace.load_at_s)).run(
        trace.t[-1]
    )
    metrics = run_metrics(trace, scenario)
    # the m-IPD's entry onto the slide (simulate takes it once the cycles would end within h/8)
    # is second order in h: 3.4e-6, 8e-7 and 1.7e-7 rad/s at h, h/2 and h/4
    samples = 1e-7 if (kind, anti_windup) == ("mipd", "clamp") else 1e-8
    for key, index, speed in (("load", 1, trace.load_speed), ("drive", 0, trace.motor_speed)):
        np.testing.assert_allclose(speed, sample(pieces, trace.t, index), rtol=0, atol=samples * R)
        rise, settling, overshoot, deviation, recovery = exact_figures(pieces, index, R, trace.load_at_s, trace.t[-1])
        step, disturbance = getattr(metrics, key), metrics.disturbance[key]
        assert step.rise_time_s == pytest.approx(rise, rel=1e-5)
        assert step.settling_time_s == pytest.approx(settling, rel=1e-5)
        assert step.overshoot_pct == pytest.approx(overshoot, rel=1e-5, abs=1e-5)
        assert disturbance.peak_deviation == pytest.approx(deviation, rel=1e-5)
        assert disturbance.recovery_time_s == pytest.approx(recovery, rel=1e-5)
        after = trace.t >= trace.load_at_s
        exact = np.abs(sample(pieces, trace.t[after], index) - R)
        assert disturbance.iae == pytest.approx(np.trapezoid(exact, trace.t[after]), rel=1e-7)


@pytest.mark.parametrize("kind, anti_windup", [("mipd", "clamp"), ("pi", "back-calculation"), ("mipd", None)])
def test_a_long_delay_is_held_outside_the_state(monkeypatch, kind, anti_windup):
    """Beyond _WINDOW_MAX steps of delay the samples of w_m and w_m' are kept outside the state
    and the steps run one at a time (core.drive.simulate's docstring). Forced through that path
    (_WINDOW_MAX = 0), a run with a 4-step delay is the block path's to 1e-10 of R: samples,
    torques and the switchings located (a limit of 2 N m, and none)."""
    import importlib

    module = importlib.import_module("cdm_cli.core.drive.simulate")
    plant = dataclasses.replace(PLANT, delay_s=2e-4)
    ctrl = SpeedController.from_gains(GAINS) if kind == "mipd" else pi_controller(PLANT, 30.0)
    limit = None if anti_windup is None else 2.0
    scenario = Scenario(50.0, 0.5, 0.15, limit, anti_windup or "clamp")
    blocks = simulate(plant, ctrl, scenario, 0.25)
    monkeypatch.setattr(module, "_WINDOW_MAX", 0)
    steps = simulate(plant, ctrl, scenario, 0.25)
    assert steps.events == blocks.events and (limit is None or blocks.events > 0)
    for column in ("motor_speed", "load_speed", "motor_torque", "shaft_torque"):
        np.testing.assert_allclose(getattr(steps, column), getattr(blocks, column), rtol=0, atol=1e-10 * 50.0)
    assert np.array_equal(steps.saturated, blocks.saturated)
