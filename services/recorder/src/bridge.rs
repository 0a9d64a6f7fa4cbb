//! `dom serve foxglove --port 8765` (and `dom run --foxglove PORT`): a live, read-only view of
//! a rig in the Foxglove app, over Foxglove's WebSocket protocol (`foxglove.websocket.v1`).
//!
//! The bridge subscribes to the rig's data keys and converts each sample exactly as a
//! recording does ([`crate::transcode`]): every dom key is a channel of its type's
//! Foxglove-form schema, plus `/foxglove/scene` (`foxglove.SceneUpdate`), `/foxglove/tf`
//! (`foxglove.FrameTransform`) and `/foxglove/log` (`foxglove.Log`). A channel is advertised
//! to every client when its first message arrives (and to a client that connects later, on
//! connection). A client that subscribes to a channel gets the channel's last message at once
//! (for the scene: the last update of each drawn key, so a late viewer sees the obstacles and
//! the plan), then every new one. It puts nothing on the rig's keys: client publishing,
//! parameters and services are not offered (`capabilities` is empty), and client messages
//! other than `subscribe` / `unsubscribe` are ignored.
//!
//! Protocol: text frames are JSON (`serverInfo`, `advertise` from the server; `subscribe`,
//! `unsubscribe` from the client); a message is a binary frame `0x01`, the subscription id
//! (u32 LE), the log time (u64 LE, ns since the Unix epoch), the JSON message.

use crate::transcode::{Out, Transcoder};
use crate::writer::wall_ns;
use dom_proto::keys::Service;
use dom_runtime::{Node, RuntimeError, ServeError, Shutdown};
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;
use tungstenite::handshake::server::{Request, Response};
use tungstenite::{Message as Frame, WebSocket};

/// The WebSocket subprotocol of the Foxglove app.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Opcode of a message data frame.
const MESSAGE_DATA: u8 = 0x01;
/// How often a client thread looks for the client's requests and new messages.
const POLL: Duration = Duration::from_millis(20);
/// Longest a client may take for the WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Messages queued for one client at most. A client that falls this far behind (a stalled
/// viewer, a slow link) misses new messages until it catches up, so its queue never grows
/// without bound; a channel advertisement that does not fit ends the connection (the client
/// reconnects and is advertised every channel afresh).
pub const CLIENT_QUEUE: usize = 4096;

/// What a client thread sends.
enum ToClient {
    Advertise(String),
    Data {
        channel: u32,
        log_time: u64,
        data: Arc<Vec<u8>>,
    },
}

/// A message as sent: its log time (ns) and the JSON message.
type Sent = (u64, Arc<Vec<u8>>);

struct Channel {
    topic: String,
    schema_name: &'static str,
    schema: String,
}

/// The channels, their last messages and the connected clients.
#[derive(Default)]
struct Hub {
    channels: BTreeMap<u32, Channel>,
    by_topic: HashMap<String, u32>,
    /// Last message per (channel, source key), sent to a new subscriber.
    latched: BTreeMap<(u32, String), Sent>,
    clients: Vec<mpsc::SyncSender<ToClient>>,
}

fn advertise_json<'a>(chans: impl Iterator<Item = (&'a u32, &'a Channel)>) -> String {
    let list: Vec<Value> = chans
        .map(|(id, c)| {
            json!({"id": id, "topic": c.topic, "encoding": "json", "schemaName": c.schema_name,
                   "schema": c.schema, "schemaEncoding": "jsonschema"})
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

impl Hub {
    /// Queues a message for every client: dropped for a client whose queue is full, except
    /// an advertisement, which drops the client instead ([`CLIENT_QUEUE`]).
    fn broadcast(&mut self, make: impl Fn() -> ToClient) {
        self.clients.retain(|c| {
            let m = make();
            let essential = matches!(m, ToClient::Advertise(_));
            match c.try_send(m) {
                Ok(()) => true,
                Err(mpsc::TrySendError::Full(_)) => !essential,
                Err(mpsc::TrySendError::Disconnected(_)) => false,
            }
        });
    }

    /// Publishes the outputs of one sample received on `key`.
    fn publish(&mut self, key: &str, outs: Vec<Out>, t: &Transcoder) {
        for o in outs {
            let id = match self.by_topic.get(&o.topic) {
                Some(&id) => id,
                None => {
                    let id = self.channels.len() as u32 + 1;
                    let schema = t.schema(o.schema).unwrap_or_default().to_string();
                    let ch = Channel {
                        topic: o.topic.clone(),
                        schema_name: o.schema,
                        schema,
                    };
                    let adv = advertise_json(std::iter::once((&id, &ch)));
                    self.channels.insert(id, ch);
                    self.by_topic.insert(o.topic.clone(), id);
                    self.broadcast(|| ToClient::Advertise(adv.clone()));
                    id
                }
            };
            let data = Arc::new(o.data);
            self.latched
                .insert((id, key.to_string()), (o.log_time, data.clone()));
            self.broadcast(|| ToClient::Data {
                channel: id,
                log_time: o.log_time,
                data: data.clone(),
            });
        }
    }
}

fn zenoh_err(e: zenoh::Error) -> ServeError {
    ServeError::Runtime(RuntimeError::Zenoh(e))
}

/// Serves the rig of `node` on `listener` until `shutdown` fires.
///
/// Fails when the subscriber cannot be declared or a thread cannot be started; a client that
/// misbehaves or goes away only ends its own connection.
pub async fn serve(
    node: &Node,
    listener: TcpListener,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let setup = |e: std::io::Error| ServeError::setup(Service::Foxglove, e);
    listener.set_nonblocking(true).map_err(setup)?;
    let hub: Arc<Mutex<Hub>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let transcoder = Transcoder::new().map_err(|e| setup(std::io::Error::other(e)))?;
    let (tx, rx) = mpsc::channel::<(String, Option<String>, Vec<u8>, u64)>();
    let conv = std::thread::Builder::new()
        .name("dom-foxglove-conv".into())
        .spawn({
            let hub = hub.clone();
            move || convert_loop(transcoder, rx, &hub)
        })
        .map_err(setup)?;
    let acceptor = std::thread::Builder::new()
        .name("dom-foxglove-accept".into())
        .spawn({
            let (hub, stop) = (hub.clone(), stop.clone());
            move || accept_loop(listener, hub, stop)
        })
        .map_err(setup)?;
    let sub = node
        .session()
        .declare_subscriber(node.keys().all_data())
        .callback(move |s| {
            let _ = tx.send((
                s.key_expr().as_str().to_string(),
                crate::service::schema_of_encoding(&s.encoding().to_string()),
                s.payload().to_bytes().into_owned(),
                wall_ns(),
            ));
        })
        .await
        .map_err(zenoh_err)?;
    node.announce().await?;
    shutdown.wait().await;
    let _ = sub.undeclare().await;
    stop.store(true, Ordering::SeqCst);
    let _ = tokio::task::spawn_blocking(move || {
        let _ = acceptor.join();
        let _ = conv.join();
    })
    .await;
    Ok(())
}

fn convert_loop(
    mut t: Transcoder,
    rx: mpsc::Receiver<(String, Option<String>, Vec<u8>, u64)>,
    hub: &Mutex<Hub>,
) {
    // ends when the subscriber (the only sender) is undeclared and dropped
    while let Ok((key, schema, bytes, wall)) = rx.recv() {
        match t.sample(&key, schema.as_deref(), &bytes, wall) {
            Ok(outs) => {
                if let Ok(mut h) = hub.lock() {
                    h.publish(&key, outs, &t);
                }
            }
            Err(r) => tracing::debug!(%key, "not bridged: {r}"),
        }
    }
}

fn accept_loop(listener: TcpListener, hub: Arc<Mutex<Hub>>, stop: Arc<AtomicBool>) {
    let mut clients = Vec::new();
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                let (hub, stop) = (hub.clone(), stop.clone());
                let t = std::thread::Builder::new()
                    .name("dom-foxglove-client".into())
                    .spawn(move || {
                        if let Err(e) = client(stream, &hub, &stop) {
                            tracing::debug!(%peer, "foxglove client ended: {e}");
                        }
                    });
                match t {
                    Ok(t) => clients.push(t),
                    Err(e) => tracing::warn!("cannot start a client thread: {e}"),
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(e) => {
                tracing::warn!("accept: {e}");
                std::thread::sleep(POLL);
            }
        }
        clients.retain(|t| !t.is_finished());
    }
    for t in clients {
        let _ = t.join();
    }
}

/// Answers the handshake with the Foxglove subprotocol when the client asks for it.
fn handshake(stream: TcpStream) -> Result<WebSocket<TcpStream>, String> {
    stream
        .set_read_timeout(Some(HANDSHAKE_TIMEOUT))
        .map_err(|e| e.to_string())?;
    let cb = |req: &Request, mut resp: Response| {
        let asked = req
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
        if asked {
            if let Ok(v) = SUBPROTOCOL.parse() {
                resp.headers_mut().insert("Sec-WebSocket-Protocol", v);
            }
        }
        Ok(resp)
    };
    let ws = tungstenite::accept_hdr(stream, cb).map_err(|e| e.to_string())?;
    ws.get_ref()
        .set_read_timeout(Some(POLL))
        .map_err(|e| e.to_string())?;
    Ok(ws)
}

/// One client connection, until it closes or the bridge stops.
fn client(stream: TcpStream, hub: &Mutex<Hub>, stop: &AtomicBool) -> Result<(), String> {
    stream.set_nonblocking(false).map_err(|e| e.to_string())?;
    let mut ws = handshake(stream)?;
    let info = json!({"op": "serverInfo", "name": "dom", "capabilities": [],
        "supportedEncodings": [], "metadata": {}, "sessionId": wall_ns().to_string()});
    ws.send(Frame::text(info.to_string()))
        .map_err(|e| e.to_string())?;
    let (tx, rx) = mpsc::sync_channel(CLIENT_QUEUE);
    let adv = {
        let mut h = hub.lock().map_err(|e| e.to_string())?;
        h.clients.push(tx);
        (!h.channels.is_empty()).then(|| advertise_json(h.channels.iter()))
    };
    if let Some(a) = adv {
        ws.send(Frame::text(a)).map_err(|e| e.to_string())?;
    }
    // subscription id → channel id
    let mut subs: BTreeMap<u32, u32> = BTreeMap::new();
    while !stop.load(Ordering::SeqCst) {
        match ws.read() {
            Ok(Frame::Text(t)) => {
                for (sub, ch) in requests(t.as_str(), &mut subs) {
                    let latched: Vec<Sent> = match hub.lock() {
                        Ok(h) => h
                            .latched
                            .range((ch, String::new())..)
                            .take_while(|((c, _), _)| *c == ch)
                            .map(|(_, v)| v.clone())
                            .collect(),
                        Err(_) => Vec::new(),
                    };
                    for (log_time, data) in latched {
                        ws.write(data_frame(sub, log_time, &data))
                            .map_err(|e| e.to_string())?;
                    }
                }
            }
            Ok(Frame::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(e.to_string()),
        }
        loop {
            let m = match rx.try_recv() {
                Ok(m) => m,
                Err(mpsc::TryRecvError::Empty) => break,
                // the hub dropped this client: it fell more than CLIENT_QUEUE behind
                Err(mpsc::TryRecvError::Disconnected) => {
                    let _ = ws.close(None);
                    return Err("the client fell too far behind".into());
                }
            };
            match m {
                ToClient::Advertise(a) => ws.write(Frame::text(a)).map_err(|e| e.to_string())?,
                ToClient::Data {
                    channel,
                    log_time,
                    data,
                } => {
                    for (sub, _) in subs.iter().filter(|(_, c)| **c == channel) {
                        ws.write(data_frame(*sub, log_time, &data))
                            .map_err(|e| e.to_string())?;
                    }
                }
            }
        }
        ws.flush().map_err(|e| e.to_string())?;
    }
    let _ = ws.close(None);
    Ok(())
}

/// Applies a client's text request to `subs`; returns the new (subscription, channel) pairs.
fn requests(text: &str, subs: &mut BTreeMap<u32, u32>) -> Vec<(u32, u32)> {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return Vec::new();
    };
    let id = |x: &Value| x.as_u64().and_then(|n| u32::try_from(n).ok());
    let mut new = Vec::new();
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(sub), Some(ch)) = (id(&s["id"]), id(&s["channelId"])) {
                    subs.insert(sub, ch);
                    new.push((sub, ch));
                }
            }
        }
        Some("unsubscribe") => {
            for s in v["subscriptionIds"].as_array().into_iter().flatten() {
                if let Some(sub) = id(s) {
                    subs.remove(&sub);
                }
            }
        }
        _ => {}
    }
    new
}

fn data_frame(sub: u32, log_time: u64, data: &[u8]) -> Frame {
    let mut b = Vec::with_capacity(1 + 4 + 8 + data.len());
    b.push(MESSAGE_DATA);
    b.extend_from_slice(&sub.to_le_bytes());
    b.extend_from_slice(&log_time.to_le_bytes());
    b.extend_from_slice(data);
    Frame::binary(b)
}

/// Binds the bridge's TCP listener on `addr` (port 0: any free port).
pub fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    TcpListener::bind(addr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscribe_and_unsubscribe_requests_update_the_subscriptions() {
        let mut subs = BTreeMap::new();
        let new = requests(
            r#"{"op":"subscribe","subscriptions":[{"id":3,"channelId":1},{"id":4,"channelId":2}]}"#,
            &mut subs,
        );
        assert_eq!(new, [(3, 1), (4, 2)]);
        requests(r#"{"op":"unsubscribe","subscriptionIds":[3]}"#, &mut subs);
        assert_eq!(subs, BTreeMap::from([(4, 2)]));
        // anything else is ignored: the bridge is read-only
        assert!(requests(r#"{"op":"advertise","channels":[]}"#, &mut subs).is_empty());
        assert!(requests("not json", &mut subs).is_empty());
        let Frame::Binary(b) = data_frame(7, 0x0102, b"{}") else {
            panic!("a binary frame")
        };
        assert_eq!(&b[..], &[1, 7, 0, 0, 0, 2, 1, 0, 0, 0, 0, 0, 0, b'{', b'}']);
    }

    #[test]
    fn a_client_that_does_not_read_has_a_bounded_queue_then_is_dropped_on_an_advertisement() {
        let mut hub = Hub::default();
        let (tx, rx) = mpsc::sync_channel(CLIENT_QUEUE);
        hub.clients.push(tx);
        let data = Arc::new(b"{}".to_vec());
        let msg = || ToClient::Data {
            channel: 1,
            log_time: 0,
            data: data.clone(),
        };
        for _ in 0..CLIENT_QUEUE + 100 {
            hub.broadcast(msg);
        }
        // full: the newest messages were dropped, the client kept
        assert_eq!(hub.clients.len(), 1);
        assert_eq!(rx.try_iter().count(), CLIENT_QUEUE);
        for _ in 0..CLIENT_QUEUE {
            hub.broadcast(msg);
        }
        // a channel advertisement that does not fit ends the connection
        hub.broadcast(|| ToClient::Advertise("{}".into()));
        assert!(hub.clients.is_empty());
        assert!(matches!(rx.try_recv(), Ok(ToClient::Data { .. })));
    }
}
