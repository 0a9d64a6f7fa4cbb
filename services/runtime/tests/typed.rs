//! Typed pub/sub and queries over an embedded session: good messages arrive, bad ones are
//! counted and never delivered, and the subscriber keeps working after them.

use dom_proto::keys::{Keys, Service};
use dom_proto::msg::ArmCommand;
use dom_proto::scenario::ArmName;
use dom_proto::wire::{encode, Message};
use dom_runtime::typed::{query, queryable, request_of, respond};
use dom_runtime::{embedded_config, Node, Qos, QueryError, RpcFailure};
use std::time::Duration;

fn cmd(x: f64) -> ArmCommand {
    ArmCommand {
        arm: ArmName::Left,
        vel_m_s: [x, 0.0],
        frame: 0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_payloads_are_counted_and_skipped() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("test").unwrap();
    let key = keys.arm_command(ArmName::Left);
    let tx = Node::on_session(session.clone(), keys.clone(), Service::Actuation)
        .await
        .unwrap();
    let rx = Node::on_session(session.clone(), keys.clone(), Service::Plant)
        .await
        .unwrap();
    let mut sub = rx.subscriber::<ArmCommand>(key.clone()).await.unwrap();
    let publ = tx
        .publisher::<ArmCommand>(key.clone(), Qos::Command)
        .await
        .unwrap();

    let s1 = publ.put(10, &cmd(0.01)).await.unwrap();
    // garbage, a truncated envelope, a wrong version, an absurd speed, and a replayed seq
    session
        .put(&key, b"\x00\xffgarbage".to_vec())
        .await
        .unwrap();
    let good = encode(s1 + 1, 11, &cmd(0.02));
    session
        .put(&key, good[..good.len() - 3].to_vec())
        .await
        .unwrap();
    let v2 = String::from_utf8(encode(s1 + 2, 12, &cmd(0.0)))
        .unwrap()
        .replace("\"v\":1", "\"v\":9");
    session.put(&key, v2.into_bytes()).await.unwrap();
    session
        .put(&key, encode(s1 + 3, 13, &cmd(99.0)))
        .await
        .unwrap();
    session.put(&key, encode(s1, 14, &cmd(0.05))).await.unwrap();
    let s2 = publ.put(20, &cmd(0.03)).await.unwrap();

    let a = tokio::time::timeout(Duration::from_secs(5), sub.recv())
        .await
        .unwrap()
        .unwrap();
    let b = tokio::time::timeout(Duration::from_secs(5), sub.recv())
        .await
        .unwrap()
        .unwrap();
    assert_eq!((a.msg.seq, a.msg.body.vel_m_s[0]), (s1, 0.01));
    assert_eq!((b.msg.seq, b.msg.body.vel_m_s[0]), (s2, 0.03));
    assert_eq!(a.key, key);
    let by_kind = rx.stats().rejected_by_kind();
    assert_eq!(rx.stats().rejected_total(), 5, "{by_kind:?}");
    assert_eq!(by_kind.get("not_json"), Some(&2));
    assert_eq!(by_kind.get("version"), Some(&1));
    assert_eq!(by_kind.get("invalid"), Some(&1));
    assert_eq!(by_kind.get("stale"), Some(&1));

    // the publisher refuses to send what it would refuse to receive
    assert!(publ.put(30, &cmd(f64::NAN)).await.is_err());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queries_round_trip_and_report_remote_errors() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("test").unwrap();
    let key = keys.planner_rpc();
    let server = Node::on_session(session.clone(), keys.clone(), Service::Planner)
        .await
        .unwrap();
    let q = queryable(server.session(), key.clone()).await.unwrap();
    let stats = server.stats().clone();
    tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let result = request_of::<ArmCommand>(&query, &stats).and_then(|req| {
                if req.body.vel_m_s[0] < 0.0 {
                    Err(RpcFailure {
                        kind: dom_proto::msg::RpcFailureKind::Infeasible,
                        message: "negative".into(),
                    })
                } else {
                    Ok(cmd(req.body.vel_m_s[0] * 2.0))
                }
            });
            respond(&query, 0, result).await.unwrap();
        }
    });
    let t = Duration::from_secs(5);
    let rep = query::<ArmCommand, ArmCommand>(&session, &key, 0, &cmd(0.1), t)
        .await
        .unwrap();
    assert_eq!(rep.body.vel_m_s[0], 0.2);
    match query::<ArmCommand, ArmCommand>(&session, &key, 0, &cmd(-0.1), t).await {
        Err(QueryError::Remote { kind, .. }) => {
            assert_eq!(kind, dom_proto::msg::RpcFailureKind::Infeasible)
        }
        other => panic!("expected a remote error, got {other:?}"),
    }
    // a raw garbage request is refused with bad_request and counted
    let replies = session
        .get(&key)
        .payload(b"nope".to_vec())
        .timeout(t)
        .await
        .unwrap();
    let reply = replies.recv_async().await.unwrap();
    assert!(reply.result().is_err());
    assert_eq!(server.stats().rejected_total(), 1);
    // nobody on another key: NoReply
    let none = query::<ArmCommand, ArmCommand>(
        &session,
        &keys.target_rpc(),
        0,
        &cmd(0.1),
        Duration::from_millis(200),
    )
    .await;
    assert!(matches!(none, Err(QueryError::NoReply { .. })), "{none:?}");
    let _ = ArmCommand::SCHEMA;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn liveliness_tokens_follow_nodes() {
    let session = zenoh::open(embedded_config().unwrap()).await.unwrap();
    let keys = Keys::new("live").unwrap();
    let node = Node::on_session(session.clone(), keys.clone(), Service::Perception)
        .await
        .unwrap();
    assert!(!node.is_announced());
    node.announce().await.unwrap();
    node.announce().await.unwrap();
    assert!(
        dom_runtime::wait_alive(&session, &keys, Service::Perception, Duration::from_secs(5)).await
    );
    let alive = session.liveliness().get(keys.alive_all()).await.unwrap();
    let mut seen = Vec::new();
    while let Ok(r) = alive.recv_async().await {
        if let Ok(s) = r.result() {
            seen.push(keys.service_of_alive(s.key_expr().as_str()));
        }
    }
    assert_eq!(seen, vec![Some(Service::Perception)]);
    drop(node);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let alive = session.liveliness().get(keys.alive_all()).await.unwrap();
    let mut n = 0;
    while let Ok(r) = alive.recv_async().await {
        if r.result().is_ok() {
            n += 1;
        }
    }
    assert_eq!(n, 0);
}
