//! Gait events and parameters end to end: the live graph (replay → orientation filter → event
//! detector → parameter estimator → recorder) gives the events and strides of `gait analyze` on
//! the same recording; the JSON and CSV contract; a tilted sensor without `--axes` and another
//! sampling rate give the same walk; the mobgap-lab evaluation.
//! Long because it is a catalogue: one test per claim of the README and docs about the analysis.
use std::path::Path;

use gait_e2e::*;
use gait_schemas::Stamped;
use gait_schemas::v1::{
    GaitEvent, GaitEventType, ImuCalibrated, Side as SideMessage, Step, Stride,
};
use prost::Message;

const WALK: &str = "recordings/lab-walk.mcap";
const WALK_CSV: &str = "recordings/lab-walk.imu.csv";
const AXES: &str = "x=up,y=right,z=forward";

fn analyze_json(args: &[&str], dir: &Path) -> serde_json::Value {
    let json = dir.join("analysis.json");
    let mut all: Vec<&str> = vec!["analyze"];
    all.extend_from_slice(args);
    let j = json.to_string_lossy().into_owned();
    all.extend_from_slice(&["--json", &j]);
    let out = gait(&all);
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap()
}

fn contacts(a: &serde_json::Value) -> Vec<f64> {
    a["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"] == "initial_contact")
        .map(|e| e["t_s"].as_f64().unwrap())
        .collect()
}

#[test]
fn live_graph_gives_the_offline_analysis() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let walk = repo().join(WALK);
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: parameters\n    bin: gait-parameter-estimator\n    params: {{ leg-length: 0.964 }}\n  - id: events\n    bin: gait-event-detector\n  - id: orientation\n    bin: gait-orientation-filter\n  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ rate: 0 }}\n    on_exit: shutdown\n",
            out.display(),
            walk.display()
        ),
    );
    let output = gait(&["launch", &launch.to_string_lossy()]);
    assert!(output.status.success(), "{}", text(&output));
    let messages = read_independently(&only_recording(&out));
    let t0 = on_topic(&messages, "gait/lb01/imu/calibrated")
        .iter()
        .map(|m| {
            ImuCalibrated::decode(m.data.as_slice())
                .unwrap()
                .stamp_ns()
                .unwrap()
        })
        .min()
        .unwrap();
    let t = |ns: u64| (ns - t0) as f64 * 1e-9;
    let live: Vec<GaitEvent> = on_topic(&messages, "gait/lb01/events")
        .iter()
        .map(|m| GaitEvent::decode(m.data.as_slice()).unwrap())
        .collect();
    let live_ics: Vec<f64> = live
        .iter()
        .filter(|e| e.r#type == GaitEventType::InitialContact as i32)
        .map(|e| t(e.stamp_ns().unwrap()))
        .collect();
    let offline = analyze_json(
        &[&walk.to_string_lossy(), "--leg-length", "0.964"],
        dir.path(),
    );
    let offline_ics = contacts(&offline);
    assert!(offline_ics.len() >= 8, "{offline_ics:?}");
    // The parameter estimator's end-of-session table (kept as running sums, bout by bout) is
    // `gait analyze`'s, line for line.
    let log = text(&output);
    let printed = text(&gait(&[
        "analyze",
        &walk.to_string_lossy(),
        "--leg-length",
        "0.964",
    ]));
    let table: Vec<&str> = printed
        .lines()
        .skip_while(|l| !l.contains("walking bout(s)"))
        .take(10)
        .collect();
    assert_eq!(table.len(), 10, "{printed}");
    for line in table {
        assert!(
            log.contains(line),
            "{line}\nnot in the launch's output:\n{log}"
        );
    }
    assert_eq!(
        live_ics.len(),
        offline_ics.len(),
        "live {live_ics:?}\noffline {offline_ics:?}"
    );
    for (a, b) in live_ics.iter().zip(&offline_ics) {
        assert!((a - b).abs() < 1e-6, "live {a} vs offline {b}");
    }
    // With the same sides (voted on by the neighbouring contacts, live as offline), final
    // contacts included.
    let side_name = |side: i32| match SideMessage::try_from(side) {
        Ok(SideMessage::Left) => "left",
        Ok(SideMessage::Right) => "right",
        _ => "unknown",
    };
    let live_sides: Vec<(i32, &str)> = live.iter().map(|e| (e.r#type, side_name(e.side))).collect();
    let offline_sides: Vec<(i32, &str)> = offline["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let kind = if e["type"] == "initial_contact" {
                GaitEventType::InitialContact
            } else {
                GaitEventType::FinalContact
            };
            (kind as i32, e["side"].as_str().unwrap())
        })
        .collect();
    assert_eq!(live_sides, offline_sides);
    // And the same confidence in them (the message's float).
    let live_confidence: Vec<f32> = live.iter().map(|e| e.confidence).collect();
    let offline_confidence: Vec<f32> = offline["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["side_confidence"].as_f64().unwrap() as f32)
        .collect();
    assert_eq!(live_confidence, offline_confidence);
    let live_strides: Vec<Stride> = on_topic(&messages, "gait/lb01/strides")
        .iter()
        .map(|m| Stride::decode(m.data.as_slice()).unwrap())
        .collect();
    let offline_strides = offline["strides"].as_array().unwrap();
    assert_eq!(live_strides.len(), offline_strides.len());
    for (l, o) in live_strides.iter().zip(offline_strides) {
        assert!((l.stride_length_m - o["length_m"].as_f64().unwrap()).abs() < 1e-9);
        assert!((l.stride_time_s - o["duration_s"].as_f64().unwrap()).abs() < 1e-6);
    }
    // Steps too, with the heading change that shortens a turning step (the walk's first step
    // turns 8°; until 2026-12-23 a 32° "step" came before it: the weight shift from standing,
    // 0.9 s before the reference's first contact).
    let live_steps: Vec<Step> = on_topic(&messages, "gait/lb01/steps")
        .iter()
        .map(|m| Step::decode(m.data.as_slice()).unwrap())
        .collect();
    let offline_steps = offline["steps"].as_array().unwrap();
    assert_eq!(live_steps.len(), offline_steps.len());
    for (l, o) in live_steps.iter().zip(offline_steps) {
        assert!((l.step_length_m - o["length_m"].as_f64().unwrap()).abs() < 1e-9);
        let heading = o["heading_change_deg"].as_f64().unwrap();
        assert!(
            (l.heading_change_deg - heading).abs() < 1e-9,
            "{l:?} vs {o}"
        );
    }
    let turning = offline_steps
        .iter()
        .map(|o| o["heading_change_deg"].as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(turning > 5.0, "largest heading change of a step {turning}°");
    assert_eq!(
        on_topic(&messages, "gait/lb01/bouts").len(),
        offline["bouts"].as_array().unwrap().len()
    );
    // The live latency of a contact is bounded: the 2 s look-ahead + the 0.5 s hop + up to 0.25 s
    // from the impact's onset to its peak, then the vote on its side waits for the two contacts
    // after it, each at most 1.5 of the longest step period (1.2 s) later, or, when they do not
    // come, for one more hop past that. Only the contacts of the last seconds, decided when the
    // input ended, come earlier than 2 s.
    let end = t(on_topic(&messages, "gait/lb01/imu/calibrated")
        .iter()
        .map(|m| {
            ImuCalibrated::decode(m.data.as_slice())
                .unwrap()
                .stamp_ns()
                .unwrap()
        })
        .max()
        .unwrap());
    for e in live
        .iter()
        .filter(|e| e.r#type == GaitEventType::InitialContact as i32)
    {
        let at = t(e.stamp_ns().unwrap());
        assert!(
            e.detection_latency_s <= 2.0 + 2.0 * 0.5 + 0.25 + 2.0 * 1.5 * 1.2,
            "{e:?}"
        );
        assert!(at > end - 3.0 || e.detection_latency_s >= 2.0, "{e:?}");
        assert!(!e.early, "{e:?}");
    }
    // The early contacts: initial contacts within a second of the contact (the 0.1-s hop,
    // the 0.6-s look-ahead, the 0.25-s onset window and one sample), each named by at most one
    // final contact within 0.15 s of it.
    let early: Vec<GaitEvent> = on_topic(&messages, "gait/lb01/events/early")
        .iter()
        .map(|m| GaitEvent::decode(m.data.as_slice()).unwrap())
        .collect();
    assert!(early.len() >= offline_ics.len() / 2, "{early:?}");
    for e in &early {
        assert!(e.early, "{e:?}");
        assert_eq!(e.r#type, GaitEventType::InitialContact as i32, "{e:?}");
        assert!(
            (0.0..=0.1 + 0.6 + 0.25 + 0.01 + 1e-6).contains(&e.detection_latency_s),
            "{e:?}"
        );
        assert_ne!(e.event_index, 0);
    }
    let mut named = Vec::new();
    for f in live
        .iter()
        .filter(|f| f.r#type == GaitEventType::InitialContact as i32 && f.revises_early_index != 0)
    {
        let e = early
            .iter()
            .find(|e| e.event_index == f.revises_early_index)
            .unwrap_or_else(|| panic!("{f:?} names no early contact"));
        assert!(
            (t(e.stamp_ns().unwrap()) - t(f.stamp_ns().unwrap())).abs() <= 0.15 + 1e-6,
            "{e:?} {f:?}"
        );
        named.push(f.revises_early_index);
    }
    let count = named.len();
    named.sort();
    named.dedup();
    assert_eq!(named.len(), count, "an early contact named twice");
    let share = count as f64 / offline_ics.len() as f64;
    println!(
        "{count} of {} final contacts confirm or revise an early one ({} early)",
        offline_ics.len(),
        early.len()
    );
    assert!(share >= 0.6, "{share}");
}

/// Half an hour of daily activities (mobgap-lab's three Test11 trials, four times over), its
/// IMU CSV and recording.
fn long_recording(dir: &Path) -> Option<std::path::PathBuf> {
    let data = shared_data("mobgap-lab")?;
    let (mut csv_text, mut offset) = (String::new(), 0.0);
    for _ in 0..4 {
        for trial in ["HA-001", "HA-002", "MS-001"] {
            let (header, rows) = csv_rows(&data.join(format!("{trial}_Test11_Trial1.imu.csv")));
            if csv_text.is_empty() {
                csv_text = format!("{header}\n");
            }
            for row in &rows {
                let values: Vec<String> = row[1..].iter().map(|v| v.to_string()).collect();
                csv_text += &format!("{:.2},{}\n", row[0] + offset, values.join(","));
            }
            offset += rows.last().map_or(0.0, |r| r[0]) + 0.01;
        }
    }
    let csv = dir.join("long.imu.csv");
    std::fs::write(&csv, csv_text).unwrap();
    let mcap = dir.join("long.mcap");
    let output = gait(&[
        "import",
        &csv.to_string_lossy(),
        "-o",
        &mcap.to_string_lossy(),
        "--axes",
        AXES,
    ]);
    assert!(output.status.success(), "{}", text(&output));
    Some(mcap)
}

/// The recorded launch's steps of the bouts it reported (a left-out bout's steps were sent before
/// it was judged): (end, length), the end in seconds from `t0`.
fn reported_steps(out: &Path, t0: f64) -> Vec<(f64, f64)> {
    let messages = read_independently(&only_recording(out));
    let bouts: Vec<u64> = on_topic(&messages, "gait/lb01/bouts")
        .iter()
        .map(|m| {
            gait_schemas::v1::WalkingBout::decode(m.data.as_slice())
                .unwrap()
                .bout_index
        })
        .collect();
    on_topic(&messages, "gait/lb01/steps")
        .iter()
        .map(|m| Step::decode(m.data.as_slice()).unwrap())
        .filter(|s| bouts.contains(&s.bout_index))
        .map(|s| {
            let end = s.end_ic.unwrap();
            (
                end.seconds as f64 + end.nanos as f64 * 1e-9 - t0,
                s.step_length_m,
            )
        })
        .collect()
}

fn assert_same_steps(live: &[(f64, f64)], offline: &[(f64, f64)], what: &str) {
    assert_eq!(live.len(), offline.len(), "steps {what} and offline");
    for (l, o) in live.iter().zip(offline) {
        assert!((l.0 - o.0).abs() < 1e-5, "{what} {l:?} offline {o:?}");
        // A step too slow for the pendulum has no length on both sides (NaN / JSON null).
        let same_length = (l.1.is_nan() && o.1.is_nan()) || (l.1 - o.1).abs() < 1e-9;
        assert!(same_length, "{what} {l:?} offline {o:?}");
    }
}

/// A step's or stride's `length_m` from the JSON: a number, or NaN where it is null (no length:
/// lost samples, or a step too slow for the pendulum). Anything else fails.
fn length_of(v: &serde_json::Value) -> f64 {
    let length = &v["length_m"];
    if length.is_null() {
        assert!(v.get("length_m").is_some(), "no length_m in {v}");
        f64::NAN
    } else {
        length.as_f64().unwrap()
    }
}

#[test]
fn events_that_come_minutes_after_their_samples_give_the_offline_steps() {
    // Replayed as fast as it goes, the orientation reaches the parameter estimator straight
    // from the filter and the events through the detector: one path can run ahead by minutes of
    // the stream (every queue on the way fills). The estimator holds the samples until the
    // detector's progress says it has read them; before it did, it measured the events on
    // samples it had let go, or dropped them as late (of an hour's 1312 steps, 88 in a release
    // build, 19 in a debug one; of this half hour's 902, 6 to 67 when it happened, load
    // permitting). First the live graph at full speed…
    let dir = tempfile::tempdir().unwrap();
    let Some(recording) = long_recording(dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let graph = |out: &Path, recording: &Path, nodes: &str| {
        let launch = write_launch(
            dir.path(),
            free_port(),
            &format!(
                "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: parameters\n    bin: gait-parameter-estimator\n{nodes}  - id: replay\n    bin: gait-replay\n    args: ['{}', '--all']\n    params: {{ rate: 0 }}\n    on_exit: shutdown\n",
                out.display(),
                recording.display()
            ),
        );
        let output = gait(&["launch", &launch.to_string_lossy()]);
        assert!(output.status.success(), "{}", text(&output));
    };
    graph(
        &out,
        &recording,
        "  - id: events\n    bin: gait-event-detector\n  - id: orientation\n    bin: gait-orientation-filter\n",
    );
    let offline = analyze_json(&[&recording.to_string_lossy()], dir.path());
    let t0 = offline["time_origin_s"].as_f64().unwrap();
    let offline_steps: Vec<(f64, f64)> = offline["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["end_s"].as_f64().unwrap(), length_of(s)))
        .collect();
    assert!(offline_steps.len() > 800, "{}", offline_steps.len());
    assert_same_steps(&reported_steps(&out, t0), &offline_steps, "live");
    // …then, so that it does not depend on the machine's load, the same orientation, events and
    // progress replayed to the estimator alone with the events and the progress a minute after
    // the samples they were decided on (twice the time after which a bout is closed).
    let messages = read_independently(&only_recording(&out));
    let delayed = dir.path().join("delayed.mcap");
    let mut w = gait_io::RecordingWriter::create(&delayed, &Default::default()).unwrap();
    let mut all: Vec<(u64, &str, &str, &[u8])> = Vec::new();
    // Each stream keeps its order (the events of one decision share its time).
    let mut last = std::collections::HashMap::new();
    for m in &messages {
        let stamp = gait_schemas::v1::HeaderOnly::decode(m.data.as_slice())
            .ok()
            .and_then(|h| h.header)
            .and_then(|h| h.stamp)
            .and_then(|s| gait_schemas::time::ns_from_timestamp(&s));
        let at = match (m.topic.as_str(), stamp) {
            ("gait/lb01/orientation", Some(ns)) => ns,
            ("gait/lb01/events", Some(ns)) => {
                let e = GaitEvent::decode(m.data.as_slice()).unwrap();
                ns + (e.detection_latency_s * 1e9) as u64 + 60_000_000_000
            }
            ("gait/lb01/events/progress", Some(ns)) => ns + 60_000_000_000,
            _ => continue,
        };
        let at = at.max(*last.get(&m.topic).unwrap_or(&0));
        last.insert(&m.topic, at);
        all.push((at, &m.topic, &m.schema, &m.data));
    }
    all.sort_by_key(|m| m.0);
    for (sequence, (t, topic, schema, data)) in all.into_iter().enumerate() {
        w.write(topic, schema, sequence as u32, t, t, data).unwrap();
    }
    w.finish().unwrap();
    let late = dir.path().join("late");
    graph(&late, &delayed, "");
    assert_same_steps(
        &reported_steps(&late, t0),
        &offline_steps,
        "events a minute late",
    );
}

#[test]
fn the_json_and_csv_contract() {
    let dir = tempfile::tempdir().unwrap();
    let csv_dir = dir.path().join("tables");
    let csv = repo().join(WALK_CSV);
    let a = analyze_json(
        &[
            &csv.to_string_lossy(),
            "--axes",
            AXES,
            "--csv",
            &csv_dir.to_string_lossy(),
        ],
        dir.path(),
    );
    for e in a["events"].as_array().unwrap() {
        assert!(e["t_s"].is_f64());
        assert!(["initial_contact", "final_contact"].contains(&e["type"].as_str().unwrap()));
        assert!(["left", "right", "unknown"].contains(&e["side"].as_str().unwrap()));
        let confidence = e["side_confidence"].as_f64().unwrap();
        if e["side"] == "unknown" {
            assert_eq!(confidence, 0.0, "{e}");
        } else {
            assert!((0.5..=1.0).contains(&confidence), "{e}");
        }
    }
    // The summary says how sure the sides are: the share of the initial contacts at ≥ 0.95 and
    // below 0.9, the printed table too.
    let confidences: Vec<f64> = a["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"] == "initial_contact")
        .map(|e| e["side_confidence"].as_f64().unwrap())
        .collect();
    let share = |keep: &dyn Fn(f64) -> bool| {
        100.0 * confidences.iter().filter(|&&c| keep(c)).count() as f64 / confidences.len() as f64
    };
    let summary = &a["summary"];
    assert_eq!(
        summary["side_confidence_high_percent"].as_f64().unwrap(),
        share(&|c| c >= 0.95)
    );
    assert_eq!(
        summary["side_confidence_low_percent"].as_f64().unwrap(),
        share(&|c| c < 0.9)
    );
    let printed = text(&gait(&["analyze", &csv.to_string_lossy(), "--axes", AXES]));
    assert!(
        printed.contains(&format!(
            "sides: {:.0} % of the {} initial contacts sure",
            share(&|c| c >= 0.95),
            confidences.len()
        )),
        "{printed}"
    );
    let strides = a["strides"].as_array().unwrap();
    assert!(!strides.is_empty());
    for s in strides {
        for key in [
            "start_s",
            "end_s",
            "length_m",
            "duration_s",
            "speed_mps",
            "stance_s",
            "swing_s",
        ] {
            assert!(s[key].is_f64() || s[key].is_null(), "{key}: {s}");
        }
        assert!(s["side"].is_string());
        let (l, d) = (
            s["length_m"].as_f64().unwrap(),
            s["duration_s"].as_f64().unwrap(),
        );
        assert!((0.3..2.0).contains(&l) && (0.6..2.5).contains(&d), "{s}");
    }
    let bouts = a["bouts"].as_array().unwrap();
    assert_eq!(bouts.len(), 1, "one straight walk");
    for key in [
        "start_s",
        "end_s",
        "n_steps",
        "cadence_steps_per_min",
        "walking_speed_mps",
        "stride_length_m",
    ] {
        assert!(bouts[0][key].is_number(), "{key}");
    }
    let cadence = bouts[0]["cadence_steps_per_min"].as_f64().unwrap();
    assert!((80.0..120.0).contains(&cadence), "{cadence}");
    assert!(a["summary"]["n_steps"].as_u64().unwrap() >= 8);
    // Each foot's gait cycle apart: obliquity and rotation are mirror images in the two (the
    // pelvis drops and turns toward the swinging side), so one mean of both cancelled them.
    let curves = bouts[0]["pelvis_cycle"].as_array().unwrap();
    assert_eq!(curves.len(), 6);
    let curve = |side: &str, angle: &str| -> Vec<f64> {
        let c = curves
            .iter()
            .find(|c| c["side"] == side && c["angle"] == angle)
            .unwrap_or_else(|| panic!("no {side} {angle} curve"));
        assert!(c["cycles"].as_u64().unwrap() >= 3, "{c}");
        let mean: Vec<f64> = c["mean_deg"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(mean.len(), 101);
        mean
    };
    for angle in ["obliquity", "rotation"] {
        let (l, r) = (curve("left", angle), curve("right", angle));
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let (ml, mr) = (mean(&l), mean(&r));
        let cov: f64 = l.iter().zip(&r).map(|(a, b)| (a - ml) * (b - mr)).sum();
        let var = |x: &[f64], m: f64| x.iter().map(|a| (a - m) * (a - m)).sum::<f64>();
        let corr = cov / (var(&l, ml) * var(&r, mr)).sqrt();
        // Measured on this walk: −0.95 and −0.94.
        assert!(
            corr < -0.8,
            "{angle}: left and right cycles correlate {corr}"
        );
    }
    let _ = curve("left", "tilt");
    let _ = curve("right", "tilt");
    for name in ["events.csv", "steps.csv", "strides.csv", "bouts.csv"] {
        let text = std::fs::read_to_string(csv_dir.join(name)).unwrap();
        assert!(text.lines().count() >= 2, "{name}");
    }
}

/// A fixed sensor rotation: `a` degrees about x, then `b` degrees about the new z.
fn mounting(a: f64, b: f64) -> impl Fn([f64; 3], [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (a, b) = (a.to_radians(), b.to_radians());
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, a.cos(), -a.sin()],
        [0.0, a.sin(), a.cos()],
    ];
    let rz = [
        [b.cos(), -b.sin(), 0.0],
        [b.sin(), b.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| rx[i][k] * rz[k][j]).sum();
        }
    }
    let rot = move |x: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|k| r[i][k] * x[k]).sum())
    };
    move |acc, gyr| (rot(acc), rot(gyr))
}

/// The lab walk's rows with the sensor turned by a fixed rotation (a tilted, turned mounting).
fn rotated_csv(dir: &Path) -> std::path::PathBuf {
    lab_walk_csv_mapped(&dir.join("tilted.imu.csv"), mounting(25.0, 40.0))
}

#[test]
fn a_tilted_sensor_without_axes_gives_the_same_walk() {
    let dir = tempfile::tempdir().unwrap();
    let reference = analyze_json(
        &[&repo().join(WALK_CSV).to_string_lossy(), "--axes", AXES],
        dir.path(),
    );
    let tilted = analyze_json(&[&rotated_csv(dir.path()).to_string_lossy()], dir.path());
    // Without axes the sides' direction is learned in the sensor's axes, so the same unit
    // mounted otherwise must give the same sides as mounted as recorded.
    let untilted = analyze_json(&[&repo().join(WALK_CSV).to_string_lossy()], dir.path());
    let (a, b) = (contacts(&reference), contacts(&tilted));
    assert_eq!(a.len(), b.len(), "{a:?}\n{b:?}");
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 0.02, "{x} vs {y}");
    }
    let sides = |j: &serde_json::Value| -> Vec<String> {
        j["events"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["type"] == "initial_contact")
            .map(|e| e["side"].as_str().unwrap().to_owned())
            .collect()
    };
    assert_eq!(
        sides(&untilted),
        sides(&tilted),
        "left/right from the vertical and the walk, not the sensor axes"
    );
    // Learned from the walk, the sides are the body axes' but where the session has not yet
    // learned its direction (the first two contacts of this 12-contact walk, measured).
    let agree = sides(&reference)
        .iter()
        .zip(&sides(&tilted))
        .filter(|(x, y)| x == y)
        .count();
    assert!(agree >= 10, "{agree} of 12 sides as with the axes");
}

/// The lab walk resampled to `fs` by linear interpolation.
fn resampled_csv(dir: &Path, fs: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo().join(WALK_CSV)).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let (t0, t1) = (rows[0][0], rows[rows.len() - 1][0]);
    let mut out = format!("{}\n", text.lines().next().unwrap());
    let mut j = 0;
    let mut t = t0;
    while t <= t1 {
        while j + 2 < rows.len() && rows[j + 1][0] <= t {
            j += 1;
        }
        let w = (t - rows[j][0]) / (rows[j + 1][0] - rows[j][0]);
        let v: Vec<String> = (1..7)
            .map(|k| format!("{}", rows[j][k] + w * (rows[j + 1][k] - rows[j][k])))
            .collect();
        out.push_str(&format!("{t},{}\n", v.join(",")));
        t += 1.0 / fs;
    }
    let path = dir.join(format!("walk-{fs}.imu.csv"));
    std::fs::write(&path, out).unwrap();
    path
}

/// A logger that stamps in Unix time: the analysis counts from the first sample (the contract's
/// "seconds from the start of the input") and says where that was; `duration_s` is the input's.
#[test]
fn a_csv_stamped_in_unix_time_gives_the_same_walk_from_its_start() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join(WALK_CSV)).unwrap();
    let origin = 1_765_000_000.0;
    let mut unix = format!("{}\n", text.lines().next().unwrap());
    for line in text.lines().skip(1) {
        let (t, rest) = line.split_once(',').unwrap();
        unix += &format!("{:.4},{rest}\n", origin + t.parse::<f64>().unwrap());
    }
    let csv = dir.path().join("unix.imu.csv");
    std::fs::write(&csv, unix).unwrap();
    let plain = analyze_json(
        &[&repo().join(WALK_CSV).to_string_lossy(), "--axes", AXES],
        dir.path(),
    );
    let stamped = analyze_json(&[&csv.to_string_lossy(), "--axes", AXES], dir.path());
    assert_eq!(plain["time_origin_s"], 0.0);
    assert_eq!(stamped["time_origin_s"], origin);
    let (a, b) = (contacts(&plain), contacts(&stamped));
    assert!(!a.is_empty());
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    assert!(
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-3),
        "{a:?} vs {b:?}"
    );
    let d = |v: &serde_json::Value| v["duration_s"].as_f64().unwrap();
    assert!((d(&plain) - d(&stamped)).abs() < 1e-3 && d(&plain) < 3600.0);
}

#[test]
fn other_sampling_rates_give_the_same_walk() {
    let dir = tempfile::tempdir().unwrap();
    let reference = contacts(&analyze_json(
        &[&repo().join(WALK_CSV).to_string_lossy(), "--axes", AXES],
        dir.path(),
    ));
    for fs in [50.0, 238.0] {
        let other = contacts(&analyze_json(
            &[
                &resampled_csv(dir.path(), fs).to_string_lossy(),
                "--axes",
                AXES,
            ],
            dir.path(),
        ));
        assert_eq!(
            other.len(),
            reference.len(),
            "{fs} Hz: {other:?} vs {reference:?}"
        );
        // Within one sample period at 50 Hz… except where the signal itself is ambiguous (the
        // last steps of the walk have two rises): at least 90 % within 30 ms, all within 0.2 s.
        let d: Vec<f64> = reference
            .iter()
            .zip(&other)
            .map(|(x, y)| (x - y).abs())
            .collect();
        let close = d.iter().filter(|d| **d <= 0.03).count();
        assert!(
            close * 10 >= d.len() * 9 && d.iter().all(|d| *d <= 0.2),
            "{fs} Hz: {reference:?} vs {other:?}"
        );
    }
}

/// The same walk 1.5 times slower (the steps as long, the cadence 100 → 65 steps/min, as a slow
/// patient's): the detector's parameters are in seconds and follow the cadence, so the steady
/// walk's contacts are the original's × 1.5 and its strides as long. Only the walk's ends
/// change: the slowed walk's gentler first and last steps fall below the walking threshold
/// (an acceleration), and the false contact of gait initiation goes with them; a first or last
/// contact may be the smoothed onset in one walk and the impact's own in the other.
#[test]
fn a_walk_played_slower_gives_the_same_steps() {
    let dir = tempfile::tempdir().unwrap();
    let factor = 1.5;
    let csv = csv_slowed(
        &repo().join(WALK_CSV),
        &dir.path().join("slow.imu.csv"),
        factor,
    );
    let args = ["--axes", AXES, "--leg-length", "0.964"];
    let original = analyze_json(
        &[
            &[repo().join(WALK_CSV).to_string_lossy().as_ref()],
            &args[..],
        ]
        .concat(),
        dir.path(),
    );
    let slowed = analyze_json(
        &[&[csv.to_string_lossy().as_ref()], &args[..]].concat(),
        dir.path(),
    );
    let expected: Vec<f64> = contacts(&original).iter().map(|t| t * factor).collect();
    let got = contacts(&slowed);
    let near = |t: f64, among: &[f64]| among.iter().any(|x| (x - t).abs() <= 0.05);
    // The walk's first and last contacts may also differ by the impact onset's reach (11 % of
    // the slowed 0.83-s step): whether the walk is regular enough for the impact's own onset
    // (the 3-s frame's periodicity, in seconds) changes at the ends with their gentler steps.
    let reach = 0.11 * 0.55 * factor;
    let near_end = |t: f64| expected.iter().any(|x| (x - t).abs() <= 0.05 + reach);
    let ends = [got.first().copied(), got.last().copied()];
    assert!(
        got.iter()
            .all(|&t| near(t, &expected) || (ends.contains(&Some(t)) && near_end(t))),
        "{got:?} vs {expected:?}"
    );
    let kept = expected.iter().filter(|&&t| near(t, &got)).count();
    assert!(kept + 2 >= expected.len(), "{got:?} vs {expected:?}");
    // The same strides (by their start) are as long, to 5 %.
    let strides = |a: &serde_json::Value| -> Vec<(f64, f64)> {
        a["strides"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|s| Some((s["start_s"].as_f64()?, s["length_m"].as_f64()?)))
            .collect()
    };
    let before = strides(&original);
    let mut compared = 0;
    for (start, length) in strides(&slowed) {
        let Some((_, was)) = before
            .iter()
            .find(|(t, _)| (t * factor - start).abs() <= 0.05)
        else {
            continue;
        };
        compared += 1;
        assert!(
            (length / was - 1.0).abs() < 0.05,
            "stride at {start} s: {length} m, was {was} m"
        );
    }
    assert!(compared >= 6, "{compared} strides compared");
    let cadence = |a: &serde_json::Value| a["bouts"][0]["cadence_steps_per_min"].as_f64().unwrap();
    let ratio = cadence(&slowed) * factor / cadence(&original);
    assert!((ratio - 1.0).abs() < 0.05, "cadence ratio {ratio}");
}

fn rows_of<'a>(
    results: &'a serde_json::Value,
    system: &'a str,
) -> impl Iterator<Item = &'a serde_json::Value> {
    results
        .as_array()
        .unwrap()
        .iter()
        .filter(move |r| r["system"] == system)
}

#[test]
fn mobgap_lab_evaluation() {
    let Some(results) = evaluation_json("analyze-eval", "mobgap-lab") else {
        return;
    };
    let (mut tp, mut fp, mut fn_, mut lr_ok, mut lr_n, mut abs_err) =
        (0.0, 0.0, 0.0, 0.0, 0.0, Vec::new());
    for r in results
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["system"] == "INDIP")
    {
        let ic = &r["score"]["initial_contacts"];
        tp += ic["tp"].as_f64().unwrap();
        fp += ic["fp"].as_f64().unwrap();
        fn_ += ic["fn_"].as_f64().unwrap();
        lr_ok += ic["side_correct"].as_f64().unwrap();
        lr_n += ic["side_checked"].as_f64().unwrap();
        abs_err.extend(
            ic["abs_error_s"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap()),
        );
    }
    let f1 = 2.0 * tp / (2.0 * tp + fp + fn_);
    let timing_ms = 1000.0 * abs_err.iter().sum::<f64>() / abs_err.len() as f64;
    let lr = lr_ok / lr_n;
    eprintln!("INDIP pooled: IC F1 {f1:.3}, timing {timing_ms:.0} ms, L/R {lr:.3}");
    // Mobilise-D's published figures in the lab: IC timing ≈ 55 ms, L/R accuracy 0.80 (McCamley),
    // 0.87 (Ben Mansour, the best); ours 0.94 since the side is taken against the neighbouring
    // steps and voted on by the neighbouring contacts.
    assert!(timing_ms <= 55.0, "IC timing {timing_ms} ms");
    assert!(lr >= 0.935, "L/R accuracy {lr}");
    // Regression floor (not the target): the pooled IC F1 this version reached, 0.80.
    assert!(f1 >= 0.78, "IC F1 {f1}");
    // Final contacts on the straight walks: every annotated one found, and none of ours inside
    // the annotated span without one (the toe-off between a bout's first two initial contacts,
    // which the references never annotate, is not scored: it counted as 1-2 false ones a trial).
    for system in ["INDIP", "Stereophoto"] {
        for r in
            rows_of(&results, system).filter(|r| r["trial"].as_str().unwrap().contains("Test5"))
        {
            let fc = &r["score"]["final_contacts"];
            assert_eq!(fc["fn_"], 0, "{system} {}: {fc}", r["trial"]);
            assert!(
                fc["fp"].as_u64().unwrap() <= 1,
                "{system} {}: {fc}",
                r["trial"]
            );
        }
    }

    // The straight walks (Test5) against both references: Mobilise-D's published lab figures for
    // cadence (3.3 steps/min) and stride length (0.10 m) per walking bout.
    let pooled_mae = |system: &str, test: &str, key: &str| {
        let errors: Vec<f64> = results
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["system"] == system && r["trial"].as_str().unwrap().contains(test))
            .flat_map(|r| r["score"][key]["errors"].as_array().unwrap().clone())
            .map(|v| v.as_f64().unwrap().abs())
            .collect();
        assert!(!errors.is_empty(), "{system} {test} {key}");
        errors.iter().sum::<f64>() / errors.len() as f64
    };
    for system in ["INDIP", "Stereophoto"] {
        let cadence = pooled_mae(system, "_Test5_", "bout_cadence_spm");
        let length = pooled_mae(system, "_Test5_", "bout_stride_length_m");
        eprintln!(
            "{system} Test5: cadence MAE {cadence:.2} steps/min, stride length {length:.3} m"
        );
        assert!(cadence <= 3.3, "{system} Test5 cadence MAE {cadence}");
        assert!(length <= 0.10, "{system} Test5 stride length MAE {length}");
        // The reference's own contacts through our bout summary: on steady straight walks the
        // two definitions of cadence (steps per minute; the mean of 120 / stride time) agree to
        // within a few steps/min, in the daily activities they part (measured 1.7 and 6.6 INDIP).
        let straight = pooled_mae(system, "_Test5_", "reference_contacts_cadence_spm");
        let daily = pooled_mae(system, "_Test11_", "reference_contacts_cadence_spm");
        eprintln!(
            "{system}: definitions of cadence differ by {straight:.1} (Test5), {daily:.1} (Test11)"
        );
        assert!(straight < 2.5 && daily > 4.0, "{straight} {daily}");
    }
    // The reference strides we miss are the slow ones (turning, shuffling: 0.34 against 0.82 m/s
    // INDIP), and against the reference's strides we found our bout speed is nearer (0.084 m/s,
    // bias −0.035, against 0.101, +0.052).
    let pooled = |key: &str| -> Vec<f64> {
        rows_of(&results, "INDIP")
            .flat_map(|r| r["score"][key].as_array().unwrap().clone())
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let average = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (missed, found) = (
        pooled("missed_stride_speeds_mps"),
        pooled("found_stride_speeds_mps"),
    );
    assert!(
        missed.len() >= 30 && found.len() >= 80 && average(&missed) < 0.6 * average(&found),
        "missed {} at {}, found {} at {}",
        missed.len(),
        average(&missed),
        found.len(),
        average(&found)
    );
    let bout_errors = |key: &str| -> Vec<f64> {
        rows_of(&results, "INDIP")
            .flat_map(|r| r["score"][key]["errors"].as_array().unwrap().clone())
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let bias = |v: &[f64]| average(v);
    let (all_strides, found_strides) = (
        bout_errors("bout_speed_mps"),
        bout_errors("bout_speed_found_strides_mps"),
    );
    assert!(
        bias(&found_strides).abs() < bias(&all_strides).abs(),
        "{} vs {}",
        bias(&found_strides),
        bias(&all_strides)
    );
    // The two references against each other, on the trials that have both: every such trial's
    // Stereophoto row carries them, and they differ by several centimetres per stride (0.063 m).
    let rows = results.as_array().unwrap();
    let both: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| r.get("references").is_some())
        .collect();
    assert!(
        both.len() >= 6 && both.iter().all(|r| r["system"] == "Stereophoto"),
        "{} rows with both references",
        both.len()
    );
    let strides: Vec<f64> = both
        .iter()
        .flat_map(|r| {
            r["references"]["stride_length_m"]["errors"]
                .as_array()
                .unwrap()
                .clone()
        })
        .map(|v| v.as_f64().unwrap().abs())
        .collect();
    let mae = strides.iter().sum::<f64>() / strides.len() as f64;
    assert!(
        strides.len() >= 100 && (0.03..0.10).contains(&mae),
        "{} strides, MAE {mae}",
        strides.len()
    );
    // Their contacts differ by about as much as ours differ from either (49 ms), and on the MS
    // participant's straight walks INDIP puts the right foot's contacts > 0.1 s after the
    // cameras do (the left foot's agree): a side-specific lag of one reference.
    let lags = |row: &serde_json::Value, side: &str| -> Vec<f64> {
        row["references"][format!("initial_contact_{side}_s")]["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| -v.as_f64().unwrap())
            .collect()
    };
    let all: Vec<f64> = both
        .iter()
        .flat_map(|r| [lags(r, "left"), lags(r, "right")].concat())
        .collect();
    let contact_mae = all.iter().map(|e| e.abs()).sum::<f64>() / all.len() as f64;
    assert!(
        all.len() >= 150 && (0.02..0.08).contains(&contact_mae),
        "{} contacts, MAE {contact_mae}",
        all.len()
    );
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    for trial in ["MS-001_Test5_Trial1", "MS-001_Test5_Trial2"] {
        let row = both.iter().find(|r| r["trial"] == trial).unwrap();
        let (left, right) = (median(lags(row, "left")), median(lags(row, "right")));
        assert!(
            right > 0.1 && left.abs() < 0.05,
            "{trial}: INDIP − Stereophoto left {left}, right {right}"
        );
    }
}

/// Mobilise-D's combined evaluation (`trial_*` of `gait analyze-eval`): per trial, the median of
/// the bouts' cadence, speed and stride length of `gait analyze`'s JSON against the median of the
/// reference's bouts, one pair per trial.
#[test]
fn the_combined_evaluation_compares_each_trial_by_its_bouts_medians() {
    let Some(results) = evaluation_json("analyze-eval", "mobgap-lab") else {
        return;
    };
    let Some(csv) = shared_data("mobgap-lab/MS-001_Test11_Trial1.imu.csv") else {
        return;
    };
    let reference = reference_json(&csv.with_file_name("MS-001_Test11_Trial1.reference.json"));
    let leg = reference["participant"]["sensor_height_m"].to_string();
    let dir = tempfile::tempdir().unwrap();
    let a = analyze_json(
        &[&csv.to_string_lossy(), "--axes", AXES, "--leg-length", &leg],
        dir.path(),
    );
    let median = |mut v: Vec<f64>| {
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        let n = v.len();
        assert!(n > 0);
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let values = |bouts: &serde_json::Value, key: &str| -> Vec<f64> {
        bouts
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|b| b[key].as_f64())
            .collect()
    };
    for system in ["INDIP", "Stereophoto"] {
        let row = rows_of(&results, system)
            .find(|r| r["trial"] == "MS-001_Test11_Trial1")
            .unwrap();
        let bouts = &reference["systems"][system]["walking_bouts"];
        for (key, ours, theirs) in [
            (
                "trial_cadence_spm",
                values(&a["bouts"], "cadence_steps_per_min"),
                values(bouts, "cadence_steps_per_min"),
            ),
            (
                "trial_speed_mps",
                values(&a["bouts"], "walking_speed_mps"),
                values(bouts, "walking_speed_mps"),
            ),
            (
                "trial_stride_length_m",
                values(&a["bouts"], "stride_length_m"),
                values(bouts, "avg_stride_length_m"),
            ),
        ] {
            let scored = &row["score"][key]["errors"];
            assert_eq!(
                scored.as_array().unwrap().len(),
                1,
                "{system} {key}: {scored}"
            );
            let expected = median(ours) - median(theirs);
            let got = scored[0].as_f64().unwrap();
            assert!(
                (got - expected).abs() < 1e-9,
                "{system} {key}: {got} vs {expected}"
            );
        }
    }
}

/// In a daily-activities trial (turns, shuffling) no two initial contacts are closer than the
/// shortest step the detector allows (`min_step_s`, 0.3 s): before, each interval's own smoothing
/// found a peak at an interval's edge again, 12 such pairs in the three Test11 trials (8 in this
/// one, some 30 ms apart).
#[test]
fn no_contact_follows_another_by_less_than_a_step() {
    let Some(csv) = shared_data("mobgap-lab/MS-001_Test11_Trial1.imu.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let a = analyze_json(&[&csv.to_string_lossy(), "--axes", AXES], dir.path());
    let min_step_s = a["parameters"]["detector"]["min_step_s"].as_f64().unwrap();
    let ics = contacts(&a);
    assert!(ics.len() > 100, "{} contacts", ics.len());
    for w in ics.windows(2) {
        assert!(
            w[1] - w[0] > min_step_s,
            "contacts at {} and {} s",
            w[0],
            w[1]
        );
    }
}

/// A daily-activities trial (3.8 min, turns, an MS patient's shuffling) from a sensor worn turned
/// 130° about the body's vertical and tilted 30°, analysed without `--axes`: the same contacts
/// and stride lengths as with the axes given (the vertical from gravity, forward from the
/// walking; measured: equal to 1e-13), the same sides as without the axes as recorded. `gait analyze-eval --infer-axes` scores a whole folder that
/// way.
#[test]
fn a_turned_and_tilted_sensor_in_daily_activities_gives_the_same_analysis() {
    let Some(csv) = shared_data("mobgap-lab/MS-001_Test11_Trial1.imu.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let reference = analyze_json(&[&csv.to_string_lossy(), "--axes", AXES], dir.path());
    // mobgap's x is up: 130° about x turns the sensor about the vertical, 30° about z tilts it.
    let turned = csv_mapped(
        &csv,
        &dir.path().join("turned.imu.csv"),
        mounting(130.0, 30.0),
    );
    let turned = analyze_json(&[&turned.to_string_lossy()], dir.path());
    let as_recorded = analyze_json(&[&csv.to_string_lossy()], dir.path());
    let (a, b) = (contacts(&reference), contacts(&turned));
    assert!(a.len() > 100, "{} contacts", a.len());
    assert_eq!(a.len(), b.len(), "{a:?}\n{b:?}");
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-6, "{x} vs {y}");
    }
    let column = |j: &serde_json::Value, table: &str, key: &str| -> Vec<serde_json::Value> {
        j[table]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e[key].clone())
            .collect()
    };
    // Without axes the sides' direction is learned in the sensor's axes: the same as the unit
    // mounted as recorded, and the body axes' but where the session was still learning it or a
    // contact's sway was weak (197 of 209 events, measured).
    let sides = column(&turned, "events", "side");
    assert_eq!(column(&as_recorded, "events", "side"), sides);
    let agree = column(&reference, "events", "side")
        .iter()
        .zip(&sides)
        .filter(|(x, y)| x == y)
        .count();
    assert!(
        agree * 100 >= sides.len() * 90,
        "{agree} of {} sides as with the axes",
        sides.len()
    );
    let (la, lb) = (
        column(&reference, "strides", "length_m"),
        column(&turned, "strides", "length_m"),
    );
    assert_eq!(la.len(), lb.len());
    for (x, y) in la.iter().zip(&lb) {
        // A stride with a step too slow for the pendulum has no length in either analysis.
        match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= 1e-6, "stride length {x} vs {y} m"),
            _ => assert!(x.is_null() && y.is_null(), "stride length {x} vs {y}"),
        }
    }
}

/// The printed table gives each foot's pelvic range of motion when the body axes are known,
/// and leaves it out when they are not (the angles would be the sensor's); without them it says
/// why no side is sure.
#[test]
fn the_table_shows_pelvis_ranges_only_with_the_axes() {
    let csv = repo().join(WALK_CSV);
    let with = gait(&["analyze", &csv.to_string_lossy(), "--axes", AXES]);
    assert!(with.status.success(), "{}", text(&with));
    let with = String::from_utf8_lossy(&with.stdout).into_owned();
    let row = with
        .lines()
        .find(|l| l.starts_with("pelvic rotation range"))
        .unwrap_or_else(|| panic!("{with}"));
    // Two feet, each "x.x (n cycles)"; the lab walk's rotation ranges are 5–8°.
    let ranges: Vec<f64> = row
        .replace('(', " ")
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(ranges.len(), 4, "{row}");
    assert!(
        (3.0..15.0).contains(&ranges[0]) && (3.0..15.0).contains(&ranges[2]),
        "{row}"
    );
    assert!(!with.contains("without --axes"), "{with}");
    let without = gait(&["analyze", &csv.to_string_lossy()]);
    assert!(without.status.success(), "{}", text(&without));
    let without = String::from_utf8_lossy(&without.stdout).into_owned();
    assert!(!without.contains("pelvic"));
    assert!(
        without.contains("without --axes which way is right is weighed from the pelvis's yaw rate"),
        "{without}"
    );
}

/// The lab walk with 0.15 s lost every 2 s (a lossy radio link): the contacts inside the walk
/// are found as without the loss, the loss is counted in `input_gaps`, and the steps it cut have
/// no length.
#[test]
fn lost_samples_are_counted_and_the_walk_is_still_found() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join(WALK_CSV)).unwrap();
    let lost = |i: usize| (100..115).contains(&(i % 200));
    let mut kept: Vec<&str> = vec![text.lines().next().unwrap()];
    kept.extend(
        text.lines()
            .skip(1)
            .enumerate()
            .filter(|(i, _)| !lost(*i))
            .map(|(_, l)| l),
    );
    let gappy = dir.path().join("gappy.imu.csv");
    std::fs::write(&gappy, kept.join("\n") + "\n").unwrap();
    let n_lost = text
        .lines()
        .skip(1)
        .enumerate()
        .filter(|(i, _)| lost(*i))
        .count();

    let whole = analyze_json(&[&repo().join(WALK_CSV).to_string_lossy()], dir.path());
    let cut = analyze_json(&[&gappy.to_string_lossy()], dir.path());
    assert_eq!(
        cut["input_gaps"]["interpolated_samples"].as_u64(),
        Some(n_lost as u64),
        "{}",
        cut["input_gaps"]
    );
    assert_eq!(
        whole["input_gaps"]["interpolated_samples"].as_u64(),
        Some(0)
    );
    let (a, b) = (contacts(&whole), contacts(&cut));
    // Those whose impact was received (no sample lost within 0.2 s; the walk is at 100 Hz),
    // but the walk's first and last: at the onset the step periodicity is marginal, and a
    // filled gap in the 3-s window can tip it (measured: the gap at 5.0 s drops the 4.12 s one).
    let received = |t: f64| {
        let i = (t * 100.0).round() as usize;
        (i.saturating_sub(20)..i + 20).all(|j| !lost(j))
    };
    let inner = &a[1..a.len() - 1];
    assert!(inner.iter().filter(|t| received(**t)).count() >= 6, "{a:?}");
    for t in inner.iter().filter(|t| received(**t)) {
        assert!(
            b.iter().any(|u| (u - t).abs() <= 0.03),
            "contact at {t} s lost: {b:?}"
        );
    }
    let lengths: Vec<Option<f64>> = cut["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["length_m"].as_f64())
        .collect();
    assert!(lengths.iter().any(|l| l.is_none()), "{lengths:?}");
    assert!(lengths.iter().filter(|l| l.is_some()).count() >= lengths.len() / 2);
}

/// An IMU moved by hand is not a walking pelvis: BROAD's eight trials (rotations, translations,
/// tapping, a vibrating phone, a magnet; no walking at all) ran 585 s of their 1 530 s as walking
/// bouts before the posture and excursion checks, with strides up to 4.4 m; now 141 s (mobgap's
/// pipeline on the same trials: 247 s), every bout left out is counted in the JSON.
#[test]
fn a_sensor_moved_by_hand_is_not_walking() {
    let Some(dir_in) = shared_data("broad-subset") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (mut walking_s, mut duration_s, mut posture, mut excursion) = (0.0, 0.0, 0, 0);
    let mut trials: Vec<_> = std::fs::read_dir(&dir_in)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".imu.csv"))
        .collect();
    trials.sort();
    assert_eq!(trials.len(), 8, "{trials:?}");
    for csv in &trials {
        let a = analyze_json(&[&csv.to_string_lossy()], dir.path());
        let bouts = a["bouts"].as_array().unwrap();
        let walked = bouts.iter().fold(0.0, |s, b| {
            s + b["end_s"].as_f64().unwrap() - b["start_s"].as_f64().unwrap()
        });
        for b in bouts {
            let stride = b["stride_length_m"].as_f64().unwrap_or(0.0);
            assert!(stride < 3.0, "{}: a {stride}-m stride", csv.display());
        }
        eprintln!(
            "{}: {walked:.1} s walking, left out {}",
            csv.display(),
            a["left_out_bouts"]
        );
        walking_s += walked;
        duration_s += a["duration_s"].as_f64().unwrap();
        posture += a["left_out_bouts"]["unsteady_posture"].as_u64().unwrap();
        excursion += a["left_out_bouts"]["implausible_excursion"]
            .as_u64()
            .unwrap();
    }
    eprintln!(
        "BROAD: {walking_s:.0} s of {duration_s:.0} s reported as walking; left out {posture} + {excursion} bouts"
    );
    assert!(
        walking_s < 0.15 * duration_s,
        "{walking_s} s of {duration_s} s"
    );
    assert!(posture >= 10 && excursion >= 2, "{posture} {excursion}");
    // The report says so too (the tapped sensor: every bout left out).
    let tapped = dir_in.join("24_disturbed_tapping_A.imu.csv");
    let html = dir.path().join("report.html");
    let out = gait(&[
        "report",
        &tapped.to_string_lossy(),
        "-o",
        &html.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let html = std::fs::read_to_string(&html).unwrap();
    assert!(html.contains("Not walking, left out: 6 bout(s)"), "{html}");
}

/// A folder and several inputs at once: one JSON per input, one row per session in
/// sessions.csv, a corrupt input reported by name and skipped while the others are written.
#[test]
fn a_cohort_is_analysed_at_once_and_a_bad_file_is_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("cohort");
    std::fs::create_dir_all(&data).unwrap();
    let walk = repo().join("recordings/lab-walk.mcap");
    std::fs::copy(&walk, data.join("s01.mcap")).unwrap();
    std::fs::copy(
        repo().join("recordings/lab-walk.imu.csv"),
        data.join("s02.imu.csv"),
    )
    .unwrap();
    let bytes = std::fs::read(&walk).unwrap();
    std::fs::write(data.join("s03.mcap"), &bytes[..bytes.len() / 3]).unwrap();
    std::fs::write(data.join("notes.txt"), "not an input").unwrap();
    let out = dir.path().join("results");
    let d = data.to_string_lossy().into_owned();
    let o = out.to_string_lossy().into_owned();
    let run = gait(&[
        "analyze",
        &d,
        "--axes",
        "x=up,y=right,z=forward",
        "--out",
        &o,
    ]);
    assert!(
        !run.status.success(),
        "a failed input makes the run fail: {}",
        text(&run)
    );
    let all = text(&run);
    assert!(all.contains("skipped") && all.contains("s03.mcap"), "{all}");
    assert!(!all.contains("panicked"), "{all}");
    // The good ones are written, and each equals a single run of the same file.
    let single = dir.path().join("single.json");
    let one = gait(&[
        "analyze",
        &data.join("s01.mcap").to_string_lossy(),
        "--axes",
        "x=up,y=right,z=forward",
        "--json",
        &single.to_string_lossy(),
    ]);
    assert!(one.status.success(), "{}", text(&one));
    assert_eq!(
        std::fs::read(out.join("s01.json")).unwrap(),
        std::fs::read(&single).unwrap()
    );
    assert!(out.join("s02.json").exists());
    assert!(!out.join("s03.json").exists());
    let (head, rows) = {
        let text = std::fs::read_to_string(out.join("sessions.csv")).unwrap();
        let mut lines = text.lines().map(str::to_owned);
        (lines.next().unwrap(), lines.collect::<Vec<_>>())
    };
    assert!(
        head.starts_with("input,name,status,error,duration_s,n_bouts,n_steps"),
        "{head}"
    );
    assert_eq!(rows.len(), 3, "{rows:?}");
    assert!(rows[0].contains(",s01,ok,"), "{}", rows[0]);
    assert!(rows[2].contains(",s03,error,"), "{}", rows[2]);
    // Several inputs without --out, or with --json, are refused.
    assert_clean_failure(&gait(&["analyze", &d]), "--out DIR");
    let s1 = data.join("s01.mcap").to_string_lossy().into_owned();
    let s2 = data.join("s02.imu.csv").to_string_lossy().into_owned();
    assert_clean_failure(
        &gait(&["analyze", &s1, &s2, "--json", &single.to_string_lossy()]),
        "--out DIR",
    );
    // Two cores give the same files as one.
    let out2 = dir.path().join("results2");
    let run2 = gait(&[
        "analyze",
        &s1,
        &s2,
        "--axes",
        "x=up,y=right,z=forward",
        "--out",
        &out2.to_string_lossy(),
        "--jobs",
        "1",
    ]);
    assert!(run2.status.success(), "{}", text(&run2));
    for name in ["s01.json", "s02.json"] {
        assert_eq!(
            std::fs::read(out.join(name)).unwrap(),
            std::fs::read(out2.join(name)).unwrap()
        );
    }
}

/// A run of contacts that made no bout is a row of bouts.csv with its reason, so no bout index
/// is missing from the tables unsaid; turns.csv holds the JSON's turns.
#[test]
fn the_tables_say_which_bouts_were_left_out_and_why() {
    let Some(tapped) = shared_data("broad-subset/24_disturbed_tapping_A.imu.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let tables = dir.path().join("tables");
    let json = dir.path().join("a.json");
    let out = gait(&[
        "analyze",
        &tapped.to_string_lossy(),
        "--json",
        &json.to_string_lossy(),
        "--csv",
        &tables.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let a: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let counts = &a["left_out_bouts"];
    let left_out: u64 = ["too_few_steps", "unsteady_posture", "implausible_excursion"]
        .iter()
        .map(|k| counts[k].as_u64().unwrap())
        .sum();
    assert!(left_out >= 6, "{counts}");
    let bouts = std::fs::read_to_string(tables.join("bouts.csv")).unwrap();
    let (head, rows) = bouts.split_once('\n').unwrap();
    assert!(
        head.starts_with("bout,status,start_s,end_s,n_steps"),
        "{head}"
    );
    let said = rows.lines().filter(|r| r.contains("left out: ")).count() as u64;
    assert_eq!(said, left_out, "{bouts}");
    assert!(
        rows.contains("left out: the sensor kept tilting"),
        "{bouts}"
    );
    let turns = std::fs::read_to_string(tables.join("turns.csv")).unwrap();
    assert_eq!(
        turns.lines().count() - 1,
        a["turns"].as_array().unwrap().len(),
        "{turns}"
    );
}

/// A walk of known distance fits the person's step-length factor (ipol-patients: the 20 m of one
/// multiple-sclerosis patient at EDSS 6), and `--step-factor` applies it to the same person's
/// walk six months later (EDSS 7): every length scales by it. Without either, the output says how
/// uncertain the lengths are. (Whether the factor transfers is a measurement, not a check: EDSS 6's
/// factor takes EDSS 7's 20 m from 15.5 to 16.3 m, EDSS 7's takes EDSS 6's from 19.0 to 24.6 m,
/// since EDSS 7's walk has steps the detector misses.)
#[test]
fn a_known_distance_fits_the_persons_step_length() {
    let (Some(first), Some(later)) = (
        shared_data("ipol-patients/MS-EDSS6.imu.csv"),
        shared_data("ipol-patients/MS-EDSS7.imu.csv"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("fit.json");
    let (first, later) = (first.to_string_lossy(), later.to_string_lossy());
    let walked = |path: &std::path::Path| -> (f64, f64) {
        let a: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let steps = a["steps"].as_array().unwrap();
        // Steps without a length add no distance (as `walked_m` counts them).
        let sum = steps.iter().map(length_of).filter(|l| l.is_finite()).sum();
        (sum, a["parameters"]["step_length_factor"].as_f64().unwrap())
    };
    let out = gait(&[
        "analyze",
        &first,
        "--leg-length",
        "0.95",
        "--known-distance",
        "20",
        "--json",
        &json.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let (distance, factor) = walked(&json);
    assert!((distance - 20.0).abs() < 0.01, "{distance} m");
    assert!(
        text(&out).contains(&format!("Use --step-factor {factor:.3}")),
        "{}",
        text(&out)
    );
    // Six months later, with the population factor and with this person's.
    let population = dir.path().join("population.json");
    let out = gait(&[
        "analyze",
        &later,
        "--leg-length",
        "0.95",
        "--json",
        &population.to_string_lossy(),
    ]);
    assert!(
        text(&out).contains("step lengths use the population factor"),
        "{}",
        text(&out)
    );
    let personal = dir.path().join("personal.json");
    let out = gait(&[
        "analyze",
        &later,
        "--leg-length",
        "0.95",
        "--step-factor",
        &format!("{factor:.3}"),
        "--json",
        &personal.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let (by_population, _) = walked(&population);
    let (by_person, _) = walked(&personal);
    let scaled = by_population * factor / 1.09;
    assert!(
        (by_person - scaled).abs() < 0.01 * scaled,
        "the person's factor gives {by_person:.2} m, the population's {by_population:.2} m × {factor:.3} / 1.09 = {scaled:.2} m"
    );
    // One walk per fit.
    assert_clean_failure(
        &gait(&[
            "analyze",
            &first,
            &later,
            "--known-distance",
            "20",
            "--out",
            &dir.path().to_string_lossy(),
        ]),
        "--known-distance fits one walk",
    );
}

/// `gait analyze-eval` on ipol-patients (foot-sensor reference, known 20 m, axes unknown): every
/// trial scored against `FootIMU` with its walk's length beside ours. Figures when this was
/// written (IC F1 / L/R / 20 m): clubfoot 0.97 / 1.00 / 23.4 m, MS EDSS 6 0.82 / 1.00 / 19.0 m,
/// EDSS 7 0.61 / 0.76 / 15.5 m; the guards below sit under them.
/// Axes given wrong (mobgap-lab's on an ipol patient, whose sensor's y points the other way):
/// the walk's forward (the inverted pendulum's) and the yaw rate both say the right is the
/// axes' left, so the sides follow the walk — scored right against the foot sensors — and the
/// table and the JSON say that they went against the axes.
#[test]
fn sides_follow_the_walk_against_axes_given_wrong() {
    let Some(data) = shared_data("ipol-patients") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("a.json");
    let csv = data.join("MS-EDSS6.imu.csv");
    let analyse = |axes: &[&str]| {
        let mut args = vec![
            "analyze",
            csv.to_str().unwrap(),
            "--leg-length",
            "0.95",
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend(axes);
        let out = gait(&args);
        assert!(out.status.success(), "{}", text(&out));
        let a: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        (String::from_utf8_lossy(&out.stdout).into_owned(), a)
    };
    let (printed, wrong) = analyse(&["--axes", AXES]);
    assert!(printed.contains("the sides follow the walk"), "{printed}");
    assert_eq!(wrong["summary"]["sides_against_yaw_rule"], true);
    assert!(wrong["summary"]["side_pendulum_z"].as_f64().unwrap() < -2.0);
    let html = dir.path().join("report.html");
    let report = gait(&[
        "report",
        json.to_str().unwrap(),
        "-o",
        html.to_str().unwrap(),
    ]);
    assert!(report.status.success(), "{}", text(&report));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        page.contains("Sides follow the walk"),
        "the report does not say it"
    );
    // Without axes: the yaw rule and the pendulum agree, and the sides are the same.
    let (printed, inferred) = analyse(&[]);
    assert!(!printed.contains("the sides follow the walk"), "{printed}");
    assert_eq!(inferred["summary"]["sides_against_yaw_rule"], false);
    assert!(inferred["summary"]["side_pendulum_z"].as_f64().unwrap() > 2.0);
    let sides = |a: &serde_json::Value| -> Vec<(f64, String)> {
        a["events"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["type"] == "initial_contact")
            .map(|e| {
                (
                    e["t_s"].as_f64().unwrap(),
                    e["side"].as_str().unwrap().to_owned(),
                )
            })
            .collect()
    };
    let (w, i) = (sides(&wrong), sides(&inferred));
    assert_eq!(w.len(), i.len());
    let same = w.iter().zip(&i).filter(|(a, b)| a == b).count();
    assert!(
        same * 10 >= w.len() * 9,
        "{same} of {} sides the same",
        w.len()
    );
}

#[test]
fn ipol_patients_evaluation() {
    let Some(data) = shared_data("ipol-patients") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("eval.json");
    let out = gait(&[
        "analyze-eval",
        &data.to_string_lossy(),
        "--leg-length",
        "0.95",
        "--infer-axes",
        "--json",
        &json.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("known distance"), "{}", text(&out));
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let trials = results.as_array().unwrap();
    assert_eq!(trials.len(), 3, "{results}");
    for r in trials {
        assert_eq!(r["system"], "FootIMU");
        let ic = &r["score"]["initial_contacts"];
        let (tp, fp, fn_) = (
            ic["tp"].as_f64().unwrap(),
            ic["fp"].as_f64().unwrap(),
            ic["fn_"].as_f64().unwrap(),
        );
        let f1 = 2.0 * tp / (2.0 * tp + fp + fn_);
        let (ours, known) = (
            r["known_distance"][0].as_f64().unwrap(),
            r["known_distance"][1].as_f64().unwrap(),
        );
        assert_eq!(known, 20.0);
        let trial = r["trial"].as_str().unwrap();
        let (min_f1, max_error) = match trial {
            "CLUBFOOT-POSTOP" => (0.9, 0.25),
            "MS-EDSS6" => (0.75, 0.15),
            "MS-EDSS7" => (0.5, 0.35),
            other => panic!("unexpected trial {other}"),
        };
        assert!(f1 >= min_f1, "{trial}: IC F1 {f1:.2}");
        let error = (ours - known).abs() / known;
        assert!(error <= max_error, "{trial}: {ours:.1} m of {known}");
    }
}

/// Recorded messages: (log time, encoded message).
type Messages = [(u64, Vec<u8>)];

/// Writes the recorded IMU messages of each unit into one recording, in time order, as one
/// recorder of the whole lab (`topics: 'gait/**'`) would.
fn lab_recording(path: &Path, units: &[(&str, &Messages)]) {
    let mut all: Vec<(u64, String, &[u8])> = units
        .iter()
        .flat_map(|(device, messages)| {
            messages
                .iter()
                .map(move |(t, data)| (*t, format!("gait/{device}/imu/calibrated"), &data[..]))
        })
        .collect();
    all.sort_by_key(|m| m.0);
    let mut w = gait_io::RecordingWriter::create(path, &Default::default()).unwrap();
    for (sequence, (t, topic, data)) in all.into_iter().enumerate() {
        w.write(&topic, "gait.v1.ImuCalibrated", sequence as u32, t, t, data)
            .unwrap();
    }
    w.finish().unwrap();
}

/// A recording of two units (one recorder for the whole lab): `--device` analyses one of them
/// exactly as the recording of that unit alone; without it the file is refused, naming both
/// units, and a unit it does not hold is refused naming those it does.
#[test]
fn one_unit_of_a_lab_recording_is_analysed_with_device() {
    let dir = tempfile::tempdir().unwrap();
    let walk = gait_io::Recording::open(&repo().join(WALK)).unwrap();
    let mut imu = Vec::new();
    walk.visit_messages(|schema, _topic, log_time, data| {
        if schema == "gait.v1.ImuCalibrated" {
            imu.push((log_time, data.to_vec()));
        }
        Ok(())
    })
    .unwrap();
    // The second unit's patient walked the walk's last 60 %: the two analyses differ.
    let lb02 = &imu[imu.len() * 2 / 5..];
    let lab = dir.path().join("lab.mcap");
    lab_recording(&lab, &[("lb01", &imu), ("lb02", lb02)]);
    let alone = dir.path().join("lb02.mcap");
    lab_recording(&alone, &[("lb02", lb02)]);

    let lab_s = lab.to_string_lossy().into_owned();
    assert_clean_failure(
        &gait(&["analyze", &lab_s]),
        "the IMU streams of several units (lb01 (gait/lb01/imu/calibrated), lb02 (gait/lb02/imu/calibrated)): give the one to analyse with --device ID",
    );
    assert_clean_failure(
        &gait(&["analyze", &lab_s, "--device", "lb03"]),
        "no IMU stream of unit lb03 (units here: lb01 (gait/lb01/imu/calibrated), lb02 (gait/lb02/imu/calibrated))",
    );
    let without_input = |mut a: serde_json::Value| {
        a.as_object_mut().unwrap().remove("input");
        a
    };
    let of_lab = |device: &str| {
        let d = dir.path().join(device);
        std::fs::create_dir(&d).unwrap();
        without_input(analyze_json(
            &[&lab_s, "--device", device, "--leg-length", "0.964"],
            &d,
        ))
    };
    let (lab_lb01, lab_lb02) = (of_lab("lb01"), of_lab("lb02"));
    let alone_lb02 = without_input(analyze_json(
        &[&alone.to_string_lossy(), "--leg-length", "0.964"],
        dir.path(),
    ));
    assert_eq!(lab_lb02, alone_lb02);
    let (n01, n02) = (contacts(&lab_lb01).len(), contacts(&lab_lb02).len());
    assert!(n02 >= 10 && n01 > n02, "lb01 {n01} contacts, lb02 {n02}");
}
