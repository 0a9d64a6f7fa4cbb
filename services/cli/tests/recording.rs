//! MCAP recordings: a lockstep run's file holds exactly what was published (per key), every
//! channel has a schema and every message conforms to it; every channel's schema of a
//! recording of each task scenario passes Foxglove's `parseJsonSchema` rules; the file of a
//! run cut by SIGTERM is finished and valid; `dom serve recorder` finishes its file on
//! SIGTERM; a replay publishes the recording back (and a dashboard watching it sees the run);
//! and `dom run --foxglove` serves the run to a Foxglove WebSocket client.

mod common;

use common::{config, dom_bin, http, root, sigterm, tmp_dir, wait_for};
use dom_cli::run::{run_embedded_with, RunAttach};
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::ArmCommand;
use dom_proto::scenario::{ArmName, ClockKind};
use dom_recorder::schema::{conforms, foxglove_refusal};
use dom_runtime::{embedded_config, wait_alive, Node, Qos, Shutdown};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The runs of this file use the whole machine: one at a time.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Per topic: (message count, channel metadata kind, schema name, schema encoding).
type Channels = BTreeMap<String, (u64, String, String, String)>;

fn channels(buf: &[u8]) -> Channels {
    let summary = mcap::Summary::read(buf)
        .expect("the summary reads")
        .expect("the file has a summary section");
    let stats = summary.stats.as_ref().expect("statistics");
    let mut out = BTreeMap::new();
    for (id, ch) in &summary.channels {
        let schema = ch
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("channel {} has no schema", ch.topic));
        assert!(!schema.data.is_empty(), "{}: empty schema", ch.topic);
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        out.insert(
            ch.topic.clone(),
            (
                n,
                ch.metadata.get("dom.channel").cloned().unwrap_or_default(),
                schema.name.clone(),
                schema.encoding.clone(),
            ),
        );
    }
    out
}

/// Checks every message of the file against its channel's JSON schema; returns the count.
fn check_all_messages(buf: &[u8]) -> u64 {
    let mut schemas: HashMap<u16, serde_json::Value> = HashMap::new();
    let mut n = 0;
    for m in mcap::MessageStream::new(buf).expect("messages stream") {
        let m = m.expect("every message reads");
        let sc = m.channel.schema.as_ref().expect("schema");
        let schema = schemas
            .entry(sc.id)
            .or_insert_with(|| serde_json::from_slice(&sc.data).expect("the schema is JSON"));
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("the message is JSON");
        conforms(schema, &v).unwrap_or_else(|e| panic!("{}: {e}", m.channel.topic));
        n += 1;
    }
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lockstep_recording_holds_every_published_message() {
    let _g = SERIAL.lock().await;
    let dir = tmp_dir("rec-lockstep");
    let path = dir.join("recording.mcap");
    // a counter on the run's own session sees every sample published in the process
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let counts: Arc<Mutex<BTreeMap<String, u64>>> = Arc::default();
    let c = counts.clone();
    let _counter = session
        .declare_subscriber(Keys::all_rigs())
        .callback(move |s| {
            *c.lock()
                .unwrap()
                .entry(s.key_expr().as_str().to_string())
                .or_insert(0) += 1;
        })
        .await
        .unwrap();
    let attach = RunAttach {
        session: Some(session.clone()),
        record: Some(path.clone()),
        ..RunAttach::default()
    };
    let out = run_embedded_with(&config("single-point", ClockKind::Lockstep), attach)
        .await
        .unwrap();
    assert!(
        out.report.service_errors.is_empty(),
        "{:?}",
        out.report.service_errors
    );
    let rec = out.recording.expect("a recording summary");
    let published = counts.lock().unwrap().clone();

    let buf = std::fs::read(&path).unwrap();
    mcap::read::footer(&buf).expect("the file has a footer");
    let chans = channels(&buf);
    let mut recorded = BTreeMap::new();
    for (topic, (n, kind, schema, enc)) in &chans {
        assert_eq!(enc, "jsonschema", "{topic}");
        match kind.as_str() {
            "wire" => {
                assert!(schema.starts_with("dom."), "{topic}: {schema}");
                recorded.insert(topic.clone(), *n);
            }
            "foxglove" => assert!(
                [
                    "foxglove.SceneUpdate",
                    "foxglove.FrameTransform",
                    "foxglove.Log"
                ]
                .contains(&schema.as_str()),
                "{topic}: {schema}"
            ),
            "liveliness" => assert_eq!(schema, "dom.recorder.Liveliness"),
            other => panic!("{topic}: unknown channel kind {other:?}"),
        }
    }
    assert_eq!(
        recorded, published,
        "recorded vs published messages per key"
    );
    assert_eq!(rec.per_key, published);
    assert!(rec.refused.is_empty(), "{:?}", rec.refused);
    // the topics of the pipeline are there, the scene among them
    for suffix in [
        "/plant/scene",
        "/plant/observation",
        "/plant/truth",
        "/perception/state",
        "/regulation/status",
        "/regulation/plan",
        "/regulation/command",
        "/actuation/status",
    ] {
        assert!(
            recorded.keys().any(|k| k.ends_with(suffix)),
            "no channel for {suffix}: {:?}",
            recorded.keys()
        );
    }
    assert!(chans["/foxglove/scene"].0 > 0);
    assert!(
        chans["/dom/liveliness"].0 >= 8,
        "{:?}",
        chans["/dom/liveliness"]
    );
    // zstd chunks
    let summary = mcap::Summary::read(&buf).unwrap().unwrap();
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    let total = check_all_messages(&buf);
    assert_eq!(total, summary.stats.unwrap().message_count);
    let frames = recorded
        .iter()
        .find(|(k, _)| k.ends_with("/plant/observation"))
        .map(|(_, n)| *n)
        .unwrap();
    eprintln!(
        "single-point lockstep: {} bytes, {} messages ({} wire on {} keys, {} observation frames)",
        buf.len(),
        total,
        rec.messages,
        recorded.len(),
        frames
    );

    // the replay publishes exactly the recorded messages back, and a dashboard watching the
    // replay sees the run
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let replayed: Arc<Mutex<BTreeMap<String, u64>>> = Arc::default();
    let c = replayed.clone();
    let _counter = session
        .declare_subscriber(Keys::all_rigs())
        .callback(move |s| {
            *c.lock()
                .unwrap()
                .entry(s.key_expr().as_str().to_string())
                .or_insert(0) += 1;
        })
        .await
        .unwrap();
    let rig = dom_recorder::replay::recorded_rig(&path)
        .unwrap()
        .expect("the rig is recorded");
    let keys = Keys::new(&rig).unwrap();
    let node = Node::on_session(session.clone(), keys.clone(), Service::Dashboard)
        .await
        .unwrap();
    let listener = dom_dashboard::bind("127.0.0.1:0".parse().unwrap())
        .await
        .unwrap();
    let addr = listener.local_addr().unwrap();
    let stop = Shutdown::new();
    let dash = tokio::spawn({
        let stop = stop.clone();
        async move { dom_dashboard::serve(&node, listener, Default::default(), stop).await }
    });
    assert!(wait_alive(&session, &keys, Service::Dashboard, Duration::from_secs(10)).await);
    let r = dom_recorder::replay(
        &session,
        &path,
        dom_recorder::ReplayOptions { speed: 0.0 },
        &Shutdown::new(),
    )
    .await
    .unwrap();
    assert_eq!(r.per_key, published);
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(*replayed.lock().unwrap(), published);
    let state = tokio::task::spawn_blocking(move || http("GET", addr, "/state").unwrap())
        .await
        .unwrap();
    assert_eq!(state.0, 200);
    let v: serde_json::Value = serde_json::from_str(&state.1).unwrap();
    let statuses = published
        .iter()
        .find(|(k, _)| k.ends_with("/regulation/status"))
        .map(|(_, n)| *n)
        .unwrap();
    assert_eq!(v["series"].as_array().unwrap().len() as u64, statuses);
    assert!(v["scene"]["obstacles"]
        .as_array()
        .is_some_and(|o| !o.is_empty()));
    assert!(v["plan"]["path_set"].is_object());
    assert!(v["observation"]["contour"]
        .as_array()
        .is_some_and(|c| c.len() >= 3));
    // the dashboard's status is the run's last one, as recorded
    let last_status = dom_recorder::replay::read_wire_messages(&path)
        .unwrap()
        .into_iter()
        .rev()
        .find(|(k, _, _, _)| k.ends_with("/regulation/status"))
        .map(|(_, _, _, d)| serde_json::from_slice::<serde_json::Value>(&d).unwrap())
        .unwrap();
    assert_eq!(v["status"]["phase"], last_status["body"]["phase"]);
    assert_eq!(v["status"]["frame"], last_status["body"]["frame"]);
    assert_eq!(
        v["status"]["phase"].as_str(),
        out.report
            .final_phase
            .map(|p| {
                serde_json::to_value(p)
                    .unwrap()
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .as_deref()
    );
    stop.trigger();
    dash.await.unwrap().unwrap();
}

fn assert_valid_mcap(path: &Path) -> (u64, Channels) {
    let buf = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mcap::read::footer(&buf).expect("a footer");
    let chans = channels(&buf);
    let n = check_all_messages(&buf);
    let stats = mcap::Summary::read(&buf).unwrap().unwrap().stats.unwrap();
    assert_eq!(n, stats.message_count, "streamed vs summary message count");
    (n, chans)
}

#[test]
fn a_run_cut_by_sigterm_leaves_a_finished_recording() {
    run_cut_by_a_signal_leaves_a_finished_recording("TERM");
}

#[test]
fn a_run_cut_by_sigint_leaves_a_finished_recording() {
    run_cut_by_a_signal_leaves_a_finished_recording("INT");
}

/// A realtime `dom run` cut by `sig` mid-run ends as a run that did not succeed (exit
/// status 1, not an error's 2 nor death by the signal), with its report and a finished,
/// valid recording.
fn run_cut_by_a_signal_leaves_a_finished_recording(sig: &str) {
    let _g = SERIAL.blocking_lock();
    let dir = tmp_dir(&format!("rec-sig{}-run", sig.to_lowercase()));
    let mut child = Command::new(dom_bin())
        .current_dir(root())
        .args([
            "run",
            "sim/scenarios/single-point.toml",
            "--clock",
            "realtime",
            "--quiet",
        ])
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    // mid-run: a few seconds of the realtime run are in
    std::thread::sleep(Duration::from_secs(6));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before the signal"
    );
    common::signal(&child, sig);
    let status = wait_for("dom run to exit", Duration::from_secs(60), || {
        child.try_wait().unwrap()
    });
    eprintln!("dom run exited with {status} on SIG{sig}");
    assert_eq!(
        status.code(),
        Some(1),
        "SIG{sig}: a stopped run is a run that did not succeed: {status}"
    );
    let (n, chans) = assert_valid_mcap(&dir.join("recording.mcap"));
    let obs = chans
        .iter()
        .find(|(k, _)| k.ends_with("/plant/observation"))
        .map(|(_, v)| v.0)
        .expect("observations recorded");
    assert!(obs > 30, "{obs} frames in 6 s of a 30 Hz camera");
    assert!(n > obs);
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("report.json")).expect("report.json written"),
    )
    .expect("report.json parses");
    assert_eq!(report["success"], false, "SIG{sig}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_recorder_finishes_its_file_on_sigterm() {
    let _g = SERIAL.lock().await;
    let dir = tmp_dir("rec-sigterm-serve");
    let file = dir.join("cell.mcap");
    // this test's session listens; the recorder process connects to it
    let (session, endpoint) = common::listening_session().await;
    let keys = Keys::new("sigterm").unwrap();
    let mut child = Command::new(dom_bin())
        .args([
            "serve",
            "recorder",
            "--rig",
            "sigterm",
            "--no-multicast-scouting",
        ])
        .args(["--connect", &endpoint, "--mode", "peer"])
        .arg("--out")
        .arg(&file)
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    assert!(
        wait_alive(&session, &keys, Service::Recorder, Duration::from_secs(30)).await,
        "the recorder did not come up"
    );
    let node = Node::on_session(session.clone(), keys.clone(), Service::Actuation)
        .await
        .unwrap();
    let p = node
        .publisher::<ArmCommand>(keys.arm_command(ArmName::Left), Qos::Command)
        .await
        .unwrap();
    let mut first = None;
    for f in 0..200u64 {
        let cmd = ArmCommand {
            arm: ArmName::Left,
            vel_m_s: [0.001 * f as f64, 0.0],
            frame: f,
        };
        let seq = p.put(f * 40_000_000, &cmd).await.unwrap();
        first.get_or_insert(seq);
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    // a payload that is not a dom message: refused and counted, not written
    session
        .put(keys.topic(Service::Actuation, "junk"), "not json")
        .encoding(zenoh::bytes::Encoding::from(
            "application/json;dom.ArmCommand",
        ))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    sigterm(&child);
    let status = wait_for("the recorder to exit", Duration::from_secs(30), || {
        child.try_wait().unwrap()
    });
    assert!(status.success(), "{status}");
    let (_, chans) = assert_valid_mcap(&file);
    assert_eq!(chans[&keys.arm_command(ArmName::Left)].0, 200);
    assert!(!chans.contains_key(&keys.topic(Service::Actuation, "junk")));
    // the seqs are the 200 consecutive ones the publisher sent
    let msgs = dom_recorder::replay::read_wire_messages(&file).unwrap();
    let seqs: Vec<u64> = msgs
        .iter()
        .map(|(_, _, _, d)| {
            serde_json::from_slice::<serde_json::Value>(d).unwrap()["seq"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let first = first.unwrap();
    assert_eq!(seqs, (first..first + 200).collect::<Vec<_>>());
    assert_eq!(
        dom_recorder::replay::recorded_rig(&file)
            .unwrap()
            .as_deref(),
        Some("sigterm")
    );
}

/// `dom replay --speed 2` (dom_recorder::replay) publishes a recording paced by its plant
/// time at twice the speed: a lockstep box-insertion run (baseline, about 8 s of plant
/// time) replays its truth stream over half that wall time. Wall-clock tolerance: 10 % of
/// the expected span plus 0.2 s (the replay sleeps to each message's due time from its
/// start, so a loaded machine delays messages but does not stretch the span much).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_at_speed_two_takes_half_the_recorded_plant_time() {
    let _g = SERIAL.lock().await;
    let dir = tmp_dir("rec-replay-speed");
    let path = dir.join("recording.mcap");
    let mut cfg = config("box-insertion", ClockKind::Lockstep);
    cfg.controller = dom_proto::scenario::ControllerKind::Baseline;
    let attach = RunAttach {
        record: Some(path.clone()),
        ..RunAttach::default()
    };
    let out = run_embedded_with(&cfg, attach).await.unwrap();
    let plant_s = out.report.duration_s;
    assert!(plant_s > 4.0, "a run long enough to time: {plant_s} s");
    // replay onto a fresh session; note when each truth sample arrives
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let arrivals: Arc<Mutex<Vec<std::time::Instant>>> = Arc::default();
    let a = arrivals.clone();
    let _sub = session
        .declare_subscriber(Keys::all_rigs())
        .callback(move |s| {
            if s.key_expr().as_str().ends_with("/plant/truth") {
                a.lock().unwrap().push(std::time::Instant::now());
            }
        })
        .await
        .unwrap();
    let speed = 2.0;
    let summary = dom_recorder::replay(
        &session,
        &path,
        dom_recorder::ReplayOptions { speed },
        &Shutdown::new(),
    )
    .await
    .unwrap();
    assert!(!summary.stopped_early);
    let t = arrivals.lock().unwrap().clone();
    // every frame of the report replayed (the replay's own count: truth is telemetry, which
    // Zenoh may drop for a subscriber on a loaded machine); the recorder may also hold the
    // truth sample the plant published as the run ended (after the report's last frame)
    let published = summary
        .per_key
        .iter()
        .filter(|(k, _)| k.ends_with("/plant/truth"))
        .map(|(_, n)| *n)
        .sum::<u64>();
    assert!(
        (out.report.frames..=out.report.frames + 1).contains(&published),
        "{published} truth samples replayed for {} frames",
        out.report.frames
    );
    // and they arrived, all but a few
    assert!(
        t.len() as u64 * 10 >= published * 9,
        "{} of {published} truth samples arrived",
        t.len()
    );
    let span = t.last().unwrap().duration_since(t[0]).as_secs_f64();
    let want = plant_s / speed;
    eprintln!("replay at speed {speed}: {span:.2} s for {plant_s:.2} s of plant time");
    assert!(
        (span - want).abs() <= 0.1 * want + 0.2,
        "replayed in {span:.2} s, expected {want:.2} s"
    );
}

/// The task scenarios of sim/scenarios (the figure scenes fig12–fig14 are planning-only).
const TASK_SCENARIOS: [&str; 7] = [
    "bending-move",
    "box-insertion",
    "cable-insertion",
    "foam-block",
    "narrow-passage",
    "single-point",
    "squeeze-sheet",
];

/// Plant seconds of each recorded task run: long enough to plan and start tracking.
const TASK_RUN_S: f64 = 3.0;

/// Wall-clock ns of 2020-01-01: log times are on the run's wall-clock epoch, not from 0.
const YEAR_2020_NS: u64 = 1_577_836_800_000_000_000;

/// Every task scenario, recorded in lockstep for [`TASK_RUN_S`]: Foxglove's `parseJsonSchema`
/// rules refuse none of the file's schemas, every message decodes as JSON and conforms to its
/// channel's schema, every wire message converts back to a payload its type's wire decode
/// accepts, the Foxglove channels are there, and log times are on the run's wall-clock
/// epoch (plant time stays the `stamp_ns` field).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_task_scenario_records_schemas_foxglove_accepts() {
    let _g = SERIAL.lock().await;
    let dir = tmp_dir("rec-foxglove");
    for name in TASK_SCENARIOS {
        let path = dir.join(format!("{name}.mcap"));
        let mut cfg = config(name, ClockKind::Lockstep);
        cfg.scenario.run.duration_s = TASK_RUN_S;
        let attach = RunAttach {
            record: Some(path.clone()),
            ..RunAttach::default()
        };
        let out = run_embedded_with(&cfg, attach).await.unwrap();
        let rec = out.recording.expect("a recording summary");
        assert!(rec.refused.is_empty(), "{name}: {:?}", rec.refused);
        let buf = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&buf).unwrap().unwrap();
        let mut names = BTreeMap::new();
        for ch in summary.channels.values() {
            let sc = ch.schema.as_ref().expect("every channel has a schema");
            assert_eq!(sc.encoding, "jsonschema", "{name} {}", ch.topic);
            assert_eq!(ch.message_encoding, "json", "{name} {}", ch.topic);
            let schema: serde_json::Value = serde_json::from_slice(&sc.data).unwrap();
            foxglove_refusal(&schema)
                .unwrap_or_else(|e| panic!("{name}: {} ({}) refused: {e}", ch.topic, sc.name));
            names.insert(sc.name.clone(), ch.topic.clone());
        }
        for want in [
            "foxglove.SceneUpdate",
            "foxglove.FrameTransform",
            "foxglove.Log",
            "dom.Observation",
            "dom.TaskPlan",
            "dom.RegulationStatus",
            "dom.ArmState",
        ] {
            assert!(
                names.contains_key(want),
                "{name}: no {want} channel: {names:?}"
            );
        }
        let n = check_all_messages(&buf);
        assert_eq!(n, summary.stats.as_ref().unwrap().message_count, "{name}");
        let mut first_log = u64::MAX;
        for m in mcap::MessageStream::new(&buf).unwrap() {
            first_log = first_log.min(m.unwrap().log_time);
        }
        assert!(first_log > YEAR_2020_NS, "{name}: log time {first_log}");
        let wire = dom_recorder::replay::read_wire_messages(&path).unwrap();
        assert_eq!(wire.len() as u64, rec.messages, "{name}");
        let stamp: serde_json::Value = serde_json::from_slice(&wire[0].3).unwrap();
        assert!(
            stamp["stamp_ns"].as_u64().unwrap() < YEAR_2020_NS,
            "{name}: plant time"
        );
        eprintln!(
            "{name}: {} channels, {n} messages, {} bytes, 0 refused",
            summary.channels.len(),
            buf.len()
        );
    }
}

/// `dom run --foxglove` (the run's Foxglove bridge, kept up after the run like the
/// dashboard): a `foxglove.websocket.v1` client sees every channel advertised with a schema
/// Foxglove accepts, and on subscribing gets the drawn scene of the run (the scene and the
/// plan, latched) and its regulation status, conforming to their schemas.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dom_run_foxglove_serves_the_run_to_a_foxglove_client() {
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message as Frame;
    let _g = SERIAL.lock().await;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let keep = Shutdown::new();
    let mut cfg = config("single-point", ClockKind::Lockstep);
    cfg.scenario.run.duration_s = TASK_RUN_S;
    let attach = RunAttach {
        foxglove: Some(listener),
        keep_dashboard: Some(keep.clone()),
        ..RunAttach::default()
    };
    let run = tokio::spawn(async move { run_embedded_with(&cfg, attach).await });
    let client = tokio::task::spawn_blocking(move || {
        let mut req = format!("ws://{addr}/").into_client_request().unwrap();
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            dom_recorder::bridge::SUBPROTOCOL.parse().unwrap(),
        );
        let (mut ws, _) = tungstenite::connect(req).expect("the handshake succeeds");
        let mut schemas: HashMap<u64, (String, serde_json::Value)> = HashMap::new();
        let find = |s: &HashMap<u64, (String, serde_json::Value)>, end: &str| {
            s.iter()
                .find(|(_, (t, _))| t.ends_with(end))
                .map(|(id, _)| *id)
        };
        // every channel of the run is advertised as it appears
        while find(&schemas, "/foxglove/scene").is_none()
            || find(&schemas, "/regulation/status").is_none()
            || find(&schemas, "/regulation/plan").is_none()
        {
            let Frame::Text(t) = ws.read().unwrap() else {
                continue;
            };
            let m: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            for c in m["channels"].as_array().into_iter().flatten() {
                let s: serde_json::Value =
                    serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
                foxglove_refusal(&s).unwrap_or_else(|e| panic!("{}: {e}", c["topic"]));
                let topic = c["topic"].as_str().unwrap().to_string();
                schemas.insert(c["id"].as_u64().unwrap(), (topic, s));
            }
        }
        let scene = find(&schemas, "/foxglove/scene").unwrap();
        let status = find(&schemas, "/regulation/status").unwrap();
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": scene}, {"id": 2, "channelId": status}]});
        ws.send(Frame::text(sub.to_string())).unwrap();
        let mut drawn = std::collections::BTreeSet::new();
        let mut statuses = 0;
        while !(drawn.iter().any(|k: &String| k.ends_with("/plant/scene"))
            && drawn.iter().any(|k| k.ends_with("/regulation/plan"))
            && statuses > 0)
        {
            let Frame::Binary(b) = ws.read().unwrap() else {
                continue;
            };
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let v: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
            let ch = if sub == 1 { scene } else { status };
            conforms(&schemas[&ch].1, &v).unwrap_or_else(|e| panic!("{e}"));
            if sub == 1 {
                drawn.insert(v["entities"][0]["id"].as_str().unwrap().to_string());
            } else {
                assert!(v["body"]["feature_error"].is_number());
                statuses += 1;
            }
        }
        let _ = ws.close(None);
        (schemas.len(), drawn)
    });
    let (channels, drawn) = tokio::time::timeout(Duration::from_secs(120), client)
        .await
        .expect("the client saw the run within 120 s")
        .unwrap();
    keep.trigger();
    let out = run.await.unwrap().unwrap();
    assert!(
        out.report.service_errors.is_empty(),
        "{:?}",
        out.report.service_errors
    );
    eprintln!("dom run --foxglove: {channels} channels advertised, scene entities {drawn:?}");
}
