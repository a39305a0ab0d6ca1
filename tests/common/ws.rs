//! A Foxglove WebSocket client (the `foxglove.sdk.v1` subprotocol) for the viewer's tests.

use std::collections::HashMap;
use std::io::BufRead;
use std::time::Duration;

use foxglove::messages::FrameTransforms;
use foxglove::Decode;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

pub type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// Connects a Foxglove client (subprotocol `foxglove.sdk.v1`) to the viewer whose standard
/// error is `err`, at the port its first line names.
pub fn connect(err: &mut impl BufRead) -> Socket {
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    let port = viewer::port_in_banner(&first).unwrap_or_else(|| panic!("no address in {first:?}"));
    let mut request = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request).expect("the viewer accepts");
    assert_eq!(
        response.headers().get("sec-websocket-protocol").unwrap(),
        "foxglove.sdk.v1"
    );
    if let tungstenite::stream::MaybeTlsStream::Plain(tcp) = ws.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    }
    ws
}

/// The serverInfo, and the channel ids by topic once every `wanted` topic is advertised.
pub fn adverts(ws: &mut Socket, wanted: &[&str]) -> (Value, HashMap<String, u64>) {
    let mut info = None;
    let mut channels: HashMap<String, u64> = HashMap::new();
    while info.is_none() || !wanted.iter().all(|t| channels.contains_key(*t)) {
        let Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => info = Some(v),
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    channels.insert(
                        c["topic"].as_str().unwrap().into(),
                        c["id"].as_u64().unwrap(),
                    );
                }
            }
            _ => {}
        }
    }
    (info.unwrap(), channels)
}

/// Subscribes to `wanted`, subscription ids in their order.
pub fn subscribe(ws: &mut Socket, wanted: &[&str], channels: &HashMap<String, u64>) {
    let subscriptions: Vec<Value> = wanted
        .iter()
        .enumerate()
        .map(|(i, t)| serde_json::json!({"id": i, "channelId": channels[*t]}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();
}

/// The tip frame's stamp (ns) and translation (m).
pub fn tip(frames: &[u8]) -> (i64, [f64; 3]) {
    let f = FrameTransforms::decode(frames).unwrap();
    let tip = f
        .transforms
        .iter()
        .find(|t| t.child_frame_id == "tip")
        .unwrap();
    let ts = tip.timestamp.unwrap();
    let t = tip.translation.unwrap();
    (
        ts.sec() as i64 * 1_000_000_000 + ts.nsec() as i64,
        [t.x, t.y, t.z],
    )
}
