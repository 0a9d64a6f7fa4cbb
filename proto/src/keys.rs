//! Every Zenoh key expression of dom, built in one place.
//!
//! Layout (docs/design.md, "Key space"):
//!
//! * data:        `dom/@v1/<rig>/<service>/<topic>`
//! * queryables:  `dom/@v1/<rig>/<service>/rpc/<name>`
//! * liveliness:  `dom/@v1/<rig>/@alive/<service>`
//!
//! `@v1` and `@alive` are Zenoh *verbatim* chunks: wildcards never match them, so a
//! subscriber on `dom/**` does not receive v1 traffic by accident and data wildcards never
//! match liveliness tokens. No service formats a key itself; they all call [`Keys`].
//!
//! ```
//! use dom_proto::keys::{Keys, Service};
//! use dom_proto::scenario::ArmName;
//! let k = Keys::new("cell1").unwrap();
//! assert_eq!(k.observation(), "dom/@v1/cell1/plant/observation");
//! assert_eq!(k.camera(), "dom/@v1/cell1/plant/camera");
//! assert_eq!(k.arm_command(ArmName::Left), "dom/@v1/cell1/actuation/arm/left/command");
//! assert_eq!(k.alive(Service::Planner), "dom/@v1/cell1/@alive/planner");
//! ```

use crate::scenario::ArmName;
use serde::{Deserialize, Serialize};

/// First chunk of every key.
pub const ROOT: &str = "dom";
/// Schema version chunk of the key space; bumped together with [`crate::wire::SCHEMA_VERSION`].
pub const VERSION_CHUNK: &str = "@v1";
/// Default rig name when none is configured.
pub const DEFAULT_RIG: &str = "sim";

/// The services of the stack (one per crate in services/, plus the plant and tools).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Service {
    Plant,
    Perception,
    Target,
    Planner,
    Transfer,
    Regulation,
    Actuation,
    Recorder,
    Dashboard,
    /// The live Foxglove WebSocket bridge (`dom serve foxglove`), a read-only viewer.
    Foxglove,
    /// A command-line tool (`dom run`, `dom watch`, …).
    Cli,
}

impl Service {
    /// Every service, in pipeline order.
    pub const ALL: [Service; 11] = [
        Service::Plant,
        Service::Perception,
        Service::Target,
        Service::Planner,
        Service::Transfer,
        Service::Regulation,
        Service::Actuation,
        Service::Recorder,
        Service::Dashboard,
        Service::Foxglove,
        Service::Cli,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Service::Plant => "plant",
            Service::Perception => "perception",
            Service::Target => "target",
            Service::Planner => "planner",
            Service::Transfer => "transfer",
            Service::Regulation => "regulation",
            Service::Actuation => "actuation",
            Service::Recorder => "recorder",
            Service::Dashboard => "dashboard",
            Service::Foxglove => "foxglove",
            Service::Cli => "cli",
        }
    }
}

impl std::str::FromStr for Service {
    type Err = KeyError;
    fn from_str(s: &str) -> Result<Self, KeyError> {
        Service::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| KeyError::UnknownService(s.to_string()))
    }
}

impl std::fmt::Display for Service {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A key that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeyError {
    #[error("rig name {0:?} is not valid: use 1–64 characters of A–Z, a–z, 0–9, '-' and '_'")]
    BadRig(String),
    #[error("unknown service {0:?}")]
    UnknownService(String),
}

/// The key builder of one rig (one robot cell).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    rig: String,
}

impl Keys {
    /// Keys for rig `rig`; fails when the name could form a wildcard or a separator.
    pub fn new(rig: &str) -> Result<Keys, KeyError> {
        let ok = !rig.is_empty()
            && rig.len() <= 64
            && rig
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if ok {
            Ok(Keys {
                rig: rig.to_string(),
            })
        } else {
            Err(KeyError::BadRig(rig.to_string()))
        }
    }
    pub fn rig(&self) -> &str {
        &self.rig
    }
    fn base(&self) -> String {
        format!("{ROOT}/{VERSION_CHUNK}/{}", self.rig)
    }
    /// `dom/@v1/<rig>/<service>/<topic>`.
    pub fn topic(&self, service: Service, topic: &str) -> String {
        format!("{}/{}/{topic}", self.base(), service.as_str())
    }
    /// `dom/@v1/<rig>/<service>/rpc/<name>`.
    pub fn rpc(&self, service: Service, name: &str) -> String {
        format!("{}/{}/rpc/{name}", self.base(), service.as_str())
    }
    /// Liveliness token of a service: `dom/@v1/<rig>/@alive/<service>`.
    pub fn alive(&self, service: Service) -> String {
        format!("{}/@alive/{}", self.base(), service.as_str())
    }
    /// All liveliness tokens of the rig.
    pub fn alive_all(&self) -> String {
        format!("{}/@alive/*", self.base())
    }
    /// Every data and rpc key of the rig (not liveliness).
    pub fn all_data(&self) -> String {
        format!("{}/**", self.base())
    }
    /// Every v1 key of every rig, as the recorder subscribes.
    pub fn all_rigs() -> String {
        format!("{ROOT}/{VERSION_CHUNK}/**")
    }
    /// The service named by a liveliness key of this rig, if it is one.
    pub fn service_of_alive(&self, key: &str) -> Option<Service> {
        let prefix = format!("{}/@alive/", self.base());
        key.strip_prefix(&prefix)?.parse().ok()
    }

    // --- the pipeline's topics -------------------------------------------------------------

    /// The scene the plant is set in (image size, obstacle polygons): `dom.SceneSpec`, sent
    /// when the plant starts, for viewers only.
    pub fn scene(&self) -> String {
        self.topic(Service::Plant, "scene")
    }
    /// Camera observation of the plant (tracked points, contour, EE pixels).
    pub fn observation(&self) -> String {
        self.topic(Service::Plant, "observation")
    }
    /// Camera image of the plant (or a real camera's driver, or `dom serve camera`):
    /// `dom.CameraImage`.
    pub fn camera(&self) -> String {
        self.topic(Service::Plant, "camera")
    }
    /// Arm state reported by the plant (or a real arm driver).
    pub fn arm_state(&self, arm: ArmName) -> String {
        self.topic(Service::Plant, &format!("arm/{}/state", arm.as_str()))
    }
    /// Every arm's state (wildcard over the arm names).
    pub fn arm_state_all(&self) -> String {
        self.topic(Service::Plant, "arm/*/state")
    }
    /// Ground truth of the simulated plant, for evaluation only.
    pub fn truth(&self) -> String {
        self.topic(Service::Plant, "truth")
    }
    /// Arm velocity command (m/s, base frame), from actuation to the arm.
    pub fn arm_command(&self, arm: ArmName) -> String {
        self.topic(Service::Actuation, &format!("arm/{}/command", arm.as_str()))
    }
    /// Actuation status (limits applied, watchdog, holds, faults seen).
    pub fn actuation_status(&self) -> String {
        self.topic(Service::Actuation, "status")
    }
    /// Perception state: S, y, J_y, h, J_h, distances.
    pub fn perception_state(&self) -> String {
        self.topic(Service::Perception, "state")
    }
    /// Image-space end-effector velocity command from regulation.
    pub fn velocity_command(&self) -> String {
        self.topic(Service::Regulation, "command")
    }
    /// Regulation status at control rate.
    pub fn regulation_status(&self) -> String {
        self.topic(Service::Regulation, "status")
    }
    /// The plan regulation is tracking (target, pivot plan and path set), latched on change.
    pub fn regulation_plan(&self) -> String {
        self.topic(Service::Regulation, "plan")
    }
    /// σ_EE (§V-C) as regulation plans and ends it, latched on change.
    pub fn regulation_ee_path(&self) -> String {
        self.topic(Service::Regulation, "ee_path")
    }
    /// Queryable of the target service (Algorithm 5).
    pub fn target_rpc(&self) -> String {
        self.rpc(Service::Target, "determine")
    }
    /// Queryable of the planner service (pivot path).
    pub fn planner_rpc(&self) -> String {
        self.rpc(Service::Planner, "plan")
    }
    /// Queryable of the transfer service (path set).
    pub fn transfer_rpc(&self) -> String {
        self.rpc(Service::Transfer, "path_set")
    }
    /// Plant queryable: clear an arm fault.
    pub fn clear_fault_rpc(&self) -> String {
        self.rpc(Service::Plant, "clear_fault")
    }
    /// Plant queryable: engage or release the e-stop.
    pub fn estop_rpc(&self) -> String {
        self.rpc(Service::Plant, "estop")
    }
    /// Regulation queryable: start, pause, resume, replan, stop.
    pub fn regulation_rpc(&self) -> String {
        self.rpc(Service::Regulation, "control")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_layout() {
        let k = Keys::new("cell-7").unwrap();
        assert_eq!(
            k.topic(Service::Perception, "state"),
            "dom/@v1/cell-7/perception/state"
        );
        assert_eq!(
            k.rpc(Service::Planner, "plan"),
            "dom/@v1/cell-7/planner/rpc/plan"
        );
        assert_eq!(k.planner_rpc(), "dom/@v1/cell-7/planner/rpc/plan");
        assert_eq!(
            k.arm_state(ArmName::Right),
            "dom/@v1/cell-7/plant/arm/right/state"
        );
        assert_eq!(k.alive_all(), "dom/@v1/cell-7/@alive/*");
        assert_eq!(
            k.service_of_alive("dom/@v1/cell-7/@alive/regulation"),
            Some(Service::Regulation)
        );
        assert_eq!(k.service_of_alive("dom/@v1/other/@alive/regulation"), None);
        assert_eq!(Keys::all_rigs(), "dom/@v1/**");
    }

    #[test]
    fn rig_names_cannot_inject_wildcards() {
        for bad in ["", "a/b", "*", "**", "a$*", "@x", &"r".repeat(65)] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
        assert!(Keys::new("sim").is_ok());
    }

    #[test]
    fn services_parse_back() {
        for s in Service::ALL {
            assert_eq!(s.as_str().parse::<Service>().unwrap(), s);
        }
        assert!("nope".parse::<Service>().is_err());
    }
}
