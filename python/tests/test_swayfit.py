"""The Python package against the command line on the repository's real
recordings: the same file and options give the same JSON and table; arrays
round-trip; bad input raises the precise error.

The command line is `$SWAYFIT_BIN`, else `target/debug/swayfit` or
`target/release/swayfit` of the repository (`cargo build` makes it)."""

import json
import os
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

import swayfit

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT / "tests" / "data" / "real"
BDS1 = REAL / "BDS00001.txt"


def cli_path() -> str:
    env = os.environ.get("SWAYFIT_BIN")
    if env:
        return env
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "swayfit"
        if p.is_file():
            return str(p)
    pytest.fail("no swayfit binary: run `cargo build` at the repository root or set SWAYFIT_BIN")


def cli(*args: str) -> str:
    run = subprocess.run([cli_path(), *args], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return run.stdout


def without_wall_time(d):
    """A fit's JSON without the one field that differs between two runs."""
    d = dict(d)
    d.pop("wall_time_s")
    for t in d.get("trials", []):
        t.pop("wall_time_s", None)
    return d


def test_a_fit_is_the_command_lines_fit():
    py = swayfit.fit(BDS1, height_m=1.575, mass_kg=54.2, age=33, sex="female")
    out = json.loads(
        cli("fit", "--recording", str(BDS1), "--height", "1.575", "--mass", "54.2",
            "--age", "33", "--sex", "female")
    )
    assert without_wall_time(py.to_dict()) == without_wall_time(out)
    assert py.params["kp"] == out["params"]["kp"]
    assert 1.0 < py.kp_over_mgh < 3.0
    assert py.norms["group"].startswith("young adults")
    spectra = py.spectra()[0]
    assert spectra["freqs_hz"].shape == spectra["model_mm2_per_hz"].shape


def test_every_option_reaches_the_fit_by_its_name():
    names = swayfit.option_names()
    for name in ("column", "units", "axis", "protocol", "free", "band_hz", "likelihood", "age", "vision"):
        assert name in names
    py = swayfit.fit(BDS1, method="measures", free=["kp", "kn"], duration_s=120, replicates=1,
                     protocol="matched")
    out = json.loads(cli("fit", "--recording", str(BDS1), "--method", "measures",
                         "-o", "free=kp,kn", "-o", "duration_s=120", "-o", "replicates=1",
                         "-o", "protocol=matched"))
    assert without_wall_time(py.to_dict()) == without_wall_time(out)
    assert py["method"] == "measures"
    # A lab's zero-lag filter, declared as such, is the CLI's.
    zero_lag = swayfit.fit(BDS1, lab_lowpass_hz=10, lab_lowpass_form="zero-lag")
    assert zero_lag["lab_filter"]["form"] == "zero-lag"
    out = json.loads(cli("fit", "--recording", str(BDS1), "--lab-lowpass-hz", "10",
                         "--lab-lowpass-form", "zero-lag"))
    assert without_wall_time(zero_lag.to_dict()) == without_wall_time(out)
    # Several trials of one condition are fitted jointly.
    joint = swayfit.fit([BDS1, REAL / "BDS00004.txt"])
    assert len(joint["trials"]) == 2


def test_measures_and_expected_are_the_command_lines():
    py = swayfit.measures(BDS1, age=33, vision="open", surface="firm")
    out = json.loads(cli("measures", str(BDS1), "--age", "33", "--vision", "open", "--surface", "firm"))
    assert py.to_dict() == out
    assert py.recording["column"] == "COPx[cm]"
    exp = swayfit.expected("center-normal", kp=18.0, duration_s=60)
    out = json.loads(cli("expected", "--preset", "center-normal", "--kp", "18", "--duration", "60"))
    assert exp.to_dict() == out


def test_arrays_round_trip_through_the_reader():
    rec = swayfit.read(BDS1)
    assert rec.cop_mm.dtype == np.float64 and rec.cop_mm.shape == (6000,)
    assert rec.rate_hz == 100.0
    # The samples written out and read back: the same trace (the reader
    # removes the mean again, a change of 1e-14 mm) and the same measures.
    again = swayfit.read(bytes(swayfit._swayfit.samples_text(rec.cop_mm, 100.0, None)))
    assert np.allclose(again.cop_mm, rec.cop_mm, rtol=0, atol=1e-12)
    from_file = swayfit.measures(BDS1).measures
    from_array = swayfit.measures(cop_mm=rec.cop_mm, rate_hz=rec.rate_hz).measures
    assert from_array.keys() == from_file.keys()
    for k in from_file:
        assert from_array[k] == pytest.approx(from_file[k], rel=1e-12), k
    # A simulated trial: the fit of its arrays recovers the parameters.
    sim = swayfit.simulate("center-normal", duration_s=120, seed=7)
    assert sim["fell_at_s"] is None
    assert np.allclose(np.diff(sim["time_s"]), 0.01)
    f = swayfit.fit(cop_mm=sim["cop_ap_mm"], rate_hz=100.0)
    assert abs(f.params["kp"] / 16.7 - 1) < 0.25, f.params
    # Other rates are resampled to the model's 100 Hz, with a warning.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = swayfit.fit(cop_mm=np.repeat(sim["cop_ap_mm"], 2), rate_hz=200.0)
    assert any("resampled" in str(w.message) or "200" in str(w.message) for w in caught), caught
    assert m.params["kp"] > 0


def test_a_batch_is_the_command_lines_table(tmp_path):
    session = tmp_path / "session"
    for sub, name in (("S01", "BDS00001.txt"), ("S01", "BDS00004.txt"), ("S02", "BDS00037.txt")):
        (session / sub).mkdir(parents=True, exist_ok=True)
        shutil.copy(REAL / name, session / sub / name)
    out = tmp_path / "cli.csv"
    subprocess.run([cli_path(), "batch", str(session), "--out", str(out), "--height", "1.7",
                    "--mass", "70", "--age", "40"], check=True, capture_output=True)
    table = swayfit.batch(session, height_m=1.7, mass_kg=70, age=40, jobs=2)
    import csv
    with open(out) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert list(table.keys()) == header
    files = list(table["file"])
    assert files == ["S01/BDS00001.txt", "S01/BDS00004.txt", "S02/BDS00037.txt"]
    for i, row in enumerate(rows[1:]):
        for name, cell in zip(header, row):
            value = list(table[name])[i]
            if cell == "":
                assert value != value or value == "", (name, value)
            else:
                try:
                    assert float(cell) == value, (name, cell, value)
                except ValueError:
                    assert cell == value, (name, cell, value)


def test_compare_agrees_with_the_command_line(tmp_path):
    first, second = tmp_path / "march", tmp_path / "september"
    for visit, names in ((first, ["BDS00001.txt", "BDS00004.txt"]), (second, ["BDS00001.txt"])):
        visit.mkdir()
        for name in names:
            shutil.copy(REAL / name, visit / name)
    subjects = REAL / "BDSinfo_subset.tsv"
    out = tmp_path / "cli.json"
    subprocess.run([cli_path(), "compare", "--first", str(first), "--second", str(second),
                    "--subjects", str(subjects), "--out", str(out)], check=True, capture_output=True)
    page, table = tmp_path / "c.html", tmp_path / "c.csv"
    c = swayfit.compare(first, second, subjects=subjects, jobs=2, page=page, table=table)
    with open(out) as f:
        assert json.load(f) == c
    # The same trial in both visits: every ratio is 1, inside the MDC.
    assert c["changes"] and all(abs(ch["ratio"] - 1) < 1e-12 for ch in c["changes"])
    assert all(ch["vision"] == "open" and ch["exceeds_mdc"] is False for ch in c["changes"])
    assert any("eyes closed, firm: only in march" in n for n in c["notes"])
    assert "<svg" in page.read_text()
    assert len(table.read_text().splitlines()) == len(c["changes"]) + 1
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.compare(tmp_path / "none", second)
    assert e.value.field == "first"


def test_group_agrees_with_the_command_line(tmp_path):
    study = tmp_path / "study"
    study.mkdir()
    rows = ["file,subject,age,sex,height_m,mass_kg,vision,surface,trial"]
    for s in range(3):
        for vision, kn in (("open", 700), ("closed", 1400)):
            name = f"S{s}-{vision}.csv"
            trace = subprocess.run([cli_path(), "simulate", "--kn", str(kn), "--kp", str(15 + s),
                                    "--duration-s", "60", "--seed", str(10 * s + kn)],
                                   check=True, capture_output=True).stdout
            (study / name).write_bytes(trace)
            rows.append(f"{name},S{s},40,female,,,{vision},firm,1")
    subjects = tmp_path / "subjects.csv"
    subjects.write_text("\n".join(rows) + "\n")
    out = tmp_path / "cli.json"
    subprocess.run([cli_path(), "group", str(study), "--subjects", str(subjects), "--effect", "vision",
                    "--out", str(out)], check=True, capture_output=True)
    table = tmp_path / "effects.csv"
    g = swayfit.group(study, subjects=subjects, effect="vision", jobs=2, table=table)
    with open(out) as f:
        assert json.load(f) == g
    kn = next(q for q in g["quantities"] if q["quantity"] == "kn")
    assert kn["n_subjects"] == 3 and kn["effects"][0]["effect"] == "vision: closed / open"
    assert len(table.read_text().splitlines()) == 1 + len(g["quantities"])
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.group(study, subjects=subjects, effect="colour")
    assert e.value.field == "options.effect"


def test_a_batch_without_pandas_is_a_dict_of_columns(tmp_path):
    from swayfit import _columns
    text = "file,kp_nm_per_deg,error\na.txt,17.5,\nb.txt,,bad\n"
    cols = _columns(text)
    assert cols["file"] == ["a.txt", "b.txt"]
    assert cols["kp_nm_per_deg"][0] == 17.5 and np.isnan(cols["kp_nm_per_deg"][1])
    assert cols["error"] == ["", "bad"]


def test_a_bad_file_raises_the_precise_error():
    bad = b"time_s,cop_ap_mm\n0.00,1.0\n0.01,oops\n"
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.measures(bad)
    assert e.value.code == "not-a-number"
    assert (e.value.line, e.value.column) == (3, 2)
    assert "oops" in e.value.detail
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.fit(BDS1, rate="fast")
    assert e.value.code == "invalid-options" and e.value.field == "options.rate"
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.fit(BDS1, age=200)
    assert e.value.field == "options.age" and "0 to 120" in e.value.detail
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.expected(kp=1e9)
    assert e.value.code == "invalid-parameters"
    with pytest.raises(TypeError):
        swayfit.measures(cop_mm=np.zeros(10))


def test_the_gil_is_released_while_fitting():
    """Two fits on two Python threads finish; neither holds the other."""
    import threading
    results = []

    def work():
        results.append(swayfit.fit(BDS1).params["kp"])

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 2 and results[0] == results[1]


def test_a_window_and_a_split_file_reach_the_reader_by_their_names(tmp_path):
    rec = swayfit.read(BDS1, start_s=10, end_s=50)
    assert rec.to_dict()["duration_s"] == pytest.approx(40.0)
    assert rec.to_dict()["piece"]["start_s"] == pytest.approx(10.0)
    # Two trials in one file, a label column between them: the fit's trials.
    lines = BDS1.read_text().splitlines()
    other = (REAL / "BDS00004.txt").read_text().splitlines()
    day = ["Time[s]\tCOPx[cm]\tCOPy[cm]\ttrial"]
    rows = [(l, "A") for l in lines[1:]] + [(l, "B") for l in other[1:]]
    for i, (line, label) in enumerate(rows):
        c = line.split("\t")
        day.append(f"{i / 100:.2f}\t{c[7]}\t{c[8]}\t{label}")
    path = tmp_path / "day.txt"
    path.write_text("\n".join(day) + "\n")
    fit = swayfit.fit(path, split_on="trial")
    assert [t["trial"] for t in fit.to_dict()["trials"]] == ["day.txt#1", "day.txt#2"]
    with pytest.raises(swayfit.SwayfitError) as e:
        swayfit.read(BDS1, start_s=30, end_s=75)
    assert e.value.code == "window-outside-record" and "60 s long" in e.value.detail
