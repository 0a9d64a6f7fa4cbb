use super::*;
use crate::msg::plant::{ArmState, EePixel, FaultCode, RejectCounters, RejectReason, TrackedPoint};
use crate::msg::{ArmMode, Observation};
use crate::scenario::ArmName;

#[test]
fn every_message_type_has_a_schema_foxglove_accepts() {
    let types = message_types();
    assert_eq!(types.len(), 23);
    let mut names: Vec<_> = types.iter().map(|t| t.schema).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), types.len(), "a schema name listed twice");
    for t in &types {
        let s = (t.foxglove_schema)().unwrap_or_else(|e| panic!("{}: {e}", t.schema));
        foxglove_refusal(&s).unwrap_or_else(|e| panic!("{}: {e}", t.schema));
        assert_eq!(s["title"], t.schema);
        // the wire schema is what Foxglove refuses (points as [x, y] are arrays)
        let w = (t.wire_schema)();
        assert_eq!(w["properties"]["schema"]["const"], t.schema);
    }
}

#[test]
fn the_checker_refuses_what_parse_json_schema_throws_on() {
    let obj = |p: Value| json!({"type": "object", "properties": p});
    let ok = [
        obj(json!({"a": {"type": "number"}, "b": {"type": "array", "items": {"type": "string"}}})),
        obj(json!({"e": {"oneOf": [{"const": 0, "title": "A"}, {"const": 1, "title": "B"}]}})),
        obj(json!({"o": obj(json!({"x": {"type": "integer"}}))})),
        obj(json!({"d": {"type": "string", "contentEncoding": "base64"}})),
    ];
    for s in &ok {
        foxglove_refusal(s).unwrap_or_else(|e| panic!("{s}: {e}"));
    }
    let refused = [
        (json!({"properties": {}}), "$: expected"),
        (
            json!({"type": "object"}),
            "$: an object schema without properties",
        ),
        (
            obj(json!({"s": {"type": ["string", "object"]}})),
            "$.s: unsupported type",
        ),
        (obj(json!({"n": {}})), "$.n: unsupported type"),
        (obj(json!({"n": {"type": "null"}})), "$.n: unsupported type"),
        (
            obj(json!({"o": {"type": "object"}})),
            "$.o: an object schema without",
        ),
        (
            obj(json!({"a": {"type": "array"}})),
            "$.a: an array schema without items",
        ),
        (
            obj(
                json!({"a": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}}),
            ),
            "$.a: unsupported array item type",
        ),
        (
            obj(json!({"a": {"type": "array", "items": {"type": "object"}}})),
            "$.a[]: an object schema without",
        ),
        (
            obj(json!({"u": {"oneOf": [{"const": "a"}, {"const": 1}]}})),
            "$.u: oneOf alternatives",
        ),
        (
            obj(json!({"d": {"type": "string", "contentEncoding": "hex"}})),
            "$.d: unsupported",
        ),
    ];
    for (s, want) in &refused {
        let e = foxglove_refusal(s).expect_err(&s.to_string());
        assert!(e.starts_with(want), "{s}: {e}");
    }
}

fn arm_state(mode: ArmMode, last_reject: Option<RejectReason>) -> ArmState {
    ArmState {
        arm: ArmName::Right,
        mode,
        estop: false,
        ee_px: Point::new(12.5, -3.0),
        ee_base_m: [0.1, 0.2],
        velocity_m_s: [0.0, 0.01],
        commanded_m_s: [0.0, 0.0],
        pull_limited: false,
        last_seq: None,
        accepted: 4,
        rejects: RejectCounters::default(),
        last_reject,
    }
}

/// Encodes `body`, converts it to the Foxglove form and back: the form conforms to the
/// type's Foxglove schema, and the way back gives the very payload.
fn round_trip<T: Message + JsonSchema + Send + 'static>(body: &T) -> Value {
    let t = message_type::<T>();
    let fs = (t.foxglove_schema)().unwrap();
    let bytes = encode(5, 77, body);
    let d = (t.decode)(&bytes, &fs).unwrap();
    assert_eq!((d.seq, d.stamp_ns), (5, 77));
    assert!(d.body.downcast_ref::<T>().is_some());
    conforms(&fs, &d.foxglove).unwrap_or_else(|e| panic!("{}: {e}\n{}", T::SCHEMA, d.foxglove));
    let wire: Value = serde_json::from_slice(&bytes).unwrap();
    conforms(&(t.wire_schema)(), &wire).unwrap_or_else(|e| panic!("{}: {e}", T::SCHEMA));
    let again = (t.encode_foxglove)(&d.foxglove, &fs).unwrap();
    assert_eq!(
        String::from_utf8(again).unwrap(),
        String::from_utf8(bytes).unwrap()
    );
    d.foxglove
}

#[test]
fn the_foxglove_form_has_point_objects_strings_for_enums_and_no_nulls() {
    let fault = arm_state(
        ArmMode::Fault(FaultCode::ObstacleCollision),
        Some(RejectReason::TooLarge {
            speed_m_s: 0.5,
            bound_m_s: 0.25,
        }),
    );
    let f = round_trip(&fault);
    let b = &f["body"];
    assert_eq!(b["ee_px"], json!({"x": 12.5, "y": -3.0}));
    assert_eq!(b["mode"], "fault:obstacle_collision");
    assert_eq!(b["arm"], "right");
    assert_eq!(
        b["last_reject"],
        r#"too_large:{"bound_m_s":0.25,"speed_m_s":0.5}"#
    );
    assert!(b.get("last_seq").is_none(), "an empty Option is left out");
    // a nested enum with data, a unit variant and a plain unit variant
    let f = round_trip(&arm_state(
        ArmMode::Operational,
        Some(RejectReason::NotOperational(ArmMode::Fault(
            FaultCode::WorkspaceLimit,
        ))),
    ));
    assert_eq!(f["body"]["mode"], "operational");
    assert_eq!(
        f["body"]["last_reject"],
        r#"not_operational:{"fault":"workspace_limit"}"#
    );
    round_trip(&arm_state(
        ArmMode::Idle,
        Some(RejectReason::NotOperational(ArmMode::Idle)),
    ));
    round_trip(&arm_state(ArmMode::Idle, Some(RejectReason::EStop)));
    let obs = Observation {
        seq: 1,
        stamp_ns: 2,
        feedback: vec![
            TrackedPoint {
                id: "s1".into(),
                px: Some(Point::new(1.0, 2.0)),
            },
            TrackedPoint {
                id: "s2".into(),
                px: None,
            },
        ],
        contour: vec![
            Point::new(0.0, 0.0),
            Point::new(3.0, 0.0),
            Point::new(0.0, 4.0),
        ],
        ee: vec![EePixel {
            arm: ArmName::Left,
            px: Point::new(7.0, 8.0),
        }],
    };
    let f = round_trip(&obs);
    assert_eq!(f["body"]["contour"][2], json!({"x": 0.0, "y": 4.0}));
    assert_eq!(f["body"]["feedback"][0]["px"], json!({"x": 1.0, "y": 2.0}));
    assert!(f["body"]["feedback"][1].get("px").is_none());
}

#[test]
fn conformance_is_strict_about_types_constants_and_unknown_properties() {
    let fs = foxglove_schema::<Observation>().unwrap();
    let good = json!({"v": 1, "schema": "dom.Observation", "seq": 1, "stamp_ns": 0,
        "body": {"seq": 1, "stamp_ns": 0, "feedback": [], "contour": [], "ee": []}});
    conforms(&fs, &good).unwrap();
    let mut extra = good.clone();
    extra["body"]["colour"] = json!("red");
    assert!(conforms(&fs, &extra)
        .unwrap_err()
        .contains("\"colour\" is not in the schema"));
    let mut wrong = good.clone();
    wrong["body"]["contour"] = json!([[1.0, 2.0]]);
    assert!(conforms(&fs, &wrong)
        .unwrap_err()
        .starts_with("$.body.contour[0]:"));
    let mut other = good.clone();
    other["schema"] = json!("dom.Truth");
    assert!(conforms(&fs, &other).unwrap_err().starts_with("$.schema"));
    let mut missing = good;
    missing["body"].as_object_mut().unwrap().remove("ee");
    assert!(conforms(&fs, &missing)
        .unwrap_err()
        .contains("\"ee\" is missing"));
}
