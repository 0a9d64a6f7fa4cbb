//! End to end, in lockstep, on generated tasks: one fixed seed of every family of
//! [`dom_sim::tasks`], run with the path-set controller as `dom suite --generated` runs it,
//! must succeed without an end-effector contact. A change that breaks a family fails here
//! before the suite's figures move.
//!
//! The seeds are fixed, not searched at test time; each is a seed the family's row of
//! `dom suite --generated 20` solved when it was chosen.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded, RunConfig};
use dom_proto::msg::Phase;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_sim::tasks::{generate, Family};

async fn run_family(family: Family, seed: u64) -> RunReport {
    let s = generate(family, seed).unwrap_or_else(|e| panic!("{family} seed {seed}: {e}"));
    let run_seed = s.run.seed;
    let cfg = RunConfig::new(s, ControllerKind::Pathset, ClockKind::Lockstep, run_seed);
    let r = run_embedded(&cfg)
        .await
        .unwrap_or_else(|e| panic!("{family} seed {seed}: {e:#}"));
    eprintln!("{}", r.summary());
    assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
    assert!(r.success, "{family} seed {seed}: {}", r.summary());
    assert_eq!(r.final_phase, Some(Phase::Succeeded), "{}", r.message);
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
    r
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sheet_detour_task_succeeds() {
    run_family(Family::SheetDetour, 1).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dual_gap_task_succeeds() {
    run_family(Family::DualGap, 1).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cable_slot_task_succeeds() {
    run_family(Family::CableSlot, 16).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_strip_bend_task_succeeds() {
    run_family(Family::StripBend, 1).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pose_task_succeeds() {
    run_family(Family::Pose, 1).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_clutter_task_succeeds() {
    run_family(Family::Clutter, 1).await;
}
