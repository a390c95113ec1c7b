"""The look-at protocol's campaign files (diagrams/protocol_look_at_*.yaml): the protocol's
parameters as SamFlt/dlvs sets them, a dry run of every file (with small models in place of
the trained ones), and a 2-start version of one run end to end."""
import glob
import os
import shlex
import types

import numpy as np
import pytest

from drake_vs.app import builders, cli
from drake_vs.app.campaign import command as campaign
from drake_vs.app.campaign.schema import Grid, Uniform, parse_campaign
from drake_vs.app.scenario import LookAt, load_scenario

from support import ROOT

SCENES = ("pink_noise", "coffee", "astronaut")
FILES = sorted(p for p in glob.glob(os.path.join(ROOT, "diagrams", "protocol_look_at_*.yaml")) if "_base_" not in p)
LABELS = ["photometric GN", "photometric LM", "PCA", "DCT", "learned f(I)", "learned pose", "coarse-to-fine",
          "keypoint PBVS"]


def _header(path, kind):
    """The header's ``drake-vs KIND ...`` commands, as argv lists."""
    with open(path, encoding="utf-8") as f:
        lines = [line.lstrip("#").strip() for line in f if line.startswith("#")]
    return [shlex.split(t)[1:] for t in lines if t.startswith(f"drake-vs {kind} ")]


def test_one_clean_and_one_perturbed_file_per_scene():
    names = {os.path.basename(p) for p in FILES}
    assert names == {f"protocol_look_at_{s}{p}.yaml" for s in SCENES for p in ("", "_perturbed")}


@pytest.mark.parametrize("scene", SCENES)
def test_the_base_scenario_is_the_protocols(scene):
    sc = load_scenario(os.path.join(ROOT, "diagrams", f"protocol_look_at_base_{scene}.yaml"))
    c = sc.camera
    assert (c.width, c.height, c.fx, c.fy, c.cx, c.cy) == (234, 234, 300.0, 300.0, 124.0, 114.0)
    assert sc.target.texture.size == [0.8, 0.6] and sc.servo.scheme.border == 5
    np.testing.assert_allclose(builders.desired_X_WC(sc).GetAsMatrix4(),
                               np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.6], [0, 0, 0, 1.0]]), atol=1e-12)
    assert isinstance(sc.initial, LookAt) and sc.stop.max_steps == 1500
    assert sc.servo.gain.value * sc.platform.period == pytest.approx(0.5)       # dlvs: 0.5 per iteration


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_the_campaign_draws_the_protocols_starts(path):
    with open(path, encoding="utf-8") as f:
        c = parse_campaign(f.read(), os.path.dirname(path), source=path, try_values=False)   # models: below
    assert c.repeats == 500 and c.paired and dict(c.success) == {"final_position_error": 0.01,
                                                                 "final_rotation_error_deg": 1.0}
    grid = c.parameters["servo"]
    assert isinstance(grid, Grid) and list(grid.labels) == LABELS
    p = c.parameters
    for key, (lo, hi) in {"initial.eye[0]": (-0.6, 0.6), "initial.eye[1]": (-0.6, 0.6),
                          "initial.eye[2]": (-0.75, -0.45), "initial.roll_deg": (-120.0, 120.0)}.items():
        assert p[key] == Uniform(lo, hi), key
    # the looked-at point: a square with the dlvs circles' mean squared radius (8..32 cm)
    a = p["initial.at[0]"].high
    assert p["initial.at[0]"] == p["initial.at[1]"] == Uniform(-a, a)
    assert 2 * a ** 2 / 3 == pytest.approx(np.mean(np.square([0.08, 0.16, 0.24, 0.32])), rel=2e-3)
    perturbed = path.endswith("_perturbed.yaml")
    assert ("target.texture.light_changes" in p) == perturbed and ("platform.noise_seed" in c.seed_keys) == perturbed
    assert any("platform.image_noise=12.75" in s for s in c.fixed) == perturbed
    scene = os.path.basename(path).removeprefix("protocol_look_at_").removesuffix(".yaml").removesuffix("_perturbed")
    trains = _header(path, "train")
    assert [a[a.index("--kind") + 1] for a in trains] == ["embedding", "pose"]
    assert all(a[1] == f"diagrams/protocol_look_at_base_{scene}.yaml" for a in trains)
    models = [a[a.index("--out") + 1] for a in trains]
    for value, model in zip(grid.values[4:6], models):     # absolute when trained (found from the working folder)
        assert f"model: {model}" in value or f"model: {os.path.abspath(model)}" in value, value
    assert _header(path, "campaign") == [["campaign", os.path.relpath(path, ROOT), "--out",
                                          "runs/" + os.path.basename(path)[:-5]]]


@pytest.fixture(scope="module")
def small_models(tmp_path_factory):
    """A working folder seeing diagrams/, with every header's models trained small (40 views,
    1 epoch: a dry run needs them to exist, not to be good)."""
    base = tmp_path_factory.mktemp("protocol")
    os.symlink(os.path.join(ROOT, "diagrams"), base / "diagrams")
    old = os.getcwd()
    os.chdir(base)
    try:
        for argv in {tuple(a) for p in FILES for a in _header(p, "train")}:
            assert cli.main([*argv, "--views", "40", "--epochs", "1", "--quiet"]) == 0, argv
    finally:
        os.chdir(old)
    return base


@pytest.mark.slow
@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_every_file_passes_a_dry_run(path, small_models, monkeypatch, capsys):
    monkeypatch.chdir(small_models)
    (argv,) = _header(path, "campaign")
    assert cli.main([*argv, "--dry-run"]) == 0
    assert "4000 runs (8 cells x 500)" in capsys.readouterr().out


@pytest.mark.slow
def test_two_paired_starts_run_end_to_end(small_models, monkeypatch, capsys):
    """The coffee perturbed file cut to 2 starts and 20 steps: every method runs both starts,
    the same two (paired), and the rows carry the protocol's figures."""
    monkeypatch.chdir(small_models)
    src = os.path.join(ROOT, "diagrams", "protocol_look_at_coffee_perturbed.yaml")
    text = open(src, encoding="utf-8").read()
    text = text.replace('stop={max_steps: 1500,', 'stop={max_steps: 20,')
    text = text.replace("scenario: protocol_look_at_base_coffee.yaml",
                        f"scenario: {os.path.join(ROOT, 'diagrams', 'protocol_look_at_base_coffee.yaml')}")
    path = small_models / "short.yaml"
    path.write_text(text)
    args = types.SimpleNamespace(campaign=str(path), out=str(small_models / "out"), workers=1, scheduler=None,
                                 resume=False, quiet=True, no_plots=True, dry_run=False, repeats=2, only=None)
    assert campaign.cmd(args) == 0
    assert "16 runs (8 cells x 2)" in capsys.readouterr().out
    df = campaign.read_rows(str(small_models / "out")).sort_values("run")
    assert len(df) == 16 and list(df["param:servo"]) == [m for m in LABELS for _ in range(2)]
    for key in ("initial.eye[0]", "initial.at[1]", "initial.roll_deg", "target.texture.light_changes"):
        col = list(df[f"param:{key}"])
        assert col == col[:2] * 8, key                     # the same two starts for every method
    assert col[0] != col[1] or list(df["param:initial.eye[0]"])[0] != list(df["param:initial.eye[0]"])[1]
    assert df["final_position_error"].notna().all() and (df["steps"] <= 21).all()
