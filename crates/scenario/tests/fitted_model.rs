//! `walton-fitted` as a library user meets it: a soft law of one's own fitted by adding it as
//! a fit source, its contact time (the TC time) derived here, and a law whose collision never
//! ends refused before anything is written.

use dem_contact::{ContactForce, ContactModel, ContactState, Vec3};
use dem_scenario::driver::Fresh;
use dem_scenario::event_run::WaltonFitted;
use dem_scenario::progress::Quiet;
use dem_scenario::registry::{Laws, Registry, ScenarioModel, TimeDriven};
use dem_scenario::run::RunControl;
use dem_scenario::scenario::{DEFAULT_PRESET, Scenario, ScenarioError, parse_scenario};
use dem_scenario::validate::Checker;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A linear spring–dashpot of its own stiffness, `[contact.parameters] stiffness`.
struct Stiff;

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct StiffParameters {
    stiffness: f64,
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

/// A contact that pulls the bodies together once they touch: its collision never ends.
#[derive(Clone, Debug)]
struct Glue;

impl ContactModel for Glue {
    type History = ();
    fn force(&self, contact: &ContactState, _: &mut ()) -> ContactForce {
        ContactForce {
            normal: -1e3 * contact.effective_mass,
            tangential: Vec3::zeros(),
            sliding: false,
            couple: Vec3::zeros(),
        }
    }
    fn contact_time(&self, _: f64, _: f64, _: f64) -> f64 {
        1e-3
    }
}

struct GlueLaw;

impl ScenarioModel for GlueLaw {
    const NAME: &'static str = "glue";
    type Model = Glue;
    type Parameters = dem_scenario::registry::NoParameters;

    fn laws(s: &Scenario, _: &Self::Parameters, source: &str) -> Result<Laws<Glue>, ScenarioError> {
        Laws::uniform(s, source, Glue)
    }
}

fn registry() -> Registry {
    let mut r = Registry::builtin();
    r.register::<Stiff>();
    r.register_engine(
        WaltonFitted::builtin().fit_source(TimeDriven::<Stiff>::default()).fit_source(TimeDriven::<GlueLaw>::default()),
    );
    r
}

fn load(registry: &Registry, overrides: &[&str]) -> Result<Scenario, ScenarioError> {
    // The event-driven engine takes no dumps or in-situ samples yet, nor a touching lattice.
    let event_driven = ["output.dump_every=0", "analysis.sample_every=0", "particles.placement=\"random\""];
    let overrides: Vec<String> = event_driven.iter().chain(overrides).map(|s| s.to_string()).collect();
    let mut s = parse_scenario(DEFAULT_PRESET, "test", &overrides)?;
    s.resolve();
    registry.resolve(&mut s, "test")?;
    dem_scenario::validate::validate_with(registry, &s, "test")?;
    Ok(s)
}

#[test]
fn a_law_of_ones_own_is_fitted_and_its_contact_time_is_the_tc_time() {
    let r = registry();
    let s = load(&r, &["contact.model=\"walton-fitted\"", "contact.fit_model=\"stiff\"", "contact.restitution=0.9"])
        .unwrap();
    // The soft law's parameters are filled in [contact.parameters], as for the law itself.
    assert_eq!(s.contact.parameters["stiffness"].as_float(), Some(4.0e8));
    // The pair's linear spring–dashpot contact time, m* = m/2: √(m* (π² + ln² e)/k).
    let t_c = (0.5 * (PI * PI + 0.9f64.ln().powi(2)) / 4.0e8).sqrt();
    let tc = r.contact_time(&s, "test").unwrap();
    assert!((tc - t_c).abs() < 1e-12 * t_c, "{tc} against {t_c}");
    assert_eq!(r.engine("walton-fitted"), Some("event-driven"));
    // The same law's parameter checks apply through walton-fitted.
    let e = load(
        &r,
        &[
            "contact.model=\"walton-fitted\"",
            "contact.fit_model=\"stiff\"",
            "contact.restitution=0.9",
            "contact.parameters.stiffness=-1",
        ],
    )
    .unwrap_err();
    assert!(e.to_string().contains("contact.parameters.stiffness"), "{e}");
}

#[test]
fn a_law_whose_collision_never_ends_is_refused_before_anything_is_written() {
    let r = registry();
    let s = load(&r, &["contact.model=\"walton-fitted\"", "contact.fit_model=\"glue\"", "contact.restitution=0.9"])
        .unwrap();
    let out = std::env::temp_dir().join(format!("dem-fitted-glue-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let fresh = Fresh { out: out.clone(), overwrite: false, control: RunControl::default() };
    let e = dem_scenario::driver::run_fresh(&r, &s, "test", &fresh, &mut Quiet, None).unwrap_err();
    assert!(e.to_string().contains("did not end"), "{e}");
    assert!(e.to_string().contains("contact.model = \"glue\""), "{e}");
    assert!(!out.exists(), "the run directory was created");
}
