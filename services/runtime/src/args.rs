//! One set of connection arguments for every binary (`dom run`, `dom serve …`, `dom watch`).

use crate::error::RuntimeError;
use dom_proto::keys::{Keys, DEFAULT_RIG};
use std::path::PathBuf;
use zenoh::Config;

/// Zenoh session mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Peer,
    Client,
    Router,
}

impl Mode {
    fn as_json(self) -> &'static str {
        match self {
            Mode::Peer => "\"peer\"",
            Mode::Client => "\"client\"",
            Mode::Router => "\"router\"",
        }
    }
}

/// Connection arguments shared by every dom binary.
///
/// A config file (`--zenoh FILE`, JSON5 as zenohd reads it) is the base; the flags override
/// it. Without a file the base is Zenoh's default config.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct CommonArgs {
    /// Zenoh configuration file (JSON5), e.g. deploy/zenoh/client.json5.
    #[arg(long = "zenoh", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Session mode (overrides the file).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoints to connect to, e.g. tcp/127.0.0.1:7447 (overrides the file).
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on (overrides the file).
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Turn multicast scouting off (recommended when --connect names the router).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// The robot cell whose keys to use.
    #[arg(long, default_value = DEFAULT_RIG)]
    pub rig: String,
}

impl CommonArgs {
    /// The Zenoh config these arguments describe.
    pub fn config(&self) -> Result<Config, RuntimeError> {
        let mut c = match &self.zenoh_config {
            Some(path) => Config::from_file(path).map_err(|source| RuntimeError::Config {
                path: path.display().to_string(),
                source,
            })?,
            None => Config::default(),
        };
        if let Some(m) = self.mode {
            insert(&mut c, "mode", m.as_json().to_string())?;
        }
        if !self.connect.is_empty() {
            insert(&mut c, "connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            insert(&mut c, "listen/endpoints", json_list(&self.listen))?;
        }
        if self.no_multicast_scouting {
            insert(&mut c, "scouting/multicast/enabled", "false".into())?;
        }
        Ok(c)
    }
    /// The key builder of the chosen rig.
    pub fn keys(&self) -> Result<Keys, RuntimeError> {
        Ok(Keys::new(&self.rig)?)
    }
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).expect("a list of strings serialises")
}

fn insert(c: &mut Config, key: &'static str, value: String) -> Result<(), RuntimeError> {
    c.insert_json5(key, &value)
        .map_err(|source| RuntimeError::ConfigKey { key, value, source })
}

/// The config of an embedded run: peer mode, multicast and gossip scouting off, no listen
/// endpoints — a session that only talks to itself, so nothing touches the network.
pub fn embedded_config() -> Result<Config, RuntimeError> {
    let mut c = Config::default();
    insert(&mut c, "mode", "\"peer\"".into())?;
    insert(&mut c, "listen/endpoints", "[]".into())?;
    insert(&mut c, "connect/endpoints", "[]".into())?;
    insert(&mut c, "scouting/multicast/enabled", "false".into())?;
    insert(&mut c, "scouting/gossip/enabled", "false".into())?;
    Ok(c)
}
