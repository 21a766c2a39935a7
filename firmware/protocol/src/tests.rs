use std::path::PathBuf;
use std::vec::Vec;
use std::{format, vec};

use proptest::prelude::*;

use super::*;

fn vectors_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("vectors")
}

fn wire(frame: &Frame) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME];
    let n = encode(frame, &mut out);
    out[..n].to_vec()
}

fn decode_all(bytes: &[u8]) -> (Vec<Frame>, DecoderStats) {
    let mut d = FrameDecoder::new();
    let frames = bytes
        .iter()
        .filter_map(|&b| d.push(b))
        .filter_map(Result::ok)
        .collect();
    (frames, d.stats)
}

fn info() -> DeviceInfo {
    DeviceInfo::new(8, 500, 8, 2380, 800, "gait-fw 1.0.0")
}

/// The committed test vectors: (file name, frame).
fn vectors() -> Vec<(&'static str, Frame)> {
    vec![
        (
            "sample_basic.bin",
            Frame::Sample(Sample {
                counter: 0,
                acc: [100, -200, 4096],
                gyr: [-1, 0, 32767],
                ..Default::default()
            }),
        ),
        (
            "sample_extremes.bin",
            Frame::Sample(Sample {
                counter: 65535,
                acc: [-32768, 32767, 0],
                gyr: [0, 0, 0],
                ..Default::default()
            }),
        ),
        (
            "sample_mag.bin",
            Frame::Sample(Sample {
                counter: 1234,
                acc: [12, 34, -4100],
                gyr: [5, -6, 7],
                mag: Some([300, -400, 500]),
                ..Default::default()
            }),
        ),
        (
            "sample_mag_temperature_overrun.bin",
            Frame::Sample(Sample {
                counter: 256,
                acc: [1, 2, 3],
                gyr: [4, 5, 6],
                mag: Some([-7, -8, -9]),
                temperature: Some(-25),
                overrun: true,
            }),
        ),
        ("device_info.bin", Frame::DeviceInfo(info())),
    ]
}

/// One line of `vectors.txt`: the same frames as `vectors.json`, in a form the firmware's C
/// host test reads with `sscanf` (`-` = field absent).
fn frame_line(file: &str, frame: &Frame) -> std::string::String {
    fn opt<T: core::fmt::Display>(v: Option<T>) -> std::string::String {
        v.map_or("-".into(), |v| format!("{v}"))
    }
    match frame {
        Frame::Sample(s) => {
            let mag = s
                .mag
                .map_or("- - -".into(), |m| format!("{} {} {}", m[0], m[1], m[2]));
            format!(
                "sample {file} {} {} {} {} {} {} {} {} {mag} {}\n",
                s.counter,
                u8::from(s.overrun),
                s.acc[0],
                s.acc[1],
                s.acc[2],
                s.gyr[0],
                s.gyr[1],
                s.gyr[2],
                opt(s.temperature)
            )
        }
        Frame::DeviceInfo(d) => format!(
            "device_info {file} {} {} {} {} {} {} {} {}\n",
            d.protocol_version,
            d.sensor,
            d.acc_range_g,
            d.gyr_range_dps,
            d.mag_range_gauss,
            d.odr_decihz,
            d.mag_odr_decihz,
            std::string::String::from_utf8_lossy(d.firmware())
        ),
    }
}

fn frame_json(frame: &Frame) -> serde_json::Value {
    match frame {
        Frame::Sample(s) => serde_json::json!({
            "type": "sample", "counter": s.counter, "acc": s.acc, "gyr": s.gyr,
            "mag": s.mag, "temperature": s.temperature, "overrun": s.overrun,
        }),
        Frame::DeviceInfo(d) => serde_json::json!({
            "type": "device_info", "protocol_version": d.protocol_version, "sensor": d.sensor,
            "acc_range_g": d.acc_range_g, "gyr_range_dps": d.gyr_range_dps,
            "mag_range_gauss": d.mag_range_gauss, "odr_decihz": d.odr_decihz,
            "mag_odr_decihz": d.mag_odr_decihz,
            "firmware": std::string::String::from_utf8_lossy(d.firmware()),
        }),
    }
}

/// A stream of frames with garbage and one corrupted frame between them.
fn stream_vector() -> (Vec<u8>, Vec<Frame>) {
    let frames: Vec<Frame> = vectors().into_iter().map(|(_, f)| f).collect();
    let mut bytes = vec![0x13, 0x37, 0xFF, 0x00, 0x42, 0x00];
    let mut expected = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let mut w = wire(f);
        if i == 2 {
            w[5] ^= 0x10; // corrupted on the link: dropped by the CRC
        } else {
            expected.push(*f);
        }
        bytes.extend_from_slice(&w);
        // Garbage between frames (a delimiter ends it, as on a link that lost bytes).
        bytes.extend_from_slice(&[0xAB, 0xCD, 0x00][3 - (i % 2) * 3..]);
    }
    (bytes, expected)
}

#[test]
fn committed_vectors_match_the_encoder_and_decode_back() {
    let bless = std::env::var_os("GAIT_BLESS_VECTORS").is_some();
    let mut manifest = Vec::new();
    let mut lines = std::string::String::from(
        "# The single-frame vectors of vectors.json for the firmware's host test (firmware/test).\n\
         # Written by `GAIT_BLESS_VECTORS=1 cargo test -p gait-sensor-protocol`; do not edit.\n\
         # sample FILE COUNTER OVERRUN ACC_X ACC_Y ACC_Z GYR_X GYR_Y GYR_Z MAG_X MAG_Y MAG_Z TEMPERATURE\n\
         # device_info FILE VERSION SENSOR ACC_G GYR_DPS MAG_GAUSS ODR_DECIHZ MAG_ODR_DECIHZ FIRMWARE...\n",
    );
    let mut all = vectors();
    let (stream, expected) = stream_vector();
    for (name, frame) in all.drain(..) {
        let bytes = wire(&frame);
        let path = vectors_dir().join(name);
        if bless {
            std::fs::write(&path, &bytes).unwrap();
        }
        let committed = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            committed, bytes,
            "{name}: encoder output differs from the committed vector"
        );
        let (decoded, stats) = decode_all(&committed);
        assert_eq!(decoded, vec![frame], "{name}");
        assert_eq!(stats.dropped(), 0);
        manifest.push(serde_json::json!({ "file": name, "frames": [frame_json(&frame)] }));
        lines.push_str(&frame_line(name, &frame));
    }
    let path = vectors_dir().join("vectors.txt");
    if bless {
        std::fs::write(&path, &lines).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        lines,
        "vectors.txt is stale"
    );
    let path = vectors_dir().join("stream_with_garbage.bin");
    if bless {
        std::fs::write(&path, &stream).unwrap();
    }
    assert_eq!(std::fs::read(&path).unwrap(), stream);
    let (decoded, stats) = decode_all(&stream);
    assert_eq!(decoded, expected);
    assert_eq!(stats.crc_errors, 1);
    manifest.push(serde_json::json!({
        "file": "stream_with_garbage.bin",
        "frames": expected.iter().map(frame_json).collect::<Vec<_>>(),
        "crc_errors": 1,
    }));
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "protocol_version": PROTOCOL_VERSION,
        "about": "Frames of firmware/PROTOCOL.md; each .bin holds the wire bytes (COBS + 0x00) of the frames listed.",
        "vectors": manifest,
    }))
    .unwrap()
        + "\n";
    let path = vectors_dir().join("vectors.json");
    if bless {
        std::fs::write(&path, &json).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        json,
        "vectors.json is stale"
    );
}

#[test]
fn crc_check_value() {
    assert_eq!(CRC16.checksum(b"123456789"), 0x29B1);
}

#[test]
fn frame_sizes_match_the_byte_budget() {
    let s = Sample::default();
    assert_eq!(wire(&Frame::Sample(s)).len(), 20);
    assert_eq!(
        wire(&Frame::Sample(Sample {
            mag: Some([1, 2, 3]),
            ..s
        }))
        .len(),
        26
    );
    assert_eq!(
        wire(&Frame::Sample(Sample {
            mag: Some([1, 2, 3]),
            temperature: Some(1),
            ..s
        }))
        .len(),
        28
    );
}

#[test]
fn every_single_bit_flip_is_caught() {
    let good = wire(&vectors()[2].1);
    for i in 0..good.len() - 1 {
        for bit in 0..8 {
            let mut bad = good.clone();
            bad[i] ^= 1 << bit;
            let mut d = FrameDecoder::new();
            let out: Vec<_> = bad.iter().filter_map(|&b| d.push(b)).collect();
            assert!(
                out.iter().all(|r| r.is_err()),
                "flip of byte {i} bit {bit} accepted"
            );
        }
    }
}

#[test]
fn oversize_garbage_is_dropped_and_counted() {
    let mut bytes = vec![0x55u8; 500];
    bytes.push(0);
    bytes.extend(wire(&vectors()[0].1));
    let (frames, stats) = decode_all(&bytes);
    assert_eq!(frames.len(), 1);
    assert_eq!(stats.oversize, 1);
}

#[test]
fn counter_unwraps() {
    let mut u = CounterUnwrapper::default();
    assert_eq!(u.unwrap(65534), 65534);
    assert_eq!(u.unwrap(65535), 65535);
    assert_eq!(u.unwrap(0), 65536);
    assert_eq!(u.unwrap(10), 65546);
    assert_eq!(
        u.unwrap(10),
        65546 + 65536,
        "same value again = a whole wrap later"
    );
}

#[test]
fn legacy_frames_decode_and_resynchronise() {
    use legacy::*;
    let a = LegacySample {
        acc: [1, -2, 3],
        gyr: [-400, 500, -32768],
    };
    let b = LegacySample {
        acc: [7, 8, 9],
        gyr: [0, 0, 0],
    };
    let mut bytes = vec![0x12, 0x00];
    bytes.extend(encode(DEFAULT_HEADER, &a));
    bytes.extend(encode(DEFAULT_HEADER, &b));
    bytes.extend(&encode(DEFAULT_HEADER, &a)[..9]); // a frame cut short (bytes lost)
    for s in [b, a, b, a] {
        bytes.extend(encode(DEFAULT_HEADER, &s));
    }
    let mut d = LegacyDecoder::new(DEFAULT_HEADER);
    let out: Vec<_> = bytes.iter().filter_map(|&x| d.push(x)).collect();
    assert_eq!(out[..2], [a, b]);
    // Without a CRC the cut frame yields one wrong sample: the legacy format's weakness.
    assert_ne!(out[2], a);
    assert_ne!(out[2], b);
    // Then the decoder misses the expected header, searches again and is back in step.
    assert_eq!(d.resyncs, 1);
    assert_eq!(out[out.len() - 2..], [b, a]);
}

/// Frames and the garbage between them.
fn arb_frame() -> impl Strategy<Value = Frame> {
    (
        any::<u16>(),
        any::<[i16; 3]>(),
        any::<[i16; 3]>(),
        proptest::option::of(any::<[i16; 3]>()),
        proptest::option::of(any::<i16>()),
        any::<bool>(),
    )
        .prop_map(|(counter, acc, gyr, mag, temperature, overrun)| {
            Frame::Sample(Sample {
                counter,
                acc,
                gyr,
                mag,
                temperature,
                overrun,
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any valid frame stream with arbitrary garbage between frames yields every intact frame
    /// exactly once, in order (garbage ends at a delimiter, as a corrupted frame would).
    #[test]
    fn garbage_between_frames_never_costs_an_intact_frame(
        items in proptest::collection::vec((arb_frame(), proptest::collection::vec(any::<u8>(), 0..80)), 1..40)
    ) {
        let mut bytes = Vec::new();
        for (frame, garbage) in &items {
            bytes.extend_from_slice(garbage);
            bytes.push(0);
            bytes.extend(wire(frame));
        }
        let (frames, _) = decode_all(&bytes);
        // Garbage can, very rarely, form a valid frame itself (CRC collision, 1 in 65536).
        let wanted: Vec<Frame> = items.iter().map(|(f, _)| *f).collect();
        let mut it = frames.iter();
        for w in &wanted {
            prop_assert!(it.any(|f| f == w), "frame {:?} lost", w);
        }
        prop_assert!(frames.len() <= wanted.len() + items.len() / 100 + 1);
    }

    #[test]
    fn round_trip(frame in arb_frame()) {
        let (frames, stats) = decode_all(&wire(&frame));
        prop_assert_eq!(frames, vec![frame]);
        prop_assert_eq!(stats.dropped(), 0);
    }
}

/// The decoder against one million random and mutated inputs: it must never panic, and every
/// byte must be accounted for. (The same loop runs as `gait-sim fuzz` for longer runs.)
#[test]
fn a_million_hostile_inputs() {
    let total = fuzz(1_000_000, 0x9E3779B97F4A7C15);
    assert!(total.frames > 0 && total.dropped() > 0, "{total:?}");
}

/// Deterministic fuzz loop: random bytes, valid frames with flipped/dropped/inserted bytes.
pub fn fuzz(inputs: u64, seed: u64) -> DecoderStats {
    let mut state = seed;
    let mut next = move || {
        // xorshift64*: fast, deterministic, good enough to drive a fuzz loop.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545F4914F6CDD1D)
    };
    let mut decoder = FrameDecoder::new();
    let mut legacy = legacy::LegacyDecoder::new(legacy::DEFAULT_HEADER);
    let mut buf = Vec::with_capacity(128);
    let mut pushed = 0u64;
    for _ in 0..inputs {
        buf.clear();
        let r = next();
        if r % 3 == 0 {
            let len = (next() % 96) as usize;
            buf.extend((0..len).map(|_| next() as u8));
        } else {
            let v = next();
            let s = Sample {
                counter: v as u16,
                acc: [(v >> 16) as i16, (v >> 32) as i16, (v >> 48) as i16],
                gyr: [v as i16, 0, -1],
                mag: (v & 1 == 0).then_some([1, (v >> 8) as i16, 0]),
                temperature: (v & 2 == 0).then_some(-3),
                overrun: v & 4 == 0,
            };
            buf.extend(wire(&Frame::Sample(s)));
            for _ in 0..(next() % 3) {
                let i = (next() as usize) % buf.len();
                match next() % 3 {
                    0 => buf[i] ^= 1 << (next() % 8),
                    1 => {
                        buf.remove(i);
                    }
                    _ => buf.insert(i, next() as u8),
                }
                if buf.is_empty() {
                    break;
                }
            }
        }
        pushed += buf.len() as u64;
        for &b in &buf {
            let _ = decoder.push(b);
            let _ = legacy.push(b);
        }
    }
    assert_eq!(decoder.stats.bytes, pushed);
    decoder.stats
}

#[test]
fn format_of_errors() {
    assert_eq!(
        format!("{}", FrameError::UnknownType(7)),
        "unknown frame type 0x07"
    );
}

#[test]
fn legacy_capture_decodes_to_what_an_independent_writer_wrote() {
    let bytes = std::fs::read(vectors_dir().join("legacy_capture.bin")).unwrap();
    let truth: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(vectors_dir().join("legacy_capture.json")).unwrap(),
    )
    .unwrap();
    let intact: Vec<legacy::LegacySample> = truth["intact"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let v = |k: &str| -> [i16; 3] {
                let a = s[k].as_array().unwrap();
                [0, 1, 2].map(|i| a[i].as_i64().unwrap() as i16)
            };
            legacy::LegacySample {
                acc: v("acc"),
                gyr: v("gyr"),
            }
        })
        .collect();
    let mut d = legacy::LegacyDecoder::new(legacy::DEFAULT_HEADER);
    let out: Vec<_> = bytes.iter().filter_map(|&b| d.push(b)).collect();
    // Every frame before the cut, exactly; one wrong sample where the cut frame swallowed the
    // next header; then back in step after one resynchronisation.
    assert_eq!(out[..150], intact[..150]);
    assert_eq!(d.resyncs, 1);
    let tail = &intact[intact.len() - 80..];
    assert_eq!(&out[out.len() - 80..], tail);
    assert!(out.len() >= intact.len() - 2 && out.len() <= intact.len());
}
