"""Inverses and depth sources from outside the package: an InverseConfig registered in
INVERSES is a valid ``servo.inverse`` tag and a DepthConfig registered in DEPTHS a valid
``servo.depth`` tag, run by the one law like the built-ins (here each one a re-derivation of
a built-in, so the runs must agree); a plugin scheme's load-time checks refuse the servo
options it cannot honour, naming the key.  In a subprocess: the registration is the
process's."""
import subprocess
import sys
import textwrap

from support import scenario_path

SCRIPT = textwrap.dedent("""
    import dataclasses
    import numpy as np
    from pydrake.systems.primitives import ConstantVectorSource
    from drake_vs.core import schemes
    from drake_vs.core.depth import DepthPolicy
    from drake_vs.extend import (DEPTHS, INVERSES, SCHEMES, ConfigError, DepthConfig, InverseConfig,
                                 SchemeConfig, bounded)
    import drake_vs

    @INVERSES.register
    @dataclasses.dataclass(frozen=True)
    class Tikhonov(InverseConfig):
        '''(L^T L + k I)^-1 L^T: sigma / (sigma^2 + k).'''
        k: float = bounded(0.01, 0.0, 1e6)

        def factors(self, S):
            return S / (S * S + self.k)

    @DEPTHS.register
    @dataclasses.dataclass(frozen=True)
    class FixedDepth(DepthConfig):
        '''One depth for every point, from its own source system.'''
        value: float = bounded(1.0, 0.0, 1e3, low_open=True)

        def policy(self):
            return DepthPolicy(mode="constant", value=self.value)

        def start_values(self, point_task):
            return np.full(point_task.num_points, self.value)

        def add(self, builder, spec, servo, *, period, offset, depths):
            source = builder.AddNamedSystem("fixed_depths", ConstantVectorSource(spec.depth_values))
            builder.Connect(source.get_output_port(), servo.GetInputPort("depths"))

    @SCHEMES.register
    @dataclasses.dataclass
    class CentredPbvs(SchemeConfig):
        name = "centred_pbvs"
        pose: str = "truth"

        def make_task(self, ctx):
            return schemes.Pbvs(desired_pose=ctx.desired_pose, form="cto", law=ctx.law)

        def check(self, key, ctx):
            if self.pose not in ("truth", "pnp"):
                raise ConfigError(f"{key}.pose: '{self.pose}' is not one of truth, pnp")
            super().check(key, ctx)

    def twists(*overrides):
        sc = drake_vs.load_scenario(PATH, ["stop.max_steps=30", "stop.stop_at_threshold=false", *overrides])
        log = drake_vs.run(sc).log
        return np.array([log[k] for k in ("vx", "vy", "vz", "wx", "wy", "wz")])

    def refusal(*overrides):
        try:
            drake_vs.load_scenario(PATH, list(overrides))
        except ValueError as ex:
            return str(ex)
        return "accepted"

    a = twists("servo.inverse=!Tikhonov {k: 0.25}")
    b = twists("servo.inverse=!DampedLeastSquares {damping: 0.5}")
    c = twists("servo.inverse=!PseudoInverse {}")
    print("inverse", np.abs(a - b).max(), np.abs(a - c).max())
    a = twists("servo.depth=!FixedDepth {value: 0.4}")
    b = twists("servo.depth=!ConstantDepth {value: 0.4}")
    c = twists()
    print("depth", np.abs(a - b).max(), np.abs(a - c).max())
    print(refusal("servo.inverse=!Tikhonov {k: -1}"))
    print(refusal("servo.scheme=!CentredPbvs {}", "servo.depth=!FixedDepth {value: 0.4}"))
    print(refusal("servo.scheme=!CentredPbvs {pose: guess}"))
    print(refusal("servo.scheme=!CentredPbvs {}", "servo.units=pixels"))
""")


def test_registered_inverses_and_depth_sources_run_and_plugin_schemes_refuse_what_they_cannot_honour():
    done = subprocess.run([sys.executable, "-c", f"PATH = {scenario_path('ibvs_four_points.yaml')!r}\n" + SCRIPT],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    where = f"{scenario_path('ibvs_four_points.yaml')}: "
    lines = [line.removeprefix(where) for line in done.stdout.splitlines()]
    _, same, other = lines[0].split()
    assert float(same) < 1e-12 < float(other)          # = damped least squares, != the pseudo-inverse
    _, same, other = lines[1].split()
    assert float(same) == 0.0 and float(other) > 1e-6  # = the constant depth, != the measured one
    assert lines[2].startswith("servo.inverse.k: must be in [0, 1e+06]")
    assert lines[3] == "servo.depth: centred_pbvs uses no point depths; remove servo.depth"
    assert lines[4] == "servo.scheme.pose: 'guess' is not one of truth, pnp"
    assert lines[5] == "servo.units: 'pixels' is for the ibvs scheme only, not centred_pbvs"
