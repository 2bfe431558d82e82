//! The model registry: built-in laws registered like any other, a law of one's own with its
//! parameter table (defaults filled and printed, keys checked, wall keys refused), the
//! closest-name suggestion, and the quantities the registry computes for a law (contact time,
//! κ of the collision quantities), each against a value derived here.

use dem_scenario::build::ResolvedStage;
use dem_scenario::driver::{DriverError, Fresh};
use dem_scenario::progress::{Progress, Quiet};
use dem_scenario::registry::{Laws, ModelEngine, Registry, RunObserver, ScenarioModel, TimeDriven};
use dem_scenario::run::{RunControl, RunSummary};
use dem_scenario::scenario::{DEFAULT_PRESET, Scenario, ScenarioError, parse_scenario};
use dem_scenario::validate::Checker;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::Path;

mod support;
use support::{Stiff, StiffParameters};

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
    assert_eq!(r.names(), ["lsd", "hertz-mindlin", "walton", "walton-fitted"]);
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
    assert_eq!(r.names(), ["lsd", "hertz-mindlin", "walton", "walton-fitted", "stiff"]);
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
         \"hertz-mindlin\", \"walton\", \"walton-fitted\", \"stiff\" (did you mean \"stiff\"?)"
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
    assert_eq!(r.names(), ["hertz-mindlin", "walton", "walton-fitted", "lsd"]);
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

/// A model run by an engine of its own ([`ModelEngine`]): here one that checks and times as the
/// time-driven `stiff` law does but refuses to run, standing in for a different engine. The
/// registry names its engine, takes the contact time from it and dispatches runs to it.
struct Refusing(TimeDriven<Stiff>);

impl ModelEngine for Refusing {
    fn name(&self) -> &'static str {
        "refusing"
    }
    fn engine(&self) -> &'static str {
        "refusing-engine"
    }
    fn wall_keys(&self) -> &'static [&'static str] {
        &[]
    }
    fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError> {
        self.0.resolve(s, source)
    }
    fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError> {
        self.0.validate(s, check)
    }
    fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
        self.0.contact_time(s, source).map(|t| 2.0 * t)
    }
    fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError> {
        self.0.build_stages(s, source)
    }
    fn stiffness_ratio(&self, s: &Scenario) -> f64 {
        self.0.stiffness_ratio(s)
    }
    fn linear_stiffness(&self, s: &Scenario) -> Option<f64> {
        self.0.linear_stiffness(s)
    }
    fn run_fresh(
        &self,
        _: &Scenario,
        _: &str,
        _: &Fresh,
        _: &mut dyn Progress,
        _: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        Err(DriverError::Refused("the refusing engine was asked to run".into()))
    }
    fn resume(
        &self,
        _: &Scenario,
        _: &str,
        _: &Path,
        _: (&[u8], &Path),
        _: &RunControl,
        _: &mut dyn Progress,
        _: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        Err(DriverError::Refused("the refusing engine was asked to resume".into()))
    }
}

#[test]
fn a_model_with_an_engine_of_its_own_is_timed_and_run_by_it() {
    let mut r = registry();
    r.register_engine(Refusing(TimeDriven::default()));
    assert_eq!(r.engine("lsd"), Some("time-driven"));
    assert_eq!(r.engine("stiff"), Some("time-driven"));
    assert_eq!(r.engine("refusing"), Some("refusing-engine"));
    assert_eq!(r.engine("absent"), None);
    let s = load(&r, DEFAULT_PRESET, &["contact.model=\"refusing\""]).unwrap();
    let t_c = r.contact_time(&s, "test").unwrap();
    assert!((t_c / (2.0 * lsd_contact_time(4e8, 0.5, 0.95)) - 1.0).abs() < 1e-12, "t_c = {t_c}");
    let out = std::env::temp_dir().join(format!("dem-registry-refusing-{}", std::process::id()));
    let fresh = Fresh { out: out.clone(), ..Fresh::default() };
    let result = dem_scenario::driver::run_fresh(&r, &s, "test", &fresh, &mut Quiet, None);
    match result {
        Err(e) => assert!(e.to_string().contains("the refusing engine was asked to run"), "{e}"),
        Ok(summary) => panic!("ran: {}", summary.status),
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// A boundary shape of one's own: a horizontal floor at `height` (default 0.25 d).
#[derive(Debug)]
struct Floor(f64);

impl dem_core::WallShape for Floor {
    fn touch(&self, state: &dem_core::WallState, centre: &dem_core::Vec3, radius: f64) -> Option<dem_core::Touch> {
        let overlap = radius - (centre.z - self.0 - state.displacement.z);
        (overlap > 0.0).then(|| dem_core::Touch { normal: -dem_core::Vec3::z(), overlap })
    }
    fn clearance(&self, point: &dem_core::Vec3) -> f64 {
        point.z - self.0
    }
}

struct FloorKind;

#[derive(Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct FloorParameters {
    height: f64,
}

impl Default for FloorParameters {
    fn default() -> Self {
        Self { height: 0.25 }
    }
}

impl dem_scenario::registry::ScenarioBoundary for FloorKind {
    const KIND: &'static str = "floor";
    type Parameters = FloorParameters;
    fn build(p: &FloorParameters, _: Option<&Path>) -> Result<std::sync::Arc<dyn dem_core::WallShape>, String> {
        if p.height < 0.0 {
            return Err(format!("height = {} is out of range: allowed >= 0 (d)", p.height));
        }
        Ok(std::sync::Arc::new(Floor(p.height)))
    }
}

#[test]
fn a_boundary_kind_of_ones_own_reads_its_parameters_and_unknown_kinds_are_named() {
    let mut r = Registry::builtin();
    r.register_boundary::<FloorKind>();
    assert_eq!(r.boundary_kinds(), ["floor"]);
    let entry = "walls = [{ name = \"step\", kind = \"floor\" }]";
    let (s, _) = dem_scenario::load_scenario_with(&r, None, Some("default"), &[entry.to_string()]).unwrap();
    // The default is filled and written back: the run directory's scenario.toml shows it.
    let parameters = s.walls[0].parameters.as_ref().unwrap();
    assert_eq!(parameters.get("height").and_then(|v| v.as_float()), Some(0.25));
    let shape = &s.walls[0].built_shape.as_ref().unwrap().0;
    assert_eq!(shape.clearance(&dem_core::Vec3::new(0.0, 0.0, 1.0)), 0.75);
    let printed = toml::to_string(&s).unwrap();
    assert!(printed.contains("kind = \"floor\"") && printed.contains("height = 0.25"), "{printed}");

    let refused = |registry: &Registry, set: &str| {
        dem_scenario::load_scenario_with(registry, None, Some("default"), &[set.to_string()]).unwrap_err().to_string()
    };
    let e = refused(&r, "walls = [{ name = \"step\", kind = \"flor\" }]");
    assert!(
        e.contains("walls.0.kind = \"flor\" is not registered: allowed one of \"plane\", \"cylinder\", \"mesh\", \"floor\" (did you mean \"floor\"?)"),
        "{e}"
    );
    let e = refused(&r, "walls = [{ name = \"step\", kind = \"floor\", parameters = { height = -1.0 } }]");
    assert!(e.contains("walls.0.parameters: height = -1 is out of range: allowed >= 0 (d)"), "{e}");
    let e = refused(&r, "walls = [{ name = \"step\", kind = \"floor\", parameters = { hieght = 1.0 } }]");
    assert!(e.contains("walls.0.parameters: unknown field `hieght`"), "{e}");
    let e = refused(&Registry::builtin(), entry);
    assert!(e.contains("walls.0.kind = \"floor\" is not registered"), "{e}");
}
