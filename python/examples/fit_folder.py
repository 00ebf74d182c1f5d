"""A notebook's first cells as a script: fit a folder of trials, look at
the table, plot one trial's spectrum with the fitted model's and the
estimates with their intervals (matplotlib if present).

    python python/examples/fit_folder.py tests/data/real [--out DIR]

DIR gets spectrum.png and estimates.png (with matplotlib).
"""

import argparse
import os
from pathlib import Path

import swayfit


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("folder")
    ap.add_argument("--out", default=".")
    ap.add_argument("--height-m", type=float, default=None)
    ap.add_argument("--mass-kg", type=float, default=None)
    a = ap.parse_args()

    # 1. The session table: one row per file, the CLI's columns.
    table = swayfit.batch(a.folder, height_m=a.height_m, mass_kg=a.mass_kg)
    columns = ["file", "status", "kp_nm_per_deg", "kd_nms_per_deg", "delay_s", "quality"]
    try:
        print(table[columns].to_string(index=False))
    except (AttributeError, TypeError):  # no pandas: a dict of columns
        for row in zip(*(table[c] for c in columns)):
            print(*row)

    # 2. One trial in detail: the fit object, its spectra and intervals.
    recordings = sorted(p for p in Path(a.folder).rglob("*") if p.is_file() and p.suffix in (".txt", ".csv"))
    fitted = None
    for path in recordings:
        try:
            fitted = swayfit.fit(path)
            break
        except swayfit.SwayfitError as e:
            print(f"{path.name}: {e.code}: {e.detail}")
    if fitted is None:
        raise SystemExit("no recording in the folder could be fitted")
    print(f"{path.name}: K_P {fitted.params['kp']:.2f} N·m/deg, K_D/mgh {fitted.kd_over_mgh:.3f} s, "
          f"quality {fitted.quality}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figures")
        return
    os.makedirs(a.out, exist_ok=True)
    s = fitted.spectra()[0]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(s["freqs_hz"], s["periodogram_mm2_per_hz"], ".", ms=3, label="periodogram")
    ax.loglog(s["freqs_hz"], s["model_mm2_per_hz"], "-", label="fitted model")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD (mm²/Hz)")
    ax.legend()
    fig.savefig(os.path.join(a.out, "spectrum.png"), dpi=120, bbox_inches="tight")

    fig, ax = plt.subplots(figsize=(6, 4))
    names = [p for p in ("kp", "kd", "delay", "kn") if p in fitted.confidence]
    for i, p in enumerate(names):
        c = fitted.confidence[p]
        v = fitted.params[p]
        ax.errorbar([i], [1.0], yerr=[[1 - c["lo"] / v], [c["hi"] / v - 1]], fmt="o", capsize=4)
    ax.set_xticks(range(len(names)), names)
    ax.set_ylabel("estimate and 95 % interval / estimate")
    fig.savefig(os.path.join(a.out, "estimates.png"), dpi=120, bbox_inches="tight")
    print(f"figures in {a.out}")


if __name__ == "__main__":
    main()
