//! Files as a lab's day produces them, made from real BDS trials (time,
//! Fx Fy Fz in N, Mx My Mz in N·m, COPx COPy in cm; AP on x): a Bertec
//! plate's axes, several trials in one file, a Wii Balance Board's four
//! corners, a headerless force export and a two-plate export. The tests
//! read them; `cargo run --example lab_day_files -- OUT_DIR` writes them
//! out for a look (and for other readers to check).
#![allow(dead_code)]

/// One BDS row: time, s; forces, N; moments, N·m; COP, cm.
#[derive(Debug, Clone, Copy)]
pub struct BdsRow {
    pub t: f64,
    pub f: [f64; 3],
    pub m: [f64; 3],
    pub cop_cm: [f64; 2],
}

/// A BDS trial's rows.
pub fn bds_rows(text: &str) -> Vec<BdsRow> {
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<f64> = l.split('\t').map(|x| x.trim().parse().unwrap()).collect();
            BdsRow {
                t: c[0],
                f: [c[1], c[2], c[3]],
                m: [c[4], c[5], c[6]],
                cop_cm: [c[7], c[8]],
            }
        })
        .collect()
}

fn table(header: &str, rows: impl Iterator<Item = String>) -> String {
    let mut out = format!("{header}\n");
    for r in rows {
        out.push_str(&r);
        out.push('\n');
    }
    out
}

/// A Bertec export of the trial: AP on the plate's y, ML on its x (its
/// COP columns swapped).
pub fn bertec_cop(text: &str) -> String {
    table(
        "Time[s]\tCOPx[cm]\tCOPy[cm]",
        bds_rows(text)
            .into_iter()
            .map(|r| format!("{}\t{}\t{}", r.t, r.cop_cm[1], r.cop_cm[0])),
    )
}

/// A Bertec forces-and-moments export of the trial: the plate turned a
/// quarter so its y points forward. With AP on y, COP_AP = Mx'/Fz and
/// COP_ML = −My'/Fz, so Mx' = −My, My' = −Mx, and the shears swap.
pub fn bertec_forces(text: &str) -> String {
    table(
        "Time[s]\tFx[N]\tFy[N]\tFz[N]\tMx[Nm]\tMy[Nm]\tMz[Nm]",
        bds_rows(text).into_iter().map(|r| {
            format!(
                "{}\t{}\t{}\t{}\t{}\t{}\t{}",
                r.t, r.f[1], r.f[0], r.f[2], -r.m[1], -r.m[0], r.m[2]
            )
        }),
    )
}
