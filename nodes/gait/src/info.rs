//! `gait info`: a recording's topics, schemas, counts, time span and metadata, checked by
//! decoding every message with the schema embedded in the file (as Foxglove would).
use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use gait_io::Recording;
use gait_runtime::SequenceTracker;
use prost_reflect::{DescriptorPool, DynamicMessage};

#[derive(clap::Args)]
pub struct InfoArgs {
    /// Recording (.mcap)
    pub file: PathBuf,
    /// Print as JSON
    #[arg(long)]
    pub json: bool,
}

#[derive(Default, serde::Serialize)]
struct TopicInfo {
    schema: String,
    messages: u64,
    undecodable: u64,
    first_log_time_ns: u64,
    last_log_time_ns: u64,
    /// The publisher's number of the first message recorded: > 0 when the stream began before
    /// the recording (or the recording is a part of one).
    first_sequence: u32,
    /// Messages the publisher numbered that are not in the file, and in how many places: lost
    /// on the way to the recorder.
    missing_messages: u64,
    gaps: u64,
    /// Times the numbering started again: the publisher restarted (or a replay looped).
    publisher_restarts: u64,
    #[serde(skip)]
    numbering: SequenceTracker,
}

pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    let recording = Recording::open(&args.file)?;
    let summary = recording.summary()?;
    let mut pools: BTreeMap<String, DescriptorPool> = BTreeMap::new();
    for schema in summary.schemas.values() {
        let pool = DescriptorPool::decode(schema.data.as_ref())
            .with_context(|| format!("schema {} embedded in the file is invalid", schema.name))?;
        pools.insert(schema.name.clone(), pool);
    }
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    recording.visit(|m| {
        // The topic's name is allocated once, at its first message.
        if !topics.contains_key(m.topic) {
            topics.insert(m.topic.to_owned(), TopicInfo::default());
        }
        let Some(info) = topics.get_mut(m.topic) else {
            anyhow::bail!(
                "{}: topic {} vanished from the index",
                args.file.display(),
                m.topic
            );
        };
        if info.messages == 0 {
            m.schema.clone_into(&mut info.schema);
            info.first_log_time_ns = m.log_time;
            info.first_sequence = m.sequence;
        }
        // Streams without numbers (Foxglove's schemas: always 0) show neither gaps nor restarts.
        let tracker = &mut info.numbering;
        tracker.observe(m.topic, u64::from(m.sequence));
        (info.missing_messages, info.gaps, info.publisher_restarts) =
            (tracker.missing, tracker.gaps, tracker.resets);
        info.messages += 1;
        info.last_log_time_ns = m.log_time;
        let decodes = pools
            .get(m.schema)
            .and_then(|p| p.get_message_by_name(m.schema))
            .is_some_and(|d| DynamicMessage::decode(d, m.data).is_ok());
        if !decodes {
            info.undecodable += 1;
        }
        Ok(())
    })?;
    let metadata = recording.metadata()?;
    if args.json {
        let out = serde_json::json!({ "file": args.file, "topics": topics, "metadata": metadata });
        return gait_io::print(&format!("{}\n", serde_json::to_string_pretty(&out)?));
    }
    let total: u64 = topics.values().map(|t| t.messages).sum();
    use std::fmt::Write;
    let mut text = format!("{}: {total} messages\n", args.file.display());
    for (topic, t) in &topics {
        let span = (t.last_log_time_ns.saturating_sub(t.first_log_time_ns)) as f64 * 1e-9;
        writeln!(
            text,
            "  {topic:<40} {:<26} {:>9} msgs  {span:>9.2} s{}",
            t.schema,
            t.messages,
            if t.undecodable > 0 {
                format!("  {} UNDECODABLE", t.undecodable)
            } else {
                String::new()
            }
        )?;
        if t.missing_messages > 0 {
            writeln!(
                text,
                "    {} messages MISSING in {} gaps (numbered by the publisher, lost before the recorder)",
                t.missing_messages, t.gaps
            )?;
        }
        if t.publisher_restarts > 0 {
            writeln!(
                text,
                "    the publisher's numbering started again {} times (it restarted, or a replay looped)",
                t.publisher_restarts
            )?;
        }
    }
    let missing: u64 = topics.values().map(|t| t.missing_messages).sum();
    if missing > 0 {
        writeln!(
            text,
            "  incomplete: {missing} messages of the streams recorded are not in the file"
        )?;
    }
    for (name, values) in &metadata {
        writeln!(text, "  metadata `{name}`:")?;
        for (k, v) in values {
            let v = if v.len() > 60 {
                format!(
                    "{}… ({} bytes)",
                    &v[..v.char_indices().nth(60).map_or(v.len(), |c| c.0)],
                    v.len()
                )
            } else {
                v.clone()
            };
            writeln!(text, "    {k} = {v}")?;
        }
    }
    // Undecodable messages fail the command whether or not anyone still reads its output.
    let printed = gait_io::print(&text);
    if topics.values().any(|t| t.undecodable > 0) {
        anyhow::bail!("some messages do not decode with the schema embedded in the file");
    }
    printed
}
