"""Where the planning runs never changes the plan (swarm/runtime/parallel.py): a real dask cluster
on the loopback interface (``dask scheduler`` and two ``dask worker`` processes, started
by swarm.runtime.cluster from the installed distributed's command) and joblib's worker processes
give the same mission, bit for bit, as this process alone."""

import numpy as np
import pytest

from swarm.strategy.mission import plan_mission


def _same(a, b):
    """Two dispatched missions are the same plan, bit for bit."""
    assert [leg.target for leg in a.legs] == [leg.target for leg in b.legs]
    for la, lb in zip(a.legs, b.legs):
        assert np.array_equal(la.best_path.dense(), lb.best_path.dense())
        assert np.array_equal(la.trajectory.times, lb.trajectory.times)
    da, db = a.dispatch, b.dispatch
    assert [f.uav for f in da.flights] == [f.uav for f in db.flights]
    for fa, fb in zip(da.flights, db.flights):
        assert (fa.fire, fa.pad, fa.station, fa.depart, fa.arrive, fa.delay, fa.route,
                fa.hop) == (fb.fire, fb.pad, fb.station, fb.depart, fb.arrive, fb.delay,
                            fb.route, fb.hop)
        for (ta, pa), (tb, pb) in zip(fa.track.pieces, fb.track.pieces):
            assert ta == tb and np.array_equal(pa.times, pb.times)
            assert np.array_equal(pa.positions, pb.positions)
            assert np.array_equal(pa.velocities, pb.velocities)
    assert (da.separation.min, da.separation.pair) == (db.separation.min, db.separation.pair)
    assert da.covered == db.covered and da.shared == db.shared


@pytest.fixture(scope="module")
def in_process(paper):
    return plan_mission(paper, refine="nlp", dispatch=True, n_jobs=1)


@pytest.mark.slow
def test_a_real_dask_cluster_plans_the_same_mission_bit_for_bit(paper, in_process):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client

    from swarm.runtime.cluster import local_cluster

    with local_cluster(workers=2) as address:
        assert address.startswith("tcp://127.0.0.1:")
        on_dask = plan_mission(paper, refine="nlp", dispatch=True, dask=address)
        with Client(address) as client:  # the work went to both workers
            assert len(client.scheduler_info()["workers"]) == 2
    assert on_dask.dispatch.separation.conflicts == 0
    _same(in_process, on_dask)


@pytest.mark.slow
def test_the_shortest_order_on_dask_is_the_in_process_order(paper):
    # the leg matrix (n^2 legs) fans out through the same map as the dispatch
    from swarm.runtime.cluster import local_cluster

    here = plan_mission(paper, refine="none", order="shortest", n_jobs=1)
    with local_cluster(workers=2) as address:
        there = plan_mission(paper, refine="none", order="shortest", dask=address)
    assert here.order.names == there.order.names and here.order.length == there.order.length
    for la, lb in zip(here.legs, there.legs):
        assert np.array_equal(la.best_path.dense(), lb.best_path.dense())


def test_joblib_workers_plan_the_same_dispatch_bit_for_bit(paper, monkeypatch):
    # the pool is forced (it is skipped when the first batch says the work is small)
    import swarm.runtime.parallel

    a = plan_mission(paper, refine="none", n_uavs=12, dispatch=True, n_jobs=1)
    monkeypatch.setattr(swarm.runtime.parallel, "POOL_WORTH", 0.0)
    b = plan_mission(paper, refine="none", n_uavs=12, dispatch=True, n_jobs=2)
    _same(a, b)


def test_small_work_stays_in_this_process(monkeypatch):
    # the first batch runs here; when the rest is estimated under POOL_WORTH at its pace
    # no pool is started (joblib's Parallel is never called)
    import joblib

    import swarm.runtime.parallel
    from swarm.runtime.parallel import map_batches

    def boom(*a, **k):
        raise AssertionError("a pool was started")

    monkeypatch.setattr(joblib, "Parallel", boom)
    assert map_batches(lambda b: [x * 2 for x in b], [[1, 2], [3], [], [4]], n_jobs=2) == \
        [2, 4, 6, 8]
    monkeypatch.setattr(swarm.runtime.parallel, "POOL_WORTH", 0.0)
    with pytest.raises(AssertionError, match="pool"):
        map_batches(lambda b: b, [[1], [2]], n_jobs=2)


def _doubled(batch):
    return [2 * x for x in batch]


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_batches_started_early_give_what_the_map_gives(n_jobs):
    # the dispatch's shared routes are started while the locator's legs are planned: the
    # same values, in batch order, as map_batches (joblib's workers or this process)
    from swarm.runtime.parallel import map_batches, start_batches

    batches = [[1, 2], [], [3], [4, 5, 6]]
    pending = start_batches(_doubled, batches, n_jobs=n_jobs)
    assert pending.result() == map_batches(_doubled, batches, n_jobs=n_jobs) == \
        [2, 4, 6, 8, 10, 12]
    assert pending.result() is pending.result()  # asked twice, run once
    assert start_batches(_doubled, [[], []]).result() == []
