//! Zenoh configuration. Default: everything on this machine, no multicast, nothing listening on
//! a network interface. The launcher embeds a router on `tcp/127.0.0.1:7447`; nodes are its
//! clients and wait for it. Several machines: `--connect`/`--listen` or a Zenoh config file.
use std::path::PathBuf;

use crate::BusError;

pub const DEFAULT_ROUTER_ENDPOINT: &str = "tcp/127.0.0.1:7447";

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

/// The Zenoh config for `role`.
pub fn bus_config(args: &BusArgs, role: Role) -> Result<zenoh::Config, BusError> {
    let from_file = args.zenoh_config.is_some();
    let mut config = match &args.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| BusError::ConfigFile {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    if !from_file {
        // Multicast scouting would announce this machine on the LAN: off unless a config file asks.
        set(&mut config, "scouting/multicast/enabled", "false")?;
        set(&mut config, "scouting/gossip/enabled", "false")?;
    }
    // Publishers stamp their puts (HLC), which the recorder stores as MCAP publish_time.
    set(&mut config, "timestamping/enabled", "true")?;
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
            if !from_file {
                set(&mut config, "mode", "\"client\"")?;
            }
            let connect = args.connect_endpoints();
            if !connect.is_empty() {
                set(&mut config, "connect/endpoints", &json_list(&connect))?;
            }
            if !args.listen.is_empty() {
                set(&mut config, "listen/endpoints", &json_list(&args.listen))?;
            }
            // Wait for the router instead of exiting, and notice it quickly once it is up.
            set(&mut config, "connect/timeout_ms", "-1")?;
            set(&mut config, "connect/exit_on_failure", "false")?;
            set(
                &mut config,
                "connect/retry",
                "{ period_init_ms: 50, period_max_ms: 500, period_increase_factor: 2 }",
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
