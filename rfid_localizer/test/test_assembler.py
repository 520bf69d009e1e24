import math

import numpy as np
import pytest

from rfid_core.sensor_model import ScanPlan
from rfid_localizer.assembler import Read, ScanAssembler

PLAN = ScanPlan()


def reads(scan_id: int, code: np.ndarray, t0: float = 10.0, ok=True) -> list[Read]:
    out = []
    for index, (i, j) in enumerate(PLAN.read_order()):
        out.append(Read(scan_id, index, PLAN.n_reads, PLAN.intensities_db[i], PLAN.angles[j],
                        ok, bool(code[i, j]), t0 + 0.1 * index))
    return out


def feed(asm: ScanAssembler, items):
    done = [asm.add(r) for r in items]
    return [s for s in done if s is not None]


def test_complete_scan_gives_its_code_and_times():
    code = np.zeros(PLAN.shape, bool)
    code[3, :] = True
    code[2, 1] = True
    asm = ScanAssembler(PLAN, timeout=2.0)
    scans = feed(asm, reads(7, code))
    assert len(scans) == 1
    assert np.array_equal(scans[0].code, code)
    assert scans[0].scan_id == 7
    assert scans[0].start == pytest.approx(10.0) and scans[0].end == pytest.approx(11.1)


def test_order_does_not_matter_but_duplicates_are_dropped():
    code = np.eye(4, 3, dtype=bool)
    items = reads(1, code)
    asm = ScanAssembler(PLAN, timeout=2.0)
    scans = feed(asm, [items[0], items[0]] + items[1:][::-1])
    assert len(scans) == 1 and np.array_equal(scans[0].code, code)
    assert asm.dropped['duplicate'] == 1


def test_a_failed_read_fails_the_scan():
    items = reads(1, np.ones(PLAN.shape, bool))
    items[4] = Read(**{**items[4].__dict__, 'ok': False})
    asm = ScanAssembler(PLAN, timeout=2.0)
    assert feed(asm, items) == []
    assert asm.incomplete['failed_reads'] == 1


@pytest.mark.parametrize('change, reason', [
    ({'intensity_db': 5.0}, 'unknown_intensity'), ({'angle': 0.3}, 'unknown_angle'),
    ({'index': 12}, 'index_out_of_range'), ({'count': 11}, 'wrong_count'),
    ({'angle': math.nan}, 'non_finite'), ({'stamp': math.inf}, 'non_finite')])
def test_reads_that_cannot_be_right_are_dropped(change, reason):
    items = reads(1, np.ones(PLAN.shape, bool))
    bad = Read(**{**items[0].__dict__, **change})
    asm = ScanAssembler(PLAN, timeout=2.0)
    assert asm.add(bad) is None
    assert asm.dropped[reason] == 1
    assert asm.open_scan is None


def test_mixed_scans_supersede_and_late_reads_are_dropped():
    asm = ScanAssembler(PLAN, timeout=2.0)
    first = reads(1, np.ones(PLAN.shape, bool))
    second = reads(2, np.zeros(PLAN.shape, bool), t0=20.0)
    feed(asm, first[:6])
    scans = feed(asm, second[:3] + first[6:7] + second[3:])
    assert [s.scan_id for s in scans] == [2]
    assert asm.incomplete['superseded'] == 1
    assert asm.dropped['late_or_mixed_scan'] == 1


def test_a_stalled_scan_times_out():
    asm = ScanAssembler(PLAN, timeout=2.0)
    feed(asm, reads(1, np.ones(PLAN.shape, bool))[:5])
    assert not asm.expire(now=11.0)
    assert asm.expire(now=13.0)
    assert asm.incomplete['timeout'] == 1 and asm.open_scan is None


def with_rssi(items: list[Read], values) -> list[Read]:
    return [Read(**{**r.__dict__, 'rssi': v}) for r, v in zip(items, values, strict=True)]


def test_rssi_goes_to_the_read_it_came_with():
    code = np.zeros(PLAN.shape, bool)
    code[2:, :] = True
    items = reads(3, code)
    # a distinct value per read found, NaN elsewhere, in read (angle-major) order
    values = [-40.0 - index if items[index].found else math.nan for index in range(len(items))]
    asm = ScanAssembler(PLAN, timeout=2.0)
    scan, = feed(asm, with_rssi(items, values)[::-1])
    assert scan.rssi is not None and scan.rssi.shape == PLAN.shape
    for index, (i, j) in enumerate(PLAN.read_order()):
        if code[i, j]:
            assert scan.rssi[i, j] == values[index]
        else:
            assert math.isnan(scan.rssi[i, j])
    assert not asm.rssi_ignored


def test_a_scan_without_rssi_has_none():
    asm = ScanAssembler(PLAN, timeout=2.0)
    scan, = feed(asm, reads(1, np.ones(PLAN.shape, bool)))
    assert scan.rssi is None


@pytest.mark.parametrize('value, found, reason', [
    (math.inf, True, 'non_finite'), (-math.inf, True, 'non_finite'),
    (200.0, True, 'out_of_range'), (-129.0, True, 'out_of_range'),
    (-50.0, False, 'not_found'), ('garbage', True, 'not_a_number')])
def test_rssi_that_cannot_be_right_is_counted_and_ignored(value, found, reason):
    code = np.ones(PLAN.shape, bool)
    code[0, 0] = found
    items = with_rssi(reads(1, code), [-50.0] * PLAN.n_reads)
    first = PLAN.read_order().index((0, 0))
    items[first] = Read(**{**items[first].__dict__, 'rssi': value})
    asm = ScanAssembler(PLAN, timeout=2.0)
    scan, = feed(asm, items)  # the read itself is kept: only its RSSI is left out
    assert asm.rssi_ignored == {reason: 1}
    assert not asm.dropped
    assert np.array_equal(scan.code, code)
    assert math.isnan(scan.rssi[0, 0])
    assert np.count_nonzero(scan.rssi == -50.0) == PLAN.n_reads - 1


def test_any_rssi_leaves_the_scan_whole():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from rfid_localizer.assembler import RSSI_RANGE_DBM

    @settings(max_examples=200, deadline=None)
    @given(st.lists(st.booleans(), min_size=PLAN.n_reads, max_size=PLAN.n_reads),
           st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    min_size=PLAN.n_reads, max_size=PLAN.n_reads))
    def run(bits, values):
        code = PLAN.code_from_reads(bits)
        asm = ScanAssembler(PLAN, timeout=2.0)
        scan, = feed(asm, with_rssi(reads(1, code), values))
        assert np.array_equal(scan.code, code) and not asm.dropped
        kept = [v for v, b in zip(values, bits, strict=True)
                if b and math.isfinite(v) and RSSI_RANGE_DBM[0] <= v <= RSSI_RANGE_DBM[1]]
        bad = sum(not math.isnan(v) for v in values) - len(kept)
        assert sum(asm.rssi_ignored.values()) == bad
        if scan.rssi is None:
            assert not kept
        else:
            finite = scan.rssi[np.isfinite(scan.rssi)]
            assert sorted(finite.tolist()) == sorted(kept)
            assert np.all(np.isnan(scan.rssi[~code]))
    run()


def _named(items: list[Read], epc: str, every: int = 1) -> list[Read]:
    """The reads, the found ones naming ``epc`` (every ``every``-th of them; '' the rest)."""
    return [Read(**{**r.__dict__, 'epc': epc if r.found and k % every == 0 else ''})
            for k, r in enumerate(items)]


def test_a_scan_carries_the_tags_its_found_reads_named():
    code = np.zeros(PLAN.shape, bool)
    code[2:, :] = True
    asm = ScanAssembler(PLAN, timeout=2.0)
    # a read that did not find the tag names none, whatever its field says
    items = [Read(**{**r.__dict__, 'epc': ' e200aa ' if r.found else 'FFFF'})
             for r in reads(1, code)]
    assert feed(asm, items)[0].tags == frozenset({'E200AA'})
    mixed = _named(reads(2, code), 'E200AA', every=2)
    mixed[-1] = Read(**{**mixed[-1].__dict__, 'epc': 'E200BB' * 40})
    assert feed(asm, mixed)[0].tags == frozenset({'E200AA', ('E200BB' * 40)[:124]})
    assert feed(asm, reads(3, code))[0].tags == frozenset()


def test_the_tracker_says_when_the_scans_are_of_another_tag():
    from rfid_localizer.assembler import TagChange, TagTracker
    t = TagTracker()
    verdicts = [t.observe(frozenset(tags)) for tags in (
        (), ('A',), ('A',), (), ('B',), ('A', 'B'), ('B',), ('A',))]
    assert verdicts == [TagChange.NONE, TagChange.SAME, TagChange.SAME, TagChange.NONE,
                        TagChange.CHANGED, TagChange.SEVERAL, TagChange.SAME,
                        TagChange.CHANGED]
    assert t.tag == 'A'
