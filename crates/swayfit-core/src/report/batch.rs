//! A session's files, each fitted on its own: the files a batch takes
//! (folders walked with their sub-folders, each file named by its path
//! relative to its folder) and one file's outcome as a row of the table.
//! `swayfit batch` and the Python package's `batch` both run these.

use super::ResultRow;
use crate::fit::{FitReport, Trial};
use crate::measures::{LabFilter, LabFilterSource};
use crate::norms::SubjectRow;
use crate::norms::{FitResult, ReferenceQuery};
use crate::recording::RecordingSummary;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A file to fit and the name its row and report go by.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionFile {
    pub path: PathBuf,
    /// Its path relative to its folder, `/`-separated (`S01/EO1.txt`), or
    /// its file name when given on its own.
    pub name: String,
}

/// Why the files cannot be listed.
#[derive(Debug, thiserror::Error)]
pub enum SessionFilesError {
    #[error("cannot list {path}: {source}")]
    List {
        path: String,
        source: std::io::Error,
    },
    #[error("no files to fit in {0}")]
    Empty(String),
}

/// Whether two paths name one file (a subjects table inside the folder
/// it describes is not one of the session's recordings).
pub fn same_file(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
}

/// A path's file name (or the whole path when it has none).
pub fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// The files to fit: every regular, non-hidden file of each folder and its
/// sub-folders, named by their path relative to it (sorted), and the files
/// named; two inputs of one name are told apart by their path as given.
pub fn session_files(inputs: &[PathBuf]) -> Result<Vec<SessionFile>, SessionFilesError> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut in_dir = Vec::new();
            walk(p, p, &mut in_dir)?;
            in_dir.sort_by(|a: &SessionFile, b: &SessionFile| a.name.cmp(&b.name));
            out.extend(in_dir);
        } else {
            out.push(SessionFile {
                path: p.clone(),
                name: file_name(p),
            });
        }
    }
    if out.is_empty() {
        return Err(SessionFilesError::Empty(format!("{inputs:?}")));
    }
    let names: Vec<String> = out.iter().map(|i| i.name.clone()).collect();
    for input in &mut out {
        if names.iter().filter(|n| **n == input.name).count() > 1 {
            input.name = input.path.display().to_string();
        }
    }
    Ok(out)
}

/// Every non-hidden file under `dir`, named relative to `root` with `/`.
fn walk(root: &Path, dir: &Path, out: &mut Vec<SessionFile>) -> Result<(), SessionFilesError> {
    let list = |source| SessionFilesError::List {
        path: dir.display().to_string(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(list)?.filter_map(|e| e.ok()) {
        let path = entry.path();
        if file_name(&path).starts_with('.') {
            continue;
        }
        // A symbolic link to a folder is not followed (it could loop).
        let kind = entry.file_type().map_err(list)?;
        if kind.is_dir() {
            walk(root, &path, out)?;
        } else if path.is_file() {
            let relative = path.strip_prefix(root).unwrap_or(&path);
            let name = relative
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            out.push(SessionFile { path, name });
        }
    }
    Ok(())
}

/// A lab low-pass detected on most fitted files of a session (spec §13):
/// one lab exports with one filter, so the files where it was not found
/// clearly are fitted again with it (source `session`), and the batch says so.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionLabFilter {
    /// The median detected cut-off and the most common detected order.
    pub filter: LabFilter,
    /// Files it was detected on, and files fitted.
    pub found_on: usize,
    pub fitted: usize,
}

impl SessionLabFilter {
    /// The filter of `outcomes`, when it was detected on more than half of
    /// the fitted files and some fitted file has none.
    pub fn of(outcomes: &[FileOutcome]) -> Option<SessionLabFilter> {
        let fitted: Vec<&FitReport> = outcomes
            .iter()
            .filter_map(|o| o.report.as_ref().map(|r| &r.report))
            .collect();
        let mut found: Vec<LabFilter> = fitted
            .iter()
            .filter_map(|r| r.lab_filter)
            .filter(|f| f.source == LabFilterSource::Detected)
            .collect();
        let without = fitted.iter().filter(|r| r.lab_filter.is_none()).count();
        if 2 * found.len() <= fitted.len() || without == 0 {
            return None;
        }
        found.sort_by(|a, b| a.lowpass_hz.total_cmp(&b.lowpass_hz));
        let lowpass_hz = found[found.len() / 2].lowpass_hz;
        // The commonest form and order (ties: zero-lag, the higher order).
        let (form, order) = crate::measures::LabFilterForm::ALL
            .into_iter()
            .flat_map(|form| (1..=crate::measures::MAX_LAB_FILTER_ORDER).map(move |o| (form, o)))
            .max_by_key(|(form, o)| {
                let n = found
                    .iter()
                    .filter(|f| f.order == *o && f.form == *form)
                    .count();
                (n, *form == crate::measures::LabFilterForm::ZeroLag, *o)
            })
            .unwrap_or((
                crate::measures::LabFilterForm::Causal,
                crate::measures::DEFAULT_LAB_FILTER_ORDER,
            ));
        Some(SessionLabFilter {
            filter: LabFilter {
                lowpass_hz,
                order,
                form,
                source: LabFilterSource::Session,
            },
            found_on: found.len(),
            fitted: fitted.len(),
        })
    }

    /// Whether `o` is fitted again with it: fitted, and with no filter.
    pub fn wants(&self, o: &FileOutcome) -> bool {
        o.report
            .as_ref()
            .is_some_and(|r| r.report.lab_filter.is_none())
    }

    /// What the batch says of it.
    pub fn summary(&self, refitted: usize) -> String {
        format!(
            "a lab low-pass near {} was detected on {} of the {} fitted files: applied to the {refitted} where it was not found (their notes say so); declare lab_lowpass_hz if the lab's filter is known",
            self.filter.describe(),
            self.found_on,
            self.fitted
        )
    }
}

/// One file's outcome: its fit, or why there is none.
#[derive(Debug, Clone)]
pub struct FileOutcome {
    pub file: String,
    pub subject: Option<SubjectRow>,
    pub trial: Option<Trial>,
    pub recording: Option<RecordingSummary>,
    /// Who stood and how, as the options and the subjects table said it.
    pub person: Option<ReferenceQuery>,
    pub report: Option<FitResult>,
    pub error: Option<String>,
}

impl FileOutcome {
    /// Its row of the table.
    pub fn row<'a>(&'a self, label: Option<&'a str>) -> ResultRow<'a> {
        ResultRow {
            file: &self.file,
            label,
            status: if self.error.is_some() {
                "failed"
            } else {
                "succeeded"
            },
            duration_s: self
                .trial
                .as_ref()
                .map(|t| t.cop_mm.len() as f64 / t.rate_hz),
            rate_hz: self.trial.as_ref().map(|t| t.rate_hz),
            report: self.report.as_ref(),
            recording: self.recording.as_ref(),
            subject: self.subject.as_ref(),
            error: self.error.as_deref(),
        }
    }
}

/// `f` over `items` on `jobs` threads (at least one, at most one per item),
/// results in the items' order: how a batch fits its files.
pub fn in_parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<R>>> = items.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    if let Ok(mut slot) = slots[i].lock() {
                        *slot = Some(r);
                    }
                }
            });
        }
    });
    slots
        .into_iter()
        .filter_map(|m| m.into_inner().ok().flatten())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_items_order_on_any_number_of_threads() {
        let items: Vec<u32> = (0..50).collect();
        for jobs in [0, 1, 3, 100] {
            assert_eq!(
                in_parallel(&items, jobs, |x| x * 2),
                items.iter().map(|x| x * 2).collect::<Vec<_>>()
            );
        }
        assert!(in_parallel(&[] as &[u32], 4, |x| *x).is_empty());
    }

    #[test]
    fn a_folder_is_walked_with_its_sub_folders_and_hidden_files_left_out() {
        let dir = std::env::temp_dir().join(format!("swayfit-walk-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("S01/deep")).unwrap();
        for f in ["S01/EO1.txt", "S01/deep/EC1.txt", "S01/.hidden", "a.txt"] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let names: Vec<String> = session_files(std::slice::from_ref(&dir))
            .unwrap()
            .into_iter()
            .map(|f| f.name)
            .collect();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(names, ["S01/EO1.txt", "S01/deep/EC1.txt", "a.txt"]);
    }
}

#[cfg(test)]
mod session_filter_tests {
    use super::*;
    use crate::fit::FitReport;

    fn outcome(filter: Option<(f64, u32, LabFilterSource)>) -> FileOutcome {
        let mut report = FitReport::for_tests();
        report.lab_filter = filter.map(|(lowpass_hz, order, source)| LabFilter {
            lowpass_hz,
            order,
            form: Default::default(),
            source,
        });
        FileOutcome {
            file: "f".into(),
            subject: None,
            trial: None,
            recording: None,
            person: None,
            report: Some(FitResult {
                report,
                norms: None,
            }),
            error: None,
        }
    }

    #[test]
    fn a_filter_on_most_files_is_the_sessions_and_not_on_half() {
        use LabFilterSource::Detected;
        let most = [
            outcome(Some((10.0, 8, Detected))),
            outcome(Some((9.0, 8, Detected))),
            outcome(Some((11.0, 4, Detected))),
            outcome(None),
        ];
        let s = SessionLabFilter::of(&most).unwrap();
        assert_eq!((s.filter.lowpass_hz, s.filter.order), (10.0, 8));
        assert_eq!(s.filter.source, LabFilterSource::Session);
        assert_eq!((s.found_on, s.fitted), (3, 4));
        assert!(s.wants(&most[3]) && !s.wants(&most[0]));
        assert!(s.summary(1).contains("3 of the 4"));
        let half = [outcome(Some((10.0, 8, Detected))), outcome(None)];
        assert!(SessionLabFilter::of(&half).is_none());
        // Declared everywhere: nothing to add.
        let declared = [outcome(Some((10.0, 4, LabFilterSource::Declared)))];
        assert!(SessionLabFilter::of(&declared).is_none());
    }
}
