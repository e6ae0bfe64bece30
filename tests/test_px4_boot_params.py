"""PX4 SIH takes its parameters as it boots (PX4_PARAM_<NAME>), before its modules read them,
and the px4-sih vehicle boots with the height estimate on SIH's range finder unless told."""

from __future__ import annotations

import os

import numpy as np

from cotsuav.vehicles.px4_launcher import PX4SIH
from cotsuav.vehicles.sitl import PX4SIHVehicle


def _fake_px4(tmp_path):
    (tmp_path / "etc" / "init.d-posix").mkdir(parents=True)
    (tmp_path / "bin").mkdir()
    binary = tmp_path / "bin" / "px4"
    binary.write_text("#!/bin/sh\nexit 0\n")
    binary.chmod(0o755)
    return binary


def test_boot_parameters_reach_px4s_start_up_script_as_it_reads_them(tmp_path, monkeypatch):
    monkeypatch.setenv("PX4_PARAM_MPC_XY_VEL_P_ACC", "9")  # the caller's own: not inherited
    boot = {"EKF2_HGT_REF": 2, "MPC_ACC_HOR": 1.5, "SIH_WIND_N": np.float64(-2.3), "A": 2.0}
    env = PX4SIH(binary=_fake_px4(tmp_path), boot_params=boot)._environment()
    params = {k: v for k, v in env.items() if k.startswith("PX4_PARAM_")}
    # an integer parameter as "2" (PX4's param set refuses "2.0" for an INT32), floats whole
    assert params == {
        "PX4_PARAM_EKF2_HGT_REF": "2",
        "PX4_PARAM_MPC_ACC_HOR": "1.5",
        "PX4_PARAM_SIH_WIND_N": "-2.3",
        "PX4_PARAM_A": "2",
    }
    assert env["PX4_SIM_MODEL"] == "sihsim_quadx" and env["PATH"] == os.environ["PATH"]


def test_the_px4_sih_vehicle_boots_on_the_range_finders_height_unless_told(tmp_path):
    binary = str(_fake_px4(tmp_path))
    default = PX4SIHVehicle(binary=binary, params={"MPC_ACC_HOR": 3.0})
    assert default.process.boot_params == {
        "EKF2_HGT_REF": 2,
        "EKF2_RNG_CTRL": 2,
        "MPC_ACC_HOR": 3.0,
    }
    told = PX4SIHVehicle(binary=binary, params={"EKF2_HGT_REF": 1})  # back on the GPS
    assert told.process.boot_params["EKF2_HGT_REF"] == 1
