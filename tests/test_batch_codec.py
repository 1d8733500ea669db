"""The batch codec, and the Packer frame by frame, pack every frame of a run bit for bit
as cantools does through the Encoder, and unpacks every frame to the values (and Python
types) Checker.check gives; run_shared's rows are those of a run over the python-can
virtual bus."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.loop import run_loop, run_shared
from plant_sim.publisher import Publisher
from plant_sim.scenario import build
from plant_sim.simulator import Simulator, with_noise
from truckbus.batch import BatchCodec
from truckbus.packer import LayoutError
from truckbus.codec import Checker, Encoder
from truckbus.dbc import ECU, PLANT, load_database, messages_from
from truckbus.packer import Packer

DB = load_database()
# a sensor offset that drives U_em past its range (saturation) and a noisy truck
RUNS = [{"cycle": "ftp75", "seed": 4, "duration_s": 40.0},
        {"cycle": "eudc", "seed": 5, "duration_s": 40.0,
         "faults": [{"name": "f_U_em_sens", "start_s": 10.0, "magnitude": 900.0}]}]


@pytest.fixture(scope="module", params=range(len(RUNS)))
def run(request):
    sc = build("batch", RUNS[request.param])
    sim = Simulator(sc)
    pub = Publisher(DB, sim.names, sim.sensor_names)
    frames = []
    while not sim.done:
        k = sim.k
        row = sim.step()
        frames.append(pub.frames(k, row[0], row))
    again = Simulator(sc)
    result = again.run()
    return frames, Publisher(DB, result.names, again.sensor_names).frame_arrays(result.data)


@pytest.mark.slow
def test_every_frame_of_a_run_is_packed_bit_for_bit_as_cantools_packs_it(run):
    """By the batch codec, and frame by frame by the Packer."""
    frames, arrays = run
    packer = Packer(messages_from(DB, PLANT))
    for j, (m, data) in enumerate(arrays):
        assert data.shape == (len(frames), m.length)
        values, _, _ = BatchCodec(m).decode(data)
        for k, tick in enumerate(frames):
            assert tick[j].arbitration_id == m.frame_id
            assert bytes(data[k]) == bytes(tick[j].data), (m.name, k)
            if k % 7 == 0:
                one = {name: v[k] for name, v in values.items()}
                assert bytes(packer.encode(m, one, one["alive_counter"]).data) == \
                    bytes(tick[j].data), (m.name, k)


def test_the_saturating_run_does_saturate():
    sc = build("batch", RUNS[1])
    result = Simulator(sc).run()
    assert result["U_em_sens"].max() > 600.0          # beyond PLANT_EM.U_em's range


def test_every_frame_unpacks_to_what_the_checker_decodes(run):
    frames, arrays = run
    checker = Checker(messages_from(DB, PLANT))
    for j, (m, data) in enumerate(arrays):
        values, crc_ok, in_range = BatchCodec(m).decode(data)
        assert crc_ok.all() and in_range.all()
        for k, tick in enumerate(frames):
            ref = checker.check(tick[j]).values
            got = {name: values[name][k] for name in values}
            assert got == ref
            assert [type(v) for v in got.values()] == [type(v) for v in ref.values()]


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.data())
def test_random_values_pack_as_cantools_packs_them(data):
    """Values in and far beyond each signal's range, on every message either node sends."""
    messages = messages_from(DB, PLANT) + messages_from(DB, ECU)
    m = data.draw(st.sampled_from(messages))
    counter = data.draw(st.integers(0, 15))
    values = {}
    for s in m.signals:
        if s.name in ("crc", "alive_counter"):
            continue
        lo, hi = s.minimum, s.maximum
        span = hi - lo
        values[s.name] = data.draw(st.one_of(
            st.floats(lo, hi), st.floats(lo - 2 * span, hi + 2 * span),
            st.sampled_from([lo, hi, 0.0, lo + s.scale / 2, hi - s.scale / 2])))
    ref = Encoder([m]).encode(m, values, counter)
    got = BatchCodec(m).encode({k: np.array([v]) for k, v in values.items()}, np.array([counter]))
    assert bytes(got[0]) == bytes(ref.data)
    one = Packer([m]).encode(m, values, counter)
    assert (one.arbitration_id, one.is_extended_id, bytes(one.data)) == \
        (ref.arbitration_id, ref.is_extended_id, bytes(ref.data))
    dec, crc_ok, in_range = BatchCodec(m).decode(got)
    assert crc_ok[0] and in_range[0]
    assert {k: v[0] for k, v in dec.items()} == m.decode(bytes(ref.data), decode_choices=False)


def test_a_corrupted_frame_fails_the_batch_crc_check():
    m = messages_from(DB, PLANT)[0]
    codec = BatchCodec(m)
    data = codec.encode({s.name: np.zeros(3) for s in m.signals}, np.arange(3))
    data[1, 5] ^= 0x10
    _, crc_ok, _ = codec.decode(data)
    assert crc_ok.tolist() == [True, False, True]


def test_a_message_it_cannot_pack_is_refused_by_name():
    import cantools
    db = cantools.database.load_string(
        'VERSION ""\nBS_:\nBU_: A\nBO_ 1 BIG: 8 A\n SG_ x : 7|16@0+ (1,0) [0|100] "" A\n', "dbc")
    with pytest.raises(LayoutError, match=r"BIG\.x"):
        BatchCodec(db.messages[0])
    with pytest.raises(LayoutError, match=r"BIG\.x"):
        Packer(db.messages)


@pytest.mark.slow
def test_systems_sharing_a_run_give_what_each_gives_over_the_virtual_bus():
    """System 1 with its own noise, Systems 2 and 3 with w_gb power 0.05 (spec 4.5), all
    on one plant run, against each system's own run over the bus."""
    raw = {"cycle": "ftp75", "seed": 3, "duration_s": 100.0,
           "faults": [{"name": "f_em_R", "start_s": 50.0, "magnitude": 2.0}]}
    noisy = {"w_gb": {"additive_power": 0.05}}
    shared = run_shared(build("shared", raw), [1, 2, 3], None, {1: {}, 2: noisy, 3: noisy})
    for system in (1, 2, 3):
        bus = run_loop(build("own", {**raw, "noise": {} if system == 1 else noisy}), system)
        fast = shared[system]
        for key in ("tick", "r", "T", "valid", "alarm", "candidates", "gear"):
            assert np.array_equal(getattr(fast, key), getattr(bus, key)), (system, key)
        assert fast.dtcs == bus.dtcs and fast.health == bus.health
    assert [d["name"] for d in shared[1].dtcs] == ["f_em_R"]     # the run does diagnose


@pytest.mark.parametrize("faults", [[], [{"name": "f_w_gb_sens", "start_s": 20.0, "magnitude": 10.0}]])
def test_a_run_seen_through_other_noise_is_the_run_with_that_noise(faults):
    """System 1 and Systems 2-3 differ in the w_gb sensor's noise alone: one run serves
    both, bit for bit, also with an offset fault on that sensor."""
    raw = {"cycle": "ftp75", "seed": 7, "duration_s": 40.0, "faults": faults}
    quiet = Simulator(build("a", raw)).run()
    noisy_noise = {"w_gb": {"additive_power": 0.05}}
    noisy = Simulator(build("b", {**raw, "noise": noisy_noise})).run()
    assert not np.array_equal(quiet.data, noisy.data)
    assert np.array_equal(with_noise(quiet, noisy_noise).data, noisy.data)
    assert np.array_equal(with_noise(noisy, {}).data, quiet.data)


def test_noise_on_a_sensor_the_plant_reads_needs_a_run_of_its_own():
    run = Simulator(build("a", {"cycle": "ftp75", "duration_s": 2.0})).run()
    with pytest.raises(ValueError, match="w_ice"):
        with_noise(run, {"w_ice": {"additive_power": 0.1}})


def test_a_value_that_is_not_a_number_is_refused_as_cantools_refuses_it():
    m = messages_from(DB, PLANT)[0]
    values = {s.name: np.zeros(3) for s in m.signals}
    values["w_ice"] = np.array([1.0, np.nan, 2.0])
    with pytest.raises(ValueError):
        Encoder([m]).encode(m, {k: v[1] for k, v in values.items()}, 0)
    with pytest.raises(LayoutError, match=r"PLANT_SPEED_A\.w_ice: nan at frame 1"):
        BatchCodec(m).encode(values, np.arange(3))
    with pytest.raises(ValueError):
        Packer([m]).encode(m, {k: v[1] for k, v in values.items()}, 0)


COM_STATE = ("values", "ticks", "last_seen", "_timed_out", "_last_tick", "_last_counter",
             "refused", "timeouts", "outages", "_counter", "_frames", "_tick")


def _com_state(com):
    return [getattr(com, a) for a in COM_STATE] + [dict(com.checker.last_counter)]


def test_a_run_taken_whole_gives_the_ticks_and_state_of_its_frames_one_by_one():
    import can

    from bench.loop import _publisher, decode_run
    from ecu_diag.com import Com
    run = Simulator(build("a", {"cycle": "ftp75", "seed": 9, "duration_s": 40.0})).run()
    whole_com, whole = decode_run(run, 40)
    com, ticks = Com(DB, 40), []
    arrays = _publisher(DB, run).frame_arrays(run.data)
    for k in range(len(run.data)):
        for m, data in arrays:
            ticks += com.receive(can.Message(arbitration_id=m.frame_id, is_extended_id=True,
                                             data=bytes(data[k])))
    ticks += com.flush()
    assert len(whole) == len(run.data) and whole == ticks
    assert _com_state(whole_com) == _com_state(com)


def test_a_run_with_a_refused_frame_is_not_taken_whole_and_changes_nothing():
    from bench.loop import _publisher
    from ecu_diag.com import Com
    run = Simulator(build("a", {"cycle": "ftp75", "seed": 9, "duration_s": 5.0})).run()
    frames = [(m, *BatchCodec(m).decode(d)) for m, d in _publisher(DB, run).frame_arrays(run.data)]
    com = Com(DB, 40)
    before = _com_state(com)
    crc_ok = frames[2][2].tolist()
    crc_ok[100] = False                      # one frame's CRC fails
    bad = [(m, v, (crc_ok if i == 2 else c.tolist()), r.tolist())
           for i, (m, v, c, r) in enumerate(frames)]
    assert com.accept_run(bad) is None and _com_state(com) == before
    skipped = [(m, {**v, "tick": v["tick"][:50] + [t + 1 for t in v["tick"][50:]]}
                if "tick" in v else v, c.tolist(), r.tolist()) for m, v, c, r in frames]
    assert com.accept_run(skipped) is None and _com_state(com) == before   # a gap
    good = [(m, v, c.tolist(), r.tolist()) for m, v, c, r in frames]
    assert com.accept_run(good) is not None
    assert com.accept_run(good) is None                  # only a fresh Com takes a run whole
