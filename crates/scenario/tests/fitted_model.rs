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
use std::f64::consts::PI;

mod support;
use support::Stiff;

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

/// The wall tables are fitted to the base's law, with `[base]`'s mu, kappa and restitution
/// where it overrides them, the pair tables to the particles' `[contact]`: each table records
/// the μ and ê its X was defined with, and restitutes its own e_n.
#[test]
fn the_wall_tables_follow_the_base_and_the_pair_tables_the_particles() {
    let r = registry();
    let s = load(&r, &["contact.restitution=0.9", "contact.mu=0.5", "base.restitution=0.7", "base.mu=0.2"]).unwrap();
    let op =
        dem_scenario::registry::fit_operator::<dem_scenario::registry::Lsd>(&s, "test", &Default::default()).unwrap();
    let (pair, wall) = (op.pair().tables(), op.wall().tables());
    assert_eq!((pair.friction, pair.nominal_restitution), (0.5, 0.9));
    assert_eq!((wall.friction, wall.nominal_restitution), (0.2, 0.7));
    // A linear spring–dashpot restitutes its target e_n at every speed (to the fit's Δt = t_c/1000).
    assert!((op.pair().restitution(1.0) - 0.9).abs() < 1e-3, "{}", op.pair().restitution(1.0));
    assert!((op.wall().restitution(1.0) - 0.7).abs() < 1e-3, "{}", op.wall().restitution(1.0));
}
