//! Four-corner boards (the Wii Balance Board): four load cells, no COP
//! column. TL and TR are the front sensors (the toes); AP is positive
//! toward them, ML toward the right. With the sensors' spacing L (left–
//! right) and W (front–back) and each load less its tare, times its gain:
//!
//! COP_ML = (L/2)·((TR + BR) − (TL + BL)) / ΣF,
//! COP_AP = (W/2)·((TL + TR) − (BL + BR)) / ΣF.
//!
//! A load's unit cancels in the COP; it matters only for the check that
//! someone stands on the board (ΣF ≥ [`MIN_BOARD_LOAD_KG`]).

use super::axis::Axis;
use super::columns::normalise;
use super::error::RecordingError;

/// The Wii Balance Board's sensor spacing, mm: left–right, front–back.
pub const WII_BOARD_SIZE_MM: [f64; 2] = [433.0, 238.0];

/// The least total load of someone standing, kg.
pub const MIN_BOARD_LOAD_KG: f64 = 10.0;

/// Largest board side taken, mm.
pub const MAX_BOARD_SIDE_MM: f64 = 2000.0;

/// Longest tare at the start of a file, s.
pub const MAX_TARE_S: f64 = 60.0;

/// Standard gravity, m/s², to read loads in N as kg.
const G: f64 = 9.80665;

/// How to read a four-corner board.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoardOptions {
    /// Sensor spacing, mm: left–right, front–back (default the Wii board's).
    pub size_mm: Option<Vec<f64>>,
    /// Seconds at the start of the file with the board empty: each
    /// sensor's mean over them is its tare.
    pub tare_s: Option<f64>,
    /// The empty board's readings, TL TR BL BR (instead of `tare_s`).
    pub offsets: Option<Vec<f64>>,
    /// Each sensor's gain, TL TR BL BR (a linear calibration, Leach 2014).
    pub gains: Option<Vec<f64>>,
}

impl BoardOptions {
    /// Values that cannot be right, refused before any row is read.
    pub(super) fn check(&self) -> Result<(), RecordingError> {
        let bad =
            |option: &'static str, why: String| Err(RecordingError::InvalidBoard { option, why });
        if let Some(s) = &self.size_mm
            && (s.len() != 2
                || s.iter()
                    .any(|v| !(v.is_finite() && *v > 0.0 && *v <= MAX_BOARD_SIDE_MM)))
        {
            return bad(
                "board_size_mm",
                format!(
                    "{s:?}: give left–right,front–back, each 0 < mm ≤ {MAX_BOARD_SIDE_MM} (a board has an area)"
                ),
            );
        }
        if let Some(t) = self.tare_s
            && !(t.is_finite() && t > 0.0 && t <= MAX_TARE_S)
        {
            return bad("board_tare_s", format!("{t}: give 0 < s ≤ {MAX_TARE_S}"));
        }
        if self.tare_s.is_some() && self.offsets.is_some() {
            return bad(
                "board_offsets",
                "given with board_tare_s: give one tare".into(),
            );
        }
        if let Some(o) = &self.offsets
            && (o.len() != 4 || o.iter().any(|v| !v.is_finite()))
        {
            return bad(
                "board_offsets",
                format!("{o:?}: give four finite readings, TL,TR,BL,BR"),
            );
        }
        if let Some(g) = &self.gains
            && (g.len() != 4 || g.iter().any(|v| !(v.is_finite() && *v > 0.0)))
        {
            return bad(
                "board_gains",
                format!("{g:?}: give four positive gains, TL,TR,BL,BR"),
            );
        }
        Ok(())
    }

    fn size(&self) -> [f64; 2] {
        match self.size_mm.as_deref() {
            Some([l, w]) => [*l, *w],
            _ => WII_BOARD_SIZE_MM,
        }
    }
}

/// Which corner a column is (`TL`, `TopLeft`, `top_left`, `BottomRight[kg]`).
fn corner(name: &str) -> Option<usize> {
    match normalise(name).as_str() {
        "tl" | "topleft" | "fl" | "frontleft" => Some(0),
        "tr" | "topright" | "fr" | "frontright" => Some(1),
        "bl" | "bottomleft" | "rl" | "rearleft" | "backleft" => Some(2),
        "br" | "bottomright" | "rr" | "rearright" | "backright" => Some(3),
        _ => None,
    }
}

/// True for a corner's column: never a COP column.
pub(super) fn is_corner(name: &str) -> bool {
    corner(name).is_some()
}

/// A board's four corner columns (TL TR BL BR) and their loads' unit.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct BoardColumns {
    pub corners: [usize; 4],
    /// kg per unit of the columns (1 for kg, 1/g for N).
    pub kg_per_unit: f64,
    /// The loads' unit was stated (header, units row), not assumed.
    pub unit_stated: bool,
    pub size_mm: [f64; 2],
    /// Each sensor's tare (set once the rows are read) and gain.
    pub offsets: [f64; 4],
    pub gains: [f64; 4],
}

/// The board's columns, when the file has all four corners.
pub(super) fn board_columns(
    names: &[String],
    units_row: &[Option<String>],
    opts: &BoardOptions,
) -> Option<BoardColumns> {
    let mut corners = [usize::MAX; 4];
    for (i, n) in names.iter().enumerate() {
        if let Some(c) = corner(n)
            && corners[c] == usize::MAX
        {
            corners[c] = i;
        }
    }
    if corners.contains(&usize::MAX) {
        return None;
    }
    let unit = |i: usize| {
        let n = &names[i];
        let bracket = match (n.find(['[', '(']), n.rfind([']', ')'])) {
            (Some(a), Some(b)) if b > a => Some(n[a + 1..b].trim().to_lowercase()),
            _ => None,
        };
        bracket.or_else(|| units_row.get(i).cloned().flatten())
    };
    let (kg_per_unit, unit_stated) = match unit(corners[0]).as_deref() {
        Some("n") => (1.0 / G, true),
        Some("kg") => (1.0, true),
        _ => (1.0, false),
    };
    let four = |v: &Option<Vec<f64>>, default: f64| match v.as_deref() {
        Some([a, b, c, d]) => [*a, *b, *c, *d],
        _ => [default; 4],
    };
    Some(BoardColumns {
        corners,
        kg_per_unit,
        unit_stated,
        size_mm: opts.size(),
        offsets: four(&opts.offsets, 0.0),
        gains: four(&opts.gains, 1.0),
    })
}

impl BoardColumns {
    /// The COP along `axis`, mm, row by row from the four loads (as read,
    /// TL TR BL BR), or the first row where the board holds less than
    /// [`MIN_BOARD_LOAD_KG`] (its index and total, kg).
    pub fn cop_mm(&self, axis: Axis, loads: [&[f64]; 4]) -> Result<Vec<f64>, (usize, f64)> {
        let n = loads[0].len();
        let [l, w] = self.size_mm;
        let mut out = Vec::with_capacity(n);
        #[allow(clippy::needless_range_loop)] // row i of four columns
        for i in 0..n {
            let f: [f64; 4] =
                std::array::from_fn(|k| self.gains[k] * (loads[k][i] - self.offsets[k]));
            let total = f.iter().sum::<f64>();
            let total_kg = total * self.kg_per_unit;
            // A blank load stays a gap, for the gap stage to fill or refuse.
            if total_kg.is_nan() {
                out.push(f64::NAN);
                continue;
            }
            if total_kg < MIN_BOARD_LOAD_KG {
                return Err((i, total_kg));
            }
            let [tl, tr, bl, br] = f;
            out.push(match axis {
                Axis::Ap => 0.5 * w * ((tl + tr) - (bl + br)) / total,
                Axis::Ml => 0.5 * l * ((tr + br) - (tl + bl)) / total,
            });
        }
        Ok(out)
    }

    /// The name answers give the COP of `axis`.
    pub fn formula(&self, axis: Axis) -> String {
        match axis {
            Axis::Ap => "board (TL+TR−BL−BR)/ΣF".into(),
            Axis::Ml => "board (TR+BR−TL−BL)/ΣF".into(),
        }
    }

    /// Why the board's axes are what they are.
    pub fn reason(&self) -> String {
        let [l, w] = self.size_mm;
        format!(
            "no COP column: four corner loads (a balance board, TL/TR at the toes), sensors {l} mm left–right × {w} mm front–back"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_board_s_cop_is_its_loads_moment_over_its_weight() {
        let names: Vec<String> = ["time", "TL", "TR", "BL", "BR"].map(String::from).to_vec();
        let b = board_columns(&names, &[], &BoardOptions::default()).unwrap();
        assert_eq!(b.corners, [1, 2, 3, 4]);
        // All on the toes: AP at +W/2; all on the right: ML at +L/2.
        let (front, none) = ([40.0], [0.0]);
        let ap = b.cop_mm(Axis::Ap, [&front, &front, &none, &none]).unwrap();
        assert_eq!(ap, [119.0]);
        let ml = b.cop_mm(Axis::Ml, [&none, &front, &none, &front]).unwrap();
        assert_eq!(ml, [216.5]);
        // An empty board is refused with its row and total.
        let light = [2.0];
        assert_eq!(
            b.cop_mm(Axis::Ap, [&light, &light, &light, &light]),
            Err((0, 8.0))
        );
        let zero_area = BoardOptions {
            size_mm: Some(vec![433.0, 0.0]),
            ..Default::default()
        };
        assert!(zero_area.check().is_err());
        assert!(corner("BottomRight[kg]") == Some(3) && corner("top_left") == Some(0));
    }
}
