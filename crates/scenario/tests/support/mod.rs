//! Shared by the scenario crate's integration tests: `Stiff`, a law of one's own registered
//! the way an outside crate would.

use dem_scenario::registry::{Laws, ScenarioModel};
use dem_scenario::scenario::{Scenario, ScenarioError};
use dem_scenario::validate::Checker;
use serde::{Deserialize, Serialize};

/// A linear spring–dashpot whose stiffness is its own parameter, `[contact.parameters]
/// stiffness` (default 4e8), and that reads no wall keys.
pub struct Stiff;

/// `Stiff`'s `[contact.parameters]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StiffParameters {
    /// Normal stiffness k_n (m g/d).
    pub stiffness: f64,
}

impl Default for StiffParameters {
    fn default() -> Self {
        Self { stiffness: 4.0e8 }
    }
}

impl ScenarioModel for Stiff {
    const NAME: &'static str = "stiff";
    type Model = dem_contact::LinearSpringDashpot;
    type Parameters = StiffParameters;

    fn validate(_: &Scenario, p: &StiffParameters, check: &Checker<'_>) -> Result<(), ScenarioError> {
        check.positive("contact.parameters.stiffness", p.stiffness)
    }

    fn laws(s: &Scenario, p: &StiffParameters, source: &str) -> Result<Laws<Self::Model>, ScenarioError> {
        let mut lsd = dem_scenario::build::particle_lsd(s);
        lsd.normal_stiffness = p.stiffness;
        let law = lsd
            .build()
            .map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })?;
        Laws::uniform(s, source, law)
    }
}
