//! The Foxglove bridge: a third-party client (Python `websockets` speaking the Foxglove SDK's foxglove.sdk.v1)
//! connects, is advertised the bus's channels with their protobuf schemas, and decodes what it
//! receives; the bridge listens on loopback only unless told otherwise.
use std::process::Command;
use std::time::Duration;

use gait_e2e::*;

#[test]
fn a_websocket_client_receives_the_bus_and_decodes_it() {
    let Some(python) = std::env::var_os("GAIT_E2E_PYTHON") else {
        skipped("set GAIT_E2E_PYTHON to a Python with tests/e2e/requirements.txt (CI does)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let ws_port = free_port();
    let walk = repo().join("recordings/lab-walk.mcap");
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: foxglove\n    bin: gait-foxglove-bridge\n    params: {{ port: {ws_port} }}\n  - id: orientation\n    bin: gait-orientation-filter\n  - id: replay\n    bin: gait-replay\n    args: ['{}', '--loop']\n    params: {{ rate: 1 }}\n",
            walk.display()
        ),
    );
    let launcher = start_launch(&launch);
    std::thread::sleep(Duration::from_secs(3));
    // The SDK's name of the protocol, and its earlier one (@foxglove/ws-protocol's client,
    // older Foxglove Studio, Lichtblick up to 1.21).
    let clients: Vec<_> = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
        .into_iter()
        .map(|protocol| {
            let out = Command::new(&python)
                .arg(repo().join("tests/e2e/foxglove_client.py"))
                .arg(format!("ws://127.0.0.1:{ws_port}"))
                .arg("5")
                .arg(protocol)
                .output()
                .expect("running the client");
            (protocol, out)
        })
        .collect();
    // A client asking for another protocol is refused, with the reason.
    let refused = Command::new(&python)
        .arg("-c")
        .arg(format!(
            "import asyncio, websockets\nasync def main():\n  try:\n    await websockets.connect('ws://127.0.0.1:{ws_port}', subprotocols=['ros2.bridge'])\n  except Exception as e:\n    print(type(e).__name__, getattr(getattr(e, 'response', None), 'body', b'').decode())\nasyncio.run(main())"
        ))
        .output()
        .expect("running the refused client");
    let launch_output = stop_launch(launcher);
    for (protocol, client) in clients {
        assert!(
            client.status.success(),
            "client {protocol}: {}\nlaunch: {}",
            text(&client),
            text(&launch_output)
        );
        let report: serde_json::Value = serde_json::from_slice(&client.stdout).unwrap();
        eprintln!("{protocol}: {report}");
        assert_eq!(report["server"], "gait-lab");
        assert_eq!(report["subprotocol"], protocol);
        for (topic, schema) in [
            ("gait/lb01/imu/calibrated", "gait.v1.ImuCalibrated"),
            ("gait/lb01/orientation", "gait.v1.Orientation"),
            ("gait/lb01/tf", "foxglove.FrameTransform"),
        ] {
            assert_eq!(report["advertised"][topic], schema, "{topic} advertised");
            assert!(
                report["decoded"][topic].as_u64().unwrap_or(0) >= 100,
                "{topic}: {report}"
            );
        }
        assert!(
            report["failed"].as_object().unwrap().is_empty(),
            "undecodable messages: {report}"
        );
    }
    let refused = text(&refused);
    assert!(
        refused.contains("ros2.bridge") && refused.contains("foxglove.websocket.v1"),
        "{refused}"
    );
    assert!(
        text(&launch_output).contains("refused a WebSocket handshake"),
        "the refusal is logged: {}",
        text(&launch_output)
    );
}

/// The layout's every reference resolves on the bundled demo recording: each stream it plots or
/// shows has messages, and the 3D panel's followed frame is in the recording's transforms.
#[test]
fn the_layout_resolves_on_the_bundled_demo_recording() {
    let layout = std::fs::read_to_string(repo().join("launch/foxglove-layout.json")).unwrap();
    let messages = read_independently(&repo().join("recordings/demo-walk.mcap"));
    let mut references = 0;
    for part in layout.split('"').skip(1).step_by(2) {
        if !part.starts_with("gait/") {
            continue;
        }
        references += 1;
        let topic = part.split('.').next().unwrap();
        assert!(
            !on_topic(&messages, topic).is_empty(),
            "the layout shows {part}, which the recording lacks"
        );
    }
    assert!(
        references >= 17,
        "{references} references found in the layout"
    );
    let layout: serde_json::Value = serde_json::from_str(&layout).unwrap();
    let followed = layout["configById"]["3D!pelvis"]["followTf"]
        .as_str()
        .unwrap();
    let frames: std::collections::BTreeSet<String> = on_topic(&messages, "gait/lb01/tf")
        .iter()
        .filter_map(|m| {
            m.message
                .get_field_by_name("child_frame_id")
                .and_then(|v| v.as_str().map(str::to_owned))
        })
        .collect();
    assert!(
        frames.contains(followed),
        "the 3D panel follows {followed}; the recording has {frames:?}"
    );
}
