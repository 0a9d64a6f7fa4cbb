//! `dom watch`: the live services and one status line per control update of a running task.

mod common;

use common::config;
use dom_cli::run::{run_embedded_with, RunAttach};
use dom_cli::watch::watch;
use dom_proto::keys::Keys;
use dom_proto::scenario::ClockKind;
use dom_runtime::{embedded_config, Shutdown};
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watch_prints_the_services_and_a_line_per_control_update() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("watched").unwrap();
    let stop = Shutdown::new();
    let (s, k) = (session.clone(), keys.clone());
    let watcher = tokio::spawn({
        let stop = stop.clone();
        async move {
            let mut out = Vec::new();
            let n = watch(&s, &k, &mut out, Some(40), stop).await.unwrap();
            (n, String::from_utf8(out).unwrap())
        }
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let attach = RunAttach {
        session: Some(session.clone()),
        keys: Some(keys.clone()),
        stop: Some(stop.clone()),
        ..RunAttach::default()
    };
    let run = tokio::spawn(async move {
        run_embedded_with(&config("single-point", ClockKind::Lockstep), attach).await
    });
    let (n, text) = tokio::time::timeout(Duration::from_secs(120), watcher)
        .await
        .expect("40 status lines within 2 minutes")
        .unwrap();
    stop.trigger();
    run.await.unwrap().unwrap();
    eprintln!("{text}");
    assert_eq!(n, 40);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "watching rig watched (Ctrl-C to quit)");
    let services = lines
        .iter()
        .rev()
        .find(|l| l.starts_with("services: "))
        .expect("a services line");
    for s in [
        "actuation",
        "perception",
        "planner",
        "regulation",
        "target",
        "transfer",
    ] {
        assert!(services.contains(s), "{services}");
    }
    let status: Vec<&&str> = lines.iter().filter(|l| l.starts_with("t=")).collect();
    assert_eq!(status.len(), 40);
    assert!(status
        .iter()
        .all(|l| l.contains(" a=[") && l.contains(" frame ")));
    assert!(status
        .iter()
        .any(|l| l.contains("tracking") || l.contains("exploring")));
}
