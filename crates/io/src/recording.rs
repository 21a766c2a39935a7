//! MCAP recordings: writing ([`RecordingWriter`]), reading ([`Recording`]), and recovery of a
//! file whose writer was killed ([`recover`]).
//!
//! Every channel carries the protobuf schema of its messages (a self-contained
//! FileDescriptorSet), so Foxglove or any MCAP reader decodes the file with nothing else.
//! Topics are the Zenoh keys as they are (`gait/lb01/imu/raw`).
//! ~650 lines: writer, reader and recovery share the file's record layout and error type.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};

/// Errors of reading and writing recordings.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    // The cause is part of the message, not a chained source: an error chain printed with
    // `{:#}` would say it twice.
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a valid MCAP file: {error}")]
    Mcap {
        path: PathBuf,
        error: mcap::McapError,
    },
    #[error("{path}: the file has no summary (was the writer killed?); run `gait recover {path}`")]
    Unfinished { path: PathBuf },
    #[error("schema `{0}` is unknown to this build; messages of it cannot be described")]
    UnknownSchema(String),
    #[error("{path}: damaged: {reason}; `gait recover {path}` salvages every intact chunk")]
    Damaged { path: PathBuf, reason: String },
    #[error("{path}: nothing to recover: {reason}")]
    NothingToRecover { path: PathBuf, reason: String },
    #[error("{0} already exists; choose another output or remove it")]
    Exists(PathBuf),
    #[error(
        "{0} exists: an unfinished recording? Recover it with `gait recover {0}`, or remove it"
    )]
    PartExists(PathBuf),
    #[error("{0} is the input; choose another output (nothing was written)")]
    OutputIsInput(PathBuf),
}

/// No record of ours comes near this (a chunk is 1 MiB): a longer one is damage, refused before
/// anything is allocated for it.
pub const RECORD_LENGTH_LIMIT: usize = 1 << 28;

/// Compression of the chunks of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    #[default]
    Zstd,
    Lz4,
    None,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "zstd" => Ok(Compression::Zstd),
            "lz4" => Ok(Compression::Lz4),
            "none" => Ok(Compression::None),
            _ => Err(format!("unknown compression `{s}` (zstd, lz4 or none)")),
        }
    }
}

impl Compression {
    /// The names the command line takes.
    pub const NAMES: [&'static str; 3] = ["zstd", "lz4", "none"];

    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        }
    }
}

/// The path a recording has while it is being written.
pub fn part_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".part");
    PathBuf::from(name)
}

/// Writes an MCAP file to `<path>.part` and renames it to `<path>` when finished, so a
/// half-written file is never mistaken for a complete one.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    part: PathBuf,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    messages: BTreeMap<String, u64>,
}

/// Options of a new recording.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    pub compression: Compression,
    pub chunk_size: u64,
    pub overwrite: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Compression::Zstd,
            chunk_size: 1 << 20,
            overwrite: false,
        }
    }
}

impl RecordingWriter {
    /// A recording written to `<path>.part` (what `gait recover` looks for after a kill).
    pub fn create(path: &Path, options: &WriterOptions) -> Result<RecordingWriter, RecordingError> {
        Self::create_through(path, &part_path(path), options)
    }

    /// A recording written to `part` while unfinished, renamed to `path` by [`Self::finish`].
    pub fn create_through(
        path: &Path,
        part: &Path,
        options: &WriterOptions,
    ) -> Result<RecordingWriter, RecordingError> {
        if path.exists() && !options.overwrite {
            return Err(RecordingError::Exists(path.to_owned()));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
                path: dir.to_owned(),
                error: source,
            })?;
        }
        let part = part.to_owned();
        // Never truncate an existing `.part`: it may be a killed recording awaiting recovery.
        let file = File::create_new(&part).map_err(|source| match source.kind() {
            std::io::ErrorKind::AlreadyExists => RecordingError::PartExists(part.clone()),
            _ => RecordingError::Io {
                path: part.clone(),
                error: source,
            },
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(options.compression.to_mcap())
            .chunk_size(Some(options.chunk_size))
            .profile("")
            .library(format!("gait-lab/{}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|source| RecordingError::Mcap {
                path: part.clone(),
                error: source,
            })?;
        Ok(RecordingWriter {
            writer,
            path: path.to_owned(),
            part,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            messages: BTreeMap::new(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.part.clone(),
            error: source,
        }
    }

    /// Channel id of `topic`, declaring it (and its schema) on first use.
    pub fn channel(&mut self, topic: &str, schema_name: &str) -> Result<u16, RecordingError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(schema_name) {
            Some(&id) => id,
            None => {
                let data = gait_schemas::schema_for(schema_name)
                    .map_err(|_| RecordingError::UnknownSchema(schema_name.to_owned()))?;
                let id = self
                    .writer
                    .add_schema(schema_name, "protobuf", &data)
                    .map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(schema_name.to_owned(), id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema_id, topic, "protobuf", &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(topic.to_owned(), id);
        Ok(id)
    }

    /// Writes one message. `log_time` and `publish_time` are Unix-epoch nanoseconds.
    pub fn write(
        &mut self,
        topic: &str,
        schema_name: &str,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let channel_id = self.channel(topic, schema_name)?;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
            .map_err(|e| self.mcap_err(e))?;
        *self.messages.entry(topic.to_owned()).or_default() += 1;
        Ok(())
    }

    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        self.writer
            .write_metadata(&Metadata {
                name: name.to_owned(),
                metadata,
            })
            .map_err(|e| self.mcap_err(e))
    }

    /// Closes the current chunk and flushes it to disk: everything written so far survives a kill.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.writer.flush().map_err(|e| self.mcap_err(e))?;
        Ok(())
    }

    /// Messages written per topic.
    pub fn messages(&self) -> &BTreeMap<String, u64> {
        &self.messages
    }

    /// Writes the summary and index, syncs, and renames `<path>.part` to `<path>`.
    pub fn finish(mut self) -> Result<PathBuf, RecordingError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        let part = self.part.clone();
        let path = self.path.clone();
        let buffered = self.writer.into_inner();
        let file = buffered.into_inner().map_err(|e| RecordingError::Io {
            path: part.clone(),
            error: e.into_error(),
        })?;
        file.sync_all().map_err(|source| RecordingError::Io {
            path: part.clone(),
            error: source,
        })?;
        std::fs::rename(&part, &path).map_err(|source| RecordingError::Io {
            path: path.clone(),
            error: source,
        })?;
        Ok(path)
    }

    /// Gives up: removes the partial file (used when the input turned out to be bad).
    pub fn abandon(self) {
        let part = self.part.clone();
        drop(self);
        let _ = std::fs::remove_file(part);
    }
}

/// A recording opened for reading (memory-mapped).
pub struct Recording {
    pub path: PathBuf,
    map: memmap2::Mmap,
}

/// One message of a recording, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    pub topic: String,
    pub schema_name: String,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

impl Recording {
    pub fn open(path: &Path) -> Result<Recording, RecordingError> {
        let file = File::open(path).map_err(|source| RecordingError::Io {
            path: path.to_owned(),
            error: source,
        })?;
        // SAFETY: the file is only read; a recording being rewritten underneath is not supported.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|source| RecordingError::Io {
            path: path.to_owned(),
            error: source,
        })?;
        Ok(Recording {
            path: path.to_owned(),
            map,
        })
    }

    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    fn err(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            error: source,
        }
    }

    /// The summary (channels, schemas, statistics, metadata index), every length checked. A
    /// file without one is unfinished (recover it); a damaged one is refused.
    pub fn summary(&self) -> Result<crate::scan::Summary, RecordingError> {
        crate::scan::read_summary(&self.map).map_err(|d| {
            // No end magic: the writer was killed; else the summary itself is damaged.
            if self.map.ends_with(crate::scan::MAGIC) {
                RecordingError::Damaged {
                    path: self.path.clone(),
                    reason: format!("its summary is damaged: {d}"),
                }
            } else {
                RecordingError::Unfinished {
                    path: self.path.clone(),
                }
            }
        })
    }

    /// Checks that the file is finished and intact (its summary and the CRC of its data
    /// section) without reading its messages: what a catalogue asks before listing a file.
    pub fn verify(&self) -> Result<crate::scan::Summary, RecordingError> {
        let summary = self.summary()?;
        crate::scan::check_data_crc(&self.map).map_err(|d| RecordingError::Damaged {
            path: self.path.clone(),
            reason: d.to_string(),
        })?;
        Ok(summary)
    }

    fn damaged(&self, e: anyhow::Error) -> RecordingError {
        RecordingError::Damaged {
            path: self.path.clone(),
            reason: format!("{e:#}"),
        }
    }

    /// All messages in file order, owned. Fails on the first damaged record.
    pub fn messages(&self) -> Result<Vec<RecordedMessage>, RecordingError> {
        let mut out = Vec::new();
        self.visit(|m| {
            out.push(RecordedMessage {
                topic: m.topic.to_owned(),
                schema_name: m.schema.to_owned(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.to_vec(),
            });
            Ok(())
        })?;
        Ok(out)
    }

    /// Visits every message in file order without copying it: `visit(schema_name, topic,
    /// log_time, data)`, with `data` borrowed from the reader's buffer. The file is read a
    /// record at a time (not kept resident), every length checked before it is trusted. Stops
    /// at the first damaged record, or at the first error `visit` returns.
    pub fn visit_messages(
        &self,
        mut visit: impl FnMut(&str, &str, u64, &[u8]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.visit(|m| visit(m.schema, m.topic, m.log_time, m.data))?;
        Ok(())
    }

    /// The messages of the file, in order, with their channel and schema.
    pub fn visit(
        &self,
        mut visit: impl FnMut(MessageRef<'_>) -> anyhow::Result<()>,
    ) -> Result<crate::scan::ScanReport, RecordingError> {
        let file = File::open(&self.path).map_err(|error| RecordingError::Io {
            path: self.path.clone(),
            error,
        })?;
        let len = self.map.len() as u64;
        let reader = std::io::BufReader::with_capacity(1 << 16, file);
        let mut channels = Channels::default();
        crate::scan::scan_reader(reader, len, &mut |r| channels.visit(r, &mut visit))
            .map_err(|e| self.damaged(e))
    }

    /// Metadata records by name (from the summary's index; each record's lengths checked).
    pub fn metadata(&self) -> Result<BTreeMap<String, BTreeMap<String, String>>, RecordingError> {
        let summary = self.summary()?;
        let mut out = BTreeMap::new();
        for &offset in &summary.metadata_offsets {
            let Some((name, metadata)) = crate::scan::metadata_at(&self.map, offset) else {
                return Err(RecordingError::Damaged {
                    path: self.path.clone(),
                    reason: format!("the metadata record at byte {offset} is damaged"),
                });
            };
            out.insert(name, metadata);
        }
        Ok(out)
    }
}

/// The session metadata of a recording's `unit` (`None`: the file's): the recorder's `session`
/// record with the unit's own (`session/UNIT`, from `--unit-meta`) over it, so a lab's one
/// recording of several patients gives each unit its subject.
pub fn unit_session(
    metadata: &BTreeMap<String, BTreeMap<String, String>>,
    unit: Option<&str>,
) -> BTreeMap<String, String> {
    let mut session = metadata.get("session").cloned().unwrap_or_default();
    if let Some(own) = unit.and_then(|u| metadata.get(&format!("session/{u}"))) {
        session.extend(own.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    session
}

/// A message as [`Recording::visit`] hands it over.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    pub topic: &'a str,
    pub schema: &'a str,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// The schemas and channels met so far, to name each message's topic and schema.
#[derive(Debug, Default)]
struct Channels {
    schemas: HashMap<u16, String>,
    /// (topic, schema) by channel id: a lookup per message, so indexed rather than hashed.
    channels: Vec<Option<(String, String)>>,
    /// Recovering: a message whose channel was declared in a lost chunk is counted here and
    /// passed over (else it is damage).
    lenient: bool,
    undeclared: u64,
}

impl Channels {
    /// Recovering: the channels the summary declares (when it is intact) name the messages of
    /// chunks whose declarations were lost.
    fn recovering(summary: Option<crate::scan::Summary>) -> Channels {
        let mut channels = Channels {
            lenient: true,
            ..Channels::default()
        };
        if let Some(summary) = summary {
            for (id, c) in summary.channels {
                channels.declare(id, c.topic, c.schema);
            }
        }
        channels
    }

    fn declare(&mut self, id: u16, topic: String, schema: String) {
        let i = usize::from(id);
        if self.channels.len() <= i {
            self.channels.resize(i + 1, None);
        }
        self.channels[i] = Some((topic, schema));
    }

    fn visit(
        &mut self,
        record: crate::scan::Record<'_>,
        visit: &mut dyn FnMut(MessageRef<'_>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        use crate::scan::Record;
        match record {
            Record::Schema { id, name, .. } => {
                self.schemas.insert(id, name.to_owned());
            }
            Record::Channel {
                id,
                schema_id,
                topic,
            } => {
                match self.schemas.get(&schema_id) {
                    Some(schema) => {
                        let schema = schema.clone();
                        self.declare(id, topic.to_owned(), schema);
                    }
                    // Its schema was in a lost chunk: the summary's declaration, if any, stands.
                    None if self.lenient => {}
                    None => {
                        self.declare(id, topic.to_owned(), String::new());
                    }
                }
            }
            Record::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                let Some((topic, schema)) = self
                    .channels
                    .get(usize::from(channel_id))
                    .and_then(Option::as_ref)
                else {
                    if self.lenient {
                        self.undeclared += 1;
                        return Ok(());
                    }
                    anyhow::bail!("a message of channel {channel_id}, which no record declares");
                };
                visit(MessageRef {
                    topic,
                    schema,
                    sequence,
                    log_time,
                    publish_time,
                    data,
                })?;
            }
            Record::Metadata { .. } => {}
        }
        Ok(())
    }
}

/// What [`recover`] salvaged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    pub messages: u64,
    pub metadata_records: u64,
    /// The first damage met (the damaged tail of a killed recording, a flipped byte), if any.
    pub stopped_at: Option<String>,
    /// Chunks that could not be read, and bytes passed over to find the next intact record.
    pub damaged_chunks: u64,
    pub skipped_bytes: u64,
    /// Intact messages whose channel or schema was declared only in a lost chunk (and no intact
    /// summary to name it), or whose schema this build does not know: not written.
    pub undeclared_messages: u64,
    /// Messages the publishers numbered that lie between recovered ones of their topic but are
    /// not in the output: lost with the damaged chunks (or before the recorder). What a killed
    /// recorder never wrote, after its last message, no numbering can show.
    pub missing_messages: u64,
    /// Messages the file's own summary counts that could not be read (lost with the damaged
    /// chunks, wherever they were: also at the head or the tail of a topic, which the numbering
    /// cannot show), beside the undeclared ones; `None` when the file has no intact summary (a
    /// killed recording has none).
    pub lost_messages: Option<u64>,
}

/// Rewrites an unfinished (killed) or damaged recording into a complete one: every message and
/// metadata record of every intact chunk is kept, in order, with its original times; a damaged
/// chunk is passed over, counted, and the next intact one found.
///
/// The input is never written: an output that is the input (under any name) is refused, and the
/// unfinished output is a hidden temporary file beside it, never `<output>.part` (which is the
/// input when a `NAME.mcap.part` is recovered into `NAME.mcap`).
pub fn recover(input: &Path, output: &Path, overwrite: bool) -> Result<Recovered, RecordingError> {
    if crate::files::refuse_overwriting_inputs(output, &[input]).is_err() {
        return Err(RecordingError::OutputIsInput(output.to_owned()));
    }
    let source = Recording::open(input)?;
    let bytes = source.bytes();
    if !bytes.starts_with(crate::scan::MAGIC) {
        return Err(source.err(mcap::McapError::BadMagic));
    }
    let options = WriterOptions {
        overwrite,
        ..Default::default()
    };
    let temporary = crate::files::temporary_path_beside(output);
    let mut out = RecordingWriter::create_through(output, &temporary, &options)?;
    let mut recovered = Recovered {
        messages: 0,
        metadata_records: 0,
        stopped_at: None,
        damaged_chunks: 0,
        skipped_bytes: 0,
        undeclared_messages: 0,
        missing_messages: 0,
        lost_messages: None,
    };
    let mut sequences = gait_model::SequenceTracker::default();
    let summary = crate::scan::read_summary(bytes).ok();
    let counted = summary
        .as_ref()
        .and_then(|s| s.stats.as_ref())
        .map(|s| s.message_count);
    let mut channels = Channels::recovering(summary);
    let mut unknown_schema = 0u64;
    let mut failure: Option<RecordingError> = None;
    let mut metadata: Vec<(String, BTreeMap<String, String>)> = Vec::new();
    let scanned = crate::scan::scan(bytes, crate::scan::Mode::Recover, &mut |r| {
        if let crate::scan::Record::Metadata { name, metadata: m } = &r {
            metadata.push(((*name).to_owned(), m.clone()));
            return Ok(());
        }
        channels.visit(r, &mut |m| {
            match out.write(
                m.topic,
                m.schema,
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data,
            ) {
                Ok(()) => {
                    recovered.messages += 1;
                    sequences.observe(m.topic, u64::from(m.sequence));
                }
                // Its schema was declared only in a lost chunk: counted with the undeclared.
                Err(RecordingError::UnknownSchema(_)) => unknown_schema += 1,
                Err(e) => {
                    let text = e.to_string();
                    failure = Some(e);
                    anyhow::bail!(text);
                }
            }
            Ok(())
        })
    });
    let report = match (scanned, failure) {
        (_, Some(e)) => {
            out.abandon();
            return Err(e);
        }
        (Err(e), None) => {
            out.abandon();
            return Err(RecordingError::Damaged {
                path: input.to_owned(),
                reason: format!("{e:#}"),
            });
        }
        (Ok(report), None) => report,
    };
    if recovered.messages == 0 {
        out.abandon();
        return Err(RecordingError::NothingToRecover {
            path: input.to_owned(),
            reason: format!(
                "no intact message in it ({})",
                report.first_damage.as_deref().unwrap_or("it holds none")
            ),
        });
    }
    for (name, m) in metadata {
        if let Err(e) = out.write_metadata(&name, m) {
            out.abandon();
            return Err(e);
        }
        recovered.metadata_records += 1;
    }
    recovered.stopped_at = report.first_damage.clone();
    recovered.damaged_chunks = report.damaged_chunks;
    recovered.skipped_bytes = report.skipped_bytes;
    recovered.undeclared_messages = channels.undeclared + unknown_schema;
    recovered.missing_messages = sequences.missing;
    recovered.lost_messages = counted.map(|n| {
        n.saturating_sub(recovered.messages)
            .saturating_sub(recovered.undeclared_messages)
    });
    let mut note = BTreeMap::new();
    note.insert("source".to_owned(), input.display().to_string());
    note.insert("messages".to_owned(), recovered.messages.to_string());
    note.insert(
        "damaged_chunks".to_owned(),
        report.damaged_chunks.to_string(),
    );
    note.insert("skipped_bytes".to_owned(), report.skipped_bytes.to_string());
    note.insert(
        "undeclared_messages".to_owned(),
        channels.undeclared.to_string(),
    );
    note.insert(
        "missing_messages".to_owned(),
        recovered.missing_messages.to_string(),
    );
    if let Some(lost) = recovered.lost_messages {
        note.insert("lost_messages".to_owned(), lost.to_string());
    }
    for (topic, n) in sequences.missing_by_key() {
        note.insert(format!("missing/{topic}"), n.to_string());
    }
    note.insert(
        "stopped_at".to_owned(),
        report.first_damage.unwrap_or_else(|| "end of file".into()),
    );
    out.write_metadata("recovery", note)?;
    out.finish()?;
    Ok(recovered)
}

#[cfg(test)]
mod tests;
