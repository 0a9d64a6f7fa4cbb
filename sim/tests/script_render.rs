//! Scripted runs, the pictures and tables they render, the cable, and wire-ready messages.
mod common;
use common::{scenario, Driver};
use dom_proto::scenario::ArmName::Left;
use dom_proto::Scenario;
use dom_sim::{render, run_script, MovesFile, Observation, Plant, Truth};

fn shipped(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

#[test]
fn squeeze_script_runs_and_renders() {
    let s = Scenario::load(shipped("scenarios/squeeze-sheet.toml")).unwrap();
    let m = MovesFile::load(shipped("moves/squeeze-sheet.toml")).unwrap();
    let run = run_script(&s, &m, 3).unwrap();
    assert!(run.faults.is_empty(), "{:?}", run.faults);
    assert_eq!(run.rejected, 0);
    let last = run.frames.last().unwrap();
    assert!((last.t_s - 8.5).abs() < 0.05);
    for f in &last.truth.feedback {
        assert!(f.px.x > 340.0, "{} not through the gap: {:?}", f.id, f.px);
    }
    assert!(run
        .frames
        .iter()
        .all(|f| f.truth.max_penetration_px <= 0.05));
    let svg = render::frames_svg(&run);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<g transform").count(), render::MAX_PANELS);
    // Two obstacles and one contour per panel.
    assert_eq!(
        svg.matches("fill=\"#9e9e9e\"").count(),
        2 * render::MAX_PANELS
    );
    let csv = render::truth_csv(&run);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), run.frames.len() + 1);
    let cols = lines[0].split(',').count();
    assert!(lines.iter().all(|l| l.split(',').count() == cols));
    assert!(lines[0].starts_with("t_s,tail_top_x,tail_top_y"));
    let dir = std::env::temp_dir().join(format!("dom-sim-render-{}", std::process::id()));
    render::write_run(&run, &dir).unwrap();
    assert!(dir.join("frames.svg").exists() && dir.join("truth.csv").exists());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn cable_wraps_round_a_peg_without_entering_it() {
    let s = scenario(
        r#"
[[obstacles]]
name = "peg"
polygon = [[300, 222], [312, 222], [312, 235], [300, 235]]
[object]
kind = "cable"
origin = [200, 238]
size = [200, 4]
[[object.grasps]]
arm = "left"
at = [0, 2]
[[object.feedback]]
id = "a"
at = [60, 2]
[[object.feedback]]
id = "mid"
at = [106, 2]
[[object.feedback]]
id = "b"
at = [150, 2]
"#,
    );
    let mut p = Plant::new(&s, 1).unwrap();
    assert!(p.is_chain());
    let mut d = Driver::default();
    // Lift the cable's end (image up): the cable is pulled against the peg just above its
    // middle and bends round it.
    let mut worst: f64 = 0.0;
    let mut edge_worst: f64 = 0.0;
    d.run(
        &mut p,
        2.5,
        |_| vec![(Left, [0.0, 0.05])],
        |_, t| {
            worst = worst.max(t.max_penetration_px);
            edge_worst = edge_worst.max(t.max_edge_penetration_px);
        },
    );
    let t = p.truth();
    eprintln!(
        "{:?} pen {worst} edge {edge_worst} bend {:?} arm {:?} strain {}",
        t.feedback,
        t.bend_deg,
        p.arm_state(Left),
        t.max_strain
    );
    assert!(worst <= 0.05, "a particle went {worst} px into the peg");
    assert!(
        edge_worst <= 1.0,
        "a segment went {edge_worst} px into the peg"
    );
    assert!(t.in_contact, "the cable rests on the peg");
    // Hooked on the peg: the far end stays on the right of it, and the cable turns there.
    let (end, tip) = (t.particles[0], *t.particles.last().unwrap());
    assert!(tip.x > 312.0, "tip {tip:?}");
    let at_peg = t.feedback[2].px;
    let (u, w) = (end - at_peg, tip - at_peg);
    let turn = u.cross(w).abs().atan2(u.dot(w)).to_degrees();
    assert!(
        turn < 160.0,
        "the cable turns by only {} degrees at the peg",
        180.0 - turn
    );
    assert!(t.max_strain < 0.05);
    let c = p.observe().contour;
    assert_eq!(c.len(), 2 * p.resolution()[0]);
}

#[test]
fn observation_and_truth_are_plain_serde_messages() {
    let s = Scenario::load(shipped("scenarios/squeeze-sheet.toml")).unwrap();
    let mut p = Plant::new(&s, 9).unwrap();
    p.step(0.1).unwrap();
    let o = p.observe();
    let t = p.truth();
    let o2: Observation = serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
    let t2: Truth = serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
    assert_eq!(o, o2);
    assert_eq!(t, t2);
    let st = serde_json::to_value(p.arm_state(Left)).unwrap();
    assert_eq!(st["mode"], "operational");
    assert_eq!(o.feedback.len(), 4);
    assert_eq!(o.ee.len(), 2);
    assert_eq!(o.seq, 3);
    assert_eq!(o.stamp_ns, 100_000_000);
}
