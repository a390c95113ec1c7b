"""Your own controller (drake_vs.app.custom_controller): run() and the CLI take a factory,
check its ports, and write the log, plots and summary as for the built-in law."""
import json
import os

import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.custom_controller import load_factory
from drake_vs.app.errors import ScenarioError
from support import ROOT, scenario_path

LAW = os.path.join(ROOT, "tests", "app", "custom_law.py")


def test_a_custom_law_runs_through_run_and_writes_everything(tmp_path):
    factory = load_factory(f"{LAW}:make_law")
    r = runner.run(scenario=scenario_path("ibvs_four_points.yaml"), out_dir=str(tmp_path / "r"),
                   controller=factory)
    # IBVS with L at the goal converges on this classic start (Chaumette 1998) ...
    assert r.summary["final_pixel_error_norm"] < 2.0, r.summary["message"]
    # ... and differently from the scenario's own law (L at the current features)
    own = runner.run(scenario=scenario_path("ibvs_four_points.yaml"))
    assert np.abs(r.log["vx"][:20] - own.log["vx"][:20]).max() > 1e-3
    for f in ("log.csv", "summary.json", "scenario.yaml", "error.png", "image_trajectories.png"):
        assert (tmp_path / "r" / f).exists(), f
    assert np.all(np.isnan(r.log["depth_used0"]))       # not reported by this law: empty cells
    text = (tmp_path / "r" / "log.csv").read_text()
    assert "nan" not in text.lower()


def test_the_cli_takes_a_factory_and_refuses_bad_ones(tmp_path, capsys):
    out = str(tmp_path / "c")
    code = cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--out", out, "--no-plots",
                     "--controller", f"{LAW}:make_law"])
    assert code in (0, 1) and json.load(open(os.path.join(out, "summary.json")))["steps"] == 300
    capsys.readouterr()
    for spec, words in ((f"{LAW}:make_nothing", "not a Drake system"),
                        (f"{LAW}:make_twistless", "input port 'features'"),
                        (f"{LAW}:no_such", "no function"),
                        ("no_such_module_xyz:make", "cannot import"),
                        ("just-a-name", "MODULE:FUNCTION")):
        code = cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--controller", spec])
        err = capsys.readouterr().err
        assert code == 2 and "--controller" in err and words in err and "Traceback" not in err, err


def test_a_scheme_with_its_own_law_refuses_a_replacement(capsys):
    """The uncalibrated law is a stateful task of its own: a --controller cannot replace it
    (exit 2 naming both, not an internal error)."""
    code = cli.main(["run", scenario_path("broyden_free_flying.yaml"), "--no-plots", "--controller", f"{LAW}:make_law"])
    err = capsys.readouterr().err
    assert code == 2 and "--controller replaces the servo law; servo.scheme: !Broyden is one already" in err, err
    assert "internal error" not in err and "Traceback" not in err


def test_a_wrong_port_size_is_named():
    law = load_factory(f"{LAW}:GoalJacobianIbvs")      # the class, loaded as the CLI does
    with pytest.raises(ScenarioError, match="'features' has size 4, needs 8"):
        runner.run(scenario=scenario_path("ibvs_four_points.yaml"),
                   controller=lambda request: law(np.zeros((2, 2)), [1.0, 1.0]))


@pytest.mark.slow
def test_a_custom_law_drives_the_robot(tmp_path):
    from drake_vs.app.scenario import load_scenario
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["platform.meshcat=false"])
    r = runner.run(scenario=sc, out_dir=str(tmp_path / "robot"), controller=load_factory(f"{LAW}:make_law"))
    assert r.summary["converged"] and r.summary["final_position_error"] < 2e-3, r.summary["message"]
    assert (tmp_path / "robot" / "joints.png").exists()
