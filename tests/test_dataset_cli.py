"""The dataset contract at the CLI boundary: every bad input -> one line, exit 2, no output."""

from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.dataset import read_dataset, write_dataset

runner = CliRunner()


def _run(*args: str):
    return runner.invoke(app, list(args))


def _one_line_error(result, *needles: str) -> str:
    assert result.exit_code == 2, result.output
    text = result.output.strip()
    assert "Traceback" not in text
    assert len(text.splitlines()) == 1, text
    for n in needles:
        assert n in text, text
    return text


@pytest.fixture
def good(quick_builtin) -> pd.DataFrame:
    return quick_builtin.copy()


def _first_sine(df):
    return df.index[df["run"] == df.loc[df["kind"] == "sine", "run"].iloc[0]]


def _first_step(df):
    return df.index[df["run"] == df.loc[df["kind"] == "step", "run"].iloc[0]]


def _nan(df):
    df.loc[_first_sine(df)[10], "vel"] = np.nan
    return df


def _unsorted(df):
    idx = _first_sine(df)
    df.loc[idx[20], "t"], df.loc[idx[21], "t"] = df.loc[idx[21], "t"], df.loc[idx[20], "t"]
    return df


def _duplicate(df):
    idx = _first_sine(df)
    df.loc[idx[31], "t"] = df.loc[idx[30], "t"]
    return df


def _gap(df):
    idx = _first_sine(df)
    return df.drop(idx[100:110])


def _missing(df):
    return df.drop(columns=["cmd"])


def _bad_kind(df):
    df.loc[_first_sine(df), "kind"] = "chirp"
    return df


def _bad_axis(df):
    df.loc[_first_sine(df), "axis"] = "w"
    return df


def _short_sine(df):
    idx = _first_sine(df)  # 0.4 rad/s: two periods need 31 s
    return df.drop(idx[500:])


def _unsettled_step(df):
    idx = _first_step(df)
    return df.drop(idx[60:])


def _milliseconds(df):
    df["t"] = df["t"] * 1000.0
    return df


def _kmh(df):
    df["cmd"] = df["cmd"] * 3.6
    return df


CASES = {
    "nan": (_nan, "non-finite vel"),
    "unsorted": (_unsorted, "not sorted"),
    "duplicate": (_duplicate, "duplicate t"),
    "gap": (_gap, "gap"),
    "missing": (_missing, "missing column"),
    "kind": (_bad_kind, "unknown kind"),
    "axis": (_bad_axis, "unknown axis"),
    "short-sine": (_short_sine, "too short"),
    "unsettled-step": (_unsettled_step, "settled"),
    "t-in-ms": (_milliseconds, "seconds"),
    "km/h": (_kmh, "units"),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_bad_dataset_is_refused_in_one_line(tmp_path, good, case, suffix):
    breaker, needle = CASES[case]
    path = tmp_path / f"bad{suffix}"
    df = breaker(good)
    if suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        df.to_parquet(path, index=False)
    out = tmp_path / "model.json"
    _one_line_error(_run("identify", str(path), "--out", str(out), "--strict"), str(path), needle)
    assert not out.exists()
    assert not list(tmp_path.glob(".model.json*"))  # no temp file left behind


#: Cases that break one run only: without --strict that run is set aside and named.
ONE_RUN = ("nan", "unsorted", "duplicate", "gap", "short-sine", "unsettled-step")


@pytest.mark.parametrize("case", ONE_RUN)
def test_one_bad_run_is_set_aside_named_and_the_rest_identified(tmp_path, good, case):
    breaker, needle = CASES[case]
    bad_run = str(good.loc[(_first_step if "step" in case else _first_sine)(good)[0], "run"])
    path = tmp_path / "bad.parquet"
    breaker(good).to_parquet(path, index=False)
    out = tmp_path / "model.json"
    result = _run("identify", str(path), "--out", str(out))
    assert result.exit_code == 0, result.output
    warnings = [ln for ln in result.output.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1, result.output
    assert str(path) in warnings[0] and repr(bad_run) in warnings[0] and needle in warnings[0]
    model = json.loads(out.read_text())
    assert list(model["skipped_runs"]) == [bad_run]
    assert needle in model["skipped_runs"][bad_run]
    assert model["axes"]["x"]["gain"] == pytest.approx(1.16, rel=0.03)


def test_a_file_with_no_good_run_is_still_refused(tmp_path, good):
    path = tmp_path / "ms.parquet"
    _milliseconds(good).to_parquet(path, index=False)
    _one_line_error(_run("identify", str(path), "--out", str(tmp_path / "m.json")), "no usable run")


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    _one_line_error(_run("identify", str(empty), "--out", str(tmp_path / "m.json")), "empty")
    header_only = tmp_path / "header.csv"
    header_only.write_text("run,kind,axis,amplitude,omega,t,cmd,vel\n")
    _one_line_error(
        _run("identify", str(header_only), "--out", str(tmp_path / "m.json")), "no rows"
    )
    _one_line_error(_run("identify", str(tmp_path / "nope.csv"), "--out", "m.json"), "not found")


def test_bad_model_file_refused(tmp_path, quick_builtin_file):
    bad = tmp_path / "model.json"
    bad.write_text(
        json.dumps(
            {"axes": {"x": {"gain": -1, "time_constant_s": 0.5, "num": [1], "den": [0.5, 1]}}}
        )
    )
    _one_line_error(
        _run("validate", str(bad), quick_builtin_file, "--out", str(tmp_path / "v.json")),
        "gain must be a positive",
    )
    bad.write_text("{not json")
    _one_line_error(
        _run("validate", str(bad), quick_builtin_file, "--out", str(tmp_path / "v.json")),
        "not valid JSON",
    )
    assert not (tmp_path / "v.json").exists()


def test_roundtrip_csv_parquet(tmp_path, good):
    for suffix in (".csv", ".parquet"):
        p = tmp_path / f"d{suffix}"
        write_dataset(good, p)
        back = read_dataset(p)
        assert len(back) == len(good)
        np.testing.assert_allclose(back["vel"].to_numpy(), good["vel"].to_numpy(), rtol=1e-12)


def test_foreign_csv_written_with_plain_csv_module_identifies(tmp_path):
    """A dataset made without cotsuav: a first-order response written row by row."""
    k, tau, dt = 1.3, 0.4, 0.02
    a = np.exp(-dt / tau)
    path = tmp_path / "foreign.csv"
    rng = np.random.default_rng(7)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "vel", "cmd", "omega", "amplitude", "axis", "kind", "run"])  # any order
        for axis in ("x", "y", "z"):
            for i, omega in enumerate(np.geomspace(0.4, 15, 12)):
                n = int((6 + 3 * 2 * np.pi / omega) / dt)
                y = 0.0
                for j in range(n):
                    t = j * dt
                    u = 2.0 * np.sin(omega * t)
                    w.writerow(
                        [
                            f"{t:.2f}",
                            f"{y + rng.normal(0, 0.01):.5f}",
                            f"{u:.5f}",
                            f"{omega:.5f}",
                            "2",
                            axis,
                            "sine",
                            f"{axis}{i}",
                        ]
                    )
                    y = a * y + (1 - a) * k * u  # exact ZOH of k/(1+tau s)
            n = int(10 / dt)
            y = 0.0
            for j in range(n):
                u = 2.0 if j * dt >= 1.0 else 0.0
                w.writerow(
                    [f"{j * dt:.2f}", f"{y:.5f}", f"{u}", "", "2", axis, "step", f"{axis}-step"]
                )
                y = a * y + (1 - a) * k * u
    out = tmp_path / "model.json"
    result = _run("identify", str(path), "--out", str(out), "--gain-method", "joint")
    assert result.exit_code == 0, result.output
    model = json.loads(out.read_text())
    assert model["axes"]["z"]["gain"] == pytest.approx(k, rel=0.03)
    assert model["axes"]["z"]["time_constant_s"] == pytest.approx(tau, rel=0.03)
    v = tmp_path / "v.json"
    result = _run("validate", str(out), str(path), "--out", str(v))
    assert result.exit_code == 0, result.output
    assert json.loads(v.read_text())["overall"]["max_mapd_pct"] < 3


def test_unknown_vehicle_is_one_line(tmp_path):
    model = tmp_path / "model.json"
    from cotsuav.identification import paper_model, write_model

    write_model(paper_model(), model)
    for args in (
        ["acquire", "--vehicle", "nope", "--out", str(tmp_path / "d.parquet")],
        [
            "fly",
            "--model",
            str(model),
            "--vehicle",
            "nope",
            "--target",
            "1,1,2",
            "--out",
            str(tmp_path / "f"),
        ],
        ["mission", "--model", str(model), "--vehicle", "nope", "--out", str(tmp_path / "m")],
    ):
        _one_line_error(_run(*args), "unknown vehicle 'nope'")
    assert not list(tmp_path.glob("d.parquet*")) and not (tmp_path / "f").exists()


@pytest.fixture
def files(tmp_path):
    from cotsuav.identification import paper_model, write_model
    from cotsuav.stages import design_controller

    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    no_y = paper_model()
    del no_y["axes"]["y"]
    write_model(no_y, tmp_path / "no_y.json")
    zero_den = paper_model()
    zero_den["axes"]["x"]["den"] = [0, 0]
    write_model(zero_den, tmp_path / "zero_den.json")
    ctrl = design_controller(paper_model(), tune_pd_on=None)
    ctrl["smc"]["profiles"]["laden"]["x"]["a_max"] = float("nan")
    (tmp_path / "nan_amax.json").write_text(json.dumps(ctrl))  # json writes NaN as NaN
    ctrl["smc"]["profiles"]["laden"]["x"]["a_max"] = 1.0
    ctrl["smc"]["default_profile"] = "gentle"
    (tmp_path / "bad_default.json").write_text(json.dumps(ctrl))
    (tmp_path / "garbage.bin").write_bytes(np.random.default_rng(0).bytes(3000))
    return tmp_path


BAD_COMMANDS = [
    (["design", "{d}/no_y.json", "--out", "{d}/c.json"], "no model for axis y"),
    (["fly", "--model", "{d}/no_y.json", "--target", "1,1,2", "--out", "{d}/f"], "axis y"),
    (["validate", "{d}/zero_den.json", "{data}", "--out", "{d}/v.json"], "den is all zeros"),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--controller-file",
            "{d}/nan_amax.json",
            "--target",
            "1,1,2",
            "--out",
            "{d}/f",
        ],
        "a_max must be null or a finite number",
    ),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--controller-file",
            "{d}/bad_default.json",
            "--target",
            "1,1,2",
            "--out",
            "{d}/f",
        ],
        "default_profile 'gentle'",
    ),
    (["fly", "--model", "{d}/model.json", "--target", "1,1", "--out", "{d}/f"], "X,Y,Z"),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--target",
            "1,1,2",
            "--duration",
            "inf",
            "--out",
            "{d}/f",
        ],
        "--duration must be a finite number > 0",
    ),
    (
        ["fly", "--model", "{d}/model.json", "--target", "1,1,2", "--hold", "-1", "--out", "{d}/f"],
        "--hold must be",
    ),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--target",
            "1,1,2",
            "--wind-dir",
            "nan",
            "--out",
            "{d}/f",
        ],
        "--wind-dir must be a finite number",
    ),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--target",
            "1,1,2",
            "--takeoff-height",
            "-1",
            "--out",
            "{d}/f",
        ],
        "--takeoff-height",
    ),
    (
        ["fly", "--model", "{d}/model.json", "--target", "1,1,2", "--seed", "-1", "--out", "{d}/f"],
        "--seed",
    ),
    (
        [
            "fly",
            "--model",
            "{d}/model.json",
            "--target",
            "1,1,2",
            "--profile",
            "nope",
            "--controller-file",
            "{d}/nan_amax.json",
            "--out",
            "{d}/f",
        ],
        "a_max",
    ),
    (
        ["campaign", "--model", "{d}/model.json", "--controller", "", "--out", "{d}/c"],
        "--controller",
    ),
    (["mission", "--model", "{d}/model.json", "--layers", "3", "--out", "{d}/m"], "--layers"),
    (["identify", "{data}", "--settle-s", "nan", "--out", "{d}/m.json"], "--settle-s"),
    (["acquire", "--out", "{d}/data.txt"], "unknown file type"),
    (
        [
            "design",
            "{d}/model.json",
            "--tune-pd-on",
            "mavlink:tcp:127.0.0.1:9",
            "--out",
            "{d}/c.json",
        ],
        "tune on a simulator",
    ),
    (["import", "{d}/garbage.bin", "--out", "{d}/m.json"], "not a DataFlash log"),
]


@pytest.mark.parametrize(
    "args, needle", BAD_COMMANDS, ids=lambda a: a[0] if isinstance(a, list) else None
)
def test_bad_options_and_files_are_one_line_errors(files, quick_builtin_file, args, needle):
    args = [a.format(d=files, data=quick_builtin_file) for a in args]
    _one_line_error(_run(*args), needle)
    for out in ("f", "c", "m", "c.json", "v.json", "m.json", "data.txt"):
        assert not (files / out).exists(), out


def test_outputs_have_the_usual_file_mode(tmp_path, quick_builtin_file):
    import os

    out = tmp_path / "model.json"
    assert _run("identify", quick_builtin_file, "--out", str(out)).exit_code == 0
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_report_of_an_empty_folder_is_a_one_line_error(tmp_path):
    _one_line_error(_run("report", str(tmp_path)), str(tmp_path), "no model.json")
    assert not (tmp_path / "report.html").exists()


def test_a_warning_on_the_command_line_is_one_line_without_a_source_path(capsys):
    import warnings

    from cotsuav.cli import friendly

    @friendly
    def verb() -> int:
        warnings.warn("the position hold did not come to rest", stacklevel=2)
        return 7

    assert verb() == 7
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["warning: the position hold did not come to rest"], lines
    assert warnings.showwarning.__module__ == "warnings"  # put back after the verb
