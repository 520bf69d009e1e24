"""What a reader reports beyond found/RSSI reaches RfidRead: copied, flagged in `reported`,
NaN / 0 where absent, tag fields only on a found read; the reader's clock mapped to ROS time."""

import math

from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.backend import ReadResult, ReadStatus
from rfid_reader_driver.reader_node import fill_reader_fields

FULL = ReadResult(ReadStatus.OK, True, 'AB', -60.0, antenna_port=3, tx_power_dbm=27.25,
                  phase=7.0, channel=12, frequency_hz=908.25e6, doppler_hz=-1.5,
                  reader_time=1000.0)


def _msg(result: ReadResult) -> RfidRead:
    msg = RfidRead(found=result.found)
    fill_reader_fields(msg, result, ros_now=50.0, wall_now=1000.25)
    return msg


def test_every_field_a_reader_reports_is_copied_and_flagged():
    msg = _msg(FULL)
    assert msg.reported == 127
    assert (msg.antenna_port, msg.channel) == (3, 12)
    assert msg.tx_power_dbm == 27.25 and msg.frequency_hz == 908.25e6
    assert math.isclose(msg.phase, 7.0 - math.tau, rel_tol=1e-6)  # within [0, 2 pi)
    assert msg.doppler_hz == -1.5
    # Seen 0.25 s before it was published: 0.25 s before the ROS time of publication.
    assert (msg.reader_stamp.sec, msg.reader_stamp.nanosec) == (49, 750_000_000)


def test_a_read_without_them_is_nan_and_unflagged():
    msg = _msg(ReadResult(ReadStatus.OK, True, 'AB', -60.0))
    assert msg.reported == 0 and msg.antenna_port == 0 and msg.channel == 0
    assert all(math.isnan(getattr(msg, n)) for n in ('tx_power_dbm', 'phase', 'frequency_hz',
                                                     'doppler_hz'))
    assert (msg.reader_stamp.sec, msg.reader_stamp.nanosec) == (0, 0)


def test_a_not_found_read_keeps_port_and_power_only():
    msg = _msg(FULL.without_tag())
    assert msg.reported == RfidRead.REPORTED_ANTENNA_PORT | RfidRead.REPORTED_TX_POWER
    assert math.isnan(msg.phase) and msg.channel == 0


def test_untrusted_values_are_dropped_not_published():
    bad = ReadResult(ReadStatus.OK, True, 'AB', -60.0, antenna_port=70000,
                     tx_power_dbm=math.inf, phase=math.nan, channel=-1, reader_time=math.inf)
    msg = _msg(bad)
    assert msg.reported == 0 and msg.antenna_port == 0 and math.isnan(msg.tx_power_dbm)
