"""A relative path in a scenario file resolves from the file's folder (then, for files written
before that rule, from the working folder), whatever folder drake-vs runs in; names
(``skimage:NAME``, ``package://``, a shipped model or texture) are left as they are."""
import os
import shutil

import pytest

from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.app.scenario.loader import resolve_path
from drake_vs.diagrams.robot_model import models_dir
from support import ROOT, scenario_path

PANEL = """\
name: my_panel
camera: {width: 320, height: 240, fx: 870.0, fy: 870.0, cx: 160.0, cy: 120.0}
target:
  texture: {image: IMAGE, size: [0.6, 0.43]}
initial: !ObjectInCamera {translation: [0.0, 0.0, 1.2], theta_u_deg: [15.0, -5.0, 20.0]}
goal: !ObjectInCamera {translation: [0.0, 0.0, 1.0]}
servo:
  scheme: !Photometric {border: 10, depth: 1.0}
stop: {max_steps: 10, image_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
"""


@pytest.fixture
def folders(tmp_path, monkeypatch):
    """(the scenarios' folder, the working folder elsewhere); the test runs in the latter."""
    scen, work = tmp_path / "study" / "scenarios", tmp_path / "elsewhere"
    scen.mkdir(parents=True)
    work.mkdir()
    monkeypatch.chdir(work)
    return scen, work


def _panel(scen, image: str):
    path = scen / "panel.yaml"
    path.write_text(PANEL.replace("IMAGE", image))
    return str(path)


def test_a_texture_beside_the_scenario_is_found_from_another_folder(folders):
    scen, work = folders
    (scen / "textures").mkdir()
    shutil.copy(models_dir() / "textures" / "pink_noise.png", scen / "textures" / "mine.png")
    sc = load_scenario(_panel(scen, "textures/mine.png"))            # validated: the texture read
    assert sc.target.texture.image == str(scen / "textures" / "mine.png")
    # not beside it and not in the working folder: refused, naming the key
    with pytest.raises(ScenarioError, match="target.texture.image"):
        load_scenario(_panel(scen, "textures/absent.png"))


def test_the_files_folder_wins_and_the_working_folder_is_the_fallback(folders):
    scen, work = folders
    shutil.copy(models_dir() / "textures" / "pink_noise.png", work / "only_here.png")
    shutil.copy(models_dir() / "textures" / "pink_noise.png", work / "both.png")
    shutil.copy(models_dir() / "textures" / "pink_noise.png", scen / "both.png")
    assert load_scenario(_panel(scen, "both.png")).target.texture.image == str(scen / "both.png")
    assert load_scenario(_panel(scen, "only_here.png")).target.texture.image == str(work / "only_here.png")
    # a --set value typed at a shell: from the working folder
    sc = load_scenario(_panel(scen, "both.png"), overrides=["target.texture.image=only_here.png"])
    assert sc.target.texture.image == str(work / "only_here.png")


def test_names_are_not_paths(folders):
    scen, _ = folders
    assert load_scenario(_panel(scen, "pink_noise.png")).target.texture.image == "pink_noise.png"  # shipped
    for name in ("skimage:coffee", "package://drake_models/ur_description/ur5e.urdf", "/abs/x.urdf", ""):
        assert resolve_path(name, str(scen)) == name


def test_a_robot_model_and_a_controller_beside_the_scenario(folders):
    scen, work = folders
    shutil.copy(models_dir() / "ur5e_class.urdf", scen / "my_arm.urdf")
    shutil.copy(os.path.join(ROOT, "tests", "app", "custom_law.py"), scen / "law.py")
    text = open(scenario_path("eye_in_hand_ibvs.yaml"), encoding="utf-8").read()
    path = scen / "arm.yaml"
    path.write_text(text + "\ncontroller: law.py:make_law\n")
    with pytest.raises(ScenarioError, match="platform.model: robot model 'my_arm.urdf'"):   # a --set value:
        load_scenario(str(path), overrides=["platform.model=my_arm.urdf"])        # the working folder's
    (path).write_text(text.replace("platform: !Robot", "platform: !Robot\n  model: my_arm.urdf", 1)
                      + "\ncontroller: law.py:make_law\n")
    sc = load_scenario(str(path))                          # the joint limits are read from the model
    assert sc.platform.model == str(scen / "my_arm.urdf")
    assert sc.controller == f"{scen / 'law.py'}:make_law"
    assert load_scenario(scenario_path("eye_in_hand_panda.yaml")).platform.model == "panda_class.urdf"


def test_a_campaigns_paths_resolve_from_the_campaign_file(folders, capsys):
    """The campaign's scenario: from its folder (as before); the paths its ``set:`` items and
    grid values give: from the campaign file's folder too, made absolute in every run's items."""
    from drake_vs.app import cli
    from drake_vs.app.campaign.schema import load_campaign
    scen, work = folders
    camp = scen.parent / "campaigns"
    camp.mkdir()
    for name in ("a.png", "b.png"):
        shutil.copy(models_dir() / "textures" / "pink_noise.png", camp / name)
    shutil.copy(models_dir() / "textures" / "pink_noise.png", scen / "panel.png")
    _panel(scen, "panel.png")
    path = camp / "study.yaml"
    path.write_text("name: study\nscenario: ../scenarios/panel.yaml\nset: [target.texture.image=a.png]\n"
                    "parameters:\n  target.texture: !Grid {values: ['{image: b.png}', '{image: a.png}'], "
                    "labels: [b, a]}\n")
    c = load_campaign(str(path))                        # every value tried on the scenario
    assert c.fixed == (f"target.texture.image={camp / 'a.png'}",)
    b, a = c.parameters["target.texture"].values       # the texture mapping they layer into, whole
    assert f"image: {camp / 'b.png'}," in b and f"image: {camp / 'a.png'}," in a and "size: [0.6, 0.43]" in a
    assert c.parameters["target.texture"].labels == ("b", "a")
    (path).write_text("name: study\nscenario: ../scenarios/panel.yaml\n"
                      "parameters:\n  servo.gain.value: !Grid {values: [1.0, 2.0]}\n")
    c = load_campaign(str(path))                        # the scenario's own texture: from its folder
    assert c.fixed == () and c.parameters["servo.gain.value"].values == (1.0, 2.0)
    assert cli.main(["campaign", str(path), "--out", str(work / "out"), "--dry-run"]) == 0
    assert "study: 2 runs" in capsys.readouterr().out
