"""The fuzz checks of bench.fuzz at small counts (benchmarks/fuzz.py runs them at 100 000
requests and 1 000 000 frames): seeded random and mutated UDS requests, straight into
the server and as ISO-TP frames, and plant frames through the C and the Python core's
Ecu.on_frames; then hypothesis drawing the requests, the ISO-TP frames and the frame
mutations; a run reproduced from its seed; and the checks shown to catch a server, a
transport and a receiver that break the rules.

Each UDS request ends in a positive response, an NRC or nothing where ISO 14229-1 says so,
never an exception, and the event memory changes only by a valid 0x14 or a hard reset.
No tick handed to the diagnoser holds a value of a refused frame or one beyond the DBC
range, and a frame refused on its identifier, DLC or CRC changes nothing.

Nothing is left out: the findings the full run once had (Com forgetting the counter of a
message back from a timeout, a request left in can-isotp behind a flow control, four
ISO 15765-2 rules) are mended, and each has a check here."""

from __future__ import annotations

import random

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench import fuzz
from ecu_diag.com import Com
from ecu_diag.uds import UdsServer
from ecu_diag.uds_transport import UdsTransport
from truckbus import diag

HYPOTHESIS = settings(max_examples=150, deadline=None, derandomize=True,
                      suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def plant():
    """A 2 s plant run's frames, tick by tick (160 ticks are used: laps of 16)."""
    return fuzz.plant_ticks(2.0)


@pytest.fixture(scope="module")
def uds_ecu(plant):
    return fuzz.primed_ecu(ticks=plant[:40])


# -- UDS ------------------------------------------------------------------------------------

def test_seeded_requests_straight_into_the_server_get_what_iso_14229_allows(uds_ecu):
    findings = fuzz.Findings()
    r = fuzz.fuzz_uds_direct(4000, 11, findings, uds_ecu)
    assert not findings, findings
    assert r["requests"] >= 3800 and r["exceptions"] == 0
    assert r["positive"] and r["suppressed_positive"] and r["suppressed_nrc"] and r["pending"]
    # every NRC the server has, reached
    assert {"0x11", "0x12", "0x13", "0x24", "0x31", "0x33", "0x35", "0x36", "0x37", "0x72",
            "0x7F"} <= set(r["nrc"]), r["nrc"]
    assert r["clears"] and r["clears_write_failed"] and r["hard_resets"]
    assert all(r["by_service"][f"0x{sid:02X}"].get("positive") for sid in fuzz.SERVICES)


@pytest.mark.slow
def test_seeded_requests_as_iso_tp_frames_get_what_iso_14229_and_15765_allow(uds_ecu):
    findings = fuzz.Findings()
    r = fuzz.fuzz_uds_isotp(1200, 12, findings, uds_ecu)
    assert not findings.summary(), findings
    assert r["clean_episodes"] >= 400 and r["uds"]["exceptions"] == 0
    assert {"single", "first", "consecutive", "flow_control", "invalid_pci", "empty",
            "remote_or_error"} <= set(r["frames_to_ecu"])
    assert r["ignored"] and r["not_for_the_transport"] and r["responses_reassembled"]
    assert r["uds"]["positive"] and r["uds"]["nrc"]


def test_the_transport_keeps_iso_15765_2s_receiver_and_sender_rules(uds_ecu):
    findings = fuzz.Findings()
    out = fuzz.isotp_rules(findings, uds_ecu, fuzz.ISOTP_RULES)
    assert out["hold"] == len(fuzz.ISOTP_RULES), findings


@pytest.fixture(scope="module")
def checked(uds_ecu):
    """One server for every hypothesis example, its memory watched throughout."""
    findings = fuzz.Findings()
    source = fuzz.RequestSource(random.Random(0), uds_ecu)
    server = fuzz.CheckedServer(uds_ecu, 5, source, findings)
    server.now = 0.0
    return server


request = st.one_of(
    st.tuples(st.sampled_from(fuzz.SERVICES), st.binary(max_size=12)).map(lambda t: bytes((t[0],)) + t[1]),
    st.sampled_from([b"\x10\x03", b"\x27\x01", b"\x14\xFF\xFF\xFF", b"\x11\x01", b"\x85\x02",
                     b"\x19\x0A", b"\x19\x14", b"\x22\xF1\x86\xFD\x02"]),
    st.binary(min_size=1, max_size=20),
)


@HYPOTHESIS
@given(st.lists(st.tuples(request, st.booleans(), st.floats(0.0, 12.0)), min_size=1, max_size=8))
def test_any_request_gets_what_iso_14229_allows_and_leaves_the_memory_alone(checked, requests):
    for req, functional, dt in requests:
        checked.now += dt
        checked.handle(req, functional, checked.now, lambda data: None)
    assert not checked.findings, checked.findings


@pytest.fixture(scope="module")
def isotp(uds_ecu):
    return fuzz.IsoTpFuzz(uds_ecu, 6, fuzz.Findings())


isotp_frame = st.tuples(
    st.one_of(st.binary(max_size=8),
              st.tuples(st.integers(0, 3), st.integers(0, 15), st.binary(max_size=7)).map(
                  lambda t: bytes((t[0] << 4 | t[1],)) + t[2])),
    st.sampled_from([diag.PHYSICAL_REQUEST_ID, diag.PHYSICAL_REQUEST_ID, diag.FUNCTIONAL_REQUEST_ID]),
    st.just({}))


@HYPOTHESIS
@given(st.lists(isotp_frame, min_size=1, max_size=10), st.sampled_from(fuzz.IsoTpFuzz.FC_PLANS),
       st.floats(0.0, 0.5))
def test_any_iso_tp_frames_are_taken_or_ignored_never_raise(isotp, frames, plan, pump):
    with fuzz.isotp_on(isotp.clock):
        isotp.feed(frames, plan, pump)
        isotp.clock.now += 2.0
    assert not isotp.findings.summary(), isotp.findings
    assert not isotp.transport.busy


# -- plant frames -----------------------------------------------------------------------------

@pytest.mark.slow
def test_seeded_frames_never_contaminate_a_tick_on_the_c_and_python_cores(plant):
    findings = fuzz.Findings()
    r = fuzz.fuzz_frames(25_000, 13, findings, python_frames=5000, ticks=plant)
    assert not findings.summary(), findings
    assert r["frames"] == 25_000 and r["python"]["frames"] >= 5000
    assert all(r["refused"].values()), r["refused"]              # every kind of refusal
    assert r["ticks"] == r["reference_ticks"] > 2500
    assert r["timeouts"] and r["outages"] and r["ignored_ecu_frames"]


@pytest.fixture(scope="module")
def frame_source(plant):
    return fuzz.FrameSource(plant, random.Random(0))


@pytest.mark.slow
@settings(HYPOTHESIS, max_examples=80)
@given(st.data())
def test_any_mutation_of_the_plant_frames_never_contaminates_a_tick(frame_source, data):
    rng = random.Random(data.draw(st.integers(0, 2**32)))
    frame_source.rng = rng
    lap = frame_source.lap(data.draw(st.integers(0, 8)))
    first = data.draw(st.integers(0, len(lap) - 12))
    kinds = st.sampled_from(["keep"] * 4 + [k for k in fuzz.FrameSource.MUTATIONS if k != "swap"])
    stream = []
    for frames in lap[first:first + data.draw(st.integers(2, 12))]:
        for f in data.draw(st.permutations(frames)) if data.draw(st.booleans()) else frames:
            stream += frame_source.mutate(f, data.draw(kinds))
    findings = fuzz.Findings()
    run = fuzz.FrameRun(findings, ("c", "python"), frame_source.decoded)
    i = 0
    while i < len(stream):
        n = data.draw(st.integers(1, 40))
        run.burst(stream[i:i + n])
        i += n
    run.finish()
    assert not findings.summary(), findings


def test_a_run_is_reproducible_from_its_seed(plant):
    def uds() -> dict:
        return fuzz.fuzz_uds_isotp(300, 21, fuzz.Findings(), fuzz.primed_ecu(ticks=plant[:20]))

    def frames() -> dict:
        return fuzz.fuzz_frames(3000, 22, fuzz.Findings(), ticks=plant)
    assert uds() == uds()
    assert frames() == frames()


# -- the checks have teeth ---------------------------------------------------------------------

class _Careless(UdsServer):
    """A server that breaks the rules: 0x22 touches a DTC's status, a functional request
    hears NRC 0x11, 0x3E raises."""

    def _read(self, req, now, send):
        self.ecu.dem.dtcs["f_pe"].status ^= 0x01
        return super()._read(req, now, send)

    def handle(self, request, functional, now, send):
        if request[:1] == b"\x3E":
            raise RuntimeError("careless")
        return super().handle(request, False, now, send)


def test_the_checks_catch_a_server_that_breaks_the_rules(plant):
    ecu = fuzz.primed_ecu(ticks=plant[:20])
    findings = fuzz.Findings()
    checked = fuzz.CheckedServer(ecu, 0, fuzz.RequestSource(random.Random(0), ecu), findings)
    checked.server = _Careless(ecu)
    for req, functional in ((b"\x22\xF1\x86", False), (b"\x31\x01", True), (b"\x3E\x00", False)):
        checked.handle(req, functional, 1.0, lambda data: None)
    assert {"DTC memory changed", "functional request answered a quiet NRC",
            "exception in UdsServer.handle"} <= set(findings.counts), findings


def test_the_checks_catch_a_transport_that_loses_frames(uds_ecu):
    findings = fuzz.Findings()
    z = fuzz.IsoTpFuzz(uds_ecu, 7, findings)
    count = iter(range(10**9))

    def lossy(frame):                  # every fifth frame the ECU sends never gets out
        if next(count) % 5 != 4:
            z.out.append(frame)
    z.transport = UdsTransport(z, lossy, z.clock)
    z.run(60)
    assert "responses not reassembled as the server sent them" in findings.counts, findings


def test_the_checks_catch_a_receiver_that_lets_a_bad_crc_through(plant, frame_source):
    findings = fuzz.Findings()
    run = fuzz.FrameRun(findings, ("python",), frame_source.decoded)
    com = run.ecus[0].ecu.com
    receive = com.receive

    def careless(frame):               # a bad CRC made good before the checks
        lay = fuzz.LAYOUTS.get(frame.arbitration_id)
        if lay is not None and len(frame.data) == 8 and frame.is_extended_id:
            frame = can.Message(arbitration_id=frame.arbitration_id, is_extended_id=True,
                                data=lay.with_crc(bytes(frame.data)))
        return receive(frame)
    com.receive = careless
    lap = frame_source.lap(0)
    for k, frames in enumerate(lap[:40]):
        flipped = [can.Message(arbitration_id=f.arbitration_id, is_extended_id=True,
                               data=bytes([f.data[0], f.data[1] ^ 0x40]) + bytes(f.data[2:]))
                   if k == 20 and j == 1 else f for j, f in enumerate(frames)]
        run.burst(flipped)
    run.finish()
    assert {"python core's ticks not the reference's",
            "python core's refusals not the recomputed ones"} <= set(findings.counts), findings


def test_the_checks_catch_a_receiver_that_forgets_a_counter_after_a_timeout(frame_source, monkeypatch):
    accept = Com.accept

    def forgetful(com, checked):       # the frame completing the tick its message timed out in
        ticks = accept(com, checked)   # ... has its counter forgotten: the next goes unchecked
        if checked.refusal is None:
            for t in ticks:
                if checked.message.name in t.timed_out:
                    com.checker.last_counter.pop(checked.message.frame_id, None)
        return ticks
    monkeypatch.setattr(Com, "accept", forgetful)      # the reference's and the ECU's alike
    findings = fuzz.Findings()
    run = fuzz.FrameRun(findings, ("python",), frame_source.decoded)
    lap = frame_source.lap(0)
    x = lap[0][1].arbitration_id
    for k, frames in enumerate(lap[:40]):
        if 20 <= k < 25:               # missing past the timeout
            frames = [f for f in frames if f.arbitration_id != x]
        elif k == 25:                  # back, first: its frame completes a tick it timed out in
            frames = sorted(frames, key=lambda f: f.arbitration_id != x)
        elif k == 26:                  # then a wrong alive counter
            frames = [frame_source.mutate(f, "counter")[0] if f.arbitration_id == x else f
                      for f in frames]
        run.burst(frames)
    run.finish()
    assert {"refusal not the recomputed one", "usable value not from the last accepted frame",
            "python core's refusals not the recomputed ones"} <= set(findings.counts), findings
