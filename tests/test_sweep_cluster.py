"""ffc sweep on a real dask.distributed cluster (LocalCluster, two worker processes).

Shown here: the cluster gives the same table as the local pool (same seeds,
same numbers); a worker killed in the middle of a sweep loses no case and
duplicates none; vendor-FMU cases load their FMUs inside the workers, and a
failing FMU is recorded with its error.
"""

import json
import os
import signal

import pytest

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (extra 'sweep')")

from ffc.sweep import Overrides, load_spec, run_sweep  # noqa: E402
from ffc.sweep.store import RESULTS  # noqa: E402

from conftest import VENDOR  # noqa: E402

QUICK = {"iterations": 2, "tail_s": 3e-3, "hold_after_rest_s": 1.5e-3}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=40) as cl:
        yield cl


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster, set_as_default=False) as c:
        yield c


def population():
    # measurement noise on, so that each case's noise seed matters: 4 x 2 = 8 cases
    return load_spec(None, Overrides(params=["coulomb_n=0:12:4", "noise_seed=1,2"], settings=dict(QUICK),
                                     plant_params=["noise_std_m=5e-8"]))


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    run_sweep(population(), out, workers=2)
    return (out / "results.csv").read_bytes()


def ids_in(folder):
    return [json.loads(line)["case_id"] for line in (folder / RESULTS).read_text().splitlines()]


def test_cluster_and_local_pool_give_identical_tables(cluster, local_table, tmp_path):
    res = run_sweep(population(), tmp_path, scheduler=cluster.scheduler_address)
    assert res.ran == 8
    assert (tmp_path / "results.csv").read_bytes() == local_table
    assert len({r["run"]["pid"] for r in res.rows}) == 2          # both workers took cases
    # the noise seed is a case parameter: the two seeds of one plant differ, the same seed does not
    by = {(r["values"]["coulomb_n"], r["values"]["noise_seed"]): r for r in res.rows}
    assert by[0.0, 1]["history"][0][2] != by[0.0, 2]["history"][0][2]


def test_a_worker_killed_mid_sweep_loses_no_case(cluster, client, local_table, tmp_path):
    client.wait_for_workers(2, timeout=60)
    pids = client.run(os.getpid)
    killed = {}

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = {w: keys for w, keys in client.processing().items() if keys}
        addr = next(iter(busy), next(iter(pids)))
        killed.update(pid=pids[addr], keys=[str(k) for k in busy.get(addr, [])])
        os.kill(pids[addr], signal.SIGKILL)

    spec = population()
    res = run_sweep(spec, tmp_path, client=client, on_row=kill_a_busy_worker)
    assert killed and killed["keys"], "no worker was running a case when one was killed"
    ids = ids_in(tmp_path)
    assert sorted(ids) == sorted(c.case_id for c in spec.cases())     # every case, once
    assert (tmp_path / "results.csv").read_bytes() == local_table
    lost = {k.removeprefix("ffc-sweep-") for k in killed["keys"]}
    for r in res.rows:
        if r["case_id"] in lost:          # the cases the dead worker held ran again elsewhere
            assert r["run"]["pid"] != killed["pid"] and r["outcome"] == "settled"


def test_vendor_fmu_cases_run_inside_the_workers_and_a_failing_fmu_is_recorded(fmu_dir, client, tmp_path):
    def spec():
        # mass = -1: the vendor FMU refuses to initialise (fmi2ExitInitializationMode fails)
        return load_spec(None, Overrides(
            params=["mass=-1,0.5", "coulomb=0,5"], settings={"iterations": 1, **{k: QUICK[k] for k in QUICK if k != "iterations"}},
            fmu=str(fmu_dir / "AcmeServo.fmu"), controller=str(fmu_dir / "ILCController.fmu"),
            plant_input="pos_ref", plant_output="pos_enc", model=str(VENDOR / "acme_servo_model.json")))

    local = run_sweep(spec(), tmp_path / "local", workers=1)
    remote = run_sweep(spec(), tmp_path / "cluster", client=client)
    assert (tmp_path / "cluster" / "results.csv").read_bytes() == (tmp_path / "local" / "results.csv").read_bytes()
    by = {(r["values"]["mass"], r["values"]["coulomb"]): r for r in remote.rows}
    for c in (0.0, 5.0):
        bad, good = by[-1.0, c], by[0.5, c]
        assert bad["outcome"] == "failed" and bad["error_type"] == "FMUError"
        assert "fmi2ExitInitializationMode failed" in bad["error"]
        assert "AcmeServo: mass and loop_rate must be positive" in bad["error"]   # the vendor's own message
        assert good["outcome"] in ("settled", "not settled") and good["trials"] == 2
        assert good["run"]["pid"] != os.getpid()                         # ran in a worker process
    assert local.rows[1]["history"] == remote.rows[1]["history"]
