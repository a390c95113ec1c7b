"""Command line: ``drake-vs run SCENARIO --out DIR [--meshcat]``.

Exit codes: 0 converged, 1 not converged, 2 bad scenario, 3 diverged / target lost,
4 target not detected.
"""
from __future__ import annotations

import argparse
import sys

from drake_vs.scenario import ScenarioError


def _cmd_run(args) -> int:
    from drake_vs import runner
    from drake_vs.scenario import load_scenario
    try:
        scenario = load_scenario(args.scenario, overrides=args.set)
    except ScenarioError as ex:
        print(f"drake-vs: bad scenario: {ex}", file=sys.stderr)
        return runner.EXIT_BAD_SCENARIO
    meshcat = None
    if args.meshcat:
        if not scenario.is_robot:
            print("drake-vs: --meshcat needs a robot scenario", file=sys.stderr)
            return runner.EXIT_BAD_SCENARIO
        from pydrake.geometry import Meshcat, MeshcatParams
        meshcat = Meshcat(MeshcatParams(host="localhost"))
        print(f"meshcat        {meshcat.web_url()} (live, in real time)")
    result = runner.run(scenario=scenario, out_dir=args.out, make_plots=not args.no_plots,
                        meshcat=meshcat, realtime_rate=1.0 if args.meshcat else 0.0)
    s = result.summary
    fmt = lambda v, spec: "n/a" if v is None else format(v, spec)  # noqa: E731
    print(f"scenario       {args.scenario}")
    print(f"status         {s['status']}: {s['message']}")
    print(f"steps          {s['steps']} (period {s['period']:g} s)")
    print(f"final error    {fmt(s['final_error_norm'], '.3g')} (task units), "
          f"{fmt(s['final_pixel_error_norm'], '.3g')} px")
    print(f"to threshold   {s['steps_to_threshold'] if s['steps_to_threshold'] is not None else 'never'}")
    print(f"max cond(L)    {fmt(s['max_condition_number'], '.3g')}")
    print(f"depth range    {fmt(s['min_depth'], '.3f')} .. {fmt(s['max_depth'], '.3f')} m")
    print(f"camera path    {fmt(s['camera_path_length'], '.3f')} m")
    if s.get("detection_error_mean_px") is not None:
        print(f"detection      {s['detection_error_mean_px']:.3f} px mean error vs. the true corners")
    if "final_position_error" in s:
        print(f"pose error     {s['final_position_error'] * 1000:.3f} mm, "
              f"{s['final_rotation_error_deg']:.3f} deg")
    if args.out:
        print(f"results in     {args.out}/ ({', '.join(f.rsplit('/', 1)[-1] for f in result.files)})")
    return result.exit_code


def _cmd_compare(args) -> int:
    from drake_vs import compare, runner
    from drake_vs.scenario import load_scenario
    try:
        scenario = load_scenario(args.scenario, overrides=args.set)
        rows = compare.compare(scenario, [s.strip() for s in args.schemes.split(",") if s.strip()],
                               args.out)
    except ScenarioError as ex:
        print(f"drake-vs: bad scenario: {ex}", file=sys.stderr)
        return runner.EXIT_BAD_SCENARIO
    print(compare.format_table(rows))
    if args.out:
        print(f"results in {args.out}/ (comparison.md, comparison.csv, compare_*.png, one folder per scheme)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drake-vs", description="Visual servoing as Drake diagrams.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="simulate a scenario and write log.csv, summary.json and plots")
    p.add_argument("scenario", help="scenario YAML file (see diagrams/)")
    p.add_argument("--out", help="output folder (created if missing)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--meshcat", action="store_true",
                   help="robot scenarios: show the run live in Meshcat (localhost), in real time")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set initial.cMo.theta_u_deg=[0,0,170] "
                        "(VALUE is YAML); repeatable")
    p.set_defaults(func=_cmd_run)
    c = sub.add_parser("compare", help="run one scenario under several schemes and compare them")
    c.add_argument("scenario", help="scenario YAML file")
    c.add_argument("--schemes", default="ibvs,pbvs,hybrid25d,partitioned",
                   help="comma-separated schemes (ibvs, pbvs, hybrid25d, partitioned, switching)")
    c.add_argument("--out", help="output folder")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    c.set_defaults(func=_cmd_compare)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
