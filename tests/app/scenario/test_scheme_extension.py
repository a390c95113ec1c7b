"""A scheme from outside the package: a SchemeConfig registered in the SCHEMES point is a
valid ``servo.scheme`` tag whose task drives the one law, and compare takes it by name (in a
subprocess: the registration is the process's)."""
import subprocess
import sys
import textwrap

from support import scenario_path

SCRIPT = textwrap.dedent("""
    import dataclasses
    from drake_vs.core import schemes
    from drake_vs.extend import SCHEMES, ConfigError, SchemeConfig
    import drake_vs

    @SCHEMES.register
    @dataclasses.dataclass
    class TargetCentredPbvs(SchemeConfig):
        '''PBVS with s = (c t o, theta u): the target's origin on a straight line in the image.'''
        name = "target_centred_pbvs"
        pose: str = "truth"

        def make_task(self, ctx):
            if ctx.desired_pose is None:
                raise ConfigError("servo.scheme: !TargetCentredPbvs needs a goal pose")
            return schemes.Pbvs(desired_pose=ctx.desired_pose, form="cto", law=ctx.law)

    sc = drake_vs.load_scenario(PATH, ["servo.scheme=!TargetCentredPbvs {}", "stop.error_threshold=null",
                                       "stop.pixel_error_threshold=0.5", "stop.max_steps=600"])
    result = drake_vs.run(sc)
    print(drake_vs.scheme_name(sc), result.status.value)
    rows = drake_vs.compare(sc, ["target_centred_pbvs", "ibvs"])
    print(" ".join(f"{r['scheme']}:{r['status']}" for r in rows))
""")


def test_a_registered_scheme_is_a_servo_scheme_tag_and_compare_takes_it():
    done = subprocess.run([sys.executable, "-c", f"PATH = {scenario_path('ibvs_four_points.yaml')!r}\n" + SCRIPT],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()[:2]
    assert first == "target_centred_pbvs converged"
    assert second == "target_centred_pbvs:converged ibvs:converged"
