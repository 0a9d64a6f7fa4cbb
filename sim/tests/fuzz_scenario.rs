//! Fuzzing of the scenario parser (`Scenario::from_toml_str`) and of the plant built from
//! what it accepts (`Plant::new`, a few steps, its messages), with the in-house fuzzer of
//! `proto/tests/fuzzkit` (stable toolchain).
//!
//! Targets (each a `#[test]`, so cargo runs them in parallel; each runs for `DOM_FUZZ_SECS`,
//! default 60 s — see `fuzzkit` for the seed and replay knobs), both seeded with every
//! scenario shipped in `sim/scenarios/`:
//! * `scenario_structured` — the files parsed as TOML trees and mutated: keys removed,
//!   renamed or added, values of the wrong type, numbers out of range (0, −1, ±1e308, nan,
//!   ±inf, 1e-300, i64 extremes, …), strings emptied or unknown, arrays emptied, shortened,
//!   grown, duplicated, sections swapped between files;
//! * `scenario_text` — the files mutated as text: lines deleted, duplicated, swapped or taken
//!   from another file, bytes flipped, truncation, number spellings swapped.
//!
//! Oracles: the parser returns (never panics, never hangs); a refusal names the key (and for
//! a value of the wrong type or out of range, the value and what was expected); a refusal
//! after one mutation of a value names that value's key (or the section holding it); an
//! accepted scenario serialises back to TOML that parses to the same scenario, and the plant
//! builds from it (or refuses with a typed error), steps, and publishes messages that pass
//! the wire decoders.
//!
//! `regression_corpus` replays the inputs that once crashed or were wrongly accepted.

#[path = "../../proto/tests/fuzzkit/mod.rs"]
mod fuzzkit;

use dom_proto::msg::{ArmState, Observation, Truth};
use dom_proto::scenario::ArmName;
use dom_proto::wire::{decode, encode};
use dom_proto::{Rng, Scenario, ScenarioError};
use dom_sim::Plant;
use fuzzkit::{choose, mutate_list, Verdict};
use toml::Value;

fn shipped() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("sim/scenarios exists") {
        let path = entry.expect("readable dir entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).expect("readable scenario");
            out.push((path.display().to_string(), text));
        }
    }
    out.sort();
    out
}

fn corpus() -> Vec<Vec<u8>> {
    shipped().into_iter().map(|(_, t)| t.into_bytes()).collect()
}

// --- the checks -------------------------------------------------------------------------------

/// The mutation a structured case made, when it made exactly one to a value: its dotted key.
#[derive(Clone, Debug)]
struct Mutated {
    key: String,
    /// The mutation replaced the value by one of another type (so the refusal must be about
    /// this key).
    type_changed: bool,
}

/// Marks a structured input with the key it mutated, on a first comment line.
const MARK: &str = "# fuzz-mutated: ";

fn mutated_of(text: &str) -> Option<Mutated> {
    let line = text.lines().next()?.strip_prefix(MARK)?;
    let (kind, key) = line.split_once(' ')?;
    Some(Mutated {
        key: key.to_string(),
        type_changed: kind == "type",
    })
}

/// `a` and `b` are on one branch of the key tree (one is a prefix of the other, at a
/// segment boundary), e.g. `object.grasps[0]` and `object.grasps[0].at`.
fn related(a: &str, b: &str) -> bool {
    let prefix = |p: &str, q: &str| {
        q.starts_with(p) && (q.len() == p.len() || matches!(q.as_bytes()[p.len()], b'.' | b'['))
    };
    prefix(a, b) || prefix(b, a)
}

fn check_error(e: &ScenarioError, mutated: Option<&Mutated>) -> Result<String, String> {
    let shown = e.to_string();
    match e {
        ScenarioError::Io { .. } => return Err(format!("an I/O error from text: {shown}")),
        ScenarioError::Parse { key, message } => {
            if key.trim().is_empty() || message.trim().is_empty() {
                return Err(format!("a parse error without key or message: {e:?}"));
            }
            if key == "(file)" && !message.contains("line") {
                return Err(format!("a syntax error that does not say where: {shown}"));
            }
            if message.contains('\n') {
                return Err(format!("a multi-line message: {shown:?}"));
            }
            // a value of the wrong type: the message shows what was found
            if message.starts_with("invalid type") && !message.contains(',') {
                return Err(format!(
                    "a type error that does not say what it got: {shown}"
                ));
            }
        }
        ScenarioError::Invalid {
            key,
            value,
            expected,
        } => {
            if key.trim().is_empty() || value.trim().is_empty() || expected.trim().is_empty() {
                return Err(format!(
                    "an invalid-value error without key, value or expectation: {e:?}"
                ));
            }
        }
    }
    let key = e.key().unwrap_or_default().to_string();
    if let Some(m) = mutated {
        // one value given the wrong type: the refusal is about that value (or the section
        // holding it, for internally tagged tables whose fields serde sees as a whole)
        if m.type_changed && !related(&key, &m.key) && key != "(top level)" {
            return Err(format!(
                "the value at `{}` got another type, but the error names `{key}`: {shown}",
                m.key
            ));
        }
    }
    let kind = match e {
        ScenarioError::Io { .. } => "io",
        ScenarioError::Parse { .. } => "parse",
        ScenarioError::Invalid { .. } => "invalid",
    };
    // the signature: the kind and the key without indices
    let key: String = key.split('[').next().unwrap_or("").to_string();
    Ok(format!("{kind}:{key}"))
}

fn check_accepted(s: &Scenario) -> Result<String, String> {
    // what generators and `dom gen` write must read back as the same scenario
    let text = s.to_toml_string();
    match Scenario::from_toml_str(&text) {
        Ok(back) if &back == s => {}
        Ok(_) => {
            return Err(format!(
                "accepted, but its TOML reads back differently:\n{text}"
            ))
        }
        Err(e) => return Err(format!("accepted, but its TOML is refused ({e}):\n{text}")),
    }
    let _ = s.scene();
    let _ = s.problem();
    for a in ArmName::ALL {
        let spec = s.arm(a);
        let b = spec.workspace_box_m(&s.workspace);
        if !b.iter().flatten().all(|v| v.is_finite()) {
            return Err(format!("arm {a:?}: workspace box {b:?} is not finite"));
        }
    }
    if s.object.is_none() {
        return Ok("accepted:pivot".into());
    }
    let mut plant = match Plant::new(s, 7) {
        Ok(p) => p,
        Err(e) => {
            if e.to_string().trim().is_empty() {
                return Err("Plant::new refused with an empty error".into());
            }
            return Ok("plant-refused".into());
        }
    };
    // three camera periods, or 50 substeps each when substeps are fast (a 10 000-node mesh
    // at 10 kHz with 50 iterations would otherwise take seconds per case)
    let substep_hz = s.object.as_ref().map_or(1000.0, |o| o.material.substep_hz);
    let dt = (50.0 / substep_hz).min(1.0 / 30.0);
    for k in 0..3u64 {
        plant.step(dt).map_err(|e| format!("step {k}: {e}"))?;
        let o = plant.observe();
        decode::<Observation>(&encode(k, o.stamp_ns, &o))
            .map_err(|e| format!("step {k}: the plant's observation does not decode: {e}"))?;
        let t = plant.truth();
        decode::<Truth>(&encode(k, t.stamp_ns, &t))
            .map_err(|e| format!("step {k}: the plant's truth does not decode: {e}"))?;
        for st in plant.arm_states() {
            decode::<ArmState>(&encode(k, t.stamp_ns, &st))
                .map_err(|e| format!("step {k}: the plant's arm state does not decode: {e}"))?;
        }
    }
    Ok("accepted:plant".into())
}

fn check(bytes: &[u8]) -> Result<Verdict, String> {
    let text = String::from_utf8_lossy(bytes);
    let mutated = mutated_of(&text);
    let signature = match Scenario::from_toml_str(&text) {
        Err(e) => check_error(&e, mutated.as_ref())?,
        Ok(s) => check_accepted(&s)?,
    };
    Ok(Verdict { signature })
}

// --- structure-aware mutation of TOML trees --------------------------------------------------

fn extreme(rng: &mut Rng) -> Value {
    match rng.below(22) {
        0 => Value::Integer(0),
        1 => Value::Integer(-1),
        2 => Value::Integer(-640),
        3 => Value::Float(1e308),
        4 => Value::Float(-1e308),
        5 => Value::Float(f64::NAN),
        6 => Value::Float(f64::INFINITY),
        7 => Value::Float(f64::NEG_INFINITY),
        8 => Value::Float(1e-300),
        9 => Value::Integer(i64::MAX),
        10 => Value::Integer(i64::MIN),
        11 => Value::Float(0.5),
        12 => Value::Float(-0.0),
        13 => Value::Integer(1_000_000_001),
        14 => Value::Integer(9_007_199_254_740_993),
        15 => Value::Float(1e9),
        16 => Value::Integer(100_000),
        17 => Value::Float(0.999_999_999),
        18 => Value::Integer(rng.below(2000) as i64),
        19 => Value::Float(rng.range(-1000.0, 1000.0)),
        20 => Value::Integer(4_294_967_296),
        _ => Value::Float(1e-9),
    }
}

fn other_type(rng: &mut Rng, was: &Value) -> Value {
    loop {
        let v = match rng.below(9) {
            0 => Value::String(String::new()),
            1 => Value::String("abc".into()),
            2 => Value::Boolean(true),
            3 => Value::Integer(5),
            4 => Value::Float(2.5),
            5 => Value::Array(Vec::new()),
            6 => Value::Array(vec![Value::Integer(1)]),
            7 => Value::Table(toml::Table::new()),
            _ => Value::Array(vec![Value::String("x".into()), Value::Integer(1)]),
        };
        let same = std::mem::discriminant(&v) == std::mem::discriminant(was);
        // integers and floats are both numbers to the scenario format
        let numbers = matches!(
            (&v, was),
            (Value::Integer(_), Value::Float(_)) | (Value::Float(_), Value::Integer(_))
        );
        if !same && !numbers {
            return v;
        }
    }
}

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn dotted(path: &[Step]) -> String {
    let mut s = String::new();
    for p in path {
        match p {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

fn paths(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                here.push(Step::Key(k.clone()));
                paths(x, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Step::Index(i));
                paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn node_mut<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match (s, cur) {
            (Step::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Step::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

const STRINGS: &[&str] = &[
    "",
    " ",
    "s1",
    "s2",
    "s3",
    "left",
    "right",
    "middle",
    "sheet",
    "strip",
    "cable",
    "rope",
    "point",
    "angle",
    "distance",
    "centroid",
    "length_ratio",
    "angle_range",
    "composite",
    "length",
    "clearance",
    "k_nearest",
    "radius",
    "pathset",
    "baseline",
    "lockstep",
    "realtime",
    "wall_top",
    "E1",
];

/// One mutation of `root` at a random node; returns `(kind, dotted key)` when it changed one
/// value (for the key oracle).
fn mutate_tree(rng: &mut Rng, root: &mut Value, donor: &Value) -> Option<(&'static str, String)> {
    let mut all = Vec::new();
    paths(root, &mut Vec::new(), &mut all);
    let path = choose(rng, &all).clone();
    let key = dotted(&path);
    // sections swapped in from another file
    if rng.chance(0.05) {
        if let (Value::Table(r), Value::Table(d)) = (&mut *root, donor) {
            let keys: Vec<String> = d.keys().cloned().collect();
            if !keys.is_empty() {
                let k = choose(rng, &keys).clone();
                if let Some(v) = d.get(&k) {
                    r.insert(k, v.clone());
                }
            }
        }
        return None;
    }
    let node = node_mut(root, &path)?;
    match node {
        Value::Integer(_) | Value::Float(_) => {
            if rng.chance(0.75) {
                *node = extreme(rng);
                Some(("value", key))
            } else {
                *node = other_type(rng, &node.clone());
                Some(("type", key))
            }
        }
        Value::String(s) => {
            if rng.chance(0.7) {
                *s = if rng.chance(0.1) {
                    "x".repeat(1 + rng.below(5000) as usize)
                } else {
                    choose(rng, STRINGS).to_string()
                };
                Some(("value", key))
            } else {
                *node = other_type(rng, &node.clone());
                Some(("type", key))
            }
        }
        Value::Boolean(b) => {
            *b = !*b;
            Some(("value", key))
        }
        Value::Array(a) => {
            if !mutate_list(rng, a, 50, extreme) {
                *node = other_type(rng, &node.clone());
                return Some(("type", key));
            }
            None
        }
        Value::Table(t) => {
            let keys: Vec<String> = t.keys().cloned().collect();
            match rng.below(5) {
                0 | 1 if !keys.is_empty() => {
                    t.remove(choose(rng, &keys));
                }
                2 if !keys.is_empty() => {
                    let k = choose(rng, &keys).clone();
                    if let Some(v) = t.remove(&k) {
                        t.insert(format!("{k}s"), v);
                    }
                }
                3 => {
                    t.insert("unknown_key".into(), extreme(rng));
                }
                _ => {
                    if path.is_empty() {
                        t.clear();
                    } else {
                        *node = other_type(rng, &node.clone());
                        return Some(("type", key));
                    }
                }
            }
            None
        }
        Value::Datetime(_) => {
            *node = extreme(rng);
            Some(("type", key))
        }
    }
}

fn structured(rng: &mut Rng, pool: &fuzzkit::Pool) -> Vec<u8> {
    let base = String::from_utf8_lossy(pool.pick(rng)).into_owned();
    let donor = String::from_utf8_lossy(pool.pick(rng)).into_owned();
    let Ok(mut root) = toml::from_str::<Value>(&base) else {
        return fuzzkit::mutate_bytes(rng, base.as_bytes(), donor.as_bytes(), 4);
    };
    let donor = toml::from_str::<Value>(&donor).unwrap_or(Value::Table(toml::Table::new()));
    let n = 1 + if rng.chance(0.6) { 0 } else { rng.below(4) };
    let mut marks = Vec::new();
    for _ in 0..n {
        marks.push(mutate_tree(rng, &mut root, &donor));
    }
    let Ok(text) = toml::to_string(&root) else {
        return fuzzkit::mutate_bytes(rng, base.as_bytes(), donor.to_string().as_bytes(), 4);
    };
    // one mutation of one value of a scenario that was valid before it: mark its key for
    // the key oracle (a pool item may already carry other faults)
    let pristine = Scenario::from_toml_str(&base).is_ok();
    match marks.as_slice() {
        _ if !pristine => text.into_bytes(),
        [Some((kind, key))] if !key.is_empty() => {
            format!("{MARK}{kind} {key}\n{text}").into_bytes()
        }
        _ => text.into_bytes(),
    }
}

fn text(rng: &mut Rng, pool: &fuzzkit::Pool) -> Vec<u8> {
    let base = pool.pick(rng).to_vec();
    let donor = pool.pick(rng).to_vec();
    if rng.chance(0.4) {
        return fuzzkit::mutate_bytes(rng, &base, &donor, 6);
    }
    let text = String::from_utf8_lossy(&base).into_owned();
    let other = String::from_utf8_lossy(&donor).into_owned();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let others: Vec<String> = other.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(4) {
        let n = lines.len();
        match rng.below(6) {
            0 if n > 0 => {
                lines.remove(rng.below(n as u64) as usize);
            }
            1 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            2 if n > 1 => {
                let (i, j) = (rng.below(n as u64) as usize, rng.below(n as u64) as usize);
                lines.swap(i, j);
            }
            3 if !others.is_empty() => {
                let l = choose(rng, &others).clone();
                let i = rng.below(n as u64 + 1) as usize;
                lines.insert(i, l);
            }
            4 if n > 0 => {
                let i = rng.below(n as u64) as usize;
                let mut b = lines[i].clone().into_bytes();
                fuzzkit::swap_number_token(rng, &mut b);
                lines[i] = String::from_utf8_lossy(&b).into_owned();
            }
            _ if n > 0 => {
                let i = rng.below(n as u64) as usize;
                lines.truncate(i);
            }
            _ => {}
        }
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out.into_bytes()
}

/// Least cases a second of `scenario_structured` (measured about 1 000 on 2 cores, beside
/// the other target): a run below it fails.
const MIN_STRUCTURED_PER_S: f64 = 100.0;
/// Least cases a second of `scenario_text` (measured about 6 000).
const MIN_TEXT_PER_S: f64 = 500.0;

#[test]
fn scenario_structured() {
    fuzzkit::run(
        "scenario_structured",
        "-p dom-sim --test fuzz_scenario scenario_structured",
        0xD0_F022_0101,
        MIN_STRUCTURED_PER_S,
        corpus(),
        structured,
        check,
    );
}

#[test]
fn scenario_text() {
    fuzzkit::run(
        "scenario_text",
        "-p dom-sim --test fuzz_scenario scenario_text",
        0xD0_F022_0102,
        MIN_TEXT_PER_S,
        corpus(),
        text,
        check,
    );
}

/// The seed corpus is every shipped scenario, and each passes every check as it is.
#[test]
fn seed_corpus_is_valid() {
    let all = shipped();
    assert!(all.len() >= 16, "found {} scenarios", all.len());
    for (file, text) in all {
        let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        check_accepted(&s).unwrap_or_else(|e| panic!("{file}: {e}"));
    }
}

/// Inputs the fuzzers found, or that reading the code around their findings showed would
/// crash, each a one-line change to a shipped scenario: each must now be refused with the key
/// and the value named, and pass every check of the fuzzers.
#[test]
fn regression_corpus() {
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/box-insertion.toml"),
    )
    .expect("box-insertion.toml");
    let cases: &[(&str, &str, &str, &str, &str)] = &[
        // (what, line to replace, replacement, key named, value shown)
        (
            // found by scenario_text: the sheet's mesh overflowed, the plant published
            // observations no decoder accepts
            "object size 1.8e308",
            "size = [140, 160]",
            "size = [1.7976931348623157e308, 160]",
            "object.size[0]",
            "179769313486231570000",
        ),
        (
            // a substep of 0 ns: Plant::step looped forever
            "substep rate 1e300 Hz",
            "[object]",
            "[object]\nmaterial = { substep_hz = 1e300 }",
            "object.material.substep_hz",
            "1000000000000000000000",
        ),
        (
            // 10¹² nodes: the mesh's allocation aborted the process
            "resolution 10⁶ × 10⁶",
            "[object]",
            "[object]\nmaterial = { resolution = [1000000, 1000000] }",
            "object.material.resolution",
            "[1000000, 1000000]",
        ),
        (
            // a control period of 0: actuation's tokio interval panics on a zero period
            "control rate 1e300 Hz",
            "[task]",
            "[control]\nrate_hz = 1e300\n\n[task]",
            "control.rate_hz",
            "1000000000000000000000",
        ),
        (
            // `dom run`'s wall-clock guard (20 × duration) overflowed Duration::from_secs_f64
            "duration 1e308 s",
            "[task]",
            "[run]\nduration_s = 1e308\n\n[task]",
            "run.duration_s",
            "1000000000000000000000",
        ),
        (
            // metres per pixel beyond f64: the arms' base-frame coordinates overflowed
            "px_per_m 1e-300",
            "height = 480",
            "height = 480\npx_per_m = 1e-300",
            "workspace.px_per_m",
            "0.0000000000",
        ),
        (
            // an image 1e-5 px wide: its border walls were degenerate (Scene::new panicked)
            "workspace width 1e-5",
            "width = 640",
            "width = 1e-5",
            "workspace.width",
            "0.00001",
        ),
    ];
    for (what, from, to, key, value) in cases {
        assert!(
            base.contains(from),
            "{what}: `{from}` is not in box-insertion.toml"
        );
        let text = base.replacen(from, to, 1);
        check(text.as_bytes()).unwrap_or_else(|e| panic!("{what}: {e}"));
        let e = Scenario::from_toml_str(&text).expect_err(what);
        assert_eq!(e.key(), Some(*key), "{what}: {e}");
        assert!(e.to_string().contains(value), "{what}: {e}");
    }
    // found by scenario_text: an image 1 px high gives the idle arm a workspace box 1 mm
    // high, and Plant::new clamped its home 1 mm inside both edges (clamp panicked, min > max)
    let flat = base
        .replacen("height = 480", "height = +1", 1)
        .split("[task]")
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(flat.contains("height = +1") && !flat.contains("[task]"));
    check(flat.as_bytes()).unwrap_or_else(|e| panic!("flat image: {e}"));
    let s = Scenario::from_toml_str(&flat).expect("a 1 px high image is a valid scenario");
    // the grasping arm starts outside its 1 mm box: a typed refusal, not a panic
    assert!(matches!(
        Plant::new(&s, 1),
        Err(dom_sim::SimError::ArmOutsideWorkspace { .. })
    ));
    // the key oracle: one value of a valid file given another type names that value
    let text = format!(
        "{MARK}type object.size[1]\n{}",
        base.replace("size = [140, 160]", "size = [220, \"abc\"]")
    );
    check(text.as_bytes()).expect("the error names object.size[1]");
    let e = Scenario::from_toml_str(&text).expect_err("a string size");
    assert!(related(e.key().unwrap_or(""), "object.size[1]"), "{e}");
    assert!(e.to_string().contains("abc"), "{e}");
}
