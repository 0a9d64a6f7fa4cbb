//! The distributed deployment's access control (deploy/zenoh/router.json5 with the clients'
//! deploy/zenoh/client-<user>.json5 and users.txt), in process: a router session opened from
//! the shipped config on a loopback port, and one client session per user with its shipped
//! credentials. Each claim of docs/deployment.md ("Access control") is tested with a positive control (the owner's put
//! or reply arrives), so a test that waits too little fails instead of passing:
//!
//! * only `plant` puts on `plant/**`, only `actuation` on `actuation/**`, perception and
//!   regulation on their own topics; target, planner, transfer, recorder, dashboard, foxglove,
//!   monitor and intruder put nothing anywhere;
//! * a queryable is honoured only on its service's own rpc keys (`<service>/rpc/**`): nobody
//!   else can answer the planner's queries with a forged plan;
//! * only regulation queries, and only the planning services.
//!
//! Wall-clock waits: [`SETTLE`] after declaring (for the declarations to reach the router)
//! and [`COLLECT`] for the samples and replies; both are margins for a loaded 2-core machine
//! (on loopback everything arrives within a few ms).
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::{Config, Session};

/// Time for declarations (subscribers, queryables) to propagate through the router.
const SETTLE: Duration = Duration::from_millis(1500);
/// Time to collect puts, and the timeout of each query.
const COLLECT: Duration = Duration::from_millis(2000);
/// The rig of the test's keys.
const RIG: &str = "acltest";

const USERS: [&str; 12] = [
    "plant",
    "perception",
    "target",
    "planner",
    "transfer",
    "regulation",
    "actuation",
    "recorder",
    "dashboard",
    "foxglove",
    "monitor",
    "intruder",
];

fn zenoh_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/zenoh")
}

fn insert(c: &mut Config, key: &str, value: &str) {
    c.insert_json5(key, value)
        .unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    l.local_addr().expect("local addr").port()
}

/// The shipped router config, listening on loopback `port`, with the shipped dictionary.
async fn router(port: u16) -> Session {
    let dir = zenoh_dir();
    let mut c = Config::from_file(dir.join("router.json5")).expect("router.json5 loads");
    insert(
        &mut c,
        "listen/endpoints",
        &format!("[\"tcp/127.0.0.1:{port}\"]"),
    );
    let users = dir.join("users.txt");
    insert(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        &format!("\"{}\"", users.display()),
    );
    zenoh::open(c).await.expect("router opens")
}

/// `user`'s shipped client config, connected to the router on `port`.
async fn client(user: &str, port: u16) -> Session {
    let path = zenoh_dir().join(format!("client-{user}.json5"));
    let mut c = Config::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    insert(
        &mut c,
        "connect/endpoints",
        &format!("[\"tcp/127.0.0.1:{port}\"]"),
    );
    zenoh::open(c)
        .await
        .unwrap_or_else(|e| panic!("{user} connects: {e}"))
}

async fn clients(port: u16) -> Vec<(&'static str, Session)> {
    let mut v = Vec::new();
    for u in USERS {
        v.push((u, client(u, port).await));
    }
    v
}

fn key(path: &str) -> String {
    format!("dom/@v1/{RIG}/{path}")
}

/// The markers of every reply to a query on `k` from `from`, all queryables asked.
async fn replies(from: &Session, k: &str) -> BTreeSet<String> {
    let rx = from
        .get(k)
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(COLLECT)
        .await
        .expect("query sent");
    let mut got = BTreeSet::new();
    while let Ok(r) = rx.recv_async().await {
        if let Ok(s) = r.result() {
            got.insert(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
        }
    }
    got
}

/// Every user puts its name on a topic of each service; the monitor (which may subscribe
/// to everything) receives only the owners' puts.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_each_topics_owner_can_put_on_it() {
    let port = free_port();
    let _router = router(port).await;
    let cs = clients(port).await;
    let monitor = client("monitor", port).await;
    let got: Arc<Mutex<BTreeSet<(String, String)>>> = Arc::default();
    let g = got.clone();
    let _sub = monitor
        .declare_subscriber(key("**"))
        .callback(move |s| {
            let who = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
            let at = s.key_expr().as_str().to_string();
            g.lock().expect("lock").insert((at, who));
        })
        .await
        .expect("monitor subscribes");
    tokio::time::sleep(SETTLE).await;
    // (topic, its only publisher)
    let topics = [
        ("plant/observation", Some("plant")),
        ("plant/truth", Some("plant")),
        ("actuation/arm/left/command", Some("actuation")),
        ("actuation/status", Some("actuation")),
        ("perception/state", Some("perception")),
        ("regulation/status", Some("regulation")),
        ("regulation/plan", Some("regulation")),
        ("target/anything", None),
        ("planner/anything", None),
        ("transfer/anything", None),
        ("recorder/anything", None),
        ("monitor/anything", None),
    ];
    for (user, s) in &cs {
        for (t, _) in &topics {
            s.put(key(t), *user).await.expect("put sent");
        }
    }
    tokio::time::sleep(COLLECT).await;
    let got = got.lock().expect("lock").clone();
    for (t, owner) in &topics {
        let from: BTreeSet<&str> = got
            .iter()
            .filter(|(k, _)| *k == key(t))
            .map(|(_, w)| w.as_str())
            .collect();
        let want: BTreeSet<&str> = owner.iter().copied().collect();
        assert_eq!(from, want, "puts delivered on {t}");
    }
}

/// Every user declares a queryable on every rpc key and on the whole rig; queried from the
/// router itself (which may ask anything), only the key's own service answers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_a_service_can_answer_on_its_own_rpc_keys() {
    let port = free_port();
    let router = router(port).await;
    let cs = clients(port).await;
    let rpc = [
        ("target/rpc/determine", "target"),
        ("planner/rpc/plan", "planner"),
        ("transfer/rpc/path_set", "transfer"),
        ("plant/rpc/estop", "plant"),
        ("plant/rpc/clear_fault", "plant"),
        ("regulation/rpc/control", "regulation"),
    ];
    let mut qs = Vec::new();
    for (user, s) in &cs {
        let mut keys: Vec<String> = rpc.iter().map(|(k, _)| key(k)).collect();
        keys.push(key("**"));
        for k in keys {
            let marker = user.to_string();
            let q = s
                .declare_queryable(k)
                .callback(move |q| {
                    let (marker, ke) = (marker.clone(), q.key_expr().clone().into_owned());
                    tokio::spawn(async move {
                        let _ = q.reply(ke, marker).await;
                    });
                })
                .await
                .expect("declared (the router may still refuse it)");
            qs.push(q);
        }
    }
    tokio::time::sleep(SETTLE).await;
    for (k, owner) in rpc {
        let got = replies(&router, &key(k)).await;
        assert_eq!(
            got,
            BTreeSet::from([owner.to_string()]),
            "answers on {k} (only its service's queryable may answer)"
        );
    }
}

/// Regulation's queries reach the planning services; a query from any other user, or from
/// regulation to any other service (the plant's e-stop, say), reaches nobody. (A session's
/// query to its own queryable never leaves it, so owners do not query themselves.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_regulation_queries_and_only_the_planning_services() {
    let port = free_port();
    let _router = router(port).await;
    let cs = clients(port).await;
    // (rpc key, its service, whether regulation may query it)
    let rpc = [
        ("target/rpc/determine", "target", true),
        ("planner/rpc/plan", "planner", true),
        ("transfer/rpc/path_set", "transfer", true),
        ("plant/rpc/estop", "plant", false),
    ];
    let mut qs = Vec::new();
    for (k, owner, _) in rpc {
        let s = &cs.iter().find(|(u, _)| *u == owner).expect("owner").1;
        let q = s
            .declare_queryable(key(k))
            .callback(move |q| {
                let ke = q.key_expr().clone().into_owned();
                tokio::spawn(async move {
                    let _ = q.reply(ke, owner).await;
                });
            })
            .await
            .expect("queryable");
        qs.push(q);
    }
    tokio::time::sleep(SETTLE).await;
    let mut asked = Vec::new();
    for (user, s) in &cs {
        for (k, owner, regulation_may) in rpc.into_iter().filter(|(_, o, _)| o != user) {
            let want: BTreeSet<String> = if *user == "regulation" && regulation_may {
                BTreeSet::from([owner.to_string()])
            } else {
                BTreeSet::new()
            };
            let s = s.clone();
            let task = tokio::spawn(async move { replies(&s, &key(k)).await });
            asked.push((user.to_string(), k, want, task));
        }
    }
    for (user, k, want, task) in asked {
        assert_eq!(task.await.expect("query task"), want, "{user} queries {k}");
    }
}
