"""A cohort on a Dask cluster: every recording of a folder analysed by gait_lab, one task per
recording, and one table of every session — the distributed engine a cohort study already has.

    pip install ./python "dask[distributed]"
    python python/examples/cohort_dask.py FOLDER [--scheduler tcp://HOST:8786] [--leg-length 0.95]

Without --scheduler a local cluster (one worker per core) is started. Each task reads its file
on the worker (gait_lab.analyze_file: the same as `gait analyze FILE`), so only the results
travel. A file that cannot be analysed is reported in its row, not lost with the rest.
"""
import argparse
import pathlib

import pandas as pd


def analyse(path: str, axes, leg_length: float) -> dict:
    import gait_lab  # on the worker

    p = pathlib.Path(path)
    try:
        a = gait_lab.analyze_file(p, axes=axes, leg_length=leg_length)
        row = a.summary.iloc[0].to_dict()
        row.update(input=p.name, status="ok", error="")
    except Exception as e:  # reported in the table, the cohort goes on
        row = {"input": p.name, "status": "error", "error": str(e)}
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder")
    ap.add_argument("--scheduler", help="a running Dask scheduler (default: a local cluster)")
    ap.add_argument("--axes", default=None, help="e.g. x=up,y=right,z=forward")
    ap.add_argument("--leg-length", type=float, default=0.95)
    ap.add_argument("--out", default="sessions.csv")
    args = ap.parse_args()
    from dask.distributed import Client, LocalCluster

    files = sorted(str(p) for p in pathlib.Path(args.folder).iterdir()
                   if p.name.endswith((".mcap", ".imu.csv")))
    cluster = None if args.scheduler else LocalCluster(processes=True)
    with Client(args.scheduler or cluster) as client:
        futures = client.map(analyse, files, axes=args.axes, leg_length=args.leg_length)
        rows = client.gather(futures)
    if cluster is not None:
        cluster.close()
    table = pd.DataFrame(rows)
    first = ["input", "status", "error"]
    table = table[first + [c for c in table.columns if c not in first]]
    table.to_csv(args.out, index=False)
    ok = (table["status"] == "ok").sum()
    print(f"{ok} of {len(table)} recordings analysed -> {args.out}")


if __name__ == "__main__":
    main()
