//! The one table of dom's closed-loop services: which services make a loop, in which order
//! they start, and how each is started from one set of options. `dom run`, `dom serve`,
//! `dom bench` and the integration tests all start services through [`serve_loop`], so a
//! new service or option is one entry here.
//!
//! The viewers (recorder, dashboard, the Foxglove bridge) are not part of the loop: they take
//! their own options ([`dom_recorder::RecorderOptions`], [`dom_dashboard::DashboardOptions`],
//! the bridge's listener) and are started by the launchers that offer them.

use dom_proto::keys::Service;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::Scenario;
use dom_runtime::{Node, ServeError, Shutdown};
use std::time::Duration;

/// The services of a closed loop in start order: the plant last, once every consumer of its
/// frames is alive.
pub const CLOSED_LOOP: [Service; 7] = [
    Service::Perception,
    Service::Target,
    Service::Planner,
    Service::Transfer,
    Service::Regulation,
    Service::Actuation,
    Service::Plant,
];

/// Whether `service` is one of [`CLOSED_LOOP`].
pub fn in_loop(service: Service) -> bool {
    CLOSED_LOOP.contains(&service)
}

/// Everything a closed-loop service is started with. `None` fields take the scenario's
/// value (or the service's default).
#[derive(Clone, Debug, Default)]
pub struct LoopOptions {
    /// The run's scenario: needed by every service but the planning ones (target, planner,
    /// transfer).
    pub scenario: Option<Scenario>,
    /// The run's clock (plant, regulation, actuation).
    pub clock: Option<ClockKind>,
    /// Regulation's controller.
    pub controller: Option<ControllerKind>,
    /// The plant's seed (its camera noise).
    pub seed: Option<u64>,
    /// Plant, lockstep: pace an undriven plant to the wall clock once the task is over (a
    /// distributed plant, which no driver ends).
    pub idle_pacing: bool,
    /// Plant, lockstep: how long to wait for a frame's commands; `None`: the plant's default.
    pub lockstep_timeout: Option<Duration>,
    /// Perception's source; `Pixels` also turns the plant's rendered camera on.
    pub perception: dom_perception::Source,
}

impl LoopOptions {
    /// The scenario's own clock, controller and seed, no idle pacing, default timeouts.
    pub fn of(scenario: Scenario) -> LoopOptions {
        LoopOptions {
            scenario: Some(scenario),
            ..LoopOptions::default()
        }
    }

    /// The plant's options for scenario `s` from these.
    pub fn plant(&self, s: &Scenario) -> dom_sim::service::PlantOptions {
        let mut opts =
            dom_sim::service::PlantOptions::new(self.clock_of(s), self.seed.unwrap_or(s.run.seed));
        opts.idle_pacing = self.idle_pacing;
        if let Some(t) = self.lockstep_timeout {
            opts.lockstep_timeout = t;
        }
        if self.perception == dom_perception::Source::Pixels {
            opts.pixels = Some(dom_sim::pixels::RenderOptions::default());
        }
        opts
    }

    fn clock_of(&self, s: &Scenario) -> ClockKind {
        self.clock.unwrap_or(s.run.clock)
    }
}

/// Serves `node`'s service (one of [`CLOSED_LOOP`]) until `stop`, or until it ends on its
/// own. Fails with [`ServeError`] when the service cannot start or fails, when it needs a
/// scenario and `o` has none, and for a service outside the loop.
pub async fn serve_loop(node: &Node, o: &LoopOptions, stop: Shutdown) -> Result<(), ServeError> {
    let service = node.service();
    let refuse = |why: String| ServeError::setup(service, std::io::Error::other(why));
    match service {
        Service::Target => return Ok(dom_target::service::serve(node, stop).await?),
        Service::Planner => return Ok(dom_planner::service::serve(node, stop).await?),
        Service::Transfer => return Ok(dom_transfer::service::serve(node, stop).await?),
        s if !in_loop(s) => return Err(refuse(format!("{s} is not a service of the closed loop"))),
        _ => {}
    }
    let Some(s) = o.scenario.as_ref() else {
        return Err(refuse(format!("{service} needs a scenario")));
    };
    match service {
        Service::Perception => {
            dom_perception::service::serve_source(node, s, o.perception, stop).await
        }
        Service::Regulation => {
            let opts = dom_regulation::service::RegulationOptions {
                controller: o.controller,
                clock: o.clock_of(s),
            };
            dom_regulation::service::serve(node, s, opts, stop).await
        }
        Service::Actuation => dom_actuation::service::serve(node, s, o.clock_of(s), stop).await,
        _ => {
            let c = dom_sim::service::serve(node, s, o.plant(s), stop).await?;
            tracing::info!(
                frames = c.frames,
                misses = c.misses,
                refused = c.refused,
                "plant stopped"
            );
            Ok(())
        }
    }
}
