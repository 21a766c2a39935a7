//! The session catalogue. The recordings stay the truth: `gait sessions DIR` brings an SQLite
//! index (`DIR/.gait-catalogue.sqlite`) up to date with the files — new or changed files are
//! read again (session metadata, time span, what was measured), vanished ones dropped — and then
//! lists and filters from it. Deleting the database loses nothing.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rusqlite::{Connection, params};

pub const DATABASE: &str = ".gait-catalogue.sqlite";

/// The index's layout (SQLite's user_version): 2 has a row per unit of a file, 3 the
/// messages each session lacks.
const LAYOUT: i64 = 3;

#[derive(clap::Args, Debug, Clone)]
pub struct SessionsArgs {
    /// Folder of recordings (searched recursively)
    #[arg(default_value = "recordings")]
    pub dir: PathBuf,
    /// Only this subject code
    #[arg(long)]
    pub subject: Option<String>,
    /// Only this protocol (e.g. 10MWT)
    #[arg(long)]
    pub protocol: Option<String>,
    /// Only this device
    #[arg(long)]
    pub device: Option<String>,
    /// Sessions that started on or after this day (YYYY-MM-DD, UTC)
    #[arg(long)]
    pub since: Option<String>,
    /// Sessions that started before the end of this day (YYYY-MM-DD, UTC)
    #[arg(long)]
    pub until: Option<String>,
    /// Print JSON instead of a table
    #[arg(long)]
    pub json: bool,
    /// The index file [default: DIR/.gait-catalogue.sqlite]
    #[arg(long)]
    pub database: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Session {
    pub file: String,
    pub start_time: String,
    pub duration_s: f64,
    pub device: String,
    pub subject: String,
    pub protocol: String,
    pub notes: String,
    pub leg_length_m: Option<f64>,
    pub session_id: String,
    pub messages: u64,
    pub steps: u64,
    pub bouts: u64,
    /// Units whose IMU streams the file holds: a lab's one recording of several patients' units
    /// is one session per unit (`device` is the unit, the counts are its own).
    pub units_in_file: u64,
    /// Messages of the session's streams that their publishers numbered but the file lacks
    /// (lost on the way to the recorder, or with a damaged chunk that `gait recover` passed
    /// over): from the recorder's `completeness` metadata, or the `recovery` of a recovered file.
    pub missing_messages: u64,
}

fn open(path: &Path) -> anyhow::Result<Connection> {
    let db = Connection::open(path).with_context(|| {
        format!(
            "cannot open the catalogue {} (a read-only folder? give --database FILE)",
            path.display()
        )
    })?;
    // An index of an older layout is rebuilt: the recordings stay the truth.
    let version: i64 = db
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap_or(0);
    let layout = if version == LAYOUT {
        String::new()
    } else {
        format!("DROP TABLE IF EXISTS recordings; PRAGMA user_version = {LAYOUT};")
    };
    db.execute_batch(&format!(
        "{layout}
        CREATE TABLE IF NOT EXISTS recordings (
            file TEXT NOT NULL, size INTEGER NOT NULL, mtime_ns INTEGER NOT NULL,
            start_time TEXT NOT NULL, duration_s REAL NOT NULL, device TEXT NOT NULL,
            subject TEXT NOT NULL, protocol TEXT NOT NULL, notes TEXT NOT NULL, leg_length_m REAL,
            session_id TEXT NOT NULL, messages INTEGER NOT NULL, steps INTEGER NOT NULL,
            bouts INTEGER NOT NULL, units_in_file INTEGER NOT NULL, missing_messages INTEGER NOT NULL,
            PRIMARY KEY (file, device));",
    ))
    .with_context(|| {
        format!(
            "{} is not a gait catalogue (delete it: it is rebuilt from the recordings)",
            path.display()
        )
    })?;
    Ok(db)
}

fn recordings(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in
            std::fs::read_dir(&d).with_context(|| format!("cannot read {}", d.display()))?
        {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "mcap") {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The unit of a topic `gait/<unit>/…` that carries an IMU stream.
fn imu_unit(topic: &str) -> Option<&str> {
    let rest = topic.strip_prefix("gait/")?;
    let (unit, stream) = rest.split_once('/')?;
    matches!(stream, "imu/raw" | "imu/calibrated").then_some(unit)
}

/// What the catalogue keeps of one recording: a session per unit whose IMU stream it holds
/// (one, or the file's own if it holds none).
pub fn read_sessions(path: &Path, file: &str) -> anyhow::Result<Vec<Session>> {
    let rec = gait_io::Recording::open(path)?;
    let summary = rec.verify()?;
    let units: std::collections::BTreeSet<String> = summary
        .channels
        .values()
        .filter_map(|c| imu_unit(&c.topic).map(str::to_owned))
        .collect();
    let meta = rec.metadata()?;
    if units.len() < 2 {
        // The file's counts, under the session's device (else its one unit's), with that unit's
        // own metadata if the recorder was given any.
        let device = meta
            .get("session")
            .and_then(|s| s.get("device_id"))
            .filter(|d| !d.is_empty())
            .cloned()
            .or_else(|| units.into_iter().next())
            .unwrap_or_default();
        return Ok(vec![read_session(
            &meta,
            &summary,
            file,
            Some(&device),
            false,
        )?]);
    }
    units
        .iter()
        .map(|unit| {
            let mut s = read_session(&meta, &summary, file, Some(unit), true)?;
            s.units_in_file = units.len() as u64;
            Ok(s)
        })
        .collect()
}

/// One session of a recording: the whole file's, or `unit`'s (its device and its own metadata,
/// `session/UNIT`, over the file's; its streams' counts only if `unit_counts`).
fn read_session(
    meta: &BTreeMap<String, BTreeMap<String, String>>,
    summary: &gait_io::scan::Summary,
    file: &str,
    unit: Option<&str>,
    unit_counts: bool,
) -> anyhow::Result<Session> {
    let session = gait_io::unit_session(meta, unit);
    let stats = summary.stats.clone().unwrap_or_default();
    let prefix = unit.filter(|_| unit_counts).map(|u| format!("gait/{u}/"));
    let count = |suffix: &str| -> u64 {
        summary
            .channels
            .iter()
            .filter(|(_, c)| {
                c.topic.ends_with(suffix)
                    && prefix.as_deref().is_none_or(|p| c.topic.starts_with(p))
            })
            .map(|(id, _)| stats.channel_message_counts.get(id).copied().unwrap_or(0))
            .sum()
    };
    let start = session.get("start_time").cloned().unwrap_or_else(|| {
        chrono::DateTime::from_timestamp_nanos(stats.message_start_time as i64).to_rfc3339()
    });
    Ok(Session {
        file: file.to_owned(),
        start_time: start,
        duration_s: stats
            .message_end_time
            .saturating_sub(stats.message_start_time) as f64
            * 1e-9,
        device: unit.map_or_else(
            || session.get("device_id").cloned().unwrap_or_default(),
            str::to_owned,
        ),
        subject: session.get("subject").cloned().unwrap_or_default(),
        protocol: session.get("protocol").cloned().unwrap_or_default(),
        notes: session.get("notes").cloned().unwrap_or_default(),
        leg_length_m: session.get("leg_length_m").and_then(|v| v.parse().ok()),
        session_id: session.get("session_id").cloned().unwrap_or_default(),
        messages: if prefix.is_some() {
            count("")
        } else {
            stats.message_count
        },
        steps: count("/steps"),
        bouts: count("/bouts"),
        units_in_file: 1,
        missing_messages: missing_messages(meta, prefix.as_deref()),
    })
}

/// What the file's metadata says is missing from it (of `prefix`'s topics, or all): a
/// recovered file's `recovery` counts every gap of what it holds, else the recorder's
/// `completeness` what it saw on the way.
fn missing_messages(
    meta: &BTreeMap<String, BTreeMap<String, String>>,
    prefix: Option<&str>,
) -> u64 {
    let Some(m) = meta.get("recovery").or_else(|| meta.get("completeness")) else {
        return 0;
    };
    m.iter()
        .filter_map(|(k, v)| Some((k.strip_prefix("missing/")?, v)))
        .filter(|(topic, _)| prefix.is_none_or(|p| topic.starts_with(p)))
        .filter_map(|(_, v)| v.parse::<u64>().ok())
        .sum()
}

/// Brings the index of `dir` up to date; returns (read again, dropped, unreadable files).
pub fn refresh(dir: &Path, database: &Path) -> anyhow::Result<(usize, usize, Vec<String>)> {
    let mut db = open(database)?;
    let tx = db.transaction()?;
    let files = recordings(dir)?;
    let mut seen = std::collections::BTreeSet::new();
    let (mut read, mut unreadable) = (0, Vec::new());
    for path in &files {
        let file = path
            .strip_prefix(dir)
            .unwrap_or(path)
            .to_string_lossy()
            .into_owned();
        let meta = std::fs::metadata(path)?;
        let size = meta.len() as i64;
        let mtime = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos() as i64);
        seen.insert(file.clone());
        let unchanged: bool = tx
            .query_row(
                "SELECT size = ?2 AND mtime_ns = ?3 FROM recordings WHERE file = ?1",
                params![file, size, mtime],
                |r| r.get(0),
            )
            .unwrap_or(false);
        if unchanged {
            continue;
        }
        match read_sessions(path, &file) {
            Ok(sessions) => {
                tx.execute("DELETE FROM recordings WHERE file = ?1", params![file])?;
                for s in sessions {
                    tx.execute(
                        "INSERT INTO recordings VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)",
                        params![s.file, size, mtime, s.start_time, s.duration_s, s.device, s.subject, s.protocol, s.notes,
                            s.leg_length_m, s.session_id, s.messages as i64, s.steps as i64, s.bouts as i64,
                            s.units_in_file as i64, s.missing_messages as i64],
                    )?;
                }
                read += 1;
            }
            Err(e) => {
                tx.execute("DELETE FROM recordings WHERE file = ?1", params![file])?;
                unreadable.push(format!("{file}: {e}"));
            }
        }
    }
    let known: Vec<String> = {
        let mut st = tx.prepare("SELECT DISTINCT file FROM recordings")?;
        st.query_map([], |r| r.get(0))?.collect::<Result<_, _>>()?
    };
    let mut dropped = 0;
    for f in known.iter().filter(|f| !seen.contains(*f)) {
        tx.execute("DELETE FROM recordings WHERE file = ?1", params![f])?;
        dropped += 1;
    }
    tx.commit()?;
    Ok((read, dropped, unreadable))
}

fn day(s: &str, flag: &str) -> anyhow::Result<String> {
    match chrono::NaiveDate::parse_from_str(s, "%Y-%m-%d") {
        Ok(d) => Ok(d.format("%Y-%m-%d").to_string()),
        Err(_) => bail!("{flag} {s}: give a day as YYYY-MM-DD"),
    }
}

/// The sessions matching the filters, oldest first.
pub fn query(args: &SessionsArgs) -> anyhow::Result<Vec<Session>> {
    let db = open(&database(args))?;
    let since = args
        .since
        .as_deref()
        .map(|s| day(s, "--since"))
        .transpose()?;
    let until = args
        .until
        .as_deref()
        .map(|s| day(s, "--until"))
        .transpose()?;
    let mut st = db.prepare(
        "SELECT file, start_time, duration_s, device, subject, protocol, notes, leg_length_m, session_id, messages, steps, bouts, units_in_file, missing_messages
         FROM recordings
         WHERE (?1 IS NULL OR subject = ?1) AND (?2 IS NULL OR protocol = ?2) AND (?3 IS NULL OR device = ?3)
           AND (?4 IS NULL OR substr(start_time, 1, 10) >= ?4) AND (?5 IS NULL OR substr(start_time, 1, 10) <= ?5)
         ORDER BY start_time, file, device",
    )?;
    let rows = st.query_map(
        params![args.subject, args.protocol, args.device, since, until],
        |r| {
            Ok(Session {
                file: r.get(0)?,
                start_time: r.get(1)?,
                duration_s: r.get(2)?,
                device: r.get(3)?,
                subject: r.get(4)?,
                protocol: r.get(5)?,
                notes: r.get(6)?,
                leg_length_m: r.get(7)?,
                session_id: r.get(8)?,
                messages: r.get::<_, i64>(9)? as u64,
                steps: r.get::<_, i64>(10)? as u64,
                bouts: r.get::<_, i64>(11)? as u64,
                units_in_file: r.get::<_, i64>(12)? as u64,
                missing_messages: r.get::<_, i64>(13)? as u64,
            })
        },
    )?;
    Ok(rows.collect::<Result<_, _>>()?)
}

fn database(args: &SessionsArgs) -> PathBuf {
    args.database
        .clone()
        .unwrap_or_else(|| args.dir.join(DATABASE))
}

/// What `gait sessions` prints: the table (or JSON) on standard output, and a warning per file
/// it could not catalogue on standard error (also with `--json`).
#[derive(Debug, Clone)]
pub struct Listing {
    pub table: String,
    pub warnings: Vec<String>,
}

pub fn run(args: &SessionsArgs) -> anyhow::Result<Listing> {
    if !args.dir.is_dir() {
        bail!("{} is not a folder of recordings", args.dir.display());
    }
    let (read, dropped, unreadable) = refresh(&args.dir, &database(args))?;
    let sessions = query(args)?;
    let warnings = unreadable
        .iter()
        .map(|u| format!("warning: not catalogued: {u}"))
        .collect();
    if args.json {
        return Ok(Listing {
            table: serde_json::to_string_pretty(&sessions)? + "\n",
            warnings,
        });
    }
    let mut s = format!(
        "{:<26} {:>8} {:<8} {:<10} {:<12} {:>6} {:>5} {:>7}  {}\n",
        "start (UTC)",
        "minutes",
        "device",
        "subject",
        "protocol",
        "steps",
        "bouts",
        "missing",
        "file"
    );
    for x in &sessions {
        s.push_str(&format!(
            "{:<26} {:>8.1} {:<8} {:<10} {:<12} {:>6} {:>5} {:>7}  {}\n",
            x.start_time.chars().take(25).collect::<String>(),
            x.duration_s / 60.0,
            x.device,
            x.subject,
            x.protocol,
            x.steps,
            x.bouts,
            x.missing_messages,
            x.file
        ));
    }
    let incomplete = sessions.iter().filter(|x| x.missing_messages > 0).count();
    if incomplete > 0 {
        s.push_str(&format!(
            "{incomplete} session(s) lack messages their publishers numbered (`missing`): see `gait info FILE`\n"
        ));
    }
    s.push_str(&format!(
        "{} session(s); catalogue updated: {read} read, {dropped} dropped\n",
        sessions.len()
    ));
    Ok(Listing { table: s, warnings })
}
