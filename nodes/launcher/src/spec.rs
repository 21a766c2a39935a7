//! The launch file (YAML): which nodes to start, with which parameters and restart policy.
//!
//! ```yaml
//! name: replay-demo
//! device: lb01                       # default device id of every node (GAIT_DEVICE)
//! router:
//!   listen: [tcp/127.0.0.1:7447]     # the embedded Zenoh router; loopback unless you say otherwise
//! nodes:                             # started in this order, stopped in reverse order
//!   - id: recorder
//!     bin: gait-recorder             # next to `gait`, or on PATH, or a path
//!     params: { output: recordings } # --output recordings
//!   - id: replay
//!     bin: gait-replay
//!     args: [recordings/lab-walk.mcap]
//!     on_exit: shutdown              # when it finishes, stop the whole graph
//! ```
//!
//! A node may log in with a Zenoh config of its own (`zenoh_config: FILE`) instead of the
//! router's: launch/lab.yaml gives its recorder the one login that reads every stream.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    pub name: String,
    #[serde(default = "default_device")]
    pub device: String,
    #[serde(default)]
    pub router: RouterSpec,
    pub nodes: Vec<NodeSpec>,
}

fn default_device() -> String {
    "lb01".to_owned()
}

#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RouterSpec {
    /// Endpoints the embedded router listens on (default tcp/127.0.0.1:7447).
    #[serde(default)]
    pub listen: Vec<String>,
    /// A Zenoh JSON5 config for the router (TLS, access control, ...).
    #[serde(default)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    #[default]
    Never,
    OnFailure,
    Always,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OnExit {
    /// A node that finishes successfully just ends (the others go on).
    #[default]
    Ignore,
    /// A node that finishes successfully ends the whole launch (e.g. a replay).
    Shutdown,
}

/// A YAML scalar or list given as a parameter.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ParamValue {
    Bool(bool),
    Number(serde_yaml_ng::Number),
    Text(String),
    List(Vec<ParamValue>),
}

impl ParamValue {
    fn text(&self) -> String {
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Number(n) => n.to_string(),
            ParamValue::Text(t) => t.clone(),
            ParamValue::List(items) => items
                .iter()
                .map(ParamValue::text)
                .collect::<Vec<_>>()
                .join(","),
        }
    }
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub id: String,
    pub bin: String,
    /// Arguments before the parameters (e.g. a subcommand or an input file).
    #[serde(default)]
    pub args: Vec<String>,
    /// `key: value` becomes `--key value`; `key: true` becomes `--key`; `key: false` is left out.
    #[serde(default)]
    pub params: BTreeMap<String, ParamValue>,
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    #[serde(default)]
    pub restart: Restart,
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Seconds between a node's exit and its restart (default 0.2).
    #[serde(default = "default_restart_delay")]
    pub restart_delay_s: f64,
    #[serde(default)]
    pub on_exit: OnExit,
    /// Wait for the node's first status message before starting the next node.
    #[serde(default = "default_true")]
    pub wait_ready: bool,
    #[serde(default = "default_ready_timeout")]
    pub ready_timeout_s: f64,
    /// Device id of this node, if not the launch file's.
    #[serde(default)]
    pub device: Option<String>,
    /// The streams the node reads (`orientation`, `imu/raw`, ...), under its device. A node of
    /// ours says its own (`--wiring`); declare them for the others (a replay, a bridge).
    #[serde(default)]
    pub inputs: Option<Vec<String>>,
    /// The streams the node writes, under its device.
    #[serde(default)]
    pub outputs: Option<Vec<String>>,
    /// A Zenoh config of the node's own instead of the router's (relative to where you launch
    /// from): in a secured lab its own user and password, so that the router's access control
    /// tells it from the rest of the graph (launch/zenoh/lab.json5 lets only the recorder read
    /// everything).
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
}

fn default_max_restarts() -> u32 {
    5
}
/// Short, so that a killed node costs under a second of its stream (release build, kill -9 of the
/// orientation filter in a live graph: its orientation was missing 1.26 s with a 1-s delay, 0.46 s
/// with this); `max_restarts` bounds a node that keeps failing.
fn default_restart_delay() -> f64 {
    0.2
}
fn default_true() -> bool {
    true
}
fn default_ready_timeout() -> f64 {
    15.0
}

/// Variables the launcher sets for its nodes; a launch file may not override them.
pub const RESERVED_ENV: &[&str] = &[
    "GAIT_ZENOH_CONNECT",
    "GAIT_ZENOH_LISTEN",
    "GAIT_ZENOH_CONFIG",
    "GAIT_NODE_NAME",
    "GAIT_LAUNCH_FILE",
];

impl NodeSpec {
    /// The command-line arguments of the node.
    pub fn command_args(&self) -> Vec<String> {
        let mut out = self.args.clone();
        for (key, value) in &self.params {
            match value {
                ParamValue::Bool(true) => out.push(format!("--{key}")),
                ParamValue::Bool(false) => {}
                other => {
                    out.push(format!("--{key}"));
                    out.push(other.text());
                }
            }
        }
        out
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// Reads and validates a launch file: syntax, unknown keys, duplicate ids, device ids,
/// reserved variables and executables that cannot be found.
pub fn load(path: &Path) -> Result<LaunchFile, SpecError> {
    let text = std::fs::read_to_string(path).map_err(|source| SpecError::Read {
        path: path.to_owned(),
        source,
    })?;
    parse(&text).map_err(|message| SpecError::Invalid {
        path: path.to_owned(),
        message,
    })
}

/// Parses and checks a launch file's text (everything but the executables).
pub fn parse(text: &str) -> Result<LaunchFile, String> {
    let launch: LaunchFile = serde_yaml_ng::from_str(text).map_err(|e| e.to_string())?;
    let mut problems = Vec::new();
    if launch.nodes.is_empty() {
        problems.push("`nodes` is empty: nothing to launch".to_owned());
    }
    let mut seen = std::collections::HashSet::new();
    for node in &launch.nodes {
        if !seen.insert(node.id.as_str()) {
            problems.push(format!("node id `{}` is used twice", node.id));
        }
        if node.id.is_empty()
            || !node
                .id
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        {
            problems.push(format!(
                "node id `{}`: use letters, digits, '-' or '_' (it becomes part of a key expression)",
                node.id
            ));
        }
        for key in node.env.keys() {
            if RESERVED_ENV.contains(&key.as_str()) {
                problems.push(format!(
                    "node `{}`: env `{key}` is set by the launcher and cannot be overridden",
                    node.id
                ));
            }
        }
        if !(node.restart_delay_s.is_finite() && node.restart_delay_s >= 0.0) {
            problems.push(format!("node `{}`: restart_delay_s must be >= 0", node.id));
        }
        if !(node.ready_timeout_s.is_finite() && node.ready_timeout_s > 0.0) {
            problems.push(format!("node `{}`: ready_timeout_s must be > 0", node.id));
        }
        let device = node.device.as_deref().unwrap_or(&launch.device);
        if let Err(e) = gait_runtime::keys::check_device_id(device) {
            problems.push(format!("node `{}`: {e}", node.id));
        }
        let known: Vec<&str> = gait_schemas::topics::all()
            .into_iter()
            .map(|(s, _)| s)
            .collect();
        for stream in node.inputs.iter().chain(&node.outputs).flatten() {
            if !known.contains(&stream.as_str()) {
                problems.push(format!(
                    "node `{}`: `{stream}` is not a stream of the graph (one of {})",
                    node.id,
                    known.join(", ")
                ));
            }
        }
    }
    if let Err(e) = gait_runtime::keys::check_device_id(&launch.device) {
        problems.push(format!("device: {e}"));
    }
    if problems.is_empty() {
        Ok(launch)
    } else {
        Err(problems.join("\n  "))
    }
}

/// Where the executable `bin` is: a path as given, else next to the running executable
/// (where cargo puts all the workspace's binaries), else on PATH.
pub fn resolve_bin(bin: &str) -> Option<PathBuf> {
    if bin.contains('/') {
        let path = PathBuf::from(bin);
        return path.is_file().then_some(path);
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|dir| dir.join(bin)));
    if let Some(path) = beside.filter(|p| p.is_file()) {
        return Some(path);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(bin))
            .find(|p| p.is_file())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name: t
nodes:
  - id: recorder
    bin: gait-recorder
    params: { output: recordings, overwrite: true, quiet: false, topics: [a, b], flush-interval-ms: 200 }
  - id: replay
    bin: gait-replay
    args: [x.mcap]
    restart: on-failure
    on_exit: shutdown
"#;

    #[test]
    fn parses_and_builds_arguments() {
        let l = parse(GOOD).unwrap();
        assert_eq!(l.device, "lb01");
        assert_eq!(l.nodes[1].restart, Restart::OnFailure);
        assert_eq!(l.nodes[1].on_exit, OnExit::Shutdown);
        assert_eq!(
            l.nodes[0].command_args(),
            vec![
                "--flush-interval-ms",
                "200",
                "--output",
                "recordings",
                "--overwrite",
                "--topics",
                "a,b"
            ]
        );
        assert_eq!(l.nodes[1].command_args(), vec!["x.mcap"]);
    }

    #[test]
    fn unknown_key_names_its_place() {
        let err = parse("name: t\nnodes:\n  - id: a\n    binary: x\n").unwrap_err();
        assert!(err.contains("unknown field `binary`"), "{err}");
        assert!(err.contains("line 4"), "{err}");
    }

    #[test]
    fn semantic_errors_are_all_listed() {
        let text = "name: t\ndevice: Bad Name\nnodes:\n  - id: a\n    bin: x\n  - id: a\n    bin: y\n    env: { GAIT_NODE_NAME: z }\n";
        let err = parse(text).unwrap_err();
        assert!(err.contains("used twice"), "{err}");
        assert!(err.contains("cannot be overridden"), "{err}");
        assert!(err.contains("device"), "{err}");
        assert!(parse("name: t\nnodes: []\n").unwrap_err().contains("empty"));
        assert!(
            parse("name: t\nnodes:\n  - id: a\n    bin: x\n    restart: sometimes\n")
                .unwrap_err()
                .contains("unknown variant")
        );
    }

    #[test]
    fn declared_streams_must_exist() {
        let text =
            "name: t\nnodes:\n  - id: a\n    bin: x\n    outputs: [imu/calibrated, orientations]\n";
        let err = parse(text).unwrap_err();
        assert!(err.contains("`orientations` is not a stream"), "{err}");
        assert!(!err.contains("`imu/calibrated`"), "{err}");
    }

    #[test]
    fn finds_executables_on_path() {
        assert!(resolve_bin("sh").is_some());
        assert!(resolve_bin("no-such-binary-here").is_none());
        assert!(resolve_bin("./no/such/path").is_none());
    }
}
