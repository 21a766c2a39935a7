//! MCAP recordings: writing ([`RecordingWriter`]), reading ([`Recording`]), and recovery of a
//! file whose writer was killed ([`recover`]).
//!
//! Every channel carries the protobuf schema of its messages (a self-contained
//! FileDescriptorSet), so Foxglove or any MCAP reader decodes the file with nothing else.
//! Topics are the Zenoh keys as they are (`gait/lb01/imu/raw`).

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

    /// The summary (channels, schemas, statistics, indexes). A file without one is unfinished.
    pub fn summary(&self) -> Result<mcap::Summary, RecordingError> {
        match mcap::Summary::read(&self.map) {
            Ok(Some(summary)) => Ok(summary),
            Ok(None) => Err(RecordingError::Unfinished {
                path: self.path.clone(),
            }),
            Err(_) => Err(RecordingError::Unfinished {
                path: self.path.clone(),
            }),
        }
    }

    /// All messages in file order. Fails on the first damaged record.
    pub fn messages(
        &self,
    ) -> Result<impl Iterator<Item = Result<RecordedMessage, RecordingError>> + '_, RecordingError>
    {
        let stream = mcap::MessageStream::new(&self.map).map_err(|e| self.err(e))?;
        Ok(stream.map(move |m| m.map(owned).map_err(|e| self.err(e))))
    }

    /// All messages in file order, borrowed from the mapped file (no copy of the data, the
    /// topic or the schema name): what a reader of a long recording uses. Fails on the first
    /// damaged record.
    pub fn messages_in_place(
        &self,
    ) -> Result<impl Iterator<Item = Result<mcap::Message<'_>, RecordingError>> + '_, RecordingError>
    {
        let stream = mcap::MessageStream::new(&self.map).map_err(|e| self.err(e))?;
        Ok(stream.map(move |m| m.map_err(|e| self.err(e))))
    }

    /// Visits every message in file order without copying it: `visit(schema_name, topic,
    /// log_time, data)`, with `data` borrowed from the reader's buffer (decompressed chunks
    /// are read into one reused buffer; no allocation per message). The fast path of the
    /// offline tools over long recordings. Stops at the first damaged record, or at the first
    /// error `visit` returns.
    pub fn visit_messages(
        &self,
        mut visit: impl FnMut(&str, &str, u64, &[u8]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        use mcap::records::op;
        use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_validate_chunk_crcs(true)
                .with_record_length_limit(RECORD_LENGTH_LIMIT),
        );
        // Read from the file, not the map: a day's recording is not kept resident.
        let mut file = File::open(&self.path).map_err(|error| RecordingError::Io {
            path: self.path.clone(),
            error,
        })?;
        let mut schemas: HashMap<u16, String> = HashMap::new();
        // Channel id → (topic, schema name).
        let mut channels: HashMap<u16, (String, String)> = HashMap::new();
        let mut last: Option<(u16, String, String)> = None;
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| self.err(e))? {
                LinearReadEvent::ReadRequest(need) => {
                    let n =
                        std::io::Read::read(&mut file, reader.insert(need)).map_err(|error| {
                            RecordingError::Io {
                                path: self.path.clone(),
                                error,
                            }
                        })?;
                    reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => match opcode {
                    op::MESSAGE => {
                        // channel id (u16), sequence (u32), log time (u64), publish time (u64).
                        let header = data
                            .get(..22)
                            .ok_or_else(|| self.err(mcap::McapError::UnexpectedEoc))?;
                        let channel = u16::from_le_bytes([header[0], header[1]]);
                        let log_time = u64::from_le_bytes(header[6..14].try_into()?);
                        if last.as_ref().is_none_or(|(id, _, _)| *id != channel) {
                            let (topic, schema) = channels.get(&channel).ok_or_else(|| {
                                self.err(mcap::McapError::UnknownChannel(0, channel))
                            })?;
                            last = Some((channel, topic.clone(), schema.clone()));
                        }
                        if let Some((_, topic, schema)) = &last {
                            visit(schema, topic, log_time, &data[22..])?;
                        }
                    }
                    op::SCHEMA | op::CHANNEL => {
                        match mcap::parse_record(opcode, data).map_err(|e| self.err(e))? {
                            mcap::records::Record::Schema { header, .. } => {
                                schemas.insert(header.id, header.name);
                            }
                            mcap::records::Record::Channel(c) => {
                                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                                channels.insert(c.id, (c.topic, schema));
                                last = None;
                            }
                            _ => {}
                        }
                    }
                    _ => {}
                },
            }
        }
        Ok(())
    }

    /// Metadata records by name.
    pub fn metadata(&self) -> Result<BTreeMap<String, BTreeMap<String, String>>, RecordingError> {
        let summary = self.summary()?;
        let mut out = BTreeMap::new();
        for index in &summary.metadata_indexes {
            let record = mcap::read::metadata(&self.map, index).map_err(|e| self.err(e))?;
            out.insert(record.name, record.metadata);
        }
        Ok(out)
    }
}

fn owned(m: mcap::Message<'_>) -> RecordedMessage {
    RecordedMessage {
        topic: m.channel.topic.clone(),
        schema_name: m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default(),
        sequence: m.sequence,
        log_time: m.log_time,
        publish_time: m.publish_time,
        data: m.data.into_owned(),
    }
}

/// What [`recover`] salvaged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    pub messages: u64,
    pub metadata_records: u64,
    /// Why reading stopped (the damaged tail), if it did not reach a clean end.
    pub stopped_at: Option<String>,
}

/// Rewrites an unfinished (killed) or damaged recording into a complete one: every message and
/// metadata record up to the first damaged record is kept, in order, with its original times.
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
    if !bytes.starts_with(mcap::MAGIC) {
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
    };
    let lenient = mcap::read::Options::IgnoreEndMagic.into();
    let stream = match mcap::MessageStream::new_with_options(bytes, lenient) {
        Ok(s) => s,
        Err(e) => {
            out.abandon();
            return Err(source.err(e));
        }
    };
    for message in stream {
        match message {
            Ok(m) => {
                let m = owned(m);
                if let Err(e) = out.write(
                    &m.topic,
                    &m.schema_name,
                    m.sequence,
                    m.log_time,
                    m.publish_time,
                    &m.data,
                ) {
                    out.abandon();
                    return Err(e);
                }
                recovered.messages += 1;
            }
            Err(e) => {
                recovered.stopped_at = Some(e.to_string());
                break;
            }
        }
    }
    if let Ok(records) = mcap::read::LinearReader::new_with_options(bytes, lenient) {
        for record in records {
            match record {
                Ok(mcap::records::Record::Metadata(m)) => {
                    if let Err(e) = out.write_metadata(&m.name, m.metadata) {
                        out.abandon();
                        return Err(e);
                    }
                    recovered.metadata_records += 1;
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    let mut note = BTreeMap::new();
    note.insert("source".to_owned(), input.display().to_string());
    note.insert("messages".to_owned(), recovered.messages.to_string());
    note.insert(
        "stopped_at".to_owned(),
        recovered
            .stopped_at
            .clone()
            .unwrap_or_else(|| "end of file".into()),
    );
    out.write_metadata("recovery", note)?;
    out.finish()?;
    Ok(recovered)
}

#[cfg(test)]
mod tests;
