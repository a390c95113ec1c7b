"""log.csv and summary.json (drake_vs.app.output.results): times, integer columns, empty cells."""
import numpy as np
import pytest

from drake_vs.app import runner
from drake_vs.app.output import results
from support import scenario_path


def test_free_flying_rows_are_at_k_T_and_integer_columns_are_integers(tmp_path):
    r = runner.run(scenario=scenario_path("ibvs_pixels.yaml"), out_dir=str(tmp_path / "r"),
                   make_plots=False)
    T = r.summary["period"]
    np.testing.assert_allclose(r.log["t"], np.arange(len(r.log["t"])) * T, atol=1e-12)
    lines = (tmp_path / "r" / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    for line in lines[1:]:
        cell = dict(zip(header, line.split(",")))
        for name in ("step", "valid", "scheme", "visible0"):
            assert cell[name].isdigit(), (name, cell[name])


def test_an_integer_column_never_holds_a_fraction(tmp_path):
    path = str(tmp_path / "log.csv")
    results.write_log_csv(path, ["t", "step", "visible0"], np.array([[0.5, 1.0, np.nan]]))
    assert open(path).read().splitlines()[1] == "0.5,1,"
    with pytest.raises(ValueError, match="integer"):
        results.write_log_csv(path, ["t", "step"], np.array([[0.5, 1.5]]))
