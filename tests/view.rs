//! `cablearm view`: a real Foxglove WebSocket client (the `foxglove.sdk.v1` subprotocol)
//! connects to the viewer of a real run, subscribes, and decodes what it is sent; the arm's
//! frames are where the kinematics puts the recorded estimates.

mod common;

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::Duration;

use bus::{Decoded, Stream};
use common::{ended, SHORT};
use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::Decode;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

#[test]
fn a_foxglove_client_sees_the_arm_where_the_kinematics_puts_it() {
    let dir = std::env::temp_dir().join(format!("cablearm-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, SHORT).unwrap();
    let record = dir.join("run.mcap");
    let run = format!("view-{}", std::process::id());
    let mut viewer = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["view", "--run", &run, "--wait", "--port", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut launch = common::launch_live(&run, &scenario, &record);
    let mut err = BufReader::new(viewer.stderr.take().unwrap());
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    let port: u16 = first
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no address in {first:?}"));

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
    // serverInfo, then the channels advertised.
    let mut info = None;
    let mut channels: HashMap<String, u64> = HashMap::new();
    let wanted = [
        "/view/frames",
        "/view/arm",
        "/view/tank",
        "/arm/joint_estimate",
    ];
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
    assert!(info.unwrap()["name"].as_str().unwrap().contains(&run));
    let subscriptions: Vec<Value> = wanted
        .iter()
        .enumerate()
        .map(|(i, t)| serde_json::json!({"id": i, "channelId": channels[*t]}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();
    // Everything sent until the viewer ends with the run and closes the connection.
    let mut got: Vec<Vec<Vec<u8>>> = vec![Vec::new(); wanted.len()];
    loop {
        match ws.read() {
            Ok(Message::Binary(b)) if b.first() == Some(&1) && b.len() >= 13 => {
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as usize;
                got[sub].push(b[13..].to_vec());
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    assert!(ended(&mut launch, "the launch").success());
    assert!(ended(&mut viewer, "the viewer").success());
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();

    // The recorded estimates, by publish time.
    let bytes = std::fs::read(&record).unwrap();
    let estimates: HashMap<i64, (Vec<u8>, Decoded)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == Stream::JointEstimate.topic())
        .map(|m| {
            let d = Decoded::decode(Stream::JointEstimate, &m.data).unwrap();
            (d.publish_time().as_nanos(), (m.data.to_vec(), d))
        })
        .collect();
    let robot = kinematics::RobotParams::default();

    // Frames: the tip frame of each is FK of the estimate it was drawn from.
    // (The viewer may attach before the recorder: estimates it drew before then are not in
    // the recording, and are left out.)
    let mut matched = 0;
    for data in &got[0] {
        let f = FrameTransforms::decode(&data[..]).unwrap();
        assert_eq!(f.transforms.len(), 21);
        let tip = f
            .transforms
            .iter()
            .find(|t| t.child_frame_id == "tip")
            .unwrap();
        let ts = tip.timestamp.unwrap();
        let ns = ts.sec() as i64 * 1_000_000_000 + ts.nsec() as i64;
        let Some((_, Decoded::JointEstimate(e))) = estimates.get(&ns) else {
            continue;
        };
        matched += 1;
        let want = kinematics::fk::tip(&robot, &kinematics::Angles::from_column_slice(&e.q));
        let t = tip.translation.unwrap();
        let off = (t.x - want.origin.x)
            .abs()
            .max((t.y - want.origin.y).abs())
            .max((t.z - want.origin.z).abs());
        assert!(off < 1e-9, "tip frame {off} m off FK of its estimate");
    }
    assert!(
        matched >= 10,
        "{matched} frames of {} matched; {rest}",
        got[0].len()
    );
    // The body: a capsule per link, of the body radius.
    let arm = SceneUpdate::decode(&got[1][got[1].len() - 1][..]).unwrap();
    let body = &arm.entities[0];
    assert_eq!((body.cylinders.len(), body.spheres.len()), (11, 12));
    let d = body.cylinders[0].size.unwrap().x;
    assert!((d - 2.0 * robot.body_radius()).abs() < 1e-12, "{d}");
    // The tank: its shell and four rims.
    let tank = SceneUpdate::decode(&got[2][0][..]).unwrap();
    assert_eq!(
        (
            tank.entities[0].cylinders.len(),
            tank.entities[0].lines.len()
        ),
        (1, 4)
    );
    // The raw estimates: the recorded CDR bytes, exactly.
    let mut same = 0;
    for data in &got[3] {
        let d = Decoded::decode(Stream::JointEstimate, data).unwrap();
        if let Some((recorded, _)) = estimates.get(&d.publish_time().as_nanos()) {
            assert_eq!(recorded, data);
            same += 1;
        }
    }
    assert!(
        same >= 100,
        "{same} raw estimates of {} recorded",
        got[3].len()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The Foxglove layout shipped in `docs/` names only what the viewer serves: its 3D panel the
/// scene's topics, its plots fields (and elements) of the streams' own schemas.
#[test]
fn the_shipped_layout_names_only_what_the_viewer_serves() {
    let text = std::fs::read_to_string("docs/foxglove-layout.json").unwrap();
    let layout: Value = serde_json::from_str(&text).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let mut plotted = 0;
    for (id, config) in panels {
        if id.starts_with("3D!") {
            let topics = config["topics"].as_object().unwrap();
            assert_eq!(topics.len(), viewer::SCENE_TOPICS.len(), "{id}");
            for t in topics.keys() {
                assert!(viewer::SCENE_TOPICS.contains(&t.as_str()), "{id}: {t}");
            }
        }
        for p in config["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            let (topic, field) = path.split_once('.').unwrap();
            let stream = Stream::from_topic(topic).unwrap_or_else(|| panic!("{path}"));
            let (name, index) = match field.split_once('[') {
                Some((n, i)) => (n, i.trim_end_matches(']').parse::<usize>().unwrap()),
                None => (field, 0),
            };
            let f = stream
                .fields()
                .iter()
                .find(|f| f.name == name)
                .unwrap_or_else(|| panic!("{path}: no field {name}"));
            assert!(index < f.len(), "{path}: {} elements", f.len());
            plotted += 1;
        }
    }
    assert_eq!(plotted, 22, "tip error, clearance and the 20 angles");
    // Every panel placed in the layout tree is configured.
    fn leaves(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("{v}"),
        }
    }
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    placed.sort();
    let mut configured: Vec<String> = panels.keys().cloned().collect();
    configured.sort();
    assert_eq!(placed, configured);
}

/// What the viewer cannot use is refused with exit code 2 before it serves anything.
#[test]
fn bad_view_input_is_refused_with_exit_code_2() {
    common::refused(&["view", "--duration", "nan"], &["--duration"]);
    common::refused(&["view", "--duration", "0"], &["--duration"]);
    common::refused(
        &["view", "--run", "never-started-run"],
        &["run \"never-started-run\" is not active"],
    );
    common::refused(
        &["view", "--scenario", "/nonexistent/s.toml"],
        &["/nonexistent/s.toml"],
    );
}
