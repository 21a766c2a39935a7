//! A bounded reader of MCAP's records (the framing of the MCAP specification: opcode, length,
//! content; chunks of records, compressed). Every length is checked against what is there
//! before it is trusted and every allocation is capped, so no byte sequence makes it panic or
//! allocate more than [`MAX_RECORD`] at once. It reads a finished recording strictly (the first
//! damaged record is an error) or a damaged one leniently (a damaged chunk is skipped, counted,
//! and the reader finds the next intact record), which is what `gait recover` salvages with.
//!
//! The mcap crate writes the files; this reads them, because its readers trust a record's
//! lengths (a flipped byte there became a capacity-overflow panic or a 4e17-byte allocation).
//! ~790 lines: one parser, whose every bound is easier to check in one place (its fuzz tests are
//! in `scan/tests.rs`).

use std::collections::BTreeMap;

/// No record of ours comes near this (a chunk is 1 MiB): a longer one is damage.
pub const MAX_RECORD: usize = 1 << 28;
/// The file's first (and last) eight bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

mod op {
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
    pub const FOOTER: u8 = 0x02;
}

/// A record the scan hands over (borrowed from the file or from a decompressed chunk).
#[derive(Debug)]
pub enum Record<'a> {
    Schema {
        id: u16,
        name: &'a str,
        encoding: &'a str,
        data: &'a [u8],
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
    },
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
    Metadata {
        name: &'a str,
        metadata: BTreeMap<String, String>,
    },
}

/// What a scan met.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScanReport {
    pub messages: u64,
    /// Chunks whose contents could not be read (bad CRC, bad compression, bad records).
    pub damaged_chunks: u64,
    /// Bytes passed over to find the next intact record.
    pub skipped_bytes: u64,
    /// The first damage, in words (`None`: the file is intact).
    pub first_damage: Option<String>,
    /// The data section ended properly (a data-end record), rather than at the end of the bytes.
    pub complete: bool,
}

/// How damage is met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The first damaged record is an error.
    Strict,
    /// A damaged chunk or record is skipped and counted; the scan goes on.
    Recover,
}

/// A fault in the bytes, with where it is.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("byte {offset}: {what}")]
pub struct Damage {
    pub offset: usize,
    pub what: String,
}

fn damage(offset: usize, what: impl Into<String>) -> Damage {
    Damage {
        offset,
        what: what.into(),
    }
}

/// A cursor over a record's content that refuses to read past its end.
struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
    /// Offset of `bytes` in the file (for messages).
    base: usize,
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], Damage> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| {
                damage(
                    self.base + self.at,
                    format!("a field of {n} bytes runs past its record"),
                )
            })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, Damage> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().unwrap_or([0; 2]),
        ))
    }
    fn u32(&mut self) -> Result<u32, Damage> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or([0; 4]),
        ))
    }
    fn u64(&mut self) -> Result<u64, Damage> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn str(&mut self) -> Result<&'a str, Damage> {
        let n = self.u32()? as usize;
        let at = self.base + self.at;
        std::str::from_utf8(self.take(n)?).map_err(|_| damage(at, "a string is not UTF-8"))
    }
    fn bytes_u32(&mut self) -> Result<&'a [u8], Damage> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn map(&mut self) -> Result<BTreeMap<String, String>, Damage> {
        let n = self.u32()? as usize;
        let mut inner = Fields {
            bytes: self.take(n)?,
            at: 0,
            base: self.base + self.at - n,
        };
        let mut map = BTreeMap::new();
        while inner.at < inner.bytes.len() {
            let k = inner.str()?;
            let v = inner.str()?;
            map.insert(k.to_owned(), v.to_owned());
        }
        Ok(map)
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = &self.bytes[self.at..];
        self.at = self.bytes.len();
        s
    }
}

/// The next record at `at` of `bytes`: (opcode, content, offset after it).
fn record(bytes: &[u8], at: usize) -> Result<(u8, &[u8], usize), Damage> {
    let head = bytes
        .get(at..at.saturating_add(9))
        .filter(|h| h.len() == 9)
        .ok_or_else(|| damage(at, "the bytes end inside a record's opcode and length"))?;
    let opcode = head[0];
    let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
    let start = at + 9;
    let available = bytes.len() - start;
    if len > available as u64 {
        return Err(damage(
            at,
            format!(
                "a record (opcode {opcode:#04x}) says it is {len} bytes long, {available} remain"
            ),
        ));
    }
    if len as usize > MAX_RECORD {
        return Err(damage(
            at,
            format!("a record of {len} bytes (no record of a recording is that long)"),
        ));
    }
    let end = start + len as usize;
    Ok((opcode, &bytes[start..end], end))
}

/// A record's content into a [`Record`] (others: `None`).
fn parse<'a>(opcode: u8, content: &'a [u8], base: usize) -> Result<Option<Record<'a>>, Damage> {
    let mut f = Fields {
        bytes: content,
        at: 0,
        base,
    };
    Ok(match opcode {
        op::SCHEMA => Some(Record::Schema {
            id: f.u16()?,
            name: f.str()?,
            encoding: f.str()?,
            data: f.bytes_u32()?,
        }),
        op::CHANNEL => {
            let id = f.u16()?;
            let schema_id = f.u16()?;
            let topic = f.str()?;
            let _encoding = f.str()?;
            let _metadata = f.map()?;
            Some(Record::Channel {
                id,
                schema_id,
                topic,
            })
        }
        op::MESSAGE => Some(Record::Message {
            channel_id: f.u16()?,
            sequence: f.u32()?,
            log_time: f.u64()?,
            publish_time: f.u64()?,
            data: f.rest(),
        }),
        op::METADATA => Some(Record::Metadata {
            name: f.str()?,
            metadata: f.map()?,
        }),
        _ => None,
    })
}

/// A chunk's records, decompressed (into `buf`) and checked against the chunk's CRC.
fn chunk<'b>(content: &[u8], base: usize, buf: &'b mut Vec<u8>) -> Result<&'b [u8], Damage> {
    let mut f = Fields {
        bytes: content,
        at: 0,
        base,
    };
    let _start_time = f.u64()?;
    let _end_time = f.u64()?;
    let size = f.u64()?;
    let crc = f.u32()?;
    let compression = f.str()?;
    let records_len = f.u64()?;
    let compressed = f.take(usize::try_from(records_len).unwrap_or(usize::MAX))?;
    if f.at != content.len() {
        return Err(damage(
            base,
            "a chunk's length disagrees with its records' length",
        ));
    }
    if size > MAX_RECORD as u64 {
        return Err(damage(
            base,
            format!("a chunk that would decompress to {size} bytes"),
        ));
    }
    let size = size as usize;
    buf.clear();
    match compression {
        "" => buf.extend_from_slice(compressed),
        "zstd" => {
            *buf = zstd::bulk::decompress(compressed, size)
                .map_err(|e| damage(base, format!("a zstd chunk does not decompress: {e}")))?;
        }
        "lz4" => {
            use std::io::Read;
            let decoder = lz4::Decoder::new(compressed)
                .map_err(|e| damage(base, format!("an lz4 chunk does not decompress: {e}")))?;
            // One byte more than the chunk says: a longer stream is damage, not memory to fill.
            decoder
                .take(size as u64 + 1)
                .read_to_end(buf)
                .map_err(|e| damage(base, format!("an lz4 chunk does not decompress: {e}")))?;
        }
        other => {
            return Err(damage(
                base,
                format!("a chunk compressed with `{other}`, which no reader of ours decompresses"),
            ));
        }
    }
    if buf.len() != size {
        return Err(damage(
            base,
            format!(
                "a chunk decompressed to {} bytes where it says {size}",
                buf.len()
            ),
        ));
    }
    if crc != 0 && crc32fast::hash(buf) != crc {
        return Err(damage(base, "a chunk's CRC does not match its contents"));
    }
    Ok(&buf[..])
}

/// The records that can still be read from the start of a chunk the file ends inside (a killed
/// writer's last chunk): its compressed bytes decompressed as far as they go (at most the size
/// it declares). Unverified (the CRC covers the whole chunk), so only complete records count.
fn cut_chunk<'b>(content: &[u8], base: usize, buf: &'b mut Vec<u8>) -> Option<&'b [u8]> {
    use std::io::Read;
    let mut f = Fields {
        bytes: content,
        at: 0,
        base,
    };
    let (_start, _end, size, _crc) = (f.u64().ok()?, f.u64().ok()?, f.u64().ok()?, f.u32().ok()?);
    let compression = f.str().ok()?;
    let _records_len = f.u64().ok()?;
    let available = f.rest();
    let cap = size.min(MAX_RECORD as u64);
    buf.clear();
    // A decoder error ends the salvage; what came out before it stays.
    let _ = match compression {
        "" => {
            buf.extend_from_slice(&available[..available.len().min(cap as usize)]);
            Ok(0)
        }
        "zstd" => {
            zstd::stream::read::Decoder::new(available).and_then(|d| d.take(cap).read_to_end(buf))
        }
        "lz4" => lz4::Decoder::new(available).and_then(|d| d.take(cap).read_to_end(buf)),
        _ => return None,
    };
    Some(&buf[..])
}

/// The next offset after `from` where an intact chunk record starts (for [`Mode::Recover`]).
fn resync(bytes: &[u8], from: usize) -> Option<usize> {
    let mut scratch = Vec::new();
    (from..bytes.len().saturating_sub(9)).find(|&at| match bytes[at] {
        op::CHUNK => record(bytes, at)
            .is_ok_and(|(_, content, _)| chunk(content, at + 9, &mut scratch).is_ok()),
        op::METADATA => {
            record(bytes, at).is_ok_and(|(o, content, _)| parse(o, content, at + 9).is_ok())
        }
        op::DATA_END => record(bytes, at).is_ok_and(|(_, content, _)| content.len() == 4),
        _ => false,
    })
}

/// The records inside a chunk's decompressed `records`, handed to `visit`.
fn visit_chunk(
    records: &[u8],
    chunk_at: usize,
    mode: Mode,
    report: &mut ScanReport,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<Step> {
    let mut inner = 0;
    while inner < records.len() {
        let parsed = record(records, inner).and_then(|(opcode, content, next)| {
            parse(opcode, content, inner + 9).map(|r| (r, next))
        });
        match parsed {
            Ok((r, next)) => {
                if let Some(r) = r {
                    if matches!(r, Record::Message { .. }) {
                        report.messages += 1;
                    }
                    visit(r)?;
                }
                inner = next;
            }
            Err(d) => {
                let what = format!("inside the chunk at byte {chunk_at}: {d}");
                if mode == Mode::Strict {
                    anyhow::bail!(what);
                }
                report.damaged_chunks += 1;
                report.first_damage.get_or_insert(what);
                return Ok(Step::Damaged);
            }
        }
    }
    Ok(Step::Next)
}

/// Where a scan goes after a top-level record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Next,
    /// The data section ended.
    End,
    /// The record was damaged (in recover mode): its length is not to be trusted either.
    Damaged,
}

/// One top-level record (not a chunk's inner one).
fn visit_top(
    opcode: u8,
    content: &[u8],
    at: usize,
    buf: &mut Vec<u8>,
    mode: Mode,
    report: &mut ScanReport,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<Step> {
    match opcode {
        op::DATA_END | op::FOOTER => {
            report.complete = true;
            Ok(Step::End)
        }
        op::CHUNK => match chunk(content, at + 9, buf) {
            Ok(records) => visit_chunk(records, at, mode, report, visit),
            Err(d) => {
                if mode == Mode::Strict {
                    return Err(d.into());
                }
                report.damaged_chunks += 1;
                report.first_damage.get_or_insert_with(|| d.to_string());
                Ok(Step::Damaged)
            }
        },
        _ => match parse(opcode, content, at + 9) {
            Ok(Some(r)) => {
                if matches!(r, Record::Message { .. }) {
                    report.messages += 1;
                }
                visit(r)?;
                Ok(Step::Next)
            }
            Ok(None) => Ok(Step::Next),
            Err(d) => {
                if mode == Mode::Strict {
                    return Err(d.into());
                }
                report.first_damage.get_or_insert_with(|| d.to_string());
                Ok(Step::Damaged)
            }
        },
    }
}

/// The decompressed prefix of the chunk at `at` when the file ends inside it.
fn cut<'b>(bytes: &[u8], at: usize, buf: &'b mut Vec<u8>) -> Option<&'b [u8]> {
    let head = bytes.get(at..at + 9)?;
    let len = u64::from_le_bytes(head[1..9].try_into().ok()?);
    let rest = (bytes.len() - at - 9) as u64;
    (head[0] == op::CHUNK && len > rest && len <= MAX_RECORD as u64)
        .then(|| cut_chunk(&bytes[at + 9..], at + 9, buf))
        .flatten()
}

/// Hands over the complete records at the start of `records`, up to the first that is not.
fn salvage_records(
    records: &[u8],
    report: &mut ScanReport,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut inner = 0;
    while let Ok((opcode, content, next)) = record(records, inner) {
        let Ok(r) = parse(opcode, content, inner + 9) else {
            break;
        };
        if let Some(r) = r {
            if matches!(r, Record::Message { .. }) {
                report.messages += 1;
            }
            visit(r)?;
        }
        inner = next;
    }
    Ok(())
}

/// Scans the data section of `bytes` (a whole file, magic first), handing every schema, channel,
/// message and metadata record to `visit` in file order. A `visit` error stops the scan. With
/// [`Mode::Recover`], a damaged record is passed over to the next intact chunk.
pub fn scan(
    bytes: &[u8],
    mode: Mode,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<ScanReport> {
    if !bytes.starts_with(MAGIC) {
        anyhow::bail!("not an MCAP file (its first bytes are not the MCAP magic)");
    }
    let mut report = ScanReport::default();
    let mut buf = Vec::new();
    let mut at = MAGIC.len();
    while at < bytes.len() {
        if bytes.len() - at == MAGIC.len() && &bytes[at..] == MAGIC {
            break;
        }
        match record(bytes, at) {
            Ok((opcode, content, next)) => {
                match visit_top(opcode, content, at, &mut buf, mode, &mut report, visit)? {
                    Step::Next => {
                        at = next;
                        continue;
                    }
                    Step::End => break,
                    Step::Damaged => {}
                }
            }
            Err(d) => {
                if mode == Mode::Strict {
                    return Err(d.into());
                }
                report.first_damage.get_or_insert_with(|| d.to_string());
                if let Some(records) = cut(bytes, at, &mut buf) {
                    // The file ends inside this chunk: its complete records are the last ones.
                    report.damaged_chunks += 1;
                    salvage_records(records, &mut report, visit)?;
                    report.skipped_bytes += (bytes.len() - at) as u64;
                    break;
                }
            }
        }
        // A damaged record's length may be damaged too: look for the next intact record from
        // the byte after its start, so that no intact chunk behind a wrong length is lost.
        let found = resync(bytes, at + 1).unwrap_or(bytes.len());
        report.skipped_bytes += (found - at) as u64;
        at = found;
    }
    if mode == Mode::Strict && !report.complete {
        anyhow::bail!("the recording ends without its data-end record (was the writer killed?)");
    }
    Ok(report)
}

/// [`scan`] of a file read in order, one record in memory at a time (strict): how the offline
/// tools read a day's recording without keeping it resident. `len` is the file's length.
pub fn scan_reader(
    mut reader: impl std::io::Read,
    len: u64,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<ScanReport> {
    let mut magic = [0u8; 8];
    if reader.read_exact(&mut magic).is_err() || &magic != MAGIC {
        anyhow::bail!("not an MCAP file (its first bytes are not the MCAP magic)");
    }
    let mut report = ScanReport::default();
    let (mut content, mut buf) = (Vec::new(), Vec::new());
    let mut at = MAGIC.len();
    loop {
        let mut head = [0u8; 9];
        if let Err(e) = reader.read_exact(&mut head) {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                anyhow::bail!(damage(
                    at,
                    "the bytes end inside a record's opcode and length"
                ));
            }
            return Err(e.into());
        }
        let opcode = head[0];
        let n = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let remaining = len.saturating_sub(at as u64 + 9);
        if n > remaining || n > MAX_RECORD as u64 {
            anyhow::bail!(damage(
                at,
                format!(
                    "a record (opcode {opcode:#04x}) says it is {n} bytes long, {remaining} remain"
                )
            ));
        }
        content.resize(n as usize, 0);
        reader.read_exact(&mut content)?;
        if visit_top(
            opcode,
            &content,
            at,
            &mut buf,
            Mode::Strict,
            &mut report,
            visit,
        )? == Step::End
        {
            break;
        }
        at += 9 + n as usize;
    }
    Ok(report)
}

/// A schema the file embeds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummarySchema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel: its topic and the name of its schema (empty: none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummaryChannel {
    pub topic: String,
    pub schema: String,
}

/// The statistics record of a finished file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Statistics {
    pub message_count: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// What the summary section of a finished recording says, every length checked.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Summary {
    pub schemas: BTreeMap<u16, SummarySchema>,
    pub channels: BTreeMap<u16, SummaryChannel>,
    pub stats: Option<Statistics>,
    /// Offsets of the metadata records (from the metadata index).
    pub metadata_offsets: Vec<u64>,
    /// Chunks the summary indexes.
    pub chunks: u64,
}

const OP_CHUNK_INDEX: u8 = 0x08;
const OP_STATISTICS: u8 = 0x0B;
const OP_METADATA_INDEX: u8 = 0x0D;

/// Reads the summary section (after the data end), found through the footer: `Err` when the
/// file has no end magic (unfinished) or its summary is damaged.
pub fn read_summary(bytes: &[u8]) -> Result<Summary, Damage> {
    let n = bytes.len();
    if n < 2 * MAGIC.len() + 29 || &bytes[n - MAGIC.len()..] != MAGIC {
        return Err(damage(
            n,
            "no end magic: the recording is unfinished or cut",
        ));
    }
    // Footer: opcode, length 20, summary start, summary offset start, CRC; then the magic.
    let footer = n - MAGIC.len() - 29;
    let (opcode, content, _) = record(bytes, footer)?;
    if opcode != op::FOOTER || content.len() != 20 {
        return Err(damage(footer, "the footer record is damaged"));
    }
    let summary_start = u64::from_le_bytes(content[0..8].try_into().unwrap_or([0; 8]));
    let summary_crc = u32::from_le_bytes(content[16..20].try_into().unwrap_or([0; 4]));
    let mut summary = Summary::default();
    if summary_start == 0 {
        return Ok(summary);
    }
    let mut at = usize::try_from(summary_start)
        .ok()
        .filter(|&s| s >= MAGIC.len() && s <= footer)
        .ok_or_else(|| damage(footer, format!("the footer points to byte {summary_start}")))?;
    // The CRC runs from the summary's start through the footer's summary offset field.
    if summary_crc != 0 && crc32fast::hash(&bytes[at..footer + 9 + 16]) != summary_crc {
        return Err(damage(at, "the summary's CRC does not match its bytes"));
    }
    let mut schema_of: BTreeMap<u16, u16> = BTreeMap::new();
    while at < footer {
        let (opcode, content, next) = record(bytes, at)?;
        match opcode {
            OP_STATISTICS => summary.stats = Some(statistics(content, at + 9)?),
            OP_METADATA_INDEX => {
                let mut f = Fields {
                    bytes: content,
                    at: 0,
                    base: at + 9,
                };
                summary.metadata_offsets.push(f.u64()?);
            }
            OP_CHUNK_INDEX => summary.chunks += 1,
            _ => match parse(opcode, content, at + 9)? {
                Some(Record::Schema {
                    id,
                    name,
                    encoding,
                    data,
                }) => {
                    let schema = SummarySchema {
                        name: name.to_owned(),
                        encoding: encoding.to_owned(),
                        data: data.to_vec(),
                    };
                    summary.schemas.insert(id, schema);
                }
                Some(Record::Channel {
                    id,
                    schema_id,
                    topic,
                }) => {
                    schema_of.insert(id, schema_id);
                    let channel = SummaryChannel {
                        topic: topic.to_owned(),
                        schema: String::new(),
                    };
                    summary.channels.insert(id, channel);
                }
                _ => {}
            },
        }
        at = next;
    }
    if at != footer {
        return Err(damage(at, "the summary section overruns the footer"));
    }
    for (id, channel) in &mut summary.channels {
        if let Some(schema) = schema_of.get(id).and_then(|s| summary.schemas.get(s)) {
            channel.schema.clone_from(&schema.name);
        }
    }
    Ok(summary)
}

/// Checks the data section's CRC (in its data-end record) of a finished file: any flipped
/// byte of its messages is found without decompressing a chunk. A file written without the CRC
/// (zero) passes.
pub fn check_data_crc(bytes: &[u8]) -> Result<(), Damage> {
    let n = bytes.len();
    if n < 2 * MAGIC.len() + 29 + 13 || &bytes[n - MAGIC.len()..] != MAGIC {
        return Err(damage(
            n,
            "no end magic: the recording is unfinished or cut",
        ));
    }
    let footer = n - MAGIC.len() - 29;
    let (_, content, _) = record(bytes, footer)?;
    let summary_start = content
        .get(0..8)
        .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
    let end = match usize::try_from(summary_start) {
        Ok(0) => footer,
        Ok(s) if s <= footer => s,
        _ => {
            return Err(damage(
                footer,
                format!("the footer points to byte {summary_start}"),
            ));
        }
    };
    let at = end
        .checked_sub(13)
        .ok_or_else(|| damage(end, "no data-end record before the summary"))?;
    match record(bytes, at)? {
        (op::DATA_END, content, _) if content.len() == 4 => {
            let crc = u32::from_le_bytes(content.try_into().unwrap_or([0; 4]));
            if crc != 0 && crc32fast::hash(&bytes[..at]) != crc {
                return Err(damage(
                    at,
                    "the data section's CRC does not match its bytes",
                ));
            }
            Ok(())
        }
        _ => Err(damage(at, "no data-end record before the summary")),
    }
}

fn statistics(content: &[u8], base: usize) -> Result<Statistics, Damage> {
    let mut f = Fields {
        bytes: content,
        at: 0,
        base,
    };
    let message_count = f.u64()?;
    let _schema_count = f.u16()?;
    let _channel_count = f.u32()?;
    let _attachment_count = f.u32()?;
    let _metadata_count = f.u32()?;
    let _chunk_count = f.u32()?;
    let message_start_time = f.u64()?;
    let message_end_time = f.u64()?;
    let n = f.u32()? as usize;
    let mut counts = Fields {
        bytes: f.take(n)?,
        at: 0,
        base: base + f.at - n,
    };
    let mut channel_message_counts = BTreeMap::new();
    while counts.at < counts.bytes.len() {
        let id = counts.u16()?;
        channel_message_counts.insert(id, counts.u64()?);
    }
    Ok(Statistics {
        message_count,
        message_start_time,
        message_end_time,
        channel_message_counts,
    })
}

/// The metadata record at `offset` (from the summary's index), its lengths checked.
pub fn metadata_at(bytes: &[u8], offset: u64) -> Option<(String, BTreeMap<String, String>)> {
    let at = usize::try_from(offset).ok()?;
    let (opcode, content, _) = record(bytes, at).ok()?;
    match parse(opcode, content, at + 9).ok()? {
        Some(Record::Metadata { name, metadata }) => Some((name.to_owned(), metadata)),
        _ => None,
    }
}

#[cfg(test)]
mod tests;
