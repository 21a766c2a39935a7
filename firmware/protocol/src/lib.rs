//! The sensor unit's wire protocol, version 1 (`firmware/PROTOCOL.md`): COBS-framed SAMPLE and
//! DEVICE_INFO frames with a CRC-16/CCITT-FALSE, plus the thesis's legacy format.
//!
//! `no_std`, no allocation: the same code can run on a microcontroller. The decoders are
//! streaming (`push(byte)`), never panic on any input, and count what they drop.
#![no_std]

#[cfg(test)]
extern crate std;

pub mod legacy;
pub mod lsm9ds1;

use crc::{CRC_16_IBM_3740, Crc};

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; also known as CRC-16/IBM-3740).
pub const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

pub const PROTOCOL_VERSION: u8 = 1;
pub const TYPE_SAMPLE: u8 = 0x01;
pub const TYPE_DEVICE_INFO: u8 = 0x02;
pub const FLAG_MAG: u8 = 0x01;
pub const FLAG_TEMPERATURE: u8 = 0x02;
pub const FLAG_OVERRUN: u8 = 0x04;
pub const SENSOR_LSM9DS1: u8 = 1;
/// DEVICE_INFO's sensor when the sensor does not answer (the firmware keeps trying).
pub const SENSOR_NONE: u8 = 0;

/// Commands (host → device).
pub const CMD_START: u8 = b's';
pub const CMD_STOP: u8 = b'x';
pub const CMD_INFO: u8 = b'i';

/// Longest payload (type byte to CRC, before COBS).
pub const MAX_PAYLOAD: usize = 64;
/// Longest frame on the wire: COBS adds one byte per 254, plus the 0x00 delimiter.
pub const MAX_FRAME: usize = MAX_PAYLOAD + 2;
pub const MAX_FIRMWARE_VERSION: usize = 32;

/// One accelerometer + gyroscope sample (optionally magnetometer and temperature), raw counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sample {
    pub counter: u16,
    pub acc: [i16; 3],
    pub gyr: [i16; 3],
    pub mag: Option<[i16; 3]>,
    pub temperature: Option<i16>,
    /// The firmware missed a data-ready (a sample was lost on the device itself).
    pub overrun: bool,
}

/// What the device says about itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceInfo {
    pub protocol_version: u8,
    pub sensor: u8,
    pub acc_range_g: u8,
    pub gyr_range_dps: u16,
    pub mag_range_gauss: u8,
    /// Accelerometer/gyroscope output data rate, 0.1 Hz units (2380 = 238 Hz).
    pub odr_decihz: u16,
    pub mag_odr_decihz: u16,
    firmware: [u8; MAX_FIRMWARE_VERSION],
    firmware_len: u8,
}

impl DeviceInfo {
    /// `firmware` longer than 32 bytes is cut.
    pub fn new(
        acc_range_g: u8,
        gyr_range_dps: u16,
        mag_range_gauss: u8,
        odr_decihz: u16,
        mag_odr_decihz: u16,
        firmware: &str,
    ) -> Self {
        let bytes = firmware.as_bytes();
        let n = bytes.len().min(MAX_FIRMWARE_VERSION);
        let mut fw = [0u8; MAX_FIRMWARE_VERSION];
        fw[..n].copy_from_slice(&bytes[..n]);
        DeviceInfo {
            protocol_version: PROTOCOL_VERSION,
            sensor: SENSOR_LSM9DS1,
            acc_range_g,
            gyr_range_dps,
            mag_range_gauss,
            odr_decihz,
            mag_odr_decihz,
            firmware: fw,
            firmware_len: n as u8,
        }
    }

    /// The firmware version text (non-ASCII bytes shown as `?` by the caller's choice of lossy conversion).
    pub fn firmware(&self) -> &[u8] {
        &self.firmware[..self.firmware_len as usize]
    }

    pub fn odr_hz(&self) -> f64 {
        self.odr_decihz as f64 / 10.0
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    Sample(Sample),
    DeviceInfo(DeviceInfo),
}

/// Why a frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The CRC does not match: a corrupted frame.
    Crc,
    /// Longer than any frame: garbage, or a delimiter was lost.
    Oversize,
    /// Too short, or its length does not match its type and flags.
    Length,
    UnknownType(u8),
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::Cobs => f.write_str("invalid COBS encoding"),
            FrameError::Crc => f.write_str("CRC mismatch"),
            FrameError::Oversize => f.write_str("frame longer than 64 bytes"),
            FrameError::Length => f.write_str("frame length does not match its type"),
            FrameError::UnknownType(t) => write!(f, "unknown frame type 0x{t:02x}"),
        }
    }
}

/// Counts of what a decoder saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    pub bytes: u64,
    pub frames: u64,
    pub cobs_errors: u64,
    pub crc_errors: u64,
    pub oversize: u64,
    pub length_errors: u64,
    pub unknown_type: u64,
}

impl DecoderStats {
    pub fn dropped(&self) -> u64 {
        self.cobs_errors + self.crc_errors + self.oversize + self.length_errors + self.unknown_type
    }
}

/// Streaming decoder: feed it bytes as they arrive; it returns a frame (or why one was dropped)
/// at each delimiter. Empty frames (consecutive delimiters) are ignored.
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    overflow: bool,
    pub stats: DecoderStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; MAX_FRAME],
            len: 0,
            overflow: false,
            stats: DecoderStats {
                bytes: 0,
                frames: 0,
                cobs_errors: 0,
                crc_errors: 0,
                oversize: 0,
                length_errors: 0,
                unknown_type: 0,
            },
        }
    }

    /// Forgets a partial frame (e.g. after a reconnect).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, FrameError>> {
        self.stats.bytes += 1;
        if byte != 0 {
            if self.len < self.buf.len() {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflow = true;
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.reset();
        if overflow {
            self.stats.oversize += 1;
            return Some(Err(FrameError::Oversize));
        }
        if len == 0 {
            return None;
        }
        let mut payload = [0u8; MAX_FRAME];
        let result = match cobs::decode(&self.buf[..len], &mut payload) {
            Ok(report) => parse_payload(&payload[..report.frame_size()]),
            Err(_) => Err(FrameError::Cobs),
        };
        match &result {
            Ok(_) => self.stats.frames += 1,
            Err(FrameError::Cobs) => self.stats.cobs_errors += 1,
            Err(FrameError::Crc) => self.stats.crc_errors += 1,
            Err(FrameError::Oversize) => self.stats.oversize += 1,
            Err(FrameError::Length) => self.stats.length_errors += 1,
            Err(FrameError::UnknownType(_)) => self.stats.unknown_type += 1,
        }
        Some(result)
    }
}

fn i16_at(b: &[u8], i: usize) -> i16 {
    i16::from_le_bytes([b[i], b[i + 1]])
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

/// Checks the CRC and parses a decoded (un-COBSed) payload.
pub fn parse_payload(payload: &[u8]) -> Result<Frame, FrameError> {
    if payload.len() < 3 {
        return Err(FrameError::Length);
    }
    if payload.len() > MAX_PAYLOAD {
        return Err(FrameError::Oversize);
    }
    let (body, crc) = payload.split_at(payload.len() - 2);
    if CRC16.checksum(body) != u16_at(crc, 0) {
        return Err(FrameError::Crc);
    }
    match body[0] {
        TYPE_SAMPLE => {
            if body.len() < 16 {
                return Err(FrameError::Length);
            }
            let flags = body[1];
            let has_mag = flags & FLAG_MAG != 0;
            let has_temp = flags & FLAG_TEMPERATURE != 0;
            let expected = 16 + if has_mag { 6 } else { 0 } + if has_temp { 2 } else { 0 };
            if body.len() != expected {
                return Err(FrameError::Length);
            }
            let mut at = 16;
            let mag = has_mag.then(|| {
                let m = [i16_at(body, at), i16_at(body, at + 2), i16_at(body, at + 4)];
                at += 6;
                m
            });
            let temperature = has_temp.then(|| i16_at(body, at));
            Ok(Frame::Sample(Sample {
                counter: u16_at(body, 2),
                acc: [i16_at(body, 4), i16_at(body, 6), i16_at(body, 8)],
                gyr: [i16_at(body, 10), i16_at(body, 12), i16_at(body, 14)],
                mag,
                temperature,
                overrun: flags & FLAG_OVERRUN != 0,
            }))
        }
        TYPE_DEVICE_INFO => {
            if body.len() < 12 {
                return Err(FrameError::Length);
            }
            let n = body[11] as usize;
            if n > MAX_FIRMWARE_VERSION || body.len() != 12 + n {
                return Err(FrameError::Length);
            }
            let mut firmware = [0u8; MAX_FIRMWARE_VERSION];
            firmware[..n].copy_from_slice(&body[12..12 + n]);
            Ok(Frame::DeviceInfo(DeviceInfo {
                protocol_version: body[1],
                sensor: body[2],
                acc_range_g: body[3],
                gyr_range_dps: u16_at(body, 4),
                mag_range_gauss: body[6],
                odr_decihz: u16_at(body, 7),
                mag_odr_decihz: u16_at(body, 9),
                firmware,
                firmware_len: n as u8,
            }))
        }
        other => Err(FrameError::UnknownType(other)),
    }
}

/// Payload of a frame (type byte to the last field, without CRC).
fn body_of(frame: &Frame, out: &mut [u8; MAX_PAYLOAD]) -> usize {
    let mut n = 0;
    let mut put = |bytes: &[u8]| {
        out[n..n + bytes.len()].copy_from_slice(bytes);
        n += bytes.len();
    };
    match frame {
        Frame::Sample(s) => {
            let flags = if s.mag.is_some() { FLAG_MAG } else { 0 }
                | if s.temperature.is_some() {
                    FLAG_TEMPERATURE
                } else {
                    0
                }
                | if s.overrun { FLAG_OVERRUN } else { 0 };
            put(&[TYPE_SAMPLE, flags]);
            put(&s.counter.to_le_bytes());
            for v in s.acc.iter().chain(s.gyr.iter()) {
                put(&v.to_le_bytes());
            }
            if let Some(m) = s.mag {
                for v in m {
                    put(&v.to_le_bytes());
                }
            }
            if let Some(t) = s.temperature {
                put(&t.to_le_bytes());
            }
        }
        Frame::DeviceInfo(d) => {
            put(&[
                TYPE_DEVICE_INFO,
                d.protocol_version,
                d.sensor,
                d.acc_range_g,
            ]);
            put(&d.gyr_range_dps.to_le_bytes());
            put(&[d.mag_range_gauss]);
            put(&d.odr_decihz.to_le_bytes());
            put(&d.mag_odr_decihz.to_le_bytes());
            put(&[d.firmware_len]);
            put(d.firmware());
        }
    }
    n
}

/// Encodes a frame for the wire (COBS + delimiter) into `out`; returns its length.
pub fn encode(frame: &Frame, out: &mut [u8; MAX_FRAME]) -> usize {
    let mut payload = [0u8; MAX_PAYLOAD];
    let n = body_of(frame, &mut payload);
    let crc = CRC16.checksum(&payload[..n]).to_le_bytes();
    payload[n..n + 2].copy_from_slice(&crc);
    // COBS of at most 64 bytes adds one byte; the buffer has room for it and the delimiter.
    let len = cobs::encode(&payload[..n + 2], &mut out[..MAX_FRAME - 1]);
    out[len] = 0;
    len + 1
}

/// Unwraps the device's 16-bit sample counter into a continuous count.
#[derive(Debug, Clone, Default)]
pub struct CounterUnwrapper {
    last: Option<u64>,
}

impl CounterUnwrapper {
    /// The unwrapped value of `counter`, taken as the nearest one at or after the previous
    /// (a counter can only go forward; a jump of more than half a wrap looks like a wrap).
    pub fn unwrap(&mut self, counter: u16) -> u64 {
        let value = match self.last {
            None => counter as u64,
            Some(last) => {
                let delta = counter.wrapping_sub(last as u16) as u64;
                last + if delta == 0 { 65536 } else { delta }
            }
        };
        self.last = Some(value);
        value
    }

    /// Sets the unwrapped value the next counter continues from.
    pub fn set(&mut self, last: u64) {
        self.last = Some(last);
    }

    pub fn last(&self) -> Option<u64> {
        self.last
    }

    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests;
