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

/// An AMTI NetForce/BioAnalysis-style export: no header, white space
/// between cells, time then Fx Fy Fz (N) Mx My Mz (N·m).
pub fn headerless_forces(text: &str) -> String {
    let mut out = String::new();
    for r in bds_rows(text) {
        out.push_str(&format!(
            "{:.3}  {}  {}  {}  {}  {}  {}\n",
            r.t, r.f[0], r.f[1], r.f[2], r.m[0], r.m[1], r.m[2]
        ));
    }
    out
}

/// A foot on each of two plates side by side, their centres `spacing_mm`
/// apart along ML (plate 1 at the left): each foot's COP at its plate's
/// centre in ML and at the net COP in AP, the load shared so that the net
/// COP is the trial's own (from its moments): Fz₂/Fz = ½ + y/spacing.
pub fn two_plates(text: &str, spacing_mm: f64) -> String {
    table(
        "Time\tFx1\tFy1\tFz1\tMx1\tMy1\tMz1\tFx2\tFy2\tFz2\tMx2\tMy2\tMz2",
        bds_rows(text).into_iter().map(|r| {
            let fz = r.f[2];
            let x_m = -r.m[1] / fz;
            let y_mm = r.m[0] / fz * 1000.0;
            let share2 = 0.5 + y_mm / spacing_mm;
            let plate = |share: f64| {
                let fz_k = share * fz;
                format!(
                    "{}\t{}\t{}\t0\t{}\t{}",
                    share * r.f[0],
                    share * r.f[1],
                    fz_k,
                    -x_m * fz_k,
                    share * r.m[2]
                )
            };
            format!("{}\t{}\t{}", r.t, plate(1.0 - share2), plate(share2))
        }),
    )
}

/// A Wii Balance Board's error as Leach et al. (2014) calibrate it away:
/// each sensor reads `true / gain + offset` (kg).
pub const WII_GAINS: [f64; 4] = [1.04, 0.97, 1.05, 0.95];
pub const WII_OFFSETS_KG: [f64; 4] = [2.1, 1.4, 3.0, 0.8];

/// A Wii Balance Board export of the trial: `tare_s` of the empty board,
/// then the trial's load shared over the four sensors so that its COP is
/// the trial's own (from its moments; the board's 433 × 238 mm spacing,
/// no twist: TL + BR = TR + BL), each sensor reading with
/// [`WII_GAINS`] and [`WII_OFFSETS_KG`], the time stamps late by 0–3 ms
/// as a Bluetooth board's are (the loads at those instants).
pub fn wii_board(text: &str, tare_s: f64, mass_scale: f64) -> String {
    let rows = bds_rows(text);
    let [l, w] = [433.0, 238.0];
    let jitter = |k: usize| ((k * 7919) % 31) as f64 / 31.0 * 0.003;
    let mut out = String::from("Time[s]\tTL[kg]\tTR[kg]\tBL[kg]\tBR[kg]\n");
    let reading = |k: usize, load: f64| load / WII_GAINS[k] + WII_OFFSETS_KG[k];
    let n_tare = (tare_s * 100.0).round() as usize;
    for k in 0..n_tare {
        let t = k as f64 / 100.0 + jitter(k);
        let r: Vec<String> = (0..4).map(|s| format!("{:.5}", reading(s, 0.0))).collect();
        out.push_str(&format!("{t:.4}\t{}\n", r.join("\t")));
    }
    // The trial's COP and load at time t, by linear interpolation.
    let at = |t: f64| {
        let i = ((t * 100.0).floor() as usize).min(rows.len() - 2);
        let u = t * 100.0 - i as f64;
        let lerp = |f: &dyn Fn(&BdsRow) -> f64| f(&rows[i]) + u * (f(&rows[i + 1]) - f(&rows[i]));
        let fz = lerp(&|r| r.f[2]);
        let ap = lerp(&|r| -r.m[1] / r.f[2] * 1000.0);
        let ml = lerp(&|r| r.m[0] / r.f[2] * 1000.0);
        (fz / 9.80665 * mass_scale, ap, ml)
    };
    for k in 0..rows.len() - 1 {
        let t_trial = k as f64 / 100.0 + jitter(k + n_tare);
        let (f, a, m) = at(t_trial);
        let (p, q) = (a * f / w, m * f / l);
        let loads = [
            f / 4.0 + p / 2.0 - q / 2.0,
            f / 4.0 + p / 2.0 + q / 2.0,
            f / 4.0 - p / 2.0 - q / 2.0,
            f / 4.0 - p / 2.0 + q / 2.0,
        ];
        let r: Vec<String> = (0..4)
            .map(|s| format!("{:.5}", reading(s, loads[s])))
            .collect();
        out.push_str(&format!("{:.4}\t{}\n", tare_s + t_trial, r.join("\t")));
    }
    out
}
