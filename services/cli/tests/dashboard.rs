//! The dashboard in real headless Chromium (Debian's `chromium`; scripts/test.sh installs it):
//! during a realtime `dom run` of single-point with the dashboard attached, the page loads,
//! lists the services, draws the scene and its plots update — checked from the page's own
//! `window.domState` over the DevTools protocol — and a screenshot is saved. And the
//! dashboard is read-only: it puts nothing on Zenoh but its liveliness token.

mod common;

use common::{config, http, tmp_dir, wait_for};
use dom_cli::run::{run_embedded_with, RunAttach};
use dom_proto::keys::{Keys, Service};
use dom_proto::scenario::ClockKind;
use dom_runtime::{embedded_config, wait_alive, Node, Shutdown};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tungstenite::{Message, WebSocket};

/// Headless Chromium with the DevTools protocol on a free port, showing `url`.
struct Browser {
    _child: KillOnDrop,
    ws: WebSocket<TcpStream>,
    next_id: u64,
}

/// The browser process, killed when the test ends or panics (also while it starts).
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromium() -> &'static str {
    for c in ["chromium", "chromium-browser"] {
        if Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return c;
        }
    }
    panic!(
        "headless Chromium is missing: install Debian's `chromium` package \
         (`apt-get install -y chromium`; scripts/test.sh does it)"
    );
}

impl Browser {
    fn open(url: &str, profile: &Path) -> Browser {
        let mut child = Command::new(chromium())
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--no-first-run",
                "--hide-scrollbars",
                "--window-size=1400,1000",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(url)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("chromium starts");
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID"
        let stderr = child.stderr.take().unwrap();
        let child = KillOnDrop(child);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(i) = line.find("ws://") {
                    let _ = tx.send(line[i..].trim().to_string());
                }
            }
        });
        let browser_ws = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("chromium printed its DevTools address");
        let hostport = browser_ws
            .trim_start_matches("ws://")
            .split('/')
            .next()
            .unwrap()
            .to_string();
        let devtools: SocketAddr = hostport.parse().unwrap();
        // the page target showing `url`
        let page_ws = wait_for("the page target", Duration::from_secs(30), || {
            let (_, body) = http("GET", devtools, "/json/list").ok()?;
            let list: Value = serde_json::from_str(&body).ok()?;
            list.as_array()?
                .iter()
                .find(|t| {
                    t["type"] == "page" && t["url"].as_str().is_some_and(|u| u.starts_with(url))
                })
                .and_then(|t| t["webSocketDebuggerUrl"].as_str().map(str::to_string))
        });
        let stream = TcpStream::connect(devtools).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .unwrap();
        let (ws, _) = tungstenite::client(page_ws.as_str(), stream).expect("DevTools websocket");
        Browser {
            _child: child,
            ws,
            next_id: 1,
        }
    }

    /// Sends a DevTools command and returns its result.
    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let msg = json!({"id": id, "method": method, "params": params}).to_string();
        self.ws.send(Message::text(msg)).expect("send to DevTools");
        loop {
            let m = self.ws.read().expect("read from DevTools");
            if let Message::Text(t) = m {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["id"] == id {
                    assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                    return v["result"].clone();
                }
            }
        }
    }

    /// Evaluates a JavaScript expression in the page and returns its JSON value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true}),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expr}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    fn dom_state(&mut self) -> Value {
        let s = self.eval("JSON.stringify(window.domState || null)");
        serde_json::from_str(s.as_str().unwrap_or("null")).unwrap_or(Value::Null)
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0);
    for v in s.bytes().filter_map(val) {
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}

fn n(v: &Value, path: &[&str]) -> u64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_u64().unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_shows_a_live_run_in_headless_chromium() {
    let browser_bin = chromium();
    eprintln!("using {browser_bin}");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let stop = Shutdown::new();
    let attach = RunAttach {
        dashboard: Some(listener),
        stop: Some(stop.clone()),
        ..RunAttach::default()
    };
    let run = tokio::spawn(async move {
        run_embedded_with(&config("single-point", ClockKind::Realtime), attach).await
    });
    let url = format!("http://{addr}/");
    let shot = tmp_dir("dashboard").join("dashboard-single-point.png");
    let profile = tmp_dir("dashboard-profile");
    let shot2 = shot.clone();
    let checks = tokio::task::spawn_blocking(move || {
        wait_for("the dashboard's HTTP server", Duration::from_secs(60), || {
            http("GET", addr, "/state").ok().filter(|(c, _)| *c == 200)
        });
        let (code, html) = http("GET", addr, "/").unwrap();
        assert_eq!(code, 200);
        assert!(html.contains("<canvas id=\"scene\""));
        let mut b = Browser::open(&url, &profile);
        // the scene of the running task is drawn and the services are listed
        let s = wait_for("the page to draw the run", Duration::from_secs(90), || {
            let s = b.dom_state();
            let services: Vec<String> = s["services"]
                .as_array()
                .map(|a| a.iter().filter_map(|x| x.as_str().map(String::from)).collect())
                .unwrap_or_default();
            let ready = s["connected"] == true
                && ["plant", "perception", "regulation", "actuation", "planner", "dashboard"]
                    .iter()
                    .all(|x| services.iter().any(|y| y == x))
                && n(&s, &["drawn", "obstacles"]) >= 1
                && n(&s, &["drawn", "passages"]) >= 1
                && n(&s, &["drawn", "paths"]) >= 1
                && n(&s, &["drawn", "pivotPathPoints"]) >= 2
                && n(&s, &["drawn", "contourPoints"]) >= 3
                && n(&s, &["drawn", "feedback"]) >= 1
                && n(&s, &["drawn", "targets"]) >= 1
                && n(&s, &["drawn", "ee"]) >= 1
                && n(&s, &["plots", "tracking"]) >= 2
                && n(&s, &["plots", "width"]) >= 2;
            ready.then_some(s)
        });
        eprintln!("page state: {s}");
        // the services are in the page's list, as a person sees them
        let listed = b.eval("Array.from(document.querySelectorAll('#services li')).map(e => e.textContent).join(' ')");
        assert!(listed.as_str().unwrap().contains("regulation"), "{listed}");
        // the plots update while the run goes on
        let before = n(&s, &["plots", "tracking"]);
        let later = wait_for("the plots to update", Duration::from_secs(30), || {
            let l = b.dom_state();
            (n(&l, &["plots", "tracking"]) > before + 5).then_some(l)
        });
        assert!(n(&later, &["plots", "target"]) > n(&s, &["plots", "target"]));
        // the EE–obstacle plot draws d(r,E) of the grasping arm (single-point: the right
        // one), not of the idle left arm parked at the border
        assert!(n(&later, &["plots", "eeObstacle"]) > n(&s, &["plots", "eeObstacle"]));
        let (_, state) = http("GET", addr, "/state").unwrap();
        let state: Value = serde_json::from_str(&state).unwrap();
        let series = state["series"].as_array().unwrap();
        assert!(series.iter().any(|p| p["ee_obstacle_px"]["right"].is_number()));
        assert!(series.iter().all(|p| p["ee_obstacle_px"].get("left").is_none()));
        assert!(n(&later, &["renders"]) > n(&s, &["renders"]));
        assert!(later["phase"].is_string());
        // single-point gets stuck: σ_EE arrives on regulation/ee_path and is drawn
        let later = wait_for("σ_EE on the page", Duration::from_secs(120), || {
            let l = b.dom_state();
            (n(&l, &["eePathsSeen"]) >= 1 && n(&l, &["eePathPointsDrawnMax"]) >= 2).then_some(l)
        });
        b.call(
            "Emulation.setDeviceMetricsOverride",
            json!({"width": 1400, "height": 820, "deviceScaleFactor": 1, "mobile": false}),
        );
        let shot = b.call("Page.captureScreenshot", json!({"format": "png"}));
        let png = base64_decode(shot["data"].as_str().expect("screenshot data"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(png.len() > 20_000, "{} bytes", png.len());
        std::fs::write(&shot2, &png).unwrap();
        later
    })
    .await;
    stop.trigger();
    let out = run.await.unwrap().unwrap();
    let later = checks.unwrap();
    eprintln!("screenshot: {}", shot.display());
    eprintln!("page state later: {later}");
    assert!(
        out.report.service_errors.is_empty(),
        "{:?}",
        out.report.service_errors
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_puts_nothing_on_zenoh_but_its_liveliness() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("readonly").unwrap();
    let data: Arc<Mutex<Vec<String>>> = Arc::default();
    let d = data.clone();
    let _all = session
        .declare_subscriber(Keys::all_rigs())
        .callback(move |s| d.lock().unwrap().push(s.key_expr().as_str().to_string()))
        .await
        .unwrap();
    let tokens: Arc<Mutex<Vec<String>>> = Arc::default();
    let t = tokens.clone();
    let _alive = session
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |s| t.lock().unwrap().push(s.key_expr().as_str().to_string()))
        .await
        .unwrap();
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
    let codes = tokio::task::spawn_blocking(move || {
        let mut codes = Vec::new();
        for (m, p) in [
            ("GET", "/"),
            ("GET", "/app.js"),
            ("GET", "/style.css"),
            ("GET", "/state"),
            ("POST", "/state"),
            ("POST", "/events"),
            ("PUT", "/"),
            ("DELETE", "/state"),
            ("GET", "/nope"),
        ] {
            codes.push((m, p, http(m, addr, p).unwrap().0));
        }
        codes
    })
    .await
    .unwrap();
    for (m, p, c) in &codes {
        let want = match (*m, *p) {
            ("GET", "/nope") => 404,
            ("GET", _) => 200,
            _ => 405,
        };
        assert_eq!(*c, want, "{m} {p}");
    }
    // nothing answers a query either
    let replies = session.get(Keys::all_rigs()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(
        replies.try_recv().ok().flatten().is_none(),
        "the dashboard answered a query"
    );
    stop.trigger();
    dash.await.unwrap().unwrap();
    assert!(
        data.lock().unwrap().is_empty(),
        "published: {:?}",
        data.lock().unwrap()
    );
    // its token appeared (and went away when it stopped): no other
    let tokens = tokens.lock().unwrap().clone();
    assert!(!tokens.is_empty());
    assert!(
        tokens.iter().all(|t| *t == keys.alive(Service::Dashboard)),
        "{tokens:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_plant_sends_the_scene_for_viewers() {
    let (session, endpoint) = common::listening_session().await;
    let keys = Keys::new("scenetest").unwrap();
    let node = Node::on_session(session.clone(), keys.clone(), Service::Dashboard)
        .await
        .unwrap();
    let mut scenes = node
        .subscriber::<dom_proto::msg::SceneSpec>(keys.scene())
        .await
        .unwrap();
    let mut child = Command::new(common::dom_bin())
        .current_dir(common::root())
        .args([
            "serve",
            "plant",
            "--scenario",
            "sim/scenarios/single-point.toml",
        ])
        .args([
            "--rig",
            "scenetest",
            "--mode",
            "peer",
            "--no-multicast-scouting",
        ])
        .args(["--connect", &endpoint])
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let got = tokio::time::timeout(Duration::from_secs(30), scenes.recv())
        .await
        .expect("a scene within 30 s")
        .expect("the subscriber is open");
    let want = dom_proto::msg::SceneSpec::of(&common::scenario("single-point"));
    assert_eq!(got.msg.body, want);
    assert!(!want.obstacles.is_empty());
    common::sigterm(&child);
    let status = wait_for("the plant to exit", Duration::from_secs(30), || {
        child.try_wait().unwrap()
    });
    assert!(status.success(), "{status}");
}

/// While a run's data flows, the dashboard (its page state fetched all along) puts nothing:
/// a lockstep run with the dashboard attached records, key by key, exactly the messages the
/// same run records without it (a lockstep run repeats exactly).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_puts_nothing_while_a_run_flows() {
    let dir = tmp_dir("dash-readonly-flowing");
    let cfg = config("box-insertion", ClockKind::Lockstep);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let poller = std::thread::spawn({
        let done = done.clone();
        move || {
            let mut fetched = 0;
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if matches!(http("GET", addr, "/state"), Ok((200, _))) {
                    fetched += 1;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            fetched
        }
    });
    let with = run_embedded_with(
        &cfg,
        RunAttach {
            record: Some(dir.join("with.mcap")),
            dashboard: Some(listener),
            ..RunAttach::default()
        },
    )
    .await
    .unwrap();
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let fetched = poller.join().unwrap();
    let without = run_embedded_with(
        &cfg,
        RunAttach {
            record: Some(dir.join("without.mcap")),
            ..RunAttach::default()
        },
    )
    .await
    .unwrap();
    assert!(
        fetched > 0,
        "the page state was never fetched during the run"
    );
    assert!(
        with.report.success && without.report.success,
        "{}",
        with.report.summary()
    );
    let w = stamped_per_key(&dir.join("with.mcap"));
    let wo = stamped_per_key(&dir.join("without.mcap"));
    // the two recordings end a frame apart or so: compare up to a plant time both hold
    let end = |m: &[(String, u64)]| m.iter().map(|(_, t)| *t).max().unwrap_or(0);
    let cutoff = end(&w).min(end(&wo)).saturating_sub(500_000_000);
    let count = |m: &[(String, u64)]| {
        let mut c = std::collections::BTreeMap::<String, u64>::new();
        for (k, _) in m.iter().filter(|(_, t)| *t <= cutoff) {
            *c.entry(k.clone()).or_default() += 1;
        }
        c
    };
    let (cw, cwo) = (count(&w), count(&wo));
    assert!(
        cw.len() > 5 && cutoff > 2_000_000_000,
        "{cw:?} up to {cutoff} ns"
    );
    assert_eq!(
        cw, cwo,
        "messages per key with the dashboard attached, and without"
    );
}

/// Every dom-key message of a recording: its key without the rig (each run has its own) and
/// its plant stamp, ns.
fn stamped_per_key(path: &Path) -> Vec<(String, u64)> {
    let buf = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let parts: Vec<&str> = m.channel.topic.split('/').collect();
        if parts.len() < 4 || parts[0] != "dom" {
            continue;
        }
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        let stamp = v["stamp_ns"].as_u64().expect("a stamp");
        out.push((format!("{}/{}", parts[1], parts[3..].join("/")), stamp));
    }
    out
}
