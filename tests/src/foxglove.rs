//! A client of the Foxglove WebSocket protocol, as the Foxglove app speaks it, for the bridge's tests and
//! bench: it reads the server's channel advertisements, subscribes, and returns the binary message-data
//! frames. The SDK's server negotiates the protocol's v1 under its current name, `foxglove.sdk.v1` (the
//! ws-protocol specification's `foxglove.websocket.v1`, renamed; same messages, schemas inline).

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// One channel as the server advertised it.
#[derive(Debug, Clone)]
pub struct Channel {
    pub id: u64,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: String,
}

/// One message-data frame: opcode 0x01, subscription id (u32 LE), log time (u64 LE ns), payload.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageData {
    pub subscription: u32,
    pub log_time: u64,
    pub payload: Vec<u8>,
}

pub struct FoxgloveClient {
    ws: WebSocket<TcpStream>,
    pub channels: HashMap<u64, Channel>,
    /// Every `status` message the server sent (its JSON).
    pub statuses: Vec<Value>,
    /// The capabilities the server's `serverInfo` offered.
    pub capabilities: Vec<String>,
    /// Every server time (binary opcode 0x02, u64 LE ns) the server sent, in order.
    pub times: Vec<u64>,
    /// The connection graph as the `connectionGraphUpdate` messages built it: topic → publisher ids,
    /// topic → subscriber ids, service → provider ids.
    pub graph: ConnectionGraph,
    /// The parameters `parameterValues` messages gave: name → value (JSON).
    pub parameters: HashMap<String, Value>,
}

/// The connection graph a client holds (see [`FoxgloveClient::graph`]).
#[derive(Debug, Clone, Default)]
pub struct ConnectionGraph {
    pub published: HashMap<String, Vec<String>>,
    pub subscribed: HashMap<String, Vec<String>>,
    pub services: HashMap<String, Vec<String>>,
}

impl ConnectionGraph {
    /// Applies one `connectionGraphUpdate` (entries replace, `removed*` remove).
    fn update(&mut self, msg: &Value) {
        let ids = |entry: &Value, key: &str| -> Vec<String> {
            entry[key].as_array().into_iter().flatten().filter_map(Value::as_str).map(String::from).collect()
        };
        for (list, key, into) in [
            ("publishedTopics", "publisherIds", &mut self.published),
            ("subscribedTopics", "subscriberIds", &mut self.subscribed),
            ("advertisedServices", "providerIds", &mut self.services),
        ] {
            for entry in msg[list].as_array().into_iter().flatten() {
                into.insert(entry["name"].as_str().unwrap_or_default().to_string(), ids(entry, key));
            }
        }
        for name in msg["removedTopics"].as_array().into_iter().flatten().filter_map(Value::as_str) {
            self.published.remove(name);
            self.subscribed.remove(name);
        }
        for name in msg["removedServices"].as_array().into_iter().flatten().filter_map(Value::as_str) {
            self.services.remove(name);
        }
    }
}

impl FoxgloveClient {
    /// Connects to `ws://127.0.0.1:port`, retrying until `deadline` while the server starts.
    pub fn connect(port: u16, deadline: Duration) -> Result<Self> {
        let until = Instant::now() + deadline;
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(50)),
                Err(e) => return Err(e).context(format!("connecting to port {port}")),
            }
        };
        let mut request = format!("ws://127.0.0.1:{port}").into_client_request()?;
        request.headers_mut().insert("Sec-WebSocket-Protocol", SUBPROTOCOL.parse()?);
        let (ws, response) = tungstenite::client(request, stream).context("WebSocket handshake")?;
        let agreed = response.headers().get("Sec-WebSocket-Protocol").and_then(|v| v.to_str().ok());
        if agreed != Some(SUBPROTOCOL) {
            bail!("the server agreed to subprotocol {agreed:?}, not {SUBPROTOCOL}");
        }
        ws.get_ref().set_read_timeout(Some(Duration::from_millis(50)))?;
        Ok(FoxgloveClient {
            ws,
            channels: HashMap::new(),
            statuses: Vec::new(),
            capabilities: Vec::new(),
            times: Vec::new(),
            graph: ConnectionGraph::default(),
            parameters: HashMap::new(),
        })
    }

    /// Sends a frame as it is (a test's garbage included).
    pub fn send(&mut self, message: Message) -> Result<()> {
        self.ws.send(message).context("sending to the bridge")
    }

    /// Asks for the connection graph (the `connectionGraph` capability); updates land in [`Self::graph`].
    pub fn subscribe_connection_graph(&mut self) -> Result<()> {
        self.send(Message::text(json!({"op": "subscribeConnectionGraph"}).to_string()))
    }

    /// Asks for every parameter (the `parameters` capability); the answer lands in [`Self::parameters`].
    pub fn get_all_parameters(&mut self) -> Result<()> {
        self.send(Message::text(json!({"op": "getParameters", "parameterNames": [], "id": "all"}).to_string()))
    }

    pub fn subscribe(&mut self, subscription: u32, channel: u64) -> Result<()> {
        let msg = json!({"op": "subscribe", "subscriptions": [{"id": subscription, "channelId": channel}]});
        self.send(Message::text(msg.to_string()))
    }

    /// Reads frames until `topic` is advertised; its channel id.
    pub fn channel_of(&mut self, topic: &str, deadline: Duration) -> Result<u64> {
        let until = Instant::now() + deadline;
        loop {
            if let Some(c) = self.channels.values().find(|c| c.topic == topic) {
                return Ok(c.id);
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!("{topic} was not advertised in {deadline:?} (advertised: {:?})", self.topics());
            }
            if let Some(data) = self.next(left)? {
                bail!("message data before {topic} was advertised: subscription {}", data.subscription);
            }
        }
    }

    pub fn topics(&self) -> Vec<String> {
        let mut topics: Vec<String> = self.channels.values().map(|c| c.topic.clone()).collect();
        topics.sort();
        topics
    }

    /// The next message-data frame within `wait`, handling the JSON messages on the way; `None` when none
    /// came.
    pub fn next(&mut self, wait: Duration) -> Result<Option<MessageData>> {
        let until = Instant::now() + wait;
        while Instant::now() < until {
            let frame = match self.ws.read() {
                Ok(f) => f,
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
                {
                    continue
                }
                Err(e) => return Err(e).context("reading from the bridge"),
            };
            match frame {
                Message::Text(text) => self.on_json(&text)?,
                Message::Binary(bytes) if bytes.first() == Some(&0x02) => {
                    let time = bytes.get(1..9).context("a time frame shorter than 9 bytes")?;
                    self.times.push(u64::from_le_bytes(time.try_into()?));
                }
                Message::Binary(bytes) => return parse_message_data(&bytes).map(Some),
                _ => {}
            }
        }
        Ok(None)
    }

    fn on_json(&mut self, text: &str) -> Result<()> {
        let msg: Value = serde_json::from_str(text).with_context(|| format!("server sent bad JSON: {text}"))?;
        match msg["op"].as_str() {
            Some("advertise") => {
                for c in msg["channels"].as_array().context("advertise without channels")? {
                    let field = |k: &str| c[k].as_str().unwrap_or_default().to_string();
                    let id = c["id"].as_u64().context("a channel without an id")?;
                    let channel = Channel {
                        id,
                        topic: field("topic"),
                        encoding: field("encoding"),
                        schema_name: field("schemaName"),
                        schema_encoding: field("schemaEncoding"),
                        schema: field("schema"),
                    };
                    self.channels.insert(id, channel);
                }
            }
            Some("unadvertise") => {
                for id in msg["channelIds"].as_array().into_iter().flatten().filter_map(Value::as_u64) {
                    self.channels.remove(&id);
                }
            }
            Some("status") => self.statuses.push(msg),
            Some("connectionGraphUpdate") => self.graph.update(&msg),
            Some("parameterValues") => {
                for p in msg["parameters"].as_array().into_iter().flatten() {
                    self.parameters.insert(p["name"].as_str().unwrap_or_default().to_string(), p["value"].clone());
                }
            }
            Some("serverInfo") => {
                let offered = msg["capabilities"].as_array().into_iter().flatten().filter_map(Value::as_str);
                self.capabilities = offered.map(String::from).collect();
            }
            _ => {}
        }
        Ok(())
    }
}

fn parse_message_data(bytes: &[u8]) -> Result<MessageData> {
    if bytes.len() < 13 || bytes[0] != 0x01 {
        bail!("not a message-data frame: {} bytes, opcode {:?}", bytes.len(), bytes.first());
    }
    let subscription = u32::from_le_bytes(bytes[1..5].try_into()?);
    let log_time = u64::from_le_bytes(bytes[5..13].try_into()?);
    Ok(MessageData { subscription, log_time, payload: bytes[13..].to_vec() })
}

/// Starts `aeris-bridge` on `domain` on a free port with `extra` flags, logging to `log`; returns it and the
/// port it printed.
pub fn spawn_bridge(domain: u16, extra: &[&str], log: &std::path::Path) -> Result<(crate::ChildGuard, u16)> {
    let args: Vec<&str> = ["--address", "127.0.0.1", "--port", "0"].into_iter().chain(extra.iter().copied()).collect();
    let mut bridge = crate::spawn_node("bridge", "aeris-bridge", domain, &args, log)?;
    let until = Instant::now() + Duration::from_secs(30);
    while Instant::now() < until {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let port = text.split("serving ws://127.0.0.1:").nth(1).and_then(|rest| rest.split(' ').next());
        if let Some(port) = port.and_then(|p| p.parse().ok()) {
            return Ok((bridge, port));
        }
        if let Some(status) = bridge.try_wait()? {
            bail!("the bridge exited ({status}) before serving:\n{text}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    bail!("the bridge printed no port in 30 s:\n{}", std::fs::read_to_string(log).unwrap_or_default())
}
