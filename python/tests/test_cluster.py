"""The package where a lab's cluster uses it: shards that cover a folder
once, the table as Parquet through pandas (the command line's columns,
types and values), a Dask LocalCluster of two process workers that gives
``swayfit.batch``'s rows (the recipe of docs/python.md, run as it is), and
Ray tasks that give them too.

pandas, pyarrow, dask[distributed] and ray are optional: without them these
tests are skipped, unless ``SWAYFIT_REQUIRE_CLUSTER_TESTS=1`` (as in CI)
makes a missing one a failure."""

import importlib.util
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import swayfit

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT / "tests" / "data" / "real"
REQUIRED = os.environ.get("SWAYFIT_REQUIRE_CLUSTER_TESTS") == "1"


def need(module):
    try:
        return __import__(module)
    except ImportError:
        if REQUIRED:
            pytest.fail(f"{module} is not installed (SWAYFIT_REQUIRE_CLUSTER_TESTS=1)")
        pytest.skip(f"{module} is not installed")


def cli_path():
    from test_swayfit import cli_path as path

    return path()


@pytest.fixture
def session(tmp_path):
    """Five real trials in two sub-folders and a file that is not a recording."""
    folder = tmp_path / "session"
    for sub, name in (
        ("S01", "BDS00001.txt"),
        ("S01", "BDS00004.txt"),
        ("S01", "BDS00007.txt"),
        ("S02", "BDS00037.txt"),
        ("S02", "PDS13OR1grf.txt"),
    ):
        (folder / sub).mkdir(parents=True, exist_ok=True)
        shutil.copy(REAL / name, folder / sub / name)
    (folder / "notes.txt").write_text("not a recording\n")
    return folder


def test_shards_cover_the_folder_once(session):
    need("pandas")
    import pandas as pd

    whole = swayfit.batch(session, jobs=2)
    parts = [swayfit.batch(session, shard=(i, 3), jobs=1) for i in (1, 2, 3)]
    assert [len(p) for p in parts] == [2, 2, 2]
    union = pd.concat(parts, ignore_index=True).sort_values("file").reset_index(drop=True)
    pd.testing.assert_frame_equal(union, whole.sort_values("file").reset_index(drop=True))
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.batch(session, shard="4/3")
    assert e.value.code == "invalid-options" and "count from 1 to 3" in e.value.detail


def test_to_parquet_writes_the_command_lines_parquet(session, tmp_path):
    need("pandas")
    pq = need("pyarrow.parquet")
    import pyarrow.parquet as pq

    cli_out = tmp_path / "cli.parquet"
    subprocess.run(
        [cli_path(), "batch", str(session), "--out", str(cli_out)], check=True, capture_output=True
    )
    py_out = tmp_path / "py.parquet"
    table = swayfit.batch(session, jobs=2)
    assert table.attrs["units"]["kp_nm_per_deg"] == "Nm/deg"
    table.to_parquet(py_out)
    cli_table, py_table = pq.read_table(cli_out), pq.read_table(py_out)
    assert cli_table.column_names == py_table.column_names[: len(cli_table.column_names)]
    units = pq.read_schema(cli_out).metadata[b"swayfit.units"]
    assert b'"delay_s":"s"' in units
    kinds = {name: kind for name, kind, _ in swayfit.table_columns()}
    numbers = 0
    for name in cli_table.column_names:
        a, b = cli_table.column(name), py_table.column(name)
        assert str(a.type) == ("string" if kinds[name] == "text" else "double"), name
        # pandas writes text as string or large_string (by version), and an
        # all-empty text column as null: the same values either way.
        written = str(b.type).replace("large_string", "string")
        assert written == str(a.type) or (written == "null" and a.null_count == len(a)), (
            name, a.type, b.type)
        for x, y in zip(a.to_pylist(), b.to_pylist()):
            if isinstance(x, float):
                numbers += 1
            if name == "error":
                # Each face spells an option its own way (--units m, units=m).
                assert (x is None) == (y is None), (name, x, y)
                continue
            assert x == y, (name, x, y)
    assert numbers > 100, numbers


def load_recipe():
    spec = importlib.util.spec_from_file_location(
        "dask_folder", ROOT / "python" / "examples" / "dask_folder.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_dask_cluster_of_two_processes_gives_the_batch_rows(session):
    need("pandas")
    need("distributed")
    import pandas as pd
    from dask.distributed import Client, LocalCluster

    recipe = load_recipe()
    whole = swayfit.batch(session, jobs=2)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        table = recipe.fit_folder(client, str(session))
        # A single fit on a worker process: the result pickles back whole.
        remote = client.submit(swayfit.fit, str(REAL / "BDS00001.txt"), pure=False).result()
        pids = set(client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids, pids
    pd.testing.assert_frame_equal(table, whole.sort_values("file", kind="stable").reset_index(drop=True))
    local = swayfit.fit(REAL / "BDS00001.txt")
    a, b = remote.to_dict(), local.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_ray_tasks_give_the_batch_rows(session):
    need("pandas")
    ray = need("ray")
    import pandas as pd

    whole = swayfit.batch(session, jobs=2)
    folder = str(session)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:

        @ray.remote
        def one_shard(i, n):
            return swayfit.batch(folder, shard=(i, n), jobs=1), os.getpid()

        done = ray.get([one_shard.remote(i, 2) for i in (1, 2)])
        remote_fit = ray.get(ray.remote(swayfit.fit).remote(str(REAL / "BDS00001.txt")))
    finally:
        ray.shutdown()
    assert all(pid != os.getpid() for _, pid in done)
    table = pd.concat([t for t, _ in done], ignore_index=True)
    table = table.sort_values("file", kind="stable").reset_index(drop=True)
    pd.testing.assert_frame_equal(table, whole.reset_index(drop=True))
    a, b = remote_fit.to_dict(), swayfit.fit(REAL / "BDS00001.txt").to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
