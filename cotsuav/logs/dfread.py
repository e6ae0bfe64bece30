"""Read an ArduPilot DataFlash log with pymavlink's DFReader, quietly, and what the log says
about itself: the firmware, the bytes skipped as corrupt, a cut end, armed and airborne.

ArduPilot's records of the flight state (``libraries/AP_Logger``):

* ``ARM`` (``ArmState`` 1 armed, 0 disarmed), written at each arming and disarming;
* ``EV`` events: ``Id`` 10 ARMED, 11 DISARMED, 18 LAND_COMPLETE, 28 NOT_LANDED.

A log started on arming (ArduPilot's default, ``LOG_DISARMED`` = 0) misses the arming
record itself: the state before the first record is the opposite of that record's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LogError
from .quiet import silenced
from .series import state_at

#: Every DataFlash message starts with these two bytes.
DATAFLASH_MAGIC = bytes([0xA3, 0x95])
EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE, EV_NOT_LANDED = 10, 11, 18, 28
#: Firmware banners in MSG (ArduCopter V4.0.3, APM:Copter V3.6.12, ...).
FIRMWARE = re.compile(r"^(Ardu\w+|APM:\w+)\s+V\d[\w.\-]*(\s+\([0-9a-f]+\))?")


@dataclass
class DataFlashLog:
    """The messages read, by type, and what the file itself tells."""

    msgs: dict[str, list]
    size: int
    skipped_bytes: int = 0
    cut_bytes: int = 0
    firmware: str | None = None
    events: list[tuple[float, str, bool]] = field(default_factory=list)


def read_messages(name: str, types: tuple[str, ...]) -> DataFlashLog:
    """Read the messages of ``types`` from DataFlash file ``name`` (pymavlink's output on
    corrupt bytes silenced; the bytes outside any whole message counted)."""
    from pymavlink import DFReader

    path = Path(name)
    if not path.exists():
        raise LogError(f"{name}: file not found")
    if path.stat().st_size == 0:
        raise LogError(f"{name}: file is empty")
    with path.open("rb") as fh:
        if fh.read(2) != DATAFLASH_MAGIC:
            raise LogError(
                f"{name}: not a DataFlash log (no 0xA3 0x95 message header at the start)"
            )
    wanted = (*types, "MSG", "VER", "ARM", "EV")
    out: dict[str, list] = {k: [] for k in wanted}
    log = None
    try:
        with silenced():
            log = DFReader.DFReader_binary(name, zero_time_base=False)
            covered, end = _coverage(log)
            while (m := log.recv_match(type=list(wanted))) is not None:
                out[m.get_type()].append(m)
    except Exception as exc:  # DFReader raises several types on a corrupt file
        raise LogError(
            f"{name}: not a readable DataFlash log ({type(exc).__name__}: {exc})"
        ) from None
    finally:
        if log is not None:  # DFReader keeps the file and its memory map open until closed
            try:
                log.close()
            except (OSError, ValueError, BufferError):
                pass
    size = int(log.data_len)
    cut = max(0, size - end) if end < size and size - end < 512 else 0
    result = DataFlashLog(out, size, max(0, size - covered - cut), cut)
    result.firmware = firmware(out)
    result.events = _flight_events(out)
    return result


def _coverage(log) -> tuple[int, int]:
    """Bytes in whole indexed messages, and where the last whole message ends."""
    covered, end = 0, 0
    for mtype, offsets in enumerate(log.offsets):
        fmt = log.formats.get(mtype)
        if fmt is None or not offsets:
            continue
        stops = np.asarray(offsets, dtype=np.int64) + fmt.len
        whole = stops <= log.data_len
        covered += int(whole.sum()) * fmt.len
        if whole.any():
            end = max(end, int(stops[whole].max()))
    return covered, end


def firmware(msgs: dict[str, list]) -> str | None:
    """The firmware named in the log (``VER.FWS``, else the first MSG banner)."""
    for m in msgs.get("VER", []):
        text = str(getattr(m, "FWS", "")).strip()
        if text:
            return text
    for m in msgs.get("MSG", []):
        found = FIRMWARE.match(str(getattr(m, "Message", "")).strip())
        if found:
            return found.group(0)
    return None


def _flight_events(msgs: dict[str, list]) -> list[tuple[float, str, bool]]:
    """(time since boot in s, ``armed`` or ``landed``, value), in time order."""
    out = [(m.TimeUS / 1e6, "armed", int(m.ArmState) != 0) for m in msgs["ARM"]]
    codes = {
        EV_ARMED: ("armed", True),
        EV_DISARMED: ("armed", False),
        EV_LAND_COMPLETE: ("landed", True),
        EV_NOT_LANDED: ("landed", False),
    }
    out += [(m.TimeUS / 1e6, *codes[int(m.Id)]) for m in msgs["EV"] if int(m.Id) in codes]
    return sorted(out, key=lambda e: e[0])


def flying_mask(events: list[tuple[float, str, bool]], t: np.ndarray) -> np.ndarray | None:
    """Armed and airborne at times ``t`` from the ARM / EV records; None without records."""
    if not events:
        return None
    mask = np.ones(len(t), dtype=bool)
    for key, airborne_when in (("armed", True), ("landed", False)):
        rows = [(tt, v) for tt, k, v in events if k == key]
        if not rows:
            continue
        times = np.array([r[0] for r in rows])
        values = np.array([r[1] for r in rows])
        state = state_at(times, values, t, before=not values[0])
        mask &= state == airborne_when
    return mask
