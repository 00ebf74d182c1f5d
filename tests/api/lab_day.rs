//! A lab's recording day over HTTP and on the command line: vendors' axes,
//! files made from real trials by `tests/common/lab_day.rs`.

use super::*;
use crate::day_files as lab_day;

/// The measures document's `key` measure.
fn measure(v: &serde_json::Value, key: &str) -> f64 {
    v["measures"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key}: {v}"))
}

fn warnings(v: &serde_json::Value) -> Vec<String> {
    v["recording"]["warnings"]
        .as_array()
        .map(|w| {
            w.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// `swayfit ARGS… FILE` on `text` written to a temporary file: (success,
/// stdout, stderr).
pub(crate) fn cli_on(args: &[&str], text: &str) -> (bool, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trial.txt");
    std::fs::write(&path, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(args)
        .arg(&path)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A Bertec export (AP on the plate's y) read as the default x-ap is
/// warned about with the ratio and the option; with `axes=y-ap` its COP
/// columns and its forces and moments give the trial's own measures.
#[tokio::test]
async fn a_bertec_plate_s_axes_are_read_with_axes_y_ap() {
    let app = TestApp::spawn(1).await;
    let text = real_recording("BDS00037.txt");
    let (_, _, own) = post_csv(&app, "/v1/measures", text.clone()).await;
    let bertec = lab_day::bertec_cop(&text);
    let (s, _, swapped) = post_csv(&app, "/v1/measures", bertec.clone()).await;
    assert_eq!(s, 200, "{swapped}");
    assert_eq!(swapped["recording"]["axes"], "x-ap");
    let w = warnings(&swapped);
    assert!(
        w.iter()
            .any(|w| w.contains("sways 2.1× more") && w.contains("axes=y-ap")),
        "{w:?}"
    );
    for file in [bertec.clone(), lab_day::bertec_forces(&text)] {
        let (s, _, read) = post_csv(&app, "/v1/measures?axes=y-ap", file).await;
        assert_eq!(s, 200, "{read}");
        assert_eq!(read["recording"]["axes"], "y-ap");
        assert!(
            read["recording"]["axes_reason"]
                .as_str()
                .unwrap()
                .contains("given: axes=y-ap"),
            "{read}"
        );
        assert!(
            !warnings(&read).iter().any(|w| w.contains("sways")),
            "{read}"
        );
        for key in ["RMS", "MV", "MFREQ"] {
            let gap = measure(&read, key) / measure(&own, key) - 1.0;
            assert!(gap.abs() < 1e-6, "{key}: {read} vs {own}");
        }
        let panel = &read["recording"]["planar"];
        let own_panel = &own["recording"]["planar"];
        let rms_ml = |p: &serde_json::Value| p["rms_ml_mm"].as_f64().unwrap();
        assert!((rms_ml(panel) / rms_ml(own_panel) - 1.0).abs() < 1e-6);
    }
    // The command line: the same warning in its words, the same option.
    let (ok, _, stderr) = cli_on(&["measures"], &bertec);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("pass --axes y-ap"), "{stderr}");
    let (ok, stdout, stderr) = cli_on(&["measures", "--axes", "y-ap"], &bertec);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(
        (measure(&v, "MV") / measure(&own, "MV") - 1.0).abs() < 1e-6,
        "{v}"
    );
    let (ok, _, stderr) = cli_on(&["measures", "--axes", "z-ap"], &bertec);
    assert!(!ok);
    assert!(stderr.contains("expected x-ap"), "{stderr}");
    // A refused value over HTTP names the option and its values.
    let (s, _, v) = post_csv(&app, "/v1/measures?axes=z-ap", bertec).await;
    assert_eq!(s, 400, "{v}");
    assert!(v.to_string().contains("axes"), "{v}");
    assert!(v.to_string().contains("x-ap"), "{v}");
}
