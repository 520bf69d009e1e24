#!/usr/bin/env python3
"""Time one 12-read scan (4 intensities x 3 angles) through the M100 emulator at 115200 baud.

The emulator paces bytes at 10 bits a byte, so the figures include the serial line time;
``--inventory-ms`` adds the RF time a real module spends per inventory round (unknown here,
a few tens of ms is typical of these modules). Prints per-scan and per-read figures.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ('rfid_core', 'rfid_reader_driver'):
    sys.path.insert(0, os.path.join(_ROOT, _pkg))

from rfid_core.cli import nonnegative_float, positive_int  # noqa: E402
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag  # noqa: E402
from rfid_reader_driver.protocols import m100  # noqa: E402
from rfid_reader_driver.serial_backend import SerialBackend  # noqa: E402

TARGET = 'E28011700000020ABCDEF001'
INTENSITIES = (3.0, 6.0, 9.0, 12.0)
ANGLES = (-math.pi / 4, 0.0, math.pi / 4)


def time_scans(tag_min_dbm: float, runs: int, inventory_s: float, baud: int) -> list[float]:
    tags = static_tags([StaticTag(TARGET, -55.0, tag_min_dbm)])
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0',
                      line_baud=baud, inventory_s=inventory_s) as emulator:
        backend = SerialBackend(emulator.path, baudrate=baud, target_epc=TARGET,
                                intensity_to_dbm=8.0, timeout=max(0.3, 3 * inventory_s))
        try:
            durations = []
            for _ in range(runs):
                start = time.perf_counter()
                results = [backend.read(i, a) for a in ANGLES for i in INTENSITIES]
                durations.append(time.perf_counter() - start)
                failed = [r.error for r in results if r.error]
                if failed:
                    raise RuntimeError(f'reads failed: {failed[:3]}')
            return durations
        finally:
            backend.close()


def line_time(found_reads: int, baud: int, attempts: int = 3) -> float:
    """Seconds the scan's bytes need on the line alone (10 bits a byte)."""
    power = (len(m100.encode_set_power(20.0)) + len(m100.encode_ack(m100.CMD_SET_POWER))
             + len(m100.encode_get_power()) + len(m100.encode_power_response(20.0)))
    poll = len(m100.encode_single_poll())
    hit = power + poll + len(m100.encode_tag_notification(TARGET, -55.0))
    miss = power + attempts * (poll + len(m100.encode_error(m100.ERR_INVENTORY_FAILED)))
    return (found_reads * hit + (12 - found_reads) * miss) * 10.0 / baud


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--runs', type=positive_int, default=20, help='scans to time')
    parser.add_argument('--baud', type=positive_int, default=115200, help='serial baud rate')
    parser.add_argument('--inventory-ms', type=nonnegative_float, default=0.0,
                        help='emulated RF time per inventory round')
    args = parser.parse_args(argv)
    if args.runs < 1 or args.baud <= 0 or not 0.0 <= args.inventory_ms <= 10000.0:
        parser.error('runs >= 1, baud > 0, 0 <= inventory-ms <= 10000')
    print(f'12-read scan at {args.baud} baud, emulated inventory {args.inventory_ms:g} ms, '
          f'{args.runs} runs, attempts=3')
    for label, min_dbm, found in (('target found at 6..12 dB (18 inventories)', 14.0, 9),
                                  ('target absent (36 inventories)', 99.0, 0)):
        durations = time_scans(min_dbm, args.runs, args.inventory_ms / 1000.0, args.baud)
        med = statistics.median(durations)
        print(f'  {label}: median {med * 1000:.1f} ms, min {min(durations) * 1000:.1f} ms, '
              f'max {max(durations) * 1000:.1f} ms, {med / 12 * 1000:.2f} ms per read; '
              f'line time alone {line_time(found, args.baud) * 1000:.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
