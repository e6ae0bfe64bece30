from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.report.tables import PAPER


def test_demo_recovers_the_paper_models_within_10_percent(tmp_path):
    result = CliRunner().invoke(app, ["demo", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "paper vs cotsuav" in result.output
    model = json.loads((tmp_path / "model.json").read_text())
    for axis in "xyz":
        e = model["axes"][axis]
        assert e["gain"] == pytest.approx(PAPER[axis]["gain"], rel=0.10)
        assert e["time_constant_s"] == pytest.approx(PAPER[axis]["time_constant_s"], rel=0.10)
    report = json.loads((tmp_path / "validation.json").read_text())
    assert report["overall"]["max_mapd_pct"] > 0
    for name in ("spectral_analysis", "magnitude_plot", "step_response_x", "step_response_z"):
        png = tmp_path / "figures" / f"{name}.png"
        assert png.stat().st_size > 10_000, name
    # The field test: SMC on the identified model lands; PD is reported beside it.
    assert "field test: paper vs cotsuav" in result.output
    smc = json.loads((tmp_path / "fly" / "smc" / "metrics.json").read_text())
    assert smc["landed"] and smc["settle_to_bound_ratio"] > 1
    assert (tmp_path / "fly" / "pd" / "metrics.json").exists()
    assert (tmp_path / "fly" / "comparison.png").stat().st_size > 10_000
    # The shortened mission.
    mission = json.loads((tmp_path / "mission" / "mission.json").read_text())
    assert mission["totals"]["placed"] == 4 and mission["totals"]["dropped"] == 0
    assert (tmp_path / "mission" / "wall.png").exists()
    # The report: one page with the numbers just written and every figure, linked.
    html = (tmp_path / "report.html").read_text()
    assert f"{model['axes']['x']['gain']:.3f}" in html
    assert f"{report['overall']['max_mapd_pct']:.1f}" in html
    import re

    figures = re.findall(r'<img src="([^"]+)"', html)
    assert "fly/comparison.png" in figures and "mission/wall.png" in figures
    assert all((tmp_path / f).is_file() for f in figures)
    assert len(figures) == 8
