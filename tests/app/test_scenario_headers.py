"""Every shipped scenario file names, in its header comment, a command that runs it; that
command works as printed (exit 0, results on disk), and its results are the golden ones.

Golden results.  After each header command the slow test reads the results the command
wrote (``summary.json`` of a run, ``comparison.json`` and every scheme's ``summary.json``
of a compare, ``latency.json`` of an analyze, ``calibration.json`` of a camera
calibration, ``model.json`` of a training) and compares their figures with the values
stored in ``tests/app/golden_summaries.json`` (keyed by scenario file name; one entry per
header command, in the header's order, with its exit code): so a change of behaviour
(a refactor that should have preserved it) fails here, naming the scenario, the command,
the figure, the stored and the new value.  Ints, strings and bools are compared exactly,
floats to ``REL_TOL`` / ``ABS_TOL`` (see there why these values).  Not pinned:
wall-clock timings and the rest of ``provenance`` (versions, the command line with its
temporary paths, the start time), free-text messages, and paths (see ``SKIPPED_KEYS``).
A shipped scenario without a golden entry fails too (``test_every_scenario_has_golden_results``
lists them all without running anything).

Regenerating the golden file (after a change of behaviour that is meant; review the diff of
golden_summaries.json before committing it), from the repository root::

    DRAKE_VS_WRITE_GOLDEN=1 python -m pytest -q -n 2 -p no:cacheprovider tests/app/test_scenario_headers.py
    # or, the same:
    python tests/app/test_scenario_headers.py --write-golden [more pytest arguments, e.g. -n 2]

Writing replaces the entries of the scenarios that ran (``-k`` selects some) and keeps the
others.  ``DRAKE_VS_KEEP_RUNS=DIR`` makes the slow test write its results folders under
``DIR/<scenario stem>/`` (``runs/<name>/`` as the header's ``--out`` names them) instead
of a temporary folder, to compare whole logs between two versions of the code
(``DIR/<stem>`` is replaced when it holds an earlier run of this test, else the test fails).
"""
import fcntl
import glob
import json
import math
import os
import shlex
import shutil
import sys

import cv2
import pytest

if __name__ == "__main__":     # run as a script (--write-golden): tests/ holds support.py
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from drake_vs.app import cli   # the one import of the package (its CLI module may move)

from support import ROOT

SCENARIOS = sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml")))

GOLDEN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden_summaries.json")
WRITE_ENV = "DRAKE_VS_WRITE_GOLDEN"
KEEP_ENV = "DRAKE_VS_KEEP_RUNS"
#: the file that marks DRAKE_VS_KEEP_RUNS/<stem> as this test's (replaced by the next run)
KEEP_MARKER = ".golden-test-runs"

#: Float tolerances (math.isclose).  Measured on the code that wrote the golden file
#: (fa2fe6a, 2 cores, -n 2): two complete runs of this test (different workers, test
#: orders and folders) gave bit-identical figures and logs for every scenario (every
#: number of every log .csv / .json, 31 scenarios), the learned ones included (torch,
#: seeded, torch.use_deterministic_algorithms, TrainingConfig.threads = 2 then; the learned
#: entries were rewritten when its default became 1 (issue 22): float32 training's last bits
#: depend on the thread count, and `drake-vs train --threads 2` on that code reproduced the
#: earlier learned_feature_plane figures exactly), the camera
#: calibration with OpenCV on one thread (run_command says why).  So any difference is a
#: change of the code or of its platform; 1e-9 relative (tighter than the 1e-6 first
#: asked for) catches any change of behaviour and leaves room for last-bit differences of
#: another CPU or BLAS build (not measured: CI's machine is not this one; torch's float32
#: training is the likeliest to differ there).  The absolute one is for figures near 0.
REL_TOL = 1e-9
ABS_TOL = 1e-12

#: keys never pinned, wherever they are: run metadata (versions, the command line with
#: its temporary --out, the start time, wall-clock and real-time factor), wall-clock
#: seconds (training), prose (the same facts as the figures, in words: a run's message,
#: a compare's criterion, a latency stage's note, the depth observer's condition, the
#: calibration's views_from) and the calibration's ``source`` (paths) and ``--set``
#: string (its estimate's numbers, pinned as numbers)
SKIPPED_KEYS = frozenset({"provenance", "seconds", "message", "criterion", "note", "condition", "views_from",
                          "source", "set_argument"})
#: and keys holding a wall-clock time: a name with ``_ms`` (milliseconds are only ever
#: timings here: the learned features' ``inference_ms`` in the logs, the summary's
#: ``inference.median_ms`` / ``p95_ms``; its ``threads`` and ``frames`` are pinned)
TIMING_MARKS = ("_ms", "wall_time", "real_time_factor")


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


def command_text(argv: list[str]) -> str:
    """A header command as printed (the golden entry's name for it)."""
    return shlex.join(["drake-vs", *argv])


# --- the figures of a command's results ---------------------------------------------------

def _flatten(value, prefix: str, out: dict) -> None:
    """Dict keys joined by '.', list items of dicts by '[i]'; a list of plain values (or of
    lists of them) stays one figure; strings holding a path (they name where the test ran)
    and SKIPPED_KEYS are left out."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k not in SKIPPED_KEYS and not any(m in str(k) for m in TIMING_MARKS):
                _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list) and any(isinstance(v, dict) for v in value):
        for i, v in enumerate(value):
            _flatten(v, f"{prefix}[{i}]", out)
    elif isinstance(value, str) and os.sep in value:
        return
    else:
        out[prefix] = value


def _json(path: str):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def figures(argv: list[str], out: str) -> dict:
    """The pinned figures of the results folder ``out`` that command ``argv`` wrote."""
    got: dict = {}
    kind = argv[0]
    if kind == "run":
        _flatten(_json(os.path.join(out, "summary.json")), "", got)
    elif kind == "compare":
        comparison = _json(os.path.join(out, "comparison.json"))
        for row in comparison["rows"]:
            scheme = row["scheme"]
            _flatten(row, f"comparison.{scheme}", got)
            _flatten(_json(os.path.join(out, scheme, "summary.json")), scheme, got)
    elif kind == "analyze":
        _flatten(_json(os.path.join(out, "latency.json")), "", got)
    elif kind == "calibrate":
        name = {"camera": "calibration.json", "hand-eye": "hand_eye.json"}[argv[1]]
        _flatten(_json(os.path.join(out, name)), "", got)
    elif kind == "train":
        _flatten(_json(os.path.join(out, "model.json")), "", got)
    elif kind != "campaign":                 # a campaign's dry run: its exit code only
        raise AssertionError(f"no golden figures defined for 'drake-vs {kind}'")
    return got


def versions_of(commands: list[list[str]], base: str) -> dict | None:
    """The provenance versions of the scenario's first ``run`` (None without one)."""
    for argv in commands:
        if argv[0] == "run" and "--out" in argv:
            summary = os.path.join(base, argv[argv.index("--out") + 1], "summary.json")
            if os.path.exists(summary):
                return _json(summary).get("provenance", {}).get("versions")
    return None


# --- comparing with, and writing, the golden file -----------------------------------------

def load_golden() -> dict:
    if not os.path.exists(GOLDEN):
        return {}
    return _json(GOLDEN).get("scenarios", {})


def _differences(stored, new, where: str) -> list[str]:
    """Where ``new`` differs from ``stored`` beyond the tolerances, one line each."""
    def line(why=""):
        return f"{where}: stored {stored!r}, new {new!r}{why}"
    if isinstance(stored, list):
        if not isinstance(new, list) or len(new) != len(stored):
            return [line(" (not a list of the same length)")]
        return [d for i, (s, n) in enumerate(zip(stored, new)) for d in _differences(s, n, f"{where}[{i}]")]
    if isinstance(stored, bool) or stored is None or isinstance(stored, str):
        return [] if type(new) is type(stored) and new == stored else [line()]
    if isinstance(stored, int):
        return [] if isinstance(new, (int, float)) and not isinstance(new, bool) and new == stored else [line()]
    if isinstance(stored, float):
        if not isinstance(new, (int, float)) or isinstance(new, bool):
            return [line()]
        if math.isnan(stored) and math.isnan(new):
            return []
        if math.isclose(stored, new, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            return []
        return [line(f" (difference {new - stored:.3g}; tolerance rel {REL_TOL:g}, abs {ABS_TOL:g})")]
    return [line(" (unexpected type in the golden file)")]


def check_golden(name: str, results: list[dict]) -> None:
    """Fail, naming the scenario, command and figures, where ``results`` (one per header
    command: command, exit_code, figures) differ from the golden entry of scenario ``name``."""
    regenerate = f"(if the change is meant: {WRITE_ENV}=1, see the module docstring)"
    entry = load_golden().get(name)
    assert entry is not None, f"{name}: no golden entry in {os.path.relpath(GOLDEN, ROOT)} {regenerate}"
    stored = entry["commands"]
    assert [c["command"] for c in stored] == [r["command"] for r in results], (
        f"{name}: the header's commands {[r['command'] for r in results]} are not the golden "
        f"entry's {[c['command'] for c in stored]} {regenerate}")
    problems = []
    for old, new in zip(stored, results):
        head = f"{name}, `{new['command']}`"
        problems += _differences(old["exit_code"], new["exit_code"], f"{head}: exit code")
        for key, value in old["figures"].items():
            if key not in new["figures"]:
                problems.append(f"{head}: {key}: stored {value!r}, missing from the new results")
            else:
                problems += _differences(value, new["figures"][key], f"{head}: {key}")
    assert not problems, (f"{len(problems)} figure(s) differ from the golden results {regenerate}:\n"
                          + "\n".join(problems))


def write_golden(name: str, results: list[dict], versions: dict | None) -> None:
    """Replace scenario ``name``'s entry of the golden file (under a lock: xdist workers);
    ``versions``: a run's provenance versions (the code and libraries that wrote it)."""
    lock = os.open(os.path.dirname(GOLDEN), os.O_RDONLY)      # the folder: no lock file left
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        data = _json(GOLDEN) if os.path.exists(GOLDEN) else {}
        data["about"] = ("Golden results of every shipped scenario's header commands, written and "
                         "checked by tests/app/test_scenario_headers.py (its docstring says how to "
                         "regenerate them).")
        if versions:
            data["written_by"] = versions
        data.setdefault("scenarios", {})[name] = {"commands": results}
        data["scenarios"] = dict(sorted(data["scenarios"].items()))
        tmp = GOLDEN + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1, allow_nan=False)
            f.write("\n")
        os.replace(tmp, GOLDEN)
    finally:
        os.close(lock)                                          # (releases the lock)


def run_folder(path: str, tmp_path) -> str:
    """Where a scenario's commands write: DRAKE_VS_KEEP_RUNS/<stem> (fresh) or tmp_path."""
    keep = os.environ.get(KEEP_ENV)
    if not keep:
        return str(tmp_path)
    base = os.path.join(os.path.abspath(keep), os.path.splitext(os.path.basename(path))[0])
    if os.path.lexists(base):
        assert os.path.exists(os.path.join(base, KEEP_MARKER)), (
            f"{KEEP_ENV}: {base} exists and was not written by this test: not replacing it")
        shutil.rmtree(base)
    os.makedirs(base)
    with open(os.path.join(base, KEEP_MARKER), "w", encoding="utf-8") as f:
        f.write("results folders of tests/app/test_scenario_headers.py (replaced by its next run)\n")
    return base


def dry_run(argv: list[str], text: str) -> dict:
    """A campaign command's dry run (exit 0 expected): its result entry, no figures."""
    code = run_command(argv + ["--dry-run"])
    assert code == 0, argv
    return {"command": text, "exit_code": code, "figures": {}}


def run_command(argv: list[str]) -> int:
    """``cli.main(argv)``; a camera calibration with OpenCV on one thread: on its default
    thread pool cv2.calibrateCameraExtended's sums come in a varying order, and two runs of
    the same code differed (fa2fe6a, 2 cores: the estimate's cx by 4e-9 px, 1e-11 relative,
    its standard deviations by up to 2e-6 relative, std cx 0.175549917 .. 0.175550303);
    on one thread three runs were bit-identical."""
    if argv[:2] != ["calibrate", "camera"]:
        return cli.main(argv)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return cli.main(argv)
    finally:
        cv2.setNumThreads(threads)


# --- the tests ----------------------------------------------------------------------------

def test_timings_are_not_pinned():
    got = {}
    _flatten({"steps": 3, "inference": {"threads": 1, "frames": 3, "median_ms": 8.1, "p95_ms": 9.0},
              "provenance": {"wall_time_s": 1.0}, "run": {"real_time_factor": 2.0}}, "", got)
    assert got == {"steps": 3, "inference.threads": 1, "inference.frames": 3}


def test_every_scenario_has_a_header_command():
    assert SCENARIOS
    missing = [os.path.basename(p) for p in SCENARIOS if not header_commands(p)]
    assert not missing, f"scenario files without a 'drake-vs ...' line in their header: {missing}"


def test_every_scenario_has_golden_results():
    """Every shipped scenario has a golden entry with its header's commands, and the golden
    file names no scenario that is not shipped (quick: nothing runs)."""
    if os.environ.get(WRITE_ENV):
        pytest.skip(f"{WRITE_ENV} set: the golden file is being written")
    golden = load_golden()
    shipped = {os.path.basename(p): [command_text(a) for a in header_commands(p)] for p in SCENARIOS}
    missing = sorted(set(shipped) - set(golden))
    assert not missing, f"shipped scenarios without a golden entry in {GOLDEN}: {missing} ({WRITE_ENV}=1 writes them)"
    stale = sorted(set(golden) - set(shipped))
    assert not stale, f"golden entries of scenarios not shipped (any more): {stale}"
    changed = [n for n, cmds in shipped.items() if [c["command"] for c in golden[n]["commands"]] != cmds]
    assert not changed, f"scenarios whose header commands differ from their golden entry's: {changed}"


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=os.path.basename)
def test_header_command_runs_as_printed(path, tmp_path, monkeypatch):
    name = os.path.basename(path)
    base = run_folder(path, tmp_path)
    commands = header_commands(path)
    results = []                           # one per command: its exit code and figures
    if any(argv[0] == "train" for argv in commands):
        # a learned scenario: ``drake-vs train ... --out runs/MODEL`` then ``drake-vs run`` of a
        # scenario naming runs/MODEL (relative to the working folder): run both as printed in
        # a working folder of their own that sees diagrams/
        os.symlink(os.path.join(ROOT, "diagrams"), os.path.join(base, "diagrams"))
        monkeypatch.chdir(base)
        campaign = any(argv[0] == "campaign" for argv in commands)
        for argv in commands:
            text = command_text(argv)
            if argv[0] == "campaign":
                results.append(dry_run(argv, text))
                continue
            if argv[0] == "train":
                # a campaign's dry run needs the models to exist, not to be good: small ones
                argv = argv + ["--quiet"] + (["--views", "40", "--epochs", "1"] if campaign else [])
            expected = header_exit_code(path) if argv[0] == "run" else 0
            code = run_command(argv)
            assert code == expected, argv
            out = argv[argv.index("--out") + 1]
            assert os.listdir(os.path.join(base, out)), argv
            results.append({"command": text, "exit_code": code, "figures": figures(argv, out)})
    else:
        monkeypatch.chdir(ROOT)                  # the commands name diagrams/... from the root
        for argv in commands:
            text = command_text(argv)
            if argv[0] == "campaign":
                # a campaign's hundreds of runs are a benchmark (docs/campaigns.md, benchmarks/RESULTS.md):
                # here its file, every parameter's extremes and the command line are checked
                results.append(dry_run(argv, text))
                continue
            # each command into a folder of its own: the header's --out (runs/NAME) under base
            argv = list(argv)
            if "--out" in argv:
                i = argv.index("--out") + 1
                argv[i] = out = os.path.join(base, argv[i])
            else:
                out = os.path.join(base, "runs", os.path.splitext(name)[0])
                argv += ["--out", out]
            code = run_command(argv)
            assert code == 0, (argv, code)
            assert os.listdir(out), argv
            results.append({"command": text, "exit_code": code, "figures": figures(argv, out)})
    if os.environ.get(WRITE_ENV):
        write_golden(name, results, versions_of(commands, base))
    else:
        check_golden(name, results)


if __name__ == "__main__":
    # python tests/app/test_scenario_headers.py --write-golden [pytest arguments]
    args = sys.argv[1:]
    if "--write-golden" in args:
        args.remove("--write-golden")
        os.environ[WRITE_ENV] = "1"
    sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", os.path.abspath(__file__), *args]))
