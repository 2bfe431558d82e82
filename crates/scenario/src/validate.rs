//! Validation of a resolved scenario: every value checked up front, every error naming the
//! key, the value and what is allowed.

use crate::scenario::{Scenario, ScenarioError};
use crate::walls_spec::WallKind;

/// Largest box side, in largest particle diameters (a cell grid of 1e6 x 1e6 cells is far
/// beyond any bed that fits in memory).
pub const MAX_BOX_SIDE: f64 = 1e6;

/// Largest particle count a scenario may ask for.
pub const MAX_PARTICLES: usize = 20_000_000;

/// Smallest allowed `t_c / dt`: a coarser step cannot resolve a contact.
pub const MIN_DT_OVER_TC: f64 = 5.0;

/// Largest Verlet skin, in largest particle diameters.
pub const MAX_SKIN_DIAMETERS: f64 = 10.0;

/// A value for messages: as written for ordinary magnitudes (`0.5`, `-5`, `1000000`), in
/// e-notation beyond 1e15 or below 1e-6 (`1e300`, not three hundred digits).
pub fn number(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && value != 0.0 && !(1e-6..1e15).contains(&magnitude) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// Range checks whose errors name the scenario's source, the key, the value and what is
/// allowed ([`ScenarioError::OutOfRange`]), or say what is inconsistent; for a registered
/// law's own checks ([`crate::registry::ScenarioModel::validate`]) too.
#[derive(Clone, Copy, Debug)]
pub struct Checker<'a> {
    source: &'a str,
}

impl<'a> Checker<'a> {
    /// Checks of a scenario read from `source` (a file name or `preset 'NAME'`).
    pub fn new(source: &'a str) -> Self {
        Self { source }
    }

    /// The scenario's source, for messages.
    pub fn source(&self) -> &'a str {
        self.source
    }

    /// `Ok` if `ok` and `value` is finite, else the error for `key` with `allowed` (words).
    pub fn range(&self, key: &str, value: f64, ok: bool, allowed: &str) -> Result<(), ScenarioError> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(ScenarioError::OutOfRange {
                source_name: self.source.into(),
                key: key.into(),
                value: number(value),
                allowed: allowed.into(),
            })
        }
    }

    /// `value` > 0 and finite.
    pub fn positive(&self, key: &str, value: f64) -> Result<(), ScenarioError> {
        self.range(key, value, value > 0.0, "> 0")
    }

    /// `value` >= 0 and finite.
    pub fn non_negative(&self, key: &str, value: f64) -> Result<(), ScenarioError> {
        self.range(key, value, value >= 0.0, ">= 0")
    }

    /// An error for values that are each in range but do not fit together.
    pub fn inconsistent(&self, message: String) -> ScenarioError {
        ScenarioError::Inconsistent { source_name: self.source.into(), message }
    }

    /// Exactly one damping specification, each in range.
    fn damping(
        &self,
        section: &str,
        restitution: Option<f64>,
        damping: Option<f64>,
        gamma: Option<f64>,
    ) -> Result<(), ScenarioError> {
        let given = [restitution.is_some(), damping.is_some(), gamma.is_some()].iter().filter(|&&b| b).count();
        if given > 1 {
            return Err(self.inconsistent(format!(
                "{section}: give only one of {section}.restitution, {section}.damping and {section}.gamma_n"
            )));
        }
        if let Some(e) = restitution {
            self.range(&format!("{section}.restitution"), e, e > 0.0 && e <= 1.0, "0 < e_n <= 1")?;
        }
        if let Some(c) = damping {
            self.non_negative(&format!("{section}.damping"), c)?;
        }
        if let Some(g) = gamma {
            self.non_negative(&format!("{section}.gamma_n"), g)?;
        }
        Ok(())
    }
}

/// Largest particle diameter the scenario can produce (d).
pub fn max_diameter(s: &Scenario) -> f64 {
    s.particles.diameter * (1.0 + s.particles.polydispersity)
}

/// Smallest particle diameter the scenario can produce (d).
pub fn min_diameter(s: &Scenario) -> f64 {
    s.particles.diameter * (1.0 - s.particles.polydispersity)
}

/// The `[[walls]]` entries beyond what loading them checked (their geometry and files): unique
/// names, the contact keys each law uses (an override the law would ignore is refused, naming
/// it), values in range; and a walled axis must have walls to close it.
fn validate_walls(s: &Scenario, ck: &Checker<'_>, registry: &crate::registry::Registry) -> Result<(), ScenarioError> {
    use crate::walls_spec::{WallLawKind, WallSpec};
    let read = registry.wall_keys(s, ck.source)?;
    for (k, w) in s.walls.iter().enumerate() {
        let key = WallSpec::key(k);
        if let Some(first) = s.walls[..k].iter().position(|other| other.name == w.name) {
            return Err(ck.inconsistent(format!(
                "{key}.name = '{}' is also the name of {}: wall names must be unique (outputs name walls by them)",
                w.name,
                WallSpec::key(first)
            )));
        }
        let given = [
            ("kn", w.kn.is_some()),
            ("restitution", w.restitution.is_some()),
            ("damping", w.damping.is_some()),
            ("gamma_n", w.gamma_n.is_some()),
            ("kappa", w.kappa.is_some()),
            ("mu", w.mu.is_some()),
            ("young", w.young.is_some()),
            ("poisson", w.poisson.is_some()),
        ];
        // A smooth wall reads its stiffness and damping; a wall of the particles' law the keys
        // that law names.
        let smooth: &[&str] = &["kn", "restitution", "damping", "gamma_n"];
        let keys = if w.law == WallLawKind::Smooth { smooth } else { read };
        if let Some((field, _)) = given.iter().find(|(field, given)| *given && !keys.contains(field)) {
            let law = match w.law {
                WallLawKind::Smooth => {
                    "law = \"smooth\" (a frictionless spring-dashpot: kn and its damping only)".to_string()
                }
                WallLawKind::Particle if read.is_empty() => {
                    format!("a {} wall (contact.model = \"{}\" reads no wall keys)", s.contact.model, s.contact.model)
                }
                WallLawKind::Particle => format!("a {} wall ({})", s.contact.model, read.join(", ")),
            };
            return Err(ck.inconsistent(format!("{key}.{field} is not used by {law}: remove it")));
        }
        if let Some(kn) = w.kn {
            ck.positive(&format!("{key}.kn"), kn)?;
        }
        let damping_given = w.restitution.is_some() || w.damping.is_some() || w.gamma_n.is_some();
        if damping_given {
            ck.damping(&key, w.restitution, w.damping, w.gamma_n)?;
        }
        if let Some(kappa) = w.kappa {
            ck.positive(&format!("{key}.kappa"), kappa)?;
        }
        if let Some(mu) = w.mu {
            ck.non_negative(&format!("{key}.mu"), mu)?;
        }
        if let Some(young) = w.young {
            ck.positive(&format!("{key}.young"), young)?;
        }
        if let Some(nu) = w.poisson {
            ck.range(&format!("{key}.poisson"), nu, nu > -1.0 && nu <= 0.5, "-1 < nu <= 0.5")?;
        }
    }
    // A cylinder must lie inside the box along a periodic axis: a particle inside it that
    // crossed the periodic face would come back on the far side, outside the cylinder (deep
    // in it, for either engine).
    for (k, w) in s.walls.iter().enumerate() {
        let (WallKind::Cylinder, Some(center), Some(radius)) = (&w.kind, w.center, w.radius) else { continue };
        // The particles inside it must fit: a sphere as wide as the cylinder touches it all
        // round (the event-driven search would find that contact at every instant).
        let largest = 0.5 * max_diameter(s);
        if radius <= largest {
            return Err(ck.inconsistent(format!(
                "{key} ('{}'): radius = {} is not larger than the largest particle's radius {} (particles.diameter {} with polydispersity {}): no particle fits inside it",
                w.name,
                number(radius),
                number(largest),
                number(s.particles.diameter),
                number(s.particles.polydispersity),
                key = WallSpec::key(k),
            )));
        }
        let axes = [("x", 0, s.domain.periodic_x, s.domain.lx), ("y", 1, s.domain.periodic_y, s.domain.ly)];
        for (axis, a, periodic, length) in axes {
            let (low, high) = (center[a] - radius, center[a] + radius);
            if periodic && (low < 0.0 || high > length) {
                return Err(ck.inconsistent(format!(
                    "{key} ('{}'): the cylinder spans {axis} = {} to {} (center {} ± radius {}), beyond the periodic box's [0, l{axis} = {}]: a particle inside it would leave through the periodic face and come back outside it. Put the cylinder inside the box, or close the box along {axis} (box.periodic_{axis} = false)",
                    w.name,
                    number(low),
                    number(high),
                    number(center[a]),
                    number(radius),
                    number(length),
                    key = WallSpec::key(k),
                )));
            }
        }
    }
    for (axis, periodic) in [("x", s.domain.periodic_x), ("y", s.domain.periodic_y)] {
        if !periodic && s.walls.is_empty() {
            return Err(ck.inconsistent(format!(
                "box.periodic_{axis} = false leaves the box open along {axis}: add [[walls]] that close it (planes at {axis} = 0 and {axis} = l{axis}, or a cylinder)"
            )));
        }
    }
    Ok(())
}

/// Checks a resolved scenario of a built-in contact law (see [`Scenario::resolve`]). `source`
/// names the file or preset.
pub fn validate(s: &Scenario, source: &str) -> Result<(), ScenarioError> {
    validate_with(&crate::registry::Registry::builtin(), s, source)
}

/// [`validate`] for a scenario whose contact law is one of `registry`'s: its name, and its
/// own checks ([`crate::registry::ScenarioModel::validate`]).
pub fn validate_with(registry: &crate::registry::Registry, s: &Scenario, source: &str) -> Result<(), ScenarioError> {
    let ck = Checker { source };
    let p = &s.particles;
    if !(1..=MAX_PARTICLES).contains(&p.count) {
        return Err(ScenarioError::OutOfRange {
            source_name: source.into(),
            key: "particles.count".into(),
            value: p.count.to_string(),
            allowed: format!("1 to {MAX_PARTICLES}"),
        });
    }
    ck.positive("particles.diameter", p.diameter)?;
    if let Some(height) = p.random_height {
        ck.positive("particles.random_height", height)?;
    }
    ck.range("particles.polydispersity", p.polydispersity, (0.0..0.9).contains(&p.polydispersity), "0 <= p < 0.9")?;
    ck.positive("particles.density", p.density)?;
    ck.range("particles.layer_spacing", p.layer_spacing, p.layer_spacing >= 1.0, ">= 1 (largest diameters)")?;
    ck.non_negative("particles.velocity_spread", p.velocity_spread)?;
    ck.range("particles.bottom", p.bottom, true, "a finite height")?;

    if let Some(d) = s.units.diameter_m {
        ck.positive("units.diameter_m", d)?;
    }
    ck.positive("units.gravity_m_s2", s.units.gravity_m_s2)?;

    let d_max = max_diameter(s);
    ck.range("particles.diameter", s.particles.diameter, s.particles.diameter <= 1e6, "> 0 and <= 1e6")?;
    let skin = s.neighbour.skin;
    ck.positive("neighbour.skin", skin)?;
    if skin > MAX_SKIN_DIAMETERS * d_max {
        // The skin is at most ten largest diameters: with the default skin, the particles are
        // what is too small (a diameter of 1e-3 d); a skin the user set is itself too large.
        if skin == crate::scenario::Neighbour::default().skin {
            let smallest = skin / MAX_SKIN_DIAMETERS / (1.0 + p.polydispersity);
            ck.range(
                "particles.diameter",
                p.diameter,
                false,
                &format!(
                    ">= {smallest} with neighbour.skin = {skin} (the skin is at most {MAX_SKIN_DIAMETERS} largest diameters: give a smaller neighbour.skin for smaller particles) and <= 1e6"
                ),
            )?;
        }
        ck.range(
            "neighbour.skin",
            skin,
            false,
            &format!(
                "0 < skin <= {MAX_SKIN_DIAMETERS} largest diameters = {} (particles.diameter = {}, polydispersity {})",
                MAX_SKIN_DIAMETERS * d_max,
                p.diameter,
                p.polydispersity
            ),
        )?;
    }
    let sort_every = s.neighbour.sort_every as f64;
    ck.range("neighbour.sort_every", sort_every, s.neighbour.sort_every <= 1_000_000, "0 (never) to 1000000 builds")?;
    let min_side = 2.0 * (d_max + skin);
    for (key, side) in [("box.lx", s.domain.lx), ("box.ly", s.domain.ly)] {
        ck.range(
            key,
            side,
            side > min_side && side <= MAX_BOX_SIDE * d_max,
            &format!(
                "> 2 x (largest diameter + skin) = {min_side} (the box must be wider than a particle and admit a unique nearest image), and <= {MAX_BOX_SIDE:e} largest diameters"
            ),
        )?;
    }

    let c = &s.contact;
    ck.positive("contact.kn", c.kn)?;
    ck.damping("contact", c.restitution, c.damping, c.gamma_n)?;
    ck.positive("contact.kappa", c.kappa)?;
    ck.non_negative("contact.mu", c.mu)?;
    ck.non_negative("contact.tangential_damping", c.tangential_damping)?;
    ck.non_negative("contact.rolling_friction", c.rolling_friction)?;
    registry.validate(s, &ck)?;

    validate_walls(s, &ck, registry)?;

    let b = &s.base;
    ck.range("base.height", b.height, true, "a finite height")?;
    ck.non_negative("base.amplitude", b.amplitude)?;
    ck.range("base.phase", b.phase, true, "a finite angle in radians")?;
    if b.frequency.is_some() && b.frequency_hz.is_some() {
        return Err(ck.inconsistent("base: give base.frequency (reduced) or base.frequency_hz, not both".into()));
    }
    if let Some(f) = b.frequency {
        ck.non_negative("base.frequency", f)?;
    }
    if let Some(hz) = b.frequency_hz {
        ck.non_negative("base.frequency_hz", hz)?;
        if s.units.diameter_m.is_none() {
            return Err(ck.inconsistent("base.frequency_hz needs units.diameter_m (the particle diameter in metres) to convert hertz to reduced units".into()));
        }
    }
    let frequency = s.base_frequency().unwrap_or(0.0);
    if b.motion.is_none() && b.amplitude > 0.0 && frequency <= 0.0 {
        return Err(ck.inconsistent(format!(
            "base.amplitude = {} but the base frequency is 0: set base.frequency (1/tau) or base.frequency_hz",
            b.amplitude
        )));
    }
    if let Some(kn) = b.kn {
        ck.positive("base.kn", kn)?;
    }
    ck.damping("base", b.restitution, b.damping, b.gamma_n)?;
    if let Some(k) = b.kappa {
        ck.positive("base.kappa", k)?;
    }
    if let Some(mu) = b.mu {
        ck.non_negative("base.mu", mu)?;
    }

    let l = &s.lid;
    let base_top = b.height + s.base_wall_motion().peak_displacement();
    let reach = if b.motion.is_some() { "the largest displacement of base.motion" } else { "base.amplitude" };
    ck.range(
        "lid.height",
        l.height,
        l.height > base_top + d_max,
        &format!("> base.height + {reach} + largest diameter = {}", base_top + d_max),
    )?;
    if let Some(kn) = l.kn {
        ck.positive("lid.kn", kn)?;
    }
    ck.non_negative("gravity.g", s.gravity.g)?;

    // At t = 0 the base is at height + A sin(phase); the first layer must clear it.
    let base_start = b.amplitude * b.phase.sin();
    let lowest_allowed = base_start + 0.5 * d_max;
    if p.bottom <= lowest_allowed {
        return Err(ck.inconsistent(format!(
            "particles.bottom = {}: the lowest layer must start above the base's initial position plus the largest radius (bottom > A sin(phase) + d_max/2 = {lowest_allowed})",
            p.bottom,
        )));
    }

    if s.stages.is_empty() {
        return Err(ck.inconsistent("stages: at least one [[stages]] entry is needed".into()));
    }
    if let Some(interval) = s.output.energy_every_time {
        ck.range(
            "output.energy_every_time",
            interval,
            interval.is_finite() && interval > 0.0,
            "a finite time > 0 (tau)",
        )?;
    }
    for (k, st) in s.stages.iter().enumerate() {
        let key = |field: &str| format!("stages.{k}.{field}");
        if st.until_steady
            && s.output.energy_every_time.is_none()
            && st.energy_every.unwrap_or(s.output.energy_every) == 0
        {
            return Err(ck.inconsistent(format!(
                "stage {k} ('{}'): until_steady watches the energy rows: give it energy_every > 0",
                st.name
            )));
        }
        if let (Some(max), Some(min)) = (st.max_steps, st.steps)
            && st.until_steady
            && max < min
        {
            return Err(ck.inconsistent(format!(
                "stages.{k}.max_steps = {max} is below stages.{k}.steps = {min} (allowed: at least steps) in stage '{}'",
                st.name
            )));
        }
        ck.range(
            &key("dt_over_tc"),
            st.dt_over_tc,
            st.dt_over_tc >= MIN_DT_OVER_TC,
            &format!(">= {MIN_DT_OVER_TC} (dt = t_c/dt_over_tc must be at most t_c/{MIN_DT_OVER_TC})"),
        )?;
        match (st.steps, st.cycles) {
            (Some(_), Some(_)) => {
                return Err(ck.inconsistent(format!("stage {k} ('{}'): give steps or cycles, not both", st.name)));
            }
            (None, None) => {
                return Err(ck.inconsistent(format!("stage {k} ('{}'): give its length as steps or cycles", st.name)));
            }
            (None, Some(cycles)) => {
                ck.positive(&key("cycles"), cycles)?;
                if frequency <= 0.0 || b.amplitude <= 0.0 {
                    return Err(ck.inconsistent(format!(
                        "stage {k} ('{}'): a length in cycles needs a vibrating base (base.amplitude > 0 and base.frequency > 0)",
                        st.name
                    )));
                }
            }
            (Some(steps), None) => {
                if steps == 0 {
                    return Err(ScenarioError::OutOfRange {
                        source_name: source.into(),
                        key: key("steps"),
                        value: "0".into(),
                        allowed: ">= 1".into(),
                    });
                }
            }
        }
        if st.name.is_empty() || st.name.contains([',', '"', '\n', '\r']) {
            return Err(ScenarioError::OutOfRange {
                source_name: source.into(),
                key: format!("stages.{k}.name"),
                value: format!("{:?}", st.name),
                allowed:
                    "a non-empty name without commas, quotes or line breaks (energy.csv writes it unquoted in a column)"
                        .into(),
            });
        }
        if let Some(first) = s.stages[..k].iter().position(|other| other.name == st.name) {
            return Err(ck.inconsistent(format!(
                "stages.{k}.name = \"{}\" repeats the name of stage {first}: stage names must differ (analysis.stages, energy.csv and summary.json name the stages)",
                st.name
            )));
        }
    }
    let every = s.output.progress_every_s;
    ck.range("output.progress_every_s", every, every > 0.0 && every <= 1e6, "0 < seconds <= 1e6")?;
    let a = &s.analysis;
    ck.range(
        "analysis.min_phase_fraction",
        a.min_phase_fraction,
        (0.0..0.5).contains(&a.min_phase_fraction),
        "0 <= fraction < 0.5",
    )?;
    ck.range("analysis.bin_width", a.bin_width, a.bin_width > 0.0 && a.bin_width <= 1e3, "0 < width <= 1000 d")?;
    ck.range(
        "analysis.profile_height",
        a.profile_height,
        a.profile_height >= a.bin_width && a.profile_height / a.bin_width <= 1e6,
        ">= analysis.bin_width and at most 1e6 bins",
    )?;
    ck.range("analysis.cycles_per_block", a.cycles_per_block, a.cycles_per_block > 0.0, "> 0")?;
    ck.range("analysis.phase_bins", a.phase_bins as f64, (1..=1000).contains(&a.phase_bins), "1 to 1000")?;
    for name in &a.stages {
        if !s.stages.iter().any(|st| &st.name == name) {
            let names: Vec<&str> = s.stages.iter().map(|st| st.name.as_str()).collect();
            return Err(ck.inconsistent(format!(
                "analysis.stages names stage '{name}', which does not exist: the stages are {}",
                names.join(", ")
            )));
        }
    }
    let minutes = s.checkpoint.every_minutes;
    ck.range("checkpoint.every_minutes", minutes, (0.0..=1e6).contains(&minutes), "0 (off) to 1e6 minutes")?;
    let limits = &s.limits;
    ck.range(
        "limits.memory_gb",
        limits.memory_gb,
        limits.memory_gb > 0.0 && limits.memory_gb <= crate::limits::MAX_MEMORY_GB,
        &format!("0 < GB <= {:e}", crate::limits::MAX_MEMORY_GB),
    )?;
    ck.range(
        "limits.total_steps",
        limits.total_steps,
        limits.total_steps >= 1.0 && limits.total_steps <= crate::limits::MAX_TOTAL_STEPS,
        &format!("1 to {:e} steps", crate::limits::MAX_TOTAL_STEPS),
    )?;
    crate::limits::check(s, &crate::limits::estimate_with(registry, s), source)
}

#[cfg(test)]
mod rolling_friction_key {
    use crate::build::{base_lsd, lid_law, particle_lsd};
    use crate::scenario::{PRESETS, parse_scenario, preset_text};
    use dem_contact::{ContactModel, ContactState, Vec3};

    /// `[contact] rolling_friction`: 0 by default and then not printed (the presets' resolved
    /// scenario.toml is unchanged); a value given applies to the particles and the base but
    /// not to the lid; out-of-range values are refused naming the key.
    #[test]
    fn default_given_and_refused() {
        for name in PRESETS {
            let s = parse_scenario(preset_text(name).unwrap(), name, &[]).unwrap();
            assert_eq!(s.contact.rolling_friction, 0.0);
            assert!(!s.to_string().contains("rolling_friction"), "{name}");
        }
        let set = ["contact.rolling_friction=0.2".to_string()];
        let s = parse_scenario(preset_text("paper").unwrap(), "paper", &set).unwrap();
        super::validate(&s, "paper").unwrap();
        assert!(s.to_string().contains("rolling_friction = 0.2"));
        assert_eq!(particle_lsd(&s).rolling_friction, 0.2);
        assert_eq!(base_lsd(&s).rolling_friction, 0.2);
        // The lid is smooth: no tangential force and no rolling couple on a spinning contact.
        let mut contact = ContactState::head_on(1e-4, 1.0, 0.5, 1e-5);
        contact.relative_spin = Vec3::new(0.0, 3.0, 0.0);
        contact.slip_velocity = Vec3::new(0.5, 0.0, 0.0);
        let f = lid_law(&s).unwrap().force(&contact, &mut ());
        assert!(!f.has_couple() && f.tangential == Vec3::zeros());
        for bad in ["-0.1", "nan", "inf"] {
            let set = [format!("contact.rolling_friction={bad}")];
            let s = parse_scenario(preset_text("paper").unwrap(), "paper", &set).unwrap();
            let e = super::validate(&s, "paper").unwrap_err().to_string();
            assert!(e.contains("contact.rolling_friction") && e.contains(">= 0"), "{e}");
        }
    }
}
