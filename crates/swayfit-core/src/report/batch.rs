//! A session's files, each fitted on its own: the files a batch takes
//! (folders walked with their sub-folders, each file named by its path
//! relative to its folder) and one file's outcome as a row of the table.
//! `swayfit batch` and the Python package's `batch` both run these.

use super::ResultRow;
use crate::fit::{FitReport, RecordingSummary, Trial};
use crate::norms::SubjectRow;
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

/// One file's outcome: its fit, or why there is none.
#[derive(Debug, Clone)]
pub struct FileOutcome {
    pub file: String,
    pub subject: Option<SubjectRow>,
    pub trial: Option<Trial>,
    pub recording: Option<RecordingSummary>,
    pub report: Option<FitReport>,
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
                .map(|t| t.cop_ap_mm.len() as f64 / t.rate_hz),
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
