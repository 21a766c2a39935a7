//! The thesis's frame (appendix A): `header(4) ‖ acc x,y,z ‖ gyr x,y,z` (i16, high byte first),
//! no counter, no CRC.

/// The header assumed when none is configured (see PROTOCOL.md).
pub const DEFAULT_HEADER: [u8; 4] = [0x00, 0xFF, 0x00, 0xFF];
pub const FRAME_LEN: usize = 16;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LegacySample {
    pub acc: [i16; 3],
    pub gyr: [i16; 3],
}

/// Streaming decoder of the legacy format. It searches the header, reads 12 bytes, and
/// expects the next header right after; when it is not there it searches again and counts a
/// resynchronisation (the bytes skipped are counted too).
#[derive(Debug, Clone)]
pub struct LegacyDecoder {
    header: [u8; 4],
    window: [u8; FRAME_LEN],
    len: usize,
    synced: bool,
    pub samples: u64,
    pub resyncs: u64,
    pub skipped_bytes: u64,
}

impl LegacyDecoder {
    pub fn new(header: [u8; 4]) -> Self {
        LegacyDecoder {
            header,
            window: [0; FRAME_LEN],
            len: 0,
            synced: false,
            samples: 0,
            resyncs: 0,
            skipped_bytes: 0,
        }
    }

    pub fn reset(&mut self) {
        self.len = 0;
        self.synced = false;
    }

    pub fn push(&mut self, byte: u8) -> Option<LegacySample> {
        self.window[self.len] = byte;
        self.len += 1;
        // Until the 4 header bytes are in place, slide the window one byte at a time.
        if self.len <= 4 && self.window[..self.len] != self.header[..self.len] {
            if self.synced {
                self.resyncs += 1;
                self.synced = false;
            }
            let drop = (1..=self.len)
                .find(|&k| self.window[k..self.len] == self.header[..self.len - k])
                .unwrap_or(self.len);
            self.skipped_bytes += drop as u64;
            self.window.copy_within(drop..self.len, 0);
            self.len -= drop;
            return None;
        }
        if self.len < FRAME_LEN {
            return None;
        }
        self.len = 0;
        self.synced = true;
        self.samples += 1;
        let w = &self.window;
        let v = |i: usize| i16::from_be_bytes([w[4 + 2 * i], w[5 + 2 * i]]);
        Some(LegacySample {
            acc: [v(0), v(1), v(2)],
            gyr: [v(3), v(4), v(5)],
        })
    }
}

/// The bytes of a legacy frame (for the simulator and tests).
pub fn encode(header: [u8; 4], sample: &LegacySample) -> [u8; FRAME_LEN] {
    let mut out = [0u8; FRAME_LEN];
    out[..4].copy_from_slice(&header);
    for (i, v) in sample.acc.iter().chain(sample.gyr.iter()).enumerate() {
        out[4 + 2 * i..6 + 2 * i].copy_from_slice(&v.to_be_bytes());
    }
    out
}
