from __future__ import annotations

import numpy as np
import pytest

from cotsuav.dataset import (
    Run,
    read_dataset,
    runs_to_frame,
    step_onset,
    step_start,
    validate_dataset,
)
from cotsuav.errors import DataError
from cotsuav.identification import paper_model, transfer_functions
from cotsuav.validation import mapd, nrmse_fit, simulate, validate

from .conftest import first_order, tf_dataset


def test_mapd_matches_hand_calculation():
    g_exp = np.array([1.0, 2.0, 4.0, 0.01])
    g_sim = np.array([1.1, 1.8, 4.0, 3.0])
    # scale 4 m/s, cut 10 %: 0.01 is dropped; |0.1/1| + |0.2/2| + 0 over 3 samples.
    assert mapd(g_exp, g_sim, scale=4.0) == pytest.approx(100 * (0.1 + 0.1 + 0.0) / 3)
    # With no cut every non-zero sample counts: the 0.01 sample adds 29900 %.
    assert mapd(g_exp, g_sim, scale=4.0, near_zero=0.0) == pytest.approx(
        100 * (0.1 + 0.1 + 0.0 + 2.99 / 0.01) / 4
    )


def test_nrmse_fit_perfect_and_mean():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit(y, y) == pytest.approx(100.0)
    assert nrmse_fit(y, np.full(4, y.mean())) == pytest.approx(0.0)


def test_validate_true_model_scores_near_zero_and_wrong_model_does_not():
    truth = {a: first_order(1.16, 0.75) for a in "xy"} | {"z": first_order(0.98, 0.3)}
    df = tf_dataset(truth, noise=0.0)
    report, sims = validate(truth, df)
    assert report["overall"]["max_mapd_pct"] < 0.5
    wrong = {a: first_order(1.0, 0.75) for a in "xyz"}
    worse, _ = validate(wrong, df)
    # A 16 % gain error on x shows as ~14 % deviation once the step has settled.
    assert worse["axes"]["x"]["mean_mapd_pct"] > 10


def test_paper_model_on_default_vehicle(quick_builtin):
    report, _ = validate(transfer_functions(paper_model()), quick_builtin)
    assert 0 < report["overall"]["mean_mapd_pct"] < 12
    assert set(report["axes"]) == {"x", "y", "z"}


def _step_run(name: str, cmd: np.ndarray, vel: np.ndarray, amplitude: float) -> Run:
    t = np.arange(len(cmd)) * 0.02
    return Run(name, "step", "x", amplitude, float("nan"), t, cmd, vel)


def _lagged(cmd: np.ndarray, start: float = 0.0, tau_samples: float = 20.0) -> np.ndarray:
    """A first-order response to ``cmd`` from ``start`` (a settled vehicle)."""
    out, y = np.empty_like(cmd), start
    for k, u in enumerate(cmd):
        out[k] = y
        y += (u - y) / tau_samples
    return out


def test_pulse_and_non_zero_start_steps_pass_the_dataset_checks_and_bad_steps_do_not():
    n = 600
    k = np.arange(n)
    pulse = np.where((k >= 50) & (k < 480), 2.0, 0.0)  # back to zero 2.4 s before the end
    from_one = np.where(k >= 50, 3.0, 1.0)  # a 2 m/s step from 1 m/s
    good = [
        _step_run("pulse", pulse, _lagged(pulse), 2.0),
        _step_run("from-one", from_one, _lagged(from_one, start=1.0), 2.0),
    ]
    df = validate_dataset(runs_to_frame(good), "good.csv")
    assert df["run"].nunique() == 2 and df.attrs["skipped_runs"] == []
    assert step_onset(from_one, 2.0) == 50 and step_start(from_one, 2.0) == 1.0
    # Out and back, its reversal still ramping at the end (a slowly tuned autopilot): the out
    # level settled, so the run is a step; a pulse released too late to settle is not.
    ramp_back = np.where(k >= 300, -2.0, np.where(k >= 50, 2.0, 0.0))
    slow = _lagged(ramp_back)  # settled out, then a reversal at 0.5 m/s^2 (0.01 a sample)
    slow[300:] = np.maximum(-2.0, slow[299] - 0.01 * np.arange(1, n - 299))
    assert np.std(slow[-75:]) > 0.1 * 2.0  # the last level alone would not count as settled
    validate_dataset(runs_to_frame([_step_run("ramp-back", ramp_back, slow, 2.0)]), "ok.csv")
    late = np.where((k >= 50) & (k < n - 10), 2.0, 0.0)  # released too late to settle
    for run, needle in [
        (_step_run("late", late, _lagged(late), 2.0), "not settled"),
        (_step_run("wrong-height", from_one, _lagged(from_one, 1.0), 3.0), "command change 2"),
    ]:
        with pytest.raises(DataError, match=needle):
            validate_dataset(runs_to_frame([run]), "bad.csv")


def test_non_strict_read_sets_the_bad_run_aside_and_names_it(tmp_path, quick_builtin):
    df = quick_builtin.copy()
    steps = df.loc[df["kind"] == "step", "run"].unique()
    bad_rows = df.index[df["run"] == steps[0]]
    df.loc[bad_rows[10], "vel"] = np.nan
    path = tmp_path / "one-bad.parquet"
    df.to_parquet(path, index=False)
    with pytest.raises(DataError, match=rf"run '{steps[0]}': non-finite vel"):
        read_dataset(path)
    lenient = read_dataset(path, strict=False)
    assert lenient.attrs["skipped_runs"] == [(steps[0], "non-finite vel (NaN or inf) at sample 10")]
    assert set(lenient["run"]) == set(df["run"]) - {steps[0]}
    assert len(lenient) == len(df) - len(bad_rows)
    # Nothing usable left, or a problem of the whole file: still an error.
    df["vel"] = np.nan
    df.to_parquet(path, index=False)
    with pytest.raises(DataError, match=r"no usable run left \(\d+ set aside; run '"):
        read_dataset(path, strict=False)
    df.drop(columns=["vel"]).to_parquet(path, index=False)
    with pytest.raises(DataError, match="missing column"):
        read_dataset(path, strict=False)


def test_non_uniform_time_base_is_resampled():
    g = first_order(1.16, 0.75)
    rng = np.random.default_rng(5)
    t = np.cumsum(0.02 * (1.0 + 0.2 * rng.uniform(-1, 1, 600)))
    t -= t[0]
    u = np.where(t >= 1.0, 2.0, 0.0)
    t_step = t[np.argmax(u > 0)]
    exact = 2.0 * 1.16 * (1.0 - np.exp(-np.clip(t - t_step, 0.0, None) / 0.75))
    err = np.abs(simulate(g, t, u) - exact)
    # The step lands on the next point of the 20 ms grid: up to one period late at the
    # initial slope of 3.1 m/s^2, 0.06 m/s; 1 mm/s once the response has settled.
    assert err.max() < 0.07 and err[t > 6.0].max() < 1e-3


def test_a_reversal_scores_what_a_step_of_its_height_would():
    from cotsuav.dataset import step_changes
    from cotsuav.validation.validate import validate_runs

    # True: lag 0.4 s, dead time 0.2 s; the model's lag 0.5 s. Out and back: +1 m/s for 5 s,
    # then -1 m/s for 5 s; the same with the reversal spread over 3 samples (a resampled jump).
    t = np.arange(0, 11.0, 0.02)
    out_back = np.where(t >= 6.0, -1.0, np.where(t >= 1.0, 1.0, 0.0))
    ramped = out_back.copy()
    at = int(np.flatnonzero(t >= 6.0)[0])
    ramped[at : at + 3] = [0.5, 0.0, -0.5]
    true = {"num": [1.0], "den": [0.4, 1.0], "gain": 1.0, "delay_s": 0.2}
    entry = {"num": [1.0], "den": [0.5, 1.0], "gain": 1.0, "delay_s": 0.2}

    def run(name, cmd, amp, until=np.inf):
        keep = t < until
        return Run(
            name, "step", "x", amp, float("nan"), t[keep], cmd[keep], simulate(true, t, cmd)[keep]
        )

    assert step_changes(ramped, 1.0, 50) == [(at, 2.0)]  # one jump of 2 m/s, where it starts
    both, spread = validate_runs(entry, [run("a", out_back, 1.0), run("b", ramped, 1.0)])
    # a plain step of the reversal's height, over the 5 s the reversal is held
    (step,) = validate_runs(entry, [run("c", np.where(t >= 1.0, 2.0, 0.0), 2.0, until=6.0)])
    assert step["mapd_pct"] > 2.0  # the lag is wrong: the score sees it
    # out and back: two steps of that shape (1 and 2 m/s: the ratio is scale-free)
    assert both["mapd_pct"] == pytest.approx(step["mapd_pct"], rel=0.02)
    assert spread["mapd_pct"] == pytest.approx(both["mapd_pct"], rel=0.05)
    # taken from the run's start the reversal's response passes through zero: far more
    assert both["mapd_from_run_start_pct"] > 1.5 * both["mapd_pct"]
    assert step["mapd_pct"] == pytest.approx(step["mapd_from_run_start_pct"])  # one step
    # the near-zero cut is 0.1 of each step's own height: 2 m/s for the reversal
    vel = both_vel = simulate(true, t, out_back)
    back = (t >= 6.0) & (np.abs(both_vel - vel[at - 1]) >= 0.2)
    out = (t >= 1.0) & (t < 6.0) & (np.abs(vel) >= 0.1)
    assert both["samples"] == int(back.sum() + out.sum())


def test_a_later_step_starts_where_the_response_is_not_where_it_was():
    from cotsuav.mapd import _levels_at
    from cotsuav.validation.validate import validate_runs

    # A 0.6 s pulse on a 0.4 s lag: at the release the response is still rising. Its level
    # there is read where it is, not as the mean of the 0.5 s before (which lags), and the
    # measurement's noise is averaged out.
    t = np.arange(0, 6.0, 0.02)
    sim = 1.0 - np.exp(-np.clip(t - 1.0, 0.0, None) / 0.4)
    vel = 1.02 * sim + np.random.default_rng(0).normal(0.0, 0.02, t.size)
    a = int(np.flatnonzero(t >= 1.6)[0])
    window = (t >= 1.1) & (t < 1.6)
    assert abs(np.mean(vel[window]) - 1.02 * sim[a - 1]) > 0.1  # the mean is far from it
    e0, s0 = _levels_at(t, vel, sim, 50, a)
    assert s0 == sim[a - 1] and e0 == pytest.approx(1.02 * sim[a - 1], abs=0.015)
    cmd = np.where((t >= 1.0) & (t < 1.6), 1.0, 0.0)
    with pytest.raises(ValueError, match="not positive"):
        validate_runs(
            {"num": [1.0], "den": [0.4, 1.0], "gain": 1.0},
            [Run("x-pulse-1", "step", "x", -1.0, float("nan"), t, cmd, vel)],
        )
