"""A tester that knows nothing of the ECU: scapy's automotive UDS scanner (``UDS_Scanner``
with ``UDS_DSCEnumerator`` and ``UDS_ServiceEnumerator``) over scapy's ISO-TP on python-can's
virtual bus, against ecu_diag.uds behind ecu_diag.uds_transport. What it finds, the sessions
it reaches and per session the services that answer anything but serviceNotSupported, is
exactly the table below, which is ISO 14229-1's and docs/uds.md's, not the server's code."""

from __future__ import annotations

import contextlib
import threading
import time
import uuid

import can
import pytest

from ecu_diag.calibration import load_calibration
from ecu_diag.ecu import Ecu
from ecu_diag.uds import UdsServer
from ecu_diag.uds_transport import UdsTransport
from truckbus import diag
from truckbus.dbc import load_database

pytest.importorskip("scapy")
from scapy.config import conf  # noqa: E402

# scapy picks its CAN socket when scapy.contrib.cansocket is first imported: python-can's,
# so that the virtual interface works, and ISO-TP in Python rather than the kernel module.
conf.contribs["CANSocket"] = {"use-python-can": True}
conf.contribs["ISOTP"] = {"use-can-isotp-kernel-module": False}

from scapy.contrib.automotive.ecu import EcuState  # noqa: E402
from scapy.contrib.automotive.uds import UDS, UDS_DSC  # noqa: E402
from scapy.contrib.automotive.uds_scan import (  # noqa: E402
    UDS_DSCEnumerator,
    UDS_Scanner,
    UDS_ServiceEnumerator,
)
from scapy.contrib.cansocket_python_can import PythonCANSocket  # noqa: E402
from scapy.contrib.isotp import ISOTPSoftSocket  # noqa: E402

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

DEFAULT, PROGRAMMING, EXTENDED, SAFETY = 0x01, 0x02, 0x03, 0x04
BOTH = frozenset({DEFAULT, EXTENDED})
# The ECU's services and the sessions each is served in (docs/uds.md): out of them a service
# answers NRC 0x7F serviceNotSupportedInActiveSession, an id not here NRC 0x11.
SERVICES = {
    0x10: ("DiagnosticSessionControl", BOTH),
    0x11: ("ECUReset", BOTH),
    0x14: ("ClearDiagnosticInformation", BOTH),
    0x19: ("ReadDTCInformation", BOTH),
    0x22: ("ReadDataByIdentifier", BOTH),
    0x27: ("SecurityAccess", frozenset({EXTENDED})),
    0x2E: ("WriteDataByIdentifier", frozenset({EXTENDED})),
    0x3E: ("TesterPresent", BOTH),
    0x85: ("ControlDTCSetting", frozenset({EXTENDED})),
}
REACHABLE_SESSIONS = {DEFAULT, EXTENDED}
# the sessions ISO 14229-1 defines; above 0x7F the suppress bit would leave no answer.
# A list: scapy reads a tuple as a field's (low, high) range.
SESSIONS_PROBED = [DEFAULT, PROGRAMMING, EXTENDED, SAFETY]

NRC_SERVICE_NOT_SUPPORTED, NRC_SUBFUNCTION_NOT_SUPPORTED = 0x11, 0x12
NRC_WRONG_LENGTH, NRC_NOT_IN_SESSION = 0x13, 0x7F

TIMEOUT_S = 0.2          # per request; the ECU answers within a few poll periods
SCAN_LIMIT_S = 45        # the whole scan, so a broken link fails instead of hanging
ECU_POLL_S = 0.005


def _expected_nrc(service: int, session: int) -> int:
    """What a bare service id (the enumerator's one-byte request) gets, in ISO 14229-1's
    order of checks: the service, its session, then the length every service here needs."""
    if service not in SERVICES:
        return NRC_SERVICE_NOT_SUPPORTED
    if session not in SERVICES[service][1]:
        return NRC_NOT_IN_SESSION
    return NRC_WRONG_LENGTH


def _serve(bus: can.BusABC, transport: UdsTransport, stop: threading.Event,
           errors: list[BaseException]) -> None:
    try:
        while not stop.is_set():
            frame = bus.recv(ECU_POLL_S)
            if frame is not None and transport.wants(frame):
                transport.receive(frame)
            transport.process()
    except Exception as exc:            # the test reports it, not a pile of timeouts
        errors.append(exc)


@contextlib.contextmanager
def _ecu_and_tester():
    """The ECU on its own virtual bus object in a thread; scapy's ISO-TP socket on another
    bus object of the same channel. Everything is shut down on the way out."""
    channel = f"uds-scan-{uuid.uuid4().hex}"
    ecu = Ecu(load_database(), load_calibration(), 1)
    server = UdsServer(ecu)
    ecu_bus = can.Bus(interface="virtual", channel=channel)
    stop, errors = threading.Event(), []
    thread = threading.Thread(target=_serve, name="uds-scan-ecu", daemon=True,
                              args=(ecu_bus, UdsTransport(server, ecu_bus.send), stop, errors))
    can_sock = isotp_sock = None
    try:
        thread.start()
        # scapy's socket opens its own python-can bus; the filter keeps the tester's own
        # requests and any other frame away from its ISO-TP receiver
        can_sock = PythonCANSocket(
            interface="virtual", channel=channel,
            can_filters=[{"can_id": diag.RESPONSE_ID, "can_mask": 0x1FFFFFFF, "extended": True}])
        # scapy's ISO-TP sends an identifier above 0x7FF as an extended one; padded to 8
        # bytes with 0xCC as the ECU pads its own frames
        isotp_sock = ISOTPSoftSocket(can_sock, tx_id=diag.PHYSICAL_REQUEST_ID,
                                     rx_id=diag.RESPONSE_ID, padding=True, basecls=UDS)
        yield server, isotp_sock, errors
    finally:
        stop.set()
        thread.join(timeout=2)
        for sock in (isotp_sock, can_sock):
            if sock is not None:
                sock.close()
        ecu_bus.shutdown()


def _back_to_default(sock) -> None:
    """The scanner resets the target before each path it walks: the default session is
    enough here, and leaves the ECU's operation cycle alone (an ECUReset would not)."""
    sock.sr1(UDS() / UDS_DSC(diagnosticSessionType=DEFAULT), timeout=TIMEOUT_S, verbose=False)


def _scan(sock) -> UDS_Scanner:
    scanner = UDS_Scanner(
        sock,
        debug=True,                          # raise what the scanner would only log
        test_cases=[UDS_DSCEnumerator, UDS_ServiceEnumerator],
        software_reset_handler=_back_to_default,
        # one TesterPresent on entering a session instead of a sender thread every 3 s: the
        # scan's own requests come far faster than the S3 timeout
        unittest=True,
        UDS_DSCEnumerator_kwargs={
            "scan_range": SESSIONS_PROBED, "timeout": TIMEOUT_S,
            "overwrite_timeout": False,      # else 3 s per session request
            "delay_state_change": 0},        # else 5 s before entering each session
        # the service id alone (request_length 1, the default): scapy matches a positive
        # answer to a longer, zero-filled request against its Raw payload and drops it as
        # unanswered (3E 00 gets 7E 00, recorded as no response)
        UDS_ServiceEnumerator_kwargs={
            "scan_range": range(0x100),      # the default skips ids with bit 0x40 set
            "timeout": TIMEOUT_S},
    )
    scanner.scan(timeout=SCAN_LIMIT_S)
    return scanner


def _nrc(resp) -> int | None:
    return resp.negativeResponseCode if resp is not None and resp.service == 0x7F else None


def _new_threads(before: set[threading.Thread], wait_s: float = 2.0) -> set[threading.Thread]:
    """Threads started since ``before`` still running after up to ``wait_s``: scapy's ISO-TP
    timer thread ends 0.1 s after its last job."""
    deadline = time.monotonic() + wait_s
    while (new := set(threading.enumerate()) - before) and time.monotonic() < deadline:
        time.sleep(0.05)
    return new


def test_uds_scanner_finds_exactly_the_sessions_and_services_the_ecu_implements():
    threads_before = set(threading.enumerate())
    with _ecu_and_tester() as (server, sock, ecu_errors):
        scanner = _scan(sock)
        assert not ecu_errors
        assert scanner.scan_completed, "the scan ran out of time"
        assert server.session == DEFAULT      # the scanner's last reset
    assert not _new_threads(threads_before)
    (dsc,) = scanner.get_test_cases_by_class(UDS_DSCEnumerator)
    (services,) = scanner.get_test_cases_by_class(UDS_ServiceEnumerator)

    # sessions: the scanner's state graph holds the states it could enter. scapy's state
    # counts TesterPresent as sent (tp=1) once it has entered a session, so the default
    # session entered back from the extended one is a third state, scanned on its own.
    assert {state.session for state in scanner.state_graph.nodes} == REACHABLE_SESSIONS
    assert set(scanner.state_graph.nodes) == {
        EcuState(session=DEFAULT), EcuState(session=EXTENDED, tp=1),
        EcuState(session=DEFAULT, tp=1)}
    assert services.scanned_states == set(scanner.state_graph.nodes)
    assert len(dsc.results) == len(SESSIONS_PROBED) * len(dsc.scanned_states)
    for r in dsc.results:
        assert r.resp is not None, r.req
        asked = r.req.diagnosticSessionType
        if asked in REACHABLE_SESSIONS:
            assert r.resp.service == 0x50 and r.resp.diagnosticSessionType == asked
        else:
            assert _nrc(r.resp) == NRC_SUBFUNCTION_NOT_SUPPORTED, r.resp

    # services: every id asked once per state, each answered
    for state in services.scanned_states:
        results = [r for r in services.results if r.state == state]
        assert sorted(r.req.service for r in results) == list(range(0x100)), state
        found = {r.req.service: _nrc(r.resp) for r in results}
        assert None not in found.values(), f"{state}: a request without a negative response"
        assert found == {sid: _expected_nrc(sid, state.session) for sid in range(0x100)}, state
        # the scanner's own report: its filter drops serviceNotSupported (and generalReject)
        # and names what is left, those out of session as serviceNotSupportedInActiveSession
        reported = {r.req.sprintf("%UDS.service%"): r.resp.sprintf("%UDS_NR.negativeResponseCode%")
                    for r in services.filtered_results if r.state == state}
        assert reported == {
            name: "incorrectMessageLengthOrInvalidFormat" if state.session in sessions
            else "serviceNotSupportedInActiveSession"
            for name, sessions in SERVICES.values()}, state
