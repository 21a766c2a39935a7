//! The recorder node: subscribes to `gait/**` (configurable) and writes every message to MCAP.
//!
//! The Zenoh receive side only stamps and queues samples; a dedicated writer thread compresses,
//! writes and flushes (at least once per `--flush-interval-ms`, default 500 ms), so disk I/O
//! never stalls the bus. A full queue back-pressures the publishers (they use `Block`) instead
//! of losing messages.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, bail};
use gait_runtime::{BusArgs, Counters, Node, SequenceTracker, schema_of};
use gait_schemas::v1::{HeaderOnly, StatusLevel};
use prost::Message;
use tokio::sync::mpsc;
use zenoh::handlers::FifoChannel;

use gait_io::{Compression, RecordingWriter, WriterOptions};

/// Options of `gait record` / `gait-recorder`.
#[derive(clap::Args, Debug, Clone)]
pub struct RecordArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// A directory (the file is named <UTC start>_<device>.mcap) or a file path ending in .mcap
    #[arg(short, long, default_value = "recordings")]
    pub output: PathBuf,
    /// Key expressions to record
    #[arg(long, value_delimiter = ',', default_value = "gait/**")]
    pub topics: Vec<String>,
    /// Device id used in the file name and for this node's status topic
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    /// Node name (status topic gait/<device>/status/<name>)
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "recorder")]
    pub name: String,
    #[arg(long, default_value = "zstd", value_parser = clap::builder::TypedValueParser::try_map(
        clap::builder::PossibleValuesParser::new(Compression::NAMES),
        |s| s.parse::<Compression>(),
    ))]
    pub compression: Compression,
    /// Close the current chunk and flush it to disk at least this often
    #[arg(long, default_value_t = 500)]
    pub flush_interval_ms: u64,
    /// Opaque session id stored in the recording (default: random)
    #[arg(long)]
    pub session: Option<String>,
    /// Session metadata KEY=VALUE, e.g. protocol=10MWT subject=S017 leg_length_m=0.92 (never a name)
    #[arg(long = "meta", value_parser = parse_key_value)]
    pub meta: Vec<(String, String)>,
    /// Metadata of one unit of a lab's recording of several, UNIT:KEY=VALUE (e.g.
    /// lb02:subject=S018; several separated by commas): stored as the unit's session
    /// (`session/UNIT`), which the catalogue and the analysis of that unit read over the file's
    #[arg(long = "unit-meta", value_parser = parse_unit_key_value, value_delimiter = ',')]
    pub unit_meta: Vec<(String, (String, String))>,
    /// Launch file to store in the recording
    #[arg(long, env = "GAIT_LAUNCH_FILE")]
    pub launch_file: Option<PathBuf>,
    /// Stop after this many messages have been written
    #[arg(long)]
    pub max_messages: Option<u64>,
    /// Replace the output file if it exists
    #[arg(long)]
    pub overwrite: bool,
    /// Check the options, print what the node reads and writes (JSON) and exit
    #[arg(long, hide = true)]
    pub wiring: bool,
}

fn parse_key_value(s: &str) -> Result<(String, String), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not KEY=VALUE"))?;
    const IDENTIFYING: &[&str] = &[
        "name",
        "patient",
        "patient_name",
        "first_name",
        "last_name",
        "surname",
        "birth_date",
        "dob",
        "address",
        "phone",
        "email",
    ];
    if IDENTIFYING.contains(&k.to_ascii_lowercase().as_str()) {
        return Err(format!(
            "`{k}` would identify a patient; store an opaque subject code instead (e.g. subject=S017)"
        ));
    }
    if k.eq_ignore_ascii_case("subject") {
        check_subject_code(v)?;
    }
    Ok((k.to_owned(), v.to_owned()))
}

fn parse_unit_key_value(s: &str) -> Result<(String, (String, String)), String> {
    let (unit, kv) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}` is not UNIT:KEY=VALUE (e.g. lb02:subject=S018)"))?;
    gait_runtime::keys::check_device_id(unit).map_err(|e| format!("`{unit}`: {e}"))?;
    Ok((unit.to_owned(), parse_key_value(kv)?))
}

/// A subject code is opaque: 1–24 letters, digits, `-` or `_`, with at least one digit (S017,
/// 2024-HA-003), so a name cannot pass for one.
pub fn check_subject_code(v: &str) -> Result<(), String> {
    let ok = (1..=24).contains(&v.len())
        && v.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        && v.bytes().any(|b| b.is_ascii_digit());
    if ok {
        Ok(())
    } else {
        Err(format!(
            "subject `{v}` is not an opaque code: use 1–24 letters, digits, - or _ with at least one digit (e.g. S017), never a name"
        ))
    }
}

/// What a finished recording holds (nothing, with no path, for `--wiring`).
#[derive(Debug, Clone, Default)]
pub struct RecordOutcome {
    pub path: PathBuf,
    pub messages: BTreeMap<String, u64>,
    /// Messages received but not recorded, by reason.
    pub skipped: BTreeMap<String, u64>,
}

enum Item {
    Message {
        topic: String,
        schema: String,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
    Flush,
}

/// Receive time as Unix ns: wall clock at start plus a monotonic offset, so an NTP step during
/// a session cannot reorder messages; never 0.
struct ReceiveClock {
    wall_start_ns: u64,
    start: Instant,
}

impl ReceiveClock {
    fn new() -> Self {
        ReceiveClock {
            wall_start_ns: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64)
                .max(1),
            start: Instant::now(),
        }
    }
    fn now_ns(&self) -> u64 {
        self.wall_start_ns + self.start.elapsed().as_nanos() as u64
    }
}

fn output_path(output: &Path, device: &str) -> PathBuf {
    if output.extension().is_some_and(|e| e == "mcap") {
        return output.to_owned();
    }
    let stamp = chrono::Utc::now().format("%Y%m%d-%H%M%S");
    let mut path = output.join(format!("{stamp}_{device}.mcap"));
    let mut n = 2;
    while path.exists() || gait_io::part_path(&path).exists() {
        path = output.join(format!("{stamp}_{device}-{n}.mcap"));
        n += 1;
    }
    path
}

/// Runs the recorder until SIGINT/SIGTERM (or `--max-messages`), then finishes the file.
pub async fn run(args: RecordArgs) -> anyhow::Result<RecordOutcome> {
    if args.wiring {
        // It reads whatever matches --topics and needs nothing in particular.
        gait_runtime::print_wiring("recorder", &[], &[]);
        return Ok(RecordOutcome::default());
    }
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let path = output_path(&args.output, &args.device);
    let options = WriterOptions {
        compression: args.compression,
        overwrite: args.overwrite,
        ..Default::default()
    };
    let mut writer = RecordingWriter::create(&path, &options)?;
    write_start_metadata(&mut writer, &args)?;
    writer.flush()?;
    tracing::info!("recording {} to {}", args.topics.join(","), path.display());

    let counters = node.counters.clone();
    let (tx, rx) = mpsc::channel::<Item>(64 * 1024);
    let writer_thread = spawn_writer(writer, rx, counters.clone(), args.max_messages);

    let clock = Arc::new(ReceiveClock::new());
    let mut receivers = Vec::new();
    for topic in &args.topics {
        let subscriber = node
            .session
            .declare_subscriber(topic.clone())
            .with(FifoChannel::new(gait_runtime::bus::INBOX_CAPACITY))
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to {topic}: {e}"))?;
        let tx = tx.clone();
        let clock = clock.clone();
        let counters = counters.clone();
        receivers.push(tokio::spawn(async move {
            let mut warned = std::collections::HashSet::new();
            while let Ok(sample) = subscriber.recv_async().await {
                let log_time = clock.now_ns();
                counters.messages_in.fetch_add(1, Ordering::Relaxed);
                let topic = sample.key_expr().as_str().to_owned();
                let data = sample.payload().to_bytes().into_owned();
                let schema = match schema_of(&sample) {
                    Some(s) if gait_schemas::is_known(&s) => s,
                    other => {
                        let reason = if other.is_some() {
                            "unknown_schema"
                        } else {
                            "no_schema"
                        };
                        skip(&counters, reason, &topic, &mut warned, other.as_deref());
                        continue;
                    }
                };
                // Foxglove's schemas carry no gait header (FrameTransform: field 1 is a timestamp).
                let header = if schema.starts_with("foxglove.") {
                    Ok(HeaderOnly::default())
                } else {
                    HeaderOnly::decode(data.as_slice())
                };
                // MCAP's sequence field is 32 bits.
                let sequence = match header {
                    Ok(h) => h.header.map_or(0, |h| h.seq as u32),
                    Err(_) => {
                        skip(&counters, "undecodable", &topic, &mut warned, Some(&schema));
                        continue;
                    }
                };
                let publish_time = sample
                    .timestamp()
                    .and_then(|t| {
                        t.get_time()
                            .to_system_time()
                            .duration_since(UNIX_EPOCH)
                            .ok()
                    })
                    .map_or(log_time, |d| d.as_nanos() as u64)
                    .max(1);
                let item = Item::Message {
                    topic,
                    schema,
                    sequence,
                    log_time,
                    publish_time,
                    data,
                };
                if tx.send(item).await.is_err() {
                    break;
                }
            }
        }));
    }
    let status = node.start_status().await?;
    counters.report(StatusLevel::Ok, format!("recording to {}", path.display()));

    let mut ticker = tokio::time::interval(Duration::from_millis(args.flush_interval_ms.max(10)));
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = ticker.tick() => {
                if tx.send(Item::Flush).await.is_err() { break; }
                counters.set("queue_depth", (tx.max_capacity() - tx.capacity()) as f64);
            }
        }
        if writer_thread.is_finished() {
            break;
        }
    }
    // Drain what is already on its way: stop when the inbound stream has been quiet a moment.
    let drain_deadline = Instant::now() + Duration::from_secs(5);
    let mut last = counters.messages_in.load(Ordering::Relaxed);
    while Instant::now() < drain_deadline && !writer_thread.is_finished() {
        tokio::time::sleep(Duration::from_millis(250)).await;
        let now = counters.messages_in.load(Ordering::Relaxed);
        if now == last {
            break;
        }
        last = now;
    }
    for r in &receivers {
        r.abort();
    }
    drop(status);
    drop(tx);
    let result = tokio::task::spawn_blocking(move || writer_thread.join())
        .await
        .context("writer thread")?;
    let (path, messages) = match result {
        Ok(r) => r?,
        Err(_) => bail!(
            "the writer thread panicked; the partial file is {}.part",
            path.display()
        ),
    };
    let _ = node.close().await;
    let skipped = counters
        .named()
        .into_iter()
        .filter_map(|(k, v)| k.strip_prefix("skipped_").map(|r| (r.to_owned(), v as u64)))
        .collect();
    Ok(RecordOutcome {
        path,
        messages,
        skipped,
    })
}

/// What the publishers' sequence numbers say of the streams recorded: messages lost on the way
/// (a link closed and reopened, a router restarted) are not in the recording, and a publisher
/// that restarted computed nothing while it was down. Both are counted in the status
/// (`sequence_gaps`, `sequence_resets`), warned about, and written at the end as the file's
/// `completeness` metadata (which `gait sessions` lists); `gait info` finds them in the file.
#[derive(Default)]
struct Completeness {
    sequences: SequenceTracker,
}

impl Completeness {
    /// Warned about one by one up to this many times, then only counted.
    const WARNINGS: u64 = 10;

    /// `missing_messages` and `publisher_restarts` in all, and the messages missing per topic
    /// (`missing/TOPIC`, for the topics that miss some).
    fn metadata(&self) -> BTreeMap<String, String> {
        let mut m: BTreeMap<String, String> = self
            .sequences
            .missing_by_key()
            .map(|(topic, n)| (format!("missing/{topic}"), n.to_string()))
            .collect();
        m.insert(
            "missing_messages".to_owned(),
            self.sequences.missing.to_string(),
        );
        m.insert(
            "publisher_restarts".to_owned(),
            self.sequences.resets.to_string(),
        );
        m
    }

    fn observe(&mut self, counters: &Counters, topic: &str, seq: u64) {
        let (gaps, resets) = (self.sequences.gaps, self.sequences.resets);
        let missing = self.sequences.observe(topic, seq);
        if missing > 0 {
            counters.sequence_gaps.fetch_add(missing, Ordering::Relaxed);
            if gaps < Self::WARNINGS {
                tracing::warn!(
                    "{topic}: {missing} messages missing before seq {seq} (lost on the way: they are not in the recording){}",
                    if gaps + 1 == Self::WARNINGS {
                        "; further gaps are only counted (status: sequence_gaps)"
                    } else {
                        ""
                    }
                );
            }
        }
        if self.sequences.resets > resets {
            counters.count("sequence_resets", 1.0);
            if resets < Self::WARNINGS {
                tracing::warn!(
                    "{topic}: the sequence started again at {seq} (its publisher restarted, or a replay began again: what was not computed meanwhile is not in the recording)"
                );
            }
        }
        if missing > 0 || self.sequences.resets > resets {
            let restarts = counters
                .named()
                .get("sequence_resets")
                .copied()
                .unwrap_or(0.0);
            counters.report(
                StatusLevel::Warn,
                format!(
                    "recording with holes: {} messages missing on the way, {restarts} publisher restarts",
                    counters.sequence_gaps.load(Ordering::Relaxed)
                ),
            );
        }
    }
}

fn skip(
    counters: &Counters,
    reason: &str,
    topic: &str,
    warned: &mut std::collections::HashSet<String>,
    schema: Option<&str>,
) {
    counters.dropped.fetch_add(1, Ordering::Relaxed);
    counters.count(&format!("skipped_{reason}"), 1.0);
    if warned.insert(format!("{reason}{topic}")) {
        tracing::warn!(
            "not recording {topic}: {reason} (schema {:?}); counted in status as skipped_{reason}",
            schema.unwrap_or("none")
        );
    }
}

fn write_start_metadata(writer: &mut RecordingWriter, args: &RecordArgs) -> anyhow::Result<()> {
    let mut session = BTreeMap::new();
    session.insert(
        "session_id".to_owned(),
        args.session
            .clone()
            .unwrap_or_else(|| uuid::Uuid::new_v4().to_string()),
    );
    session.insert("device_id".to_owned(), args.device.clone());
    session.insert("start_time".to_owned(), chrono::Utc::now().to_rfc3339());
    session.insert("topics".to_owned(), args.topics.join(","));
    for (k, v) in &args.meta {
        session.insert(k.clone(), v.clone());
    }
    writer.write_metadata("session", session)?;
    let mut units: BTreeMap<&str, BTreeMap<String, String>> = BTreeMap::new();
    for (unit, (k, v)) in &args.unit_meta {
        units.entry(unit).or_default().insert(k.clone(), v.clone());
    }
    for (unit, meta) in units {
        writer.write_metadata(&format!("session/{unit}"), meta)?;
    }
    let mut software = BTreeMap::new();
    software.insert("name".to_owned(), "gait-lab".to_owned());
    software.insert("version".to_owned(), gait_runtime::VERSION.to_owned());
    software.insert("recorder".to_owned(), args.name.clone());
    writer.write_metadata("software", software)?;
    if let Some(launch) = &args.launch_file {
        let text = std::fs::read_to_string(launch)
            .with_context(|| format!("cannot read launch file {}", launch.display()))?;
        let mut meta = BTreeMap::new();
        meta.insert(
            "file".to_owned(),
            launch
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
        meta.insert("text".to_owned(), text);
        writer.write_metadata("launch", meta)?;
    }
    Ok(())
}

type WriterResult = anyhow::Result<(PathBuf, BTreeMap<String, u64>)>;

fn spawn_writer(
    mut writer: RecordingWriter,
    mut rx: mpsc::Receiver<Item>,
    counters: Arc<Counters>,
    max_messages: Option<u64>,
) -> std::thread::JoinHandle<WriterResult> {
    std::thread::Builder::new()
        .name("mcap-writer".into())
        .spawn(move || {
            let mut written = 0u64;
            let mut dirty = false;
            // In the order written: what the file holds.
            let mut completeness = Completeness::default();
            while let Some(item) = rx.blocking_recv() {
                match item {
                    Item::Message {
                        topic,
                        schema,
                        sequence,
                        log_time,
                        publish_time,
                        data,
                    } => {
                        if let Err(e) =
                            writer.write(&topic, &schema, sequence, log_time, publish_time, &data)
                        {
                            counters.report(StatusLevel::Error, e.to_string());
                            return Err(e.into());
                        }
                        completeness.observe(&counters, &topic, u64::from(sequence));
                        counters.messages_out.fetch_add(1, Ordering::Relaxed);
                        counters.count("bytes_in", data.len() as f64);
                        written += 1;
                        dirty = true;
                        if max_messages.is_some_and(|m| written >= m) {
                            break;
                        }
                    }
                    Item::Flush if dirty => {
                        writer.flush()?;
                        dirty = false;
                    }
                    Item::Flush => {}
                }
            }
            writer.write_metadata("completeness", completeness.metadata())?;
            let messages = writer.messages().clone();
            let path = writer.finish()?;
            Ok((path, messages))
        })
        .expect("spawning the writer thread")
}

/// Prints what a finished recording holds (to stderr, like all logs).
pub fn print_outcome(outcome: &RecordOutcome) {
    if outcome.path.as_os_str().is_empty() {
        return;
    }
    let total: u64 = outcome.messages.values().sum();
    eprintln!("recorded {total} messages to {}", outcome.path.display());
    for (topic, n) in &outcome.messages {
        eprintln!("  {n:>9}  {topic}");
    }
    for (reason, n) in &outcome.skipped {
        eprintln!("  skipped {n} messages: {reason}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifying_metadata_is_refused() {
        assert!(parse_key_value("subject=S017").is_ok());
        assert!(parse_key_value("Patient_Name=Ana").is_err());
        assert!(parse_key_value("novalue").is_err());
        assert!(parse_key_value("subject=Ana Lopez").is_err());
        assert!(parse_key_value("subject=Ana").is_err());
        assert!(parse_key_value("subject=2024-HA-003").is_ok());
    }

    #[test]
    fn a_unit_gets_its_own_checked_metadata() {
        assert_eq!(
            parse_unit_key_value("lb02:subject=S018"),
            Ok(("lb02".to_owned(), ("subject".to_owned(), "S018".to_owned())))
        );
        assert!(parse_unit_key_value("subject=S018").is_err());
        assert!(parse_unit_key_value("lb02:subject=Ana").is_err());
        assert!(parse_unit_key_value("lb02:patient=Ana").is_err());
        assert!(parse_unit_key_value("Ana Lopez:subject=S018").is_err());
    }

    #[test]
    fn holes_in_the_streams_are_counted_and_reported() {
        let counters = Counters::default();
        let mut c = Completeness::default();
        for seq in [0, 1, 2, 6, 7] {
            c.observe(&counters, "gait/lb01/imu/raw", seq);
        }
        c.observe(&counters, "gait/lb01/events", 40);
        let status = counters.snapshot("recorder");
        assert_eq!(status.sequence_gaps, 3);
        assert_eq!(status.level, StatusLevel::Warn as i32);
        assert!(status.message.contains("3 messages missing"), "{status:?}");
        let meta = c.metadata();
        assert_eq!(meta["missing_messages"], "3");
        assert_eq!(meta["missing/gait/lb01/imu/raw"], "3");
        assert!(!meta.contains_key("missing/gait/lb01/events"), "{meta:?}");
        c.observe(&counters, "gait/lb01/imu/raw", 0);
        let status = counters.snapshot("recorder");
        assert_eq!(status.counters.get("sequence_resets"), Some(&1.0));
        assert!(
            status.message.contains("1 publisher restarts"),
            "{status:?}"
        );

        let (quiet, mut c) = (Counters::default(), Completeness::default());
        for seq in 100..110 {
            c.observe(&quiet, "gait/lb01/imu/raw", seq);
        }
        let status = quiet.snapshot("recorder");
        assert_eq!(
            (status.sequence_gaps, status.level),
            (0, 0),
            "a stream joined late is no hole"
        );
    }

    #[test]
    fn file_name_has_no_subject() {
        let p = output_path(Path::new("/tmp/recs"), "lb01");
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.ends_with("_lb01.mcap"), "{name}");
        assert_eq!(
            output_path(Path::new("x/y.mcap"), "lb01"),
            PathBuf::from("x/y.mcap")
        );
    }
}
