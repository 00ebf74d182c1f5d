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

/// How the trials of a day file are marked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Marked {
    /// A `trial` column of labels (blank between trials).
    Labels,
    /// A `trigger` channel at 5 V during each trial, 0 V between.
    Trigger,
}

/// The unloaded plate's offsets between trials (N, N·m): what a baseline
/// takes off.
pub const PLATE_OFFSETS: [f64; 6] = [1.5, -2.0, 12.0, 0.8, -1.1, 0.3];

/// One file of a lab's day: the trials one after another on one clock,
/// `gap_s` of the empty plate before each (forces at the plate's offsets,
/// the COP columns at 0), marked by labels or a trigger. With `forces`,
/// the plate's channels (each offset by [`PLATE_OFFSETS`] throughout),
/// else the COP columns.
pub fn day_file(trials: &[(&str, &str)], gap_s: f64, marked: Marked, forces: bool) -> String {
    let rate = 100.0;
    let mark_name = match marked {
        Marked::Labels => "trial",
        Marked::Trigger => "trigger",
    };
    let header = if forces {
        format!("Time[s]\tFx[N]\tFy[N]\tFz[N]\tMx[Nm]\tMy[Nm]\tMz[Nm]\t{mark_name}")
    } else {
        format!("Time[s]\tCOPx[cm]\tCOPy[cm]\t{mark_name}")
    };
    let mut out = format!("{header}\n");
    let mut i = 0usize;
    let mut row = |out: &mut String, r: Option<&BdsRow>, mark: &str| {
        let t = i as f64 / rate;
        i += 1;
        let cells = if forces {
            let f = r.map_or([0.0; 3], |r| r.f);
            let m = r.map_or([0.0; 3], |r| r.m);
            let o = PLATE_OFFSETS;
            format!(
                "{t:.2}\t{}\t{}\t{}\t{}\t{}\t{}",
                f[0] + o[0],
                f[1] + o[1],
                f[2] + o[2],
                m[0] + o[3],
                m[1] + o[4],
                m[2] + o[5]
            )
        } else {
            let c = r.map_or([0.0; 2], |r| r.cop_cm);
            format!("{t:.2}\t{}\t{}", c[0], c[1])
        };
        out.push_str(&format!("{cells}\t{mark}\n"));
    };
    for (label, text) in trials {
        let (on, off) = match marked {
            Marked::Labels => (*label, ""),
            Marked::Trigger => ("5", "0"),
        };
        for _ in 0..(gap_s * rate).round() as usize {
            row(&mut out, None, off);
        }
        for r in bds_rows(text) {
            row(&mut out, Some(&r), on);
        }
    }
    out
}
