"""The same batch from Python and from the command line, timed on one
machine: `swayfit.batch(files)` against `swayfit batch files --out …`.

    python python/benches/batch.py DIR [--files 60] [--repeat 3] [--jobs N]

Takes the first N recordings of DIR (sorted), copies them to a temporary
folder and runs each side `--repeat` times; prints the best times.
"""

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import swayfit


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("folder")
    ap.add_argument("--files", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--cli", default=str(Path(__file__).resolve().parents[2] / "target/release/swayfit"))
    a = ap.parse_args()
    files = sorted(p for p in Path(a.folder).iterdir() if p.name.startswith("BDS") and p.suffix == ".txt")
    files = files[: a.files]
    with tempfile.TemporaryDirectory() as tmp:
        session = Path(tmp) / "session"
        session.mkdir()
        for f in files:
            shutil.copy(f, session / f.name)
        best_py = best_cli = float("inf")
        for _ in range(a.repeat):
            t = time.perf_counter()
            table = swayfit.batch(session, jobs=a.jobs)
            best_py = min(best_py, time.perf_counter() - t)
            t = time.perf_counter()
            subprocess.run([a.cli, "batch", str(session), "--out", str(Path(tmp) / "t.csv"),
                            "--jobs", str(a.jobs)], check=True, capture_output=True)
            best_cli = min(best_cli, time.perf_counter() - t)
        n = len(table["file"])
    print(f"{n} files, {a.jobs} jobs: Python {best_py:.2f} s, CLI {best_cli:.2f} s, "
          f"ratio {best_py / best_cli:.3f}")


if __name__ == "__main__":
    main()
