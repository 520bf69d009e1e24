#!/usr/bin/env python3
"""Run the guided calibration (docs/calibration.md): the reader, the motion executor and the
calibration node, which drives the robot toward a tag at a measured spot, scans, fits and
writes the calibration file.

On a robot: ``scripts/guided_calibration.py --config my_robot.yaml --tag-distance 4.0
--out my_reader.yaml --drive`` (the robot file's reader and executor sections, its base's
topics and antenna mount; ``--drive`` because the robot moves). In simulation:
``scripts/guided_calibration.py --sim physical-typical --out cal.yaml`` (the simulated base
and reader, a physical reader drawn from ``--seed``). Exit 0 with the file written, 1 when
the run stopped (the node's log says why), 2 when the reads could not pin the model or a
parameter was refused (nothing written), 130 on Ctrl-C (every node stopped, the base too).
Run it in a shell that sourced scripts/env.sh (or a ROS 2 Jazzy install with the workspace).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import signal
import sys
import time

EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    from rfid_bringup.bringup import System
    from rfid_bringup.system import calibration_system
    from rfid_eval.truths import PHYSICAL
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument('--config',
                       help='the robot file (a copy of rfid_bringup/config/robot.yaml)')
    where.add_argument('--sim', choices=PHYSICAL, help='a simulated physical reader')
    ap.add_argument('--out', required=True, help='the calibration file to write')
    ap.add_argument('--tag-distance', type=float, default=4.0,
                    help='the tag straight ahead of the antenna (m, measured)')
    ap.add_argument('--closest', type=float, default=0.12, help='the last station (m)')
    ap.add_argument('--stations', type=int, default=16)
    ap.add_argument('--headings', type=float, nargs='+', default=None,
                    help='headings scanned at each station (rad)')
    ap.add_argument('--drive', action='store_true', help='on a robot: let it move')
    ap.add_argument('--seed', type=int, default=0, help='--sim: the reader drawn')
    ap.add_argument('--rtf', type=float, default=1.0, help='--sim: real-time factor')
    ap.add_argument('--log-dir', type=Path, default=Path('out/calibration/logs'))
    args = ap.parse_args(argv)
    if args.config and not args.drive:
        print('guided_calibration: error: the calibration drives the robot: check the dry run '
              'of "On your robot" first, clear the line to the tag, then add --drive',
              file=sys.stderr)
        return 2
    node = {'output': str(Path(args.out).resolve()), 'tag_distance': args.tag_distance,
            'closest': args.closest, 'n_stations': args.stations}
    if args.headings:
        node['headings'] = [float(h) for h in args.headings]
    try:
        specs = calibration_system(node, config=args.config, sim_truth=args.sim,
                                   truth_seed=args.seed, real_time_factor=args.rtf)
    except (OSError, ValueError) as err:
        print(f'guided_calibration: error: {err}', file=sys.stderr)
        return 2
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda s, f: stop.append(s))
    signal.signal(signal.SIGTERM, lambda s, f: stop.append(s))
    with System(specs, log_dir=args.log_dir) as system:
        system.start()
        print(f'guided calibration running; logs in {args.log_dir}', flush=True)
        while not stop:
            exited = system.exited()
            if 'rfid_guided_calibration' in exited:
                code = exited['rfid_guided_calibration'].code
                print(f'calibration node {exited["rfid_guided_calibration"]}')
                if code == 0:
                    print(f'wrote {args.out}: set robot.calibration_file to it')
                return code
            others = {n: e for n, e in exited.items() if n != 'rfid_guided_calibration'}
            if others:
                for n, e in others.items():
                    print(f'{n} {e} (log: {system.log(n)})', file=sys.stderr)
                return 1
            time.sleep(0.5)
    return EXIT_INTERRUPTED


if __name__ == '__main__':
    sys.exit(main())
