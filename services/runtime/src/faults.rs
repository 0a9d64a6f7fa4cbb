//! Fault injection: lose, delay, duplicate, reorder, corrupt and truncate published samples,
//! per key expression, deterministically for a seed.
//!
//! **Off unless configured.** Nothing is injected unless either
//! * the environment variable [`ENV_VAR`] (`DOM_FAULTS`) names a spec file (TOML, or JSON
//!   when the name ends in `.json`) — it then applies to every node of the process; or
//! * a program installs a spec on one session with [`install`] (the fault tests do this, so
//!   tests running side by side in one process never see each other's faults).
//!
//! When a spec is active, every node that uses it says so at `warn` level and on stderr
//! (`FAULT INJECTION ACTIVE`), once per spec. No deployment file sets `DOM_FAULTS`.
//!
//! **Where: on the send side**, in [`crate::Publisher::put`], through which every dom
//! publisher goes. Chosen over the receive side because
//! * one decision per sample holds for every subscriber of the key, like a faulty sender or
//!   a lossy link out of it: the controller, the recorder and the run report see the same
//!   loss;
//! * the decision depends only on the publisher's own count of samples, and what a
//!   publisher sends, in which order, is deterministic in a lockstep run — so a run with the
//!   same seed and spec is the same run (for the faults that do not act on wall time: drop,
//!   duplicate, corrupt, truncate);
//! * the publisher learns the fate of its sample ([`Fate`]): the lockstep plant steps over a
//!   frame that was lost at once instead of waiting its lockstep timeout for commands that
//!   cannot come.
//!
//! The price: bytes put by non-dom clients and query replies are not touched (the contract
//! tests send those by hand), and a loss cannot be made to hit one subscriber only.
//!
//! **Decisions.** Sample `n` (from 0, counted per publisher) of key `k` under rule `r` draws
//! its uniforms from a hash of `(seed, r, k, n)` — never from a shared random stream, so the
//! order in which concurrent publishers run does not change any decision. Per sample and
//! rule, in this order: drop (nothing is sent), truncate or corrupt (the bytes sent are
//! mangled; both never decode, see [`Rule::corrupt`]), duplicate (sent twice: the same seq,
//! so subscribers refuse the copy as stale), reorder (held back and sent right after the
//! next sample of the publisher, or after [`Rule::reorder_hold_ms`] when none comes), delay
//! (sent after a fixed or uniformly random time; later samples overtake it). Several rules
//! may match a key; the first that drops or mangles a sample decides that, the longest delay
//! of the matching rules applies.
//!
//! Spec (TOML):
//! ```toml
//! seed = 7
//! [[rules]]
//! key = "dom/@v1/*/plant/observation"   # a zenoh key expression
//! drop = 0.1                            # fractions of the samples, 0..=1
//! duplicate = 0.05
//! delay_ms = [20, 60]                   # fixed (a number) or uniform in [lo, hi]
//! delay = 0.5                           # fraction delayed (1 when delay_ms is given)
//! from = 100                            # the rule acts on samples from..until of each publisher
//! until = 400
//! ```

use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;
use zenoh::key_expr::KeyExpr;

/// The environment variable naming a fault spec file for every node of the process.
pub const ENV_VAR: &str = "DOM_FAULTS";

/// A fault spec: a seed and rules.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Seed of every decision.
    #[serde(default)]
    pub seed: u64,
    /// Rules, each for one key expression.
    #[serde(default)]
    pub rules: Vec<Rule>,
}

/// A delay: fixed, or uniform in `[lo, hi]`, ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DelayMs {
    Fixed(f64),
    Uniform([f64; 2]),
}

/// Faults for the samples of one key expression. Every fraction is of the samples the rule
/// acts on, in `[0, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// Zenoh key expression of the publishers' keys this rule acts on (wildcards allowed;
    /// note that `@v1` is a verbatim chunk: write `dom/@v1/**`, not `dom/**`).
    pub key: String,
    /// Fraction of samples not sent at all.
    #[serde(default)]
    pub drop: f64,
    /// Fraction sent twice.
    #[serde(default)]
    pub duplicate: f64,
    /// Fraction held back and sent after the publisher's next sample.
    #[serde(default)]
    pub reorder: f64,
    /// Longest time a reordered sample waits for the next one, ms.
    #[serde(default = "default_hold_ms")]
    pub reorder_hold_ms: f64,
    /// Fraction whose bytes are corrupted: one to four bytes are overwritten with `0xFF`,
    /// which is never valid in UTF-8 and so never decodes as JSON. (Flipping bits at random
    /// could leave valid JSON with a different number in it, which no JSON envelope can
    /// detect; that would test a checksum the wire does not have.)
    #[serde(default)]
    pub corrupt: f64,
    /// Fraction cut short to a random length below the full one (a JSON object without its
    /// closing brace never decodes).
    #[serde(default)]
    pub truncate: f64,
    /// Delay of the delayed samples.
    #[serde(default)]
    pub delay_ms: Option<DelayMs>,
    /// Fraction delayed (default 1 when `delay_ms` is given).
    #[serde(default)]
    pub delay: Option<f64>,
    /// First sample (per publisher, from 0) the rule acts on.
    #[serde(default)]
    pub from: u64,
    /// First sample the rule no longer acts on (none: never stops).
    #[serde(default)]
    pub until: Option<u64>,
    /// Whether the rule acts from the start (see [`FaultHandle::set_enabled`]).
    #[serde(default = "default_true")]
    pub enabled: bool,
}

fn default_hold_ms() -> f64 {
    200.0
}
fn default_true() -> bool {
    true
}

impl Rule {
    /// A rule on `key` that does nothing yet (set its fields).
    pub fn on(key: impl Into<String>) -> Rule {
        Rule {
            key: key.into(),
            drop: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            reorder_hold_ms: default_hold_ms(),
            corrupt: 0.0,
            truncate: 0.0,
            delay_ms: None,
            delay: None,
            from: 0,
            until: None,
            enabled: true,
        }
    }
}

/// A spec that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FaultSpecError {
    #[error("cannot read fault spec {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("fault spec {path} does not parse: {source}")]
    Toml {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    #[error("fault spec {path} does not parse: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("fault rule {rule}: key expression {key:?} is not valid: {source}")]
    Key {
        rule: usize,
        key: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("fault rule {rule}: `{field}` = {value} is not in [0, 1]")]
    Fraction {
        rule: usize,
        field: &'static str,
        value: f64,
    },
    #[error(
        "fault rule {rule}: `{field}` = {value} ms is not a finite non-negative time (or lo > hi)"
    )]
    Time {
        rule: usize,
        field: &'static str,
        value: f64,
    },
}

impl FaultSpec {
    /// Reads a spec file: JSON when the name ends in `.json`, else TOML.
    pub fn load(path: &Path) -> Result<FaultSpec, FaultSpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| FaultSpecError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text).map_err(|source| FaultSpecError::Json {
                path: path.to_path_buf(),
                source,
            })
        } else {
            toml::from_str(&text).map_err(|source| FaultSpecError::Toml {
                path: path.to_path_buf(),
                source,
            })
        }
    }
}

/// What the fault injector did with one sample, as its publisher learns it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Sent as it was (possibly twice).
    Delivered,
    /// Will be sent later (delayed or held back for reordering).
    Late,
    /// Not sent, or sent mangled so that no subscriber can decode it: as good as lost.
    Lost,
}

/// What was done, counted per key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Drop,
    Duplicate,
    Reorder,
    Corrupt,
    Truncate,
    Delay,
}

impl Action {
    /// Every action.
    pub const ALL: [Action; 6] = [
        Action::Drop,
        Action::Duplicate,
        Action::Reorder,
        Action::Corrupt,
        Action::Truncate,
        Action::Delay,
    ];
}

/// What to do with one sample (the result of the rules; see [`Injector::plan`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SamplePlan {
    pub drop: bool,
    /// Bytes to send instead of the sample's (corrupted or truncated).
    pub mangle: Option<(Action, Vec<u8>)>,
    pub duplicate: bool,
    /// Hold back for reordering, at most this long.
    pub reorder: Option<Duration>,
    pub delay: Option<Duration>,
}

impl SamplePlan {
    /// The fate the publisher reports.
    pub fn fate(&self) -> Fate {
        if self.drop || self.mangle.is_some() {
            Fate::Lost
        } else if self.reorder.is_some() || self.delay.is_some() {
            Fate::Late
        } else {
            Fate::Delivered
        }
    }
}

struct CompiledRule {
    rule: Rule,
    key: KeyExpr<'static>,
    enabled: AtomicBool,
}

/// A compiled spec with its counters; shared by every publisher it applies to.
pub struct Injector {
    seed: u64,
    rules: Vec<CompiledRule>,
    counts: Mutex<BTreeMap<(String, Action), u64>>,
    nodes: Mutex<Vec<(dom_proto::keys::Service, Arc<crate::Stats>)>>,
    announced: AtomicBool,
}

impl std::fmt::Debug for Injector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Injector")
            .field("seed", &self.seed)
            .field("rules", &self.rules.len())
            .finish()
    }
}

fn check_fraction(rule: usize, field: &'static str, value: f64) -> Result<(), FaultSpecError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(FaultSpecError::Fraction { rule, field, value })
    }
}

fn check_ms(rule: usize, field: &'static str, value: f64) -> Result<(), FaultSpecError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(FaultSpecError::Time { rule, field, value })
    }
}

/// SplitMix64's finaliser: a good 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a key (stable across builds and platforms, unlike `DefaultHasher`).
fn key_hash(key: &str) -> u64 {
    key.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The draws of one (rule, key, sample): a counter-based stream.
struct Draws(u64, u64);

impl Draws {
    fn next_u64(&mut self) -> u64 {
        self.1 = self.1.wrapping_add(1);
        mix(self.0 ^ mix(self.1))
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

impl Injector {
    /// Compiles `spec`; fails on a bad key expression, fraction or time.
    pub fn new(spec: FaultSpec) -> Result<Injector, FaultSpecError> {
        let mut rules = Vec::new();
        for (i, rule) in spec.rules.into_iter().enumerate() {
            let key =
                KeyExpr::try_from(rule.key.clone()).map_err(|source| FaultSpecError::Key {
                    rule: i,
                    key: rule.key.clone(),
                    source,
                })?;
            for (field, v) in [
                ("drop", rule.drop),
                ("duplicate", rule.duplicate),
                ("reorder", rule.reorder),
                ("corrupt", rule.corrupt),
                ("truncate", rule.truncate),
                ("delay", rule.delay.unwrap_or(0.0)),
            ] {
                check_fraction(i, field, v)?;
            }
            check_ms(i, "reorder_hold_ms", rule.reorder_hold_ms)?;
            match rule.delay_ms {
                Some(DelayMs::Fixed(d)) => check_ms(i, "delay_ms", d)?,
                Some(DelayMs::Uniform([lo, hi])) => {
                    check_ms(i, "delay_ms", lo)?;
                    check_ms(i, "delay_ms", hi)?;
                    if lo > hi {
                        return Err(FaultSpecError::Time {
                            rule: i,
                            field: "delay_ms",
                            value: lo,
                        });
                    }
                }
                None => {}
            }
            rules.push(CompiledRule {
                enabled: AtomicBool::new(rule.enabled),
                rule,
                key,
            });
        }
        Ok(Injector {
            seed: spec.seed,
            rules,
            counts: Mutex::new(BTreeMap::new()),
            nodes: Mutex::new(Vec::new()),
            announced: AtomicBool::new(false),
        })
    }

    /// Indices of the rules whose key expression includes `key`.
    pub fn rules_for(&self, key: &str) -> Vec<usize> {
        let Ok(k) = KeyExpr::try_from(key) else {
            return Vec::new();
        };
        self.rules
            .iter()
            .enumerate()
            .filter(|(_, r)| r.key.intersects(&k))
            .map(|(i, _)| i)
            .collect()
    }

    /// What to do with sample `n` of a publisher on `key` whose bytes are `bytes`, under the
    /// rules `rules` (from [`Injector::rules_for`]). A pure function of the seed, the rule,
    /// the key, `n` and the bytes (and of which rules are enabled); counts what it decides.
    pub fn plan(&self, rules: &[usize], key: &str, n: u64, bytes: &[u8]) -> SamplePlan {
        let mut p = SamplePlan::default();
        let kh = key_hash(key);
        for &i in rules {
            let Some(r) = self.rules.get(i) else { continue };
            if !r.enabled.load(Ordering::Relaxed) {
                continue;
            }
            let rule = &r.rule;
            if n < rule.from || rule.until.is_some_and(|u| n >= u) {
                continue;
            }
            let mut d = Draws(mix(self.seed ^ mix(i as u64 ^ mix(kh))), n.wrapping_mul(16));
            // one draw per fault kind, always taken, so that one rate never shifts the
            // decisions of another
            let u_drop = d.uniform();
            let u_trunc = d.uniform();
            let u_corrupt = d.uniform();
            let u_dup = d.uniform();
            let u_reorder = d.uniform();
            let u_delay = d.uniform();
            let u_delay_len = d.uniform();
            if p.drop || p.mangle.is_some() {
                continue;
            }
            if u_drop < rule.drop {
                p.drop = true;
                continue;
            }
            if u_trunc < rule.truncate && !bytes.is_empty() {
                let len = d.below(bytes.len());
                p.mangle = Some((Action::Truncate, bytes[..len].to_vec()));
                continue;
            }
            if u_corrupt < rule.corrupt && !bytes.is_empty() {
                let mut b = bytes.to_vec();
                let k = 1 + d.below(4);
                for _ in 0..k {
                    let at = d.below(b.len());
                    b[at] = 0xFF;
                }
                p.mangle = Some((Action::Corrupt, b));
                continue;
            }
            if u_dup < rule.duplicate {
                p.duplicate = true;
            }
            if u_reorder < rule.reorder && p.reorder.is_none() {
                p.reorder = Some(Duration::from_secs_f64(rule.reorder_hold_ms * 1e-3));
            }
            if let Some(dm) = rule.delay_ms {
                if u_delay < rule.delay.unwrap_or(1.0) {
                    let ms = match dm {
                        DelayMs::Fixed(ms) => ms,
                        DelayMs::Uniform([lo, hi]) => lo + (hi - lo) * u_delay_len,
                    };
                    let t = Duration::from_secs_f64(ms * 1e-3);
                    p.delay = Some(p.delay.map_or(t, |old| old.max(t)));
                }
            }
        }
        self.count(key, &p);
        p
    }

    fn count(&self, key: &str, p: &SamplePlan) {
        let mut acts = Vec::new();
        if p.drop {
            acts.push(Action::Drop);
        }
        if let Some((a, _)) = &p.mangle {
            acts.push(*a);
        }
        if p.duplicate {
            acts.push(Action::Duplicate);
        }
        if p.reorder.is_some() {
            acts.push(Action::Reorder);
        }
        if p.delay.is_some() {
            acts.push(Action::Delay);
        }
        if acts.is_empty() {
            return;
        }
        let mut c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        for a in acts {
            *c.entry((key.to_string(), a)).or_insert(0) += 1;
        }
    }

    /// Samples acted on so far, by key and action.
    pub fn counts(&self) -> BTreeMap<(String, Action), u64> {
        self.counts
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Samples of keys matching `key_expr` acted on with `action`.
    pub fn count_of(&self, key_expr: &str, action: Action) -> u64 {
        let Ok(ke) = KeyExpr::try_from(key_expr) else {
            return 0;
        };
        self.counts()
            .into_iter()
            .filter(|((k, a), _)| {
                *a == action && KeyExpr::try_from(k.as_str()).is_ok_and(|k| ke.intersects(&k))
            })
            .map(|(_, n)| n)
            .sum()
    }

    /// Switches rule `i` on or off (out of range: nothing happens).
    pub fn set_enabled(&self, i: usize, enabled: bool) {
        if let Some(r) = self.rules.get(i) {
            r.enabled.store(enabled, Ordering::Relaxed);
        }
    }

    /// Says loudly, once, that faults are injected.
    pub(crate) fn announce(&self, service: &str) {
        if self.announced.swap(true, Ordering::Relaxed) {
            return;
        }
        let rules: Vec<&str> = self.rules.iter().map(|r| r.rule.key.as_str()).collect();
        tracing::warn!(service, seed = self.seed, ?rules, "FAULT INJECTION ACTIVE");
        eprintln!(
            "dom: FAULT INJECTION ACTIVE (seed {}, {} rule(s) on {:?}) — not for a real rig",
            self.seed,
            rules.len(),
            rules
        );
    }

    pub(crate) fn register(&self, service: dom_proto::keys::Service, stats: &Arc<crate::Stats>) {
        self.nodes
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((service, stats.clone()));
    }

    /// The rejection counters of every node declared with this injector, in the order they
    /// were declared (kept after a node is gone, so a test can read them after its run; a
    /// restarted service appears once per start).
    pub fn node_stats(&self) -> Vec<(dom_proto::keys::Service, Arc<crate::Stats>)> {
        self.nodes.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// A handle on an injector installed on a session (for tests and tools).
#[derive(Clone, Debug)]
pub struct FaultHandle(pub Arc<Injector>);

impl FaultHandle {
    /// See [`Injector::set_enabled`].
    pub fn set_enabled(&self, rule: usize, enabled: bool) {
        self.0.set_enabled(rule, enabled);
    }
    /// See [`Injector::count_of`].
    pub fn count_of(&self, key_expr: &str, action: Action) -> u64 {
        self.0.count_of(key_expr, action)
    }
    /// See [`Injector::counts`].
    pub fn counts(&self) -> BTreeMap<(String, Action), u64> {
        self.0.counts()
    }
    /// See [`Injector::node_stats`].
    pub fn node_stats(&self) -> Vec<(dom_proto::keys::Service, Arc<crate::Stats>)> {
        self.0.node_stats()
    }
}

fn installed() -> &'static Mutex<HashMap<String, Arc<Injector>>> {
    static M: OnceLock<Mutex<HashMap<String, Arc<Injector>>>> = OnceLock::new();
    M.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Injects `spec` into every node declared on `session` from now on (the nodes already
/// declared are not affected). Returns a handle on its counters and switches.
pub fn install(session: &zenoh::Session, spec: FaultSpec) -> Result<FaultHandle, FaultSpecError> {
    let inj = Arc::new(Injector::new(spec)?);
    installed()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(session.zid().to_string(), inj.clone());
    Ok(FaultHandle(inj))
}

/// Removes the spec installed on `session` (nodes declared before keep theirs).
pub fn uninstall(session: &zenoh::Session) {
    installed()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .remove(&session.zid().to_string());
}

/// The process-wide spec of [`ENV_VAR`], loaded once. A spec that cannot be used is logged
/// as an error and no faults are injected (a typo must not pass silently, nor take a rig
/// down).
fn from_env() -> Option<Arc<Injector>> {
    static ENV: OnceLock<Option<Arc<Injector>>> = OnceLock::new();
    ENV.get_or_init(|| {
        let path = std::env::var_os(ENV_VAR)?;
        if path.is_empty() {
            return None;
        }
        match FaultSpec::load(Path::new(&path)).and_then(Injector::new) {
            Ok(inj) => Some(Arc::new(inj)),
            Err(e) => {
                tracing::error!(error = %e, "{ENV_VAR} is set but unusable: no faults injected");
                eprintln!("dom: {ENV_VAR} is set but unusable, no faults injected: {e}");
                None
            }
        }
    })
    .clone()
}

/// The injector for a node on `session`: the one installed on it, else the process's
/// [`ENV_VAR`] one, else none.
pub(crate) fn for_session(session: &zenoh::Session) -> Option<Arc<Injector>> {
    let own = installed()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get(&session.zid().to_string())
        .cloned();
    own.or_else(from_env)
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEY: &str = "dom/@v1/t/plant/observation";

    fn inj(rule: Rule, seed: u64) -> Injector {
        Injector::new(FaultSpec {
            seed,
            rules: vec![rule],
        })
        .unwrap()
    }

    fn sample(n: u64) -> Vec<u8> {
        format!(r#"{{"v":1,"schema":"dom.X","seq":{n},"stamp_ns":0,"body":{{"a":"é"}}}}"#)
            .into_bytes()
    }

    fn rate(i: &Injector, n: u64, f: impl Fn(&SamplePlan) -> bool) -> f64 {
        let rules = i.rules_for(KEY);
        (0..n)
            .filter(|&k| f(&i.plan(&rules, KEY, k, &sample(k))))
            .count() as f64
            / n as f64
    }

    #[test]
    fn rates_are_within_tolerance_for_every_seed() {
        for seed in 0..5 {
            let mut r = Rule::on("dom/@v1/*/plant/observation");
            r.drop = 0.1;
            r.duplicate = 0.3;
            r.corrupt = 0.05;
            let i = inj(r, seed);
            let n = 20_000;
            // 4 standard deviations of a binomial rate
            let tol = |p: f64| 4.0 * (p * (1.0 - p) / n as f64).sqrt();
            let drop = rate(&i, n, |p| p.drop);
            assert!((drop - 0.1).abs() < tol(0.1), "seed {seed}: drop {drop}");
            // corruptions are drawn among the samples not dropped, duplicates among those
            // neither dropped nor corrupted
            let dup = rate(&i, n, |p| p.duplicate);
            let want = 0.9 * 0.95 * 0.3;
            assert!((dup - want).abs() < tol(want), "seed {seed}: dup {dup}");
            let cor = rate(&i, n, |p| p.mangle.is_some());
            assert!((cor - 0.9 * 0.05).abs() < tol(0.045), "seed {seed}: {cor}");
        }
    }

    #[test]
    fn decisions_depend_on_seed_key_and_sample_only() {
        let mut r = Rule::on("dom/@v1/**");
        r.drop = 0.3;
        r.truncate = 0.2;
        r.delay_ms = Some(DelayMs::Uniform([10.0, 50.0]));
        r.delay = Some(0.5);
        let a = inj(r.clone(), 42);
        let b = inj(r.clone(), 42);
        let rules = a.rules_for(KEY);
        // b sees the samples in another order, interleaved with another key's
        let mut other = Vec::new();
        for k in (0..500).rev() {
            other.push(b.plan(&rules, "dom/@v1/t/regulation/command", k, &sample(k)));
        }
        let from_b: Vec<SamplePlan> = {
            let mut v: Vec<(u64, SamplePlan)> = (0..500)
                .rev()
                .map(|k| (k, b.plan(&rules, KEY, k, &sample(k))))
                .collect();
            v.sort_by_key(|(k, _)| *k);
            v.into_iter().map(|(_, p)| p).collect()
        };
        let from_a: Vec<SamplePlan> = (0..500)
            .map(|k| a.plan(&rules, KEY, k, &sample(k)))
            .collect();
        assert_eq!(from_a, from_b);
        let from_other: Vec<SamplePlan> = other.into_iter().rev().collect();
        assert_ne!(from_a, from_other, "another key draws other decisions");
        let c = inj(r, 43);
        let from_c: Vec<SamplePlan> = (0..500)
            .map(|k| c.plan(&rules, KEY, k, &sample(k)))
            .collect();
        assert_ne!(from_a, from_c, "another seed draws other decisions");
        assert_eq!(a.counts(), {
            let mut m = b.counts();
            m.retain(|(k, _), _| k == KEY);
            m
        });
    }

    #[test]
    fn mangled_bytes_never_decode() {
        let mut r = Rule::on(KEY);
        r.corrupt = 0.5;
        r.truncate = 0.5;
        let i = inj(r, 1);
        let rules = i.rules_for(KEY);
        let mut mangled = 0;
        for k in 0..2000 {
            let bytes = sample(k);
            assert!(serde_json::from_slice::<serde_json::Value>(&bytes).is_ok());
            let p = i.plan(&rules, KEY, k, &bytes);
            if let Some((_, b)) = &p.mangle {
                mangled += 1;
                assert_ne!(*b, bytes);
                assert!(
                    serde_json::from_slice::<serde_json::Value>(b).is_err(),
                    "{}",
                    String::from_utf8_lossy(b)
                );
                assert_eq!(p.fate(), Fate::Lost);
            }
        }
        assert!(mangled > 1500, "{mangled}");
    }

    #[test]
    fn windows_keys_and_switches_limit_the_rule() {
        let mut r = Rule::on("dom/@v1/*/actuation/arm/*/command");
        r.drop = 1.0;
        r.from = 10;
        r.until = Some(20);
        let i = inj(r, 0);
        assert!(i.rules_for("dom/@v1/t/plant/observation").is_empty());
        let key = "dom/@v1/t/actuation/arm/left/command";
        let rules = i.rules_for(key);
        assert_eq!(rules, vec![0]);
        let dropped: Vec<u64> = (0..30)
            .filter(|&k| i.plan(&rules, key, k, b"{}").drop)
            .collect();
        assert_eq!(dropped, (10..20).collect::<Vec<_>>());
        assert_eq!(i.count_of("dom/@v1/**", Action::Drop), 10);
        i.set_enabled(0, false);
        assert!(!i.plan(&rules, key, 15, b"{}").drop);
    }

    #[test]
    fn fixed_and_random_delays() {
        let mut r = Rule::on(KEY);
        r.delay_ms = Some(DelayMs::Fixed(120.0));
        let i = inj(r.clone(), 0);
        let rules = i.rules_for(KEY);
        for k in 0..50 {
            let p = i.plan(&rules, KEY, k, b"{}");
            assert_eq!(p.delay, Some(Duration::from_millis(120)));
            assert_eq!(p.fate(), Fate::Late);
        }
        r.delay_ms = Some(DelayMs::Uniform([20.0, 60.0]));
        r.delay = Some(0.5);
        let i = inj(r, 0);
        let d: Vec<Duration> = (0..2000)
            .filter_map(|k| i.plan(&rules, KEY, k, b"{}").delay)
            .collect();
        assert!((900..1100).contains(&d.len()), "{}", d.len());
        let lo = d.iter().min().unwrap().as_secs_f64();
        let hi = d.iter().max().unwrap().as_secs_f64();
        assert!(
            (0.020..0.022).contains(&lo) && hi <= 0.060 && hi > 0.058,
            "{lo} {hi}"
        );
    }

    #[test]
    fn bad_specs_are_refused_with_the_rule() {
        let mut r = Rule::on(KEY);
        r.drop = 1.5;
        assert!(matches!(
            Injector::new(FaultSpec {
                seed: 0,
                rules: vec![r]
            }),
            Err(FaultSpecError::Fraction {
                rule: 0,
                field: "drop",
                ..
            })
        ));
        let r = Rule::on("dom/@v1/**/");
        assert!(matches!(
            Injector::new(FaultSpec {
                seed: 0,
                rules: vec![r]
            }),
            Err(FaultSpecError::Key { rule: 0, .. })
        ));
        let mut r = Rule::on(KEY);
        r.delay_ms = Some(DelayMs::Uniform([50.0, 10.0]));
        assert!(Injector::new(FaultSpec {
            seed: 0,
            rules: vec![r]
        })
        .is_err());
    }

    #[test]
    fn specs_parse_from_toml_and_json() {
        let dir = std::env::temp_dir().join(format!("dom-faults-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let t = dir.join("f.toml");
        std::fs::write(
            &t,
            "seed = 3\n[[rules]]\nkey = \"dom/@v1/*/plant/observation\"\ndrop = 0.1\ndelay_ms = [10, 20]\n[[rules]]\nkey = \"dom/@v1/**\"\ndelay_ms = 5\n",
        )
        .unwrap();
        let s = FaultSpec::load(&t).unwrap();
        assert_eq!(s.seed, 3);
        assert_eq!(s.rules[0].delay_ms, Some(DelayMs::Uniform([10.0, 20.0])));
        assert_eq!(s.rules[1].delay_ms, Some(DelayMs::Fixed(5.0)));
        let j = dir.join("f.json");
        std::fs::write(&j, serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(FaultSpec::load(&j).unwrap(), s);
        std::fs::write(&t, "seed = 3\n[[rules]]\nkey = \"x\"\ndorp = 0.1\n").unwrap();
        assert!(matches!(
            FaultSpec::load(&t),
            Err(FaultSpecError::Toml { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn publishers_reorder_duplicate_delay_and_drop_in_order() {
        use crate::typed::RpcFailure;
        use dom_proto::keys::{Keys, Service};
        let session = zenoh::open(crate::embedded_config().unwrap())
            .await
            .unwrap();
        let keys = Keys::new(&format!("faults-unit-{}", std::process::id())).unwrap();
        let key = keys.topic(Service::Plant, "observation");
        let window = |n: u64| {
            let mut r = Rule::on(key.clone());
            r.from = n;
            r.until = Some(n + 1);
            r
        };
        let mut rules = Vec::new();
        let mut r = window(2);
        r.reorder = 1.0; // held, sent right after sample 3
        rules.push(r);
        let mut r = window(5);
        r.duplicate = 1.0;
        rules.push(r);
        let mut r = window(7);
        r.drop = 1.0;
        rules.push(r);
        let mut r = window(8);
        r.delay_ms = Some(DelayMs::Fixed(150.0)); // overtaken by sample 9
        rules.push(r);
        let mut r = window(9);
        r.reorder = 1.0; // no sample follows: sent after its hold time
        r.reorder_hold_ms = 50.0;
        rules.push(r);
        let handle = install(&session, FaultSpec { seed: 0, rules }).unwrap();
        let node = crate::Node::on_session(session.clone(), keys.clone(), Service::Plant)
            .await
            .unwrap();
        let reader = crate::Node::on_session(session.clone(), keys.clone(), Service::Perception)
            .await
            .unwrap();
        let raw = session.declare_subscriber(key.clone()).await.unwrap();
        let mut typed = reader.subscriber::<RpcFailure>(key.clone()).await.unwrap();
        let p = node
            .publisher::<RpcFailure>(key.clone(), crate::Qos::Command)
            .await
            .unwrap();
        let body = RpcFailure {
            kind: dom_proto::msg::RpcFailureKind::Internal,
            message: "m".into(),
        };
        let mut fates = Vec::new();
        let mut first = None;
        for _ in 0..10 {
            let sent = p.put_traced(0, &body).await.unwrap();
            first.get_or_insert(sent.seq);
            fates.push(sent.fate);
        }
        use Fate::*;
        assert_eq!(
            fates,
            [
                Delivered, Delivered, Late, Delivered, Delivered, Delivered, Delivered, Lost, Late,
                Late
            ]
        );
        let first = first.unwrap();
        let mut order = Vec::new();
        while order.len() < 10 {
            let s = tokio::time::timeout(Duration::from_secs(5), raw.recv_async())
                .await
                .expect("every sample not dropped arrives")
                .unwrap();
            let e = dom_proto::wire::decode::<RpcFailure>(&s.payload().to_bytes()).unwrap();
            order.push(e.seq - first);
        }
        assert_eq!(order, [0, 1, 3, 2, 4, 5, 5, 6, 9, 8]);
        // a typed subscriber takes each seq once and in order: the late 2, the copy of 5 and
        // the overtaken 8 are refused as stale, and counted
        let mut got = Vec::new();
        while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(300), typed.recv()).await
        {
            got.push(r.msg.seq - first);
        }
        assert_eq!(got, [0, 1, 3, 4, 5, 6, 9]);
        assert_eq!(reader.stats().rejected_on(&key).get("stale"), Some(&3));
        assert_eq!(handle.count_of(&key, Action::Reorder), 2);
        assert_eq!(handle.count_of(&key, Action::Drop), 1);
        // both nodes registered their counters with the injector
        let services: Vec<Service> = handle.node_stats().iter().map(|(s, _)| *s).collect();
        assert_eq!(services, [Service::Plant, Service::Perception]);
        uninstall(&session);
    }
}
