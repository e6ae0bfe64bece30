"""Rich tables for the terminal: model, validation, paper vs cotsuav."""

from __future__ import annotations

from rich.table import Table

#: The paper's published numbers (Section 4): models and step-validation MAPD.
PAPER = {
    "x": {"gain": 1.16, "time_constant_s": 0.75, "max_mapd_pct": 16.0},
    "y": {"gain": 1.16, "time_constant_s": 0.75, "max_mapd_pct": None},
    "z": {"gain": 0.98, "time_constant_s": 0.30, "max_mapd_pct": 12.0},
    "mean_mapd_pct": 9.0,
    "max_mapd_pct": 16.0,
}


def _f(value: float | None, fmt: str = ".3f") -> str:
    return "-" if value is None else format(value, fmt)


def with_ci(e: dict, key: str, fmt: str = ".3f") -> str:
    """``value [lo, hi]`` when the entry has a 95 % interval for ``key``."""
    value = e.get(key)
    if value is None:
        return "-"
    ci = (e.get("ci95") or {}).get(key)
    return f"{value:{fmt}}" + (f" [{ci[0]:{fmt}}, {ci[1]:{fmt}}]" if ci else "")


def authority_cell(e: dict) -> str:
    """``up [lo, hi] / down [lo, hi]`` of an entry's authority (at rest, with the drag that
    spends it at speed where it has one: ``less c [lo, hi] 1/s x v``); ``-`` without one."""
    keys = ("authority_up_mps2", "authority_down_mps2")
    if all(e.get(k) is None for k in keys):
        return "-"
    cell = " / ".join(with_ci(e, k, ".2f") for k in keys)
    if e.get("authority_drag_per_s") is None:
        return cell
    return cell + ", less " + with_ci(e, "authority_drag_per_s", ".2f") + " 1/s x v"


def shape_cell(e: dict) -> str:
    """The structure's own parameters: ``wn (rad/s) / zeta`` of a second order (with a zero
    too), ``kv / kp (1/s), T (s)`` of a tracking loop; ``-`` for the others."""
    if e.get("structure") == "tracking_loop":
        return (
            f"kv {e['velocity_gain_1_s']:.2f} / kp {e['position_gain_1_s']:.2f} 1/s, "
            f"T {e['accel_lag_s']:.3f} s"
        )
    if e.get("natural_frequency_rad_s"):
        return f"{e['natural_frequency_rad_s']:.2f} / {e['damping']:.2f}"
    return "-"


def accel_cell(e: dict) -> str:
    """The axis's acceleration limit with its interval, ``(authority)`` where it is the
    vehicle's own authority's (no shaper, ``accel_limit_from``); where a shaper's limit is
    above the authority (``accel_bound_from``), the authority's bound beside it."""
    # the limits' interval stands beside them (accel_limit_ci95), not in ci95
    ci95 = {"accel_limit_mps2": e.get("accel_limit_ci95"), **(e.get("ci95") or {})}
    cell = with_ci({**e, "ci95": ci95}, "accel_limit_mps2", ".2f")
    if e.get("accel_limit_from") == "authority":
        return f"{cell} (authority)"
    if e.get("accel_bound_from") == "authority":
        cell = f"{cell}; {e['accel_bound_mps2']:.2f} (authority)"
    return cell


def model_table(model: dict) -> Table:
    t = Table(title="Identified model")
    for col in (
        "axis",
        "structure",
        "K [95 %]",
        "tau (s) [95 %]",
        "delay (s) [95 %]",
        "wn (rad/s) / zeta; loop",
        "accel limit; bound (m/s^2)",
        "authority up / down (m/s^2), drag (1/s)",
        "paper's steps K / tau",
        "LTI",
    ):
        t.add_column(col)
    for axis, e in model["axes"].items():
        paper = e.get("paper") or (e if model.get("method") == "paper" else None)
        t.add_row(
            axis,
            e["structure"],
            with_ci(e, "gain"),
            with_ci(e, "time_constant_s"),
            with_ci(e, "delay_s"),
            shape_cell(e),
            accel_cell(e),
            authority_cell(e),
            f"{paper['gain']:.3f} / {paper['time_constant_s']:.3f}" if paper else "-",
            "pass" if e["lti"]["passed"] else "[yellow]gated[/]",
        )
    excluded = model.get("excluded_runs") or {}
    t.caption = (
        f"x and y share one model: {'yes' if model.get('xy_shared') else 'no'}; "
        f"method: {model.get('method', 'paper')}; "
        f"{len(excluded)} sine run(s) kept out of the linear fit (excluded_runs)"
    )
    return t


def validation_table(report: dict) -> Table:
    t = Table(title="Step validation")
    floor = all("mean_floor_mapd_pct" in a for a in report["axes"].values())
    cols = ["axis", "runs", "mean MAPD (%)", "max MAPD (%)", "mean fit (%)"]
    for col in cols + (["floor mean / max (%)"] if floor else []):
        t.add_column(col)
    for axis, a in report["axes"].items():
        cells = [
            axis,
            str(a["runs"]),
            _f(a["mean_mapd_pct"], ".1f"),
            _f(a["max_mapd_pct"], ".1f"),
            _f(a["mean_nrmse_fit_pct"], ".1f"),
        ]
        if floor:
            cells.append(
                f"{_f(a['mean_floor_mapd_pct'], '.1f')} / {_f(a['max_floor_mapd_pct'], '.1f')}"
            )
        t.add_row(*cells)
    o = report["overall"]
    t.add_row(
        "all",
        str(len(report["runs"])),
        _f(o["mean_mapd_pct"], ".1f"),
        _f(o["max_mapd_pct"], ".1f"),
        _f(o["mean_nrmse_fit_pct"], ".1f"),
        *([""] if floor else []),
    )
    return t


def paper_comparison(model: dict, report: dict) -> Table:
    """The demo's table: the paper's numbers beside ours."""
    t = Table(title="paper vs cotsuav")
    for col in ("quantity", "paper", "cotsuav", "diff", "cotsuav, paper's steps"):
        t.add_column(col)
    for axis in ("x", "y", "z"):
        if axis not in model["axes"]:
            continue
        e = model["axes"][axis]
        for key, label in (("gain", "K"), ("time_constant_s", "tau (s)")):
            ref, ours = PAPER[axis][key], e[key]
            steps = (e.get("paper") or {}).get(key)
            t.add_row(
                f"{axis}: {label}",
                _f(ref, ".2f"),
                with_ci(e, key),
                f"{100 * (ours / ref - 1):+.1f} %",
                _f(steps),
            )
        if axis in report["axes"]:
            a = report["axes"][axis]
            t.add_row(
                f"{axis}: mean / max MAPD (%)",
                f"- / {_f(PAPER[axis]['max_mapd_pct'], '.0f')}",
                f"{a['mean_mapd_pct']:.1f} / {a['max_mapd_pct']:.1f}",
                "",
                "",
            )
    o = report["overall"]
    t.add_row(
        "all: mean / max MAPD (%)",
        f"{PAPER['mean_mapd_pct']:.0f} / {PAPER['max_mapd_pct']:.0f}",
        f"{o['mean_mapd_pct']:.1f} / {o['max_mapd_pct']:.1f}",
        "",
        "",
    )
    return t


def controller_table(ctrl: dict) -> Table:
    t = Table(title="Controller gains")
    for col in (
        "controller",
        "axis",
        "lambda (1/s)",
        "k_s (m/s2)",
        "q (1/s)",
        "phi (m/s)",
        "u_max (m/s)",
        "a_max (m/s2)",
    ):
        t.add_column(col)
    for name, axes in ctrl["smc"]["profiles"].items():
        for axis, g in axes.items():
            t.add_row(
                f"smc {name}",
                axis,
                _f(g["lambda"]),
                _f(g["k_s"]),
                _f(g["q"]),
                _f(g["phi"]),
                _f(g["u_max"], ".1f"),
                _f(g["a_max"], ".1f"),
            )
    for axis, g in ctrl.get("pd", {}).get("axes", {}).items():
        t.add_row(
            "pd", axis, f"kp {g['kp']:.3f}", f"kd {g['kd']:.3f}", "", "", _f(g["u_max"], ".1f"), ""
        )
    return t


def flight_table(results: dict[str, dict]) -> Table:
    t = Table(title="Point-to-point flight")
    for col in (
        "ctrl",
        "landed",
        "settle (s)",
        "land (s)",
        "bound (s)",
        "settle/bound",
        "rms x/y/z (m)",
    ):
        t.add_column(col)
    for kind, m in results.items():
        rms = m["rms_error_m"]
        t.add_row(
            kind,
            "yes" if m["landed"] else "[red]no[/]",
            _f(m["settle_time_s"], ".1f"),
            _f(m["land_time_s"], ".1f"),
            _f(m["time_optimal_bound_s"], ".2f"),
            _f(m["settle_to_bound_ratio"], ".2f"),
            f"{rms['x']:.2f}/{rms['y']:.2f}/{rms['z']:.2f}",
        )
    return t


def campaign_table(summary: dict) -> Table:
    where = f" on {summary['vehicle']}" if summary.get("vehicle") else ""
    t = Table(title=f"Campaign: {summary['cases']} cases{where}")
    for col in (
        "controller",
        "flown",
        "failed",
        "success",
        "settle p50 (s)",
        "p90 (s)",
        "p99 (s)",
        "settle/bound p50",
        "p90",
    ):
        t.add_column(col)
    reasons = []
    for kind, s in summary["controllers"].items():
        p = s["settle_time_s"]
        t.add_row(
            kind,
            str(s.get("flown", "-")),
            str(s.get("failed", 0)),
            _f(None if s["success_rate"] is None else 100 * s["success_rate"], ".1f") + " %",
            _f(p["p50"], ".1f"),
            _f(p["p90"], ".1f"),
            _f(p["p99"], ".1f"),
            _f(s["settle_to_bound_p50"], ".2f"),
            _f(s.get("settle_to_bound", {}).get("p90"), ".2f"),
        )
        reasons += [f"{kind}: {n} failed: {why}" for why, n in s.get("failure_reasons", {}).items()]
    if reasons:
        t.caption = "\n".join(reasons)
    return t


#: The paper's field test (Section 6): times from the start of the flight (s).
PAPER_FIELD = {"smc_settle_s": 23.0, "smc_land_s": 28.0, "pd_settled_within_50_s": False}


def field_test_comparison(flights: dict[str, dict]) -> Table:
    """The paper's field-test numbers beside ours (times from the start of the flight)."""
    t = Table(title="field test: paper vs cotsuav (times from the start of the flight)")
    for col in ("quantity", "paper", "cotsuav"):
        t.add_column(col)
    smc, pd_ = flights.get("smc"), flights.get("pd")

    def settled_at(m: dict) -> str:
        if not m["landed"]:
            return "never"
        return f"{m['move_start_s'] + m['settle_time_s']:.1f} s"

    if smc:
        t.add_row("SMC settles in +-8 cm", f"~{PAPER_FIELD['smc_settle_s']:.0f} s", settled_at(smc))
        t.add_row(
            "SMC lands",
            f"~{PAPER_FIELD['smc_land_s']:.0f} s",
            _f(smc["land_time_s"], ".1f") + " s" if smc["landed"] else "never",
        )
    if pd_:
        within = pd_["landed"] and pd_["move_start_s"] + pd_["settle_time_s"] <= 50.0
        t.add_row("PD settles within 50 s", "no", "yes" if within else "no")
        t.add_row("PD settles in +-8 cm", "not within 50 s", settled_at(pd_))
    return t


def mission_table(report: dict) -> Table:
    tot = report["totals"]
    t = Table(title="Brick-wall mission")
    t.add_column("quantity")
    t.add_column("value")
    t.add_row(
        "placed / dropped / skipped", f"{tot['placed']} / {tot['dropped']} / {tot['skipped']}"
    )
    for reason, count in tot["skipped_reasons"].items():
        t.add_row("  skipped", f"{count}: {reason}")
    err = tot["max_abs_placement_error_m"]
    t.add_row("worst placement error (per axis)", "-" if err is None else f"{100 * err:.1f} cm")
    t.add_row(
        "mission time",
        f"{tot['total_time_s']:.0f} s "
        f"({'within' if tot['within_30_minutes'] else 'over'} the 30-minute limit)",
    )
    t.add_row(
        "mean time per brick",
        _f(tot["mean_time_per_brick_s"], ".1f") + " s (a leading team planned 40 s)",
    )
    return t
