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

/// A BDS trial's time, forces and moments (no COP columns).
fn forces_only(text: &str) -> String {
    text.lines()
        .map(|l| l.split('\t').take(7).collect::<Vec<_>>().join("\t") + "\n")
        .collect()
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

const DAY: [&str; 3] = ["BDS00001.txt", "BDS00004.txt", "BDS00007.txt"];

fn day_trials() -> Vec<(&'static str, String)> {
    ["EO", "EC", "EO"]
        .into_iter()
        .zip(DAY)
        .map(|(l, f)| (l, real_recording(f)))
        .collect()
}

fn as_refs<'a>(t: &'a [(&'static str, String)]) -> Vec<(&'static str, &'a str)> {
    t.iter().map(|(l, s)| (*l, s.as_str())).collect()
}

/// Each trial's own measures, as the plate's own file gives them.
async fn own_measures(app: &TestApp) -> Vec<serde_json::Value> {
    let mut own = Vec::new();
    for f in DAY {
        let (_, _, v) = post_csv(app, "/v1/measures", real_recording(f)).await;
        own.push(v);
    }
    own
}

/// A day of three trials in one file, split by a label column and by a
/// trigger: each piece is its trial (its name `recording#k`, its label,
/// where it lies), with the trial's own measures; forces with the plate's
/// offsets need the baseline before each trial taken off.
#[tokio::test]
async fn one_file_of_three_trials_splits_into_them() {
    let app = TestApp::spawn(1).await;
    let own = own_measures(&app).await;
    let trials = day_trials();
    let labels = lab_day::day_file(&as_refs(&trials), 5.0, lab_day::Marked::Labels, false);
    let trigger = lab_day::day_file(&as_refs(&trials), 5.0, lab_day::Marked::Trigger, false);
    for (file, query) in [
        (labels, "split_on=trial"),
        (trigger, "split_on=trigger&split_threshold=2.5"),
    ] {
        let (s, _, v) = post_csv(&app, &format!("/v1/measures?{query}"), file).await;
        assert_eq!(s, 200, "{query}: {v}");
        let per = v["trials"].as_array().unwrap();
        assert_eq!(per.len(), 3, "{query}: {v}");
        for (k, (t, o)) in per.iter().zip(&own).enumerate() {
            assert_eq!(t["trial"], format!("recording#{}", k + 1));
            for key in ["RMS", "MV", "MFREQ"] {
                let gap = measure(t, key) / measure(o, key) - 1.0;
                assert!(gap.abs() < 1e-9, "{query} #{k} {key}: {t} vs {o}");
            }
        }
        let pieces = v["recording"]["pieces"].as_array().unwrap();
        assert_eq!(pieces[1]["start_s"], 65.0 + 5.0, "{}", v["recording"]);
        assert_eq!(pieces[1]["end_s"], 130.0, "{}", v["recording"]);
        if query.contains("trial") {
            assert_eq!(pieces[1]["label"], "EC");
        }
    }
    // Forces with the plate's offsets: the baseline before each trial.
    let forces = lab_day::day_file(&as_refs(&trials), 5.0, lab_day::Marked::Trigger, true);
    let q = "/v1/measures?split_on=trigger&split_threshold=2.5";
    let (_, _, raw) = post_csv(&app, q, forces.clone()).await;
    let (s, _, based) = post_csv(&app, &format!("{q}&split_baseline_s=2"), forces.clone()).await;
    assert_eq!(s, 200, "{based}");
    let mv = |v: &serde_json::Value, k: usize| measure(&v["trials"][k], "MV");
    for (k, own) in own.iter().enumerate() {
        let own_mv = measure(own, "MV");
        assert!((mv(&based, k) / own_mv - 1.0).abs() < 1e-3, "{based}");
        assert!((mv(&raw, k) / own_mv - 1.0).abs() > 5e-3, "{raw}");
    }
    // A fit of the split file: three trials with their names.
    let (s, _, fit) = post_csv(
        &app,
        "/v1/fits?split_on=trigger&split_threshold=2.5&max_evaluations=40&replicates=1",
        lab_day::day_file(&as_refs(&trials), 5.0, lab_day::Marked::Trigger, false),
    )
    .await;
    assert_eq!(s, 202, "{fit}");
    assert_eq!(fit["request"]["recording"]["trials"], 3, "{fit}");
    // The command line: the same pieces, one document each.
    let day = lab_day::day_file(&as_refs(&trials), 5.0, lab_day::Marked::Labels, false);
    let (ok, stdout, stderr) = cli_on(&["measures", "--split-on", "trial"], &day);
    assert!(ok, "{stderr}");
    let docs: Vec<serde_json::Value> = serde_json::from_str(&stdout).unwrap();
    assert_eq!(docs.len(), 3);
    assert_eq!(docs[2]["trial"], "trial.txt#3");
    assert!((measure(&docs[2], "MV") / measure(&own[2], "MV") - 1.0).abs() < 1e-9);
    let (ok, stdout, stderr) = cli_on(&["measures", "-o", "split_on=trial"], &day);
    assert!(ok, "{stderr}");
    assert_eq!(
        serde_json::from_str::<Vec<serde_json::Value>>(&stdout)
            .unwrap()
            .len(),
        3
    );
}

/// A window drops the settling seconds; one past the record's end is
/// refused with its length, before any other step.
#[tokio::test]
async fn a_window_of_the_record_is_checked_against_its_length() {
    let app = TestApp::spawn(1).await;
    let text = real_recording("BDS00001.txt");
    let (s, _, v) = post_csv(&app, "/v1/measures?start_s=10&end_s=50", text.clone()).await;
    assert_eq!(s, 200, "{v}");
    assert!(
        (v["recording"]["duration_s"].as_f64().unwrap() - 40.0).abs() < 1e-9,
        "{v}"
    );
    assert_eq!(v["recording"]["pieces"][0]["start_s"], 10.0);
    // The same window cut by hand.
    let cut: String = text
        .lines()
        .enumerate()
        .filter(|(i, _)| *i == 0 || (1001..=5000).contains(i))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let (_, _, by_hand) = post_csv(&app, "/v1/measures", cut).await;
    assert!((measure(&v, "MV") / measure(&by_hand, "MV") - 1.0).abs() < 1e-12);
    let (s, _, v) = post_csv(&app, "/v1/measures?start_s=30&end_s=75", text.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "window-outside-record");
    assert!(v["detail"].as_str().unwrap().contains("60 s long"), "{v}");
    let (s, _, v) = post_csv(&app, "/v1/measures?start_s=-3", text.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert!(v["detail"].as_str().unwrap().contains("start_s"), "{v}");
    let (ok, _, stderr) = cli_on(&["measures", "--start-s", "30", "--end-s", "75"], &text);
    assert!(!ok);
    assert!(stderr.contains("within it"), "{stderr}");
    let (ok, stdout, stderr) = cli_on(&["measures", "--start-s", "10", "--end-s", "50"], &text);
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((measure(&doc, "MV") / measure(&by_hand, "MV") - 1.0).abs() < 1e-12);
}

/// A noisy trigger crossing its level at every other sample (10⁶
/// crossings in a 2-M-line file) is refused by its count, before a trial
/// is built.
#[tokio::test]
async fn a_million_trigger_crossings_are_counted_not_built() {
    let app = TestApp::spawn(1).await;
    let mut body = String::with_capacity(14_000_000);
    body.push_str("cop\ttrig\n");
    for i in 0..1_999_990 {
        body.push_str(if i % 2 == 0 { "0.1\t0\n" } else { "0.2\t1\n" });
    }
    let (s, _, v) = post_csv(
        &app,
        "/v1/measures?rate=1000&units=mm&split_on=trig&split_threshold=0.5",
        body,
    )
    .await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "too-many-trials-in-file");
    assert!(
        v["detail"].as_str().unwrap().contains("999995 trials"),
        "{v}"
    );
}

/// A headerless force export read with a column map, and two plates in
/// one text file read as their net COP: both give the trial's own COP
/// from its moments.
#[tokio::test]
async fn headerless_and_two_plate_exports_give_the_trial_s_cop() {
    let app = TestApp::spawn(1).await;
    let text = real_recording("BDS00004.txt");
    let forces = forces_only(&text);
    let (s, _, own) = post_csv(&app, "/v1/measures", forces).await;
    assert_eq!(s, 200, "{own}");
    let bare = lab_day::headerless_forces(&text);
    let (s, _, v) = post_csv(&app, "/v1/measures", bare.clone()).await;
    assert_eq!(
        s, 422,
        "headerless without a map is not taken for forces: {v}"
    );
    let (s, _, v) = post_csv(
        &app,
        "/v1/measures?columns=time,fx,fy,fz,mx,my,mz",
        bare.clone(),
    )
    .await;
    assert_eq!(s, 200, "{v}");
    for key in ["RMS", "MV", "MFREQ"] {
        assert!(
            (measure(&v, key) / measure(&own, key) - 1.0).abs() < 1e-6,
            "{key}: {v}"
        );
    }
    assert!(v["recording"]["planar"].is_object(), "{v}");
    let (s, _, v) = post_csv(&app, "/v1/measures?columns=time,fx,fy", bare.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("3 names for 7 columns"),
        "{v}"
    );
    let (ok, stdout, stderr) = cli_on(&["measures", "--columns", "time,fx,fy,fz,mx,my,mz"], &bare);
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((measure(&doc, "MV") / measure(&own, "MV") - 1.0).abs() < 1e-6);

    let two = lab_day::two_plates(&text, 220.0);
    let (s, _, ap_only) = post_csv(&app, "/v1/measures", two.clone()).await;
    assert_eq!(s, 200, "{ap_only}");
    assert!(
        warnings(&ap_only)
            .iter()
            .any(|w| w.contains("pass plate_spacing_mm")),
        "{ap_only}"
    );
    assert!(ap_only["recording"]["planar"].is_null(), "{ap_only}");
    let (s, _, net) = post_csv(&app, "/v1/measures?plate_spacing_mm=220", two.clone()).await;
    assert_eq!(s, 200, "{net}");
    for v in [&ap_only, &net] {
        for key in ["RMS", "MV", "MFREQ"] {
            assert!(
                (measure(v, key) / measure(&own, key) - 1.0).abs() < 1e-6,
                "{key}: {v}"
            );
        }
    }
    let rms_ml = |v: &serde_json::Value| v["recording"]["planar"]["rms_ml_mm"].as_f64().unwrap();
    assert!(
        (rms_ml(&net) / rms_ml(&own) - 1.0).abs() < 1e-6,
        "{net} vs {own}"
    );
    let (s, _, v) = post_csv(&app, "/v1/measures?plate_spacing_mm=0", two.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "invalid-plate-spacing");
    let (ok, stdout, stderr) = cli_on(&["measures", "--plate-spacing-mm", "220"], &two);
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((rms_ml(&doc) / rms_ml(&own) - 1.0).abs() < 1e-6);
}

/// A Wii Balance Board export (four corner loads, a tare, gain errors,
/// jittered stamps) over HTTP and on the command line: the trial's own
/// measures after the tare and the calibration; an empty board and a
/// board without area are refused by name.
#[tokio::test]
async fn a_wii_balance_board_is_read_from_its_four_corners() {
    let app = TestApp::spawn(1).await;
    let text = real_recording("BDS00007.txt");
    let forces = forces_only(&text);
    let (_, _, own) = post_csv(&app, "/v1/measures", forces).await;
    let board = lab_day::wii_board(&text, 3.0, 1.0);
    let gains = lab_day::WII_GAINS.map(|g| g.to_string()).join(",");
    let q = format!("/v1/measures?board_tare_s=3&board_gains={gains}");
    let (s, _, v) = post_csv(&app, &q, board.clone()).await;
    assert_eq!(s, 200, "{v}");
    for key in ["RMS", "MV"] {
        let gap = measure(&v, key) / measure(&own, key) - 1.0;
        assert!(gap.abs() < 0.02, "{key}: {v} vs {own}");
    }
    assert!(
        v["recording"]["column_reason"]
            .as_str()
            .unwrap()
            .contains("four corner loads"),
        "{v}"
    );
    // Without a tare the empty board's first seconds are refused by line.
    let (s, _, v) = post_csv(&app, "/v1/measures", board.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "board-unloaded");
    assert_eq!(v["line"], 2, "{v}");
    let light = lab_day::wii_board(&text, 3.0, 8.0 / 70.0);
    let (s, _, v) = post_csv(&app, &q, light).await;
    assert_eq!(s, 422, "{v}");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("less than the 10 kg"),
        "{v}"
    );
    let (s, _, v) = post_csv(&app, "/v1/measures?board_size_mm=0,0", board.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "invalid-board");
    let (ok, stdout, stderr) = cli_on(
        &["measures", "--board-tare-s", "3", "--board-gains", &gains],
        &board,
    );
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((measure(&doc, "MV") / measure(&own, "MV") - 1.0).abs() < 0.02);
    let (ok, _, stderr) = cli_on(&["measures", "--board-size-mm", "433,0"], &board);
    assert!(!ok);
    assert!(stderr.contains("--board-size-mm"), "{stderr}");
}
