//! In-situ sampling of a running simulation: height profiles with the exact contact virial
//! (each contact's force as the engine computed it, from the observer's force events) and
//! velocity distributions, at chosen steps, without writing snapshots.
//!
//! Use: before the step to be sampled, [`Sampler::arm`]; run that one step with the sampler
//! as (part of) the observer; then [`Sampler::sample`] with the particles (whose velocities
//! are then full-step) and the base's state. Only particle–particle contacts enter the virial
//! (the base's contact forces are not particle–particle stress: docs/physics.md §7.4 leaves the
//! bin touching the base out of the momentum balance).

use crate::coordination::{CoordinationOptions, CoordinationStatistics, PeriodicXY, coordination_numbers};
use crate::distributions::VelocityDistributions;
use crate::profiles::{BaseState, ProfileAccumulator, ProfileContact};
use dem_core::Particle;
use dem_core::observer::{ContactEvent, ContactObserver, ForceEvent, PartnerId};
use serde::{Deserialize, Serialize};

/// Profiles and distributions sampled during a run (a [`ContactObserver`] while armed).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sampler {
    /// Height profiles.
    pub profile: ProfileAccumulator,
    /// Velocity distributions.
    pub distributions: VelocityDistributions,
    /// Coordination numbers (particle–particle contacts, |r_ij| < R_i + R_j).
    pub coordination: CoordinationStatistics,
    /// The periodic cross-section (`lx`, `ly`), for the coordination numbers.
    pub periodic: (f64, f64),
    #[serde(skip)]
    contacts: Vec<ProfileContact>,
    #[serde(skip)]
    armed: bool,
}

impl Sampler {
    /// A sampler with nothing sampled yet, for a periodic box of sides `lx`, `ly` (length).
    pub fn new(profile: ProfileAccumulator, distributions: VelocityDistributions, lx: f64, ly: f64) -> Self {
        Self {
            profile,
            distributions,
            coordination: CoordinationStatistics::new(false),
            periodic: (lx, ly),
            contacts: Vec::new(),
            armed: false,
        }
    }

    /// Collect the contact forces of the next step observed.
    pub fn arm(&mut self) {
        self.armed = true;
        self.contacts.clear();
    }

    /// Adds the sample: `particles` at the end of the armed step, the base at that time and
    /// the phase of its cycle in `[0, 1)`, with the contacts collected during the step.
    pub fn sample(&mut self, particles: &[Particle], base: BaseState, phase: f64) {
        self.profile.add_sample(particles, base, phase, &self.contacts);
        self.distributions.add_particles(particles);
        let options = CoordinationOptions {
            periodic: PeriodicXY { lx: self.periodic.0, ly: self.periodic.1 },
            base: None,
            lid: None,
        };
        self.coordination.add(&coordination_numbers(particles, &options));
        self.contacts.clear();
        self.armed = false;
    }
}

impl ContactObserver for Sampler {
    fn wants_forces(&self) -> bool {
        self.armed
    }
    fn contact_begin(&mut self, _event: &ContactEvent) {}
    fn contact_end(&mut self, _event: &ContactEvent) {}
    fn contact_force(&mut self, e: &ForceEvent) {
        if self.armed && matches!(e.second, PartnerId::Particle(_)) {
            // F_ij: the force on j (the second particle) from i is minus the force on i.
            self.contacts.push(ProfileContact {
                point_z: e.contact_point_z,
                branch: e.branch,
                start_z: e.first_z,
                force: -e.force_on_first,
            });
        }
    }
}
