"""Identify and validate recordings under the identification's rules as shipped and with
some of its constants set otherwise: what a change of rule moves, recording by recording.

    python benchmarks/rule_survey.py tests/data/*.parquet
    python benchmarks/rule_survey.py --set by_steps.AUTHORITY_OVER_SHAPER=0 tests/data/*.parquet

Each ``--set MODULE.NAME=VALUE`` (a module of ``cotsuav.identification``) is applied for a
second pass beside the first. One line per recording and axis: the structure, the shaper's
acceleration limit, the authority up / down (m/s^2) and its drag (1/s), the step errors of
the authority and the least of the other structures', and the mean / max MAPD of
``validate`` on the recording's own steps; with ``--set``, the set pass's line below it,
and lines that differ marked ``*``.
"""

from __future__ import annotations

import argparse
import importlib
import warnings

from cotsuav.dataset import read_dataset
from cotsuav.identification import ModelIdentifier
from cotsuav.validation import validate


def _rows(path: str) -> dict[str, str]:
    df = read_dataset(path)
    model = ModelIdentifier(n_bootstrap=0).fit(df, source=path).model_
    report = validate(model, df)[0]["axes"]
    rows = {}
    for axis, e in model["axes"].items():
        if axis not in report:
            continue
        errors = e.get("step_error") or {}
        others = [v for k, v in errors.items() if k != "authority" and isinstance(v, float)]
        rows[axis] = (
            f"{e['structure']:<18} limit {_num(e.get('accel_limit_mps2'))} "
            f"authority {_num(e.get('authority_up_mps2'))}/{_num(e.get('authority_down_mps2'))} "
            f"drag {_num(e.get('authority_drag_per_s'))} "
            f"step error authority {_num(errors.get('authority'), '.2g')} "
            f"least other {_num(min(others, default=None), '.2g')} "
            f"MAPD {report[axis]['mean_mapd_pct']:.2f} / {report[axis]['max_mapd_pct']:.2f} %"
        )
    return rows


def _num(x: object, fmt: str = ".2f") -> str:
    return "-" if not isinstance(x, float) else format(x, fmt)


def _apply(settings: list[str]) -> dict:
    """Set each ``MODULE.NAME=VALUE``; the values they had."""
    before = {}
    for item in settings:
        target, value = item.split("=", 1)
        module_name, name = target.rsplit(".", 1)
        module = importlib.import_module(f"cotsuav.identification.{module_name}")
        if not hasattr(module, name):
            raise SystemExit(f"rule_survey: {target}: no such constant")
        before[(module, name)] = getattr(module, name)
        setattr(module, name, type(before[(module, name)])(float(value)))
    return before


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--set", action="append", default=[], metavar="MODULE.NAME=VALUE")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the identification's notes on each recording
    for path in args.files:
        shipped = _rows(path)
        other = {}
        if args.set:
            before = _apply(args.set)
            try:
                other = _rows(path)
            finally:
                for (module, name), value in before.items():
                    setattr(module, name, value)
        for axis, row in shipped.items():
            if not args.set:
                print(f"  {path} {axis}: {row}")
                continue
            mark = "*" if other.get(axis) != row else " "
            print(f"{mark} {path} {axis}: {row}\n      set: {other.get(axis)}")


if __name__ == "__main__":
    main()
