//! The model registry: built-in laws registered like any other, a law of one's own with its
//! parameter table (defaults filled and printed, keys checked, wall keys refused), the
//! closest-name suggestion, and the quantities the registry computes for a law (contact time,
//! κ of the collision quantities), each against a value derived here.

use dem_scenario::registry::{Laws, Registry, ScenarioModel};
use dem_scenario::scenario::{DEFAULT_PRESET, Scenario, ScenarioError, parse_scenario};
use dem_scenario::validate::Checker;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A linear spring–dashpot whose stiffness is its own parameter, `[contact.parameters]
/// stiffness` (default 4e8), and that reads no wall keys.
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

/// The same law registered under the built-in name `lsd`, replacing it.
struct StiffAsLsd;

impl ScenarioModel for StiffAsLsd {
    const NAME: &'static str = "lsd";
    type Model = dem_contact::LinearSpringDashpot;
    type Parameters = StiffParameters;

    fn laws(s: &Scenario, p: &StiffParameters, source: &str) -> Result<Laws<Self::Model>, ScenarioError> {
        Stiff::laws(s, p, source)
    }
}

fn registry() -> Registry {
    let mut r = Registry::builtin();
    r.register::<Stiff>();
    r
}

fn load(registry: &Registry, text: &str, overrides: &[&str]) -> Result<Scenario, ScenarioError> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut s = parse_scenario(text, "test", &overrides)?;
    s.resolve();
    registry.resolve(&mut s, "test")?;
    dem_scenario::validate::validate_with(registry, &s, "test")?;
    Ok(s)
}

/// Contact time of the linear spring–dashpot for effective mass `m` and restitution `e`:
/// `t_c = π/ω_d`, `ω_d = √(k/m − (c/2m)²)`, with `c/2m = −ln e · ω_d/π`, so
/// `t_c = √(m/k) √(π² + ln² e)`.
fn lsd_contact_time(k: f64, m: f64, e: f64) -> f64 {
    (m / k).sqrt() * (PI * PI + e.ln().powi(2)).sqrt()
}

#[test]
fn the_builtin_laws_are_registered_and_give_the_analytic_contact_time() {
    let r = Registry::builtin();
    assert_eq!(r.names(), ["lsd", "hertz-mindlin"]);
    // The default bed: unit spheres (m = ρ π d³/6 = 1), k_n = 1e8, e_n = 0.95; the shortest
    // contact is the pair's, of effective mass m/2 (a wall's is m).
    let s = load(&r, DEFAULT_PRESET, &[]).unwrap();
    let expected = lsd_contact_time(1e8, 0.5, 0.95);
    let t_c = r.contact_time(&s, "test").unwrap();
    assert!((t_c / expected - 1.0).abs() < 1e-12, "t_c = {t_c}, expected {expected}");
}

#[test]
fn a_law_of_ones_own_reads_its_parameters_with_defaults_and_checks_them() {
    let r = registry();
    assert_eq!(r.names(), ["lsd", "hertz-mindlin", "stiff"]);
    // Left out: the default 4e8 is filled in and printed in the resolved scenario.
    let s = load(&r, DEFAULT_PRESET, &["contact.model=\"stiff\""]).unwrap();
    assert_eq!(s.contact.parameters.get("stiffness").and_then(|v| v.as_float()), Some(4.0e8));
    assert!(s.to_string().contains("[contact.parameters]\nstiffness = 400000000.0"), "{s}");
    // Its stiffness sets the contact time: four times stiffer, half the time.
    let t_c = r.contact_time(&s, "test").unwrap();
    let expected = lsd_contact_time(4e8, 0.5, 0.95);
    assert!((t_c / expected - 1.0).abs() < 1e-12, "t_c = {t_c}, expected {expected}");
    // Given, and checked with the key named.
    let s = load(&r, DEFAULT_PRESET, &["contact.model=\"stiff\"", "contact.parameters.stiffness=2e8"]).unwrap();
    let t_c = r.contact_time(&s, "test").unwrap();
    assert!((t_c / lsd_contact_time(2e8, 0.5, 0.95) - 1.0).abs() < 1e-12);
    let e = load(&r, DEFAULT_PRESET, &["contact.model=\"stiff\"", "contact.parameters.stiffness=-1"]).unwrap_err();
    assert!(e.to_string().contains("contact.parameters.stiffness = -1 is out of range: allowed > 0"), "{e}");
    let e = load(&r, DEFAULT_PRESET, &["contact.model=\"stiff\"", "contact.parameters.stifness=1"]).unwrap_err();
    assert!(e.to_string().contains("unknown field `stifness`"), "{e}");
    // The built-in laws take no parameter table.
    let e = load(&r, DEFAULT_PRESET, &["contact.parameters.stiffness=1"]).unwrap_err();
    assert!(e.to_string().contains("contact.parameters (of contact.model = \"lsd\")"), "{e}");
}

#[test]
fn unknown_models_are_named_with_the_registered_ones_and_the_closest() {
    let r = registry();
    let e = load(&r, DEFAULT_PRESET, &["contact.model=\"stif\""]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "test: contact.model = \"stif\" is not registered: allowed one of the registered models \"lsd\", \
         \"hertz-mindlin\", \"stiff\" (did you mean \"stiff\"?)"
    );
}

#[test]
fn a_law_that_reads_no_wall_keys_refuses_them_on_its_walls() {
    let wall = "\n[[walls]]\nname = \"side\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\n";
    let r = registry();
    let text = format!("{DEFAULT_PRESET}{wall}mu = 0.1\n");
    let e = load(&r, &text, &["contact.model=\"stiff\""]).unwrap_err();
    assert!(e.to_string().contains("walls.0.mu is not used by a stiff wall"), "{e}");
    // The built-in lsd reads mu on its walls; the same entry is accepted there.
    load(&r, &text, &[]).unwrap();
    // And a smooth wall reads kn whatever the law.
    load(&r, &format!("{DEFAULT_PRESET}{wall}law = \"smooth\"\nkn = 1e7\n"), &["contact.model=\"stiff\""]).unwrap();
}

#[test]
fn registering_under_a_builtin_name_replaces_the_builtin_law() {
    let mut r = Registry::builtin();
    r.register::<StiffAsLsd>();
    assert_eq!(r.names(), ["hertz-mindlin", "lsd"]);
    let s = load(&r, DEFAULT_PRESET, &[]).unwrap();
    let t_c = r.contact_time(&s, "test").unwrap();
    assert!((t_c / lsd_contact_time(4e8, 0.5, 0.95) - 1.0).abs() < 1e-12, "t_c = {t_c}");
}

#[test]
fn hertz_mindlin_collision_quantities_use_mindlins_stiffness_ratio() {
    let r = Registry::builtin();
    let hertz = ["contact.model=\"hertz-mindlin\"", "contact.young=1e9", "contact.poisson=0.3"];
    let s = load(&r, DEFAULT_PRESET, &hertz).unwrap();
    // k_t/k_n = 2(1 − ν)/(2 − ν) for equal materials (Mindlin 1949).
    assert_eq!(r.stiffness_ratio(&s), 2.0 * 0.7 / 1.7);
    assert_eq!(r.linear_stiffness(&s), None);
    let lsd = load(&r, DEFAULT_PRESET, &[]).unwrap();
    assert_eq!(r.stiffness_ratio(&lsd), 0.75);
    assert_eq!(r.linear_stiffness(&lsd), Some(1e8));
}
