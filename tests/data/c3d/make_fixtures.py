"""Writes the C3D force-platform fixtures from a real BDS trial with ezc3d
(the reference C3D library, `pip install ezc3d`, here 1.7.2), and ezc3d's
own centre of pressure of each, for swayfit's reader to be checked against.

    python3 tests/data/c3d/make_fixtures.py

Input: the first 12 s of tests/data/real/BDS00001.txt (forces N, moments
N·m at the plate's surface; CC BY 4.0, Santos & Duarte 2016, see
tests/data/real/README.md), brought to a 200-Hz analog rate (two analog
samples per 100-Hz frame) by linear interpolation. One file per plate type:

- type1.c3d: Fx Fy Fz Px Py Tz (the COP as channels), float data;
- type2.c3d: Fx Fy Fz Mx My Mz (N·mm) about a transducer origin 40 mm below
  the surface (and 2, −3 mm off its centre);
- type3.c3d: Kistler's eight channels (fx12 fx34 fy14 fy23 fz1..fz4) with
  sensor offsets a, b and az0, and a COP correction polynomial (FPCOPPOLY);
- type4.c3d: type 2's channels through the inverse of a calibration matrix
  (CAL_MATRIX), float data;
- rotated.c3d: type 2 on a plate turned 90° in the lab (its x along the
  lab's y), and a second plate that carries nothing but noise;
- two_plates.c3d: one foot on each of two plates side by side, the weight
  shared 45–55 %, their net COP the BDS trial's.

Each `NAME.c3d` gets `NAME.cop.csv`: ezc3d's COP of platform 1 (for
two_plates: the net COP of both, weighted by their vertical forces) at the
analog rate, in platform 1's own frame (x, y, mm), every sample.
"""

import os
import numpy as np
import ezc3d

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "..", "real", "BDS00001.txt")
FRAME_RATE, ANALOG_RATE, SECONDS = 100.0, 200.0, 12.0


def bds_forces():
    d = np.loadtxt(SOURCE, skiprows=1)
    n = int(SECONDS * FRAME_RATE)
    d = d[:n]
    t = np.arange(n) / FRAME_RATE
    ta = np.arange(int(SECONDS * ANALOG_RATE)) / ANALOG_RATE
    ta = ta[ta <= t[-1]]
    col = lambda j: np.interp(ta, t, d[:, j])
    f = np.vstack([col(1), col(2), col(3)])
    m_nmm = np.vstack([col(4), col(5), col(6)]) * 1000.0
    return f, m_nmm


def corners(center, rotated=False):
    # Corner order as force plates give it: axis x = c1 -> c0, axis y = c3 -> c0.
    hx, hy = 250.0, 200.0
    local = np.array([[hx, hy, 0], [-hx, hy, 0], [-hx, -hy, 0], [hx, -hy, 0]])
    if rotated:
        rot = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])
        local = local @ rot.T
    return local + np.array(center)


def add_ints(c, group, name, values):
    """An INT parameter (ezc3d's add_parameter stores integer lists as floats)."""
    c.add_parameter(group, name, [0.0])
    c["parameters"][group][name]["type"] = ezc3d.ezc3d.INT
    c["parameters"][group][name]["value"] = np.array(values, dtype=int)


def new_c3d(n_analog, labels, plates):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [FRAME_RATE]
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["parameters"]["ANALOG"]["RATE"]["value"] = [ANALOG_RATE]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(labels)
    c["parameters"]["ANALOG"]["UNITS"]["value"] = tuple("V" for _ in labels)
    add_ints(c, "FORCE_PLATFORM", "USED", [len(plates)])
    add_ints(c, "FORCE_PLATFORM", "TYPE", [p["type"] for p in plates])
    add_ints(c, "FORCE_PLATFORM", "ZERO", [1, 0])
    corners_all = np.concatenate([p["corners"] for p in plates]).reshape(len(plates), 4, 3)
    c.add_parameter("FORCE_PLATFORM", "CORNERS", np.transpose(corners_all, (2, 1, 0)).astype(float))
    origins = np.array([p["origin"] for p in plates]).T
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", origins.astype(float))
    width = max(len(p["channels"]) for p in plates)
    ch = np.zeros((width, len(plates)), dtype=int)
    for i, p in enumerate(plates):
        ch[: len(p["channels"]), i] = p["channels"]
    add_ints(c, "FORCE_PLATFORM", "CHANNEL", ch)
    return c


def plate_frame(cs):
    """Rows x, y, z of a plate's frame from its corners (3 x 4), and its centre."""
    x = cs[:, 0] - cs[:, 1]
    y = cs[:, 0] - cs[:, 3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    return np.vstack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)]), cs.mean(axis=1)


def write(name, c, analogs, n_frames, net=False):
    c["data"]["points"] = np.zeros((4, 0, n_frames))
    c["data"]["analogs"] = analogs[np.newaxis, :, :]
    path = os.path.join(HERE, name + ".c3d")
    c.write(path)
    # ezc3d's COP of platform 1, in that plate's frame.
    back = ezc3d.c3d(path, extract_forceplat_data=True)
    pf = back["data"]["platform"][0]
    cop = pf["center_of_pressure"]
    cs = np.array(pf["corners"]).T if np.array(pf["corners"]).shape[0] == 3 else np.array(pf["corners"])
    x = cs[0] - cs[1]
    y = cs[0] - cs[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    r = np.vstack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)])
    local = r @ (cop - cs.mean(axis=0)[:, None])
    if net:
        # The net COP of every platform, weighted by its vertical force, in
        # platform 1's frame.
        plats = back["data"]["platform"]
        fz = [np.array(p["force"])[2] for p in plats]
        lab = sum(f * np.array(p["center_of_pressure"]) for f, p in zip(fz, plats)) / sum(fz)
        r1, c1 = plate_frame(np.array(plats[0]["corners"]))
        local = r1 @ (lab - c1[:, None])
    with open(os.path.join(HERE, name + ".cop.csv"), "w") as out:
        out.write("x_mm,y_mm\n")
        for a, b in local[:2].T:
            out.write(f"{a:.6f},{b:.6f}\n")
    print(name, path, os.path.getsize(path), "bytes", cop.shape)


def main():
    f, m = bds_forces()
    n = f.shape[1]
    n_frames = n // 2
    f, m = f[:, : 2 * n_frames], m[:, : 2 * n_frames]
    n = 2 * n_frames
    center = [250.0, 200.0, 0.0]

    # Type 1: COP as channels (mm in the plate frame), free moment Tz.
    cop_x = -m[1] / f[2]
    cop_y = m[0] / f[2]
    c = new_c3d(n, ["Fx", "Fy", "Fz", "Px", "Py", "Tz"],
                [dict(type=1, corners=corners(center), origin=[0, 0, 0], channels=[1, 2, 3, 4, 5, 6])])
    write("type1", c, np.vstack([f, cop_x, cop_y, m[2]]), n_frames)

    # Type 2: moments about a transducer origin 40 mm below the surface,
    # M_origin = M_surface - F x o, with o = (2, -3, -40) mm.
    o = np.array([2.0, -3.0, -40.0])
    m_origin = m - np.cross(f.T, o).T
    c = new_c3d(n, ["Fx", "Fy", "Fz", "Mx", "My", "Mz"],
                [dict(type=2, corners=corners(center), origin=o.tolist(), channels=[1, 2, 3, 4, 5, 6])])
    write("type2", c, np.vstack([f, m_origin]), n_frames)

    # Type 3 (Kistler): sensor offsets a, b (mm), az0 (mm, negative).
    a, b, az0 = 120.0, 200.0, -45.0
    m_raw = m - np.cross(f.T, np.array([0, 0, az0])).T
    fz = f[2]
    # fz1..fz4 from Fz, Mx = b(fz1+fz2-fz3-fz4), My = a(fz2+fz3-fz1-fz4)
    # and fz1+fz3 = fz2+fz4, sample by sample.
    A = np.array([[1, 1, 1, 1], [b, b, -b, -b], [-a, a, a, -a], [1, -1, 1, -1]])
    rhs = np.vstack([fz, m_raw[0], m_raw[1], np.zeros(n)])
    fzs = np.linalg.solve(A, rhs)
    channels = np.vstack([f[0] / 2, f[0] / 2, f[1] / 2, f[1] / 2, fzs])
    c = new_c3d(n, ["Fx12", "Fx34", "Fy14", "Fy23", "Fz1", "Fz2", "Fz3", "Fz4"],
                [dict(type=3, corners=corners(center), origin=[a, b, az0], channels=list(range(1, 9)))])
    poly = [0.0] * 12
    poly[5], poly[11] = 2e-3, -1e-3
    c.add_parameter("FORCE_PLATFORM", "FPCOPPOLY", [[v] for v in poly])
    write("type3", c, channels, n_frames)

    # Type 4: type 2's forces and moments (origin at the surface) through a
    # calibration matrix's inverse.
    cal = np.eye(6) * np.array([500.0, 500.0, 1000.0, 80.0, 80.0, 60.0])
    cal[0, 1], cal[2, 0], cal[3, 4] = 4.0, -6.0, 1.5
    volts = np.linalg.solve(cal, np.vstack([f, m]))
    c = new_c3d(n, ["ch1", "ch2", "ch3", "ch4", "ch5", "ch6"],
                [dict(type=4, corners=corners(center), origin=[0, 0, -1e-9], channels=[1, 2, 3, 4, 5, 6])])
    c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal.reshape(6, 6, 1).tolist())
    write("type4", c, volts, n_frames)

    # A plate turned 90 degrees, and a second plate with noise only.
    rng = np.random.default_rng(1)
    noise = rng.normal(0, 0.2, (6, n))
    noise[2] += 5.0
    c = new_c3d(n, ["Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1", "Fx2", "Fy2", "Fz2", "Mx2", "My2", "Mz2"],
                [dict(type=2, corners=corners(center, rotated=True), origin=[0, 0, 0], channels=[1, 2, 3, 4, 5, 6]),
                 dict(type=2, corners=corners([900.0, 200.0, 0.0]), origin=[0, 0, 0], channels=[7, 8, 9, 10, 11, 12])])
    write("rotated", c, np.vstack([f, m, noise]), n_frames)

    # Two feet on two plates side by side: the weight shared (45-55 %),
    # each foot's COP 100 mm to its side of the body's, their net the BDS COP.
    share = 0.5 + 0.05 * np.sin(2 * np.pi * 0.2 * np.arange(n) / ANALOG_RATE)
    body = np.vstack([-m[1] / f[2], m[0] / f[2]])  # the body's COP about plate A's centre
    left, right = [250.0, 200.0, 0.0], [250.0, -250.0, 0.0]
    fa, fb = f * share, f * (1 - share)
    pa = body + np.vstack([np.zeros(n), np.full(n, 100.0)])
    pb_lab_y = (f[2] * body[1] - fa[2] * pa[1]) / fb[2]
    pb = np.vstack([body[0], pb_lab_y + (left[1] - right[1])])
    def moments(force, p):
        return np.vstack([p[1] * force[2], -p[0] * force[2], m[2] / 2])
    c = new_c3d(n, ["Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1", "Fx2", "Fy2", "Fz2", "Mx2", "My2", "Mz2"],
                [dict(type=2, corners=corners(left), origin=[0, 0, 0], channels=[1, 2, 3, 4, 5, 6]),
                 dict(type=2, corners=corners(right), origin=[0, 0, 0], channels=[7, 8, 9, 10, 11, 12])])
    write("two_plates", c, np.vstack([fa, moments(fa, pa), fb, moments(fb, pb)]), n_frames, net=True)


if __name__ == "__main__":
    main()
