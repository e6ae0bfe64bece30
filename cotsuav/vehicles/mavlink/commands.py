"""The request / answer exchanges of a :class:`~.link.Link` with its autopilot: a command and
its COMMAND_ACK, a parameter set or read and its PARAM_VALUE, a message interval.

Each sends through the link's send lock and waits on the link's condition for what its I/O
thread records (``_acks``: command -> (result, local time received); ``_params``: name ->
(value, local time received, MAV_PARAM_TYPE)); an answer counts only if it came after the
request it answers.

Parameter values travel as a float. ArduPilot casts an integer parameter's value to it; PX4
sends its bits (MAVLink's "bytewise" encoding: an INT32 0 is 0.0, a 1 is 1.4e-45), so an
integer PX4 parameter is encoded so, with its own type (PX4 does not answer a PARAM_SET of the
wrong type): see :func:`encode_param`.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable

from ...errors import VehicleError
from .wire import RESULT_IN_PROGRESS, mav

_INT_FORMATS = {
    mav.MAV_PARAM_TYPE_INT8: "<b",
    mav.MAV_PARAM_TYPE_UINT8: "<B",
    mav.MAV_PARAM_TYPE_INT16: "<h",
    mav.MAV_PARAM_TYPE_UINT16: "<H",
    mav.MAV_PARAM_TYPE_INT32: "<i",
    mav.MAV_PARAM_TYPE_UINT32: "<I",
}


def encode_param(value: float, param_type: int, bytewise: bool) -> float:
    """The PARAM_SET float for ``value`` of a parameter of type ``param_type``: its bits for
    an integer type under ``bytewise`` encoding (PX4), else the value itself."""
    fmt = _INT_FORMATS.get(param_type)
    if not bytewise or fmt is None:
        return float(value)
    raw = struct.pack(fmt, int(round(value))).ljust(4, b"\0")
    return struct.unpack("<f", raw)[0]


def decode_param(raw: float, param_type: int, bytewise: bool) -> float:
    """The value a PARAM_VALUE float ``raw`` carries (inverse of :func:`encode_param`)."""
    fmt = _INT_FORMATS.get(param_type)
    if not bytewise or fmt is None:
        return float(raw)
    data = struct.pack("<f", raw)[: struct.calcsize(fmt)]
    return float(struct.unpack(fmt, data)[0])


class Exchanges:
    """Commands, parameters and message intervals over a link (mixed into
    :class:`~.link.Link`, which provides ``send``, ``wait_for``, ``target_system``,
    ``target_component``, ``url``, ``_acks`` and ``_params``)."""

    url: str
    target_system: int | None
    target_component: int | None
    _acks: dict[int, tuple[int, float]]
    _params: dict[str, tuple[float, float, int]]
    bytewise_params: bool
    send: Callable[..., None]
    wait_for: Callable[..., bool]

    def command_long(
        self, command: int, params: tuple[float, ...] = (), timeout: float = 1.0, attempts: int = 3
    ) -> int | None:
        """Send COMMAND_LONG to the autopilot and wait for its COMMAND_ACK; the result or None.

        Resent (confirmation 1, 2, ...) when no ACK comes within ``timeout`` s.
        """
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(attempts):
            sent = time.monotonic()
            self.send(
                "command_long_send",
                self.target_system,
                self.target_component,
                command,
                attempt,
                *p,
            )

            def acked(sent: float = sent) -> bool:
                ack = self._acks.get(command)
                return ack is not None and ack[1] >= sent and ack[0] != RESULT_IN_PROGRESS

            if self.wait_for(acked, timeout):
                return self._acks[command][0]
        return None

    def set_param(
        self, name: str, value: float, timeout: float = 3.0, param_type: int | None = None
    ) -> float:
        """Set autopilot parameter ``name`` (PARAM_SET) and wait for its PARAM_VALUE echo.

        Resent every 0.5 s until the echo comes; returns the value the autopilot reports
        (it may round). ``param_type`` defaults to the parameter's own (read first; REAL32
        when it does not answer). Raises :class:`VehicleError` when no echo comes within
        ``timeout`` s (unknown parameter?).
        """
        deadline = time.monotonic() + timeout
        kind = param_type
        if kind is None:
            if name not in self._params:
                self.get_param(name, timeout=min(1.0, timeout / 2))
            known = self._params.get(name)
            kind = mav.MAV_PARAM_TYPE_REAL32 if known is None else known[2]
        raw = encode_param(value, kind, self.bytewise_params)
        while True:
            sent = time.monotonic()
            self.send(
                "param_set_send",
                self.target_system,
                self.target_component,
                name.encode("ascii"),
                raw,
                kind,
            )

            def echoed(sent: float = sent) -> bool:
                got = self._params.get(name)
                return got is not None and got[1] >= sent

            if self.wait_for(echoed, min(0.5, max(deadline - sent, 0.0))):
                return self._params[name][0]
            if time.monotonic() >= deadline:
                raise VehicleError(
                    f"mavlink:{self.url}: no PARAM_VALUE echo for {name}={value:g} within "
                    f"{timeout:g} s (unknown parameter?)"
                )

    def get_param(self, name: str, timeout: float = 2.0) -> float | None:
        """Read autopilot parameter ``name`` (PARAM_REQUEST_READ); None if not answered."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            sent = time.monotonic()
            self.send(
                "param_request_read_send",
                self.target_system,
                self.target_component,
                name.encode("ascii"),
                -1,
            )

            def answered(sent: float = sent) -> bool:
                got = self._params.get(name)
                return got is not None and got[1] >= sent

            if self.wait_for(answered, min(0.5, max(deadline - sent, 0.0))):
                return self._params[name][0]
        return None

    def request_interval(self, message_id: int, rate_hz: float) -> int | None:
        """Ask for ``message_id`` at ``rate_hz`` (SET_MESSAGE_INTERVAL); the ACK result.

        Eight attempts: on a link that loses 20 % each way an attempt goes unanswered 36 % of
        the time, and four of them failed one clean-clone CI run (asked four times a flight:
        about 7 %); eight leave 0.03 % a request, and an autopilot that never answers (MAVLink
        2 signing) is named after 4 s instead of 2."""
        return self.command_long(
            mav.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, 1e6 / rate_hz), timeout=0.5, attempts=8
        )
