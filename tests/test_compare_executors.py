"""Serial, local processes and a Dask cluster give the same ranking bit for bit.

Every fit seeds itself from the user seed and the combination's name (musclebench.fit.optimise),
so neither the executor nor the number of workers nor the completion order changes a result.
"""
from __future__ import annotations

import time

import pytest

import musclebench as mb
from musclebench.comparison import compare

KW = dict(activation=["hatze", "zajac"], eccentric=["haeufle2014"],
          series=["haeufle2014", "constant-damping"], starts=2, max_nfev=8, seed=3)


@pytest.fixture(scope="module")
def small():
    return mb.load_dataset(mb.data.default_dataset_path()).subset(["h088", "h103"])


@pytest.fixture(scope="module")
def serial(small):
    return compare(small, jobs=1, **KW)


def _same(a, b):
    assert a.rows == b.rows
    assert list(a.results) == list(b.results)
    for name in a.results:
        ra, rb = a.results[name], b.results[name]
        assert ra.values == rb.values, name
        assert ra.stderr == rb.stderr, name
        assert ra.start_sse == rb.start_sse, name
        assert ra.sse == rb.sse and ra.nfev == rb.nfev, name


def test_serial_is_complete(serial):
    assert len(serial.rows) == 4 and all(r["status"] == "ok" for r in serial.rows)
    # 2 starts each, plus adaptive further starts for fits near the lead (up to 4 x 2)
    assert all(2 <= r.n_starts <= 8 for r in serial.results.values())
    assert any(r.n_starts > 2 for r in serial.results.values())  # budget 8: starts stop early


def test_local_processes_match_serial(small, serial):
    done = []
    par = compare(small, jobs=2, progress=lambda d, t, r: done.append((d, t)), **KW)
    _same(serial, par)
    # one report per finished task (first round, then adaptive rounds), the total growing
    assert [d for d, _ in done] == list(range(1, len(done) + 1)) and done[-1][1] == len(done)
    assert len(done) > 4


def test_dask_cluster_matches_serial(small, serial):
    distributed = pytest.importorskip(
        "distributed", reason="Dask distributed is not installed (pip install 'musclebench[dask]')")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = compare(small, scheduler=cluster.scheduler_address, **KW)
    _same(serial, dask)


def test_unreachable_scheduler_is_a_clear_error(small):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    from musclebench.errors import MusclebenchError

    # a short --scheduler-timeout (default 10 s): the refusal comes within about that time
    t0 = time.monotonic()
    with pytest.raises(MusclebenchError, match="cannot reach the Dask scheduler") as info:
        compare(small, scheduler="tcp://127.0.0.1:9", scheduler_timeout=0.5,
                activation=["hatze"], eccentric=["haeufle2014"], series=["haeufle2014"],
                starts=1, max_nfev=2)
    elapsed = time.monotonic() - t0
    assert "tcp://127.0.0.1:9" in str(info.value)
    # the connection thread is given timeout + 1 s; far below the 10 s default
    assert elapsed < 5.0, elapsed
