"""A gain from outside the package: a frozen dataclass registered in the GAINS point is a
valid ``servo.gain`` tag and drives the one law (in a subprocess: the registration is the
process's)."""
import subprocess
import sys
import textwrap

from support import scenario_path

SCRIPT = textwrap.dedent("""
    import dataclasses, math
    from drake_vs.extend import GAINS, bounded, check_fields
    import drake_vs

    @GAINS.register
    @dataclasses.dataclass(frozen=True)
    class SaturatingGain:
        '''lambda(x) = top * tanh(x / knee) / (x / knee): top near the goal, falling far away.'''
        top: float = bounded(0.5, 0.0, 10.0, low_open=True)
        knee: float = bounded(0.1, 0.0, 10.0, low_open=True)

        def __post_init__(self):
            check_fields(self)

        def __call__(self, x):
            r = x / self.knee
            return self.top if r < 1e-9 else self.top * math.tanh(r) / r

    sc = drake_vs.load_scenario(PATH, ["servo.gain=!SaturatingGain {top: 1.5, knee: 0.5}"])
    assert isinstance(sc.servo.gain, SaturatingGain), sc.servo.gain
    result = drake_vs.run(sc)
    print(result.status.value, result.summary["steps_to_threshold"])
    try:
        drake_vs.load_scenario(PATH, ["servo.gain=!SaturatingGain {knee: 0}"])
    except drake_vs.ScenarioError as ex:
        print(ex)
""")


def test_a_registered_gain_is_a_servo_gain_tag_and_runs():
    done = subprocess.run([sys.executable, "-c", f"PATH = {scenario_path('ibvs_four_points.yaml')!r}\n" + SCRIPT],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()[:2]
    status, steps = first.split()
    assert status == "converged" and 0 < int(steps) < 300
    assert "servo.gain.knee: must be in (0, 10], got 0" in second
