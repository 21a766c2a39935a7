use super::*;
use crate::recording::{Compression, RecordingWriter, WriterOptions};

/// A recording of `n` messages on two channels in small chunks, with metadata.
fn recording(dir: &std::path::Path, name: &str, compression: Compression, n: u64) -> Vec<u8> {
    let path = dir.join(name);
    let options = WriterOptions {
        compression,
        chunk_size: 2048,
        overwrite: true,
    };
    let mut w = RecordingWriter::create(&path, &options).unwrap();
    for i in 0..n {
        let topic = if i % 3 == 0 {
            "gait/lb01/status"
        } else {
            "gait/lb01/imu/raw"
        };
        let data: Vec<u8> = (0..40).map(|k| (i * 7 + k) as u8).collect();
        w.write(topic, "gait.v1.ImuRaw", i as u32, 1_000 + i, 900 + i, &data)
            .unwrap();
    }
    w.write_metadata(
        "session",
        [("protocol".to_owned(), "10 m walk".to_owned())].into(),
    )
    .unwrap();
    std::fs::read(w.finish().unwrap()).unwrap()
}

fn count(bytes: &[u8], mode: Mode) -> anyhow::Result<ScanReport> {
    scan(bytes, mode, &mut |_| Ok(()))
}

/// The chunk records' offsets, from the file's own framing.
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut at = MAGIC.len();
    let mut out = Vec::new();
    while let Ok((opcode, _, next)) = record(bytes, at) {
        if opcode == op::CHUNK {
            out.push(at);
        }
        if opcode == op::DATA_END {
            break;
        }
        at = next;
    }
    out
}

#[test]
fn reads_what_the_mcap_crate_reads() {
    let dir = tempfile::tempdir().unwrap();
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let bytes = recording(dir.path(), "a.mcap", compression, 500);
        let mut ours = Vec::new();
        let report = scan(&bytes, Mode::Strict, &mut |r| {
            if let Record::Message { sequence, data, .. } = r {
                ours.push((sequence, data.to_vec()));
            }
            Ok(())
        })
        .unwrap();
        assert!(report.complete && report.first_damage.is_none());
        let theirs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.sequence, m.data.to_vec())
            })
            .collect();
        assert_eq!(ours, theirs);
        let streamed = scan_reader(
            std::io::Cursor::new(&bytes),
            bytes.len() as u64,
            &mut |_| Ok(()),
        )
        .unwrap();
        assert_eq!(streamed.messages, 500);

        let summary = read_summary(&bytes).unwrap();
        let peer = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.as_ref().unwrap();
        let peer_stats = peer.stats.as_ref().unwrap();
        assert_eq!(stats.message_count, peer_stats.message_count);
        assert_eq!(
            stats.channel_message_counts,
            peer_stats.channel_message_counts
        );
        assert_eq!(stats.message_start_time, 1_000);
        assert_eq!(summary.channels.len(), peer.channels.len());
        for (id, c) in &peer.channels {
            assert_eq!(summary.channels[id].topic, c.topic);
            assert_eq!(summary.channels[id].schema, "gait.v1.ImuRaw");
        }
        assert_eq!(summary.chunks as usize, peer.chunk_indexes.len());
        let (name, meta) = metadata_at(&bytes, summary.metadata_offsets[0]).unwrap();
        assert_eq!(
            (name.as_str(), meta["protocol"].as_str()),
            ("session", "10 m walk")
        );
        check_data_crc(&bytes).unwrap();
    }
}

#[test]
fn a_flipped_byte_is_found_and_only_its_chunk_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = recording(dir.path(), "a.mcap", Compression::Zstd, 2000);
    let chunks = chunk_offsets(&bytes);
    assert!(chunks.len() > 10, "{} chunks", chunks.len());
    let mut damaged = bytes.clone();
    // In the compressed records of the fifth chunk.
    damaged[chunks[4] + 200] ^= 0x40;
    assert!(check_data_crc(&damaged).is_err());
    assert!(count(&damaged, Mode::Strict).is_err());
    let report = count(&damaged, Mode::Recover).unwrap();
    assert_eq!(report.damaged_chunks, 1);
    assert!(report.first_damage.is_some());
    let per_chunk = 2000 / chunks.len() as u64;
    assert!(report.messages >= 2000 - 2 * per_chunk, "{report:?}");
    assert!(report.messages < 2000);
    // In the summary: its CRC finds it.
    let mut damaged = bytes.clone();
    let at = damaged.len() - 60;
    damaged[at] ^= 0x01;
    assert!(read_summary(&damaged).is_err());
    assert!(read_summary(&bytes).is_ok());
}

#[test]
fn a_damaged_length_does_not_hide_the_chunks_behind_it() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = recording(dir.path(), "a.mcap", Compression::Lz4, 2000);
    let chunks = chunk_offsets(&bytes);
    let intact = count(&bytes, Mode::Strict).unwrap().messages;
    for length in [u64::MAX, (chunks[8] - chunks[3]) as u64, 3] {
        let mut damaged = bytes.clone();
        damaged[chunks[3] + 1..chunks[3] + 9].copy_from_slice(&length.to_le_bytes());
        let report = count(&damaged, Mode::Recover).unwrap();
        let lost = intact - report.messages;
        assert!(
            lost > 0 && lost <= intact / chunks.len() as u64 + 1,
            "length {length}: lost {lost}"
        );
        assert!(report.skipped_bytes > 0);
    }
}

#[test]
fn a_cut_file_is_unfinished_and_its_complete_chunks_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = recording(dir.path(), "a.mcap", Compression::Zstd, 2000);
    let chunks = chunk_offsets(&bytes);
    let cut = &bytes[..chunks[6] + 50];
    assert!(read_summary(cut).is_err());
    assert!(count(cut, Mode::Strict).is_err());
    let report = count(cut, Mode::Recover).unwrap();
    assert!(!report.complete);
    let before: u64 = {
        let head = &bytes[..chunks[6]];
        count(head, Mode::Recover).unwrap().messages
    };
    assert_eq!(report.messages, before);
    // Cut in the middle of a chunk (a killed writer's last one): the complete records of its
    // complete compressed blocks (zstd: 128 KiB) count.
    let path = dir.path().join("big.mcap");
    let options = WriterOptions {
        chunk_size: 1 << 20,
        ..Default::default()
    };
    let mut w = RecordingWriter::create(&path, &options).unwrap();
    let mut data = vec![0u8; 200];
    for i in 0..20_000u64 {
        data[..8].copy_from_slice(&(i * 2_654_435_761).to_le_bytes());
        w.write("gait/lb01/imu/raw", "gait.v1.ImuRaw", i as u32, i, i, &data)
            .unwrap();
    }
    let bytes = std::fs::read(w.finish().unwrap()).unwrap();
    let chunks = chunk_offsets(&bytes);
    let (_, content, _) = record(&bytes, chunks[1]).unwrap();
    let cut = &bytes[..chunks[1] + content.len() * 3 / 4];
    let report = count(cut, Mode::Recover).unwrap();
    let whole = count(&bytes[..chunks[2]], Mode::Recover).unwrap().messages;
    let before = count(&bytes[..chunks[1]], Mode::Recover).unwrap().messages;
    assert!(
        report.messages > before && report.messages < whole,
        "{report:?} {before} {whole}"
    );
}

#[test]
fn absurd_sizes_are_refused_before_any_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = recording(dir.path(), "a.mcap", Compression::Zstd, 300);
    let first = chunk_offsets(&bytes)[0];
    // The chunk's uncompressed size (after its start and end times): 4.4e17 bytes.
    let mut damaged = bytes.clone();
    damaged[first + 9 + 16..first + 9 + 24]
        .copy_from_slice(&(440_000_000_000_000_000u64).to_le_bytes());
    let e = count(&damaged, Mode::Strict).unwrap_err();
    assert!(e.to_string().contains("decompress to"), "{e}");
    // A string length inside the summary.
    let mut damaged = bytes.clone();
    let summary = read_summary(&bytes).unwrap();
    assert!(!summary.schemas.is_empty());
    let n = damaged.len();
    let footer = n - MAGIC.len() - 29;
    let start = u64::from_le_bytes(damaged[footer + 9..footer + 17].try_into().unwrap()) as usize;
    damaged[start + 9 + 2..start + 9 + 6].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(read_summary(&damaged).is_err());
}

/// splitmix64: a deterministic stream of cases, the same in every run.
struct Cases(u64);

impl Cases {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One damaged variant of `seed`: flipped bytes, a length field overwritten with an extreme
/// value, a cut, a removed or repeated span.
fn mutate(seed: &[u8], cases: &mut Cases, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(seed);
    for _ in 0..1 + cases.below(3) {
        let n = out.len();
        if n == 0 {
            return;
        }
        match cases.below(6) {
            0 => {
                for _ in 0..1 + cases.below(16) {
                    let at = cases.below(n);
                    out[at] ^= 1 << cases.below(8);
                }
            }
            1 => {
                let at = cases.below(n.saturating_sub(8));
                let v: u64 = match cases.below(4) {
                    0 => u64::MAX,
                    1 => 1 << (32 + cases.below(31)),
                    2 => cases.below(n * 2) as u64,
                    _ => u64::from(u32::MAX),
                };
                let width = [2, 4, 8][cases.below(3)];
                if at + width <= n {
                    out[at..at + width].copy_from_slice(&v.to_le_bytes()[..width]);
                }
            }
            2 => out.truncate(cases.below(n)),
            3 => {
                let a = cases.below(n);
                let b = (a + cases.below(4096)).min(n);
                out.drain(a..b);
            }
            4 => {
                let a = cases.below(n);
                let b = (a + cases.below(4096)).min(n);
                let span = out[a..b].to_vec();
                let at = cases.below(out.len());
                out.splice(at..at, span);
            }
            _ => {
                let at = cases.below(n);
                out[at] = [op::CHUNK, op::MESSAGE, op::DATA_END, op::FOOTER][cases.below(4)];
            }
        }
    }
}

/// Every reader over damaged variants of the corpus (`crates/io/tests/corpus`, and the
/// repository's recording): none may panic, abort or allocate without bound, and what they
/// say must agree. `GAIT_FUZZ_CASES` sets the number of cases (CI: 1 000 000).
#[test]
fn fuzz_the_readers() {
    let corpus_dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus");
    let mut corpus: Vec<Vec<u8>> = std::fs::read_dir(corpus_dir)
        .unwrap()
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    assert!(corpus.len() >= 4, "the corpus is in {corpus_dir}");
    corpus.push(
        std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../recordings/lab-walk.mcap"
        ))
        .unwrap(),
    );
    let cases: u64 = std::env::var("GAIT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    let (strict_ok, salvaged) = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let corpus = &corpus;
                scope.spawn(move || {
                    fuzz(
                        corpus,
                        0x6A17_0001 + t,
                        cases / threads + u64::from(t < cases % threads),
                    )
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().unwrap())
            .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    });
    eprintln!(
        "{cases} damaged files: {strict_ok} still read strictly, {salvaged} messages salvaged"
    );
    assert!(salvaged > 0);
}

/// `cases` damaged variants of the corpus through every reader: (read strictly, salvaged).
fn fuzz(corpus: &[Vec<u8>], seed: u64, cases: u64) -> (u64, u64) {
    let mut rng = Cases(seed);
    let mut bytes = Vec::new();
    let (mut strict_ok, mut salvaged) = (0u64, 0u64);
    for case in 0..cases {
        let seed = &corpus[case as usize % corpus.len()];
        mutate(seed, &mut rng, &mut bytes);
        let strict = count(&bytes, Mode::Strict);
        let lenient = count(&bytes, Mode::Recover);
        let streamed = scan_reader(
            std::io::Cursor::new(&bytes),
            bytes.len() as u64,
            &mut |_| Ok(()),
        );
        // A file read strictly reads the same leniently and streamed.
        if let Ok(s) = &strict {
            strict_ok += 1;
            let l = lenient.as_ref().unwrap();
            assert_eq!(s.messages, l.messages, "case {case}");
            assert_eq!(
                streamed.as_ref().map(|r| r.messages).ok(),
                Some(s.messages),
                "case {case}"
            );
        }
        if let Ok(l) = &lenient {
            salvaged += l.messages;
        }
        if let Ok(summary) = read_summary(&bytes) {
            for &offset in &summary.metadata_offsets {
                let _ = metadata_at(&bytes, offset);
            }
        }
        let _ = check_data_crc(&bytes);
    }
    (strict_ok, salvaged)
}

/// `gait recover` and the file readers over damaged files: an error or a complete, intact
/// output with what was salvaged; never a file left behind, never the input changed.
#[test]
fn recovery_of_damaged_files() {
    let dir = tempfile::tempdir().unwrap();
    let seed = recording(dir.path(), "seed.mcap", Compression::Zstd, 600);
    let mut rng = Cases(0x6A17_0100);
    let mut bytes = Vec::new();
    let input = dir.path().join("in.mcap");
    let output = dir.path().join("out.mcap");
    let mut recovered_files = 0;
    for case in 0..300 {
        mutate(&seed, &mut rng, &mut bytes);
        std::fs::write(&input, &bytes).unwrap();
        let r = crate::recording::Recording::open(&input).unwrap();
        let _ = r.summary();
        let _ = r.verify();
        let _ = r.metadata();
        let visited = r.visit(|_| Ok(()));
        let expected = count(&bytes, Mode::Recover)
            .map(|r| r.messages)
            .unwrap_or(0);
        match crate::recording::recover(&input, &output, true) {
            Ok(rec) => {
                recovered_files += 1;
                assert_eq!(
                    rec.messages + rec.undeclared_messages,
                    expected,
                    "case {case}"
                );
                let out = crate::recording::Recording::open(&output).unwrap();
                out.verify().unwrap();
                assert_eq!(out.messages().unwrap().len() as u64, rec.messages);
                if let Ok(report) = visited {
                    assert_eq!(report.messages, rec.messages, "case {case}");
                }
            }
            Err(e) => assert!(
                expected == 0 || matches!(e, crate::RecordingError::NothingToRecover { .. }),
                "case {case}: intact messages left unrecovered: {e}"
            ),
        }
        assert_eq!(
            std::fs::read(&input).unwrap(),
            bytes,
            "case {case}: the input changed"
        );
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| !["seed.mcap", "in.mcap", "out.mcap"].contains(&n.as_str()))
            .collect();
        assert!(names.is_empty(), "case {case}: left behind {names:?}");
    }
    assert!(recovered_files > 100, "{recovered_files}");
}

/// The corpus reads as it was written (GAIT_WRITE_CORPUS=1 writes it again; the files are kept
/// in the repository).
#[test]
fn corpus() {
    let corpus_dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus"));
    if std::env::var_os("GAIT_WRITE_CORPUS").is_none() {
        for name in ["zstd.mcap", "lz4.mcap", "uncompressed.mcap"] {
            let bytes = std::fs::read(corpus_dir.join(name)).unwrap();
            assert_eq!(count(&bytes, Mode::Strict).unwrap().messages, 300, "{name}");
            assert_eq!(
                read_summary(&bytes).unwrap().stats.unwrap().message_count,
                300
            );
        }
        let killed = std::fs::read(corpus_dir.join("killed.mcap.part")).unwrap();
        assert!(read_summary(&killed).is_err() && count(&killed, Mode::Strict).is_err());
        let salvaged = count(&killed, Mode::Recover).unwrap();
        assert!(
            salvaged.messages > 100 && !salvaged.complete,
            "{salvaged:?}"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (name, compression) in [
        ("zstd.mcap", Compression::Zstd),
        ("lz4.mcap", Compression::Lz4),
        ("uncompressed.mcap", Compression::None),
    ] {
        std::fs::write(
            corpus_dir.join(name),
            recording(dir.path(), name, compression, 300),
        )
        .unwrap();
    }
    // A killed recorder's file: no summary, no data end, a chunk cut in the middle.
    let whole = recording(dir.path(), "killed.mcap", Compression::Zstd, 300);
    let chunks = chunk_offsets(&whole);
    std::fs::write(
        corpus_dir.join("killed.mcap.part"),
        &whole[..chunks[chunks.len() / 2] + 100],
    )
    .unwrap();
}
