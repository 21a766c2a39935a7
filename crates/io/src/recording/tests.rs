use super::*;
use gait_schemas::v1::ImuRaw;
use prost::Message;

fn imu(seq: u64) -> Vec<u8> {
    let mut m = ImuRaw {
        acc_x: seq as i32,
        ..Default::default()
    };
    gait_schemas::Stamped::header_mut(&mut m).seq = seq;
    m.encode_to_vec()
}

#[test]
fn write_finish_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.mcap");
    let mut w = RecordingWriter::create(&path, &WriterOptions::default()).unwrap();
    for i in 0..1000u64 {
        w.write(
            "gait/lb01/imu/raw",
            "gait.v1.ImuRaw",
            i as u32,
            1_000 + i,
            900 + i,
            &imu(i),
        )
        .unwrap();
    }
    w.write_metadata("session", [("id".to_owned(), "s1".to_owned())].into())
        .unwrap();
    assert!(part_path(&path).exists());
    w.finish().unwrap();
    assert!(!part_path(&path).exists());
    let r = Recording::open(&path).unwrap();
    let summary = r.summary().unwrap();
    assert_eq!(summary.stats.unwrap().message_count, 1000);
    let all: Vec<_> = r.messages().unwrap();
    assert_eq!(all.len(), 1000);
    assert_eq!(all[7].data, imu(7));
    assert_eq!(all[7].log_time, 1_007);
    assert_eq!(all[7].publish_time, 907);
    assert_eq!(r.metadata().unwrap()["session"]["id"], "s1");
}

#[test]
fn unknown_schema_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut w =
        RecordingWriter::create(&dir.path().join("b.mcap"), &WriterOptions::default()).unwrap();
    let err = w.write("x", "acme.Secret", 0, 1, 1, b"").unwrap_err();
    assert!(matches!(err, RecordingError::UnknownSchema(_)));
    w.abandon();
    assert!(!part_path(&dir.path().join("b.mcap")).exists());
}

#[test]
fn killed_writer_is_recovered_up_to_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.mcap");
    let mut w = RecordingWriter::create(&path, &WriterOptions::default()).unwrap();
    w.write_metadata("session", [("id".to_owned(), "s2".to_owned())].into())
        .unwrap();
    for i in 0..500u64 {
        w.write(
            "gait/lb01/imu/raw",
            "gait.v1.ImuRaw",
            i as u32,
            10 + i,
            10 + i,
            &imu(i),
        )
        .unwrap();
    }
    w.flush().unwrap();
    for i in 500..600u64 {
        w.write(
            "gait/lb01/imu/raw",
            "gait.v1.ImuRaw",
            i as u32,
            10 + i,
            10 + i,
            &imu(i),
        )
        .unwrap();
    }
    // Simulate kill -9: the process dies, nothing more reaches the file.
    std::mem::forget(w);
    let part = part_path(&path);
    assert!(Recording::open(&part).unwrap().summary().is_err());
    let out = dir.path().join("c.recovered.mcap");
    let rec = recover(&part, &out, false).unwrap();
    assert_eq!(rec.messages, 500);
    assert_eq!(rec.metadata_records, 1);
    let r = Recording::open(&out).unwrap();
    let seqs: Vec<u32> = r.messages().unwrap().iter().map(|m| m.sequence).collect();
    assert_eq!(seqs, (0..500).collect::<Vec<_>>());
    assert_eq!(r.metadata().unwrap()["session"]["id"], "s2");
}

/// What a damaged chunk took is counted by the publishers' numbering: every message lost between
/// recovered ones of its topic (two topics, each numbered on its own).
#[test]
fn recovery_counts_the_messages_a_damaged_chunk_took() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.mcap");
    let options = WriterOptions {
        chunk_size: 2048,
        ..Default::default()
    };
    let mut w = RecordingWriter::create(&path, &options).unwrap();
    let n = 2000u64;
    for i in 0..n {
        let (topic, seq) = if i % 2 == 0 {
            ("gait/lb01/imu/raw", i / 2)
        } else {
            ("gait/lb02/imu/raw", i / 2)
        };
        w.write(
            topic,
            "gait.v1.ImuRaw",
            seq as u32,
            10 + i,
            10 + i,
            &imu(seq),
        )
        .unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let out = dir.path().join("out.mcap");
    let whole = recover(&path, &out, false).unwrap();
    assert_eq!((whole.messages, whole.missing_messages), (n, 0));
    // In the records of the fifth chunk (an MCAP record: opcode, u64 length, body).
    let (mut at, mut chunks) = (8usize, Vec::new());
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            chunks.push((at, len));
        }
        at += 9 + len;
    }
    assert!(chunks.len() > 10, "{} chunks", chunks.len());
    let mut damaged = bytes.clone();
    damaged[chunks[4].0 + 200] ^= 0x40;
    let input = dir.path().join("damaged.mcap");
    std::fs::write(&input, &damaged).unwrap();
    let rec = recover(&input, &out, true).unwrap();
    assert!(rec.damaged_chunks >= 1 && rec.messages < n, "{rec:?}");
    assert_eq!(rec.undeclared_messages, 0, "{rec:?}");
    assert_eq!(rec.missing_messages, n - rec.messages, "{rec:?}");
    assert_eq!(rec.lost_messages, Some(n - rec.messages), "{rec:?}");
    let meta = Recording::open(&out).unwrap().metadata().unwrap();
    assert_eq!(
        meta["recovery"]["missing_messages"],
        (n - rec.messages).to_string()
    );
    assert_eq!(
        meta["recovery"]["lost_messages"],
        (n - rec.messages).to_string()
    );
    // The first and the last chunk of messages (the first chunk holds only the declarations):
    // no numbering shows what they took, the summary does.
    for (at, len) in [chunks[1], *chunks.last().unwrap()] {
        let mut damaged = bytes.clone();
        // In its records (past the chunk's 9-byte head and its own 40-byte header).
        damaged[at + 9 + len.min(400) / 2] ^= 0x40;
        std::fs::write(&input, &damaged).unwrap();
        let rec = recover(&input, &out, true).unwrap();
        assert!(rec.damaged_chunks >= 1 && rec.messages < n, "{rec:?}");
        assert!(rec.missing_messages < n - rec.messages, "{rec:?}");
        assert_eq!(rec.lost_messages, Some(n - rec.messages), "{rec:?}");
    }
    // A killed recording has no summary: what it lost cannot be known.
    std::fs::write(&input, &bytes[..chunks[6].0]).unwrap();
    let rec = recover(&input, &out, true).unwrap();
    assert_eq!(rec.lost_messages, None, "{rec:?}");
}

/// `gait recover NAME.mcap.part -o NAME.mcap` (and the default output, the same name) leaves
/// the input as it was; an output that is the input is refused, also with `--overwrite`.
#[test]
fn recovery_never_writes_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.mcap");
    let mut w = RecordingWriter::create(&path, &WriterOptions::default()).unwrap();
    for i in 0..300u64 {
        w.write(
            "gait/lb01/imu/raw",
            "gait.v1.ImuRaw",
            i as u32,
            10 + i,
            10 + i,
            &imu(i),
        )
        .unwrap();
    }
    w.flush().unwrap();
    std::mem::forget(w);
    let part = part_path(&path);
    let before = std::fs::read(&part).unwrap();
    let rec = recover(&part, &path, false).unwrap();
    assert_eq!(rec.messages, 300);
    assert_eq!(std::fs::read(&part).unwrap(), before);
    let n = Recording::open(&path).unwrap().messages().unwrap().len();
    assert_eq!(n, 300);
    for overwrite in [false, true] {
        let err = recover(&part, &part, overwrite).unwrap_err();
        assert!(matches!(err, RecordingError::OutputIsInput(_)), "{err}");
    }
    assert_eq!(std::fs::read(&part).unwrap(), before);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), 2, "no temporary file left: {names:?}");
}

#[test]
fn truncated_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.mcap");
    let mut w = RecordingWriter::create(&path, &WriterOptions::default()).unwrap();
    for i in 0..100u64 {
        w.write(
            "gait/lb01/imu/raw",
            "gait.v1.ImuRaw",
            i as u32,
            10 + i,
            10 + i,
            &imu(i),
        )
        .unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = Recording::open(&cut).unwrap().summary().unwrap_err();
    assert!(err.to_string().contains("gait recover"), "{err}");
    std::fs::write(&cut, b"not an mcap").unwrap();
    assert!(recover(&cut, &dir.path().join("x.mcap"), false).is_err());
    assert!(!dir.path().join("x.mcap").exists());
    assert!(!part_path(&dir.path().join("x.mcap")).exists());
}
