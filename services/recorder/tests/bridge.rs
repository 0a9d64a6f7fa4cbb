//! The live Foxglove bridge (`dom serve foxglove`) with a WebSocket client speaking
//! `foxglove.websocket.v1`: the handshake selects the subprotocol, the server sends
//! `serverInfo` and advertises a channel per key (plus the derived Foxglove ones) with schemas
//! Foxglove's `parseJsonSchema` accepts; a subscriber to `/foxglove/scene` gets the scene drawn
//! (latched: published before it subscribed) and a subscriber to a plot channel
//! (`regulation/status`) gets its numbers, each message conforming to its channel's schema and
//! stamped on the wall-clock epoch. The bridge puts nothing on the rig's keys.

use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{Phase, RegulationStatus, SceneSpec};
use dom_proto::scenario::{ControllerKind, ObstacleSpec};
use dom_proto::schema::{conforms, foxglove_refusal};
use dom_proto::wire::{encode, Message, MIME_JSON};
use dom_proto::{Point, Polygon};
use dom_runtime::{embedded_config, wait_alive, Node, Shutdown};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::TcpStream;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message as Frame, WebSocket};
use zenoh::bytes::Encoding;

/// Wall-clock ns of 2020-01-01.
const YEAR_2020_NS: u64 = 1_577_836_800_000_000_000;

fn status(frame: u64) -> RegulationStatus {
    RegulationStatus {
        phase: Phase::Tracking,
        controller: ControllerKind::Pathset,
        frame,
        activation: [true, false, false],
        feature_error: 10.0 + frame as f64,
        pivot_error_px: 1.0,
        tracking_error_px: 2.0,
        tau_pivot: 0.5,
        in_risky_segment: false,
        local_path_width_px: 40.0,
        stuck_events: 0,
        relaxed_s: 0.0,
        message: "tracking".into(),
    }
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn read_json(ws: &mut Ws) -> Value {
    loop {
        match ws.read().expect("the server keeps the connection") {
            Frame::Text(t) => return serde_json::from_str(t.as_str()).expect("JSON text"),
            Frame::Binary(_) => continue,
            _ => continue,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_sees_the_scene_and_a_plot_channel() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("fox").unwrap();
    // everything put on the rig's keys, by anyone
    let puts = Arc::new(AtomicU64::new(0));
    let p = puts.clone();
    let _counter = session
        .declare_subscriber(keys.all_data())
        .callback(move |_| {
            p.fetch_add(1, Ordering::SeqCst);
        })
        .await
        .unwrap();
    let node = Node::on_session(session.clone(), keys.clone(), Service::Foxglove)
        .await
        .unwrap();
    let listener = dom_recorder::bridge::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = listener.local_addr().unwrap();
    let stop = Shutdown::new();
    let bridge = tokio::spawn({
        let stop = stop.clone();
        async move { dom_recorder::bridge::serve(&node, listener, stop).await }
    });
    assert!(wait_alive(&session, &keys, Service::Foxglove, Duration::from_secs(10)).await);
    // the scene is published before any client connects (once, as the plant does)
    let scene = SceneSpec {
        width: 640.0,
        height: 480.0,
        obstacles: vec![ObstacleSpec {
            name: "E1".into(),
            polygon: Polygon::rect(Point::new(100.0, 0.0), Point::new(40.0, 200.0)),
        }],
    };
    let put = |key: String, schema: &'static str, bytes: Vec<u8>| {
        let session = session.clone();
        async move {
            session
                .put(key, bytes)
                .encoding(Encoding::from(MIME_JSON).with_schema(schema))
                .await
                .unwrap();
        }
    };
    put(keys.scene(), SceneSpec::SCHEMA, encode(1, 0, &scene)).await;
    let mut sent = 1;

    let client = tokio::task::spawn_blocking(move || {
        let mut req = format!("ws://{addr}/").into_client_request().unwrap();
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            dom_recorder::bridge::SUBPROTOCOL.parse().unwrap(),
        );
        let (mut ws, resp) = tungstenite::connect(req).expect("the handshake succeeds");
        assert_eq!(
            resp.headers()["Sec-WebSocket-Protocol"],
            dom_recorder::bridge::SUBPROTOCOL
        );
        let info = read_json(&mut ws);
        assert_eq!(info["op"], "serverInfo");
        assert_eq!(
            info["capabilities"],
            json!([]),
            "read-only: nothing offered"
        );
        client_session(&mut ws)
    });
    // the plot channel's messages keep coming while the client subscribes
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut frame = 0;
    while !client.is_finished() && Instant::now() < deadline {
        frame += 1;
        put(
            keys.regulation_status(),
            RegulationStatus::SCHEMA,
            encode(frame, frame * 40_000_000, &status(frame)),
        )
        .await;
        sent += 1;
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let got = client.await.unwrap();
    assert!(got.scene >= 1 && got.status >= 1, "{got:?}");
    stop.trigger();
    bridge.await.unwrap().unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(puts.load(Ordering::SeqCst), sent, "the bridge put nothing");
}

#[derive(Debug, Default)]
struct Got {
    scene: u64,
    status: u64,
}

/// Waits for the advertisements of the scene and status channels, subscribes to both, and
/// checks the messages until it has a few of each.
fn client_session(ws: &mut Ws) -> Got {
    let mut channels: HashMap<u64, Value> = HashMap::new();
    let (mut scene_ch, mut status_ch) = (None, None);
    while scene_ch.is_none() || status_ch.is_none() {
        let m = read_json(ws);
        assert_eq!(m["op"], "advertise", "{m}");
        for c in m["channels"].as_array().unwrap() {
            assert_eq!(
                (c["encoding"].as_str(), c["schemaEncoding"].as_str()),
                (Some("json"), Some("jsonschema"))
            );
            let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
            foxglove_refusal(&schema).unwrap_or_else(|e| panic!("{}: {e}", c["topic"]));
            let id = c["id"].as_u64().unwrap();
            let topic = c["topic"].as_str().unwrap();
            if topic == "/foxglove/scene" {
                assert_eq!(c["schemaName"], "foxglove.SceneUpdate");
                scene_ch = Some(id);
            } else if topic.ends_with("/regulation/status") {
                assert_eq!(c["schemaName"], "dom.RegulationStatus");
                status_ch = Some(id);
            }
            channels.insert(id, schema);
        }
    }
    let (scene_ch, status_ch) = (scene_ch.unwrap(), status_ch.unwrap());
    let sub = json!({"op": "subscribe", "subscriptions": [
        {"id": 10, "channelId": scene_ch}, {"id": 11, "channelId": status_ch}]});
    ws.send(Frame::text(sub.to_string())).unwrap();
    let mut got = Got::default();
    while got.scene < 1 || got.status < 3 {
        let Frame::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(b[0], 1, "message data opcode");
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
        assert!(log_time > YEAR_2020_NS, "log time on the wall-clock epoch");
        let v: Value = serde_json::from_slice(&b[13..]).unwrap();
        let ch = if sub == 10 { scene_ch } else { status_ch };
        conforms(&channels[&ch], &v).unwrap_or_else(|e| panic!("{e}"));
        match sub {
            10 => {
                let ent = &v["entities"][0];
                assert!(ent["id"].as_str().unwrap().ends_with("/plant/scene"));
                assert_eq!(ent["lines"].as_array().unwrap().len(), 2);
                got.scene += 1;
            }
            11 => {
                let e = v["body"]["feature_error"].as_f64().unwrap();
                assert_eq!(e, 10.0 + v["seq"].as_f64().unwrap());
                got.status += 1;
            }
            other => panic!("a message for subscription {other}"),
        }
    }
    ws.send(Frame::text(
        r#"{"op":"unsubscribe","subscriptionIds":[10,11]}"#.to_string(),
    ))
    .unwrap();
    let _ = ws.close(None);
    got
}
