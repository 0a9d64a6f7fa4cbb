//! Helpers shared by the contract and end-to-end tests: an embedded session per test, a rig
//! name per test (so tests never see each other's traffic), and the shipped scenarios.

use dom_proto::keys::Keys;
use dom_proto::Scenario;
use std::sync::atomic::{AtomicU64, Ordering};

/// A fresh embedded session (peer, no network).
pub async fn session() -> zenoh::Session {
    zenoh::open(dom_runtime::embedded_config().expect("the embedded config is valid"))
        .await
        .expect("an embedded session opens")
}

/// Keys of a rig no other test uses.
pub fn fresh_keys(prefix: &str) -> Keys {
    static N: AtomicU64 = AtomicU64::new(0);
    Keys::new(&format!(
        "{prefix}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
    .expect("test rig names are valid")
}

/// A scenario of sim/scenarios by file stem.
pub fn scenario(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../sim/scenarios/{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A scenario from TOML text (a test's own scene).
pub fn scenario_toml(text: &str) -> Scenario {
    Scenario::from_toml_str(text).unwrap_or_else(|e| panic!("test scenario: {e}"))
}

/// A fresh embedded session and the keys of a rig of its own: where a contract test starts.
pub async fn rig(prefix: &str) -> (zenoh::Session, Keys) {
    (session().await, fresh_keys(prefix))
}

/// How long [`start_service`] waits for a service's liveliness token.
pub const STARTUP_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(30);

/// A service under test, alive, as [`start_service`] started it: the stats of its node, its
/// shutdown token and its task (what its serve function returns).
pub struct Served<R> {
    pub stats: std::sync::Arc<dom_runtime::Stats>,
    pub shutdown: dom_runtime::Shutdown,
    task: tokio::task::JoinHandle<R>,
}

impl<R> Served<R> {
    /// Triggers the shutdown and returns what the service's task returned (fails the test
    /// when it panicked).
    pub async fn stop(self) -> R {
        self.shutdown.trigger();
        self.task
            .await
            .unwrap_or_else(|e| panic!("a service task panicked: {e}"))
    }
}

/// Declares a node of `service` on `session` for the rig `keys`, spawns `run(node, stop)` (a
/// service's serve function; it must stop on `stop`) and waits until the service is alive
/// (failing the test after [`STARTUP_TIMEOUT`]). Probes that must see the service's first
/// samples are declared before this.
pub async fn start_service<F, Fut>(
    session: &zenoh::Session,
    keys: &Keys,
    service: dom_proto::keys::Service,
    run: F,
) -> Served<Fut::Output>
where
    F: FnOnce(dom_runtime::Node, dom_runtime::Shutdown) -> Fut,
    Fut: std::future::Future + Send + 'static,
    Fut::Output: Send + 'static,
{
    let node = dom_runtime::Node::on_session(session.clone(), keys.clone(), service)
        .await
        .unwrap_or_else(|e| panic!("a {service} node declares: {e}"));
    let stats = node.stats().clone();
    let shutdown = dom_runtime::Shutdown::new();
    let task = tokio::spawn(run(node, shutdown.clone()));
    assert!(
        dom_runtime::wait_alive(session, keys, service, STARTUP_TIMEOUT).await,
        "{service} did not come up"
    );
    Served {
        stats,
        shutdown,
        task,
    }
}

/// How many unread samples a [`Probe::new`] keeps.
pub const PROBE_CAPACITY: usize = 256;

/// The unread samples of a [`Probe`]: filled by its Zenoh callback, the oldest dropped (and
/// counted) when full.
struct ProbeQueue {
    samples: std::sync::Mutex<std::collections::VecDeque<zenoh::sample::Sample>>,
    capacity: usize,
    dropped: AtomicU64,
    ready: tokio::sync::Notify,
}

impl ProbeQueue {
    fn push(&self, s: zenoh::sample::Sample) {
        {
            let mut q = self.samples.lock().unwrap_or_else(|e| e.into_inner());
            if q.len() >= self.capacity {
                q.pop_front();
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(s);
        }
        self.ready.notify_one();
    }

    fn pop(&self) -> Option<zenoh::sample::Sample> {
        self.samples
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop_front()
    }

    async fn recv(&self) -> zenoh::sample::Sample {
        loop {
            if let Some(s) = self.pop() {
                return s;
            }
            // a push between the pop and here leaves a permit: this returns at once
            self.ready.notified().await;
        }
    }
}

/// The state of `arm` as the plant would report it: at rest, nothing accepted yet.
pub fn arm_state(
    arm: dom_proto::scenario::ArmName,
    ee_px: dom_proto::Point,
    mode: dom_proto::msg::ArmMode,
    estop: bool,
) -> dom_proto::msg::ArmState {
    dom_proto::msg::ArmState {
        arm,
        mode,
        estop,
        ee_px,
        ee_base_m: [0.0; 2],
        velocity_m_s: [0.0; 2],
        commanded_m_s: [0.0; 2],
        pull_limited: false,
        last_seq: None,
        accepted: 0,
        rejects: Default::default(),
        last_reject: None,
    }
}

/// A raw subscriber of one key that checks every sample as any client would: its Zenoh
/// encoding is `application/json;<schema>` and its payload decodes, with the one decoder of
/// dom-proto, as a valid `T`. A sample that fails either check fails the test.
///
/// A probe never blocks the publisher. In-process delivery is a function call in the
/// publisher's `put`, so a bounded queue that blocks when full (Zenoh's default FIFO) would
/// stall the publishing service, and with it the stack on the shared session, as soon as a
/// test that reads this probe only now and then let it fill up. Instead, when its queue is
/// full the oldest unread sample is dropped and counted ([`Probe::dropped`]).
pub struct Probe<T> {
    key: String,
    queue: std::sync::Arc<ProbeQueue>,
    /// Declared callback subscriber; dropping it undeclares it.
    _sub: zenoh::pubsub::Subscriber<()>,
    _t: std::marker::PhantomData<fn() -> T>,
}

impl<T: dom_proto::wire::Message> Probe<T> {
    /// Subscribes to `key` (wildcards allowed), keeping the newest [`PROBE_CAPACITY`] unread
    /// samples.
    pub async fn new(session: &zenoh::Session, key: String) -> Probe<T> {
        Probe::deep(session, key, PROBE_CAPACITY).await
    }

    /// Subscribes to `key` keeping the newest `capacity` unread samples: for a probe that is
    /// read only now and then during a run and must still see (nearly) every sample.
    pub async fn deep(session: &zenoh::Session, key: String, capacity: usize) -> Probe<T> {
        assert!(capacity > 0, "{key}: a probe keeps at least one sample");
        let queue = std::sync::Arc::new(ProbeQueue {
            samples: std::sync::Mutex::new(std::collections::VecDeque::new()),
            capacity,
            dropped: AtomicU64::new(0),
            ready: tokio::sync::Notify::new(),
        });
        let q = queue.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |s| q.push(s))
            .await
            .unwrap_or_else(|e| panic!("subscribing to {key}: {e}"));
        Probe {
            key,
            queue,
            _sub: sub,
            _t: std::marker::PhantomData,
        }
    }

    /// How many samples were dropped unread because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped.load(Ordering::Relaxed)
    }

    fn check(&self, s: &zenoh::sample::Sample) -> dom_proto::wire::Envelope<T> {
        let expected = dom_runtime::typed::encoding_of::<T>();
        assert_eq!(
            s.encoding(),
            &expected,
            "{}: encoding of a {} sample",
            s.key_expr(),
            T::SCHEMA
        );
        let env = dom_proto::wire::decode::<T>(&s.payload().to_bytes()).unwrap_or_else(|e| {
            panic!(
                "{}: a published {} does not decode: {e}",
                s.key_expr(),
                T::SCHEMA
            )
        });
        assert_eq!(env.schema, T::SCHEMA);
        assert_eq!(env.v, dom_proto::wire::SCHEMA_VERSION);
        env
    }

    /// The next sample within `timeout` (`None` when nothing came).
    pub async fn next_within(
        &self,
        timeout: std::time::Duration,
    ) -> Option<dom_proto::wire::Envelope<T>> {
        tokio::time::timeout(timeout, self.queue.recv())
            .await
            .ok()
            .map(|s| self.check(&s))
    }

    /// The next sample, failing the test when none comes within `timeout`.
    pub async fn next(&self, timeout: std::time::Duration) -> dom_proto::wire::Envelope<T> {
        self.next_within(timeout)
            .await
            .unwrap_or_else(|| panic!("{}: no {} within {timeout:?}", self.key, T::SCHEMA))
    }

    /// The next sample with its key.
    pub async fn next_keyed(
        &self,
        timeout: std::time::Duration,
    ) -> (String, dom_proto::wire::Envelope<T>) {
        match tokio::time::timeout(timeout, self.queue.recv()).await {
            Ok(s) => (s.key_expr().as_str().to_string(), self.check(&s)),
            Err(_) => panic!("{}: no {} within {timeout:?}", self.key, T::SCHEMA),
        }
    }

    /// Every sample already queued.
    pub fn drain(&self) -> Vec<dom_proto::wire::Envelope<T>> {
        let mut out = Vec::new();
        while let Some(s) = self.queue.pop() {
            out.push(self.check(&s));
        }
        out
    }
}

/// Publishes raw bytes on `key`, as a careless or hostile client could.
pub async fn put_raw(session: &zenoh::Session, key: &str, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .await
        .unwrap_or_else(|e| panic!("put on {key}: {e}"));
}

/// Publishes `body` in a well-formed envelope with the given seq and stamp, with the
/// encoding of `T`.
pub async fn put_msg<T: dom_proto::wire::Message>(
    session: &zenoh::Session,
    key: &str,
    seq: u64,
    stamp_ns: u64,
    body: &T,
) {
    session
        .put(key, dom_proto::wire::encode(seq, stamp_ns, body))
        .encoding(dom_runtime::typed::encoding_of::<T>())
        .await
        .unwrap_or_else(|e| panic!("put on {key}: {e}"));
}

/// A valid envelope of `body` with its schema version replaced by `v`.
pub fn with_version<T: dom_proto::wire::Message>(v: u32, seq: u64, body: &T) -> Vec<u8> {
    let mut j: serde_json::Value =
        serde_json::from_slice(&dom_proto::wire::encode(seq, 0, body)).expect("our own JSON");
    j["v"] = serde_json::Value::from(v);
    serde_json::to_vec(&j).expect("JSON re-encodes")
}

/// Sends raw bytes to a queryable and returns whether the first reply is a success (`true`)
/// or an error (`false`); fails the test when nothing answers.
pub async fn raw_query(session: &zenoh::Session, key: &str, payload: Vec<u8>) -> bool {
    let replies = session
        .get(key)
        .payload(payload)
        .timeout(std::time::Duration::from_secs(20))
        .await
        .unwrap_or_else(|e| panic!("query on {key}: {e}"));
    let reply = replies
        .recv_async()
        .await
        .unwrap_or_else(|_| panic!("{key}: the service answers even bad requests"));
    reply.result().is_ok()
}

/// The rejection counters of a node's stats, by kind, as `(kind, count)` pairs (for
/// readable assertions).
pub fn rejects(stats: &dom_runtime::Stats) -> Vec<(String, u64)> {
    stats.rejected_by_kind().into_iter().collect()
}

/// `(kind, count)` pairs from literals.
pub fn kinds(pairs: &[(&str, u64)]) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = pairs.iter().map(|(k, n)| (k.to_string(), *n)).collect();
    v.sort();
    v
}

// --- fault tests --------------------------------------------------------------------------

/// A service as the fault tests run it: a task that can be stopped cleanly or killed.
type ServiceTask = tokio::task::JoinHandle<Result<(), String>>;

/// The plant and every service of a closed loop on one session, each its own task, so that
/// a test can kill one (abort its task mid-await, as a crash would: its subscribers, its
/// queryables and its liveliness token go away) and start it again — what `dom run` does,
/// without its driver.
pub struct Stack {
    pub session: zenoh::Session,
    pub keys: Keys,
    pub scenario: Scenario,
    pub clock: dom_proto::scenario::ClockKind,
    pub seed: u64,
    /// Lockstep: how long the plant waits for the commands of a frame
    /// ([`dom_sim::service::PlantOptions::lockstep_timeout`]; the plant's default unless set
    /// before the plant starts).
    pub lockstep_timeout: std::time::Duration,
    tasks: Vec<(dom_proto::keys::Service, dom_runtime::Shutdown, ServiceTask)>,
    errors: Vec<String>,
}

/// The services of a closed loop in the order `dom run` starts them (the plant last).
pub use dom_cli::registry::CLOSED_LOOP as PIPELINE;

impl Stack {
    /// A stack of nothing yet on `session` (install faults on it first, if any).
    pub fn new(
        session: zenoh::Session,
        keys: Keys,
        scenario: Scenario,
        clock: dom_proto::scenario::ClockKind,
    ) -> Stack {
        let seed = scenario.run.seed;
        let lockstep_timeout = dom_sim::service::PlantOptions::new(clock, seed).lockstep_timeout;
        Stack {
            session,
            keys,
            scenario,
            clock,
            seed,
            lockstep_timeout,
            tasks: Vec::new(),
            errors: Vec::new(),
        }
    }

    /// Starts every service of [`PIPELINE`] in order, each alive before the next.
    pub async fn start_all(&mut self) {
        for s in PIPELINE {
            self.start(s).await;
        }
    }

    /// Starts `service` (the real one) and waits until it is alive.
    pub async fn start(&mut self, service: dom_proto::keys::Service) {
        let node = dom_runtime::Node::on_session(self.session.clone(), self.keys.clone(), service)
            .await
            .expect("a node declares");
        let opts = dom_cli::registry::LoopOptions {
            clock: Some(self.clock),
            seed: Some(self.seed),
            lockstep_timeout: Some(self.lockstep_timeout),
            ..dom_cli::registry::LoopOptions::of(self.scenario.clone())
        };
        let stop = dom_runtime::Shutdown::new();
        let st = stop.clone();
        let task = tokio::spawn(async move {
            dom_cli::registry::serve_loop(&node, &opts, st)
                .await
                .map_err(|e| e.to_string())
        });
        self.push_alive(service, stop, task).await;
    }

    /// Starts a stand-in for `service` (e.g. a planner that reports when a request comes):
    /// `run` gets the shutdown token it must stop on, and must announce itself alive.
    pub async fn start_custom<F, Fut>(&mut self, service: dom_proto::keys::Service, run: F)
    where
        F: FnOnce(dom_runtime::Shutdown) -> Fut,
        Fut: std::future::Future<Output = Result<(), String>> + Send + 'static,
    {
        let stop = dom_runtime::Shutdown::new();
        let task = tokio::spawn(run(stop.clone()));
        self.push_alive(service, stop, task).await;
    }

    /// Keeps `task` as `service` and waits (up to 30 s) for its liveliness token.
    async fn push_alive(
        &mut self,
        service: dom_proto::keys::Service,
        stop: dom_runtime::Shutdown,
        task: ServiceTask,
    ) {
        self.tasks.push((service, stop, task));
        assert!(
            dom_runtime::wait_alive(
                &self.session,
                &self.keys,
                service,
                std::time::Duration::from_secs(30)
            )
            .await,
            "{service} did not come up"
        );
    }

    /// Kills `service`: aborts its task and waits until it is gone (nothing of it is left on
    /// the session). A task that had already ended with an error keeps that error.
    pub async fn kill(&mut self, service: dom_proto::keys::Service) {
        let mut keep = Vec::new();
        for (s, stop, t) in std::mem::take(&mut self.tasks) {
            if s == service {
                t.abort();
                match t.await {
                    Ok(Err(e)) => self.errors.push(format!("{s}: {e}")),
                    Err(e) if e.is_panic() => self.errors.push(format!("{s} panicked: {e}")),
                    _ => {}
                }
            } else {
                keep.push((s, stop, t));
            }
        }
        self.tasks = keep;
    }

    /// Stops `service` gracefully (its shutdown token, as `dom serve` does on SIGTERM) and
    /// waits up to 10 s for its task to end; an error, a panic or a task that does not end
    /// is kept for [`Stack::shutdown`].
    pub async fn stop(&mut self, service: dom_proto::keys::Service) {
        let mut keep = Vec::new();
        for (s, stop, t) in std::mem::take(&mut self.tasks) {
            if s == service {
                stop.trigger();
                match tokio::time::timeout(std::time::Duration::from_secs(10), t).await {
                    Ok(Ok(Ok(()))) => {}
                    Ok(Ok(Err(e))) => self.errors.push(format!("{s}: {e}")),
                    Ok(Err(e)) => self.errors.push(format!("{s} panicked: {e}")),
                    Err(_) => self.errors.push(format!("{s} did not stop")),
                }
            } else {
                keep.push((s, stop, t));
            }
        }
        self.tasks = keep;
    }

    /// Whether a service task has ended by itself (an error or a panic: services run until
    /// told to stop).
    pub fn ended(&self) -> Vec<dom_proto::keys::Service> {
        self.tasks
            .iter()
            .filter(|(_, _, t)| t.is_finished())
            .map(|(s, _, _)| *s)
            .collect()
    }

    /// Stops every service (plant first) and returns what went wrong: errors, panics and
    /// services that did not stop within 10 s.
    pub async fn shutdown(mut self) -> Vec<String> {
        let mut tasks = std::mem::take(&mut self.tasks);
        tasks.reverse();
        for (_, stop, _) in &tasks {
            stop.trigger();
        }
        for (s, _, t) in tasks {
            match tokio::time::timeout(std::time::Duration::from_secs(10), t).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(e))) => self.errors.push(format!("{s}: {e}")),
                Ok(Err(e)) => self.errors.push(format!("{s} panicked: {e}")),
                Err(_) => self.errors.push(format!("{s} did not stop")),
            }
        }
        self.errors
    }
}

/// Queries a plant or regulation queryable; fails the test when it does not answer.
pub async fn rpc<Req: dom_proto::wire::Message, Rep: dom_proto::wire::Message>(
    session: &zenoh::Session,
    key: &str,
    req: &Req,
) -> Rep {
    dom_runtime::typed::query::<Req, Rep>(session, key, 0, req, std::time::Duration::from_secs(20))
        .await
        .unwrap_or_else(|e| panic!("{key}: {e}"))
        .body
}

/// Engages or releases the e-stop; the arms as the plant reports them right after.
pub async fn estop(
    session: &zenoh::Session,
    keys: &Keys,
    engage: bool,
) -> Vec<dom_proto::msg::ArmState> {
    use dom_proto::msg::plant::{EstopRequest, PlantReply};
    rpc::<EstopRequest, PlantReply>(session, &keys.estop_rpc(), &EstopRequest { engage })
        .await
        .arms
}

/// Clears the fault of `arm` and enables it (also after an e-stop release).
pub async fn clear_fault(
    session: &zenoh::Session,
    keys: &Keys,
    arm: dom_proto::scenario::ArmName,
) -> Vec<dom_proto::msg::ArmState> {
    use dom_proto::msg::plant::{ClearFaultRequest, PlantReply};
    rpc::<ClearFaultRequest, PlantReply>(
        session,
        &keys.clear_fault_rpc(),
        &ClearFaultRequest { arm },
    )
    .await
    .arms
}

/// Asks regulation to pause, resume, stop or replan; its status after the request.
pub async fn control(
    session: &zenoh::Session,
    keys: &Keys,
    action: dom_proto::msg::ControlAction,
) -> dom_proto::msg::RegulationStatus {
    use dom_proto::msg::{ControlReply, ControlRequest};
    rpc::<ControlRequest, ControlReply>(session, &keys.regulation_rpc(), &ControlRequest { action })
        .await
        .status
}

/// Speed of an arm as it reports it, m/s.
pub fn speed(s: &dom_proto::msg::ArmState) -> f64 {
    s.velocity_m_s[0].hypot(s.velocity_m_s[1])
}

/// Samples of `probe` until `cond` holds for one, within `timeout`; that sample, or `None`.
pub async fn wait_for<T: dom_proto::wire::Message>(
    probe: &Probe<T>,
    timeout: std::time::Duration,
    mut cond: impl FnMut(&dom_proto::wire::Envelope<T>) -> bool,
) -> Option<dom_proto::wire::Envelope<T>> {
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if left.is_zero() {
            return None;
        }
        match probe.next_within(left).await {
            Some(e) if cond(&e) => return Some(e),
            Some(_) => {}
            None => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::msg::VelocityCommand;
    use std::time::Duration;

    /// A probe nobody reads does not block its publisher: past its capacity the oldest
    /// samples go (counted), the newest stay, in order, and it keeps working.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_full_probe_drops_the_oldest_and_never_blocks_the_publisher() {
        let (session, keys) = rig("probe").await;
        let key = keys.velocity_command();
        let probe = Probe::<VelocityCommand>::deep(&session, key.clone(), 10).await;
        let c = VelocityCommand::zero(&[]);
        // on a thread of its own, so that a blocked publisher fails the test instead of
        // hanging it (a blocked worker would also hang the runtime's shutdown)
        let (done, finished) = tokio::sync::oneshot::channel();
        {
            let (session, key, c) = (session.clone(), key.clone(), c.clone());
            std::thread::spawn(move || {
                let rt = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .expect("a runtime for the publisher");
                rt.block_on(async {
                    for seq in 1..=25 {
                        put_msg(&session, &key, seq, 0, &c).await;
                    }
                });
                let _ = done.send(());
            });
        }
        tokio::time::timeout(Duration::from_secs(10), finished)
            .await
            .expect("the publisher is not blocked by a full probe")
            .expect("the publisher thread ends");
        assert_eq!(probe.dropped(), 15);
        let seqs: Vec<u64> = probe.drain().iter().map(|e| e.seq).collect();
        assert_eq!(
            seqs,
            (16..=25).collect::<Vec<u64>>(),
            "the newest, in order"
        );
        assert!(probe.next_within(Duration::from_millis(50)).await.is_none());
        put_msg(&session, &key, 26, 0, &c).await;
        assert_eq!(probe.next(Duration::from_secs(5)).await.seq, 26);
        assert_eq!(probe.dropped(), 15);
    }

    /// A [`Probe::new`] keeps [`PROBE_CAPACITY`] samples; a waiting `next` gets one published
    /// after it began waiting.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_probe_keeps_its_capacity_and_wakes_a_waiting_reader() {
        let (session, keys) = rig("probe-new").await;
        let key = keys.velocity_command();
        let probe = Probe::<VelocityCommand>::new(&session, key.clone()).await;
        let c = VelocityCommand::zero(&[]);
        let n = PROBE_CAPACITY as u64;
        for seq in 1..=n + 1 {
            put_msg(&session, &key, seq, 0, &c).await;
        }
        assert_eq!(probe.dropped(), 1);
        assert_eq!(probe.drain().len(), PROBE_CAPACITY);
        let late = {
            let (session, key, c) = (session.clone(), key.clone(), c.clone());
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_millis(100)).await;
                put_msg(&session, &key, n + 2, 0, &c).await;
            })
        };
        assert_eq!(probe.next(Duration::from_secs(5)).await.seq, n + 2);
        late.await.unwrap();
    }
}
