use super::*;
use dom_proto::msg::plant::FaultCode;
use dom_proto::msg::ArmVelocity;
use proptest::prelude::*;

const MS: u64 = 1_000_000;
/// 25 Hz.
const PERIOD: u64 = 40 * MS;

/// A 640 × 480 scene with one obstacle E1 = [300, 340] × [0, 200]; px_per_m 1000; the right
/// arm's base is rotated by 90°; limits as given.
fn scenario(max_speed: f64, max_accel: f64) -> Scenario {
    let toml = format!(
        r#"
name = "actuation-test"
[workspace]
width = 640
height = 480
px_per_m = 1000
[[obstacles]]
name = "E1"
polygon = [[300, 0], [340, 0], [340, 200], [300, 200]]
[constraints]
ee_obstacle_px = 10
[control]
rate_hz = 25
[[arms]]
name = "left"
base_px = [0, 480]
max_speed_m_s = {max_speed}
max_accel_m_s2 = {max_accel}
[[arms]]
name = "right"
base_px = [640, 480]
yaw_deg = 90
max_speed_m_s = {max_speed}
max_accel_m_s2 = {max_accel}
"#
    );
    Scenario::from_toml_str(&toml).expect("test scenario is valid")
}

fn cmd(arms: &[(ArmName, Point)], hold: bool) -> VelocityCommand {
    VelocityCommand {
        arms: arms
            .iter()
            .map(|&(arm, vel_px_s)| ArmVelocity { arm, vel_px_s })
            .collect(),
        hold,
        source_seq: 0,
    }
}

fn operational(ee: Point) -> ArmView {
    ArmView {
        mode: ArmReadiness::Operational,
        ee_px: ee,
    }
}

fn both(s: &Scenario) -> Actuator {
    Actuator::new(s, &[ArmName::Left, ArmName::Right]).unwrap()
}

fn vel(out: &TickOutput, arm: ArmName) -> Option<[f64; 2]> {
    out.commands
        .iter()
        .find(|c| c.arm == arm)
        .map(|c| c.vel_m_s)
}

fn close(a: [f64; 2], b: [f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
}

const FREE: Point = Point::new(100.0, 300.0);

/// The left arm at 50 px/s along image x (0.05 m/s at px_per_m 1000), no hold.
fn go_left() -> VelocityCommand {
    cmd(&[(ArmName::Left, Point::new(50.0, 0.0))], false)
}

/// The left arm alone, operational at [`FREE`], running `go` (accepted at 0 ns).
fn left_running(s: &Scenario, go: &VelocityCommand) -> Actuator {
    let mut a = Actuator::new(s, &[ArmName::Left]).unwrap();
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_command(0, 1, 0, go).unwrap();
    a
}

#[test]
fn construction_errors() {
    let s = scenario(1.0, 10.0);
    assert_eq!(Actuator::new(&s, &[]).unwrap_err(), ActuationError::NoArms);
    assert_eq!(
        Actuator::new(&s, &[ArmName::Left, ArmName::Left]).unwrap_err(),
        ActuationError::DuplicateArm("left")
    );
    let mut bad = s.clone();
    bad.control.rate_hz = 0.0;
    assert!(matches!(
        Actuator::new(&bad, &[ArmName::Left]),
        Err(ActuationError::Invalid { .. })
    ));
}

#[test]
fn calibration_round_trip_for_a_rotated_base() {
    let s = scenario(1.0, 1000.0);
    let mut a = both(&s);
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_arm_state(0, ArmName::Right, &operational(Point::new(500.0, 350.0)))
        .unwrap();
    // image x (right) = base y for yaw 90°; image y (down) = base x.
    a.on_command(
        0,
        1,
        0,
        &cmd(
            &[
                (ArmName::Left, Point::new(100.0, 0.0)),
                (ArmName::Right, Point::new(100.0, 0.0)),
            ],
            false,
        ),
    )
    .unwrap();
    let out = a.tick(0);
    // yaw 0: base x = image x, base y = image up
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.1, 0.0]));
    assert!(close(vel(&out, ArmName::Right).unwrap(), [0.0, 0.1]));
    a.on_command(
        PERIOD,
        2,
        PERIOD,
        &cmd(
            &[
                (ArmName::Left, Point::new(0.0, -50.0)),
                (ArmName::Right, Point::new(0.0, 50.0)),
            ],
            false,
        ),
    )
    .unwrap();
    let out = a.tick(PERIOD);
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.0, 0.05]));
    let vr = vel(&out, ArmName::Right).unwrap();
    assert!(close(vr, [0.05, 0.0]));
    // back to the image through the calibration
    let back = s.arm(ArmName::Right).base_vec_to_image(vr, 1000.0);
    assert!((back - Point::new(0.0, 50.0)).norm() < 1e-9);
}

#[test]
fn speed_and_acceleration_limits() {
    let s = scenario(0.1, 1.0); // 0.1 m/s, 1 m/s² → 0.04 m/s per 40 ms tick
    let mut a = Actuator::new(&s, &[ArmName::Left]).unwrap();
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    let mut expected = [0.04, 0.08, 0.1, 0.1];
    for (k, e) in expected.iter_mut().enumerate() {
        let t = k as u64 * PERIOD;
        a.on_arm_state(t, ArmName::Left, &operational(FREE))
            .unwrap();
        // 500 px/s = 0.5 m/s, diagonal
        let v = Point::new(300.0, -400.0);
        a.on_command(t, k as u64 + 1, t, &cmd(&[(ArmName::Left, v)], false))
            .unwrap();
        let out = a.tick(t);
        let c = vel(&out, ArmName::Left).unwrap();
        assert!((norm2(c) - *e).abs() < 1e-12, "tick {k}: {c:?}");
        // direction preserved: image (3, −4) → base (3, 4)/5
        assert!((c[0] / norm2(c) - 0.6).abs() < 1e-12 && (c[1] / norm2(c) - 0.8).abs() < 1e-12);
        assert!(out.status.arms[0].limited);
    }
    // slowing down is limited too: asking for zero velocity (not a hold) from 0.1 m/s
    let t = 4 * PERIOD;
    a.on_arm_state(t, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_command(t, 10, t, &cmd(&[(ArmName::Left, Point::ZERO)], false))
        .unwrap();
    let c = vel(&a.tick(t), ArmName::Left).unwrap();
    assert!((norm2(c) - 0.06).abs() < 1e-12);
}

/// The velocity of `out` for `arm` back in the image, px/s.
fn image_vel(s: &Scenario, out: &TickOutput, arm: ArmName) -> Point {
    s.arm(arm)
        .base_vec_to_image(vel(out, arm).unwrap(), s.workspace.px_per_m)
}

#[test]
fn c2_guard_stops_approach_allows_retreat_and_sliding() {
    let s = scenario(1.0, 1000.0);
    let mut a = Actuator::new(&s, &[ArmName::Left]).unwrap();
    let mut seq = 0;
    let mut run = |a: &mut Actuator, ee: Point, v: Point| -> (Point, bool) {
        seq += 1;
        let t = seq * PERIOD;
        a.on_arm_state(t, ArmName::Left, &operational(ee)).unwrap();
        a.on_command(t, seq, t, &cmd(&[(ArmName::Left, v)], false))
            .unwrap();
        let out = a.tick(t);
        (
            image_vel(&s, &out, ArmName::Left),
            out.status.arms[0].guard_active,
        )
    };
    // 5 px from E1's left face (x = 300), within the 10 px threshold
    let near = Point::new(295.0, 100.0);
    let (v, g) = run(&mut a, near, Point::new(100.0, 0.0));
    assert!(g && v.norm() < 1e-9, "approach stopped: {v:?}");
    let (v, g) = run(&mut a, near, Point::new(-50.0, 0.0));
    assert!(
        !g && (v - Point::new(-50.0, 0.0)).norm() < 1e-9,
        "retreat: {v:?}"
    );
    let (v, g) = run(&mut a, near, Point::new(0.0, 60.0));
    assert!(
        !g && (v - Point::new(0.0, 60.0)).norm() < 1e-9,
        "slide: {v:?}"
    );
    let (v, g) = run(&mut a, near, Point::new(80.0, 60.0));
    assert!(
        g && (v - Point::new(0.0, 60.0)).norm() < 1e-9,
        "approach removed: {v:?}"
    );
    // 12 px away: approach allowed only up to the threshold within one period:
    // (12 − 10) px / 0.04 s = 50 px/s
    let (v, g) = run(&mut a, Point::new(288.0, 100.0), Point::new(200.0, 0.0));
    assert!(g && (v.x - 50.0).abs() < 1e-9 && v.y.abs() < 1e-9, "{v:?}");
    // far away: untouched
    let (v, g) = run(&mut a, Point::new(200.0, 100.0), Point::new(200.0, 0.0));
    assert!(!g && (v - Point::new(200.0, 0.0)).norm() < 1e-9);
    // below the corner (300, 200) of E1, moving diagonally into it
    let (v, _) = run(&mut a, Point::new(295.0, 205.0), Point::new(100.0, -100.0));
    let after = Point::new(295.0, 205.0) + v * 0.04;
    assert!(s.scene().clearance(after).0 >= Point::new(5.0, 5.0).norm() - 1e-9);
    // the image border is an obstacle too: 4 px from the left edge
    let (v, g) = run(&mut a, Point::new(4.0, 300.0), Point::new(-100.0, 0.0));
    assert!(g && v.norm() < 1e-9);
}

#[test]
fn watchdog_trips_after_two_periods_and_counts() {
    let s = scenario(1.0, 1000.0);
    let go = go_left();
    let mut a = left_running(&s, &go);
    for t in [0, PERIOD, 2 * PERIOD] {
        a.on_arm_state(t, ArmName::Left, &operational(FREE))
            .unwrap();
        let out = a.tick(t);
        assert!(
            close(vel(&out, ArmName::Left).unwrap(), [0.05, 0.0]),
            "t = {t}"
        );
        assert!(!out.status.arms[0].watchdog_tripped);
    }
    let t = 2 * PERIOD + MS;
    a.on_arm_state(t, ArmName::Left, &operational(FREE))
        .unwrap();
    let out = a.tick(t);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.arms[0].watchdog_tripped);
    assert_eq!(out.status.watchdog_trips, 1);
    // stays tripped, counted once
    let out = a.tick(3 * PERIOD);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert_eq!(out.status.watchdog_trips, 1);
    // a fresh command clears it; expiring again counts again
    let t = 3 * PERIOD;
    a.on_command(t, 2, t, &go).unwrap();
    let out = a.tick(t + MS); // (a tick at the same instant has dt = 0: no acceleration)
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.05, 0.0]));
    assert!(!out.status.arms[0].watchdog_tripped);
    let out = a.tick(6 * PERIOD);
    assert_eq!(out.status.watchdog_trips, 2);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
}

/// Lockstep: a tick's commands hold for the period after it, so with a horizon of one period
/// the watchdog trips at the frame two periods after the command (the command would run out
/// within the period), not one frame later.
#[test]
fn a_tick_with_a_horizon_trips_when_the_command_runs_out_within_it() {
    let s = scenario(1.0, 1000.0);
    let go = go_left();
    let mut a = left_running(&s, &go);
    let out = a.tick_for(0, PERIOD);
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.05, 0.0]));
    let out = a.tick_for(PERIOD, PERIOD);
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.05, 0.0]));
    assert_eq!(out.status.watchdog_trips, 0);
    // at two periods the command would run out 1 ns later: zero for the coming period
    let out = a.tick_for(2 * PERIOD, PERIOD);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.arms[0].watchdog_tripped);
    assert_eq!(out.status.watchdog_trips, 1);
    // without a horizon (realtime) the same instant does not trip it
    let mut b = left_running(&s, &go);
    assert_eq!(b.tick(2 * PERIOD).status.watchdog_trips, 0);
}

/// A preview changes nothing; committing it is the tick; a trip whose command was replaced
/// in between (a fresh command came) is not counted.
#[test]
fn preview_then_commit_is_a_tick() {
    let s = scenario(1.0, 1.0); // 1 m/s²: 0.04 m/s per period
    let go = go_left();
    let start = || {
        let mut a = left_running(&s, &go);
        a.tick(0);
        a
    };
    let mut a = start();
    let mut b = start();
    let (p1, e) = a.preview(PERIOD, 0);
    let (p2, _) = a.preview(PERIOD, 0);
    assert_eq!(p1, p2, "a preview does not change the actuator");
    a.commit(&e);
    let t = b.tick(PERIOD);
    assert_eq!(p1, t);
    assert_eq!(
        a.tick(2 * PERIOD),
        b.tick(2 * PERIOD),
        "the same state after"
    );

    // a provisional trip, then a fresh command before it is committed: not counted, and the
    // fresh command runs
    let mut a = start();
    let (out, e) = a.preview(2 * PERIOD, PERIOD);
    assert!(e.trips() && out.status.watchdog_trips == 1);
    a.on_command(2 * PERIOD, 2, 2 * PERIOD, &go).unwrap();
    a.commit(&e);
    let out = a.tick(3 * PERIOD);
    assert_eq!(out.status.watchdog_trips, 0);
    assert!(!out.status.arms[0].watchdog_tripped);
    assert!(vel(&out, ArmName::Left).unwrap()[0] > 0.0);
    // committed with its command still running: counted once, the arm at zero after
    let mut a = start();
    let (_, e) = a.preview(2 * PERIOD, PERIOD);
    a.commit(&e);
    a.commit(&e);
    let out = a.tick(3 * PERIOD);
    assert_eq!(out.status.watchdog_trips, 1);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
}

#[test]
fn watchdog_deadline_is_the_first_instant_a_tick_trips_it() {
    let s = scenario(1.0, 1000.0);
    let mut a = Actuator::new(&s, &[ArmName::Left]).unwrap();
    assert_eq!(
        a.watchdog_deadline_ns(),
        None,
        "nothing runs: nothing to expire"
    );
    let go = go_left();
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    let t0 = 7 * MS;
    a.on_command(t0, 1, t0, &go).unwrap();
    let deadline = a.watchdog_deadline_ns().unwrap();
    assert_eq!(deadline, t0 + 2 * PERIOD + 1);
    // a refused command does not move the deadline
    assert!(a.on_command(t0 + MS, 1, t0 + MS, &go).is_err());
    assert_eq!(a.watchdog_deadline_ns(), Some(deadline));
    a.on_arm_state(deadline - 1, ArmName::Left, &operational(FREE))
        .unwrap();
    let out = a.tick(deadline - 1);
    assert!(
        !out.status.arms[0].watchdog_tripped,
        "one ns before: still running"
    );
    assert!(close(vel(&out, ArmName::Left).unwrap(), [0.05, 0.0]));
    let out = a.tick(deadline);
    assert!(
        out.status.arms[0].watchdog_tripped,
        "at the deadline: tripped"
    );
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert_eq!(
        a.watchdog_deadline_ns(),
        None,
        "expired: no further deadline"
    );
    // a fresh command arms a new deadline from its arrival
    let t1 = deadline + PERIOD;
    a.on_command(t1, 2, t1, &go).unwrap();
    assert_eq!(a.watchdog_deadline_ns(), Some(t1 + 2 * PERIOD + 1));
}

#[test]
fn a_lost_command_source_stops_at_once_and_a_fresh_command_runs_again() {
    let s = scenario(1.0, 1000.0);
    let mut a = both(&s);
    let go = cmd(
        &[
            (ArmName::Left, Point::new(50.0, 0.0)),
            (ArmName::Right, Point::new(0.0, 50.0)),
        ],
        false,
    );
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_arm_state(0, ArmName::Right, &operational(Point::new(500.0, 350.0)))
        .unwrap();
    assert!(!a.source_lost(), "nothing ran: nothing to stop");
    a.on_command(0, 1, 0, &go).unwrap();
    let out = a.tick(MS);
    assert!(vel(&out, ArmName::Left).is_some_and(|v| norm2(v) > 0.0));
    assert!(vel(&out, ArmName::Right).is_some_and(|v| norm2(v) > 0.0));
    // well inside the watchdog's two periods, the source goes away
    assert!(a.source_lost());
    assert_eq!(a.watchdog_deadline_ns(), None);
    let out = a.tick(2 * MS);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert_eq!(vel(&out, ArmName::Right), Some([0.0, 0.0]));
    assert!(out.status.arms.iter().all(|a| a.watchdog_tripped));
    assert_eq!(
        (out.status.watchdog_trips, out.status.source_losses),
        (1, 1)
    );
    // a second withdrawal with nothing running changes nothing
    assert!(!a.source_lost());
    assert_eq!(a.tick(3 * MS).status.source_losses, 1);
    // the source is back: its first command runs (a restarted publisher's seq is higher)
    let t = 4 * MS;
    a.on_command(t, 1_000, t, &go).unwrap();
    let out = a.tick(t + MS);
    assert!(!out.status.arms[0].watchdog_tripped);
    assert!(vel(&out, ArmName::Left).is_some_and(|v| norm2(v) > 0.0));
    assert_eq!(out.status.watchdog_trips, 1);
}

/// A command the lost source made before it went (stamped at or before the loss), still
/// queued behind the token's withdrawal, is refused: it does not start the arms again. A
/// command stamped after the loss (a restarted source's) runs.
#[test]
fn a_command_made_before_the_source_was_lost_is_refused() {
    let s = scenario(1.0, 1000.0);
    let go = go_left();
    let mut a = left_running(&s, &go);
    let t = 10 * MS;
    assert!(a.source_lost_at(t));
    assert_eq!(vel(&a.tick(t), ArmName::Left), Some([0.0, 0.0]));
    // the gone source's last command, stamped before the loss, arrives after it
    assert_eq!(
        a.on_command(t + MS, 500, t - MS, &go),
        Err(Reject::BeforeSourceLoss {
            stamp_ns: t - MS,
            lost_ns: t
        })
    );
    assert_eq!(vel(&a.tick(t + 2 * MS), ArmName::Left), Some([0.0, 0.0]));
    // a restarted source's command for a later frame runs
    a.on_command(t + 3 * MS, 1_000, t + 3 * MS, &go).unwrap();
    let v = vel(&a.tick(t + 4 * MS), ArmName::Left).expect("a command");
    assert!(norm2(v) > 0.0, "{v:?}");
}

#[test]
fn bad_commands_are_rejected_and_change_nothing() {
    let s = scenario(1.0, 1000.0);
    let mut a = Actuator::new(&s, &[ArmName::Left]).unwrap();
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    let good = go_left();
    a.on_command(0, 10, 0, &good).unwrap();
    let reference = a.tick(0);
    let t = PERIOD;
    let stop = cmd(&[(ArmName::Left, Point::new(-80.0, 0.0))], false);
    // repeated and older seq
    assert!(matches!(
        a.on_command(t, 10, t, &stop),
        Err(Reject::StaleSeq { seq: 10, last: 10 })
    ));
    assert!(matches!(
        a.on_command(t, 9, t, &stop),
        Err(Reject::StaleSeq { .. })
    ));
    // stamped 2 ms in the future
    assert!(matches!(
        a.on_command(t, 11, t + 2 * MS, &stop),
        Err(Reject::FromFuture { .. })
    ));
    // 120 ms old (max 2 periods = 80 ms)
    let old = a.on_command(3 * PERIOD, 11, 0, &stop).unwrap_err();
    assert!(matches!(old, Reject::TooOld { .. }));
    let nan = cmd(&[(ArmName::Left, Point::new(f64::NAN, 0.0))], false);
    assert!(matches!(
        a.on_command(t, 11, t, &nan),
        Err(Reject::NonFinite { arm: "left" })
    ));
    let inf = cmd(&[(ArmName::Left, Point::new(0.0, f64::INFINITY))], false);
    assert!(matches!(
        a.on_command(t, 11, t, &inf),
        Err(Reject::NonFinite { .. })
    ));
    let absurd = cmd(
        &[(ArmName::Left, Point::new(2.0 * ABSURD_SPEED_PX_S, 0.0))],
        false,
    );
    assert!(matches!(
        a.on_command(t, 11, t, &absurd),
        Err(Reject::Absurd { .. })
    ));
    let unknown = cmd(
        &[
            (ArmName::Left, Point::new(-80.0, 0.0)),
            (ArmName::Right, Point::ZERO),
        ],
        false,
    );
    assert!(matches!(
        a.on_command(t, 11, t, &unknown),
        Err(Reject::UnknownArm { arm: "right" })
    ));
    let twice = cmd(
        &[(ArmName::Left, Point::ZERO), (ArmName::Left, Point::ZERO)],
        true,
    );
    assert!(matches!(
        a.on_command(t, 11, t, &twice),
        Err(Reject::DuplicateArm { .. })
    ));
    // nothing changed: the first command still runs …
    a.on_arm_state(t, ArmName::Left, &operational(FREE))
        .unwrap();
    let out = a.tick(t);
    assert_eq!(out.commands, reference.commands);
    let r = &out.status.rejected;
    assert_eq!(
        (
            r.stale_seq,
            r.from_future,
            r.too_old,
            r.non_finite,
            r.absurd
        ),
        (2, 1, 1, 2, 1)
    );
    assert_eq!((r.unknown_arm, r.duplicate_arm, r.total()), (1, 1, 9));
    assert_eq!(out.status.accepted, 1);
    // … and still expires under the watchdog
    let out = a.tick(2 * PERIOD + MS);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert_eq!(out.status.watchdog_trips, 1);
    // seq 11 was never consumed by a refused command: it is still acceptable
    let t = 3 * PERIOD;
    a.on_command(t, 11, t - PERIOD, &stop).unwrap();
}

#[test]
fn fault_or_estop_hold_every_arm_and_request_a_pause() {
    let s = scenario(1.0, 1000.0);
    let mut a = both(&s);
    let go = cmd(
        &[
            (ArmName::Left, Point::new(50.0, 0.0)),
            (ArmName::Right, Point::new(0.0, 50.0)),
        ],
        false,
    );
    let right_ee = Point::new(500.0, 350.0);
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_arm_state(0, ArmName::Right, &operational(right_ee))
        .unwrap();
    a.on_command(0, 1, 0, &go).unwrap();
    let out = a.tick(0);
    assert!(out.commands.iter().all(|c| norm2(c.vel_m_s) > 0.0));
    assert!(!out.status.pause_requested);
    // the left arm faults: both arms get zero, pause requested
    let fault = ArmView {
        mode: ArmReadiness::Fault(FaultCode::ObstacleCollision),
        ee_px: FREE,
    };
    a.on_arm_state(PERIOD, ArmName::Left, &fault).unwrap();
    a.on_command(PERIOD, 2, PERIOD, &go).unwrap();
    let out = a.tick(PERIOD);
    assert_eq!(out.commands.len(), 2);
    assert!(out.commands.iter().all(|c| c.vel_m_s == [0.0, 0.0]));
    assert!(out.status.pause_requested && a.pause_requested());
    // the right arm is e-stopped too: it gets no command at all
    let estop = ArmView {
        mode: ArmReadiness::Estop,
        ee_px: right_ee,
    };
    a.on_arm_state(2 * PERIOD, ArmName::Right, &estop).unwrap();
    let out = a.tick(2 * PERIOD);
    assert_eq!(vel(&out, ArmName::Right), None);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.pause_requested);
    // both recover: no pause, but still zero until a new command arrives
    let t = 3 * PERIOD;
    a.on_arm_state(t, ArmName::Left, &operational(FREE))
        .unwrap();
    a.on_arm_state(t, ArmName::Right, &operational(right_ee))
        .unwrap();
    let out = a.tick(t);
    assert!(!out.status.pause_requested);
    assert!(out.commands.iter().all(|c| c.vel_m_s == [0.0, 0.0]));
    a.on_command(t, 3, t, &go).unwrap();
    let out = a.tick(t + MS);
    assert!(out.commands.iter().all(|c| norm2(c.vel_m_s) > 0.0));
}

#[test]
fn hold_idle_and_unknown_state_give_zero() {
    let s = scenario(1.0, 1000.0);
    let mut a = Actuator::new(&s, &[ArmName::Left]).unwrap();
    let go = go_left();
    // no arm state yet
    a.on_command(0, 1, 0, &go).unwrap();
    let out = a.tick(0);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.arms[0].state_stale);
    // hold
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    let mut h = go.clone();
    h.hold = true;
    a.on_command(0, 2, 0, &h).unwrap();
    let out = a.tick(0);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.hold);
    // idle
    let idle = ArmView {
        mode: ArmReadiness::Idle,
        ee_px: FREE,
    };
    a.on_arm_state(0, ArmName::Left, &idle).unwrap();
    a.on_command(0, 3, 0, &go).unwrap();
    assert_eq!(vel(&a.tick(0), ArmName::Left), Some([0.0, 0.0]));
    // a stale arm state (older than 4 periods) → zero
    a.on_arm_state(0, ArmName::Left, &operational(FREE))
        .unwrap();
    let t = 5 * PERIOD;
    a.on_command(t, 4, t, &go).unwrap();
    let out = a.tick(t);
    assert_eq!(vel(&out, ArmName::Left), Some([0.0, 0.0]));
    assert!(out.status.arms[0].state_stale);
    // bad states are refused and counted
    assert!(a
        .on_arm_state(t, ArmName::Left, &operational(Point::new(f64::NAN, 0.0)))
        .is_err());
    assert_eq!(a.tick(t).status.bad_arm_states, 1);
}

#[derive(Clone, Debug)]
enum Event {
    Command {
        seq_step: u64,
        lag_ms: u64,
        vx: f64,
        vy: f64,
        hold: bool,
    },
    State {
        x: f64,
        y: f64,
        mode: u8,
    },
    Tick {
        dt_ms: u64,
    },
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        (
            0u64..3,
            0u64..120,
            -3000.0..3000.0f64,
            -3000.0..3000.0f64,
            proptest::bool::weighted(0.1)
        )
            .prop_map(|(seq_step, lag_ms, vx, vy, hold)| Event::Command {
                seq_step,
                lag_ms,
                vx,
                vy,
                hold
            }),
        (-20.0..660.0f64, -20.0..500.0f64, 0u8..10).prop_map(|(x, y, mode)| Event::State {
            x,
            y,
            mode
        }),
        (0u64..100).prop_map(|dt_ms| Event::Tick { dt_ms }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// No output exceeds the speed limit, none is NaN, the acceleration limit holds for every
    /// non-stop output the guard did not touch, and no output takes an end-effector (outside
    /// obstacles) closer than min(current distance, threshold) within one period.
    #[test]
    fn outputs_respect_limits(
        events in proptest::collection::vec(event(), 1..120),
        max_speed in 0.01..2.0f64,
        max_accel in 0.1..20.0f64,
    ) {
        let s = scenario(max_speed, max_accel);
        let scene = s.scene();
        let arms = [ArmName::Left, ArmName::Right];
        let mut a = both(&s);
        let mut now = 0u64;
        let mut seq = 0u64;
        let mut prev = [[0.0f64; 2]; 2];
        let mut last_tick: Option<u64> = None;
        let mut ee = [FREE, Point::new(500.0, 350.0)];
        let mut which = 0usize;
        for e in events {
            match e {
                Event::Command { seq_step, lag_ms, vx, vy, hold } => {
                    seq += seq_step;
                    let stamp = now.saturating_sub(lag_ms * MS);
                    let c = cmd(&[(ArmName::Left, Point::new(vx, vy)),
                                  (ArmName::Right, Point::new(vy, -vx))], hold);
                    let _ = a.on_command(now, seq, stamp, &c);
                }
                Event::State { x, y, mode } => {
                    which = 1 - which;
                    let m = match mode {
                        0 => ArmReadiness::Fault(FaultCode::WorkspaceLimit),
                        1 => ArmReadiness::Estop,
                        2 => ArmReadiness::Idle,
                        _ => ArmReadiness::Operational,
                    };
                    ee[which] = Point::new(x, y);
                    a.on_arm_state(now, arms[which], &ArmView { mode: m, ee_px: ee[which] }).unwrap();
                }
                Event::Tick { dt_ms } => {
                    now += dt_ms * MS;
                    let dt = last_tick.map_or(a.period_s(), |t| (now - t) as f64 * 1e-9);
                    last_tick = Some(now);
                    let out = a.tick(now);
                    for (k, arm) in arms.iter().enumerate() {
                        let st = &out.status.arms[k];
                        let Some(v) = vel(&out, *arm) else {
                            prev[k] = [0.0; 2];
                            continue;
                        };
                        prop_assert!(v[0].is_finite() && v[1].is_finite());
                        prop_assert!(norm2(v) <= max_speed * (1.0 + 1e-9), "{v:?}");
                        let dv = norm2([v[0] - prev[k][0], v[1] - prev[k][1]]);
                        if v != [0.0, 0.0] && !st.guard_active {
                            prop_assert!(dv <= max_accel * dt + 1e-9, "dv {dv} dt {dt}");
                        }
                        let p = ee[k];
                        let (d, _) = scene.clearance(p);
                        if v != [0.0, 0.0] && d > 0.0 {
                            let v_px = s.arm(*arm).base_vec_to_image(v, 1000.0);
                            let after = scene.clearance(p + v_px * a.period_s()).0;
                            prop_assert!(after >= d.min(10.0) - 1e-6, "d {d} → {after}");
                        }
                        prev[k] = v;
                    }
                }
            }
        }
    }
}
