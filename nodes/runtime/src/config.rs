//! Zenoh configuration. Default: everything on this machine, no multicast, nothing listening on
//! a network interface. The launcher embeds a router on `tcp/127.0.0.1:7447`; nodes are its
//! clients and wait for it. Several machines: `--connect`/`--listen` or a Zenoh config file.
use std::path::PathBuf;

use crate::BusError;

pub const DEFAULT_ROUTER_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// How long a message blocked by a slow subscriber waits before Zenoh gives up on the link (µs).
pub const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 60_000_000;

/// Zenoh options shared by every node and tool.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct BusArgs {
    /// Zenoh endpoint(s) to connect to, e.g. tcp/192.168.1.20:7447 [default: tcp/127.0.0.1:7447]
    #[arg(
        long = "connect",
        env = "GAIT_ZENOH_CONNECT",
        value_delimiter = ',',
        global = true
    )]
    pub connect: Vec<String>,
    /// Endpoint(s) to listen on (the launcher's router; a node only listens when told to)
    #[arg(
        long = "listen",
        env = "GAIT_ZENOH_LISTEN",
        value_delimiter = ',',
        global = true
    )]
    pub listen: Vec<String>,
    /// A Zenoh JSON5 config file; --connect/--listen still override its endpoints
    #[arg(long = "zenoh-config", env = "GAIT_ZENOH_CONFIG", global = true)]
    pub zenoh_config: Option<PathBuf>,
}

impl BusArgs {
    pub fn connect_endpoints(&self) -> Vec<String> {
        if self.connect.is_empty() && self.zenoh_config.is_none() {
            vec![DEFAULT_ROUTER_ENDPOINT.to_owned()]
        } else {
            self.connect.clone()
        }
    }

    pub fn listen_endpoints(&self) -> Vec<String> {
        if self.listen.is_empty() && self.zenoh_config.is_none() {
            vec![DEFAULT_ROUTER_ENDPOINT.to_owned()]
        } else {
            self.listen.clone()
        }
    }
}

/// What the session is: the launcher's embedded router, or a node (client).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Router,
    Client,
}

fn set(config: &mut zenoh::Config, key: &str, json5: &str) -> Result<(), BusError> {
    config
        .insert_json5(key, json5)
        .map_err(|e| BusError::Config(format!("{key} = {json5}: {e}")))
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

/// The endpoints a router of this config listens on (its file may list them for every mode or
/// per mode).
pub fn router_listen_endpoints(config: &zenoh::Config) -> Vec<String> {
    let Ok(json) = config.get_json("listen/endpoints") else {
        return Vec::new();
    };
    let value: serde_json::Value = serde_json::from_str(&json).unwrap_or_default();
    let list = match &value {
        serde_json::Value::Object(by_mode) => by_mode.get("router").cloned().unwrap_or_default(),
        other => other.clone(),
    };
    list.as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| e.as_str().map(str::to_owned))
        .collect()
}

/// The Zenoh config for `role`.
pub fn bus_config(args: &BusArgs, role: Role) -> Result<zenoh::Config, BusError> {
    let mut config = match &args.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| BusError::ConfigFile {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    // Multicast scouting announces this machine on the LAN (UDP 224.0.0.224:7446) and answers
    // anyone there; Zenoh turns it on for any config file that does not say otherwise (one written
    // for TLS or a password). Off whatever the file: peers are named by their endpoints.
    set(&mut config, "scouting/multicast/enabled", "false")?;
    set(&mut config, "scouting/gossip/enabled", "false")?;
    // Publishers stamp their puts (HLC), which the recorder stores as MCAP publish_time.
    set(&mut config, "timestamping/enabled", "true")?;
    // Every message is sent with Block congestion control, so a subscriber that stops reading
    // holds its publishers back instead of losing messages — but Zenoh closes a link whose
    // Block message has waited 5 s, and what its publisher then puts goes nowhere: a recorder
    // stopped for 8 s (a disk that stalls its writes) recorded 47 921 of an hour's 360 000
    // samples at full-speed replay. A minute's stall is waited out; a subscriber stuck for
    // longer is cut off, so that the rest of the graph goes on (logged, counted as gaps).
    set(
        &mut config,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        &BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
    )?;
    match role {
        Role::Router => {
            set(&mut config, "mode", "\"router\"")?;
            let listen = args.listen_endpoints();
            if !listen.is_empty() {
                set(&mut config, "listen/endpoints", &json_list(&listen))?;
            }
            if !args.connect.is_empty() {
                set(&mut config, "connect/endpoints", &json_list(&args.connect))?;
            }
        }
        Role::Client => {
            // A node is a client of its router, also with the router's own config file (which
            // the launcher hands its nodes for credentials and certificates): it listens only
            // where it is told to.
            set(&mut config, "mode", "\"client\"")?;
            let connect = args.connect_endpoints();
            if !connect.is_empty() {
                set(&mut config, "connect/endpoints", &json_list(&connect))?;
            }
            set(&mut config, "listen/endpoints", &json_list(&args.listen))?;
            // Access control is the router's: a node enforcing the router's rules on its own
            // link would only block itself.
            set(&mut config, "access_control/enabled", "false")?;
            // Wait for the router instead of exiting, and notice it soon once it is up; a router
            // that refuses this client (a wrong password) is asked again every 4 s at most, not
            // hammered.
            set(&mut config, "connect/timeout_ms", "-1")?;
            set(&mut config, "connect/exit_on_failure", "false")?;
            set(
                &mut config,
                "connect/retry",
                "{ period_init_ms: 50, period_max_ms: 4000, period_increase_factor: 2 }",
            )?;
        }
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_client_is_loopback_without_multicast() {
        let config = bus_config(&BusArgs::default(), Role::Client).unwrap();
        let text = format!("{config}");
        assert!(text.contains("tcp/127.0.0.1:7447"), "{text}");
        let multicast = config.get_json("scouting/multicast/enabled").unwrap();
        assert_eq!(multicast, "false");
    }

    /// A stalled subscriber is waited out (a minute), in a router and in a client, also with a
    /// config file of their own.
    #[test]
    fn a_blocked_link_is_not_closed_after_zenohs_5_s() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("router.json5");
        std::fs::write(&path, r#"{ mode: "router" }"#).unwrap();
        for args in [
            BusArgs::default(),
            BusArgs {
                zenoh_config: Some(path),
                ..Default::default()
            },
        ] {
            for role in [Role::Router, Role::Client] {
                let config = bus_config(&args, role).unwrap();
                assert_eq!(
                    config
                        .get_json(
                            "transport/link/tx/queue/congestion_control/block/wait_before_close"
                        )
                        .unwrap(),
                    "60000000"
                );
            }
        }
    }

    #[test]
    fn endpoints_override() {
        let args = BusArgs {
            connect: vec!["tcp/192.0.2.10:7447".into()],
            ..Default::default()
        };
        let config = bus_config(&args, Role::Client).unwrap();
        assert_eq!(
            config.get_json("connect/endpoints").unwrap(),
            r#"["tcp/192.0.2.10:7447"]"#
        );
    }

    /// A config file written for TLS or a password leaves scouting to Zenoh's default (on): it is
    /// turned off all the same, and a node given the router's file is still a client that listens
    /// nowhere.
    #[test]
    fn a_config_file_brings_no_scouting_and_no_listener() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("router.json5");
        std::fs::write(
            &path,
            r#"{ mode: "router", listen: { endpoints: ["tcp/0.0.0.0:7447"] } }"#,
        )
        .unwrap();
        let args = BusArgs {
            zenoh_config: Some(path),
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Default::default()
        };
        for role in [Role::Router, Role::Client] {
            let config = bus_config(&args, role).unwrap();
            assert_eq!(
                config.get_json("scouting/multicast/enabled").unwrap(),
                "false"
            );
            assert_eq!(config.get_json("scouting/gossip/enabled").unwrap(), "false");
        }
        let client = bus_config(&args, Role::Client).unwrap();
        assert_eq!(client.get_json("mode").unwrap(), r#""client""#);
        assert_eq!(client.get_json("listen/endpoints").unwrap(), "[]");
    }

    #[test]
    fn missing_config_file_is_a_clear_error() {
        let args = BusArgs {
            zenoh_config: Some("/nonexistent/zenoh.json5".into()),
            ..Default::default()
        };
        let err = bus_config(&args, Role::Client).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/zenoh.json5"), "{err}");
    }
}
