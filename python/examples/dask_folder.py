"""Fit a folder of recordings on a Dask cluster: one ``swayfit.batch`` per
shard on the workers (process workers, one thread each), the shards'
tables concatenated and sorted by file — the one-machine table.

    python python/examples/dask_folder.py FOLDER [--shards N] [--out results.parquet]

On a laptop it starts a ``LocalCluster``; on a SLURM cluster, make the
client from ``dask_jobqueue.SLURMCluster`` instead (see docs/python.md).
The folder must be readable from every worker (a shared file system).
"""

import argparse

import pandas as pd

import swayfit


def fit_folder(client, folder, shards=None, **options):
    """Every recording under ``folder``, fitted by ``client``'s workers in
    ``shards`` shares (default: one per worker thread), as one DataFrame
    in the order ``swayfit.batch(folder)`` gives. ``options`` are
    ``swayfit.batch``'s (declare ``lab_lowpass_hz`` when the lab's filter is
    known: a low-pass detected on most files is then the same for every
    shard)."""
    if shards is None:
        shards = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
    shards = max(1, int(shards))

    def one_shard(i):
        return swayfit.batch(folder, shard=(i, shards), jobs=1, **options)

    futures = client.map(one_shard, range(1, shards + 1), pure=False)
    frames = client.gather(futures)
    table = pd.concat(frames, ignore_index=True)
    # The shards' rows interleave (file k is in shard k mod N + 1): the
    # session's order is the files' sorted order within each input folder.
    return table.sort_values("file", kind="stable").reset_index(drop=True)


def main():
    from dask.distributed import Client, LocalCluster

    ap = argparse.ArgumentParser()
    ap.add_argument("folder")
    ap.add_argument("--shards", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    with LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True) as cluster, Client(
        cluster
    ) as client:
        table = fit_folder(client, a.folder, shards=a.shards)
    print(table[["file", "status", "kp_nm_per_deg", "delay_s", "quality"]].to_string(index=False))
    if a.out:
        table.to_parquet(a.out)
        print("table in", a.out)


if __name__ == "__main__":
    main()
