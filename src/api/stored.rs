//! The caller's stored fits a study names (comparisons, groups, sessions):
//! each must exist for the caller and have succeeded, and a refusal names
//! the request's field that gave it.

use super::AppState;
use super::auth::Caller;
use super::problem::{Problem, kind};
use crate::fit::Trial;
use crate::norms::FitResult;
use crate::request::{FitSummary, stored_trials};

/// A stored fit with its result and what its request said.
pub struct StoredFit {
    pub id: String,
    pub result: FitResult,
    pub summary: FitSummary,
    /// The recorded trials (read only when asked for: the figures).
    pub trials: Vec<Trial>,
}

/// The fits `ids` names, each `(field, id)`, in order (owned: the future
/// is sent between threads); `purpose` ends the
/// refusal of an unfinished fit ("are compared"); `with_trials` reads the
/// recorded trials too.
pub async fn load_succeeded(
    state: &AppState,
    caller: &Caller,
    ids: Vec<(String, String)>,
    purpose: &str,
    with_trials: bool,
) -> Result<Vec<StoredFit>, Problem> {
    let mut out = Vec::new();
    for (field, id) in ids {
        let rec = state
            .store
            .get(&id, caller.scope())
            .await
            .map_err(|e| state.storage_failed(e))?
            .ok_or_else(|| Problem::not_found("fit", &id).with_field(field.clone()))?;
        let Some(result) = rec.result.clone() else {
            return Err(Problem::of(
                kind::NO_RESULT,
                format!(
                    "{field}: fit {id} is {}: only fits that have succeeded {purpose}",
                    rec.status.as_str()
                ),
            )
            .with_field(field));
        };
        let result: FitResult = serde_json::from_value(result)
            .map_err(|e| Problem::internal(format!("stored result of {id} unreadable: {e}")))?;
        let trials = if with_trials {
            let request = state
                .store
                .request(&id, caller.scope())
                .await
                .map_err(|e| state.storage_failed(e))?
                .ok_or_else(|| Problem::not_found("fit", &id).with_field(field.clone()))?;
            stored_trials(&request)
                .map_err(|e| Problem::internal(format!("stored request of {id} unreadable: {e}")))?
        } else {
            Vec::new()
        };
        out.push(StoredFit {
            id,
            result,
            summary: FitSummary::from_stored(&rec.summary),
            trials,
        });
    }
    Ok(out)
}
