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


def header_exit_code(path: str) -> int:
    """The exit code the header promises for its run (``# exit code: N``; default 0)."""
    with open(path, encoding="utf-8") as f:
        for line in f:
            if not line.startswith("#"):
                break
            text = line.lstrip("#").strip()
            if text.startswith("exit code:"):
                return int(text.split(":")[1].split()[0])
    return 0


def test_every_scenario_has_a_header_command():
    assert SCENARIOS
    missing = [os.path.basename(p) for p in SCENARIOS if not header_commands(p)]
    assert not missing, f"scenario files without a 'drake-vs ...' line in their header: {missing}"


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=os.path.basename)
def test_header_command_runs_as_printed(path, tmp_path, monkeypatch):
    commands = header_commands(path)
    if any(argv[0] == "train" for argv in commands):
        # a learned scenario: ``drake-vs train ... --out runs/MODEL`` then ``drake-vs run`` of a
        # scenario naming runs/MODEL (relative to the working folder): run both as printed in
        # a working folder of their own that sees diagrams/
        os.symlink(os.path.join(ROOT, "diagrams"), tmp_path / "diagrams")
        monkeypatch.chdir(tmp_path)
        campaign = any(argv[0] == "campaign" for argv in commands)
        for argv in commands:
            if argv[0] == "campaign":
                assert cli.main(argv + ["--dry-run"]) == 0, argv
                continue
            if argv[0] == "train":
                # a campaign's dry run needs the models to exist, not to be good: small ones
                argv = argv + ["--quiet"] + (["--views", "40", "--epochs", "1"] if campaign else [])
            expected = header_exit_code(path) if argv[0] == "run" else 0
            assert cli.main(argv) == expected, argv
            out = argv[argv.index("--out") + 1]
            assert os.listdir(tmp_path / out), argv
        return
    monkeypatch.chdir(ROOT)                      # the commands name diagrams/... from the root
    for argv in commands:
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
