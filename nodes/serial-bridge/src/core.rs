//! The bridge's core (sans-IO): bytes from the link + their receive time in, ImuRaw and
//! DeviceInfo messages out. Counts every frame dropped and every sample lost.
use std::collections::VecDeque;

use gait_schemas::time::timestamp_from_ns;
use gait_schemas::v1::{self, Header, ImuFlag, ImuRaw};
use gait_sensor_protocol::legacy::{LegacyDecoder, LegacySample};
use gait_sensor_protocol::{CounterUnwrapper, DeviceInfo, Frame, FrameDecoder, Sample, lsm9ds1};

use crate::clock::ClockFit;

/// Ranges assumed until the device tells its own (and always, for the legacy format).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    pub acc_range_g: u8,
    pub gyr_range_dps: u16,
    pub mag_range_gauss: u8,
    pub odr_hz: f64,
}

/// The thesis unit's sample rate (the LSM9DS1's 238 Hz output data rate): assumed until a device
/// reports its own.
pub const THESIS_ODR_HZ: f64 = 238.0;

impl Default for Ranges {
    /// The thesis's configuration: ±8 g, ±500 dps, ±8 gauss, 238 Hz.
    fn default() -> Self {
        Ranges {
            acc_range_g: 8,
            gyr_range_dps: 500,
            mag_range_gauss: 8,
            odr_hz: THESIS_ODR_HZ,
        }
    }
}

/// Counts published in the bridge's status.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeStats {
    pub samples: u64,
    /// Samples the counter says never arrived (link loss, CRC drops, device overrun).
    pub lost_samples: u64,
    pub device_resets: u64,
    pub legacy_resyncs: u64,
    /// Lone samples whose counter fitted neither the device clock nor a restart (a corrupt
    /// frame that passed the CRC): dropped.
    pub rejected_samples: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    Imu(ImuRaw),
    DeviceInfo(v1::DeviceInfo),
}

#[derive(Debug, Clone)]
enum Decoder {
    Framed(FrameDecoder),
    Legacy(LegacyDecoder),
}

struct Pending {
    n: u64,
    counter: u16,
    host_ns: u64,
    sample: Sample,
    lost_before: u64,
}

/// How long samples are held after a (re)start so the first ones are stamped from a fitted
/// clock, not from a single bursty receive time: ~3 s of blocks, so that a second read late by
/// a busy host is outvoted by the others.
pub const WARMUP_BLOCKS: usize = 3 * crate::clock::BLOCKS_PER_SECOND as usize;

/// Receive times later than this after the fitted sample time mean the counter wrapped
/// unseen (a long disconnect) — or the device restarted.
const MAX_LATENESS_NS: f64 = 30e9;

pub struct BridgeCore {
    decoder: Decoder,
    unwrap: CounterUnwrapper,
    clock: ClockFit,
    ranges: Ranges,
    device: String,
    pending: VecDeque<Pending>,
    legacy_index: u64,
    last_stamp: u64,
    /// A sample whose counter did not fit the device clock, held until the next one says
    /// whether the device restarted (it does not fit either) or it was corrupt (it does).
    suspect: Option<(Sample, u64)>,
    pub stats: BridgeStats,
    pub info: Option<DeviceInfo>,
}

impl BridgeCore {
    pub fn new(device: &str, ranges: Ranges, legacy_header: Option<[u8; 4]>) -> BridgeCore {
        BridgeCore {
            decoder: match legacy_header {
                Some(h) => Decoder::Legacy(LegacyDecoder::new(h)),
                None => Decoder::Framed(FrameDecoder::new()),
            },
            unwrap: CounterUnwrapper::default(),
            clock: ClockFit::new(ranges.odr_hz),
            ranges,
            device: device.to_owned(),
            pending: VecDeque::new(),
            legacy_index: 0,
            last_stamp: 0,
            suspect: None,
            stats: BridgeStats::default(),
            info: None,
        }
    }

    pub fn decoder_stats(&self) -> gait_sensor_protocol::DecoderStats {
        match &self.decoder {
            Decoder::Framed(d) => d.stats,
            Decoder::Legacy(_) => Default::default(),
        }
    }

    pub fn drift_ppm(&self) -> f64 {
        self.clock.drift_ppm()
    }

    /// The link dropped: a partial frame is gone. The device clock and counter go on.
    pub fn link_lost(&mut self) {
        match &mut self.decoder {
            Decoder::Framed(d) => d.reset(),
            Decoder::Legacy(d) => d.reset(),
        }
    }

    /// Bytes read from the link at `host_ns` (Unix ns).
    pub fn push(&mut self, bytes: &[u8], host_ns: u64) -> Vec<Output> {
        let mut out = Vec::new();
        for &b in bytes {
            match &mut self.decoder {
                Decoder::Framed(d) => match d.push(b) {
                    Some(Ok(Frame::Sample(s))) => self.sample(s, host_ns, &mut out),
                    Some(Ok(Frame::DeviceInfo(info))) => self.device_info(info, host_ns, &mut out),
                    Some(Err(_)) | None => {}
                },
                Decoder::Legacy(d) => {
                    let resyncs = d.resyncs;
                    if let Some(LegacySample { acc, gyr }) = d.push(b) {
                        self.stats.legacy_resyncs += d.resyncs - resyncs;
                        let counter = self.legacy_index as u16;
                        self.legacy_index += 1;
                        let s = Sample {
                            counter,
                            acc,
                            gyr,
                            ..Default::default()
                        };
                        self.sample(s, host_ns, &mut out);
                    }
                }
            }
        }
        out
    }

    fn device_info(&mut self, info: DeviceInfo, host_ns: u64, out: &mut Vec<Output>) {
        let ranges = Ranges {
            acc_range_g: info.acc_range_g,
            gyr_range_dps: info.gyr_range_dps,
            mag_range_gauss: info.mag_range_gauss,
            odr_hz: info.odr_hz(),
        };
        if ranges.odr_hz != self.ranges.odr_hz {
            self.clock = ClockFit::new(ranges.odr_hz);
            self.unwrap.reset();
        }
        self.ranges = ranges;
        self.info = Some(info);
        out.push(Output::DeviceInfo(v1::DeviceInfo {
            header: Some(Header {
                stamp: Some(timestamp_from_ns(host_ns)),
                device_id: self.device.clone(),
                ..Default::default()
            }),
            firmware_version: String::from_utf8_lossy(info.firmware()).into_owned(),
            sensor: match info.sensor {
                gait_sensor_protocol::SENSOR_LSM9DS1 => SENSOR_LSM9DS1,
                gait_sensor_protocol::SENSOR_NONE => SENSOR_NONE,
                _ => "unknown",
            }
            .into(),
            protocol_version: info.protocol_version as u32,
            acc_range_g: info.acc_range_g as f32,
            gyr_range_dps: info.gyr_range_dps as f32,
            mag_range_gauss: info.mag_range_gauss as f32,
            odr_hz: info.odr_hz() as f32,
            mag_odr_hz: info.mag_odr_decihz as f32 / 10.0,
            link: "serial".into(),
        }));
    }

    fn sample(&mut self, s: Sample, host_ns: u64, out: &mut Vec<Output>) {
        let suspect = self.suspect.take();
        let (_, fits) = self.place(s.counter, host_ns);
        if let Some((held, held_ns)) = suspect {
            if fits {
                // The held one was alone: a frame corrupted into a valid CRC.
                self.stats.rejected_samples += 1;
            } else {
                // Two in a row: the device restarted.
                self.restart();
                self.sample(held, held_ns, out);
                self.sample(s, host_ns, out);
                return;
            }
        } else if !fits {
            self.suspect = Some((s, host_ns));
            return;
        }
        self.accept(s, host_ns, out);
    }

    /// The sample's unwrapped counter, and whether it fits the device clock fitted so far
    /// (always, before the clock has warmed up).
    fn place(&self, counter: u16, host_ns: u64) -> (u64, bool) {
        let mut unwrap = self.unwrap.clone();
        let mut n = unwrap.unwrap(counter);
        let Some(t) = self
            .clock
            .time_of(n)
            .filter(|_| self.clock.blocks() >= WARMUP_BLOCKS)
        else {
            return (n, true);
        };
        let lateness = host_ns as f64 - t as f64;
        if lateness > MAX_LATENESS_NS {
            // Whole wraps passed unseen (a long disconnect): add them.
            let wrap_ns = 65536.0 * 1e9 / self.ranges.odr_hz;
            n += ((lateness / wrap_ns).round() as u64) * 65536;
        }
        let lateness = host_ns as f64 - self.clock.time_of(n).unwrap_or(t) as f64;
        (n, (-1e9..=MAX_LATENESS_NS).contains(&lateness))
    }

    fn restart(&mut self) {
        self.stats.device_resets += 1;
        self.clock.reset();
        self.unwrap.reset();
        self.pending.clear();
    }

    fn accept(&mut self, s: Sample, host_ns: u64, out: &mut Vec<Output>) {
        let previous = self.unwrap.last();
        // `sample` made sure it fits (or restarted the clock).
        let (n, _) = self.place(s.counter, host_ns);
        self.unwrap.set(n);
        let lost_before = match previous {
            Some(p) if n > p + 1 && self.unwrap.last() == Some(n) => n - p - 1,
            _ => 0,
        };
        self.stats.lost_samples += lost_before;
        self.clock.push(n, host_ns);
        self.pending.push_back(Pending {
            n,
            counter: s.counter,
            host_ns,
            sample: s,
            lost_before,
        });
        if self.clock.blocks() >= WARMUP_BLOCKS
            || self.is_legacy() && self.clock.blocks() >= WARMUP_BLOCKS
        {
            while let Some(p) = self.pending.pop_front() {
                let m = self.message(&p);
                out.push(Output::Imu(m));
            }
        }
    }

    fn is_legacy(&self) -> bool {
        matches!(self.decoder, Decoder::Legacy(_))
    }

    /// Publishes what is still held back (at shutdown), stamped with the fit so far.
    pub fn flush(&mut self) -> Vec<Output> {
        // A misfit last sample cannot be confirmed by a next one.
        if self.suspect.take().is_some() {
            self.stats.rejected_samples += 1;
        }
        let pending: Vec<Pending> = self.pending.drain(..).collect();
        pending
            .iter()
            .map(|p| Output::Imu(self.message(p)))
            .collect()
    }

    fn message(&mut self, p: &Pending) -> ImuRaw {
        let r = self.ranges;
        let stamp = self
            .clock
            .time_of(p.n)
            .unwrap_or(p.host_ns)
            .max(self.last_stamp + 1);
        self.last_stamp = stamp;
        self.stats.samples += 1;
        let s = &p.sample;
        let saturated = |v: &[i16; 3]| v.iter().any(|&c| c == i16::MAX || c == i16::MIN);
        let mut flags = 0u32;
        if saturated(&s.acc) {
            flags |= ImuFlag::AccSaturated as u32;
        }
        if saturated(&s.gyr) {
            flags |= ImuFlag::GyrSaturated as u32;
        }
        if s.mag.as_ref().is_some_and(saturated) {
            flags |= ImuFlag::MagSaturated as u32;
        }
        if p.lost_before > 0 || s.overrun {
            flags |= ImuFlag::GapBefore as u32;
        }
        if self.is_legacy() {
            flags |= ImuFlag::LegacyFrame as u32;
        }
        let mag = s.mag.unwrap_or_default();
        ImuRaw {
            header: Some(Header {
                stamp: Some(timestamp_from_ns(stamp)),
                seq: 0,
                device_id: self.device.clone(),
                frame_id: "imu".into(),
            }),
            device_counter: p.counter as u32,
            device_counter_unwrapped: p.n,
            device_time_us: (p.n as f64 * 1e6 / r.odr_hz).round() as u64,
            host_receive_time: Some(timestamp_from_ns(p.host_ns)),
            acc_x: s.acc[0] as i32,
            acc_y: s.acc[1] as i32,
            acc_z: s.acc[2] as i32,
            gyr_x: s.gyr[0] as i32,
            gyr_y: s.gyr[1] as i32,
            gyr_z: s.gyr[2] as i32,
            has_mag: s.mag.is_some(),
            mag_x: mag[0] as i32,
            mag_y: mag[1] as i32,
            mag_z: mag[2] as i32,
            has_temperature: s.temperature.is_some(),
            temperature: s.temperature.unwrap_or_default() as i32,
            acc_range_g: r.acc_range_g as f32,
            gyr_range_dps: r.gyr_range_dps as f32,
            mag_range_gauss: r.mag_range_gauss as f32,
            odr_hz: r.odr_hz as f32,
            acc_mps2_per_count: lsm9ds1::acc_mps2_per_count(r.acc_range_g).unwrap_or(0.0),
            gyr_radps_per_count: lsm9ds1::gyr_radps_per_count(r.gyr_range_dps).unwrap_or(0.0),
            mag_ut_per_count: lsm9ds1::mag_ut_per_count(r.mag_range_gauss).unwrap_or(0.0),
            flags,
        }
    }
}

/// `DeviceInfo.sensor` names.
pub const SENSOR_LSM9DS1: &str = "LSM9DS1";
/// The device says its sensor does not answer.
pub const SENSOR_NONE: &str = "none";

#[cfg(test)]
mod tests {
    use super::*;
    use gait_sensor_protocol::{MAX_FRAME, encode};

    fn frame(counter: u16) -> Vec<u8> {
        let s = Sample {
            counter,
            acc: [1, 2, 4096],
            gyr: [0, 0, i16::MAX],
            ..Default::default()
        };
        let mut out = [0u8; MAX_FRAME];
        let n = encode(&Frame::Sample(s), &mut out);
        out[..n].to_vec()
    }

    #[test]
    fn a_device_without_its_sensor_says_so() {
        let mut info = DeviceInfo::new(8, 500, 0, 2380, 0, "gait-fw 1.0.0");
        info.sensor = gait_sensor_protocol::SENSOR_NONE;
        let mut wire = [0u8; MAX_FRAME];
        let n = encode(&Frame::DeviceInfo(info), &mut wire);
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        let out = core.push(&wire[..n], T0);
        let Some(Output::DeviceInfo(d)) = out.first() else {
            panic!("no DeviceInfo: {out:?}")
        };
        assert_eq!(d.sensor, SENSOR_NONE);
    }

    const T0: u64 = 1_700_000_000_000_000_000;
    fn at(n: u64) -> u64 {
        T0 + n * 1_000_000_000 / 238
    }

    #[test]
    fn samples_are_stamped_from_the_counter_and_losses_counted() {
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        let mut out = Vec::new();
        for n in 0..238 * 5u64 {
            if (500..510).contains(&n) {
                continue; // lost on the link
            }
            // Delivered in bursts of 8 samples.
            let delivery = at(n | 7) + 300_000;
            out.extend(core.push(&frame(n as u16), delivery));
        }
        out.extend(core.flush());
        let imu: Vec<&ImuRaw> = out
            .iter()
            .filter_map(|o| match o {
                Output::Imu(m) => Some(m),
                _ => None,
            })
            .collect();
        assert_eq!(imu.len(), 238 * 5 - 10);
        assert_eq!(core.stats.lost_samples, 10);
        let gap = imu
            .iter()
            .find(|m| m.device_counter_unwrapped == 510)
            .unwrap();
        assert_ne!(gap.flags & ImuFlag::GapBefore as u32, 0);
        assert_ne!(gap.flags & ImuFlag::GyrSaturated as u32, 0);
        for m in &imu {
            let stamp = gait_schemas::time::ns_from_timestamp(
                m.header.as_ref().unwrap().stamp.as_ref().unwrap(),
            )
            .unwrap();
            let err = stamp as i64 - at(m.device_counter_unwrapped) as i64;
            assert!(
                err.abs() < 1_000_000,
                "sample {}: {err} ns",
                m.device_counter_unwrapped
            );
        }
        assert!((imu[0].acc_mps2_per_count - 0.244e-3 * 9.80665).abs() < 1e-12);
    }

    #[test]
    fn counter_wraps_and_long_gaps_are_unwrapped() {
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        let mut out = Vec::new();
        for n in (0..238 * 4).chain(65536 * 2 + 100..65536 * 2 + 400) {
            out.extend(core.push(&frame(n as u16), at(n) + 500_000));
        }
        out.extend(core.flush());
        let last = match out.last().unwrap() {
            Output::Imu(m) => m.device_counter_unwrapped,
            _ => 0,
        };
        assert_eq!(
            last,
            65536 * 2 + 399,
            "two whole wraps passed during the gap"
        );
        assert_eq!(core.stats.lost_samples, 65536 * 2 + 100 - 238 * 4);
        assert_eq!(core.stats.device_resets, 0);
    }

    #[test]
    fn a_restarted_device_starts_a_new_clock() {
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        for n in 0..238 * 4u64 {
            core.push(&frame((n + 30_000) as u16), at(n) + 500_000);
        }
        // Power cycle 10 s later: the counter starts again at 0.
        for n in 0..238 * 4u64 {
            core.push(&frame(n as u16), at(n + 238 * 14) + 500_000);
        }
        assert_eq!(core.stats.device_resets, 1);
    }

    #[test]
    fn a_lone_misfit_counter_is_dropped_not_taken_for_a_restart() {
        // A corrupt frame that passed the CRC carries a random counter: one sample that fits
        // neither the device clock nor a restart (the next one continues the old count).
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        let mut out = Vec::new();
        for n in 0..238 * 6u64 {
            out.extend(core.push(&frame(n as u16), at(n) + 500_000));
            if n == 238 * 4 {
                out.extend(core.push(&frame(40_000), at(n) + 600_000));
            }
        }
        out.extend(core.flush());
        let counters: Vec<u64> = out
            .iter()
            .filter_map(|o| match o {
                Output::Imu(m) => Some(m.device_counter_unwrapped),
                _ => None,
            })
            .collect();
        assert_eq!(counters, (0..238 * 6).collect::<Vec<u64>>());
        assert_eq!(
            (core.stats.device_resets, core.stats.rejected_samples),
            (0, 1)
        );
        assert_eq!(core.stats.lost_samples, 0);
    }

    #[test]
    fn any_byte_stream_is_survived() {
        let mut core = BridgeCore::new("lb01", Ranges::default(), None);
        let mut legacy = BridgeCore::new("lb01", Ranges::default(), Some([0, 0xFF, 0, 0xFF]));
        let mut s = 7u64;
        for i in 0..20_000u64 {
            let chunk: Vec<u8> = (0..64)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                    (s >> 56) as u8
                })
                .collect();
            core.push(&chunk, T0 + i * 1_000_000);
            legacy.push(&chunk, T0 + i * 1_000_000);
            core.push(&frame((s >> 40) as u16), T0 + i * 1_000_000);
        }
        core.flush();
    }
}
