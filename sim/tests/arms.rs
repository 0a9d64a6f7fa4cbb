//! The arms' state machine: faults, clearing, command validation, e-stop, determinism.
mod common;
use common::{scenario, Driver};
use dom_proto::scenario::ArmName::{Left, Right};
use dom_proto::Point;
use dom_sim::{ArmCommand, ArmMode, FaultCode, Plant, RejectReason};

const SHEET: &str = r#"
[[obstacles]]
name = "post"
polygon = [[180, 100], [220, 100], [220, 140], [180, 140]]
[object]
kind = "sheet"
origin = [200, 200]
size = [120, 80]
[[object.grasps]]
arm = "left"
at = [0, 0]
[[object.feedback]]
id = "s1"
at = [60, 40]
[[object.feedback]]
id = "s2"
at = [110, 70]
"#;

fn cmd(seq: u64, p: &Plant, v: [f64; 2]) -> ArmCommand {
    ArmCommand {
        seq,
        stamp_ns: p.time_ns(),
        velocity_m_s: v,
    }
}

#[test]
fn collision_fault_stops_the_arm_and_clears() {
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    let mut d = Driver::default();
    // The left EE at (200, 200) drives up (base +y is image up) into the post at y = 140.
    d.run(&mut p, 1.5, |_| vec![(Left, [0.0, 0.1])], |_, _| {});
    let st = p.arm_state(Left);
    assert_eq!(st.mode, ArmMode::Fault(FaultCode::ObstacleCollision));
    assert_eq!(st.velocity_m_s, [0.0, 0.0]);
    assert!(
        st.ee_px.y >= 140.0 + 2.0 - 1e-9,
        "stopped outside the post: {:?}",
        st.ee_px
    );
    assert!(st.ee_px.y < 145.0);
    assert_eq!(p.faults().len(), 1);
    // Commands are refused while faulted.
    let r = p.command(Left, cmd(10_000, &p, [0.0, -0.05]));
    assert!(matches!(r, Err(RejectReason::NotOperational(_))));
    let at = st.ee_px;
    p.step(0.2).unwrap();
    assert_eq!(p.arm_state(Left).ee_px, at);
    // Cleared, it backs off.
    p.clear_fault(Left).unwrap();
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
    d.seq[0] = 20_000;
    d.run(&mut p, 0.5, |_| vec![(Left, [0.0, -0.05])], |_, _| {});
    let st = p.arm_state(Left);
    assert_eq!(st.mode, ArmMode::Operational);
    assert!(st.ee_px.y > at.y + 15.0);
    // The other arm never noticed.
    assert_eq!(p.arm_state(Right).mode, ArmMode::Operational);
}

#[test]
fn timeout_decelerates_to_rest_within_the_accel_limit_and_clears() {
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    let mut d = Driver::default();
    d.run(&mut p, 0.5, |_| vec![(Left, [0.0, -0.05])], |_, _| {});
    assert!((p.arm_state(Left).velocity_m_s[1] + 0.05).abs() < 1e-9);
    // The stream stops. Before the timeout (100 ms) nothing happens...
    p.step(0.09).unwrap();
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
    // ...after it the arm faults and brakes at 1 m/s²: 0.05 m/s → 0 in 50 ms.
    p.step(0.03).unwrap();
    let st = p.arm_state(Left);
    assert_eq!(st.mode, ArmMode::Fault(FaultCode::CommandTimeout));
    assert!(
        st.velocity_m_s[1] < 0.0,
        "still braking: {:?}",
        st.velocity_m_s
    );
    p.step(0.1).unwrap();
    let st = p.arm_state(Left);
    assert_eq!(st.velocity_m_s, [0.0, 0.0]);
    let at = st.ee_px;
    p.step(0.5).unwrap();
    assert_eq!(p.arm_state(Left).ee_px, at);
    p.clear_fault(Left).unwrap();
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
    // A stream that ends with a zero command does not time out.
    d.run(&mut p, 0.2, |_| vec![(Left, [0.0, 0.0])], |_, _| {});
    p.step(1.0).unwrap();
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
}

/// A commanded stop (a zero command) brakes at `STOP_DECEL_M_S2` = 5 m/s², not at the
/// 1 m/s² the arm follows a velocity stream with: from the tasks' typical 0.035 m/s the arm
/// is at rest 7 ms later (to a 1 ms substep), and still moving 5 ms later.
#[test]
fn a_commanded_stop_brakes_at_five_metres_per_second_squared() {
    assert_eq!(dom_sim::arm::STOP_DECEL_M_S2, 5.0);
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    let mut d = Driver::default();
    d.run(&mut p, 0.5, |_| vec![(Left, [0.0, -0.035])], |_, _| {});
    assert!((p.arm_state(Left).velocity_m_s[1] + 0.035).abs() < 1e-9);
    d.send(&mut p, Left, [0.0, 0.0]);
    // 5 ms of braking at 5 m/s²: 0.035 → 0.010 m/s (1 m/s² would leave 0.030)
    p.step(0.005).unwrap();
    let v = p.arm_state(Left).velocity_m_s[1];
    assert!((v + 0.010).abs() < 1e-6, "after 5 ms: {v} m/s");
    // at rest by 7 ms, and it stays there without a fault
    p.step(0.002).unwrap();
    assert_eq!(p.arm_state(Left).velocity_m_s, [0.0, 0.0]);
    p.step(0.5).unwrap();
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
}

#[test]
fn workspace_limit_fault_and_clear() {
    let s = scenario(&format!(
        "{SHEET}\n[[arms]]\nname = \"left\"\nbase_px = [0, 480]\nworkspace_m = [[0.1, 0.1], [0.4, 0.3]]\n"
    ));
    let mut p = Plant::new(&s, 1).unwrap();
    // Left EE at image (200, 200) = base (0.2, 0.28); y max is 0.3 m = image y 180.
    let mut d = Driver::default();
    d.run(&mut p, 1.0, |_| vec![(Left, [0.0, 0.05])], |_, _| {});
    let st = p.arm_state(Left);
    assert_eq!(st.mode, ArmMode::Fault(FaultCode::WorkspaceLimit));
    assert!(
        (st.ee_base_m[1] - 0.3).abs() < 1e-6,
        "stopped on the box: {:?}",
        st.ee_base_m
    );
    p.clear_fault(Left).unwrap();
    d.seq[0] = 1000;
    d.run(&mut p, 0.3, |_| vec![(Left, [0.0, -0.05])], |_, _| {});
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
    assert!(p.arm_state(Left).ee_base_m[1] < 0.29);
}

#[test]
fn too_many_late_commands_fault() {
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    p.step(1.0).unwrap();
    for k in 1..=5 {
        let c = ArmCommand {
            seq: k,
            stamp_ns: p.time_ns() - 200_000_000,
            velocity_m_s: [0.01, 0.0],
        };
        assert!(matches!(p.command(Left, c), Err(RejectReason::Late { .. })));
        p.step(0.01).unwrap();
    }
    let st = p.arm_state(Left);
    assert_eq!(st.mode, ArmMode::Fault(FaultCode::TooManyLateCommands));
    assert_eq!(st.rejects.late, 5);
    assert_eq!(st.velocity_m_s, [0.0, 0.0]);
    p.clear_fault(Left).unwrap();
    assert!(p.command(Left, cmd(6, &p, [0.01, 0.0])).is_ok());
}

#[test]
fn nan_huge_and_stale_commands_are_rejected_and_never_move_the_arm() {
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    let start = p.arm_state(Left).ee_px;
    let sheet_start = p.truth().feedback[0].px;
    let bad = [
        (cmd(1, &p, [f64::NAN, 0.0]), "nan"),
        (cmd(2, &p, [0.0, f64::INFINITY]), "inf"),
        (cmd(3, &p, [1.5, 0.0]), "huge"),
    ];
    for (c, what) in bad {
        let r = p.command(Left, c);
        match what {
            "nan" | "inf" => assert_eq!(r, Err(RejectReason::NotFinite)),
            _ => assert!(matches!(r, Err(RejectReason::TooLarge { .. })), "{r:?}"),
        }
        p.step(0.1).unwrap();
        assert_eq!(p.arm_state(Left).ee_px, start, "{what} moved the arm");
    }
    // A good one, then a replay of its seq and an older one.
    p.command(Left, cmd(10, &p, [0.0, 0.0])).unwrap();
    assert_eq!(
        p.command(Left, cmd(10, &p, [0.05, 0.0])),
        Err(RejectReason::Stale { seq: 10, last: 10 })
    );
    assert!(matches!(
        p.command(Left, cmd(4, &p, [0.05, 0.0])),
        Err(RejectReason::Stale { .. })
    ));
    p.step(0.5).unwrap();
    let st = p.arm_state(Left);
    assert_eq!(st.ee_px, start);
    assert_eq!(st.velocity_m_s, [0.0, 0.0]);
    assert_eq!(st.rejects.not_finite, 2);
    assert_eq!(st.rejects.too_large, 1);
    assert_eq!(st.rejects.stale, 2);
    assert_eq!(st.rejects.total(), 5);
    assert_eq!(st.accepted, 1);
    assert!(p.truth().feedback[0].px.dist(sheet_start) < 1e-6);
    // Just above the speed limit (but under the sanity bound) is accepted and capped.
    p.command(Left, cmd(11, &p, [0.5, 0.0])).unwrap();
    p.step(0.09).unwrap();
    let st = p.arm_state(Left);
    assert!((st.commanded_m_s[0] - 0.1).abs() < 1e-9, "{st:?}");
    // Ramping up at the 1 m/s² limit: 0.09 m/s after 90 ms.
    assert!((st.velocity_m_s[0] - 0.09).abs() < 1e-9, "{st:?}");
}

#[test]
fn estop_stops_both_arms_at_once_and_needs_enable_after_release() {
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    let mut d = Driver::default();
    d.run(
        &mut p,
        0.3,
        |_| vec![(Left, [0.0, -0.03]), (Right, [0.0, 0.03])],
        |_, _| {},
    );
    p.set_estop(true);
    let at: Vec<Point> = p.arm_states().iter().map(|a| a.ee_px).collect();
    assert!(p
        .arm_states()
        .iter()
        .all(|a| a.ee_px != Point::new(200.0, 200.0)));
    for a in p.arm_states() {
        assert_eq!(a.velocity_m_s, [0.0, 0.0]);
        assert!(a.estop);
    }
    assert_eq!(
        p.command(Left, cmd(1000, &p, [0.0, 0.01])),
        Err(RejectReason::EStop)
    );
    p.step(0.5).unwrap();
    let now: Vec<Point> = p.arm_states().iter().map(|a| a.ee_px).collect();
    assert_eq!(at, now);
    assert!(p.enable(Left).is_err());
    p.set_estop(false);
    for a in p.arm_states() {
        assert_eq!(a.mode, ArmMode::Idle);
    }
    assert!(matches!(
        p.command(Left, cmd(1001, &p, [0.0, 0.01])),
        Err(RejectReason::NotOperational(ArmMode::Idle))
    ));
    p.enable(Left).unwrap();
    p.command(Left, cmd(1002, &p, [0.0, 0.01])).unwrap();
    p.step(0.09).unwrap();
    assert!(p.arm_state(Left).ee_px.y < at[0].y);
    assert_eq!(p.arm_state(Right).ee_px, at[1]);
    assert!(p.faults().is_empty(), "{:?}", p.faults());
}

#[test]
fn same_seed_same_run_and_the_camera_is_seeded() {
    let s = scenario(&format!(
        "{SHEET}\n[camera]\nnoise_px = 0.5\ndropout = 0.2\n"
    ));
    let run = |seed| {
        let mut p = Plant::new(&s, seed).unwrap();
        let mut d = Driver::default();
        let mut obs = Vec::new();
        let mut truth = Vec::new();
        d.run(
            &mut p,
            2.0,
            |p| {
                let t = p.time_s();
                vec![
                    (Left, [0.03 * t.cos(), 0.02]),
                    (Right, [0.02, -0.03 * t.sin()]),
                ]
            },
            |p, t| {
                obs.push(p.observe());
                truth.push(t.clone());
            },
        );
        (obs, truth)
    };
    let (o1, t1) = run(5);
    let (o2, t2) = run(5);
    let (o3, t3) = run(6);
    assert_eq!(o1, o2);
    assert_eq!(t1, t2);
    assert_eq!(t1, t3, "the physics does not depend on the seed");
    assert_ne!(o1, o3, "the camera noise does");
    // Frames at 30 Hz, stamped in sim time.
    let last = o1.last().unwrap();
    assert_eq!(last.seq, 60);
    assert_eq!(last.stamp_ns, 2_000_000_000);
    // Noise and dropouts look like what was asked for.
    let (mut n, mut dropped, mut sq) = (0.0, 0.0, 0.0);
    for (o, t) in o1.iter().zip(&t1) {
        if o.stamp_ns != t.stamp_ns {
            continue;
        }
        for (f, g) in o.feedback.iter().zip(&t.feedback) {
            n += 1.0;
            match f.px {
                None => dropped += 1.0,
                Some(p) => sq += (p - g.px).norm_sq(),
            }
        }
    }
    let rate = dropped / n;
    let sd = (sq / (2.0 * (n - dropped))).sqrt();
    assert!((rate - 0.2).abs() < 0.1, "dropout rate {rate}");
    assert!((sd - 0.5).abs() < 0.15, "noise sd {sd}");
}

#[test]
fn bad_plants_and_steps_are_refused() {
    let no_object = scenario("");
    assert!(matches!(
        Plant::new(&no_object, 1),
        Err(dom_sim::SimError::NoObject)
    ));
    let in_post = scenario(&SHEET.replace("origin = [200, 200]", "origin = [190, 110]"));
    assert!(matches!(
        Plant::new(&in_post, 1),
        Err(dom_sim::SimError::ArmInCollision { .. })
    ));
    let mut p = Plant::new(&scenario(SHEET), 1).unwrap();
    for dt in [f64::NAN, -1.0, f64::INFINITY, 1e9] {
        assert!(p.step(dt).is_err());
    }
    assert_eq!(p.time_ns(), 0);
}
