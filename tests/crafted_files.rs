//! Crafted C3D files from the command line: `swayfit measures` and
//! `swayfit batch` refuse each with its code, quickly and in little memory
//! (the peak resident size of the whole process, by `wait4`), as the
//! service does (tests/api/bounded.rs).

#[path = "common/crafted_c3d.rs"]
mod crafted_c3d;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// A run's outcome: exit code, stderr, peak resident size (MB), wall time.
struct Run {
    code: i32,
    stderr: String,
    peak_mb: f64,
    elapsed: Duration,
}

/// Runs the binary with `args`, killed if it has not ended within `within`
/// (a hang, not a timing: the bound is far above a refusal's milliseconds).
#[allow(
    clippy::zombie_processes,
    reason = "the child is reaped by wait4, which also gives its rusage"
)]
fn run(args: &[&std::ffi::OsStr], within: Duration) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let stderr_path = dir.path().join("stderr");
    let child = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let start = Instant::now();
    let (status, usage) = loop {
        let mut status = 0;
        // SAFETY: an all-zero rusage is a valid value for wait4 to fill in.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: `pid` is our own child; both pointers are to live locals.
        let ended = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        assert!(ended >= 0, "wait4 failed");
        if ended == pid {
            break (status, usage);
        }
        if start.elapsed() > within {
            // SAFETY: signalling our own child, not yet reaped.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            panic!("{args:?} had not ended after {within:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Run {
        code: if libc::WIFEXITED(status) {
            libc::WEXITSTATUS(status)
        } else {
            -1
        },
        stderr: std::fs::read_to_string(&stderr_path).unwrap(),
        // Linux reports ru_maxrss in kB.
        peak_mb: usage.ru_maxrss as f64 / 1024.0,
        elapsed: start.elapsed(),
    }
}

/// The crafted files, plain and gzipped, with the code each is refused with.
fn crafted() -> Vec<(&'static str, Vec<u8>)> {
    let plain = [
        ("overlapping-records", crafted_c3d::overlapping_records()),
        ("float-used", crafted_c3d::float_used()),
        ("many-plates", crafted_c3d::many_plates()),
        ("large-data", crafted_c3d::large_data()),
    ];
    plain
        .into_iter()
        .flat_map(|(name, bytes)| {
            let gz = crafted_c3d::gzip(&bytes);
            [(name, bytes), (name, gz)]
        })
        .collect()
}

const WITHIN: Duration = Duration::from_secs(20);
/// The bound on one refusal, MB (the whole process: its binary,
/// bundled tables and runtime included).
const PEAK_MB: f64 = 50.0;

fn write(dir: &Path, name: &str, k: usize, bytes: &[u8]) -> std::path::PathBuf {
    let gz = bytes.starts_with(&[0x1f, 0x8b]);
    let path = dir.join(format!("{k}-{name}.c3d{}", if gz { ".gz" } else { "" }));
    std::fs::write(&path, bytes).unwrap();
    path
}

/// This process's resident size now, MB (`/proc/self/status`).
fn resident_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    let kb: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    kb / 1024.0
}

/// A child started by vfork (as `Command` does) carries its parent's peak
/// resident size into its own `ru_maxrss` at exec: the crafted buffers are
/// dropped (they are large, so returned to the system) and the peak reset
/// to the present (Linux ≥ 4.0) before any run, so that a run's figure is
/// its own — or at most this small process's.
fn reset_peak_resident() -> f64 {
    std::fs::write("/proc/self/clear_refs", "5").unwrap();
    resident_mb()
}

/// One test, not two: the runs must not see another test's buffers.
#[test]
fn measures_and_batch_refuse_each_crafted_file_quickly_and_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    std::fs::create_dir(&session).unwrap();
    let files: Vec<(&str, std::path::PathBuf, usize)> = crafted()
        .into_iter()
        .enumerate()
        .map(|(k, (name, bytes))| (name, write(&session, name, k, &bytes), bytes.len()))
        .collect();
    let floor_mb = reset_peak_resident();
    eprintln!("this process: {floor_mb:.1} MB resident when the runs start");
    assert!(
        floor_mb < PEAK_MB / 2.0,
        "{floor_mb:.1} MB: the figures would be this process's"
    );
    for (name, path, size) in &files {
        let r = run(&["measures".as_ref(), path.as_os_str()], WITHIN);
        eprintln!(
            "measures {}: {size} B, exit {}, {:.1} MB peak, {:?}",
            path.display(),
            r.code,
            r.peak_mb,
            r.elapsed
        );
        assert!(
            r.code > 0,
            "{name}: accepted, or the process was killed: {}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{name}: {}", r.stderr);
        assert!(r.stderr.contains("C3D"), "{name}: {}", r.stderr);
        assert!(r.peak_mb < PEAK_MB, "{name}: {:.1} MB", r.peak_mb);
    }
    // Batch reads as many files at once as it has jobs: one job, the bound
    // of one file; two, of two.
    let table = dir.path().join("table.csv");
    for (jobs, bound_mb) in [("1", PEAK_MB), ("2", 2.0 * PEAK_MB)] {
        let r = run(
            &[
                "batch".as_ref(),
                "--jobs".as_ref(),
                jobs.as_ref(),
                "--out".as_ref(),
                table.as_os_str(),
                session.as_os_str(),
            ],
            WITHIN,
        );
        eprintln!(
            "batch --jobs {jobs}: exit {}, {:.1} MB peak, {:?}",
            r.code, r.peak_mb, r.elapsed
        );
        assert_eq!(r.code, 2, "every file fails: {}", r.stderr);
        assert!(
            r.stderr.contains("every one of the 8 files failed"),
            "{}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(r.peak_mb < bound_mb, "{:.1} MB", r.peak_mb);
    }
    let text = std::fs::read_to_string(&table).unwrap_or_default();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), files.len(), "one row per file: {text}");
    for row in rows {
        assert!(
            row.contains(",failed,") && row.contains("C3D file"),
            "{row}"
        );
    }
}
