//! A short `dom bench soak` (two lockstep runs, six seconds of realtime runs): the soak's
//! bookkeeping works end to end. The figures themselves are the benchmark's business and are
//! not asserted here.

use dom_cli::bench::soak;

fn scenario() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios/box-insertion.toml")
}

#[test]
fn lockstep_soak_counts_runs_and_reads_memory() {
    let l = soak::lockstep(&scenario(), 2).expect("two lockstep runs");
    assert_eq!(l.runs, 2);
    assert_eq!(l.failed_runs, 0, "{:?}", l.errors);
    // lockstep runs of one seed are deterministic
    assert_eq!(l.identical_to_first, 2);
    let last = l.after_last.as_ref().expect("a sample after the last run");
    assert_eq!(last.run, 2);
    if cfg!(target_os = "linux") {
        assert!(last.mem.rss_kib > 0 && last.mem.hwm_kib >= last.mem.rss_kib);
        assert!(last.mem.threads > 0 && last.mem.fds > 0);
    }
    // fewer runs than the baseline run: the baseline is the last run
    assert_eq!(l.after_baseline.as_ref().map(|s| s.run), Some(2));
    assert_eq!(soak::figures(Some(&l), None)[0].runs, 2);
}

#[test]
fn realtime_soak_judges_every_frame() {
    let r = soak::realtime(&scenario(), 0.1).expect("six seconds of realtime runs");
    assert!(r.runs >= 1);
    assert!(r.frames > 0, "no frame was judged");
    assert_eq!(r.on_time + r.late + r.skipped, r.frames);
    assert_eq!(r.missed, r.late + r.skipped);
    assert_eq!(
        r.missed_by_phase.values().sum::<u64>(),
        r.missed,
        "{:?}",
        r.missed_by_phase
    );
    assert!(r.errors.is_empty(), "{:?}", r.errors);
    assert!(
        soak::realtime(&scenario(), 0.0).is_err(),
        "0 minutes is refused"
    );
}
