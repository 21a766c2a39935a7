//! Replay: publishes a recording back onto the bus with its original timing scaled by `--rate`.
//!
//! By default only the source streams are replayed (`*/imu/raw`, or `*/imu/calibrated` for an
//! imported recording that has no raw stream), so the running graph recomputes everything
//! else. Messages keep their bytes (header stamps and sequence numbers included); only the
//! Zenoh key may be remapped. Every message is sent with `Block` congestion control, so
//! `--rate 0` is as fast as the slowest subscriber allows, with no loss.
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use gait_io::{RecordedMessage, Recording};
use gait_runtime::{BusArgs, Node, Pacer, RawPublisher};
use gait_schemas::v1::StatusLevel;
use zenoh::key_expr::KeyExpr;

/// Options of `gait replay` / `gait-replay`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    /// Recording to replay
    pub file: PathBuf,
    /// Speed factor: 1 = original timing, 2 = twice as fast, 0 = as fast as possible
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again from the beginning when the end is reached (until Ctrl-C)
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Skip this many seconds from the first message
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// Replay only this many seconds
    #[arg(long)]
    pub duration: Option<f64>,
    /// Topics to replay (Zenoh key expressions, e.g. 'gait/*/imu/**') [default: the source IMU streams]
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Replay every topic of the recording
    #[arg(long, conflicts_with = "topics")]
    pub all: bool,
    /// Rewrite key prefixes, FROM=TO (e.g. gait/lb01=gait/lb02)
    #[arg(long, value_parser = parse_remap)]
    pub remap: Vec<(String, String)>,
    /// Put this prefix in front of every key (e.g. replay)
    #[arg(long)]
    pub prefix: Option<String>,
    /// Seconds to wait for a subscriber before publishing (0 = do not wait)
    #[arg(long, default_value_t = 10.0)]
    pub wait_for_subscribers: f64,
    /// Device id of this node's status topic
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    /// Node name (status topic gait/<device>/status/<name>)
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "replay")]
    pub name: String,
    /// Check the options, print what the node reads and writes (JSON) and exit
    #[arg(long, hide = true)]
    pub wiring: bool,
    #[command(flatten)]
    pub bus: BusArgs,
}

fn parse_remap(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(a, b)| (a.to_owned(), b.to_owned()))
        .ok_or_else(|| format!("`{s}` is not FROM=TO"))
}

/// Which messages of a recording are replayed, and under which keys (sans-IO, tested alone).
#[derive(Debug, Clone)]
pub struct Selection {
    patterns: Vec<KeyExpr<'static>>,
    start_ns: u64,
    duration_ns: Option<u64>,
    remap: Vec<(String, String)>,
    prefix: Option<String>,
}

const SOURCE_STREAMS: [&str; 2] = ["gait/*/imu/raw", "gait/*/imu/calibrated"];

impl Selection {
    /// `topics` empty = the source streams present in `available` (raw if any, else calibrated).
    pub fn new(args: &ReplayArgs, available: &[String]) -> anyhow::Result<Selection> {
        let patterns: Vec<String> = if args.all {
            vec!["**".to_owned()]
        } else if !args.topics.is_empty() {
            args.topics.clone()
        } else {
            let source = SOURCE_STREAMS
                .iter()
                .find(|p| available.iter().any(|t| matches(p, t)))
                .with_context(|| {
                    format!(
                        "the recording has no source IMU stream (*/imu/raw or */imu/calibrated); its topics are: {}. Choose with --topics or --all",
                        available.join(", ")
                    )
                })?;
            vec![(*source).to_owned()]
        };
        let patterns = patterns
            .iter()
            .map(|p| {
                KeyExpr::new(p.clone())
                    .map_err(|e| anyhow::anyhow!("--topics `{p}` is not a key expression: {e}"))
            })
            .collect::<anyhow::Result<_>>()?;
        for (name, value) in [
            ("--start", args.start),
            ("--duration", args.duration.unwrap_or(0.0)),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                bail!("{name} must be a non-negative number of seconds, got {value}");
            }
        }
        if !(args.rate.is_finite() && args.rate >= 0.0) {
            bail!(
                "--rate must be >= 0 (0 = as fast as possible), got {}",
                args.rate
            );
        }
        Ok(Selection {
            patterns,
            start_ns: (args.start * 1e9) as u64,
            duration_ns: args.duration.map(|d| (d * 1e9) as u64),
            remap: args.remap.clone(),
            prefix: args.prefix.clone(),
        })
    }

    pub fn wants(&self, topic: &str) -> bool {
        KeyExpr::new(topic).is_ok_and(|k| self.patterns.iter().any(|p| p.includes(&k)))
    }

    /// Messages to replay, in log-time order (file order breaks ties), within --start/--duration
    /// counted from the first message of the recording.
    pub fn pick(&self, mut messages: Vec<RecordedMessage>) -> Vec<RecordedMessage> {
        let first = messages.iter().map(|m| m.log_time).min().unwrap_or(0);
        messages.retain(|m| self.keeps(&m.topic, m.log_time, first));
        messages.sort_by_key(|m| m.log_time);
        messages
    }

    /// Whether a message is replayed, `first` being the recording's first log time.
    pub fn keeps(&self, topic: &str, log_time: u64, first: u64) -> bool {
        let from = first.saturating_add(self.start_ns);
        let until = self.duration_ns.map(|d| from.saturating_add(d));
        log_time >= from && until.is_none_or(|u| log_time < u) && self.wants(topic)
    }

    /// The key a recorded topic is published under.
    pub fn key_for(&self, topic: &str) -> String {
        let mut key = topic.to_owned();
        for (from, to) in &self.remap {
            if let Some(rest) = key.strip_prefix(from.as_str())
                && (rest.is_empty() || rest.starts_with('/'))
            {
                key = format!("{to}{rest}");
                break;
            }
        }
        match &self.prefix {
            Some(prefix) => format!("{}/{key}", prefix.trim_end_matches('/')),
            None => key,
        }
    }
}

fn matches(pattern: &str, topic: &str) -> bool {
    match (KeyExpr::new(pattern), KeyExpr::new(topic)) {
        (Ok(p), Ok(t)) => p.includes(&t),
        _ => false,
    }
}

/// What a replay sent.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayOutcome {
    pub messages: u64,
    pub passes: u64,
}

/// Runs the replay until the end of the recording (or Ctrl-C with `--loop`).
pub async fn run(args: ReplayArgs) -> anyhow::Result<ReplayOutcome> {
    let recording = Recording::open(&args.file)?;
    let summary = recording.summary()?;
    let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    let selection = Selection::new(&args, &topics)?;
    if args.wiring {
        let outputs: Vec<(String, String)> = summary
            .channels
            .values()
            .filter(|c| selection.wants(&c.topic))
            .map(|c| (selection.key_for(&c.topic), c.schema.clone()))
            .collect();
        gait_runtime::print_wiring("replay", &[], &outputs);
        return Ok(ReplayOutcome {
            messages: 0,
            passes: 0,
        });
    }
    // A replay streams its file (memory does not grow with the recording): the summary names
    // the topics and where time starts; the messages come from a reader thread per pass.
    let stats = summary.stats.clone().unwrap_or_default();
    let mut wanted: Vec<(String, String)> = summary
        .channels
        .iter()
        .filter(|(id, c)| {
            selection.wants(&c.topic) && stats.channel_message_counts.get(id).is_none_or(|n| *n > 0)
        })
        .map(|(_, c)| (c.topic.clone(), c.schema.clone()))
        .collect();
    wanted.sort();
    wanted.dedup();
    if wanted.is_empty() || stats.message_count == 0 {
        bail!(
            "nothing to replay: no message of {} matches the topics",
            args.file.display()
        );
    }
    let first = stats.message_start_time;
    // One pass that keeps nothing: a damaged file is refused (with what to do) before anything
    // is published, and so is a time window with nothing in it.
    let mut chosen = 0u64;
    recording
        .visit(|m| {
            chosen += u64::from(selection.keeps(m.topic, m.log_time, first));
            Ok(())
        })
        .with_context(|| format!("reading {}", args.file.display()))?;
    if chosen == 0 {
        bail!(
            "nothing to replay: no message of {} matches the topics and time window",
            args.file.display()
        );
    }

    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut publishers: HashMap<String, RawPublisher> = HashMap::new();
    for (topic, schema) in &wanted {
        let key = selection.key_for(topic);
        let p = node.raw_publisher(&key, schema).await?;
        publishers.insert(topic.clone(), p);
    }
    let status = node.start_status().await?;
    wait_for_subscribers(&publishers, args.wait_for_subscribers).await?;
    node.counters.report(
        StatusLevel::Ok,
        format!("replaying {}", args.file.display()),
    );
    tracing::info!(
        "replaying {} topic(s) from {} at rate {}",
        publishers.len(),
        args.file.display(),
        args.rate
    );

    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    let mut pacer = Pacer::new(args.rate);
    let mut outcome = ReplayOutcome {
        messages: 0,
        passes: 0,
    };
    // Full-speed replays of long files show their progress on a terminal.
    let bar =
        if args.rate == 0.0 && !args.repeat && std::io::IsTerminal::is_terminal(&std::io::stderr())
        {
            indicatif::ProgressBar::new(chosen)
        } else {
            indicatif::ProgressBar::hidden()
        };
    let mut audience = Audience::new(publishers.keys().cloned());
    'passes: loop {
        pacer.restart();
        let (mut messages, reader) = stream(&args.file, &selection, first);
        let mut i = 0u64;
        loop {
            let m = tokio::select! {
                biased;
                _ = &mut shutdown => break 'passes,
                m = messages.recv() => m,
            };
            let Some(m) = m else { break };
            if i.is_multiple_of(4096) {
                bar.set_position(i);
            }
            i += 1;
            tokio::select! {
                biased;
                _ = &mut shutdown => break 'passes,
                _ = pacer.wait(m.log_time) => {}
            }
            if let Some(p) = publishers.get(&m.topic) {
                if audience.due() {
                    for (topic, p) in &publishers {
                        let matched = p.has_subscribers().await?;
                        audience.observe(topic, matched, &node.counters);
                    }
                    node.counters
                        .set("messages_to_no_one", audience.unheard() as f64);
                }
                p.put(m.data).await?;
                audience.sent(&m.topic);
                outcome.messages += 1;
            }
        }
        match reader.join() {
            Ok(Ok(0)) => bail!(
                "nothing to replay: no message of {} matches the topics and time window",
                args.file.display()
            ),
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(e.context(format!("reading {}", args.file.display()))),
            Err(_) => bail!("the reader of {} failed", args.file.display()),
        }
        outcome.passes += 1;
        bar.finish_and_clear();
        if !args.repeat {
            break;
        }
    }
    // What was put may still wait in the transmit queue (at full speed, behind a slow
    // subscriber): closing the session now would drop it. A query goes to the router behind
    // every message put before it, and its answer comes once the router has taken them all.
    flushed(&node.session, &args.device, &args.name).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    drop(status);
    drop(publishers);
    let _ = node.close().await;
    audience.verdict()?;
    Ok(outcome)
}

/// Whether anyone still listens: a stream whose subscribers go away mid-replay (a node
/// stopped, or a link the router closed after a subscriber stalled for a minute) is published
/// into nothing, which Zenoh does not report. Each topic's matching status is looked at every
/// 256 messages or 0.1 s; the messages put while a topic that had a subscriber has none are
/// counted, warned about as it happens and make the replay fail at the end. A topic nobody
/// ever subscribed to (a replay started with `--wait-for-subscribers 0`) is not a loss.
struct Audience {
    topics: HashMap<String, Listeners>,
    next_check: u64,
    last_check: std::time::Instant,
    sent: u64,
}

#[derive(Default)]
struct Listeners {
    ever: bool,
    now: bool,
    /// Messages put while it had none, after it had had one.
    unheard: u64,
}

impl Audience {
    fn new(topics: impl Iterator<Item = String>) -> Audience {
        Audience {
            topics: topics.map(|t| (t, Listeners::default())).collect(),
            next_check: 0,
            last_check: std::time::Instant::now(),
            sent: 0,
        }
    }

    fn due(&mut self) -> bool {
        if self.sent >= self.next_check || self.last_check.elapsed() >= Duration::from_millis(100) {
            self.next_check = self.sent + 256;
            self.last_check = std::time::Instant::now();
            return true;
        }
        false
    }

    fn observe(&mut self, topic: &str, matched: bool, counters: &gait_runtime::Counters) {
        let Some(l) = self.topics.get_mut(topic) else {
            return;
        };
        if l.ever && l.now && !matched {
            tracing::warn!(
                "nothing subscribes to {topic} any more (its subscribers stopped, or their link was closed): what is replayed from here on reaches no one"
            );
            counters.report(
                StatusLevel::Warn,
                format!("nothing subscribes to {topic} any more"),
            );
        } else if l.ever && !l.now && matched {
            tracing::warn!("{topic} has a subscriber again");
        }
        l.ever |= matched;
        l.now = matched;
    }

    fn sent(&mut self, topic: &str) {
        self.sent += 1;
        if let Some(l) = self.topics.get_mut(topic)
            && l.ever
            && !l.now
        {
            l.unheard += 1;
        }
    }

    fn unheard(&self) -> u64 {
        self.topics.values().map(|l| l.unheard).sum()
    }

    fn verdict(&self) -> anyhow::Result<()> {
        let lost: Vec<String> = self
            .topics
            .iter()
            .filter(|(_, l)| l.unheard > 0)
            .map(|(t, l)| format!("{} of {t}", l.unheard))
            .collect();
        if !lost.is_empty() {
            bail!(
                "messages replayed while nothing subscribed (their subscribers had gone away): {}",
                lost.join(", ")
            );
        }
        Ok(())
    }
}

/// Waits until the router has taken every message put before now (the answer to a query sent
/// behind them), at most a minute (a router that does not answer queries).
async fn flushed(session: &zenoh::Session, device: &str, name: &str) {
    let key = gait_schemas::topics::status_key(device, &format!("{name}/flush"));
    let wait = async {
        if let Ok(replies) = session.get(key).timeout(Duration::from_secs(60)).await {
            while replies.recv_async().await.is_ok() {}
        }
    };
    if tokio::time::timeout(Duration::from_secs(61), wait)
        .await
        .is_err()
    {
        tracing::warn!("the router did not say it had taken every message replayed");
    }
}

/// Messages a reader keeps in hand to put them in log-time order (a recording's messages are
/// written in the order they arrived: a few out of order at most).
const ORDER_WINDOW: usize = 8192;

/// A message keyed by log time, then file order.
struct InOrder(u64, u64, RecordedMessage);

impl PartialEq for InOrder {
    fn eq(&self, other: &Self) -> bool {
        (self.0, self.1) == (other.0, other.1)
    }
}
impl Eq for InOrder {}
impl PartialOrd for InOrder {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for InOrder {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.0, self.1).cmp(&(other.0, other.1))
    }
}

/// One pass over the file: the messages [`Selection::keeps`], in log-time order, from a reader
/// thread through a bounded channel (it waits while the replay paces them). The thread returns
/// how many it sent; it stops when the receiver is dropped.
fn stream(
    path: &std::path::Path,
    selection: &Selection,
    first: u64,
) -> (
    tokio::sync::mpsc::Receiver<RecordedMessage>,
    std::thread::JoinHandle<anyhow::Result<u64>>,
) {
    let (tx, rx) = tokio::sync::mpsc::channel(ORDER_WINDOW);
    let (path, selection) = (path.to_owned(), selection.clone());
    let reader = std::thread::spawn(move || -> anyhow::Result<u64> {
        let recording = Recording::open(&path)?;
        let mut window = std::collections::BinaryHeap::new();
        let (mut index, mut sent) = (0u64, 0u64);
        let mut send = |m: RecordedMessage| {
            sent += 1;
            tx.blocking_send(m)
                .map_err(|_| anyhow::anyhow!("the replay stopped"))
        };
        recording.visit(|m| {
            if !selection.keeps(m.topic, m.log_time, first) {
                return Ok(());
            }
            let owned = RecordedMessage {
                topic: m.topic.to_owned(),
                schema_name: m.schema.to_owned(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.to_vec(),
            };
            window.push(std::cmp::Reverse(InOrder(m.log_time, index, owned)));
            index += 1;
            if window.len() > ORDER_WINDOW
                && let Some(std::cmp::Reverse(InOrder(_, _, next))) = window.pop()
            {
                send(next)?;
            }
            Ok(())
        })?;
        while let Some(std::cmp::Reverse(InOrder(_, _, next))) = window.pop() {
            send(next)?;
        }
        Ok(sent)
    });
    (rx, reader)
}

async fn wait_for_subscribers(
    publishers: &HashMap<String, RawPublisher>,
    seconds: f64,
) -> anyhow::Result<()> {
    if seconds <= 0.0 {
        return Ok(());
    }
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(seconds);
    for (topic, p) in publishers {
        while !p.has_subscribers().await? {
            if tokio::time::Instant::now() >= deadline {
                tracing::warn!("no subscriber for {topic} after {seconds} s; replaying anyway");
                return Ok(());
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: ReplayArgs,
    }

    fn args(extra: &[&str]) -> ReplayArgs {
        let mut argv = vec!["replay", "x.mcap"];
        argv.extend_from_slice(extra);
        Cli::parse_from(argv).args
    }

    fn msg(topic: &str, t: u64) -> RecordedMessage {
        RecordedMessage {
            topic: topic.into(),
            schema_name: "gait.v1.ImuRaw".into(),
            sequence: 0,
            log_time: t,
            publish_time: t,
            data: vec![],
        }
    }

    /// Messages put while a topic that had subscribers has none are counted and fail the
    /// replay; a topic nobody ever subscribed to is no loss.
    #[test]
    fn messages_to_no_one_are_counted() {
        let counters = gait_runtime::Counters::default();
        let mut a = Audience::new(["a".to_owned(), "b".to_owned()].into_iter());
        let put = |a: &mut Audience, topic: &str, matched: bool, n: usize| {
            a.observe(topic, matched, &counters);
            for _ in 0..n {
                a.sent(topic);
            }
        };
        put(&mut a, "b", false, 5); // never had one
        put(&mut a, "a", true, 10);
        put(&mut a, "a", false, 7); // gone
        put(&mut a, "a", true, 3); // back
        assert_eq!(a.unheard(), 7);
        let e = a.verdict().unwrap_err().to_string();
        assert!(e.ends_with(": 7 of a"), "{e}");
        let mut fine = Audience::new(["a".to_owned()].into_iter());
        put(&mut fine, "a", true, 10);
        assert!(fine.verdict().is_ok());
    }

    #[test]
    fn default_is_the_raw_stream_else_calibrated() {
        let topics = vec!["gait/lb01/imu/raw".into(), "gait/lb01/orientation".into()];
        let s = Selection::new(&args(&[]), &topics).unwrap();
        assert!(s.wants("gait/lb01/imu/raw"));
        assert!(!s.wants("gait/lb01/orientation"));
        let imported = vec!["gait/lb01/imu/calibrated".into()];
        let s = Selection::new(&args(&[]), &imported).unwrap();
        assert!(s.wants("gait/lb01/imu/calibrated"));
        let err = Selection::new(&args(&[]), &["gait/lb01/status/x".into()]).unwrap_err();
        assert!(err.to_string().contains("--topics or --all"), "{err}");
    }

    #[test]
    fn window_and_order() {
        let s = Selection::new(&args(&["--all", "--start", "1", "--duration", "2"]), &[]).unwrap();
        let picked = s.pick(vec![
            msg("a", 3_400_000_000),
            msg("a", 500_000_000),
            msg("a", 1_400_000_000),
            msg("b", 1_600_000_000),
            msg("a", 3_600_000_000),
        ]);
        let times: Vec<u64> = picked.iter().map(|m| m.log_time).collect();
        assert_eq!(times, vec![1_600_000_000, 3_400_000_000]);
    }

    #[test]
    fn remap_and_prefix() {
        let s = Selection::new(
            &args(&[
                "--all",
                "--remap",
                "gait/lb01=gait/lb02",
                "--prefix",
                "replay",
            ]),
            &[],
        )
        .unwrap();
        assert_eq!(s.key_for("gait/lb01/imu/raw"), "replay/gait/lb02/imu/raw");
        assert_eq!(s.key_for("gait/lb011/imu/raw"), "replay/gait/lb011/imu/raw");
    }

    #[test]
    fn bad_options_are_refused() {
        assert!(Selection::new(&args(&["--all", "--rate=-1"]), &[]).is_err());
        assert!(Selection::new(&args(&["--all", "--start", "NaN"]), &[]).is_err());
        assert!(Selection::new(&args(&["--topics", "a//b"]), &[]).is_err());
    }
}
