//! Contract test of the perception service through Zenoh alone: publish camera observations
//! on `plant/observation`, check the `perception/state` it publishes (one per frame, S, y,
//! J_y, h, J_h, d(O,E), d(r,E) for a known scene), and check that bad payloads are rejected,
//! counted, produce nothing, and leave the service alive.

use dom_proto::keys::Service;
use dom_proto::msg::plant::{EePixel, TrackedPoint};
use dom_proto::msg::{Observation, PerceptionState, VelocityCommand};
use dom_proto::scenario::ArmName;
use dom_proto::wire::encode;
use dom_proto::Point;
use dom_runtime::wait_alive;
use dom_tests::{
    kinds, put_msg, put_raw, rejects, rig, scenario_toml, start_service, with_version, Probe,
};
use std::time::Duration;

const T: Duration = Duration::from_secs(20);
const FRAME_NS: u64 = 40_000_000;

/// One obstacle E1 = [300, 340] × [0, 200]; a sheet [200, 280] × [100, 180] with s1 at
/// (270, 140) and s2 at (210, 140); y = (s1, ‖s1 − s2‖); h = ‖s1 − s2‖ / 60.
const SCENE: &str = r#"
name = "perception-contract"
[workspace]
width = 640
height = 480
[[obstacles]]
name = "E1"
polygon = [[300, 0], [340, 0], [340, 200], [300, 200]]
[object]
kind = "sheet"
origin = [200, 100]
size = [80, 80]
[[object.grasps]]
arm = "left"
at = [70, 10]
[[object.grasps]]
arm = "right"
at = [70, 70]
[[object.feedback]]
id = "s1"
at = [70, 40]
[[object.feedback]]
id = "s2"
at = [10, 40]
[task]
features = [
  { kind = "point", point = "s1", target = [520, 240] },
  { kind = "distance", a = "s1", b = "s2", target = 50 },
]
pivot = "s1"
[constraints]
shape = [ { kind = "length_ratio", a = "s1", b = "s2", max_change = 0.02 } ]
"#;

fn contour() -> Vec<Point> {
    vec![
        Point::new(200.0, 100.0),
        Point::new(280.0, 100.0),
        Point::new(280.0, 180.0),
        Point::new(200.0, 180.0),
    ]
}

fn observation(frame: u64, s1: Option<Point>, s2: Option<Point>) -> Observation {
    Observation {
        seq: frame,
        stamp_ns: frame * FRAME_NS,
        feedback: vec![
            TrackedPoint {
                id: "s1".into(),
                px: s1,
            },
            TrackedPoint {
                id: "s2".into(),
                px: s2,
            },
        ],
        contour: contour(),
        ee: vec![
            EePixel {
                arm: ArmName::Left,
                px: Point::new(290.0, 100.0),
            },
            EePixel {
                arm: ArmName::Right,
                px: Point::new(250.0, 400.0),
            },
        ],
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn close_all(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perception_service_contract() {
    let (session, keys) = rig("perception").await;
    let s = scenario_toml(SCENE);
    let states = Probe::<PerceptionState>::new(&session, keys.perception_state()).await;
    let served = start_service(
        &session,
        &keys,
        Service::Perception,
        |node, stop| async move { dom_perception::service::serve(&node, &s, stop).await },
    )
    .await;
    let stats = served.stats.clone();
    let obs_key = keys.observation();
    let mut seq = 100u64; // the sender's envelope seq

    // frame 0: every point tracked at its rest position
    let s1 = Point::new(270.0, 140.0);
    let s2 = Point::new(210.0, 140.0);
    put_msg(
        &session,
        &obs_key,
        seq,
        0,
        &observation(0, Some(s1), Some(s2)),
    )
    .await;
    let st0 = states.next(T).await;
    assert_eq!(st0.stamp_ns, 0, "the state carries the frame's stamp");
    let b = &st0.body;
    assert_eq!((b.frame, b.frame_stamp_ns), (0, 0));
    let ids: Vec<&str> = b.points.iter().map(|p| p.id.as_str()).collect();
    assert_eq!(ids, ["s1", "s2"], "S in the scenario's feedback order");
    assert!(b.points.iter().all(|p| p.fresh && p.age_frames == 0));
    assert_eq!((b.points[0].at, b.points[1].at), (s1, s2));
    // y = (s1, ‖s1 − s2‖), e_y = y − y_d
    assert!(close_all(&b.y, &[270.0, 140.0, 60.0]), "{:?}", b.y);
    assert!(
        close_all(&b.y_error, &[-250.0, -100.0, 10.0]),
        "{:?}",
        b.y_error
    );
    // J_y: m × 2K = 3 × 4
    assert_eq!((b.jy.rows, b.jy.cols), (3, 4));
    assert!(
        close_all(
            &b.jy.data,
            &[
                1.0, 0.0, 0.0, 0.0, //
                0.0, 1.0, 0.0, 0.0, //
                1.0, 0.0, -1.0, 0.0,
            ]
        ),
        "{:?}",
        b.jy.data
    );
    // h = ‖s1 − s2‖ / ‖s1,0 − s2,0‖ = 1 in [0.98, 1.02], J_h = 1 × 4
    assert!(close_all(&b.h, &[1.0]) && close_all(&b.h_lo, &[0.98]) && close_all(&b.h_hi, &[1.02]));
    assert_eq!((b.jh.rows, b.jh.cols), (1, 4));
    assert!(
        close_all(&b.jh.data, &[1.0 / 60.0, 0.0, -1.0 / 60.0, 0.0]),
        "{:?}",
        b.jh.data
    );
    // d(O, E): the silhouette's right side x = 280 faces E1's left side x = 300
    let c = b.object_clearance.as_ref().expect("a silhouette was given");
    assert!(close(c.distance_px, 20.0), "{c:?}");
    assert_eq!(c.obstacle, "E1");
    assert!(
        close(c.on_object.x, 280.0) && close(c.on_obstacle.x, 300.0),
        "{c:?}"
    );
    assert!((100.0..=180.0).contains(&c.on_object.y) && close(c.on_object.y, c.on_obstacle.y));
    assert_eq!(c.nearest_feedback, 0, "s1 is nearest to p_o");
    // d(r, E) per arm, in the observation's order
    assert_eq!(b.ee.len(), 2);
    assert_eq!(b.ee[0].arm, ArmName::Left);
    assert!(close(b.ee[0].distance_px, 10.0), "{:?}", b.ee[0]);
    assert_eq!(b.ee[0].obstacle, "E1");
    assert_eq!(b.ee[0].on_obstacle, Point::new(300.0, 100.0));
    assert_eq!(b.ee[1].arm, ArmName::Right);
    assert!(close(b.ee[1].distance_px, 80.0), "{:?}", b.ee[1]);
    assert_eq!(b.ee[1].obstacle, "wall_bottom");

    // frame 1: s1 moved, s2 not tracked → s2 keeps its last value, not fresh, age 1
    seq += 1;
    let s1b = Point::new(272.0, 141.0);
    put_msg(
        &session,
        &obs_key,
        seq,
        FRAME_NS,
        &observation(1, Some(s1b), None),
    )
    .await;
    let st1 = states.next(T).await;
    let b = &st1.body;
    assert_eq!(
        (b.frame, b.frame_stamp_ns, st1.stamp_ns),
        (1, FRAME_NS, FRAME_NS)
    );
    assert!(st1.seq > st0.seq, "the service numbers its states");
    assert_eq!(b.points[0].at, s1b);
    assert!(b.points[0].fresh);
    assert_eq!(b.points[1].at, s2);
    assert!(!b.points[1].fresh);
    assert_eq!(b.points[1].age_frames, 1);
    assert!(close_all(&b.y[..2], &[272.0, 141.0]));

    // bad payloads: each is refused and counted, and none gives a state
    let good2 = observation(2, Some(s1), Some(s2));
    put_raw(&session, &obs_key, b"garbage".to_vec()).await; // not_json
    put_raw(&session, &obs_key, b"{\"v\":1,\"schema\":".to_vec()).await; // not_json
    put_raw(&session, &obs_key, with_version(2, seq + 1, &good2)).await; // version
    put_raw(
        &session,
        &obs_key,
        encode(seq + 1, 0, &VelocityCommand::zero(&[])),
    )
    .await; // schema
    let mut nan = good2.clone();
    nan.feedback[0].px = Some(Point::new(f64::NAN, 140.0));
    put_msg(&session, &obs_key, seq + 1, 2 * FRAME_NS, &nan).await; // body (NaN → null)
    let inf = String::from_utf8(encode(seq + 1, 2 * FRAME_NS, &good2))
        .unwrap()
        .replacen("[290.0,100.0]", "[1e999,100.0]", 1);
    assert!(inf.contains("1e999"));
    put_raw(&session, &obs_key, inf.into_bytes()).await; // not_json (inf)
    let mut three = good2.clone();
    three.feedback.push(TrackedPoint {
        id: "s3".into(),
        px: Some(s1),
    });
    seq += 1;
    put_msg(&session, &obs_key, seq, 2 * FRAME_NS, &three).await; // perception: sizes
    let mut flat = good2.clone();
    flat.contour.truncate(2);
    seq += 1;
    put_msg(&session, &obs_key, seq, 2 * FRAME_NS, &flat).await; // perception: contour
    let mut nan_ee = good2.clone();
    nan_ee.ee[1].px = Point::new(f64::INFINITY, 0.0);
    put_msg(&session, &obs_key, seq + 1, 2 * FRAME_NS, &nan_ee).await; // body (inf → null)
    put_msg(&session, &obs_key, seq, 2 * FRAME_NS, &good2).await; // stale: repeated seq
    put_msg(&session, &obs_key, seq - 2, 2 * FRAME_NS, &good2).await; // stale: older seq
    seq += 1;
    put_msg(
        &session,
        &obs_key,
        seq,
        0,
        &observation(0, Some(s1), Some(s2)),
    )
    .await; // perception: frame 0 is older than frame 1
    seq += 1;
    put_msg(&session, &obs_key, seq, 2 * FRAME_NS, &good2).await; // good

    let st2 = states.next(T).await;
    assert_eq!(
        st2.body.frame, 2,
        "no state for any refused payload: the next state is frame 2's"
    );
    assert_eq!(st2.body.points[1].at, s2, "refused frames changed nothing");
    assert!(st2.body.points.iter().all(|p| p.fresh));
    assert!(states.drain().is_empty());
    assert_eq!(
        rejects(&stats),
        kinds(&[
            ("body", 2),
            ("not_json", 3),
            ("perception", 3),
            ("schema", 1),
            ("stale", 2),
            ("version", 1),
        ])
    );
    assert_eq!(stats.rejected_total(), 12);

    // still alive and answering
    assert!(wait_alive(&session, &keys, Service::Perception, Duration::from_secs(2)).await);
    seq += 1;
    put_msg(
        &session,
        &obs_key,
        seq,
        3 * FRAME_NS,
        &observation(3, Some(s1), Some(s2)),
    )
    .await;
    assert_eq!(states.next(T).await.body.frame, 3);

    served.stop().await.unwrap();
}
