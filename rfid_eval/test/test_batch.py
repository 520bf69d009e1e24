"""Batches on a small LocalCluster (2 workers) give what one process gives, and say which run
failed."""

import io
import os

import pytest

from rfid_eval.batch import (
    batch_client,
    chunk_size,
    Job,
    ProgressLine,
    run_batch,
    RunFailed,
)
from rfid_eval.evaluate import random_targets, Scenario


@pytest.fixture(scope='module')
def client():
    with batch_client(workers=2) as c:
        yield c


def _jobs(n=3, seed=11):
    """A handful of short runs of two scenarios, with noise so that seeds matter."""
    scenarios = [Scenario(max_windows=5, p_miss=0.1, distance_noise=0.05, heading_noise=0.05),
                 Scenario(mode='paper', alpha=0.7, max_windows=5, p_miss=0.1)]
    targets = random_targets(n, seed)
    return [Job(sc, targets[i], seed + i, f's{k}')
            for k, sc in enumerate(scenarios) for i in range(n)]


def _malloc_trim():
    return os.environ.get('MALLOC_TRIM_THRESHOLD_')


def _http_host(dask_scheduler=None, dask_worker=None):
    server = (dask_scheduler or dask_worker).http_server
    return server.address, server.port


def test_the_cluster_listens_on_localhost_only_and_has_no_dashboard(client):
    info = client.scheduler_info()
    assert info['address'].startswith('tcp://127.0.0.1:')
    assert len(info['workers']) == 2
    assert all(w.startswith('tcp://127.0.0.1:') for w in info['workers'])
    assert all(w['nanny'].startswith('tcp://127.0.0.1:') for w in info['workers'].values())
    assert set(client.nthreads().values()) == {1}
    host, port = client.run_on_scheduler(_http_host)
    assert host == '127.0.0.1' and port != 8787
    assert all(host == '127.0.0.1' for host, _ in client.run(_http_host).values())


@pytest.mark.skipif('MALLOC_TRIM_THRESHOLD_' in os.environ, reason='set by the caller')
def test_the_workers_keep_the_adaptive_malloc_thresholds(client):
    """Dask's MALLOC_TRIM_THRESHOLD_ doubles a run's CPU time (see batch.WORKER_CONFIG)."""
    assert set(client.run(_malloc_trim).values()) == {None}


def test_a_cluster_gives_the_serial_results_in_job_order(client):
    jobs = _jobs()
    seen = []
    serial = run_batch(jobs, workers=1, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(i, len(jobs)) for i in range(1, len(jobs) + 1)]
    assert [(r.target, r.seed) for r in serial] == [(j.target, j.seed) for j in jobs]
    assert len({(r.windows, r.path_length) for r in serial}) > 1   # the runs differ
    done = []
    assert run_batch(jobs, client=client, progress=lambda d, t: done.append(d)) == serial
    assert done[-1] == len(jobs)
    # Reversed jobs (other chunks, other workers, other order): the same runs.
    assert run_batch(jobs[::-1], client=client) == serial[::-1]
    # The same cluster through its address, as a remote one is reached.
    assert run_batch(jobs[:2], scheduler=client.scheduler.address) == serial[:2]
    assert run_batch([], client=client) == []


def test_a_failing_run_is_reported_with_its_index_and_error(client):
    jobs = _jobs(2)
    bad = Job(Scenario(method='nope', max_windows=3), (1.0, 0.5), 42, 'broken')
    jobs.insert(3, bad)
    for where in ({'client': client}, {'workers': 1}):
        with pytest.raises(RunFailed) as info:
            run_batch(jobs, **where)
        err = info.value
        assert err.index == 3 and err.job == bad
        assert err.error.startswith('ValueError: method must be one of')
        assert 'run 3 (broken), target (1.000, 0.500) m, seed 42 failed' in str(err)
        assert 'Traceback' in err.details
    # The cluster is still usable.
    assert len(run_batch(jobs[:1], client=client)) == 1


def test_a_batch_over_its_time_bound_says_what_is_left(client):
    with pytest.raises(TimeoutError, match='runs not done after'):
        run_batch(_jobs(), client=client, timeout=1e-6)


def test_own_local_cluster_and_arguments():
    jobs = _jobs(1)
    assert run_batch(jobs, workers=2) == run_batch(jobs, workers=1)
    with pytest.raises(ValueError, match='workers must be >= 1'):
        run_batch(jobs, workers=0)
    with pytest.raises(ValueError, match='not both'):
        run_batch(jobs, client=object(), scheduler='tcp://127.0.0.1:1')


def test_chunks():
    assert chunk_size(1000, 2) == 8 and chunk_size(10, 2) == 1 and chunk_size(100, 2) == 4
    assert chunk_size(1, 64) == 1


def test_progress_lines_when_not_a_terminal():
    out = io.StringIO()
    p = ProgressLine(stream=out, every=3600.0)
    for done in range(1, 11):
        p(done, 10)
    lines = out.getvalue().splitlines()
    # The first and the last only: the interval is an hour.
    assert len(lines) == 2
    assert lines[0].startswith('1/10 runs') and 'left' in lines[0]
    assert lines[1].startswith('10/10 runs') and 'left' not in lines[1]
