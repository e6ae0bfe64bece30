"""PX4 SITL with its built-in simulator SIH as a launched process (see :mod:`.launcher`)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..errors import ConfigError
from .launcher import SitlProcess


class PX4SIH(SitlProcess):
    """PX4 SITL with its built-in simulator SIH (quadrotor ``sihsim_quadx``), real time.

    Parameters
    ----------
    binary, instance, workdir, stop_timeout_s
        See :class:`SitlProcess`; the binary is looked up in ``$COTSUAV_PX4_BINARY``, then
        ``px4`` on PATH. Its ROMFS is ``binary/../etc``.
    boot_params : dict, optional
        Parameters PX4 sets as it boots (``PX4_PARAM_<NAME>``), before a module reads them:
        the estimator's (EKF2_HGT_REF by PARAM_SET once left the height 489 m off).
    """

    name = "PX4 SIH"
    env_var = "COTSUAV_PX4_BINARY"
    default_binary = "px4"

    def __init__(
        self,
        binary: str | os.PathLike[str] | None = None,
        instance: int = 0,
        workdir: str | os.PathLike[str] | None = None,
        stop_timeout_s: float = 5.0,
        boot_params: dict[str, float] | None = None,
    ) -> None:
        super().__init__(binary, instance, workdir, stop_timeout_s)
        self.boot_params = dict(boot_params or {})
        self.romfs = self.binary.parent.parent / "etc"
        if not (self.romfs / "init.d-posix").is_dir():
            raise ConfigError(
                f"{self.romfs}: PX4 ROMFS not found beside the binary (expected bin/../etc)"
            )

    @property
    def port(self) -> int:
        """The UDP port its offboard link sends to (14540 + N)."""
        return 14540 + self.instance

    @property
    def url(self) -> str:
        return f"udpin:127.0.0.1:{self.port}"

    def _environment(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("PX4_PARAM_")}
        params = {f"PX4_PARAM_{k}": _param_text(v) for k, v in self.boot_params.items()}
        return {**env, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim", **params}

    def _prepare(self, workdir: Path) -> None:
        """PX4's start-up script runs its modules through ``px4-NAME`` links beside the
        binary (on its PATH). A copy that turned those links into plain files gets a
        ``bin/`` of fresh links in the scratch directory, and PX4 is started from there."""
        bindir = self.binary.parent
        probe = bindir / "px4-param"
        self._exe = self.binary
        if probe.is_symlink() or (probe.is_file() and os.access(probe, os.X_OK)):
            return
        listing = bindir / "commands.txt"
        names = (
            listing.read_text().split()
            if listing.is_file()
            else [p.name for p in bindir.glob("px4-*") if p.name != "px4-alias.sh"]
        )
        shim = workdir / "bin"
        shim.mkdir()
        (shim / "px4").symlink_to(self.binary)
        for name in names:
            if re.fullmatch(r"px4-[A-Za-z0-9_]+", name):
                (shim / name).symlink_to(self.binary)
        if (bindir / "px4-alias.sh").is_file():
            (shim / "px4-alias.sh").symlink_to(bindir / "px4-alias.sh")
        self._exe = shim / "px4"

    def _command(self) -> list[str]:
        return [
            str(self._exe),
            "-d",
            "-w",
            str(self.workdir),
            "-i",
            str(self.instance),
            str(self.romfs),
        ]

    def logs(self) -> list[Path]:
        """Its onboard ULog files (``log/**/*.ulg``)."""
        return sorted(self.workdir.glob("log/**/*.ulg")) if self.workdir else []


def _param_text(value: float) -> str:
    """A value as PX4's ``param set`` reads it (an integer parameter's not as ``2.0``)."""
    number = float(value)
    return str(int(number)) if number.is_integer() else repr(number)
