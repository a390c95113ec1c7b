"""The latency budget of a servo diagram, read from its scenario, and the gain sweep.

Photon -> features -> servo -> joint command -> motion: every stage with its rate,
phase and fixed delay.  A change in the world waits for the next sample (0 .. one
period), then goes through the fixed delays; the end-to-end latency is listed as
minimum / mean / maximum over one camera period and as a number of vision samples:
d whole periods plus a fraction tau of one (see :mod:`drake_vs.stability`).
"""
from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from drake_vs.scenario import Scenario, Sensor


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


def budget(sc: Scenario) -> LatencyBudget:
    """The latency budget of the diagram ``sc`` builds (free-flying or robot)."""
    if sc.is_robot:
        return _robot_budget(sc)
    T = sc.period
    d = sc.servo.delay_steps
    stages = [
        Stage("feature projection", None, 0.0, 0.0, "ideal point features of the current pose"),
        Stage("servo law", 1 / T, 0.0, 0.0, "IbvsController / SchemeController at t_k"),
    ]
    if d:
        stages.append(Stage("command delay", 1 / T, 0.0, d * T,
                            "ZeroOrderHold" if d == 1 else f"DiscreteTimeDelay({d - 1}) + its sampling"))
    stages.append(Stage("free-flying camera", 1 / T, 0.0, 0.0,
                        "X_WC <- X_WC exp(V T): the command acts over the next period"))
    fixed = d * T
    return LatencyBudget(stages, T, fixed, fixed, fixed + T / 2, fixed + T, d, 0.0)


def _robot_budget(sc: Scenario) -> LatencyBudget:
    s = sc.sensor or Sensor()
    r = sc.robot
    T = 1.0 / s.fps
    tick = r.plant_period
    servo_time = s.capture_offset + s.output_delay + s.processing_delay
    stages = [
        Stage("capture (RgbdSensor + FrameCapture)", s.fps, s.capture_offset, 0.0, "frame k at offset + k/fps"),
        Stage("sensor output delay", s.fps, s.capture_offset + s.output_delay, s.output_delay,
              "frame delivered output_delay after capture"),
        Stage("tag detection + features", None, s.capture_offset + s.output_delay, 0.0,
              "TagDetector, PixelsToFeatures on the delivered frame"),
        Stage("servo law (processing)", s.fps, servo_time, s.processing_delay,
              "command sampled processing_delay after delivery (CommandTimeout)"),
        Stage("hand-eye + Jacobian resolution", None, servo_time, 0.0, "evaluated by the joint loop"),
        Stage("joint-velocity integrator", 1 / tick, 0.0, tick,
              "reads the new command at its next tick"),
        Stage("joint controller + plant", 1 / tick, 0.0, tick, "desired state -> torque -> motion, next tick"),
    ]
    fixed = s.output_delay + s.processing_delay + 2 * tick
    # the command is applied from capture + fixed; as a delay of the sampled loop
    d = int(math.floor(fixed / T + 1e-9))
    tau = fixed - d * T
    return LatencyBudget(stages, T, fixed, fixed, fixed + T / 2, fixed + T, d, tau)


# --- gain sweep ---------------------------------------------------------------------------

def converges(sc: Scenario, gain: float, steps: int = 600) -> bool:
    """Does the free-flying loop of ``sc`` with gain ``gain`` (1/s) converge?

    Run ``steps`` servo steps (no stopping at the threshold) and compare the error
    envelope of the last 20 steps with that of the first 20: converging means it
    fell below half (a spectral radius below 0.5^(1/steps))."""
    from drake_vs import runner
    variant = copy.deepcopy(sc)
    variant.servo.gain.value = float(gain)
    variant.servo.gain.gain_at_zero = variant.servo.gain.gain_at_infinity = None
    variant.servo.gain.slope_at_zero = None
    variant.stop.max_steps = steps
    variant.stop.stop_at_threshold = False
    variant.stop.divergence_factor = 1e6
    variant.stop.depth_limit_factor = None
    r = runner.run(scenario=variant)
    e = r.log["error_norm"]
    if r.status.diverged or len(e) < steps or not np.all(np.isfinite(e)):
        return False
    return bool(np.max(e[-20:]) < 0.5 * np.max(e[:20]))


def sweep_gain(sc: Scenario, lo: float, hi: float, rel_tol: float = 0.005, steps: int = 600) -> float:
    """The gain (1/s) at which the simulated loop stops converging, by bisection in [lo, hi]."""
    if not converges(sc, lo, steps):
        raise ValueError(f"the loop does not converge even at the lowest gain {lo}")
    if converges(sc, hi, steps):
        raise ValueError(f"the loop still converges at the highest gain {hi}")
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        if converges(sc, mid, steps):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
