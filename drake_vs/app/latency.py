"""The latency budget of a servo diagram, read from its scenario, and the gain sweep.

Photon -> features -> servo -> joint command -> motion: every stage with its rate,
phase and fixed delay.  A change in the world waits for the next sample (0 .. one
period), then goes through the fixed delays; the end-to-end latency is listed as
minimum / mean / maximum over one camera period and as a number of vision samples:
d whole periods plus a fraction tau of one (see :mod:`drake_vs.core.stability`).
"""
from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import scipy.optimize

from drake_vs.app import builders as setup, runner
from drake_vs.app.scenario import (ConstantGain, Ibvs, InverseDynamicsGains, Joints, Scenario,
                                   ScenarioError)
from drake_vs.core import stability
from drake_vs.core.scheme_blocks import ConstrainedLaw
from drake_vs.diagrams.sampled_loop import SampledLoopMap


@dataclasses.dataclass
class Stage:
    name: str
    rate_hz: float | None        # None: evaluated on demand (direct feedthrough)
    phase_s: float               # time of the first sample, s
    delay_s: float               # fixed delay the stage adds, s
    note: str = ""


@dataclasses.dataclass
class LatencyBudget:
    stages: list[Stage]
    period: float                # servo (camera) period T, s
    fixed_delay: float           # sum of the fixed delays, s
    min_latency: float           # s, a change just before a sample
    mean_latency: float          # s, a change uniformly within a period
    max_latency: float           # s, a change just after a sample
    d: int                       # whole vision samples of delay of the command
    tau: float                   # the remaining fraction of a period, s

    @property
    def samples(self) -> float:
        return self.d + self.tau / self.period

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["samples"] = self.samples
        return out

    def table(self) -> str:
        lines = [f"{'stage':28s} {'rate':>9s} {'phase':>9s} {'delay':>9s}  note",
                 "-" * 78]
        for s in self.stages:
            rate = "on demand" if s.rate_hz is None else f"{s.rate_hz:g} Hz"
            lines.append(f"{s.name:28s} {rate:>9s} {1e3 * s.phase_s:7.2f}ms {1e3 * s.delay_s:7.2f}ms  {s.note}")
        lines += ["-" * 78,
                  f"fixed delay {1e3 * self.fixed_delay:.2f} ms; end-to-end latency min / mean / max "
                  f"{1e3 * self.min_latency:.2f} / {1e3 * self.mean_latency:.2f} / "
                  f"{1e3 * self.max_latency:.2f} ms",
                  f"= {self.samples:.3f} vision samples of T = {1e3 * self.period:.2f} ms "
                  f"(d = {self.d} whole, tau = {1e3 * self.tau:.2f} ms)"]
        return "\n".join(lines)


def budget(sc: Scenario, solve_s: float | None = None) -> LatencyBudget:
    """The latency budget of the diagram ``sc`` builds (free-flying or robot).  ``solve_s``:
    a constrained law's measured solve time per frame (s, :func:`measure_solve`): the
    command cannot leave before it -- free-flying it adds to the delay (the simulation
    computes the law instantly); on a robot the processing delay becomes the larger of the
    two."""
    if sc.is_robot:
        return _robot_budget(sc, solve_s)
    T = sc.platform.period
    d = sc.platform.delay_steps
    solve = 0.0 if solve_s is None else float(solve_s)
    stages = [
        Stage("feature projection", None, 0.0, 0.0, "ideal point features of the current pose"),
        Stage("servo law", 1 / T, 0.0, solve,
              "ServoController at t_k" if solve_s is None else
              f"ServoController at t_k; the constrained law's solve, measured: {1e3 * solve:.2f} ms (p90)"),
    ]
    if d:
        stages.append(Stage("command delay", 1 / T, 0.0, d * T,
                            "ZeroOrderHold" if d == 1 else f"DiscreteTimeDelay({d - 1}) + its sampling"))
    stages.append(Stage("free-flying camera", 1 / T, 0.0, 0.0,
                        "X_WC <- X_WC exp(V T): the command acts over the next period"))
    fixed = d * T + solve
    d_all = int(math.floor(fixed / T + 1e-9))
    tau = fixed - d_all * T
    return LatencyBudget(stages, T, fixed, fixed, fixed + T / 2, fixed + T, d_all, tau)


def _robot_budget(sc: Scenario, solve_s: float | None = None) -> LatencyBudget:
    r = sc.platform
    s = r.sensor
    T = 1.0 / s.fps
    tick = r.plant_period
    processing = s.processing_delay if solve_s is None else max(s.processing_delay, float(solve_s))
    servo_time = s.capture_offset + s.output_delay + processing
    stages = [
        Stage("capture (FrameCapture)", s.fps, s.capture_offset, 0.0, "frame k at offset + k/fps"),
        Stage("sensor output delay", s.fps, s.capture_offset + s.output_delay, s.output_delay,
              "frame delivered output_delay after capture"),
        Stage("tag detection + features", None, s.capture_offset + s.output_delay, 0.0,
              "TagDetector, PixelsToFeatures on the delivered frame"),
        Stage("servo law (processing)", s.fps, servo_time, processing,
              "command sampled processing_delay after delivery (CommandTimeout)" if solve_s is None else
              f"the larger of processing_delay {1e3 * s.processing_delay:.2f} ms and the constrained "
              f"law's measured solve {1e3 * solve_s:.2f} ms (p90)"),
        Stage("hand-eye + Jacobian resolution", None, servo_time, 0.0, "evaluated by the joint loop"),
        Stage("joint-velocity integrator", 1 / tick, 0.0, tick,
              "reads the new command at its next tick"),
        Stage("joint controller + plant", 1 / tick, 0.0, tick, "desired state -> torque -> motion, next tick"),
    ]
    fixed = s.output_delay + processing + 2 * tick
    # the command is applied from capture + fixed; as a delay of the sampled loop
    d = int(math.floor(fixed / T + 1e-9))
    tau = fixed - d * T
    return LatencyBudget(stages, T, fixed, fixed, fixed + T / 2, fixed + T, d, tau)


def measure_solve(sc: Scenario, steps: int = 40) -> dict | None:
    """A constrained law's solve time per frame, from the first ``steps`` servo steps of the
    scenario's run (the log's ``qp_time_ms``): {median_ms, p90_ms, steps}; None for a plain law."""
    if not isinstance(sc.servo.scheme, ConstrainedLaw):
        return None
    short = copy.deepcopy(sc)
    short.stop.max_steps = min(int(short.stop.max_steps), steps)
    short.stop.stop_at_threshold = False
    if short.is_robot:
        short.platform.meshcat = False
    ms = np.asarray(runner.run(scenario=short, make_plots=False).log["qp_time_ms"], dtype=float)
    ms = ms[np.isfinite(ms)]
    if not ms.size:
        return None
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "steps": int(ms.size)}


# --- gain sweep ---------------------------------------------------------------------------

def convergence_measure(sc: Scenario, gain: float, steps: int = 600) -> float:
    """A continuous measure of the growth of the free-flying (or robot) loop of ``sc`` with gain
    ``gain`` (1/s), negative exactly when :func:`converges` is True.

    Run ``steps`` servo steps (no stopping at the threshold); with E_first and E_last the error
    envelopes (maxima) of the first and the last 20 steps, the measure is the growth per step
    (log(E_last / E_first) − log 0.5) / (steps − 20): negative when the envelope fell below
    half (a spectral radius below about 0.5^(1/(steps − 20))).  It is continuous in the gain
    while the run is complete (the linear regime near the stability limit, where the sweep's
    root lies); a run stopped early (diverged) or non-finite counts as not converging
    (measure ≥ 1/steps)."""
    variant = copy.deepcopy(sc)
    variant.servo.gain = ConstantGain(float(gain))
    variant.stop.max_steps = steps
    variant.stop.stop_at_threshold = False
    variant.stop.divergence_factor = 1e6
    variant.stop.depth_limit_factor = None
    r = runner.run(scenario=variant)
    e = np.asarray(r.log["error_norm"], dtype=float)
    complete = not r.status.diverged and len(e) >= steps and bool(np.all(np.isfinite(e)))
    e = e[np.isfinite(e)]
    if len(e) == 0:
        return 1.0
    ratio = max(float(np.max(e[-20:])), 1e-300) / max(float(np.max(e[:20])), 1e-300)
    measure = (math.log(ratio) - math.log(0.5)) / max(1, steps - 20)
    return measure if complete else max(measure, 1.0 / steps)


def converges(sc: Scenario, gain: float, steps: int = 600) -> bool:
    """Does the free-flying loop of ``sc`` with gain ``gain`` (1/s) converge?

    Run ``steps`` servo steps (no stopping at the threshold) and compare the error
    envelope of the last 20 steps with that of the first 20: converging means it
    fell below half (a spectral radius below 0.5^(1/steps)).  See :func:`convergence_measure`."""
    return convergence_measure(sc, gain, steps) < 0.0


def near_goal(sc: Scenario, offset: float = 0.002) -> Scenario:
    """A robot scenario started ``offset`` rad from ``goal.q`` on the base and wrist-2
    joints: close enough to the goal for the loop to be in its linear regime."""
    if not isinstance(sc.goal, Joints):
        raise ValueError("the robot gain sweep starts near goal.q: give the goal as joint positions")
    out = copy.deepcopy(sc)
    q = np.array(sc.goal.q, dtype=float)
    q[0] += offset
    q[4] += offset
    out.initial.q = q.tolist()
    out.platform.meshcat = False
    return out


def sweep_gain(sc: Scenario, lo: float, hi: float, rel_tol: float = 0.005, steps: int = 600,
               progress=None) -> float:
    """The gain (1/s) at which the simulated loop stops converging, in [lo, hi].

    :func:`scipy.optimize.brentq` on the continuous :func:`convergence_measure` (negative
    exactly where :func:`converges`), to within rel_tol·lo of the transition: the answer a
    bisection of :func:`converges` down to a bracket of width rel_tol·lo gives, in fewer runs
    when the measure is smooth (the free-flying loop).  brentq keeps a sign-changing bracket,
    so it needs no continuity to be right.  The robot loop's measure is not continuous near its
    limit (rendered images, tag detection): on eye_in_hand_ibvs near the goal, 120 steps, it
    was −0.054 at λ = 59.5876 and +0.044 at 59.59, and converges() flips several times between
    58 and 61.3 1/s, so any of those transitions may be returned (as with bisection).
    ``progress``: a :class:`drake_vs.app.progress.Progress` told of each simulated gain."""
    runs = [0]

    def simulated(g: float) -> float:
        runs[0] += 1
        if progress is not None:
            progress.show(f"gain sweep [{lo:.4g}, {hi:.4g}] 1/s: run {runs[0]}, gain {g:.5g} 1/s")
        return convergence_measure(sc, g, steps)

    m_lo = simulated(lo)
    if not m_lo < 0.0:
        raise ValueError(f"the loop does not converge even at the lowest gain {lo}")
    m_hi = simulated(hi)
    if m_hi < 0.0:
        raise ValueError(f"the loop still converges at the highest gain {hi}")
    known = {float(lo): m_lo, float(hi): m_hi}

    def measure(g: float) -> float:
        return known[g] if g in known else simulated(g)

    return float(scipy.optimize.brentq(measure, lo, hi, xtol=0.5 * rel_tol * lo))


# --- empirical linearisation ----------------------------------------------------------------

def sampled_loop_map(sc: Scenario):
    """The free-flying loop of ``sc`` as a map from one servo sample to the next
    (:class:`drake_vs.diagrams.sampled_loop.SampledLoopMap` of its diagram, around its goal)."""
    if sc.is_robot:
        raise ValueError("the sampled-map linearisation is built for the free-flying camera")
    system = setup.make_diagram(sc)
    X_goal = setup.desired_X_WC(sc)
    if X_goal is None:
        raise ValueError("linearisation needs a goal pose (goal.cdMo)")
    return SampledLoopMap(system, X_goal)


def joint_gains(sc: Scenario) -> tuple[float, float]:
    """(kp, kd) of the robot's inverse-dynamics joint controller (scenario or defaults)."""
    c = sc.platform.controller
    return float(c.kp), float(c.kd)


def modal_eigenvalues(sc: Scenario) -> np.ndarray:
    """Eigenvalues mu of L_hat^+ L at the goal, for the IBVS scheme (1 for the others).

    L is the true interaction matrix at the goal (s*, Z*), L_hat the one the law
    inverts there (its interaction choice and depth policy)."""
    if not isinstance(sc.servo.scheme, Ibvs):
        return np.ones(1)
    task = setup.make_task(sc)
    if task.desired_depth is None:
        return np.ones(1)
    xy, Z = task.desired_xy, task.desired_depth
    L = task.interaction_matrix(xy, Z)
    Z_hat = task.select_depth(Z, Z)
    L_cur = task.interaction_matrix(xy, Z_hat)
    L_hat = task.law.interaction_matrix(L_cur, task.L_star)
    mu = np.linalg.eigvals(np.linalg.pinv(L_hat) @ L)
    return np.sort_complex(mu)


def analyze(sc: Scenario, *, sweep: bool = False, linearize: bool = True, progress=None) -> dict:
    """Budget, analytic stability and (free-flying) the empirical checks, as a dict."""
    if sc.servo.scheme.textured:
        raise ScenarioError("servo.scheme: drake-vs analyze models a point task's loop (its modal "
                            "eigenvalues come from the point interaction matrix); photometric VS is not "
                            "modelled: run it and read error.png")
    solve = measure_solve(sc)
    b = budget(sc, None if solve is None else 1e-3 * solve["p90_ms"])
    g = sc.servo.gain
    lam = g(0.0)                       # lambda at zero: the gain near the goal
    mu = modal_eigenvalues(sc)
    unique = []
    for m in mu:
        if not any(abs(m - u) < 1e-6 for u in unique):
            unique.append(complex(m) if abs(complex(m).imag) > 1e-12 else float(np.real(m)))
    report = stability.analyze(lam, b.period, b.d, mu_values=unique, tau=b.tau)
    out = {"scenario": sc.name, "latency": b.to_dict(), "stability": report.to_dict(),
           **({} if solve is None else {"law_solve": solve}),
           "modal_eigenvalues": [[float(np.real(m)), float(np.imag(m))] for m in mu]}
    if sc.is_robot and isinstance(sc.platform.controller, InverseDynamicsGains):
        kp, kd = joint_gains(sc)
        g = stability.max_stable_gain_joint_loop(b.period, b.d, b.tau / b.period, kp, kd)
        out["joint_loop"] = {"kp": kp, "kd": kd, "lambda_max": g / b.period,
                             "note": "the sampled loop with the joint controller's dynamics "
                                     "H(s) = (kd s + kp)/(s^2 + kd s + kp), mu = 1"}
    if not sc.is_robot and linearize:
        m = sampled_loop_map(sc)
        eigs, _ = stability.eigenvalues_of_sampled_map(m.step, np.zeros(m.size))
        g = lam * b.period
        sim = budget(sc)            # the simulated loop computes the law instantly: its own delays
        analytic = np.concatenate([stability.closed_loop_poles(g, sim.d, u, sim.tau / sim.period) for u in unique])
        out["empirical_eigenvalues"] = [[float(z.real), float(z.imag)] for z in eigs]
        out["analytic_poles"] = [[float(z.real), float(z.imag)] for z in analytic]
        out["max_relative_eigenvalue_error"] = float(max(
            min(abs(z - a) for a in analytic) / max(abs(z), 1e-12) for z in eigs))
    if sweep:
        lam_max = out.get("joint_loop", {}).get("lambda_max", report.modes[0].lambda_max)
        if sc.is_robot:
            measured = sweep_gain(near_goal(sc), 0.5 * lam_max, 1.2 * lam_max, rel_tol=0.02, steps=120,
                                  progress=progress)
        else:
            measured = sweep_gain(sc, 0.3 * lam_max, 1.5 * lam_max, progress=progress)
        out["sweep"] = {"predicted_lambda_max": lam_max, "simulated_lambda_limit": measured,
                        "ratio": measured / lam_max}
    out["_report"] = report
    out["_budget"] = b
    return out
