//! A fit's result as every answer carries it: the engine's report, the
//! repeat spread of its estimates from the table's repeat study, and where
//! it stands against people like the subject. The engine (`fit/`) knows
//! no norms; the request's door places its report here.

use super::standing::Standing;
use super::{NormsTable, Quantity, Scale};
use crate::fit::{FitReport, Method, RepeatSpread};
use crate::model::ParamName;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A fit's report and its standing, one JSON object: the report's fields,
/// then `norms` (absent when nothing was said of the person), as stored
/// results have always read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitResult {
    #[serde(flatten)]
    pub report: FitReport,
    /// Where the result stands against people like this subject (their age,
    /// sex, vision and surface, when given): percentile and z per measure
    /// and parameter that has a reference (docs/norms.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norms: Option<Standing>,
}

impl FitResult {
    /// A report with the repeat spread of its free parameters (spectral
    /// fits), not yet placed against a group.
    pub fn of(mut report: FitReport, table: &NormsTable) -> FitResult {
        if report.method == Method::Spectral {
            report.repeat_spread = table.repeat_spread(&report.free);
        }
        FitResult {
            report,
            norms: None,
        }
    }
}

/// The norms table's name for a parameter's repeat spread.
fn repeat_quantity(p: ParamName) -> Option<Quantity> {
    match p {
        ParamName::Kp => Some(Quantity::KpOverMgh),
        ParamName::Kd => Some(Quantity::KdOverMghS),
        ParamName::Delay => Some(Quantity::DelayS),
        ParamName::Ki => Some(Quantity::Ki),
        ParamName::Kn => Some(Quantity::Kn),
        ParamName::Kpas | ParamName::Bpas | ParamName::Tau2 => None,
    }
}

impl NormsTable {
    /// The within-subject SD of log estimates over repeats of one person in
    /// one condition, from this table's repeat study (`swayfit
    /// repeatability`, docs/norms.md); none when the table has no study.
    pub fn repeat_spread(&self, free: &[ParamName]) -> Option<RepeatSpread> {
        let sd_log: BTreeMap<ParamName, f64> = free
            .iter()
            .filter_map(|&p| {
                let r = self.repeat(repeat_quantity(p)?)?;
                (r.scale == Scale::Log).then_some((p, r.within_sd))
            })
            .collect();
        let study = self.repeat(Quantity::KpOverMgh)?;
        (!sd_log.is_empty()).then(|| RepeatSpread {
            sd_log,
            source: format!(
                "within-subject SD of repeated trials ({} subjects, {} subject × condition cells, {} trials of the public BDS database; norms table {}, docs/norms.md)",
                study.n_subjects, study.n_cells, study.n_trials, self.id()
            ),
        })
    }
}

/// The document has always called a fit's result `FitReport`: the
/// report's schema with `norms` beside its fields, as the JSON is.
#[cfg(feature = "openapi")]
mod schema {
    use super::{FitReport, FitResult, Standing};
    use std::borrow::Cow;
    use utoipa::openapi::RefOr;
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Ref, Schema, Type};
    use utoipa::{PartialSchema, ToSchema};

    const NORMS: &str = "Where the result stands against people like this subject (their age,\nsex, vision and surface, when given): percentile and z per measure\nand parameter that has a reference (docs/norms.md).";

    impl PartialSchema for FitResult {
        fn schema() -> RefOr<Schema> {
            let mut s = <FitReport as PartialSchema>::schema();
            if let RefOr::T(Schema::Object(o)) = &mut s {
                let mut standing = Ref::from_schema_name(Standing::name());
                standing.description = NORMS.into();
                let norms = OneOfBuilder::new()
                    .item(standing)
                    .item(ObjectBuilder::new().schema_type(Type::Null))
                    .build();
                o.properties
                    .insert("norms".into(), RefOr::T(Schema::OneOf(norms)));
            }
            s
        }
    }

    impl ToSchema for FitResult {
        fn name() -> Cow<'static, str> {
            <FitReport as ToSchema>::name()
        }

        fn schemas(out: &mut Vec<(String, RefOr<Schema>)>) {
            <FitReport as ToSchema>::schemas(out);
            out.push((
                Standing::name().into_owned(),
                <Standing as PartialSchema>::schema(),
            ));
            <Standing as ToSchema>::schemas(out);
        }
    }
}
