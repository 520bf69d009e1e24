"""Settings of every test run from this workspace (package tests and test/ alike).

Cases marked ``full`` (further parametrised cases of a slow test that a sample of its
cases already covers: the other start of a closed loop, more modes of a fuzzer) run only in
the full set, ``RFID_TEST_FULL=1``; a default run reports them as skipped.

A run in parallel (pytest-xdist, ``-n N``; scripts/test.sh does it) has N worker processes,
each running nodes and closed loops of its own: every worker takes a DDS domain of its own,
so that no two workers' nodes, topics or actions ever see each other. A domain is taken the
way scripts/test.sh takes the run's: by holding a lock on it for the worker's whole life, so
two runs on one machine never share one either.
"""

from __future__ import annotations

import fcntl
import os
import random

import pytest

DOMAIN_LOCKS = os.path.join(os.environ.get('TMPDIR', '/tmp'), 'rfid-ros-domain-{}.lock')
# The range scripts/test.sh draws from; single-file runs by hand use their own ids.
DOMAINS = range(1, 101)

_held: list[int] = []  # the lock's file descriptor, open for the worker's life


def take_domain(domains=DOMAINS) -> int:
    """Lock a free DDS domain id of ``domains`` (tried in random order) for this process's
    life and return it; RuntimeError if every one is taken."""
    for domain in random.sample(list(domains), len(domains)):
        fd = os.open(DOMAIN_LOCKS.format(domain), os.O_WRONLY | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held.append(fd)
        return domain
    raise RuntimeError(f'every DDS domain {domains.start}..{domains.stop - 1} is taken')


FULL = os.environ.get('RFID_TEST_FULL', '') not in ('', '0')


def pytest_configure(config) -> None:
    config.addinivalue_line('markers', 'full: a case run only in the full set (RFID_TEST_FULL=1)')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # The controller's domain (the run's) stays its own; each worker takes another, and a
    # run started without one (pytest straight from a shell) takes one too, so two runs side
    # by side never hear each other. The variable is read when a Context is initialised and
    # by the processes tests start.
    if not _held and (os.environ.get('PYTEST_XDIST_WORKER')
                      or not os.environ.get('ROS_DOMAIN_ID')):
        os.environ['ROS_DOMAIN_ID'] = str(take_domain())


def pytest_collection_modifyitems(config, items) -> None:
    if FULL:
        return
    skip = pytest.mark.skip(reason='sampled out: RFID_TEST_FULL=1 runs the full set')
    for item in items:
        if item.get_closest_marker('full') is not None:
            item.add_marker(skip)
