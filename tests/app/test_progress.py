"""The progress line (drake_vs.app.progress): on a terminal only, never with --quiet."""
import io

from drake_vs.app import cli, progress, runner
from drake_vs.app.scenario import load_scenario
from support import scenario_path


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_simulation_reports_time_rate_and_eta_on_a_terminal_only():
    tty = Terminal()
    bar = progress.Progress(tty, min_interval=0.0)
    r = runner.run(scenario=scenario_path("ibvs_pixels.yaml"), progress=bar.simulation("ibvs_pixels"))
    bar.close()
    text = tty.getvalue()
    last = text.split("\r")[-3]               # the final state, before the line is cleared
    sc = load_scenario(scenario_path("ibvs_pixels.yaml"))
    total = (sc.stop.max_steps - 1) * sc.platform.period              # the last row's time
    assert r.summary["steps"] < sc.stop.max_steps                     # it stopped early: done
    assert last.startswith(f"ibvs_pixels  t {total:.2f} / {total:.2f} s  wall "), last
    assert "RTF" in last
    assert text.count("\r") > 10 and text.endswith("\r")           # many updates, then cleared
    for stream in (io.StringIO(), Terminal()):
        quiet = progress.Progress(stream, quiet=isinstance(stream, Terminal), min_interval=0.0)
        runner.run(scenario=scenario_path("ibvs_pixels.yaml"), progress=quiet.simulation("x"))
        quiet.close()
        assert stream.getvalue() == ""         # a pipe, or --quiet: nothing


def test_the_line_is_throttled():
    tty = Terminal()
    bar = progress.Progress(tty, min_interval=3600.0)
    report = bar.simulation("run")
    for k in range(100):
        report(k * 0.1, 10.0)
    report(10.0, 10.0)                         # the final state is always shown
    assert tty.getvalue().count("\r") == 2


def test_cli_quiet_and_piped_output_have_no_progress_line(capsys):
    code = cli.main(["run", scenario_path("ibvs_pixels.yaml"), "--quiet"])
    out = capsys.readouterr()
    assert code == 0 and "\r" not in out.err and "\r" not in out.out
    code = cli.main(["run", scenario_path("ibvs_pixels.yaml")])        # captured: not a terminal
    assert code == 0 and "\r" not in capsys.readouterr().err
