//! Results placed against people like the subject: the options, the
//! percentiles and z-scores, the group named, and bad values refused.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measures_and_fits_are_placed_in_the_subjects_group() {
    let app = TestApp::spawn(1).await;
    let bds = real_recording("BDS00001.txt");
    let (status, _, v) = post_csv(
        &app,
        "/v1/measures?age=33&sex=female&vision=open&surface=firm",
        bds.clone(),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    let norms = &v["norms"];
    assert_eq!(
        norms["group"],
        "young adults (18–59 y), women, eyes open, firm surface"
    );
    assert_eq!(norms["table"], "bds v1");
    let entries = norms["entries"].as_array().unwrap();
    // The 2-D panel only: no fit, no parameters.
    let names: Vec<&str> = entries
        .iter()
        .map(|e| e["quantity"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "ellipse_area_95_mm2",
            "mean_velocity_mm_s",
            "mean_frequency_hz"
        ]
    );
    for e in entries {
        let (p, z) = (e["percentile"].as_f64().unwrap(), e["z"].as_f64().unwrap());
        assert!((0.0..=100.0).contains(&p) && z.is_finite(), "{e}");
        assert!(e["p5"].as_f64() < e["p95"].as_f64());
        // Women of 18–59 y are a group of their own (56 subjects).
        assert_eq!(e["n_subjects"], 56);
    }
    // The velocity, 6.2 mm/s, is below this group's median.
    let velocity = &entries[1];
    assert!(velocity["value"].as_f64().unwrap() < velocity["p50"].as_f64().unwrap());
    assert!(velocity["z"].as_f64().unwrap() < 0.0);

    // Without the options: no norms key at all.
    let (_, _, plain) = post_csv(&app, "/v1/measures", bds.clone()).await;
    assert!(plain.get("norms").is_none(), "{}", plain["norms"]);

    // A fit with the body: the gains are placed normalised by it.
    let (status, _, fit) = post_csv(
        &app,
        "/v1/fits?age=33&sex=female&vision=open&surface=firm&height_m=1.575&mass_kg=54.2",
        bds,
    )
    .await;
    assert_eq!(status, 202, "{fit}");
    let done = app
        .wait_finished(fit["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let n = &done["result"]["norms"];
    let kp = n["entries"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["quantity"] == "kp_over_mgh")
        .unwrap();
    assert_eq!(kp["value"], done["result"]["kp_over_mgh"]);
    assert!(kp["basis"].as_str().unwrap().contains("young adults"));
    assert!(kp["n_subjects"].as_u64().unwrap() >= 10);
    // The parameters have no sex-specific rows anywhere: pooled, and said.
    assert_eq!(
        kp["group"],
        "young adults (18–59 y), eyes open, firm surface"
    );
    let notes = n["notes"].to_string();
    assert!(
        notes.contains("kp_over_mgh, kd_over_mgh_s, delay_s: no sex difference can be estimated"),
        "{notes}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_older_subject_gets_the_panel_and_a_note_for_the_parameters() {
    let app = TestApp::spawn(1).await;
    let (status, _, fit) = post_csv(
        &app,
        "/v1/fits?age=70&sex=male&vision=closed&surface=firm",
        real_recording("BDS00037.txt"),
    )
    .await;
    assert_eq!(status, 202, "{fit}");
    let done = app
        .wait_finished(fit["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    let n = &done["result"]["norms"];
    // Too few older men for a group of their own: the older women's rows,
    // shifted by the sex difference of the groups that have both, and said.
    assert_eq!(
        n["group"],
        "older adults (60 y and over), men, eyes closed, firm surface"
    );
    let entries = n["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 3, "{n}");
    assert_eq!(
        entries[0]["group"],
        "older adults (60 y and over), men, eyes closed, firm surface"
    );
    let notes = n["notes"].to_string();
    assert!(
        notes.contains("ellipse_area_95_mm2: the reference has no older adults (60 y and over), men, eyes closed, firm surface entry of its own, so it is the women's of that group shifted by the sex difference of the 4 groups that have both sexes"),
        "{notes}"
    );
    assert!(notes.contains("no model-parameter reference"), "{notes}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_reference_options_are_refused_with_their_name() {
    let app = TestApp::spawn(1).await;
    let bds = real_recording("BDS00001.txt");
    // Well-formed but out of range: 422, the option named, the range given.
    let (status, _, v) = post_csv(&app, "/v1/measures?age=200", bds.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.age", "{v}");
    assert!(v["detail"].as_str().unwrap().contains("0 to 120"), "{v}");
    let (status, _, v) = post_csv(&app, "/v1/fits?age=-3", bds.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.age", "{v}");
    // Not one of the words: 400, as any malformed query.
    let (status, _, v) = post_csv(&app, "/v1/fits?vision=blurred", bds).await;
    assert_eq!(status, 400, "{v}");
    assert!(v["detail"].as_str().unwrap().contains("vision"), "{v}");
}
