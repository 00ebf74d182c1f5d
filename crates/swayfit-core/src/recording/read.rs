//! Reading a recording: the stages in order (layout → columns → rows →
//! source rate → units and plausibility → analysis rate).
//!
//! Auto-detection, in order (documented in docs/recordings.md):
//! - delimiter: from the first data-bearing line — tab, else `;`, else `,`,
//!   else runs of white space; lines starting with `#` are comments;
//! - header: the first line is a header when any of its cells is not a number;
//! - time: a header column named `time`, `t`, `time_s`, `Time[s]`, `sec`…;
//!   without one a `rate` must be given (a headerless file with two or more
//!   columns and no rate takes its first column as time);
//! - AP column: a name with an `ap` token (`cop_ap`, `COP AP`), else a
//!   `COPx`-style name (`COPx[cm]`, `COP_X`, `COPNET_X`: force plates
//!   conventionally put AP on x), else the only non-time column;
//! - units: from the column name (`[cm]`, `(mm)`, `_m`), else as given,
//!   else assumed mm when mm is the only plausible reading (else an error
//!   asking for them); an implausible sway magnitude is an error that names
//!   the units that would fit; a force or moment column is refused;
//! - gaps: samples the time column skips and blank or NaN cells are an
//!   error with their line, or (`fill_gaps`) interpolated up to 0.1 s.

use super::error::RecordingError;
use super::file_rows::{FileRows, resolve_moment_units, tare_board};
use super::layout::decode_text;
use super::rate::time_scale;
use super::rows::parse_rows;
use super::text::{choose_axes, layout_warnings, name_columns, plates_note, unit_in_row};
use super::types::{ReadOptions, Recording, check_options};
use super::units::time_units_from_name;

/// Reads a recording from bytes: gzip or not; UTF-8, or Windows-1252 with
/// a warning (a spreadsheet is refused with what to do).
pub fn read_recording_bytes(bytes: &[u8], opts: &ReadOptions) -> Result<Recording, RecordingError> {
    one_trial(read_recordings_bytes(bytes, opts)?)
}

/// Every trial of a file's bytes ([`read_recordings`]; a C3D file is one).
pub fn read_recordings_bytes(
    bytes: &[u8],
    opts: &ReadOptions,
) -> Result<Vec<Recording>, RecordingError> {
    let bytes = super::container::unwrap_container(bytes, opts.limits.max_text_bytes)?;
    if super::c3d::is_c3d(&bytes) {
        return super::c3d::read_c3d(&bytes, opts).map(|r| vec![r]);
    }
    let (text, note) = decode_text(&bytes)?;
    let mut recs = read_recordings(&text, opts)?;
    for rec in &mut recs {
        rec.warnings.extend(note.clone());
    }
    Ok(recs)
}

/// Reads a recording from CSV/TSV text (see the module docs for the rules):
/// one trial — a file split into several is refused with how to read it.
pub fn read_recording(text: &str, opts: &ReadOptions) -> Result<Recording, RecordingError> {
    one_trial(read_recordings(text, opts)?)
}

/// The only trial of a file, or the refusal that it holds several.
fn one_trial(mut recs: Vec<Recording>) -> Result<Recording, RecordingError> {
    match recs.len() {
        1 => Ok(recs.remove(0)),
        pieces => Err(RecordingError::SeveralPieces { pieces }),
    }
}

/// Reads every trial of a CSV/TSV text: the window asked for, split on the
/// column asked for ([`super::pieces`]); the whole file otherwise.
pub fn read_recordings(text: &str, opts: &ReadOptions) -> Result<Vec<Recording>, RecordingError> {
    check_options(opts)?;
    opts.limits.check_lines(text)?;
    let seg = &opts.segmenting;
    let layout = super::layout::detect_layout_with(
        text,
        seg.split_on
            .as_deref()
            .filter(|s| s.trim().parse::<usize>().is_err()),
    )?;
    let layout = name_columns(layout, opts.column_names.as_deref())?;
    let mut warnings = layout_warnings(&layout);
    let split_col = seg
        .split_on
        .as_deref()
        .map(|name| super::columns::requested_column(&layout.names, name))
        .transpose()?;
    let mut axes = choose_axes(&layout, opts, split_col)?;
    resolve_moment_units(&mut axes, &layout, opts, &mut warnings);
    warnings.extend(plates_note(&layout.names, &axes, opts));
    let wanted = axes.wanted(opts.fill_gaps);
    let mut samples = parse_rows(&layout, axes.time, &wanted)?;
    let unit_in_row = |col: usize| unit_in_row(&layout, col);
    if let Some(tc) = axes.time {
        let name = &layout.names[tc];
        let stated = opts
            .time_units
            .or_else(|| time_units_from_name(name))
            .or_else(|| unit_in_row(tc).and_then(|u| u.parse().ok()));
        let scale = time_scale(stated, name, &samples.time, &mut warnings)?;
        samples.time.iter_mut().for_each(|(_, t)| *t *= scale);
    }
    let board_opts;
    let opts = match tare_board(&mut axes, &samples, &wanted, opts)? {
        Some(o) => {
            board_opts = o;
            &board_opts
        }
        None => opts,
    };
    let seg = &opts.segmenting;
    let file = FileRows {
        layout: &layout,
        axes: &axes,
        samples: &samples,
        wanted: &wanted,
    };
    if seg.is_whole_file() {
        return Ok(vec![file.read_part(
            0..layout.rows.len(),
            None,
            opts,
            warnings,
        )?]);
    }
    let clock = file.times(opts);
    let parts = file.parts(&clock, split_col, opts)?;
    file.read_parts(&clock, parts, split_col, opts, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{TimeUnits, Units, UnitsSource};

    fn csv(n: usize, rate: f64, delim: &str, header: &str) -> String {
        let mut s = String::from(header);
        s.push('\n');
        for i in 0..n {
            let t = i as f64 / rate;
            let x = 3.0 * (t * 1.3).sin() + 0.5 * (t * 7.0).cos();
            s.push_str(&format!("{t:.4}{delim}{x:.5}{delim}{:.3}\n", x * 0.5));
        }
        s
    }

    #[test]
    fn reads_comma_csv_with_units_in_name() {
        let r = read_recording(
            &csv(3000, 100.0, ",", "time_s,cop_ap_mm,com_ap_mm"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(r.column, "cop_ap_mm");
        assert_eq!(r.units, Units::Mm);
        assert_eq!(r.units_source, UnitsSource::Header);
        assert_eq!(r.source_rate_hz, 100.0);
        assert_eq!(r.cop_mm.len(), 3000);
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn delimiters_and_decimal_comma() {
        for d in ["\t", ";", " ", "   "] {
            let r = read_recording(
                &csv(2000, 100.0, d, &format!("t{d}COP_AP{d}other")),
                &ReadOptions {
                    units: Some(Units::Mm),
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(r.column, "COP_AP");
            assert_eq!(r.cop_mm.len(), 2000);
        }
        let text = "time;ap [cm]\n".to_string()
            + &(0..1500)
                .map(|i| {
                    format!(
                        "{},{:02};{}\n",
                        i / 100,
                        i % 100,
                        format!("{:.4}", (i as f64 * 0.01).sin() * 0.3).replace('.', ",")
                    )
                })
                .collect::<String>();
        let r = read_recording(&text, &ReadOptions::default()).unwrap();
        assert_eq!(r.units, Units::Cm);
        assert_eq!(r.source_rate_hz, 100.0);
    }

    #[test]
    fn column_by_number_and_name() {
        let text = csv(2000, 100.0, ",", "time,a,b");
        let o = ReadOptions {
            column: Some("3".into()),
            units: Some(Units::Mm),
            ..Default::default()
        };
        assert_eq!(read_recording(&text, &o).unwrap().column, "b");
        let o = ReadOptions {
            column: Some("A".into()),
            units: Some(Units::Mm),
            ..Default::default()
        };
        assert_eq!(read_recording(&text, &o).unwrap().column, "a");
        let e = read_recording(&text, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, RecordingError::AmbiguousColumn { .. }), "{e}");
        let o = ReadOptions {
            column: Some("zz".into()),
            ..Default::default()
        };
        assert!(matches!(
            read_recording(&text, &o),
            Err(RecordingError::ColumnNotFound { .. })
        ));
    }

    #[test]
    fn precise_errors() {
        let good = csv(2000, 100.0, ",", "time_s,cop_ap_mm,com_ap_mm");
        let mut rows: Vec<String> = good.lines().map(String::from).collect();
        let with = |line: usize, new: &str| {
            let mut r = rows.clone();
            r[line - 1] = new.to_string();
            read_recording(&r.join("\n"), &ReadOptions::default()).unwrap_err()
        };
        assert_eq!(
            with(5, "0.03,abc,1"),
            RecordingError::NotANumber {
                line: 5,
                column: 2,
                name: "cop_ap_mm".into(),
                value: "abc".into()
            }
        );
        assert_eq!(
            with(6, "0.04,,1"),
            RecordingError::BlankCell {
                line: 6,
                column: 2,
                name: "cop_ap_mm".into()
            }
        );
        assert!(matches!(
            with(7, "0.05,NaN,1"),
            RecordingError::NotFinite {
                line: 7,
                column: 2,
                ..
            }
        ));
        assert!(matches!(
            with(8, "0.01,1.0,1"),
            RecordingError::TimeNotIncreasing { line: 8, .. }
        ));
        assert!(matches!(
            with(9, "0.078,1.0,1"),
            RecordingError::IrregularTime { line: 9, .. }
        ));
        assert!(matches!(
            with(10, "0.08"),
            RecordingError::ShortRow { line: 10, .. }
        ));
        rows.truncate(500);
        let e = read_recording(&rows.join("\n"), &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(e, RecordingError::TooShort { samples: 499, .. }),
            "{e}"
        );
        assert_eq!(
            read_recording("", &ReadOptions::default()),
            Err(RecordingError::Empty)
        );
        assert_eq!(
            read_recording("time_s,cop_ap_mm\n", &ReadOptions::default()),
            Err(RecordingError::Empty)
        );
        assert_eq!(
            read_recording("1.0\n2.0\n", &ReadOptions::default()),
            Err(RecordingError::RateUnknown)
        );
    }

    #[test]
    fn implausible_units_suggest_the_right_ones() {
        // Metres read as mm: RMS ~ 0.002 mm.
        let mut s = String::from("time,cop_ap\n");
        for i in 0..2000 {
            s.push_str(&format!(
                "{},{}\n",
                i as f64 / 100.0,
                0.2 + 0.003 * (i as f64 * 0.05).sin()
            ));
        }
        let e = read_recording(&s, &ReadOptions::default()).unwrap_err();
        match e {
            RecordingError::ImplausibleSway { hint, .. } => {
                assert!(hint.contains("units=m"), "{hint}")
            }
            other => panic!("{other}"),
        }
        let r = read_recording(
            &s,
            &ReadOptions {
                units: Some(Units::M),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.units, Units::M);
    }

    /// 60 s at 100 Hz of a 2-cm-RMS sway written with `fmt(t_s, x)`.
    fn lines(fmt: impl Fn(f64, f64) -> String) -> String {
        (0..6000)
            .map(|i| {
                let t = i as f64 / 100.0;
                fmt(t, 0.3 * (t * 1.3).sin() + 0.1 * (t * 7.0).cos())
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn millisecond_time_from_the_header_or_the_steps() {
        let body = lines(|t, x| format!("{:.0},{x:.5}", t * 1000.0));
        for header in ["time_ms,cop_ap_cm", "Time[ms],cop_ap_cm"] {
            let r = read_recording(&format!("{header}\n{body}"), &ReadOptions::default()).unwrap();
            assert_eq!(r.source_rate_hz, 100.0, "{header}");
            assert_eq!(r.duration_s, 60.0);
            assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        }
        // `time` in steps of 10: 0.1 Hz in seconds, 100 Hz in ms (warned).
        let r =
            read_recording(&format!("time,cop_ap_cm\n{body}"), &ReadOptions::default()).unwrap();
        assert_eq!(r.source_rate_hz, 100.0);
        assert!(
            r.warnings.iter().any(|w| w.contains("read as ms")),
            "{:?}",
            r.warnings
        );
        // An explicit choice wins.
        let o = ReadOptions {
            time_units: Some(TimeUnits::Ms),
            ..Default::default()
        };
        assert!(
            read_recording(&format!("time,cop_ap_cm\n{body}"), &o)
                .unwrap()
                .warnings
                .is_empty()
        );
    }

    #[test]
    fn a_cm_file_without_units_is_refused_and_names_cm() {
        let body = lines(|t, x| format!("{t:.2} {:.5} {x:.5}", x * 0.5));
        let e =
            read_recording(&format!("time ML AP\n{body}"), &ReadOptions::default()).unwrap_err();
        match e {
            RecordingError::ImplausibleSway { hint, .. } => {
                assert_eq!(hint, "if the column is in cm, pass units=cm")
            }
            other => panic!("{other}"),
        }
        let o = ReadOptions {
            units: Some(Units::Cm),
            ..Default::default()
        };
        let r = read_recording(&format!("time ML AP\n{body}"), &o).unwrap();
        assert_eq!(r.column, "AP");
        // An explicit mm is taken as said, with a warning.
        let o = ReadOptions {
            units: Some(Units::Mm),
            ..Default::default()
        };
        let r = read_recording(&format!("time ML AP\n{body}"), &o).unwrap();
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains("outside the 0.5–50 mm")),
            "{:?}",
            r.warnings
        );
    }

    #[test]
    fn preamble_units_row_zeit_and_txy() {
        let body = lines(|t, x| format!("{t:.2};{x:.5};{:.5}", x * 0.5).replace('.', ","));
        let text =
            format!("Subject: 17\nDate: 2024-03-01 10:00\nZeit [s];COPx;COPy\ns;cm;cm\n{body}");
        let r = read_recording(&text, &ReadOptions::default()).unwrap();
        assert_eq!(r.time_column.as_deref(), Some("Zeit [s]"));
        assert_eq!(r.column, "COPx");
        assert_eq!(r.units, Units::Cm);
        assert_eq!(r.units_source, UnitsSource::Header);
        assert_eq!(r.samples, 6000);
        assert!(
            r.warnings
                .iter()
                .any(|w| w == "skipped 2 line(s) before the header (lines 1–2)"),
            "{:?}",
            r.warnings
        );
        let txy = format!(
            "t,x,y\n{}",
            lines(|t, x| format!("{t:.2},{x:.5},{:.5}", x * 0.5))
        );
        let r = read_recording(
            &txy,
            &ReadOptions {
                units: Some(Units::Cm),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.column, "x");
        let r = read_recording(
            &txy,
            &ReadOptions {
                units: Some(Units::Cm),
                column: Some("y".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            r.warnings.iter().any(|w| w.contains("looks medio-lateral")),
            "{:?}",
            r.warnings
        );
    }

    #[test]
    fn a_windows_1252_byte_in_an_unused_column_is_decoded_and_reported() {
        let mut bytes = b"time_s,cop_ap_cm,note\n".to_vec();
        for (i, l) in lines(|t, x| format!("{t:.2},{x:.5},ok"))
            .lines()
            .enumerate()
        {
            bytes.extend_from_slice(l.as_bytes());
            if i == 3 {
                bytes.extend_from_slice(b" \xe9"); // 'é' in Windows-1252
            }
            bytes.push(b'\n');
        }
        let r = read_recording_bytes(&bytes, &ReadOptions::default()).unwrap();
        assert_eq!(r.samples, 6000);
        assert!(
            r.warnings
                .iter()
                .any(|w| w == "not UTF-8 (first at line 5): decoded as Windows-1252"),
            "{:?}",
            r.warnings
        );
        assert!(matches!(
            read_recording_bytes(b"time\x00,1", &ReadOptions::default()),
            Err(RecordingError::NotText { offset: 4, line: 1 })
        ));
    }

    #[test]
    fn resamples_other_rates() {
        let r = read_recording(
            &csv(20_000, 1000.0, ",", "time_s,cop_ap_mm,x"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(r.source_rate_hz, 1000.0);
        assert_eq!(r.cop_mm.len(), 2000);
        assert!(r.warnings.iter().any(|w| w.contains("resampled")));
        let e = read_recording(
            &csv(2000, 100.0, ",", "time_s,cop_ap_mm,x"),
            &ReadOptions {
                rate_hz: Some(50.0),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, RecordingError::RateMismatch { .. }));
    }
}
