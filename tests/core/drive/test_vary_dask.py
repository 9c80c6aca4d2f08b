"""vary's Monte-Carlo blocks on Dask: a two-worker LocalCluster gives the rows of one process, bit for bit.

Each block is core.vary.vary_block(plan, b), a pure function of the plan (the spec's drive, the
controller, the changes, the seed) and the index b; the plan is shipped to the workers as it is."""

import dataclasses
from pathlib import Path

import pytest

from cdm_cli.api.drive import vary_blocks, vary_plan
from cdm_cli.core.drive.vary import vary_block

distributed = pytest.importorskip("distributed")  # the optional extra cdm-cli[dask]

SPEC = str(Path(__file__).resolve().parents[3] / "specs" / "measured-drive.yaml")
PARAMS = {"Jl": ("normal", 0.1), "delay_s": (-0.5, 1.0), "torque_lag_s": (-0.3, 0.3)}


def test_blocks_on_a_two_worker_cluster_are_the_rows_of_one_process():
    plan = dataclasses.replace(vary_plan(SPEC, params=PARAMS, samples=30, seed=5).plan, block_rows=8)
    assert plan.blocks == 4
    here = [vary_block(plan, b) for b in range(plan.blocks)]
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        assert len(client.scheduler_info()["workers"]) == 2
        futures = client.map(vary_block, [plan] * plan.blocks, range(plan.blocks), pure=False)
        there = client.gather(futures)
    assert [len(b) for b in there] == [8, 8, 8, 6]
    assert there == here  # every VaryRow field equal
    assert repr(there) == repr(here)  # and the floats bit for bit: repr round-trips a double, -0.0 included


def test_the_api_blocks_are_the_core_blocks():
    plan = vary_plan(SPEC, params=PARAMS, samples=6, seed=5).plan
    (block,) = vary_blocks(SPEC, params=PARAMS, samples=6, seed=5)
    assert block == vary_block(plan, 0)
