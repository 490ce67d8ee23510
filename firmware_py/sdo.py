"""The controller's SDO client: canopen's own :class:`~canopen.sdo.SdoClient`, waiting by pumping the loop.

canopen's client sends a request through its ``network`` and then blocks on a queue that its
Notifier thread fills. A Notifier thread cannot be used here: in lockstep the in-process rig is
serviced in the controller's own thread while the controller waits, and every frame must go
through the loop's send and dispatch so that the trace sees it in bus order. So the client is
given a network that sends through the loop (:meth:`~canrig.firmware_py.loop.ControlLoop._send`),
and its one blocking point, :meth:`SdoClient.read_response`, first pumps the loop until the
response has been dispatched (or the loop's clock passes the timeout). Everything else — the
expedited and segmented protocol, toggle bits, abort frames, encoding by the object dictionary —
is the library's. The transfer is strictly request/response, so the frames are the same on every
run and every transport.

A request that gets no answer is sent again, up to ``attempts`` times in all (canopen's own
``MAX_RETRIES``), as any master's client does on a bus that loses a frame now and then. The retry
does not make the trace depend on timing: in lockstep the in-process drive is serviced while the
client waits, so a lost answer is known at once (the drive is idle and nothing came back) and the
request goes out again with no wall-clock wait; in real time (or across a process boundary) the
client waits ``timeout_s`` of the loop's clock per attempt, as any master's does. Every attempt's
outcome is kept in :attr:`LoopSdoClient.attempts` for the refusal line.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can
from canopen.sdo.client import SdoClient
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

__all__ = ["LoopSdoClient"]


class _LoopNetwork:
    """What :class:`SdoClient` calls ``network``: sending goes through the loop."""

    def __init__(self, send: Callable[[can.Message], None]) -> None:
        self._send = send

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self._send(can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False))


class LoopSdoClient(SdoClient):  # type: ignore[misc]  # canopen is read as Any (pyproject: follow_imports = skip)
    """SDO client of drive *node_id* on the loop's thread.

    :param node_id: the drive node (requests on 0x600 + n, responses on 0x580 + n).
    :param od: the drive's object dictionary (canopen).
    :param send: sends one frame through the loop (recorded in the trace).
    :param pump: ``pump(done, timeout_s) -> bool``: receive and dispatch frames until ``done()``
        or the timeout; the loop's dispatch calls :meth:`on_response` for 0x580 + n.
    :param timeout_s: how long to wait for each response (s, the loop's clock).
    :param attempts: requests sent in all before the transfer is given up (>= 1).
    """

    MAX_RETRIES = 1  # canopen counts attempts here; set per client from *attempts*
    RETRY_DELAY = 0.0

    def __init__(
        self,
        node_id: int,
        od: Any,
        send: Callable[[can.Message], None],
        pump: Callable[[Callable[[], bool], float], bool],
        timeout_s: float,
        attempts: int = 1,
    ) -> None:
        if attempts < 1:
            raise ValueError(f"attempts = {attempts}: must be >= 1")
        super().__init__(0x600 + node_id, 0x580 + node_id, od)
        self.network = _LoopNetwork(send)
        self.RESPONSE_TIMEOUT = timeout_s
        self.MAX_RETRIES = attempts
        self._pump = pump
        #: What became of each attempt of the last request (``"no response"``, ``"answered"``).
        self.attempts: list[str] = []
        #: Requests sent again after an attempt got no answer (over the client's life).
        self.retries = 0

    def request_response(self, sdo_request: bytes | bytearray) -> bytes:
        """canopen's request/response with its retries, each attempt's outcome recorded."""
        self.attempts = []
        try:
            return bytes(super().request_response(sdo_request))
        finally:
            self.retries += max(0, len(self.attempts) - 1)

    def read_response(self) -> bytes:
        """Pump the loop until the response is in, then let canopen read it (without blocking)."""
        self._pump(lambda: not self.responses.empty(), self.RESPONSE_TIMEOUT)
        self.RESPONSE_TIMEOUT, wait = 0.0, self.RESPONSE_TIMEOUT
        try:
            response = bytes(super().read_response())
        except SdoCommunicationError:
            self.attempts.append("no response")
            raise
        except SdoAbortedError:
            self.attempts.append("answered")
            raise
        else:
            self.attempts.append("answered")
            return response
        finally:
            self.RESPONSE_TIMEOUT = wait

    def describe_attempts(self) -> str:
        """``attempt 1: no response, attempt 2: no response`` (every attempt of the last request)."""
        return ", ".join(f"attempt {i}: {what}" for i, what in enumerate(self.attempts, 1))
