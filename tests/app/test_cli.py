"""The command line's own promises (drake_vs.app.cli): what --help lists is what a command
accepts; a run without --out says that it wrote nothing."""
import re

from drake_vs.app import cli
from drake_vs.app.scenario.schema import scheme_kinds
from support import scenario_path


def _listed_schemes(capsys) -> list[str]:
    try:
        cli.main(["compare", "--help"])
    except SystemExit:
        pass
    text = " ".join(capsys.readouterr().out.split())
    listed = re.search(r"comma-separated schemes: ([a-z0-9_, ]+?) \(", text)
    assert listed, text
    return [n.strip() for n in listed.group(1).split(",")]


def test_compare_help_lists_exactly_the_schemes_compare_accepts(capsys):
    listed = _listed_schemes(capsys)
    points = [name for name, kind in scheme_kinds().items() if not kind.textured]
    assert listed == points and len(points) >= 9          # every scheme that servos on points
    for name in scheme_kinds():
        if name in listed:
            cli._check_compare_schemes([name])                   # accepted: no error
        else:                                                    # refused at once, by name, exit 2
            code = cli.main(["compare", scenario_path("ibvs_four_points.yaml"), "--schemes", f"ibvs,{name}"])
            err = capsys.readouterr().err
            assert code == 2 and f"{name} VS has none" in err and ", ".join(listed) in err, err
    code = cli.main(["compare", scenario_path("ibvs_four_points.yaml"), "--schemes", "ibvs,nosuch"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown scheme 'nosuch'" in err and ", ".join(listed) in err, err


def test_run_without_out_says_it_wrote_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["run", scenario_path("ibvs_four_points.yaml"), "--no-plots", "--quiet", "--set", "stop.max_steps=20"]
    assert cli.main(argv) in (0, 1)
    out = capsys.readouterr().out
    assert cli.NO_OUT_LINE in out and "--out DIR" in out and "results in" not in out, out
    assert list(tmp_path.iterdir()) == []                        # and indeed nothing was written
    assert cli.main(argv + ["--out", str(tmp_path / "r")]) in (0, 1)
    out = capsys.readouterr().out
    assert "none written" not in out and f"results in     {tmp_path / 'r'}/" in out, out
