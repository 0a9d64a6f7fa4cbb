//! The run report's counters (`dom_cli::report::Recorder`, what `dom run`, `dom suite` and
//! `dom monitor` report) fed the plant's own truth while the arms are driven into what the
//! counters count: an end-effector into an obstacle, the object onto one. Every e2e and
//! suite test asserts `ee_obstacle_contacts == 0`; these tests show the counter counts.
use dom_cli::report::{Recorder, RunReport};
use dom_proto::scenario::ArmName;
use dom_proto::scenario::ControllerKind;
use dom_proto::Scenario;
use dom_sim::{ArmCommand, ArmMode, FaultCode, Plant};

/// Control rate of the scripted commands, Hz.
const RATE_HZ: f64 = 25.0;

fn single_point() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sim/scenarios/single-point.toml"
    );
    Scenario::load(std::path::Path::new(path)).expect("single-point.toml loads")
}

/// Drives `arm` at `v` (base frame, m/s) for `seconds`, feeding every frame's truth to a
/// recorder; returns the plant and the report.
fn drive(s: &Scenario, arm: ArmName, v: [f64; 2], seconds: f64) -> (Plant, RunReport) {
    drive_arms(s, &[(arm, v)], seconds)
}

/// Drives each `(arm, v)` (base frames, m/s) for `seconds`, feeding every frame's truth to a
/// recorder; returns the plant and the report.
fn drive_arms(s: &Scenario, arms: &[(ArmName, [f64; 2])], seconds: f64) -> (Plant, RunReport) {
    let mut p = Plant::new(s, 1).expect("plant");
    let mut rec = Recorder::new(s, ControllerKind::Pathset, 1).expect("recorder");
    rec.on_truth(&p.truth());
    let n = (seconds * RATE_HZ).round() as u64;
    for k in 1..=n {
        for &(arm, v) in arms {
            let c = ArmCommand {
                seq: k,
                stamp_ns: p.time_ns(),
                velocity_m_s: v,
            };
            // a faulted arm refuses commands: that is part of what is tested
            let _ = p.command(arm, c);
        }
        p.step(1.0 / RATE_HZ).expect("step");
        rec.on_truth(&p.truth());
    }
    (p, rec.finish(None, &[]))
}

/// single-point: the right arm holds the sheet at (200, 230); E1's left face is x = 300.
/// Driven at +x (image right), its end-effector disc (radius 2 px) reaches E1: the arm
/// faults with `ObstacleCollision` as a Flexiv arm stops on a collision, and the report
/// counts one contact at the clearance where it stopped.
#[test]
fn an_end_effector_driven_into_an_obstacle_faults_the_arm_and_is_counted_once() {
    let s = single_point();
    let r_px = s.arm(ArmName::Right).ee_radius_px;
    let (p, report) = drive(&s, ArmName::Right, [0.05, 0.0], 4.0);
    let st = p.arm_state(ArmName::Right);
    assert_eq!(st.mode, ArmMode::Fault(FaultCode::ObstacleCollision));
    assert_eq!(st.velocity_m_s, [0.0, 0.0]);
    assert!(
        (300.0 - r_px - 1.0..=300.0 - r_px).contains(&st.ee_px.x),
        "stopped just short of E1's face: {:?}",
        st.ee_px
    );
    assert_eq!(p.faults().len(), 1, "{:?}", p.faults());
    assert_eq!(report.ee_obstacle_contacts, 1, "one rising edge");
    let clearance = 300.0 - st.ee_px.x;
    assert!(
        (report.min_ee_obstacle_px - clearance).abs() < 1e-6,
        "min_ee_obstacle_px {} is the clearance where the arm stopped, {clearance}",
        report.min_ee_obstacle_px
    );
    // the faulted arm stays where it stopped: still one contact, not one per frame
    assert!(report.min_ee_obstacle_px > r_px);
}

/// The same arm driven away from E1 (image left) never touches anything: no contact, and
/// `min_ee_obstacle_px` is the clearance at the start (E1's face 100 px away).
#[test]
fn an_end_effector_moving_away_from_obstacles_is_not_counted() {
    let s = single_point();
    let (p, report) = drive(&s, ArmName::Right, [-0.02, 0.0], 2.0);
    assert_eq!(p.arm_state(ArmName::Right).mode, ArmMode::Operational);
    assert_eq!(report.ee_obstacle_contacts, 0);
    assert!(
        (report.min_ee_obstacle_px - 100.0).abs() < 1e-6,
        "{}",
        report.min_ee_obstacle_px
    );
}

/// single-point with a low block T under the sheet next to its grasp, 5 px below its bottom
/// edge (y = 280): dragged down the image, the sheet runs onto T while the end-effector, at
/// the sheet's right edge (x = 200), passes 15 px clear of it.
fn sheet_above_a_block() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sim/scenarios/single-point.toml"
    );
    let text = std::fs::read_to_string(path).expect("single-point.toml reads");
    let block = "[[obstacles]]\nname = \"T\"\npolygon = [[150, 285], [185, 285], [185, 300], [150, 300]]\n\n[object]";
    let edited = text.replacen("[object]", block, 1);
    assert_ne!(edited, text, "the [object] table was found");
    Scenario::from_toml_str(&edited).expect("the edited scenario loads")
}

/// The sheet dragged onto T: the object touches it (d(O,E) within the plant's contact
/// tolerance, counted in do_obstacle_contact_s) while the end-effector stays clear; dragged
/// the other way, away from T, no contact time is counted.
#[test]
fn an_object_dragged_onto_an_obstacle_is_counted_as_contact_time() {
    let s = sheet_above_a_block();
    let (p, report) = drive(&s, ArmName::Right, DOWN, 2.0);
    assert_eq!(p.arm_state(ArmName::Right).mode, ArmMode::Operational);
    assert_eq!(report.ee_obstacle_contacts, 0);
    assert!(
        report.min_ee_obstacle_px > 10.0,
        "{}",
        report.min_ee_obstacle_px
    );
    assert!(
        report.min_do_obstacle_px < 1.0,
        "{}",
        report.min_do_obstacle_px
    );
    // the sheet runs onto T and then slides round it: in contact for at least one frame,
    // never for longer than the drive
    assert!(
        (1.0 / RATE_HZ - 1e-9..=2.0).contains(&report.do_obstacle_contact_s),
        "contact time {} s",
        report.do_obstacle_contact_s
    );
    let (_, away) = drive(&s, ArmName::Right, [-DOWN[0], -DOWN[1]], 2.0);
    assert_eq!(away.do_obstacle_contact_s, 0.0);
    assert!(
        away.min_do_obstacle_px >= 4.0,
        "{}",
        away.min_do_obstacle_px
    );
}

/// The right arm's base-frame velocity that moves its end-effector down the image, m/s.
const DOWN: [f64; 2] = [0.0, -0.03];

/// Two arms pulling the narrow-passage sheet apart stretch it up to the plant's pull limit
/// (where the arms give), and max_strain reports it; held still, the sheet is not strained.
#[test]
fn a_sheet_pulled_apart_is_reported_strained() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sim/scenarios/narrow-passage.toml"
    );
    let s = Scenario::load(std::path::Path::new(path)).expect("narrow-passage.toml loads");
    let obj = s.object.as_ref().expect("an object");
    let limit = obj.material.pull_limit(obj.kind);
    let both = |l: [f64; 2], r: [f64; 2]| {
        drive_arms(&s, &[(ArmName::Left, l), (ArmName::Right, r)], 2.0).1
    };
    let pulled = both([0.0, -0.03], [0.0, 0.03]);
    let still = both([0.0, 0.0], [0.0, 0.0]);
    assert!(
        pulled.max_strain >= 0.5 * limit,
        "pulled apart: max strain {} against the pull limit {limit}",
        pulled.max_strain
    );
    assert!(
        still.max_strain < 0.25 * limit,
        "held still: max strain {}",
        still.max_strain
    );
}

/// Runs `dom run` (the binary, lockstep, no recording) on `scenario` with `controller` and
/// returns its report.json.
fn dom_run(
    scenario: &std::path::Path,
    controller: &str,
    out: &std::path::Path,
) -> serde_json::Value {
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_dom"))
        .args(["run", "--clock", "lockstep", "--quiet", "--no-record"])
        .args(["--controller", controller, "--out"])
        .arg(out)
        .arg(scenario)
        .status()
        .expect("dom run starts");
    // a failed task exits non-zero; the report is written either way
    assert!(st.code().is_some(), "dom run was killed: {st:?}");
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json");
    serde_json::from_str(&text).expect("report.json is JSON")
}

/// Through `dom run`'s own report: on the generated task sheet-detour seed 19 the baseline
/// controller (eq. 34, c₂ guarded in regulation and actuation) drags the sheet's grasp onto
/// obstacle l1 and holds it there: the object pulls the arm at its pull limit, and the arm
/// gives along the pull, which neither guard foresees. Its end-effector stops 0.05 px outside
/// its disc, within the contact slack: report.json counts one contact (one rising edge,
/// though it stays there for 48 s) and `min_ee_obstacle_px` is at most, and within 0.01 px
/// of, the lowest clearance of the run's series (a sample of its frames). The path set on the same task keeps its end-effector clear: no contact.
#[test]
fn dom_run_counts_an_end_effector_contact_in_its_report() {
    let dir = std::env::temp_dir().join(format!("dom-ee-contact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("sheet-detour-s19.toml");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_dom"))
        .args([
            "gen",
            "task",
            "--family",
            "sheet-detour",
            "--seed",
            "19",
            "--out",
        ])
        .arg(&scenario)
        .status()
        .unwrap();
    assert!(st.success());
    let r_px = Scenario::load(&scenario)
        .unwrap()
        .arm(ArmName::Left)
        .ee_radius_px;
    let slack = dom_sim::EE_CONTACT_SLACK_PX;
    let series_min = |r: &serde_json::Value| {
        r["series"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["ee_obstacle_px"].as_f64().unwrap())
            .fold(f64::INFINITY, f64::min)
    };

    let base = dom_run(&scenario, "baseline", &dir.join("baseline"));
    let min = base["min_ee_obstacle_px"].as_f64().unwrap();
    eprintln!(
        "baseline: min_ee_obstacle_px {min}, series min {}",
        series_min(&base)
    );
    assert_eq!(base["ee_obstacle_contacts"], 1, "{}", base["message"]);
    assert!((r_px..=r_px + slack).contains(&min), "{min}");
    // the minimum is over every frame, the series a sample of them
    assert!(min <= series_min(&base) && series_min(&base) - min < 0.01);

    let path_set = dom_run(&scenario, "pathset", &dir.join("pathset"));
    let min = path_set["min_ee_obstacle_px"].as_f64().unwrap();
    eprintln!("path set: min_ee_obstacle_px {min}");
    assert_eq!(path_set["ee_obstacle_contacts"], 0);
    assert!(min > r_px + slack, "{min}");
    std::fs::remove_dir_all(&dir).ok();
}
