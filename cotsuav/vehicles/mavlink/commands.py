"""The request / answer exchanges of a :class:`~.link.Link` with its autopilot: a command and
its COMMAND_ACK, a parameter set or read and its PARAM_VALUE, a message interval.

Each sends through the link's send lock and waits on the link's condition for what its I/O
thread records (``_acks``: command -> (result, local time received); ``_params``: name ->
(value, local time received)); an answer counts only if it came after the request it answers.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from ...errors import VehicleError
from .wire import RESULT_IN_PROGRESS, mav


class Exchanges:
    """Commands, parameters and message intervals over a link (mixed into
    :class:`~.link.Link`, which provides ``send``, ``wait_for``, ``target_system``,
    ``target_component``, ``url``, ``_acks`` and ``_params``)."""

    url: str
    target_system: int | None
    target_component: int | None
    _acks: dict[int, tuple[int, float]]
    _params: dict[str, tuple[float, float]]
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
        (it may round). ``param_type`` defaults to MAV_PARAM_TYPE_REAL32. Raises
        :class:`VehicleError` when no echo comes within ``timeout`` s (unknown parameter?).
        """
        kind = mav.MAV_PARAM_TYPE_REAL32 if param_type is None else param_type
        deadline = time.monotonic() + timeout
        while True:
            sent = time.monotonic()
            self.send(
                "param_set_send",
                self.target_system,
                self.target_component,
                name.encode("ascii"),
                float(value),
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
        """Ask for ``message_id`` at ``rate_hz`` (SET_MESSAGE_INTERVAL); the ACK result."""
        return self.command_long(
            mav.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, 1e6 / rate_hz), timeout=0.5, attempts=4
        )
