//! A small coverage-free fuzzer that runs on the stable toolchain (cargo-fuzz needs nightly).
//!
//! Shared by `proto/tests/fuzz.rs` (the wire decoders) and `sim/tests/fuzz_scenario.rs`
//! (the scenario parser and the plant built from what it accepts), which include it with
//! `#[path]`.
//!
//! A *target* is a generator (seeded, from a pool of inputs) and a check. Case `i` of a run
//! with seed `s` draws from `Rng::derive(s, i)`; the pool starts with the target's seed
//! corpus and grows with every input whose outcome has a signature not seen before (e.g. a
//! new error kind on a new field), so the run is a deterministic function of the seed and the
//! number of cases. A case fails when the check panics, returns a violation, or runs longer
//! than [`HANG_SECS`] (a watchdog thread then prints the case and aborts the process).
//!
//! Knobs (environment):
//! * `DOM_FUZZ_SECS` — time budget of each target in seconds (default [`DEFAULT_SECS`]);
//! * `DOM_FUZZ_SEED` — the run's seed (default: the target's fixed seed, so CI is
//!   reproducible; `random` for a fresh one, which is printed);
//! * `DOM_FUZZ_CASES` — stop after this many cases instead of at the time budget (to replay
//!   a failure: the failure message prints the exact command).
//!
//! A timed run that did fewer than its target's minimum (`min_cases_per_s` × the budget)
//! fails: a fuzzer that hardly ran proves nothing. Each target's minimum is about a tenth of
//! the rate measured on 2 cores with the other targets running beside it (docs/benchmarks.md,
//! "Fuzzing").

#![allow(dead_code)]

use dom_proto::Rng;
use std::collections::HashSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Time budget of each target when `DOM_FUZZ_SECS` is not set, s.
pub const DEFAULT_SECS: f64 = 60.0;
/// A single case running longer than this is a hang, s.
pub const HANG_SECS: u64 = 30;
/// Most inputs kept in the pool.
pub const POOL_CAP: usize = 4096;

/// What a check says about an input it did not find fault with.
pub struct Verdict {
    /// A short label of the outcome (`"accepted:dom.TaskPlan"`,
    /// `"dom.Observation:invalid:contour[3]"`, …); an input with a label never seen before
    /// joins the pool.
    pub signature: String,
}

/// A run's settings, from the environment.
#[derive(Clone, Debug)]
pub struct Settings {
    pub seed: u64,
    pub budget: Duration,
    pub max_cases: Option<u64>,
}

impl Settings {
    /// The settings of target `name` (its default seed is `default_seed`).
    pub fn from_env(default_seed: u64) -> Settings {
        let secs = std::env::var("DOM_FUZZ_SECS")
            .ok()
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|v| v.is_finite() && *v >= 0.0)
            .unwrap_or(DEFAULT_SECS);
        let seed = match std::env::var("DOM_FUZZ_SEED")
            .ok()
            .as_deref()
            .map(str::trim)
        {
            None | Some("") => default_seed,
            Some("random") => std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(default_seed),
            Some(v) => parse_u64(v).unwrap_or_else(|| {
                panic!("DOM_FUZZ_SEED={v:?} is not a number (decimal or 0x…) or `random`")
            }),
        };
        let max_cases = std::env::var("DOM_FUZZ_CASES")
            .ok()
            .and_then(|v| parse_u64(v.trim()));
        Settings {
            seed,
            budget: Duration::from_secs_f64(secs),
            max_cases,
        }
    }
}

fn parse_u64(v: &str) -> Option<u64> {
    match v.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => v.parse().ok(),
    }
}

/// The inputs a generator draws from: the seed corpus and what the run found interesting.
pub struct Pool {
    pub items: Vec<Vec<u8>>,
    /// How many of `items` are the seed corpus.
    pub seeds: usize,
}

impl Pool {
    /// A random item (the seed corpus half of the time, so mutations do not drift away).
    pub fn pick<'a>(&'a self, rng: &mut Rng) -> &'a [u8] {
        let n = if rng.chance(0.5) {
            self.seeds
        } else {
            self.items.len()
        };
        &self.items[rng.below(n.max(1) as u64) as usize]
    }
    fn add(&mut self, rng: &mut Rng, item: Vec<u8>) {
        if self.items.len() < POOL_CAP {
            self.items.push(item);
        } else {
            let span = (POOL_CAP - self.seeds) as u64;
            let i = self.seeds + rng.below(span) as usize;
            self.items[i] = item;
        }
    }
}

/// What one run of a target did.
#[derive(Debug)]
pub struct Summary {
    pub cases: u64,
    pub signatures: usize,
    pub pool: usize,
}

/// Shows an input so that it can be pasted into a regression test: UTF-8 text as a Rust
/// string literal, anything else as a byte-string literal.
pub fn show(input: &[u8]) -> String {
    match std::str::from_utf8(input) {
        Ok(s) => format!("{s:?}"),
        Err(_) => format!("b\"{}\"", input.escape_ascii()),
    }
}

/// Runs target `name` until its budget (or case limit) is spent; panics with the seed, the
/// case number, the input and the replay command on the first failure.
///
/// `test` is how the target is named to `cargo test` (e.g. `-p dom-proto --test fuzz
/// decoders_structured`), for the replay command. A timed run (no `DOM_FUZZ_CASES`) that did
/// fewer than `min_cases_per_s` × the budget (in seconds) cases fails.
pub fn run(
    name: &str,
    test: &str,
    default_seed: u64,
    min_cases_per_s: f64,
    corpus: Vec<Vec<u8>>,
    mut generate: impl FnMut(&mut Rng, &Pool) -> Vec<u8>,
    mut check: impl FnMut(&[u8]) -> Result<Verdict, String>,
) -> Summary {
    let settings = Settings::from_env(default_seed);
    assert!(!corpus.is_empty(), "fuzz target {name} has no seed corpus");
    let replay = |case: u64| {
        format!(
            "DOM_FUZZ_SEED={:#x} DOM_FUZZ_CASES={} cargo test --release {test} -- --exact --nocapture",
            settings.seed,
            case + 1
        )
    };
    eprintln!(
        "fuzz {name}: seed {:#x}, budget {:.0} s{}",
        settings.seed,
        settings.budget.as_secs_f64(),
        settings
            .max_cases
            .map_or(String::new(), |n| format!(", at most {n} cases"))
    );
    // the watchdog: a case that runs too long is reported and the process aborted
    let current: Arc<Mutex<(u64, Vec<u8>)>> = Arc::new(Mutex::new((0, Vec::new())));
    let started_ms = Arc::new(AtomicU64::new(u64::MAX));
    let done = Arc::new(AtomicBool::new(false));
    let epoch = Instant::now();
    let watchdog = {
        let (current, started_ms, done) = (current.clone(), started_ms.clone(), done.clone());
        let (name, seed) = (name.to_string(), settings.seed);
        let replay_of = {
            let test = test.to_string();
            move |case: u64| {
                format!(
                    "DOM_FUZZ_SEED={seed:#x} DOM_FUZZ_CASES={} cargo test --release {test} -- --exact --nocapture",
                    case + 1
                )
            }
        };
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(250));
                let s = started_ms.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if s != u64::MAX && now.saturating_sub(s) > HANG_SECS * 1000 {
                    let (case, input) =
                        current.lock().map(|c| c.clone()).unwrap_or((0, Vec::new()));
                    eprintln!(
                        "fuzz {name}: case {case} (seed {seed:#x}) HANGS (over {HANG_SECS} s)\n\
                         input ({} bytes): {}\nreplay: {}",
                        input.len(),
                        show(&input),
                        replay_of(case)
                    );
                    std::process::abort();
                }
            }
        })
    };
    let mut pool = Pool {
        seeds: corpus.len(),
        items: corpus,
    };
    let mut seen = HashSet::new();
    let mut grow = Rng::derive(settings.seed, u64::MAX);
    let start = Instant::now();
    let mut case = 0u64;
    // the seed corpus itself first, then generated cases
    let mut failure = None;
    loop {
        if let Some(n) = settings.max_cases {
            if case >= n {
                break;
            }
        } else if start.elapsed() >= settings.budget && case >= pool.seeds as u64 {
            break;
        }
        let input = if (case as usize) < pool.seeds {
            pool.items[case as usize].clone()
        } else {
            let mut rng = Rng::derive(settings.seed, case);
            generate(&mut rng, &pool)
        };
        if let Ok(mut c) = current.lock() {
            *c = (case, input.clone());
        }
        started_ms.store(epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
        let outcome = catch_unwind(AssertUnwindSafe(|| check(&input)));
        started_ms.store(u64::MAX, Ordering::Relaxed);
        match outcome {
            Ok(Ok(v)) => {
                if seen.insert(v.signature) {
                    pool.add(&mut grow, input);
                }
            }
            Ok(Err(violation)) => {
                failure = Some((case, input, violation));
                break;
            }
            Err(panic) => {
                let msg = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "(non-string panic)".into());
                failure = Some((case, input, format!("PANIC: {msg}")));
                break;
            }
        }
        case += 1;
    }
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    if let Some((case, input, violation)) = failure {
        let saved = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("fuzz-{name}-{:#x}-{case}.bin", settings.seed));
        let _ = std::fs::write(&saved, &input);
        panic!(
            "fuzz {name}: case {case} (seed {:#x}) failed: {violation}\n\
             input ({} bytes, also in {}): {}\nreplay: {}",
            settings.seed,
            input.len(),
            saved.display(),
            show(&input),
            replay(case)
        );
    }
    let summary = Summary {
        cases: case,
        signatures: seen.len(),
        pool: pool.items.len(),
    };
    let min_cases = match settings.max_cases {
        Some(_) => 0,
        None => (min_cases_per_s * settings.budget.as_secs_f64()).floor() as u64,
    };
    eprintln!(
        "fuzz {name}: {} cases in {:.1} s (minimum {min_cases}), {} distinct outcomes, pool {}",
        summary.cases,
        start.elapsed().as_secs_f64(),
        summary.signatures,
        summary.pool
    );
    assert!(
        summary.cases >= min_cases,
        "fuzz {name}: only {} cases in {:.0} s, below the minimum {min_cases} \
         ({min_cases_per_s} a second): the run proves little (a machine far too loaded?)",
        summary.cases,
        settings.budget.as_secs_f64()
    );
    summary
}

// --- mutation helpers shared by the targets ------------------------------------------------

/// A uniformly chosen element.
pub fn choose<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
    &items[rng.below(items.len() as u64) as usize]
}

/// One structural mutation of a list (a JSON or TOML array), drawn with `rng.below(8)`:
/// clear it, remove an item, duplicate one in place, append 1..=`max_repeat` copies of one,
/// push `fresh(rng)`, reverse it, or cut it to its first item. `false` when the draw fell on
/// none of these (or on one that needs more items than there are): the caller then replaces
/// the whole node.
pub fn mutate_list<T: Clone>(
    rng: &mut Rng,
    a: &mut Vec<T>,
    max_repeat: u64,
    fresh: impl FnOnce(&mut Rng) -> T,
) -> bool {
    match rng.below(8) {
        0 => a.clear(),
        1 if !a.is_empty() => {
            let i = rng.below(a.len() as u64) as usize;
            a.remove(i);
        }
        2 if !a.is_empty() => {
            let i = rng.below(a.len() as u64) as usize;
            let x = a[i].clone();
            a.insert(i, x);
        }
        3 if !a.is_empty() => {
            let x = a[rng.below(a.len() as u64) as usize].clone();
            let n = 1 + rng.below(max_repeat) as usize;
            a.extend(std::iter::repeat_n(x, n));
        }
        4 => {
            let x = fresh(rng);
            a.push(x);
        }
        5 => a.reverse(),
        6 if a.len() > 1 => a.truncate(1),
        _ => return false,
    }
    true
}

/// Bytes that matter to JSON and TOML parsers.
pub const INTERESTING_BYTES: &[u8] = &[
    0x00, 0xff, 0x80, 0xc0, 0xe0, 0xf0, b'"', b'\\', b'{', b'}', b'[', b']', b',', b':', b'=',
    b'-', b'+', b'.', b'e', b'E', b'0', b'9', b'\n', b'\r', b'\t', b' ', b'#', b'\'', b'n', b't',
];

/// Number-like tokens that trip number parsers: non-finite spellings, overflow, underflow,
/// leading zeros, dangling exponents, hex, underscores.
pub const NUMBER_TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "-nan",
    "+nan",
    "Infinity",
    "-Infinity",
    "inf",
    "-inf",
    "+inf",
    "1e400",
    "-1e400",
    "1e-400",
    "-0",
    "-0.0",
    "00",
    "01",
    "1.",
    ".5",
    "1e",
    "1e+",
    "0x10",
    "+1",
    "1_000",
    "18446744073709551616",
    "-9223372036854775809",
    "9007199254740993",
    "1.7976931348623157e308",
    "4.9e-324",
    "-",
    "1.5e308",
    "123456789012345678901234567890",
];

/// Byte-level mutations of `input` (1–`max` of them): flips, interesting bytes, inserts,
/// deletions, duplications, truncation, splices with `other`, and number-token swaps.
pub fn mutate_bytes(rng: &mut Rng, input: &[u8], other: &[u8], max: u64) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..1 + rng.below(max.max(1)) {
        let n = b.len();
        match rng.below(10) {
            0 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                b[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                b[i] = *choose(rng, INTERESTING_BYTES);
            }
            2 => {
                let i = rng.below(n as u64 + 1) as usize;
                let len = 1 + rng.below(8) as usize;
                let chunk: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
                b.splice(i..i, chunk);
            }
            3 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                let len = (1 + rng.below(16) as usize).min(n - i);
                b.drain(i..i + len);
            }
            4 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                let len = (1 + rng.below(32) as usize).min(n - i);
                let chunk = b[i..i + len].to_vec();
                let j = rng.below(b.len() as u64 + 1) as usize;
                b.splice(j..j, chunk);
            }
            5 if n > 0 => {
                b.truncate(rng.below(n as u64) as usize);
            }
            6 if !other.is_empty() => {
                let i = rng.below(n as u64 + 1) as usize;
                let j = rng.below(other.len() as u64) as usize;
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
            7 | 8 => swap_number_token(rng, &mut b),
            _ => {
                // an escape that decoders must survive: lone surrogates, NUL, bad escapes
                let esc = *choose(rng, ESCAPES);
                let i = rng.below(n as u64 + 1) as usize;
                b.splice(i..i, esc.iter().copied());
            }
        }
    }
    b
}

/// Escapes and byte sequences that decoders must survive: lone surrogates, NUL, bad escapes,
/// encoded surrogates, code points beyond U+10FFFF.
pub const ESCAPES: &[&[u8]] = &[
    b"\\ud800",
    b"\\udfff",
    b"\\u0000",
    b"\\x41",
    b"\\",
    b"\xed\xa0\x80",
    b"\xf4\x90\x80\x80",
];

/// Replaces one number of the text (a run of digits, signs, dots and exponents) by one of
/// [`NUMBER_TOKENS`]; inserts a token when there is no number.
pub fn swap_number_token(rng: &mut Rng, b: &mut Vec<u8>) {
    let starts: Vec<usize> = (0..b.len())
        .filter(|&i| {
            (b[i].is_ascii_digit() || b[i] == b'-')
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'))
        })
        .collect();
    let token = choose(rng, NUMBER_TOKENS).as_bytes();
    if starts.is_empty() {
        let i = rng.below(b.len() as u64 + 1) as usize;
        b.splice(i..i, token.iter().copied());
        return;
    }
    let s = *choose(rng, &starts);
    let mut e = s + 1;
    while e < b.len() && (b[e].is_ascii_digit() || b".eE+-_".contains(&b[e])) {
        e += 1;
    }
    b.splice(s..e, token.iter().copied());
}

/// Random bytes biased towards a format's punctuation (`alphabet`), length below `max_len`.
pub fn soup(rng: &mut Rng, alphabet: &[&str], max_len: u64) -> Vec<u8> {
    let mut b = Vec::new();
    let len = rng.below(max_len.max(1));
    while (b.len() as u64) < len {
        if rng.chance(0.2) {
            b.push(rng.next_u64() as u8);
        } else {
            b.extend_from_slice(choose(rng, alphabet).as_bytes());
        }
    }
    b
}
