//! The store's contract, run against both backends: the embedded SQLite
//! store and PostgreSQL (a real cluster, `SWAYFIT_TEST_POSTGRES_URL`).
//! Claims are exclusive, expired leases pass to another owner and fence the
//! old one out, cancel and delete respect labs, idempotency keys are unique
//! within a lab, retention deletes only finished fits.

mod common;

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;
use swayfit::jobs::{
    DeleteOutcome, FitStatus, FitStore, InsertOutcome, NewFit, PostgresStore, QueueBounds,
    QueueScope, SqliteStore,
};

const ROOMY: QueueBounds = QueueBounds {
    total: 1000,
    per_lab: 1000,
};

fn new_fit(lab: &str, key: Option<&str>, hash: &str) -> NewFit {
    NewFit {
        id: uuid::Uuid::new_v4().to_string(),
        lab: lab.to_string(),
        spec: format!("{{\"hash\": \"{hash}\"}}"),
        summary: serde_json::json!({"source": "measures"}),
        idempotency_key: key.map(str::to_string),
        request_hash: hash.to_string(),
    }
}

async fn created(store: &dyn FitStore, new: NewFit) -> String {
    match store.insert(new, ROOMY).await.unwrap() {
        InsertOutcome::Created(r) => r.id,
        other => panic!("not created: {other:?}"),
    }
}

async fn labs_see_only_their_fits(store: Arc<dyn FitStore>) {
    let a = created(&*store, new_fit("lab-a", None, "h1")).await;
    let b = created(&*store, new_fit("lab-b", None, "h2")).await;
    let a_rec = store.get(&a, Some("lab-a")).await.unwrap().unwrap();
    assert_eq!(a_rec.lab, "lab-a");
    assert_eq!(a_rec.status, FitStatus::Queued);
    assert!(store.get(&a, Some("lab-b")).await.unwrap().is_none());
    assert!(store.get(&a, None).await.unwrap().is_some());
    let ids = |v: Vec<swayfit::jobs::FitRecord>| v.into_iter().map(|r| r.id).collect::<Vec<_>>();
    assert_eq!(
        ids(store.list(Some("lab-a"), None, None, 10).await.unwrap()),
        std::slice::from_ref(&a)
    );
    assert_eq!(
        ids(store.list(Some("lab-b"), None, None, 10).await.unwrap()),
        std::slice::from_ref(&b)
    );
    // Newest first for the open scope.
    assert_eq!(
        ids(store.list(None, None, None, 10).await.unwrap()),
        [b.clone(), a.clone()]
    );
    // Another lab can neither cancel nor delete it, nor learn it exists.
    assert!(
        store
            .request_cancel(&a, Some("lab-b"))
            .await
            .unwrap()
            .is_none()
    );
    assert_eq!(
        store.get(&a, None).await.unwrap().unwrap().status,
        FitStatus::Queued
    );
    assert_eq!(
        store.delete(&a, Some("lab-b")).await.unwrap(),
        DeleteOutcome::NotFound
    );
}

async fn idempotency_keys_are_unique_within_a_lab(store: Arc<dyn FitStore>) {
    let first = created(&*store, new_fit("lab-a", Some("k1"), "h1")).await;
    match store
        .insert(new_fit("lab-a", Some("k1"), "h1"), ROOMY)
        .await
        .unwrap()
    {
        InsertOutcome::Replayed(r) => assert_eq!(r.id, first),
        other => panic!("{other:?}"),
    }
    match store
        .insert(new_fit("lab-a", Some("k1"), "h2"), ROOMY)
        .await
        .unwrap()
    {
        InsertOutcome::KeyConflict(r) => assert_eq!(r.id, first),
        other => panic!("{other:?}"),
    }
    // The same key in another lab is that lab's own.
    let other = created(&*store, new_fit("lab-b", Some("k1"), "h1")).await;
    assert_ne!(other, first);
    // Racing inserts with one key make one fit.
    let mut tasks = Vec::new();
    for _ in 0..8 {
        let s = Arc::clone(&store);
        tasks.push(tokio::spawn(async move {
            match s
                .insert(new_fit("lab-a", Some("race"), "h"), ROOMY)
                .await
                .unwrap()
            {
                InsertOutcome::Created(r) | InsertOutcome::Replayed(r) => r.id,
                other => panic!("{other:?}"),
            }
        }));
    }
    let mut ids = BTreeSet::new();
    for t in tasks {
        ids.insert(t.await.unwrap());
    }
    assert_eq!(ids.len(), 1, "{ids:?}");
}

async fn concurrent_claims_take_each_fit_once(store: Arc<dyn FitStore>) {
    let mut queued = BTreeSet::new();
    for i in 0..6 {
        queued.insert(created(&*store, new_fit("", None, &format!("h{i}"))).await);
    }
    let mut tasks = Vec::new();
    for w in 0..10 {
        let s = Arc::clone(&store);
        tasks.push(tokio::spawn(async move {
            s.claim(&format!("worker-{w}"), 30).await.unwrap().map(|r| {
                assert_eq!(r.status, FitStatus::Running);
                assert_eq!(r.attempts, 1);
                r.id
            })
        }));
    }
    let mut claimed = Vec::new();
    for t in tasks {
        claimed.extend(t.await.unwrap());
    }
    let unique: BTreeSet<_> = claimed.iter().cloned().collect();
    assert_eq!(claimed.len(), 6, "{claimed:?}");
    assert_eq!(unique, queued);
    assert!(store.claim("late", 30).await.unwrap().is_none());
}

async fn an_expired_lease_passes_to_another_owner(store: Arc<dyn FitStore>) {
    let id = created(&*store, new_fit("", None, "h")).await;
    let first = store.claim("dead", 1).await.unwrap().unwrap();
    assert_eq!(first.id, id);
    // Within the lease nobody else takes it.
    assert!(store.claim("alive", 30).await.unwrap().is_none());
    tokio::time::sleep(Duration::from_millis(2100)).await;
    let again = store.claim("alive", 30).await.unwrap().unwrap();
    assert_eq!(again.id, id);
    assert_eq!(again.attempts, 2);
    // The old owner is fenced out: its heartbeat says stop, its outcome is dropped.
    assert!(store.heartbeat(&id, "dead", None, 30).await.unwrap());
    let done = Some(serde_json::json!({"by": "dead"}));
    assert!(
        !store
            .finish(&id, "dead", FitStatus::Succeeded, done, None)
            .await
            .unwrap()
    );
    assert!(!store.heartbeat(&id, "alive", None, 30).await.unwrap());
    let done = Some(serde_json::json!({"by": "alive"}));
    assert!(
        store
            .finish(&id, "alive", FitStatus::Succeeded, done, None)
            .await
            .unwrap()
    );
    // A finished fit is never claimed or finished again.
    assert!(
        !store
            .finish(&id, "alive", FitStatus::Failed, None, None)
            .await
            .unwrap()
    );
    let rec = store.get(&id, None).await.unwrap().unwrap();
    assert_eq!(rec.status, FitStatus::Succeeded);
    assert_eq!(rec.result.unwrap()["by"], "alive");
    assert!(store.claim("alive", 30).await.unwrap().is_none());
}

async fn cancel_reaches_the_owner_and_delete_waits_for_the_end(store: Arc<dyn FitStore>) {
    let queued = created(&*store, new_fit("lab-a", None, "q")).await;
    let running = created(&*store, new_fit("lab-a", None, "r")).await;
    // The oldest is claimed first.
    let claimed = store.claim("w", 30).await.unwrap().unwrap();
    assert_eq!(claimed.id, queued);
    let rec = store
        .request_cancel(&running, Some("lab-a"))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        rec.status,
        FitStatus::Cancelled,
        "a queued fit stops at once"
    );
    assert!(rec.finished_at.is_some());
    let rec = store
        .request_cancel(&queued, Some("lab-a"))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(rec.status, FitStatus::Running);
    assert!(rec.cancel_requested);
    assert_eq!(
        store.delete(&queued, Some("lab-a")).await.unwrap(),
        DeleteOutcome::NotFinished(FitStatus::Running)
    );
    // The owner learns it at its next heartbeat, wherever it runs.
    assert!(store.heartbeat(&queued, "w", None, 30).await.unwrap());
    assert!(
        store
            .finish(&queued, "w", FitStatus::Cancelled, None, None)
            .await
            .unwrap()
    );
    assert_eq!(
        store.delete(&queued, Some("lab-a")).await.unwrap(),
        DeleteOutcome::Deleted
    );
    assert!(store.get(&queued, None).await.unwrap().is_none());
    assert_eq!(
        store.delete(&queued, Some("lab-a")).await.unwrap(),
        DeleteOutcome::NotFound
    );
}

async fn retention_deletes_only_finished_fits(store: Arc<dyn FitStore>) {
    let finished = created(&*store, new_fit("", None, "f")).await;
    let rec = store.claim("w", 30).await.unwrap().unwrap();
    assert_eq!(rec.id, finished);
    assert!(
        store
            .finish(
                &finished,
                "w",
                FitStatus::Succeeded,
                Some(serde_json::json!({})),
                None
            )
            .await
            .unwrap()
    );
    let running = created(&*store, new_fit("", None, "r")).await;
    store.claim("w", 30).await.unwrap().unwrap();
    let queued = created(&*store, new_fit("", None, "q")).await;
    let now = chrono::Utc::now();
    // Finished a moment ago: kept by an hour's retention.
    assert_eq!(
        store
            .delete_finished_before(now - chrono::Duration::hours(1))
            .await
            .unwrap(),
        0
    );
    assert_eq!(
        store
            .delete_finished_before(now + chrono::Duration::seconds(1))
            .await
            .unwrap(),
        1
    );
    assert!(store.get(&finished, None).await.unwrap().is_none());
    assert!(store.request(&finished, None).await.unwrap().is_none());
    assert!(store.request(&running, None).await.unwrap().is_some());
    assert!(store.get(&running, None).await.unwrap().is_some());
    assert!(store.get(&queued, None).await.unwrap().is_some());
}

async fn the_queue_bound_holds(store: Arc<dyn FitStore>) {
    let bounds = QueueBounds {
        total: 5,
        per_lab: 2,
    };
    let insert = |lab: &'static str, hash: String| {
        let store = Arc::clone(&store);
        async move {
            store
                .insert(new_fit(lab, None, &hash), bounds)
                .await
                .unwrap()
        }
    };
    for i in 0..2 {
        assert!(matches!(
            insert("lab-a", format!("a{i}")).await,
            InsertOutcome::Created(_)
        ));
    }
    // Lab A's share is full; lab B still gets in.
    match insert("lab-a", "a2".into()).await {
        InsertOutcome::QueueFull { scope } => assert_eq!(scope, QueueScope::Lab),
        other => panic!("{other:?}"),
    }
    for i in 0..2 {
        assert!(matches!(
            insert("lab-b", format!("b{i}")).await,
            InsertOutcome::Created(_)
        ));
    }
    // The open service's unnamed lab has only the overall bound.
    assert!(matches!(
        insert("", "o0".into()).await,
        InsertOutcome::Created(_)
    ));
    match insert("", "o1".into()).await {
        InsertOutcome::QueueFull { scope } => assert_eq!(scope, QueueScope::Service),
        other => panic!("{other:?}"),
    }
    let counts = store.counts().await.unwrap();
    assert_eq!(counts[&FitStatus::Queued], 5);
    store.ping().await.unwrap();
    // Readiness's probe write leaves nothing behind: twice in a row.
    store.probe_write().await.unwrap();
    store.probe_write().await.unwrap();
    assert_eq!(store.counts().await.unwrap(), counts);
}

/// The request is kept apart from the fit: read only by its lab, gone with
/// the fit; pages continue after a fit the caller names.
async fn the_request_is_kept_apart_and_pages_follow_a_cursor(store: Arc<dyn FitStore>) {
    let ids: Vec<String> = {
        let mut v = Vec::new();
        for i in 0..5 {
            v.push(created(&*store, new_fit("lab-a", None, &format!("r{i}"))).await);
        }
        v
    };
    assert_eq!(
        store
            .request(&ids[0], Some("lab-a"))
            .await
            .unwrap()
            .as_deref(),
        Some("{\"hash\": \"r0\"}")
    );
    assert!(
        store
            .request(&ids[0], Some("lab-b"))
            .await
            .unwrap()
            .is_none()
    );
    let page = |after: Option<String>| {
        let store = Arc::clone(&store);
        async move {
            store
                .list(Some("lab-a"), None, after.as_deref(), 2)
                .await
                .unwrap()
                .into_iter()
                .map(|r| r.id)
                .collect::<Vec<_>>()
        }
    };
    let first = page(None).await;
    assert_eq!(first, [ids[4].clone(), ids[3].clone()]);
    let second = page(first.last().cloned()).await;
    assert_eq!(second, [ids[2].clone(), ids[1].clone()]);
    assert_eq!(page(second.last().cloned()).await, [ids[0].clone()]);
    // A finished fit's delete takes its request with it.
    let rec = store.claim("w", 60).await.unwrap().unwrap();
    assert!(
        store
            .finish(&rec.id, "w", FitStatus::Succeeded, None, None)
            .await
            .unwrap()
    );
    assert_eq!(
        store.delete(&rec.id, None).await.unwrap(),
        DeleteOutcome::Deleted
    );
    assert!(store.request(&rec.id, None).await.unwrap().is_none());
}

async fn sqlite() -> Arc<dyn FitStore> {
    // The folder must outlive the store: leak it for the test's lifetime.
    let dir = Box::leak(Box::new(tempfile::tempdir().unwrap()));
    let url = format!("sqlite://{}", dir.path().join("store.db").display());
    Arc::new(SqliteStore::open(&url).await.unwrap())
}

async fn postgres() -> Option<Arc<dyn FitStore>> {
    let url = common::postgres_database().await?;
    Some(Arc::new(PostgresStore::open(&url).await.unwrap()))
}

macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        mod on_sqlite {
            $(
                #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
                async fn $name() {
                    super::$name(super::sqlite().await).await
                }
            )*
        }
        mod on_postgres {
            $(
                #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
                async fn $name() {
                    if let Some(store) = super::postgres().await {
                        super::$name(store).await
                    }
                }
            )*
        }
    };
}

on_both_backends!(
    labs_see_only_their_fits,
    idempotency_keys_are_unique_within_a_lab,
    concurrent_claims_take_each_fit_once,
    an_expired_lease_passes_to_another_owner,
    cancel_reaches_the_owner_and_delete_waits_for_the_end,
    retention_deletes_only_finished_fits,
    the_queue_bound_holds,
    the_request_is_kept_apart_and_pages_follow_a_cursor,
);

/// A shared store re-queues only expired leases at start (other instances
/// are alive); the embedded one re-queues everything left running.
#[tokio::test]
async fn start_up_recovery_fits_the_backend() {
    let s = sqlite().await;
    created(&*s, new_fit("", None, "a")).await;
    s.claim("w", 300).await.unwrap().unwrap();
    assert_eq!(s.recover_at_start().await.unwrap(), 1);
    if let Some(p) = postgres().await {
        created(&*p, new_fit("", None, "a")).await;
        p.claim("w", 300).await.unwrap().unwrap();
        assert_eq!(p.recover_at_start().await.unwrap(), 0);
    }
}

/// `swayfit::jobs::open` picks the backend by the URL's scheme.
#[tokio::test]
async fn the_url_picks_the_backend() {
    let dir = tempfile::tempdir().unwrap();
    let s = swayfit::jobs::open(&dir.path().join("plain.db").display().to_string())
        .await
        .unwrap();
    s.ping().await.unwrap();
    if let Some(url) = common::postgres_database().await {
        let p = swayfit::jobs::open(&url).await.unwrap();
        p.ping().await.unwrap();
    }
    let err = swayfit::jobs::open("postgres://nobody:secret@127.0.0.1:1/none")
        .await
        .err()
        .expect("nothing listens on port 1");
    assert!(!err.to_string().contains("secret"), "{err}");
}
