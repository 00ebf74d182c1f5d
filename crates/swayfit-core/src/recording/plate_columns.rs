//! The two axes of the plate: which column (or which force and moment
//! columns) holds the COP of each, and why.
//!
//! Rules, in order, for the anterior–posterior axis (medio-lateral in
//! brackets): a name with an `ap` (`ml`) token; a `COPx` (`COPy`) name; a
//! bare `x` (`y`) — AMTI, Kistler and BDS plates put AP on x; the COP from
//! the plate's moments, −My/Fz (Mx/Fz), with the plate's x as AP; for the
//! analysed axis only, the only COP-like column, with a warning that the
//! header does not say its axis. A force or moment column is never a COP
//! column. With [`PlateAxes::YAp`] (Bertec) the plate's letters swap: AP
//! is `COPy` or Mx/Fz, ML `COPx` or −My/Fz.

use super::axis::{Axis, PlateAxes};
use super::columns::{force_or_moment, list_columns, normalise, requested_column};
use super::error::RecordingError;
use super::units::{MomentUnits, UnitsSource, tokens};

/// Force and moment columns that give one axis' COP:
/// COP = (sign·M − z₀·F_shear) / Fz, the moments about the plate's origin
/// `z₀` below its top surface moved up to it — the plate makers' formula
/// (x = (−My − z₀·Fx)/Fz, y = (Mx − z₀·Fy)/Fz) and what a C3D type-2 plate
/// with ORIGIN (0, 0, −z₀) gives.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct MomentColumns {
    pub fz: usize,
    pub moment: usize,
    /// The horizontal force along the axis (needed when z₀ ≠ 0).
    pub shear: Option<usize>,
    /// Further plates of a text export with several (`Fz1…`, `Fz2…`):
    /// the net COP is Σ(sign·M − z₀·F + Fz·offset) / ΣFz.
    pub more_plates: Vec<OtherPlate>,
    /// −1 for AP (−My), +1 for ML (+Mx).
    pub sign: f64,
    /// The moment column's unit and where it came from (the header's name
    /// or units row, the `moment_units` option, or N·m assumed).
    pub units: MomentUnits,
    pub units_source: UnitsSource,
}

/// A further plate's channels and where its centre lies along the axis
/// from the first plate's, mm.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct OtherPlate {
    pub fz: usize,
    pub moment: usize,
    pub shear: Option<usize>,
    pub offset_mm: f64,
}

/// How the plate(s) lie: which axis is AP, and for a text export of two
/// plates side by side, the distance between their centres along ML.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Frame {
    pub axes: PlateAxes,
    pub plate_spacing_mm: Option<f64>,
}

impl Frame {
    #[cfg(test)]
    fn of(axes: PlateAxes) -> Frame {
        Frame {
            axes,
            plate_spacing_mm: None,
        }
    }
}

/// The plate number a channel's name ends with (`Fz2` → 2).
fn plate_number(name: &str) -> Option<u32> {
    let n = normalise(name);
    let digits = n.len() - n.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    (digits > 0)
        .then(|| n[n.len() - digits..].parse().ok())
        .flatten()
}

/// The numbered plates a text export has Fz for, in order (none or one: a
/// single plate).
pub(super) fn numbered_plates(names: &[String]) -> Vec<u32> {
    let mut plates: Vec<u32> = names
        .iter()
        .filter(|n| force_moment_axis(n) == Some(('f', 'z')))
        .filter_map(|n| plate_number(n))
        .collect();
    plates.sort_unstable();
    plates.dedup();
    plates
}

/// The column of `kind` on plate axis `axis` of plate `plate`.
fn find_on_plate(names: &[String], kind: char, axis: char, plate: u32) -> Option<usize> {
    names
        .iter()
        .position(|n| force_moment_axis(n) == Some((kind, axis)) && plate_number(n) == Some(plate))
}

impl MomentColumns {
    /// The moment column's unit in N·mm (1000 for N·m).
    pub fn moment_to_nmm(&self) -> f64 {
        self.units.to_nmm()
    }
}

/// Where one axis' COP comes from.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum CopSource {
    Column(usize),
    Moments(MomentColumns),
    /// A four-corner board's loads.
    Board(super::board::BoardColumns),
}

/// One axis: its source, the name it is reported under and why it was chosen.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct AxisColumns {
    pub axis: Axis,
    pub source: CopSource,
    /// The column's header name, or the formula (`-My[Nm]/Fz[N]`).
    pub name: String,
    pub reason: String,
    /// The header does not say which axis it is.
    pub ambiguous: bool,
}

impl AxisColumns {
    /// The file's columns this axis reads.
    pub fn columns(&self) -> Vec<usize> {
        match &self.source {
            CopSource::Column(i) => vec![*i],
            CopSource::Board(b) => b.corners.to_vec(),
            CopSource::Moments(m) => [Some(m.fz), Some(m.moment), m.shear]
                .into_iter()
                .chain(
                    m.more_plates
                        .iter()
                        .flat_map(|p| [Some(p.fz), Some(p.moment), p.shear]),
                )
                .flatten()
                .collect(),
        }
    }
}

/// A force or moment column's kind and plate axis: `Fz[N]`, `My[Nm]`,
/// `Force.Fx1`, `moment_y`, `Tz` (digits of a plate number dropped).
fn force_moment_axis(name: &str) -> Option<(char, char)> {
    let n = normalise(name);
    let n = n.trim_end_matches(|c: char| c.is_ascii_digit());
    let (hint, rest) = if let Some(r) = n.strip_prefix("force") {
        (Some('f'), r)
    } else if let Some(r) = n.strip_prefix("moment").or(n.strip_prefix("torque")) {
        (Some('m'), r)
    } else {
        (None, n)
    };
    let rest = rest.trim_start_matches(['_', '.']);
    let mut chars = rest.chars();
    let (kind, axis) = match (chars.next(), chars.next(), chars.next()) {
        (Some(k @ ('f' | 'm' | 't')), Some(a @ ('x' | 'y' | 'z')), None) => {
            (if k == 'f' { 'f' } else { 'm' }, a)
        }
        (Some(a @ ('x' | 'y' | 'z')), None, None) => (hint?, a),
        _ => return None,
    };
    if hint.is_some_and(|h| h != kind) {
        return None;
    }
    Some((kind, axis))
}

/// The moment unit the header's bracket states (`[Nm]`, `(N.mm)`, `[N·cm]`).
fn moment_unit(name: &str) -> Option<MomentUnits> {
    let (a, b) = (name.find(['[', '(']), name.rfind([']', ')']));
    match (a, b) {
        (Some(a), Some(b)) if b > a => name[a + 1..b].parse().ok(),
        _ => None,
    }
}

/// The first column of `kind` (`f`/`m`) on plate axis `axis`.
fn find_force_moment(names: &[String], kind: char, axis: char) -> Option<usize> {
    names
        .iter()
        .position(|n| force_moment_axis(n) == Some((kind, axis)))
}

/// The moments that give `axis`' COP, if the file has Fz and the moment.
/// Several numbered plates side by side along ML (plate 1 at the left,
/// each next one `plate_spacing_mm` further right) give their net COP; the
/// ML net needs that spacing and is not read without it.
fn moment_source(names: &[String], axis: Axis, frame: &Frame) -> Option<AxisColumns> {
    let axes = frame.axes;
    // The plate's x from −My, its y from +Mx.
    let letter = axis.plate_letter(axes);
    let (moment_axis, sign) = if letter == 'x' {
        ('y', -1.0)
    } else {
        ('x', 1.0)
    };
    let plates = numbered_plates(names);
    let (fz, moment, shear, more_plates) = if plates.len() >= 2 {
        let spacing = match axis {
            Axis::Ap => 0.0,
            Axis::Ml => frame.plate_spacing_mm?,
        };
        let mut channels = plates.iter().enumerate().map(|(k, &p)| {
            Some((
                find_on_plate(names, 'f', 'z', p)?,
                find_on_plate(names, 'm', moment_axis, p)?,
                find_on_plate(names, 'f', letter, p),
                k as f64 * spacing,
            ))
        });
        let (fz, moment, shear, _) = channels.next()??;
        let more: Option<Vec<OtherPlate>> = channels
            .map(|c| {
                c.map(|(fz, moment, shear, offset_mm)| OtherPlate {
                    fz,
                    moment,
                    shear,
                    offset_mm,
                })
            })
            .collect();
        (fz, moment, shear, more?)
    } else {
        (
            find_force_moment(names, 'f', 'z')?,
            find_force_moment(names, 'm', moment_axis)?,
            find_force_moment(names, 'f', letter),
            Vec::new(),
        )
    };
    let unit = moment_unit(&names[moment]);
    let name = if more_plates.is_empty() {
        format!(
            "{}{}/{}",
            if sign < 0.0 { "-" } else { "" },
            names[moment],
            names[fz]
        )
    } else {
        format!(
            "net COP of plates {} from {}…",
            plates
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            names[moment]
        )
    };
    Some(AxisColumns {
        axis,
        source: CopSource::Moments(MomentColumns {
            fz,
            moment,
            shear,
            more_plates,
            sign,
            units: unit.unwrap_or(MomentUnits::Nm),
            units_source: if unit.is_some() {
                UnitsSource::Header
            } else {
                UnitsSource::Assumed
            },
        }),
        reason: format!(
            "no COP column: computed from the plate's moment and vertical force ({name}), the plate's {letter} taken as {} ({})",
            axis.as_str().to_uppercase(),
            axes_said(axes)
        ),
        name,
        ambiguous: false,
    })
}

/// `axis`' COP column by its name, if the header names one.
fn named_column(
    names: &[String],
    candidates: &[usize],
    axis: Axis,
    axes: PlateAxes,
) -> Option<AxisColumns> {
    let letter = axis.plate_letter(axes);
    let column = |i: usize, reason: String| AxisColumns {
        axis,
        source: CopSource::Column(i),
        name: names[i].clone(),
        reason,
        ambiguous: false,
    };
    if let Some(&i) = candidates
        .iter()
        .find(|&&i| tokens(&names[i]).iter().any(|t| t == axis.token()))
    {
        return Some(column(
            i,
            format!("its name says {}", axis.as_str().to_uppercase()),
        ));
    }
    if let Some(&i) = candidates.iter().find(|&&i| {
        let n = normalise(&names[i]);
        n.starts_with("cop") && n.ends_with(letter)
    }) {
        return Some(column(
            i,
            format!(
                "a COP{letter} name: {} on {letter} ({})",
                axis.as_str().to_uppercase(),
                axes_said(axes)
            ),
        ));
    }
    candidates
        .iter()
        .find(|&&i| normalise(&names[i]) == letter.to_string())
        .map(|&i| {
            column(
                i,
                format!(
                    "named {letter}: {} on {letter} ({})",
                    axis.as_str().to_uppercase(),
                    axes_said(axes)
                ),
            )
        })
}

/// The convention as a reason says it: given, or the default and how to
/// change it.
pub(super) fn axes_said(axes: PlateAxes) -> String {
    match axes {
        PlateAxes::XAp => {
            "the default axes=x-ap of AMTI, Kistler and BDS plates; Bertec: axes=y-ap".into()
        }
        PlateAxes::YAp => "axes=y-ap, as Bertec plates".into(),
    }
}

/// The columns that are neither time nor a force or moment.
fn cop_candidates(names: &[String], skip: &[usize]) -> Vec<usize> {
    (0..names.len())
        .filter(|&i| !skip.contains(&i) && force_or_moment(&names[i]).is_none())
        .filter(|&i| !super::board::is_corner(&names[i]))
        .filter(|&i| force_moment_axis(&names[i]).is_none())
        .collect()
}

/// The analysed axis: the requested column, else by the rules above.
pub(super) fn analysed_axis(
    names: &[String],
    skip: &[usize],
    requested: Option<&str>,
    axis: Axis,
    frame: &Frame,
) -> Result<AxisColumns, RecordingError> {
    let axes = frame.axes;
    if let Some(req) = requested {
        let i = requested_column(names, req)?;
        if let Some(kind) = force_or_moment(&names[i]).or(force_moment_axis(&names[i])
            .map(|(k, _)| if k == 'f' { "a force" } else { "a moment" }))
        {
            let hint = match moment_source(names, axis, frame) {
                Some(m) => format!(
                    "; leave column out and the {} COP is computed from the moments ({})",
                    axis.as_str().to_uppercase(),
                    m.name
                ),
                None => String::new(),
            };
            return Err(RecordingError::NotCop {
                column: names[i].clone(),
                kind,
                available: format!("{}{hint}", list_columns(names)),
            });
        }
        return Ok(AxisColumns {
            axis,
            source: CopSource::Column(i),
            name: names[i].clone(),
            reason: format!("the column option, as {}", axis.as_str().to_uppercase()),
            ambiguous: false,
        });
    }
    let candidates = cop_candidates(names, skip);
    if let Some(found) =
        named_column(names, &candidates, axis, axes).or_else(|| moment_source(names, axis, frame))
    {
        return Ok(found);
    }
    let other_named = named_column(names, &candidates, axis.other(), axes).is_some();
    match candidates.as_slice() {
        [only] if !other_named => Ok(AxisColumns {
            axis,
            source: CopSource::Column(*only),
            name: names[*only].clone(),
            reason: "the only COP-like column".into(),
            ambiguous: true,
        }),
        _ if axis == Axis::Ap => Err(RecordingError::AmbiguousColumn {
            available: list_columns(names),
        }),
        _ => Err(RecordingError::NoAxisColumn {
            axis: axis.words(),
            available: list_columns(names),
        }),
    }
}

/// Both axes of a four-corner board, when the file has its corners.
pub(super) fn board_axes(
    names: &[String],
    units_row: &[Option<String>],
    axis: Axis,
    opts: &super::board::BoardOptions,
) -> Option<(AxisColumns, AxisColumns)> {
    let b = super::board::board_columns(names, units_row, opts)?;
    let side = |axis: Axis| AxisColumns {
        axis,
        name: b.formula(axis),
        reason: b.reason(),
        source: CopSource::Board(b.clone()),
        ambiguous: false,
    };
    Some((side(axis), side(axis.other())))
}

/// The other axis, when the header names it (or has its moments); never a
/// guess, never the analysed column.
pub(super) fn other_axis(
    names: &[String],
    skip: &[usize],
    analysed: &AxisColumns,
    frame: &Frame,
) -> Option<AxisColumns> {
    let axes = frame.axes;
    let taken = analysed.columns();
    let candidates: Vec<usize> = cop_candidates(names, skip)
        .into_iter()
        .filter(|i| !taken.contains(i))
        .collect();
    let axis = analysed.axis.other();
    let found = named_column(names, &candidates, axis, axes)
        .or_else(|| moment_source(names, axis, frame))?;
    // Both axes from one file: the same kind of source.
    let same_kind = matches!(
        (&analysed.source, &found.source),
        (CopSource::Column(_), CopSource::Column(_))
            | (CopSource::Moments(_), CopSource::Moments(_))
    );
    same_kind.then_some(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(h: &str) -> Vec<String> {
        h.split('\t').map(String::from).collect()
    }

    const BDS: &str = "Time[s]\tFx[N]\tFy[N]\tFz[N]\tMx[Nm]\tMy[Nm]\tMz[Nm]\tCOPx[cm]\tCOPy[cm]";

    #[test]
    fn bds_columns_are_copx_for_ap_and_copy_for_ml() {
        let n = names(BDS);
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::XAp)).unwrap();
        assert_eq!(ap.source, CopSource::Column(7));
        assert!(
            ap.reason.contains("AP on x (the default axes=x-ap"),
            "{}",
            ap.reason
        );
        let ml = other_axis(&n, &[0], &ap, &Frame::of(PlateAxes::XAp)).unwrap();
        assert_eq!(ml.source, CopSource::Column(8));
        let ml = analysed_axis(&n, &[0], None, Axis::Ml, &Frame::of(PlateAxes::XAp)).unwrap();
        assert_eq!(ml.name, "COPy[cm]");
    }

    #[test]
    fn forces_and_moments_give_the_cop() {
        let n = names("Time[s]\tFx[N]\tFy[N]\tFz[N]\tMx[Nm]\tMy[Nm]\tMz[Nm]");
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::XAp)).unwrap();
        let CopSource::Moments(m) = &ap.source else {
            panic!("{ap:?}")
        };
        assert_eq!((m.fz, m.moment, m.shear, m.sign), (3, 5, Some(1), -1.0));
        assert_eq!(m.moment_to_nmm(), 1000.0);
        assert_eq!(ap.name, "-My[Nm]/Fz[N]");
        let ml = other_axis(&n, &[0], &ap, &Frame::of(PlateAxes::XAp)).unwrap();
        let CopSource::Moments(m) = &ml.source else {
            panic!()
        };
        assert_eq!((m.moment, m.sign, m.shear), (4, 1.0, Some(2)));
        // Vendor spellings.
        for h in [
            "t\tForce.Fz1\tMoment.My1",
            "t\tFZ (N)\tMY (N.mm)",
            "t\tforce_z\tmoment_y",
        ] {
            let n = names(h);
            let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::XAp)).unwrap();
            assert!(matches!(ap.source, CopSource::Moments(_)), "{h}");
        }
    }

    #[test]
    fn bertec_axes_swap_the_plate_letters() {
        let n = names(BDS);
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::YAp)).unwrap();
        assert_eq!(ap.name, "COPy[cm]");
        assert!(ap.reason.contains("axes=y-ap"), "{}", ap.reason);
        let ml = other_axis(&n, &[0], &ap, &Frame::of(PlateAxes::YAp)).unwrap();
        assert_eq!(ml.name, "COPx[cm]");
        // From the moments: the plate's y (AP) is +Mx/Fz, its x (ML) −My/Fz.
        let n = names("Time[s]\tFx[N]\tFy[N]\tFz[N]\tMx[Nm]\tMy[Nm]\tMz[Nm]");
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::YAp)).unwrap();
        let CopSource::Moments(m) = &ap.source else {
            panic!("{ap:?}")
        };
        assert_eq!((m.moment, m.sign, m.shear), (4, 1.0, Some(2)));
        let ml = other_axis(&n, &[0], &ap, &Frame::of(PlateAxes::YAp)).unwrap();
        let CopSource::Moments(m) = &ml.source else {
            panic!()
        };
        assert_eq!((m.moment, m.sign, m.shear), (5, -1.0, Some(1)));
        // Names that say the axis win over any convention.
        let n = names("time\tcop_ml\tcop_ap");
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::YAp)).unwrap();
        assert_eq!(ap.name, "cop_ap");
        assert_eq!("Y-AP".parse::<PlateAxes>(), Ok(PlateAxes::YAp));
        assert!("y".parse::<PlateAxes>().is_err());
    }

    #[test]
    fn a_force_or_moment_is_never_the_cop() {
        let n = names(BDS);
        let e = analysed_axis(
            &n,
            &[0],
            Some("My[Nm]"),
            Axis::Ap,
            &Frame::of(PlateAxes::XAp),
        )
        .unwrap_err();
        assert!(
            matches!(
                &e,
                RecordingError::NotCop {
                    kind: "a moment",
                    ..
                }
            ),
            "{e}"
        );
        let e = analysed_axis(
            &names("t\tFx\tFy\tFz\tMx\tMy"),
            &[0],
            Some("Fz"),
            Axis::Ap,
            &Frame::of(PlateAxes::XAp),
        )
        .unwrap_err();
        assert!(e.to_string().contains("computed from the moments"), "{e}");
    }

    #[test]
    fn an_unnamed_axis_is_said_to_be_a_guess() {
        let n = names("time\tsway");
        let ap = analysed_axis(&n, &[0], None, Axis::Ap, &Frame::of(PlateAxes::XAp)).unwrap();
        assert!(ap.ambiguous);
        assert!(other_axis(&n, &[0], &ap, &Frame::of(PlateAxes::XAp)).is_none());
        let n = names("time\tcop_ap\tcop_ml");
        let ml = analysed_axis(&n, &[0], None, Axis::Ml, &Frame::of(PlateAxes::XAp)).unwrap();
        assert_eq!(ml.name, "cop_ml");
        assert!(!ml.ambiguous);
        let e = analysed_axis(
            &names("time\tcop_ap\tother\tmore"),
            &[0],
            None,
            Axis::Ml,
            &Frame::of(PlateAxes::XAp),
        );
        assert!(matches!(e, Err(RecordingError::NoAxisColumn { .. })));
        assert_eq!("ML".parse::<Axis>(), Ok(Axis::Ml));
        assert!("z".parse::<Axis>().is_err());
    }
}
