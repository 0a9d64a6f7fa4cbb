//! The scene geometry as Foxglove's well-known `foxglove.SceneUpdate` (JSON), so a recording
//! draws in Foxglove's 3D panel without any extension.
//!
//! The image plane lies in the 3D scene's x–y plane in frame [`FRAME_ID`] at [`M_PER_PX`]
//! (1 mm per pixel), with y flipped so the view from above (+z) looks like the camera image
//! (x right, y down in pixels). Each drawn dom message becomes one entity whose id is the
//! message's key, replaced by the next message on that key:
//!
//! * `plant/scene` — obstacle polygons and the image border;
//! * `regulation/plan` — valid passages, the path set, the pivot path, S₀ and S_d;
//! * `plant/observation` — the object's contour, the tracked feedback points, the end-effectors;
//! * `perception/state` — d(O, E) and each d(r, E) as segments to the obstacle;
//! * `regulation/ee_path` — σ_EE, each arm's local end-effector path while it is tracked
//!   (an ended episode draws nothing, so the entity is cleared).

use crate::known::Drawable;
use dom_proto::Point;
use serde_json::{json, Value};

/// Topic of the derived scene channel.
pub const SCENE_TOPIC: &str = "/foxglove/scene";
/// Schema name Foxglove recognises.
pub const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";
/// Frame of every entity.
pub const FRAME_ID: &str = "image";
/// Scene units per image pixel (metres per pixel at 1 mm / px).
pub const M_PER_PX: f64 = 0.001;

type Rgba = [f64; 4];
const OBSTACLE: Rgba = [0.35, 0.37, 0.42, 1.0];
const BORDER: Rgba = [0.1, 0.1, 0.1, 1.0];
const PASSAGE: Rgba = [0.6, 0.6, 0.6, 0.8];
const PATH: Rgba = [0.2, 0.45, 0.9, 1.0];
const PIVOT: Rgba = [0.1, 0.65, 0.25, 1.0];
const START: Rgba = [0.8, 0.8, 0.8, 1.0];
const TARGET: Rgba = [0.1, 0.65, 0.25, 1.0];
const CONTOUR: Rgba = [0.95, 0.55, 0.1, 1.0];
const FEEDBACK: Rgba = [0.85, 0.15, 0.15, 1.0];
const EE: Rgba = [0.55, 0.2, 0.75, 1.0];
const CLEARANCE: Rgba = [0.9, 0.1, 0.1, 0.9];
const EE_PATH: Rgba = [0.55, 0.2, 0.75, 0.9];

fn p3(p: Point) -> Value {
    json!({"x": p.x * M_PER_PX, "y": -p.y * M_PER_PX, "z": 0.0})
}
fn color(c: Rgba) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}
fn identity_pose() -> Value {
    json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0},
           "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

/// Foxglove `LineType`: 0 strip, 1 loop, 2 list.
#[derive(Clone, Copy)]
enum Line {
    Strip = 0,
    Loop = 1,
    List = 2,
}

fn line(kind: Line, pts: impl IntoIterator<Item = Point>, thickness_px: f64, c: Rgba) -> Value {
    json!({
        "type": kind as u8,
        "pose": identity_pose(),
        "thickness": thickness_px,
        "scale_invariant": true,
        "points": pts.into_iter().map(p3).collect::<Vec<_>>(),
        "color": color(c),
        "colors": [],
        "indices": [],
    })
}

fn sphere(at: Point, diameter_px: f64, c: Rgba) -> Value {
    let d = diameter_px * M_PER_PX;
    json!({
        "pose": {"position": p3(at), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "size": {"x": d, "y": d, "z": d},
        "color": color(c),
    })
}

fn text(at: Point, s: &str) -> Value {
    json!({
        "pose": {"position": p3(at + Point::new(8.0, -8.0)),
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "billboard": true,
        "font_size": 12.0,
        "scale_invariant": true,
        "color": color([0.1, 0.1, 0.1, 1.0]),
        "text": s,
    })
}

#[derive(Default)]
struct Entity {
    lines: Vec<Value>,
    spheres: Vec<Value>,
    texts: Vec<Value>,
}

impl Entity {
    fn into_update(self, id: &str, time_ns: u64) -> Value {
        json!({
            "deletions": [],
            "entities": [{
                "timestamp": time(time_ns),
                "frame_id": FRAME_ID,
                "id": id,
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [],
                "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "models": [],
                "spheres": self.spheres,
                "lines": self.lines,
                "texts": self.texts,
            }]
        })
    }
}

/// A Foxglove `time` `{sec, nsec}` of `ns` since the Unix epoch.
pub fn time(ns: u64) -> Value {
    json!({"sec": ns / NS_PER_S, "nsec": ns % NS_PER_S})
}

const NS_PER_S: u64 = 1_000_000_000;

/// The `foxglove.SceneUpdate` that draws `d` (received on `key`, its entity stamped
/// `time_ns`: the message's log time, ns since the Unix epoch), or `None` for a message
/// type that is not drawn.
pub fn scene_update(key: &str, time_ns: u64, d: &Drawable) -> Option<Value> {
    let mut e = Entity::default();
    match d {
        Drawable::Nothing => return None,
        Drawable::Scene(s) => {
            let (w, h) = (s.width, s.height);
            e.lines.push(line(
                Line::Loop,
                [
                    Point::new(0.0, 0.0),
                    Point::new(w, 0.0),
                    Point::new(w, h),
                    Point::new(0.0, h),
                ],
                1.0,
                BORDER,
            ));
            for o in &s.obstacles {
                let v = o.polygon.vertices();
                e.lines
                    .push(line(Line::Loop, v.iter().copied(), 3.0, OBSTACLE));
                if let Some(c) = v.first() {
                    e.texts.push(text(*c, &o.name));
                }
            }
        }
        Drawable::Plan(p) => {
            e.lines.push(line(
                Line::List,
                p.passages.iter().flat_map(|q| [q.segment.a, q.segment.b]),
                1.0,
                PASSAGE,
            ));
            for pp in &p.path_set.paths {
                let (c, t) = if pp.point == p.path_set.pivot {
                    (PIVOT, 3.0)
                } else {
                    (PATH, 2.0)
                };
                e.lines
                    .push(line(Line::Strip, pp.path.points().iter().copied(), t, c));
            }
            for (i, id) in p.ids.iter().enumerate() {
                if let (Some(a), Some(b)) = (p.s0.get(i), p.sd.get(i)) {
                    e.spheres.push(sphere(*a, 6.0, START));
                    e.spheres.push(sphere(*b, 8.0, TARGET));
                    e.texts.push(text(*b, &format!("{id}*")));
                }
            }
        }
        Drawable::Observation(o) => {
            e.lines
                .push(line(Line::Loop, o.contour.iter().copied(), 2.0, CONTOUR));
            for f in &o.feedback {
                if let Some(px) = f.px {
                    e.spheres.push(sphere(px, 7.0, FEEDBACK));
                    e.texts.push(text(px, &f.id));
                }
            }
            for ee in &o.ee {
                e.spheres.push(sphere(ee.px, 12.0, EE));
                e.texts.push(text(ee.px, ee.arm.as_str()));
            }
        }
        Drawable::Perception(p) => {
            let mut segs = Vec::new();
            if let Some(c) = &p.object_clearance {
                segs.extend([c.on_object, c.on_obstacle]);
            }
            for ee in &p.ee {
                segs.extend([ee.at, ee.on_obstacle]);
            }
            e.lines.push(line(Line::List, segs, 1.5, CLEARANCE));
        }
        Drawable::EePath(p) => {
            for a in &p.paths {
                e.lines.push(line(
                    Line::Strip,
                    a.path.points().iter().copied(),
                    2.5,
                    EE_PATH,
                ));
                if let Some(end) = a.path.points().last() {
                    e.texts
                        .push(text(*end, &format!("σ_EE {}", a.arm.as_str())));
                }
            }
        }
    }
    Some(e.into_update(key, time_ns))
}

fn obj(title: &str, props: Value) -> Value {
    json!({"title": title, "type": "object", "properties": props})
}
fn arr(items: Value) -> Value {
    json!({"type": "array", "items": items})
}
fn num() -> Value {
    json!({"type": "number"})
}
fn int() -> Value {
    json!({"type": "integer", "minimum": 0})
}
fn string() -> Value {
    json!({"type": "string"})
}
fn boolean() -> Value {
    json!({"type": "boolean"})
}
/// An integer enum as Foxglove writes it: `oneOf` numeric constants, each titled.
fn int_enum(title: &str, names: &[&str]) -> Value {
    let alts: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(i, n)| json!({"title": n, "const": i}))
        .collect();
    json!({"title": title, "oneOf": alts})
}
fn time_schema() -> Value {
    obj("time", json!({"sec": int(), "nsec": int()}))
}
fn vec3() -> Value {
    obj(
        "foxglove.Vector3",
        json!({"x": num(), "y": num(), "z": num()}),
    )
}
fn quat() -> Value {
    obj(
        "foxglove.Quaternion",
        json!({"x": num(), "y": num(), "z": num(), "w": num()}),
    )
}
fn pose() -> Value {
    obj(
        "foxglove.Pose",
        json!({"position": vec3(), "orientation": quat()}),
    )
}
fn rgba() -> Value {
    obj(
        "foxglove.Color",
        json!({"r": num(), "g": num(), "b": num(), "a": num()}),
    )
}

/// Foxglove's `foxglove.SceneEntity`, every primitive with all its fields.
fn entity_schema() -> Value {
    let kv = obj(
        "foxglove.KeyValuePair",
        json!({"key": string(), "value": string()}),
    );
    let arrow = obj(
        "foxglove.ArrowPrimitive",
        json!({
            "pose": pose(), "shaft_length": num(), "shaft_diameter": num(),
            "head_length": num(), "head_diameter": num(), "color": rgba(),
        }),
    );
    let cube = obj(
        "foxglove.CubePrimitive",
        json!({"pose": pose(), "size": vec3(), "color": rgba()}),
    );
    let sphere = obj(
        "foxglove.SpherePrimitive",
        json!({"pose": pose(), "size": vec3(), "color": rgba()}),
    );
    let cylinder = obj(
        "foxglove.CylinderPrimitive",
        json!({
            "pose": pose(), "size": vec3(), "bottom_scale": num(), "top_scale": num(), "color": rgba(),
        }),
    );
    let line = obj(
        "foxglove.LinePrimitive",
        json!({
            "type": int_enum("foxglove.LineType", &["LINE_STRIP", "LINE_LOOP", "LINE_LIST"]),
            "pose": pose(), "thickness": num(), "scale_invariant": boolean(),
            "points": arr(vec3()), "color": rgba(), "colors": arr(rgba()), "indices": arr(int()),
        }),
    );
    let triangles = obj(
        "foxglove.TriangleListPrimitive",
        json!({
            "pose": pose(), "points": arr(vec3()), "color": rgba(), "colors": arr(rgba()),
            "indices": arr(int()),
        }),
    );
    let text = obj(
        "foxglove.TextPrimitive",
        json!({
            "pose": pose(), "billboard": boolean(), "font_size": num(),
            "scale_invariant": boolean(), "color": rgba(), "text": string(),
        }),
    );
    let model = obj(
        "foxglove.ModelPrimitive",
        json!({
            "pose": pose(), "scale": vec3(), "color": rgba(), "override_color": boolean(),
            "url": string(), "media_type": string(),
            "data": {"type": "string", "contentEncoding": "base64"},
        }),
    );
    obj(
        "foxglove.SceneEntity",
        json!({
            "timestamp": time_schema(), "frame_id": string(), "id": string(),
            "lifetime": obj("duration", json!({"sec": {"type": "integer"}, "nsec": int()})),
            "frame_locked": boolean(), "metadata": arr(kv),
            "arrows": arr(arrow), "cubes": arr(cube), "spheres": arr(sphere),
            "cylinders": arr(cylinder), "lines": arr(line), "triangles": arr(triangles),
            "texts": arr(text), "models": arr(model),
        }),
    )
}

/// The JSON Schema of Foxglove's well-known `foxglove.SceneUpdate`: every entity and
/// primitive field with Foxglove's names and types (integer enums as `oneOf` constants).
pub fn scene_update_schema() -> Value {
    let deletion = obj(
        "foxglove.SceneEntityDeletion",
        json!({
            "timestamp": time_schema(),
            "type": int_enum("foxglove.SceneEntityDeletionType", &["MATCHING_ID", "ALL"]),
            "id": string(),
        }),
    );
    let mut s = obj(
        SCENE_SCHEMA,
        json!({"deletions": arr(deletion), "entities": arr(entity_schema())}),
    );
    s["description"] = json!("An update to the entities displayed in a 3D scene");
    s
}

/// Topic of the frame transform channel.
pub const TRANSFORM_TOPIC: &str = "/foxglove/tf";
/// Schema name of Foxglove's frame transform.
pub const TRANSFORM_SCHEMA: &str = "foxglove.FrameTransform";
/// The root frame: the image frame [`FRAME_ID`] is placed in it unmoved.
pub const ROOT_FRAME_ID: &str = "world";

/// The JSON Schema of Foxglove's well-known `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> Value {
    let mut s = obj(
        TRANSFORM_SCHEMA,
        json!({
            "timestamp": time_schema(), "parent_frame_id": string(), "child_frame_id": string(),
            "translation": vec3(), "rotation": quat(),
        }),
    );
    s["description"] = json!("A transform between two reference frames in 3D space");
    s
}

/// The transform placing [`FRAME_ID`] in [`ROOT_FRAME_ID`] (identity), stamped `time_ns`.
pub fn frame_transform(time_ns: u64) -> Value {
    json!({
        "timestamp": time(time_ns),
        "parent_frame_id": ROOT_FRAME_ID,
        "child_frame_id": FRAME_ID,
        "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    })
}

/// Topic of the event log.
pub const LOG_TOPIC: &str = "/foxglove/log";
/// Schema name of Foxglove's log message.
pub const LOG_SCHEMA: &str = "foxglove.Log";

/// Foxglove `LogLevel`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// The JSON Schema of Foxglove's well-known `foxglove.Log`.
pub fn log_schema() -> Value {
    let mut s = obj(
        LOG_SCHEMA,
        json!({
            "timestamp": time_schema(),
            "level": int_enum("foxglove.LogLevel", &["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]),
            "message": string(), "name": string(), "file": string(), "line": int(),
        }),
    );
    s["description"] = json!("A log message");
    s
}

/// A `foxglove.Log` from `name` (the key it came from) at `time_ns`.
pub fn log(time_ns: u64, level: Level, name: &str, message: &str) -> Value {
    json!({
        "timestamp": time(time_ns),
        "level": level as u8,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    })
}

/// Topic of the camera images as Foxglove's image panel shows them.
pub const IMAGE_TOPIC: &str = "/foxglove/camera";
/// Schema name of Foxglove's raw image.
pub const IMAGE_SCHEMA: &str = "foxglove.RawImage";

/// The JSON Schema of Foxglove's well-known `foxglove.RawImage` (its `data` base64 text, as
/// Foxglove's JSON encoding writes bytes).
pub fn raw_image_schema() -> Value {
    let mut data = string();
    data["contentEncoding"] = json!("base64");
    let mut s = obj(
        IMAGE_SCHEMA,
        json!({
            "timestamp": time_schema(),
            "frame_id": string(),
            "width": int(), "height": int(),
            "encoding": string(),
            "step": int(),
            "data": data,
        }),
    );
    s["description"] = json!("A raw image");
    s
}

/// The `foxglove.RawImage` of a `dom.CameraImage` body (its Foxglove form: the same fields,
/// `data` already base64) at `time_ns`; `None` when a field is missing.
pub fn raw_image(time_ns: u64, body: &Value) -> Option<Value> {
    Some(json!({
        "timestamp": time(time_ns),
        "frame_id": body.get("frame_id")?,
        "width": body.get("width")?,
        "height": body.get("height")?,
        "encoding": body.get("encoding")?,
        "step": body.get("step")?,
        "data": body.get("data")?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::msg::plant::{EePixel, TrackedPoint};
    use dom_proto::msg::{Observation, SceneSpec};
    use dom_proto::scenario::{ArmName, ObstacleSpec};
    use dom_proto::schema::conforms;
    use dom_proto::Polygon;

    #[test]
    fn scene_and_observation_draw_as_scene_updates() {
        let scene = SceneSpec {
            width: 640.0,
            height: 480.0,
            obstacles: vec![ObstacleSpec {
                name: "E1".into(),
                polygon: Polygon::rect(Point::new(100.0, 0.0), Point::new(40.0, 200.0)),
            }],
        };
        let u = scene_update(
            "dom/@v1/r/plant/scene",
            1_500_000_000,
            &Drawable::Scene(scene),
        )
        .unwrap();
        conforms(&scene_update_schema(), &u).unwrap();
        dom_proto::schema::foxglove_refusal(&scene_update_schema()).unwrap();
        let ent = &u["entities"][0];
        assert_eq!(ent["id"], "dom/@v1/r/plant/scene");
        assert_eq!(ent["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
        // border + one obstacle, the obstacle's corner (100, 0) px at (0.1, -0.0) m
        assert_eq!(ent["lines"].as_array().unwrap().len(), 2);
        assert_eq!(ent["lines"][1]["type"], 1);
        assert!((ent["lines"][1]["points"][0]["x"].as_f64().unwrap() - 0.1).abs() < 1e-12);
        let obs = Observation {
            seq: 1,
            stamp_ns: 0,
            feedback: vec![
                TrackedPoint {
                    id: "s1".into(),
                    px: Some(Point::new(10.0, 20.0)),
                },
                TrackedPoint {
                    id: "s2".into(),
                    px: None,
                },
            ],
            contour: vec![
                Point::new(0.0, 0.0),
                Point::new(5.0, 0.0),
                Point::new(5.0, 5.0),
            ],
            ee: vec![EePixel {
                arm: ArmName::Left,
                px: Point::new(3.0, 4.0),
            }],
        };
        let u = scene_update("k", 0, &Drawable::Observation(obs)).unwrap();
        conforms(&scene_update_schema(), &u).unwrap();
        let ent = &u["entities"][0];
        // a lost point is not drawn; the end-effector is
        assert_eq!(ent["spheres"].as_array().unwrap().len(), 2);
        assert_eq!(ent["lines"][0]["points"].as_array().unwrap().len(), 3);
        assert!(scene_update("k", 0, &Drawable::Nothing).is_none());
    }

    #[test]
    fn ee_paths_draw_while_tracked_and_clear_when_ended() {
        use dom_proto::msg::{ArmEePath, EePathEnd, EePathPlan};
        let path =
            dom_proto::Path::new(vec![Point::new(10.0, 10.0), Point::new(40.0, 10.0)]).unwrap();
        let running = EePathPlan {
            frame: 7,
            stuck_event: 1,
            paths: vec![ArmEePath {
                arm: ArmName::Right,
                path,
            }],
            ended: None,
        };
        let u = scene_update("k", 0, &Drawable::EePath(running)).unwrap();
        conforms(&scene_update_schema(), &u).unwrap();
        let ent = &u["entities"][0];
        assert_eq!(ent["lines"].as_array().unwrap().len(), 1);
        assert!((ent["lines"][0]["points"][1]["x"].as_f64().unwrap() - 0.04).abs() < 1e-12);
        assert_eq!(ent["texts"][0]["text"], "σ_EE right");
        let ended = EePathPlan {
            frame: 9,
            stuck_event: 1,
            paths: vec![],
            ended: Some(EePathEnd::Reached),
        };
        let u = scene_update("k", 0, &Drawable::EePath(ended)).unwrap();
        // the same entity id with nothing in it replaces the drawn paths
        assert_eq!(u["entities"][0]["id"], "k");
        assert!(u["entities"][0]["lines"].as_array().unwrap().is_empty());
    }
}
