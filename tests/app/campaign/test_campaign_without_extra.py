"""``drake-vs campaign FILE --dry-run`` checks a file without the campaign extra (dask,
pandas, pyarrow); a real run without it says which extra to install (exit 2)."""
import os
import subprocess
import sys

import pytest

from support import scenario_path

#: the campaign extra's modules, made unimportable in the child interpreter
EXTRA = ("dask", "distributed", "pandas", "pyarrow")


def _without_extra(tmp_path, *args):
    shim = tmp_path / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(
        "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in EXTRA))
    env = {**os.environ, "PYTHONPATH": str(shim), "DRAKE_VS_DEBUG": ""}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=str(tmp_path),
                          timeout=300)


def test_the_shim_hides_the_extra(tmp_path):
    code = ("import importlib\nfor m in %r:\n    try:\n        importlib.import_module(m)\n"
            "    except ImportError:\n        print('hidden', m)\n" % (EXTRA,))
    proc = _without_extra(tmp_path, "-c", code)
    assert proc.stdout.split("\n")[:-1] == [f"hidden {m}" for m in EXTRA], proc.stdout + proc.stderr


@pytest.mark.slow
def test_dry_run_needs_no_campaign_extra_and_a_run_says_which(tmp_path):
    campaign = scenario_path("campaign_convergence_domain.yaml")
    out = tmp_path / "out"
    proc = _without_extra(tmp_path, "-m", "drake_vs.app.cli", "campaign", campaign, "--out", str(out), "--dry-run")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "convergence_domain: 390 runs" in proc.stdout and "nothing run" in proc.stdout, proc.stdout
    assert "pip install 'drake-vs[campaign]'" in proc.stdout, proc.stdout       # what running it needs
    # a bad file is still refused by the dry run, naming the key
    bad = tmp_path / "bad.yaml"
    bad.write_text(open(campaign, encoding="utf-8").read().replace("parameters:", "paramters:", 1))
    proc = _without_extra(tmp_path, "-m", "drake_vs.app.cli", "campaign", str(bad), "--out", str(out), "--dry-run")
    assert proc.returncode == 2 and "paramters" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    proc = _without_extra(tmp_path, "-m", "drake_vs.app.cli", "campaign", campaign, "--out", str(out))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "needs the 'campaign' extra" in proc.stderr and "pip install 'drake-vs[campaign]'" in proc.stderr
    assert not out.exists()                                                   # nothing written
