//! Bad input gives a clear message and a non-zero exit (or a counted, reported skip): never a
//! panic, never a half-written output file.
//! Long because it is a catalogue: one test per kind of bad input.
use gait_e2e::*;

const HEAD: &str = "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n";

fn no_output(path: &std::path::Path) {
    assert!(!path.exists(), "{} was left behind", path.display());
    assert!(
        !gait_io::part_path(path).exists(),
        "{}.part was left behind",
        path.display()
    );
    // Nor a temporary file of gait_runtime::files (".gait-PID-N.tmp" beside the output).
    if let Some(dir) = path.parent().and_then(|d| std::fs::read_dir(d).ok()) {
        for entry in dir.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            assert!(
                !(name.starts_with(".gait-") && name.ends_with(".tmp")),
                "{name} was left behind"
            );
        }
    }
}

#[test]
fn truncated_recording() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(repo().join("recordings/lab-walk.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    for command in ["replay", "info"] {
        let out = gait(&[command, &cut.to_string_lossy()]);
        assert_clean_failure(&out, "gait recover");
    }
    // ... and recover salvages its readable part.
    let fixed = dir.path().join("fixed.mcap");
    let out = gait(&[
        "recover",
        &cut.to_string_lossy(),
        "-o",
        &fixed.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let n = read_independently(&fixed).len();
    assert!(n > 0 && n < 1246, "{n}");
}

#[test]
fn not_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(
        &junk,
        b"hello, this is not MCAP at all................................",
    )
    .unwrap();
    assert_clean_failure(&gait(&["info", &junk.to_string_lossy()]), "junk.mcap");
    let out = dir.path().join("out.mcap");
    assert_clean_failure(
        &gait(&[
            "recover",
            &junk.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "not a valid MCAP",
    );
    no_output(&out);
    assert_clean_failure(
        &gait(&["replay", "/nonexistent/x.mcap"]),
        "/nonexistent/x.mcap",
    );
}

#[test]
fn csv_with_a_malformed_row() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.imu.csv");
    std::fs::write(
        &csv,
        format!("{HEAD}0,9.8,0,0,0,0,0\n0.01,9.8,oops,0,0,0,0\n"),
    )
    .unwrap();
    let out = dir.path().join("bad.mcap");
    assert_clean_failure(
        &gait(&[
            "import",
            &csv.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "line 3",
    );
    no_output(&out);
}

#[test]
fn csv_with_missing_columns() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("cols.imu.csv");
    std::fs::write(&csv, "t_s,acc_x_mps2,acc_y_mps2\n0,1,2\n").unwrap();
    let out = dir.path().join("cols.mcap");
    assert_clean_failure(
        &gait(&[
            "import",
            &csv.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "acc_z_mps2",
    );
    no_output(&out);
    std::fs::write(&csv, HEAD).unwrap();
    assert_clean_failure(
        &gait(&[
            "import",
            &csv.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "no samples",
    );
    no_output(&out);
}

#[test]
fn csv_with_nan_rows_is_imported_with_a_reported_skip() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("nan.imu.csv");
    std::fs::write(
        &csv,
        // Three usable rows: fewer are refused as no recording of anything.
        format!(
            "{HEAD}0,9.8,0,0,0,0,0\n0.01,NaN,0,0,0,0,0\n0.02,9.8,0,0,0,0,0\n0.03,9.8,0,0,0,0,0\n"
        ),
    )
    .unwrap();
    let out = dir.path().join("nan.mcap");
    let result = gait(&[
        "import",
        &csv.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
    ]);
    assert!(result.status.success(), "{}", text(&result));
    assert!(
        text(&result).contains("1 rows skipped (NaN or infinite values)"),
        "{}",
        text(&result)
    );
    assert_eq!(read_independently(&out).len(), 3);
    let meta = gait_io::Recording::open(&out).unwrap().metadata().unwrap();
    assert_eq!(meta["session"]["skipped_non_finite_rows"], "1");
}

#[test]
fn import_refuses_bad_options() {
    let csv = repo().join("recordings/lab-walk.imu.csv");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.mcap");
    let run = |extra: &[&str]| {
        let mut args = vec!["import", csv.to_str().unwrap(), "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        gait(&args)
    };
    let r = run(&["--axes", "x=forward,y=right,z=up"]);
    assert!(
        !r.status.success() && text(&r).contains("mirror image"),
        "{}",
        text(&r)
    );
    assert_clean_failure(&run(&["--fs", "0"]), "--fs");
    assert_clean_failure(&run(&["--device", "Jane Doe"]), "never a name");
    no_output(&out);
}

#[test]
fn invalid_launch_files() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.yaml");
    std::fs::write(
        &file,
        "name: x\nnodes:\n  - id: a\n    bin: gait-recorder\n    restrat: always\n",
    )
    .unwrap();
    assert_clean_failure(
        &gait(&["launch", "--check", &file.to_string_lossy()]),
        "unknown field `restrat`",
    );
    std::fs::write(
        &file,
        "name: x\nnodes:\n  - id: a\n    bin: gait-no-such-node\n",
    )
    .unwrap();
    assert_clean_failure(
        &gait(&["launch", "--check", &file.to_string_lossy()]),
        "`gait-no-such-node` not found",
    );
    std::fs::write(&file, "name: [unclosed\n").unwrap();
    assert_clean_failure(&gait(&["launch", &file.to_string_lossy()]), "bad.yaml");
    assert_clean_failure(
        &gait(&["launch", "/nonexistent/launch.yaml"]),
        "cannot read",
    );
}

/// `gait launch --check` checks the graph: a stream a node reads that no node writes, and a
/// node's options that it would refuse at start-up.
#[test]
fn launch_check_finds_a_broken_graph() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("graph.yaml");
    let rec = repo().join("recordings/lab-walk.mcap");
    let check = |text: &str| {
        std::fs::write(&file, text.replace("x.mcap", &rec.to_string_lossy())).unwrap();
        gait(&["launch", "--check", &file.to_string_lossy()])
    };
    // The event detector without the orientation filter that feeds it.
    let out = check(
        "name: x\nnodes:\n  - id: events\n    bin: gait-event-detector\n  - id: replay\n    bin: gait-replay\n    args: [x.mcap]\n    outputs: [imu/calibrated]\n",
    );
    assert_clean_failure(
        &out,
        "reads gait/lb01/orientation, which no node of the file writes",
    );
    // With it, the graph is whole.
    let out = check(
        "name: x\nnodes:\n  - id: events\n    bin: gait-event-detector\n  - id: orientation\n    bin: gait-orientation-filter\n  - id: replay\n    bin: gait-replay\n    args: [x.mcap]\n    outputs: [imu/calibrated]\n",
    );
    assert!(out.status.success(), "{}", text(&out));
    // A parameter the node refuses, and one it does not know.
    let out = check(
        "name: x\nnodes:\n  - id: parameters\n    bin: gait-parameter-estimator\n    params: { leg-length: 5 }\n",
    );
    assert_clean_failure(
        &out,
        "node `parameters`: refuses its options: error: --leg-length 5",
    );
    let out = check(
        "name: x\nnodes:\n  - id: orientation\n    bin: gait-orientation-filter\n    params: { algorithm: kalman }\n",
    );
    assert_clean_failure(&out, "refuses its options");
    // A replay of a file that is not there.
    std::fs::write(
        &file,
        "name: x\nnodes:\n  - id: replay\n    bin: gait-replay\n    args: [/nonexistent/a.mcap]\n",
    )
    .unwrap();
    assert_clean_failure(
        &gait(&["launch", "--check", &file.to_string_lossy()]),
        "node `replay`: refuses its options: error: /nonexistent/a.mcap",
    );
    // A declaration that contradicts the executable.
    let out = check(
        "name: x\nnodes:\n  - id: orientation\n    bin: gait-orientation-filter\n    outputs: [orientation]\n",
    );
    assert_clean_failure(&out, "declares outputs");
    // A node's own Zenoh config that is not there.
    let out = check(
        "name: x\nnodes:\n  - id: recorder\n    bin: gait-recorder\n    zenoh_config: /nonexistent/recorder.json5\n",
    );
    assert_clean_failure(
        &out,
        "node `recorder`: zenoh_config /nonexistent/recorder.json5",
    );
}

#[test]
fn bundled_launch_files_are_valid() {
    for name in [
        "launch/replay.yaml",
        "launch/import.yaml",
        "launch/demo.yaml",
        "launch/lab.yaml",
    ] {
        let out = gait(&["launch", "--check", name]);
        assert!(out.status.success(), "{name}: {}", text(&out));
    }
}

#[test]
fn bundled_recording_is_the_import_of_the_bundled_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("walk.mcap");
    let r = gait(&[
        "import",
        "recordings/lab-walk.imu.csv",
        "-o",
        &out.to_string_lossy(),
        "--axes",
        "x=up,y=right,z=forward",
        "--start-time",
        "2024-01-01T10:00:00Z",
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let fresh: Vec<_> = read_independently(&out)
        .into_iter()
        .map(|m| (m.log_time, m.data))
        .collect();
    let bundled: Vec<_> = read_independently(&repo().join("recordings/lab-walk.mcap"))
        .into_iter()
        .map(|m| (m.log_time, m.data))
        .collect();
    assert_eq!(fresh.len(), 1246);
    assert_eq!(fresh, bundled);
}

/// The bundled walk with its columns scaled into another unit (the names still say SI).
fn walk_in_other_units(dir: &std::path::Path, acc_scale: f64, gyr_scale: f64) -> String {
    let csv = dir.join(format!("walk-{acc_scale}-{gyr_scale}.imu.csv"));
    lab_walk_csv_mapped(&csv, |acc, gyr| {
        (acc.map(|a| a * acc_scale), gyr.map(|g| g * gyr_scale))
    })
    .to_string_lossy()
    .into_owned()
}

/// A file in g or °/s under SI column names would give plausible but wrong gait numbers
/// (in g the walk came out at 0.31 m/s): refused with the unit it looks like.
#[test]
fn csv_in_the_wrong_units_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("gait.json");
    let out = dir.path().join("walk.mcap");
    for (acc_scale, gyr_scale, expected) in [
        (1.0 / 9.80665, 1.0, "look like g: multiply by 9.80665"),
        (1.0, 180.0 / std::f64::consts::PI, "look like °/s"),
    ] {
        let csv = walk_in_other_units(dir.path(), acc_scale, gyr_scale);
        let analyze = gait(&["analyze", &csv, "--json", &json.to_string_lossy()]);
        assert_clean_failure(&analyze, expected);
        no_output(&json);
        let import = gait(&["import", &csv, "-o", &out.to_string_lossy()]);
        assert_clean_failure(&import, expected);
        no_output(&out);
    }
    // The same file in SI units goes through.
    let csv = walk_in_other_units(dir.path(), 1.0, 1.0);
    let analyze = gait(&["analyze", &csv, "--json", &json.to_string_lossy()]);
    assert!(analyze.status.success(), "{}", text(&analyze));
}

/// A time column in milliseconds under `t_s` made a 100-Hz walk a 0.1-Hz one: no walking found,
/// and no error. Refused with the unit it looks like; `--fs` numbers the samples instead.
#[test]
fn csv_with_time_in_milliseconds_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let walk = std::fs::read_to_string(repo().join("recordings/lab-walk.imu.csv")).unwrap();
    let mut lines = walk.lines();
    let mut ms = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let (t, rest) = line.split_once(',').unwrap();
        ms += &format!("{},{rest}\n", t.parse::<f64>().unwrap() * 1000.0);
    }
    let csv = dir.path().join("walk-ms.imu.csv");
    std::fs::write(&csv, ms).unwrap();
    let csv = csv.to_string_lossy().into_owned();
    let json = dir.path().join("gait.json");
    let out = dir.path().join("walk.mcap");
    let analyze = gait(&["analyze", &csv, "--json", &json.to_string_lossy()]);
    assert_clean_failure(&analyze, "the t_s column looks like milliseconds");
    no_output(&json);
    let import = gait(&["import", &csv, "-o", &out.to_string_lossy()]);
    assert_clean_failure(&import, "the t_s column looks like milliseconds");
    no_output(&out);
    let analyze = gait(&[
        "analyze",
        &csv,
        "--fs",
        "100",
        "--json",
        &json.to_string_lossy(),
    ]);
    assert!(analyze.status.success(), "{}", text(&analyze));
}

#[test]
fn evaluation_needs_a_leg_length() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        repo().join("recordings/lab-walk.imu.csv"),
        dir.path().join("walk.imu.csv"),
    )
    .unwrap();
    let reference = |participant: &str| {
        let text = format!(
            r#"{{"trial": "walk", "participant": {{{participant}}}, "systems": {{"INDIP": {{"walking_bouts": []}}}}}}"#
        );
        std::fs::write(dir.path().join("walk.reference.json"), text).unwrap();
    };
    let json = dir.path().join("eval.json");
    let eval = || {
        gait(&[
            "analyze-eval",
            &dir.path().to_string_lossy(),
            "--json",
            &json.to_string_lossy(),
        ])
    };
    reference(r#""cohort": "HA""#);
    assert_clean_failure(&eval(), "neither sensor_height_m nor height_m");
    no_output(&json);
    // The body height alone gives the leg length, as `gait analyze --height` does.
    reference(r#""height_m": 1.7"#);
    let out = eval();
    assert!(out.status.success(), "{}", text(&out));
}

/// A killed recording `NAME.mcap.part` recovered into `NAME.mcap` (the default output, and with
/// `-o NAME.mcap`) keeps its input byte for byte; `-o` the input itself is refused.
#[test]
fn recover_never_writes_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(repo().join("recordings/lab-walk.mcap")).unwrap();
    // A recording cut where a killed writer would leave it: no summary, no end magic.
    let cut = &bytes[..bytes.len() * 2 / 3];
    let target = dir.path().join("20260101-100000_lb01.mcap");
    let part = gait_io::part_path(&target);
    let target_s = target.to_string_lossy().into_owned();
    let part_s = part.to_string_lossy().into_owned();
    for args in [
        vec!["recover", &part_s],
        vec!["recover", &part_s, "-o", &target_s],
        vec!["recover", &part_s, "-o", &target_s, "--overwrite"],
    ] {
        let _ = std::fs::remove_file(&target);
        std::fs::write(&part, cut).unwrap();
        let out = gait(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out));
        assert_eq!(
            std::fs::read(&part).unwrap(),
            cut,
            "{args:?} changed its input"
        );
        let n = read_independently(&target).len();
        assert!(n > 0 && n < 1246, "{args:?}: {n}");
    }
    for overwrite in [false, true] {
        let mut args = vec!["recover", &part_s, "-o", &part_s];
        if overwrite {
            args.push("--overwrite");
        }
        assert_clean_failure(&gait(&args), "is the input");
        assert_eq!(std::fs::read(&part).unwrap(), cut);
    }
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "a temporary file left behind: {names:?}");
}

/// No command writes over one of its inputs: the output named as the input (or a hard link to
/// it) is refused before anything is computed, and the input stays as it was.
#[test]
fn outputs_never_replace_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.mcap");
    std::fs::copy(repo().join("recordings/lab-walk.mcap"), &rec).unwrap();
    let csv = dir.path().join("walk.imu.csv");
    std::fs::copy(repo().join("recordings/lab-walk.imu.csv"), &csv).unwrap();
    let link = dir.path().join("link.imu.csv");
    std::fs::hard_link(&csv, &link).unwrap();
    let (rec_bytes, csv_bytes) = (std::fs::read(&rec).unwrap(), std::fs::read(&csv).unwrap());
    let r = rec.to_string_lossy().into_owned();
    let c = csv.to_string_lossy().into_owned();
    let l = link.to_string_lossy().into_owned();
    let d = dir.path().to_string_lossy().into_owned();
    let steps = dir.path().join("steps.csv");
    std::fs::write(&steps, "t_s,acc_x_mps2\n").unwrap();
    let s = steps.to_string_lossy().into_owned();
    for args in [
        vec!["report", &r, "-o", &r],
        vec!["report", &c, "-o", &l],
        vec!["analyze", &r, "--json", &r],
        vec!["analyze", &c, "--json", &l],
        vec!["analyze", &s, "--csv", &d],
        vec!["analyze", &c, "--csv", &c],
        vec!["orientation", &c, "--csv", &c],
        vec!["noise", &c, "--json", &c],
        vec!["noise", &c, "--json", "/dev/null", "--plot", &l],
        vec!["calibrate", &c, "-o", &c],
        vec!["import", &c, "-o", &l, "--overwrite"],
    ] {
        assert_clean_failure(&gait(&args), "is an input");
        assert_eq!(std::fs::read(&rec).unwrap(), rec_bytes, "{args:?}");
        assert_eq!(std::fs::read(&csv).unwrap(), csv_bytes, "{args:?}");
        assert_eq!(
            std::fs::read(&steps).unwrap(),
            b"t_s,acc_x_mps2\n",
            "{args:?}"
        );
    }
}

/// `-` is standard input (an IMU CSV) and standard output (`--json -`, `orientation --csv -`,
/// `report -o -`): the same bytes as through files; the table goes to standard error then.
#[test]
fn pipes_carry_the_same_results_as_files() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let csv = repo().join("recordings/lab-walk.imu.csv");
    let c = csv.to_string_lossy().into_owned();
    let axes = ["--axes", "x=up,y=right,z=forward"];
    let file = dir.path().join("a.json");
    let out = gait(&[
        "analyze",
        &c,
        axes[0],
        axes[1],
        "--json",
        &file.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let piped = |args: &[&str]| {
        let mut child = Command::new(bin("gait"))
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let bytes = std::fs::read(&csv).unwrap();
        child.stdin.take().unwrap().write_all(&bytes).unwrap();
        child.wait_with_output().unwrap()
    };
    let out = piped(&["analyze", "-", axes[0], axes[1], "--json", "-"]);
    assert!(out.status.success(), "{}", text(&out));
    let from_file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let mut from_pipe: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Only the input's name differs: standard input has none.
    assert_eq!(from_pipe["input"], "-");
    from_pipe["input"] = from_file["input"].clone();
    assert_eq!(from_pipe, from_file);
    assert!(String::from_utf8_lossy(&out.stderr).contains("walking bout(s)"));
    // The orientation and the report likewise.
    let q = dir.path().join("q.csv");
    assert!(
        gait(&["orientation", &c, "--csv", &q.to_string_lossy()])
            .status
            .success()
    );
    let out = gait(&["orientation", &c, "--csv", "-"]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(out.stdout, std::fs::read(&q).unwrap());
    let out = gait(&["report", &file.to_string_lossy(), "-o", "-"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("<!DOCTYPE html>"));
    assert_clean_failure(
        &gait(&["analyze", &c, "--csv", "-"]),
        "--csv writes six tables",
    );
}

/// A reader that quits early (`gait info FILE | head`, here a pipe closed before the command
/// writes) ends the command quietly with success, as ripgrep does: no panic, no backtrace. A
/// command that fails for its own reason still fails.
#[test]
fn a_closed_pipe_is_not_a_failure() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let recording = repo().join("recordings/lab-walk.mcap");
    let r = recording.to_string_lossy().into_owned();
    let csv = repo().join("recordings/lab-walk.imu.csv");
    let c = csv.to_string_lossy().into_owned();
    let sessions = dir.path().join("sessions");
    std::fs::create_dir(&sessions).unwrap();
    std::fs::copy(&recording, sessions.join("a.mcap")).unwrap();
    let s = sessions.to_string_lossy().into_owned();
    let closed = |args: &[&str]| {
        let mut child = Command::new(bin("gait"))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The only reader goes away before anything is written.
        drop(child.stdout.take());
        child.wait_with_output().unwrap()
    };
    for args in [
        vec!["info", r.as_str()],
        vec!["info", r.as_str(), "--json"],
        vec!["analyze", c.as_str()],
        vec!["analyze", c.as_str(), "--json", "-"],
        vec!["orientation", c.as_str(), "--csv", "-"],
        vec!["sessions", s.as_str()],
        vec!["schema"],
    ] {
        let out = closed(&args);
        let said = text(&out);
        assert!(!said.contains("panicked"), "gait {args:?}: {said}");
        assert!(out.status.success(), "gait {args:?}: {said}");
    }
    // Its own failure is still one: a leg length that is not one.
    let out = closed(&["analyze", c.as_str(), "--json", "-", "--leg-length", "-1"]);
    assert!(!out.status.success(), "{}", text(&out));
    assert!(!text(&out).contains("panicked"), "{}", text(&out));
}

/// The bundled recording rewritten in 8-KiB chunks (a live recording is chunked by time).
fn chunked_recording(path: &std::path::Path) -> u64 {
    let source = gait_io::Recording::open(&repo().join("recordings/lab-walk.mcap")).unwrap();
    let options = gait_io::WriterOptions {
        chunk_size: 8 << 10,
        ..Default::default()
    };
    let mut w = gait_io::RecordingWriter::create(path, &options).unwrap();
    let messages = source.messages().unwrap();
    for m in &messages {
        w.write(
            &m.topic,
            &m.schema_name,
            m.sequence,
            m.log_time,
            m.publish_time,
            &m.data,
        )
        .unwrap();
    }
    for (name, meta) in source.metadata().unwrap() {
        w.write_metadata(&name, meta).unwrap();
    }
    w.finish().unwrap();
    messages.len() as u64
}

fn exited(out: &std::process::Output) -> String {
    let all = text(out);
    // A signal (an abort, SIGBUS) has no exit code.
    assert!(out.status.code().is_some(), "killed by a signal:\n{all}");
    assert!(!all.contains("panicked"), "panic:\n{all}");
    if !out.status.success() {
        assert!(all.contains("error:"), "no error message:\n{all}");
    }
    all
}

/// 16 flipped bytes at 40 places of a recording (the report of issue 24): every reader ends
/// with a result or a clear error, never a panic or an abort; `recover` salvages every intact
/// chunk, leaves nothing behind and never changes its input; `sessions` lists no damaged file.
#[test]
fn damaged_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let intact = dir.path().join("intact.mcap");
    let total = chunked_recording(&intact);
    let bytes = std::fs::read(&intact).unwrap();
    let damaged_dir = dir.path().join("damaged");
    std::fs::create_dir(&damaged_dir).unwrap();
    let (mut salvaged_some, mut accounted) = (0, 0);
    for k in 0..40 {
        let at = 8 + (bytes.len() - 40) * k / 40;
        let mut damaged = bytes.clone();
        for b in &mut damaged[at..at + 16] {
            *b ^= 0xA5;
        }
        let path = damaged_dir.join(format!("d{k:02}.mcap"));
        std::fs::write(&path, &damaged).unwrap();
        let p = path.to_string_lossy().into_owned();
        let info = exited(&gait(&["info", &p]));
        let out = dir.path().join(format!("r{k:02}.mcap"));
        let recovered = gait(&["recover", &p, "-o", &out.to_string_lossy()]);
        let said = exited(&recovered);
        assert_eq!(
            std::fs::read(&path).unwrap(),
            damaged,
            "{k}: the input changed"
        );
        if recovered.status.success() {
            let n = read_independently(&out).len() as u64;
            assert!(n > 0 && n <= total, "{k}: {n}");
            // Damage in a chunk loses that chunk only (8 KiB of ~1 MB).
            if info.contains("CRC") || said.contains("lost:") {
                assert!(n + total / 4 >= total, "{k}: {n} of {total}:\n{said}");
            }
            // What the numbering says is missing is what was lost, but for messages after the
            // last recovered one of their topic (a damaged tail), which no numbering can show;
            // the file's summary, where intact, counts those too.
            let missing: u64 = said
                .split("missing: ")
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .map_or(0, |v| v.parse().unwrap());
            let lost: Option<u64> = said.lines().find_map(|l| {
                l.strip_prefix("lost: ")?
                    .split_once(" of the messages the file's summary counts")?
                    .0
                    .parse()
                    .ok()
            });
            assert!(
                n + missing.max(lost.unwrap_or(0)) <= total,
                "{k}: {n} + {missing} ({lost:?}) of {total}:\n{said}"
            );
            if n + missing.max(lost.unwrap_or(0)) == total {
                accounted += 1;
            } else {
                eprintln!("{k}: {n} + {missing} of {total}");
            }
            salvaged_some += 1;
        } else {
            no_output(&out);
        }
    }
    assert!(salvaged_some >= 36, "{salvaged_some} of 40 recovered");
    eprintln!("{accounted} of {salvaged_some} recovered files: every lost message counted");
    assert_eq!(accounted, salvaged_some);
    // A damaged chunk: info and replay say so and how to recover.
    let mut damaged = bytes.clone();
    let middle = bytes.len() / 2;
    for b in &mut damaged[middle..middle + 16] {
        *b ^= 0xA5;
    }
    let d = dir.path().join("middle.mcap");
    std::fs::write(&d, &damaged).unwrap();
    for command in ["info", "replay"] {
        assert_clean_failure(&gait(&[command, &d.to_string_lossy()]), "gait recover");
    }
    // The catalogue lists the intact file only, and names every damaged one.
    std::fs::copy(&intact, damaged_dir.join("intact.mcap")).unwrap();
    let out = gait(&["sessions", &damaged_dir.to_string_lossy(), "--json"]);
    let all = exited(&out);
    assert!(out.status.success(), "{all}");
    let listed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files: Vec<&str> = listed
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["file"].as_str().unwrap())
        .collect();
    assert_eq!(files, ["intact.mcap"], "{all}");
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .matches("not catalogued")
            .count()
            >= 38,
        "{all}"
    );
}

/// One absurd value never hangs a command nor hides in its output: a time that is no time is an
/// error naming its line; a value beyond any sensor's range is skipped and said so; one or two
/// rows are no recording; `noise` refuses a record it cannot characterise.
#[test]
fn extreme_values() {
    let dir = tempfile::tempdir().unwrap();
    let (header, rows) = csv_rows(&repo().join("recordings/lab-walk.imu.csv"));
    let write = |name: &str, rows: &[Vec<f64>]| {
        let path = dir.path().join(name);
        let mut text = format!("{header}\n");
        for r in rows {
            let line: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
            text += &(line.join(",") + "\n");
        }
        std::fs::write(&path, text).unwrap();
        path.to_string_lossy().into_owned()
    };
    let json = dir.path().join("gait.json");
    let json_arg = json.to_string_lossy().into_owned();
    let html = dir.path().join("report.html");
    let html_arg = html.to_string_lossy().into_owned();
    let quats = dir.path().join("q.csv");
    let quats_arg = quats.to_string_lossy().into_owned();
    let noise = dir.path().join("noise.json");
    let noise_arg = noise.to_string_lossy().into_owned();

    // t_s = 1e308 in row 500 (line 502).
    let mut far = rows.clone();
    far[500][0] = 1e308;
    let far = write("far.imu.csv", &far);
    for args in [
        vec!["analyze", &far, "--json", &json_arg],
        vec!["report", &far, "-o", &html_arg],
        vec!["orientation", &far, "--csv", &quats_arg],
    ] {
        assert_clean_failure(
            &gait(&args),
            "line 502: t_s = 1e308 is not a time in seconds",
        );
    }
    no_output(&json);
    no_output(&html);
    no_output(&quats);

    // One acceleration of 1e308 m/s²: skipped, and the output says so.
    let mut spike = rows.clone();
    spike[500][3] = 1e308;
    let spike = write("spike.imu.csv", &spike);
    let out = gait(&["analyze", &spike, "--json", &json_arg]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains(
            "skipped input samples: 1 with a value beyond any sensor's range (the first at line 502: acc_z_mps2 = 1e308)"
        ),
        "{}",
        text(&out)
    );
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(file["input_gaps"]["skipped_samples"], 1);
    // The walk is still found around the one lost sample.
    assert!(
        file["bouts"].as_array().is_some_and(|b| !b.is_empty()),
        "{file}"
    );
    let out = gait(&["orientation", &spike, "--csv", &quats_arg]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("1 beyond any sensor's range"),
        "{}",
        text(&out)
    );
    let q = std::fs::read_to_string(&quats).unwrap();
    assert!(!q.to_lowercase().contains("nan"), "NaN quaternions");
    assert_eq!(q.lines().count(), rows.len());
    let out = gait(&["noise", &spike, "--json", &noise_arg]);
    assert_clean_failure(&out, "beyond any sensor's range (the first: line 502");
    no_output(&noise);

    // One and two rows.
    std::fs::remove_file(&json).unwrap();
    for n in 1..=2 {
        let short = write(&format!("short{n}.imu.csv"), &rows[..n]);
        let out = gait(&["analyze", &short, "--json", &json_arg]);
        assert_clean_failure(&out, &format!("{n} usable sample(s)"));
        no_output(&json);
        // Nor is it imported as a recording of nothing.
        let mcap = dir.path().join(format!("short{n}.mcap"));
        let out = gait(&["import", &short, "-o", &mcap.to_string_lossy()]);
        assert_clean_failure(&out, &format!("{n} usable sample(s)"));
        no_output(&mcap);
    }

    // Time stamps in milliseconds: noise refuses them too.
    let ms: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r[0] *= 1000.0;
            r
        })
        .collect();
    let ms = write("ms.imu.csv", &ms);
    let out = gait(&["noise", &ms, "--json", &noise_arg]);
    assert_clean_failure(&out, "looks like milliseconds");
    no_output(&noise);
}
