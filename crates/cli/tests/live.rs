//! `softtouch run --live`: a WebSocket client on 127.0.0.1 subscribes to `/joint_states` and
//! receives them in order, never ahead of wall-clock time; Ctrl-C stops the run and the
//! server (exit 130, the log finished).

use std::io::Read;
use std::net::TcpListener;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

const BIN: &str = env!("CARGO_BIN_EXE_softtouch");

#[test]
fn live_serves_joint_states_in_order_and_stops_on_sigint() {
    let dir = std::env::temp_dir().join(format!("softtouch-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("live.mcap");
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let speed = 2.0;
    let spawned = Instant::now();
    let mut child = Command::new(BIN)
        .args([
            "run",
            "--env",
            "concrete",
            "--duration",
            "60",
            "--speed",
            "2",
        ])
        .args(["--live", &addr, "--out", out.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let mut ws = loop {
        match tungstenite::connect(req.clone()) {
            Ok((ws, _)) => break ws,
            Err(e) => {
                assert!(
                    spawned.elapsed() < Duration::from_secs(30),
                    "no server: {e}"
                );
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    };
    // The advertisement names the log's channels with the log's schemas.
    let mut channels = Vec::new();
    while channels.len() < 6 {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if v["op"] == "advertise" {
                channels.extend(v["channels"].as_array().unwrap().iter().cloned());
            }
        }
    }
    let find = |topic: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} advertised"))
            .clone()
    };
    let js = find("/joint_states");
    assert_eq!(js["encoding"], "json");
    assert_eq!(js["schemaName"], "foxglove.JointStates");
    assert_eq!(find("/tf")["schemaName"], "foxglove.FrameTransforms");
    assert_eq!(find("/scene")["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(
        find("/robot_description")["schemaName"],
        "std_msgs/msg/String"
    );
    let sub = json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": js["id"]}]});
    ws.send(Message::Text(sub.to_string().into())).unwrap();

    // Joint states in order of simulated time, up to 1 s of it.
    let (mut last, mut n) = (0u64, 0usize);
    while last < 1_000_000_000 {
        let Message::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(b[0], 1, "message data");
        assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
        let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
        assert!(t > last, "in order: {t} after {last}");
        let v: Value = serde_json::from_slice(&b[13..]).unwrap();
        assert_eq!(v["joints"][2]["name"], "joint3");
        let stamp = v["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
            + v["timestamp"]["nsec"].as_u64().unwrap();
        assert_eq!(stamp, t);
        // Paced: never published before t / speed of wall-clock time after the start.
        assert!(spawned.elapsed().as_secs_f64() >= t as f64 * 1e-9 / speed);
        last = t;
        n += 1;
    }
    assert!(n > 100, "{n} joint states");

    // Ctrl-C: the run stops, the server closes the connection, the log is finished.
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let code = child.wait().unwrap().code();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains(&format!("live view on ws://{addr}")), "{err}");
    assert!(out.exists(), "the log is finished and renamed");
    let closed = loop {
        match ws.read() {
            Ok(Message::Close(_)) | Err(_) => break true,
            Ok(_) => {}
        }
    };
    assert!(closed);
    let _ = std::fs::remove_dir_all(&dir);
}
