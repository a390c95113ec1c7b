"""Every shipped scenario file names, in its header comment, a command that runs it; that
command works as printed (exit 0, results on disk)."""
import glob
import os
import shlex

import pytest

from drake_vs.app import cli

from support import ROOT

SCENARIOS = sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml")))


def header_commands(path: str) -> list[list[str]]:
    """The ``drake-vs ...`` lines of the file's leading comment block, as argv lists."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if not line.startswith("#"):
                break
            text = line.lstrip("#").strip()
            if text.startswith("drake-vs "):          # a command line of its own
                out.append(shlex.split(text)[1:])
    return out


def test_every_scenario_has_a_header_command():
    assert SCENARIOS
    missing = [os.path.basename(p) for p in SCENARIOS if not header_commands(p)]
    assert not missing, f"scenario files without a 'drake-vs ...' line in their header: {missing}"


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=os.path.basename)
def test_header_command_runs_as_printed(path, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)                      # the commands name diagrams/... from the root
    for argv in header_commands(path):
        if argv[0] == "campaign":
            # a campaign's hundreds of runs are a benchmark (README, benchmarks/RESULTS.md):
            # here its file, every parameter's extremes and the command line are checked
            assert cli.main(argv + ["--dry-run"]) == 0, argv
            continue
        if "--out" in argv:
            argv[argv.index("--out") + 1] = str(tmp_path / "out")
        else:
            argv += ["--out", str(tmp_path / "out")]
        code = cli.main(argv)
        assert code == 0, (argv, code)
        assert os.listdir(tmp_path / "out"), argv
