//! `cablearm view`: a real Foxglove WebSocket client (the `foxglove.sdk.v1` subprotocol)
//! connects to the viewer of a real run, subscribes, and decodes what it is sent; the arm's
//! frames are where the kinematics puts the recorded estimates.

mod common;

use std::collections::HashMap;
use std::io::{BufReader, Read};
use std::process::{Command, Stdio};

use bus::{Decoded, Stream};
use common::ended;
use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::websocket::{PlaybackCommand, PlaybackControlRequest, PlaybackState, PlaybackStatus};
use foxglove::ws_protocol::server::ServerMessage;
use foxglove::ws_protocol::BinaryMessage;
use foxglove::Decode;
use serde_json::Value;
use tungstenite::Message;

use common::ws::{adverts, connect, subscribe, tip, Socket};

#[test]
fn a_foxglove_client_sees_the_arm_where_the_kinematics_puts_it() {
    let dir = std::env::temp_dir().join(format!("cablearm-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, common::short_live()).unwrap();
    let record = dir.join("run.mcap");
    let run = format!("view-{}", std::process::id());
    let mut viewer = common::Reaped(
        Command::new(env!("CARGO_BIN_EXE_cablearm"))
            .args(["view", "--run", &run, "--wait", "--port", "0"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut launch = common::Reaped(common::launch_live(&run, &scenario, &record));
    let mut err = BufReader::new(viewer.stderr.take().unwrap());
    let mut ws = connect(&mut err);
    let wanted = [
        "/view/frames",
        "/view/arm",
        "/view/tank",
        "/arm/joint_estimate",
    ];
    let (info, channels) = adverts(&mut ws, &wanted);
    assert!(info["name"].as_str().unwrap().contains(&run));
    subscribe(&mut ws, &wanted, &channels);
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
        assert_eq!(
            FrameTransforms::decode(&data[..]).unwrap().transforms.len(),
            21
        );
        let (ns, t) = tip(data);
        let Some((_, Decoded::JointEstimate(e))) = estimates.get(&ns) else {
            continue;
        };
        matched += 1;
        let want = kinematics::fk::tip(&robot, &kinematics::Angles::from_column_slice(&e.q));
        let off = (0..3)
            .map(|i| (t[i] - want.origin[i]).abs())
            .fold(0.0, f64::max);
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

/// One decoded server message of interest to the playback test.
enum Got {
    /// A message on subscription `sub` (its log time, its payload).
    Data(u32, u64, Vec<u8>),
    /// The server's time.
    Time(u64),
    /// A playback state.
    State(PlaybackState),
}

fn next(ws: &mut Socket) -> Got {
    loop {
        let Message::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        match ServerMessage::parse_binary(&b).unwrap() {
            ServerMessage::MessageData(m) => {
                return Got::Data(m.subscription_id, m.log_time, m.data.to_vec())
            }
            ServerMessage::Time(t) => return Got::Time(t.timestamp),
            ServerMessage::PlaybackState(p) => return Got::State(p),
            _ => {}
        }
    }
}

fn request(ws: &mut Socket, command: PlaybackCommand, speed: f32, seek: Option<u64>, id: &str) {
    let r = PlaybackControlRequest {
        playback_command: command,
        playback_speed: speed,
        seek_time: seek,
        request_id: id.into(),
    };
    ws.send(Message::Binary(r.to_bytes().into())).unwrap();
}

/// `cablearm view FILE.mcap`: a real client drives Foxglove's playback controls. Play sends every
/// recorded estimate, its bytes and log time as recorded, and frames where the kinematics
/// puts them, then the state Ended; a seek while paused shows the arm at the time sought, and
/// Play goes on from there to the end.
#[test]
fn a_recording_plays_with_foxglove_playback_controls() {
    let dir = std::env::temp_dir().join(format!("cablearm-view-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = common::record_short(&dir, "viewfile");
    let bytes = std::fs::read(&record).unwrap();
    let mut all: Vec<(u64, String, Vec<u8>)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .map(|m| (m.log_time, m.channel.topic.clone(), m.data.to_vec()))
        .collect();
    all.sort_by_key(|m| m.0);
    let (start, end) = (all[0].0, all[all.len() - 1].0);
    let estimates: Vec<(u64, Vec<u8>)> = all
        .iter()
        .filter(|m| m.1 == Stream::JointEstimate.topic())
        .map(|m| (m.0, m.2.clone()))
        .collect();
    let by_stamp: HashMap<i64, (u64, kinematics::Angles)> = estimates
        .iter()
        .map(|(log, data)| {
            let d = Decoded::decode(Stream::JointEstimate, data).unwrap();
            let Decoded::JointEstimate(e) = d else {
                unreachable!()
            };
            let q = kinematics::Angles::from_column_slice(&e.q);
            (d.publish_time().as_nanos(), (*log, q))
        })
        .collect();
    let robot = kinematics::RobotParams::default();
    // Each frame drawn is logged at its estimate's log time, its tip at FK of that estimate.
    let check_frame = |log_time: u64, data: &[u8]| {
        let (stamp, at) = tip(data);
        let (log, q) = by_stamp
            .get(&stamp)
            .expect("a frame of a recorded estimate");
        assert_eq!(*log, log_time);
        let want = kinematics::fk::tip(&robot, q).origin;
        let off = (0..3).map(|i| (at[i] - want[i]).abs()).fold(0.0, f64::max);
        assert!(off < 1e-9, "tip frame {off} m off FK of its estimate");
        stamp
    };

    let mut viewer = common::Reaped(
        Command::new(env!("CARGO_BIN_EXE_cablearm"))
            .arg("view")
            .arg(&record)
            .args(["--port", "0", "--start-paused"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut err = BufReader::new(viewer.stderr.take().unwrap());
    let mut ws = connect(&mut err);
    let wanted = ["/view/frames", "/arm/joint_estimate"];
    let (info, channels) = adverts(&mut ws, &wanted);
    let caps: Vec<&str> = info["capabilities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert!(
        caps.contains(&"playbackControl") && caps.contains(&"time"),
        "{caps:?}"
    );
    let ns = |t: &Value| t["sec"].as_u64().unwrap() * 1_000_000_000 + t["nsec"].as_u64().unwrap();
    assert_eq!(ns(&info["dataStartTime"]), start);
    assert_eq!(ns(&info["dataEndTime"]), end);
    subscribe(&mut ws, &wanted, &channels);

    // Play from the start to the end. Data and states travel in queues of their own, so the
    // state Ended may come before the last data: the pass ends with both, the last data being
    // the frame of the last estimate (however fast it played, the last pose is drawn).
    let last = Decoded::decode(Stream::JointEstimate, &estimates[estimates.len() - 1].1)
        .unwrap()
        .publish_time()
        .as_nanos();
    request(&mut ws, PlaybackCommand::Play, 2.0, None, "play");
    let (mut sent, mut frames, mut times) = (Vec::new(), Vec::new(), Vec::new());
    let (mut answered, mut ended_at) = (false, None);
    while ended_at.is_none() || frames.last() != Some(&last) {
        match next(&mut ws) {
            Got::State(p) if p.request_id.as_deref() == Some("play") => {
                assert_eq!((p.status, p.playback_speed), (PlaybackStatus::Playing, 2.0));
                answered = true;
            }
            Got::State(p) if p.status == PlaybackStatus::Ended => ended_at = Some(p.current_time),
            Got::State(p) => panic!("unexpected {p:?}"),
            Got::Time(t) => times.push(t),
            Got::Data(0, log, data) => frames.push(check_frame(log, &data)),
            Got::Data(_, log, data) => sent.push((log, data)),
        }
    }
    assert!(answered);
    assert_eq!(ended_at, Some(end));
    assert_eq!(sent.len(), estimates.len());
    assert!(
        sent == estimates,
        "the estimates sent are not those recorded"
    );
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "time went back");
    assert!(times.iter().all(|t| (start..=end).contains(t)));
    assert_eq!(times.last(), Some(&end));

    // Seek to the middle while paused: the arm at the first estimate from there.
    let k = estimates.len() / 2;
    let mid = estimates[k].0 - 1;
    request(&mut ws, PlaybackCommand::Pause, 1.0, Some(mid), "seek");
    let mut shown = None;
    let mut after = Vec::new();
    while shown.is_none() {
        match next(&mut ws) {
            Got::State(p) => {
                assert_eq!(p.request_id.as_deref(), Some("seek"));
                assert_eq!(
                    (p.status, p.did_seek, p.current_time),
                    (PlaybackStatus::Paused, true, mid)
                );
            }
            Got::Data(0, log, data) => shown = Some(check_frame(log, &data)),
            Got::Data(_, log, data) => after.push((log, data)),
            Got::Time(_) => {}
        }
    }
    let want = Decoded::decode(Stream::JointEstimate, &estimates[k].1)
        .unwrap()
        .publish_time()
        .as_nanos();
    assert_eq!(
        shown,
        Some(want),
        "the arm shown is not the one at the time sought"
    );
    // Play on from there: the rest of the estimates, each once.
    request(&mut ws, PlaybackCommand::Play, 4.0, None, "resume");
    let (mut at_end, mut frame) = (false, None);
    while !at_end || frame != Some(last) {
        match next(&mut ws) {
            Got::State(p) if p.status == PlaybackStatus::Ended => at_end = true,
            Got::State(p) => assert_eq!(p.request_id.as_deref(), Some("resume")),
            Got::Data(0, log, data) => frame = Some(check_frame(log, &data)),
            Got::Data(_, log, data) => after.push((log, data)),
            Got::Time(t) => assert!(t >= mid, "time {t} before the seek's {mid}"),
        }
    }
    assert!(
        after == estimates[k..],
        "after the seek: {} estimates sent of {}",
        after.len(),
        estimates.len() - k
    );
    common::signal(&viewer, nix::sys::signal::Signal::SIGTERM);
    assert!(ended(&mut viewer, "the viewer").success());
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    assert!(rest.contains(" samples, "), "{rest}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `view FILE --snapshot`: a PNG of the scene, the body drawn where the kinematics puts the
/// recording's last estimate, the background around it.
#[test]
fn a_snapshot_draws_the_arm_where_the_kinematics_puts_it() {
    let dir = std::env::temp_dir().join(format!("cablearm-view-still-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = common::record_short(&dir, "viewstill");
    let out = dir.join("still.png");
    let (w, h) = (640u32, 360u32);
    let run = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .arg("view")
        .arg(&record)
        .arg("--snapshot")
        .arg(&out)
        .args(["--size", &format!("{w}x{h}")])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let decoder = png::Decoder::new(std::io::Cursor::new(std::fs::read(&out).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut rgb).unwrap();
    assert_eq!((info.width, info.height), (w, h));
    let pixel = |x: f64, y: f64| {
        let i = ((y.round() as usize) * w as usize + x.round() as usize) * 3;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    };
    // The last recorded estimate's body.
    let bytes = std::fs::read(&record).unwrap();
    let last = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == Stream::JointEstimate.topic())
        .last()
        .unwrap();
    let Decoded::JointEstimate(e) = Decoded::decode(Stream::JointEstimate, &last.data).unwrap()
    else {
        unreachable!()
    };
    let robot = kinematics::RobotParams::default();
    let line = kinematics::fk::body_polyline(&robot, &kinematics::Angles::from_column_slice(&e.q));
    let cam = viewer::snapshot::Camera::for_scene(&kinematics::scene::Tank::default(), (w, h));
    let body = [217i32, 140, 38];
    for k in [2, 5, 8] {
        let (x, y, _) = cam.project(&((line[k] + line[k + 1]) / 2.0)).unwrap();
        let got = pixel(x, y);
        let off = (0..3)
            .map(|c| (got[c] as i32 - body[c]).abs())
            .max()
            .unwrap();
        assert!(
            off <= 12,
            "link {k} at ({x:.0}, {y:.0}) is {got:?}, not the body's colour"
        );
    }
    assert_eq!(pixel(w as f64 - 3.0, 3.0), [21, 21, 27], "the background");
    // A time past the recording is refused.
    common::refused(
        &[
            "view",
            record.to_str().unwrap(),
            "--snapshot",
            out.to_str().unwrap(),
            "--at",
            "1000",
        ],
        &["--at 1000 s"],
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
    common::refused(
        &["view", "/nonexistent/run.mcap"],
        &["/nonexistent/run.mcap"],
    );
    common::refused(&["view", "--start-paused"], &["FILE.mcap"]);
    common::refused(&["view", "x.mcap", "--run", "r"], &["--run"]);
    let text = std::env::temp_dir().join(format!("cablearm-view-text-{}.mcap", std::process::id()));
    std::fs::write(&text, "not a recording\n").unwrap();
    common::refused(&["view", text.to_str().unwrap()], &["not an MCAP file"]);
    std::fs::remove_file(&text).unwrap();
}
