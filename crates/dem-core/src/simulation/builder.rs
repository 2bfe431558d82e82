//! Assembling a [`Simulation`]: the particles, the box and the contact law are required; the
//! rest has defaults ([`SimulationBuilder`]).

use super::{SetupError, Simulation};
use crate::Vec3;
use crate::boundary::{Boundary, PlaneWall};
use crate::domain::PeriodicBox;
use crate::particle::Particle;
use dem_contact::ContactModel;
use dem_integrators::{Integrator, VelocityVerlet};

/// Default gravitational acceleration (length/time²): `(0, 0, −1)`, that is `g = 1` downwards
/// in the reduced units of this project (lengths in particle diameters `d`, times in
/// `√(d/g)`). A program in SI units sets `(0, 0, −9.81)` with
/// [`SimulationBuilder::gravity`].
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -1.0];

/// Default Verlet skin as a fraction of the largest particle diameter (dimensionless): the
/// skin is `0.1 × 2 R_max` (length), 0.1 d for monodisperse spheres of diameter `d`.
pub const DEFAULT_SKIN_FRACTION: f64 = 0.1;

/// Default time steps per contact time (dimensionless): `Δt = t_c/50`, with `t_c` the shortest
/// contact time of the set-up ([`SimulationBuilder::build`]). About 50 steps per contact is
/// the usual recommendation for soft-sphere DEM; the `dem` presets use `t_c/10` to fluidise a
/// bed and `t_c/100` to measure it.
pub const DEFAULT_STEPS_PER_CONTACT: f64 = 50.0;

/// Default impact speed at which the default time step's contact time is evaluated
/// (length/time): 1, that is `√(g d)` in reduced units. Only speed-dependent laws (Hertz)
/// read it; linear laws ignore it.
pub const DEFAULT_IMPACT_SPEED: f64 = 1.0;

/// Default re-sorting interval (neighbour-list builds): every 20th build re-orders the
/// particles in memory by cell, as the `dem` tool does by default (`neighbour.sort_every`).
pub const DEFAULT_SORT_INTERVAL: u64 = 20;

/// Builds a [`Simulation`] from what it needs (the particles, the periodic box and the particle
/// contact law) and what users rarely set, with these defaults:
///
/// | setting | default | method |
/// |---|---|---|
/// | integrator | [`VelocityVerlet`] | [`integrator`](Self::integrator) |
/// | walls | none | [`wall`](Self::wall), [`walls`](Self::walls) |
/// | gravity (length/time²) | `(0, 0, −1)` ([`DEFAULT_GRAVITY`]) | [`gravity`](Self::gravity) |
/// | Verlet skin (length) | 0.1 × the largest diameter ([`DEFAULT_SKIN_FRACTION`]) | [`skin`](Self::skin) |
/// | time step (time) | `t_c/50` ([`DEFAULT_STEPS_PER_CONTACT`]) | [`time_step`](Self::time_step) |
/// | impact speed of `t_c` (length/time) | 1 ([`DEFAULT_IMPACT_SPEED`]) | [`impact_speed`](Self::impact_speed) |
/// | threads | 1 | [`threads`](Self::threads) |
/// | spatial sort interval (builds) | 20 ([`DEFAULT_SORT_INTERVAL`]) | [`spatial_sort_interval`](Self::spatial_sort_interval) |
///
/// The box has no default: its periodic lengths set the packing of the bed and cannot be
/// derived from the particles.
///
/// ```
/// use dem_contact::LsdParameters;
/// use dem_core::{Particle, PeriodicBox, PlaneWall, Simulation, Vec3, WallFacing, WallMotion};
///
/// let model = LsdParameters::paper().build().unwrap();
/// let base = PlaneWall { name: "base".into(), height: 0.0, facing: WallFacing::Up,
///                        motion: WallMotion::Fixed, model };
/// let particles = vec![Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 0.6), Vec3::zeros(), 0.5, 1.0)];
/// let mut sim = Simulation::builder(particles, PeriodicBox::new(5.0, 5.0), model)
///     .wall(base)
///     .time_step(1e-5)
///     .build()
///     .unwrap();
/// sim.run(1000).unwrap();
/// assert!(sim.particles()[0].position.z < 0.6); // it fell under the default gravity
/// assert_eq!(sim.gravity(), Vec3::new(0.0, 0.0, -1.0));
/// assert_eq!(sim.neighbours().skin(), 0.1); // 0.1 × the diameter 1
/// ```
#[derive(Clone, Debug)]
pub struct SimulationBuilder<M: ContactModel, I: Integrator = VelocityVerlet, B: Boundary = PlaneWall<M>> {
    particles: Vec<Particle>,
    domain: PeriodicBox,
    model: M,
    integrator: I,
    walls: Vec<B>,
    gravity: Vec3,
    skin: Option<f64>,
    time_step: Option<f64>,
    impact_speed: f64,
    threads: usize,
    sort_interval: u64,
    energy_ledger: bool,
}

impl<M: ContactModel> Simulation<M, VelocityVerlet> {
    /// A builder for a simulation of `particles` in the periodic box `domain` with the particle
    /// contact law `model`; every other setting has a default ([`SimulationBuilder`]).
    pub fn builder(particles: Vec<Particle>, domain: PeriodicBox, model: M) -> SimulationBuilder<M, VelocityVerlet> {
        SimulationBuilder::new(particles, domain, model)
    }
}

impl<M: ContactModel> SimulationBuilder<M, VelocityVerlet> {
    /// A builder for a simulation of `particles` in the periodic box `domain` with the particle
    /// contact law `model`, every other setting at its default (type docs).
    pub fn new(particles: Vec<Particle>, domain: PeriodicBox, model: M) -> Self {
        Self {
            particles,
            domain,
            model,
            integrator: VelocityVerlet,
            walls: Vec::new(),
            gravity: Vec3::from(DEFAULT_GRAVITY),
            skin: None,
            time_step: None,
            impact_speed: DEFAULT_IMPACT_SPEED,
            threads: 1,
            sort_interval: DEFAULT_SORT_INTERVAL,
            energy_ledger: false,
        }
    }
}

impl<M: ContactModel, I: Integrator, B: Boundary> SimulationBuilder<M, I, B> {
    /// Steps with `integrator` instead of [`VelocityVerlet`].
    pub fn integrator<J: Integrator>(self, integrator: J) -> SimulationBuilder<M, J, B> {
        self.retyped(|_, walls| (integrator, walls))
    }

    /// This builder with the integrator and the walls that `parts` makes of the current ones
    /// (of other types, perhaps), every other setting kept.
    fn retyped<J: Integrator, C: Boundary>(
        self,
        parts: impl FnOnce(I, Vec<B>) -> (J, Vec<C>),
    ) -> SimulationBuilder<M, J, C> {
        let (integrator, walls) = parts(self.integrator, self.walls);
        SimulationBuilder {
            particles: self.particles,
            domain: self.domain,
            model: self.model,
            integrator,
            walls,
            gravity: self.gravity,
            skin: self.skin,
            time_step: self.time_step,
            impact_speed: self.impact_speed,
            threads: self.threads,
            sort_interval: self.sort_interval,
            energy_ledger: self.energy_ledger,
        }
    }

    /// Adds a wall after those already given (walls are indexed in the order given), of the
    /// builder's boundary type (horizontal [`PlaneWall`]s of the particle law unless
    /// [`walls`](Self::walls) chose another).
    pub fn wall(mut self, wall: B) -> Self {
        self.walls.push(wall);
        self
    }

    /// Replaces the walls by `walls` (default: none), of any [`Boundary`] type: the
    /// simulation is built for that type, so its geometry and contact law are inlined into
    /// the force loop. Boundaries of several kinds go in one enum ([`crate::AnyWall`]).
    pub fn walls<C: Boundary>(self, walls: Vec<C>) -> SimulationBuilder<M, I, C> {
        self.retyped(|integrator, _| (integrator, walls))
    }

    /// Gravitational acceleration (length/time²; default [`DEFAULT_GRAVITY`]).
    pub fn gravity(mut self, gravity: Vec3) -> Self {
        self.gravity = gravity;
        self
    }

    /// Verlet skin (length; default [`DEFAULT_SKIN_FRACTION`] × the largest diameter): pairs
    /// closer than `R_i + R_j + skin` are listed, and the list is rebuilt when a particle has
    /// moved half the skin. Must be finite and > 0.
    pub fn skin(mut self, skin: f64) -> Self {
        self.skin = Some(skin);
        self
    }

    /// Time step (time; default `t_c/`[`DEFAULT_STEPS_PER_CONTACT`], see
    /// [`build`](Self::build)). Must be finite and > 0.
    pub fn time_step(mut self, dt: f64) -> Self {
        self.time_step = Some(dt);
        self
    }

    /// Impact speed (length/time) at which the contact time of the default time step is
    /// evaluated (default [`DEFAULT_IMPACT_SPEED`]); unused with [`time_step`](Self::time_step).
    pub fn impact_speed(mut self, speed: f64) -> Self {
        self.impact_speed = speed;
        self
    }

    /// Keeps the energy ledger from time 0 (default: off): the work of each wall and of the
    /// normal and tangential contact forces, and what the springs store
    /// ([`Simulation::energy_ledger`], module docs of `simulation::ledger`). The step loop
    /// with the ledger is a second compiled copy; without it, a run executes exactly the code
    /// it would without this option. At most [`MAX_LEDGER_WALLS`](super::MAX_LEDGER_WALLS) walls.
    pub fn energy_ledger(mut self, on: bool) -> Self {
        self.energy_ledger = on;
        self
    }

    /// Threads to step on: 1 (default) or 2 ([`Simulation::set_threads`]).
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Re-sort the particles in memory every `builds`-th neighbour-list build (0: never,
    /// which keeps the particles in the order given; default [`DEFAULT_SORT_INTERVAL`]:
    /// [`Simulation::set_spatial_sort_interval`]).
    pub fn spatial_sort_interval(mut self, builds: u64) -> Self {
        self.sort_interval = builds;
        self
    }

    /// The skin [`build`](Self::build) will use (length): the one given, else
    /// [`DEFAULT_SKIN_FRACTION`] × the largest diameter (0 without particles).
    pub fn resolved_skin(&self) -> f64 {
        self.skin.unwrap_or_else(|| DEFAULT_SKIN_FRACTION * (2.0 * crate::neighbour::max_radius(&self.particles)))
    }

    /// The shortest contact time of the set-up (time): the particle law's for the smallest
    /// effective mass and radius a pair can have (`m_min/2`, `R_min/2`), and each wall law's
    /// for the lightest and the smallest particle (`m_min`, `R_min`), at the impact speed of
    /// [`impact_speed`](Self::impact_speed). Infinite without particles, for an overdamped
    /// law, or for a Hertz law at speed 0.
    pub fn contact_time(&self) -> f64 {
        let mass = self.particles.iter().map(Particle::mass).fold(f64::INFINITY, f64::min);
        let radius = self.particles.iter().map(|p| p.radius).fold(f64::INFINITY, f64::min);
        if self.particles.is_empty() {
            return f64::INFINITY;
        }
        let speed = self.impact_speed;
        self.walls.iter().fold(self.model.contact_time(0.5 * mass, 0.5 * radius, speed), |t, wall| {
            t.min(wall.law().contact_time(mass, radius, speed))
        })
    }

    /// The time step [`build`](Self::build) will use (time): the one given, else
    /// [`contact_time`](Self::contact_time)` / `[`DEFAULT_STEPS_PER_CONTACT`]; an error if
    /// none is given and the contact time is not finite and positive.
    pub fn resolved_time_step(&self) -> Result<f64, SetupError> {
        if let Some(dt) = self.time_step {
            return Ok(dt);
        }
        let contact_time = self.contact_time();
        if contact_time > 0.0 && contact_time.is_finite() {
            Ok(contact_time / DEFAULT_STEPS_PER_CONTACT)
        } else {
            Err(SetupError::NoTimeStep { contact_time, impact_speed: self.impact_speed })
        }
    }

    /// Assembles the simulation at time 0 and computes the initial forces (from fresh contact
    /// histories, which this does not advance). Positions are wrapped into the box.
    ///
    /// Fails on a setting out of range (named, with its value and what is allowed), on two
    /// particles sharing an id, on a box too small for the neighbour cutoff, on a time step
    /// that cannot be derived ([`SetupError::NoTimeStep`]), when the second thread cannot be
    /// started, and on an initial state that is already unstable (an overlap beyond
    /// [`crate::MAX_OVERLAP_FRACTION`], a particle behind a wall).
    pub fn build(self) -> Result<Simulation<M, I, B>, SetupError> {
        let skin = self.resolved_skin();
        let dt = self.resolved_time_step()?;
        let mut sim = Simulation::assemble(
            self.particles,
            self.domain,
            self.model,
            self.integrator,
            self.walls,
            self.gravity,
            skin,
            dt,
        )?;
        sim.set_spatial_sort_interval(self.sort_interval);
        sim.set_threads(self.threads)?;
        if self.energy_ledger {
            sim.start_energy_ledger()?;
        }
        Ok(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{WallFacing, WallMotion};
    use dem_contact::{LinearSpringDashpot, LsdParameters, NormalDamping};
    use std::f64::consts::PI;

    fn sphere(id: u64, x: f64, radius: f64, mass: f64) -> Particle {
        Particle::solid_sphere(id, Vec3::new(x, 5.0, 5.0), Vec3::zeros(), radius, mass)
    }

    /// Undamped LSD with normal stiffness `kn`: `t_c = π √(m*/k_n)`.
    fn elastic(kn: f64) -> LinearSpringDashpot {
        LsdParameters {
            normal_stiffness: kn,
            normal_damping: NormalDamping::Restitution(1.0),
            ..LsdParameters::paper()
        }
        .build()
        .unwrap()
    }

    #[test]
    fn defaults_are_the_documented_ones() {
        let model = elastic(1.0e4);
        let particles = vec![sphere(0, 2.0, 0.5, 1.0), sphere(1, 5.0, 0.75, 2.0)];
        let sim: Simulation<LinearSpringDashpot, VelocityVerlet> =
            Simulation::builder(particles, PeriodicBox::new(10.0, 10.0), model).build().unwrap();
        assert_eq!(sim.gravity(), Vec3::new(0.0, 0.0, -1.0));
        // 0.1 × the largest diameter, 1.5.
        assert_eq!(sim.neighbours().skin(), 0.1 * 1.5);
        assert!(sim.walls().is_empty());
        assert_eq!(sim.threads(), 1);
        assert_eq!(sim.spatial_sort_interval(), 20);
        // t_c/50 for the lightest pair: m* = m_min/2 = 0.5, t_c = π √(0.5/1e4).
        let t_c = PI * (0.5f64 / 1.0e4).sqrt();
        assert!((sim.time_step() - t_c / 50.0).abs() < 1e-15 * t_c, "{} {}", sim.time_step(), t_c / 50.0);
        assert_eq!(sim.time(), 0.0);
        assert_eq!(sim.step_count(), 0);
    }

    #[test]
    fn a_stiffer_wall_sets_the_default_time_step() {
        let particles = vec![sphere(0, 2.0, 0.5, 1.0)];
        let wall = PlaneWall {
            name: "base".into(),
            height: 0.0,
            facing: WallFacing::Up,
            motion: WallMotion::Fixed,
            model: elastic(1.0e6),
        };
        let builder = SimulationBuilder::new(particles, PeriodicBox::new(10.0, 10.0), elastic(1.0e4)).wall(wall);
        // The wall contact (m = 1, k = 1e6) is shorter than the pair's (m* = 1/2, k = 1e4).
        let t_c = PI * (1.0f64 / 1.0e6).sqrt();
        assert!((builder.contact_time() - t_c).abs() < 1e-15 * t_c);
        let sim = builder.build().unwrap();
        assert!((sim.time_step() - t_c / 50.0).abs() < 1e-15 * t_c);
        assert_eq!(sim.walls()[0].name, "base");
    }

    #[test]
    fn settings_override_the_defaults() {
        let particles = vec![sphere(0, 2.0, 0.5, 1.0), sphere(1, 5.0, 0.5, 1.0)];
        let sim = Simulation::builder(particles, PeriodicBox::new(10.0, 10.0), elastic(1.0e4))
            .gravity(Vec3::new(0.0, 0.0, -9.81))
            .skin(0.3)
            .time_step(1e-3)
            .threads(2)
            .spatial_sort_interval(0)
            .integrator(VelocityVerlet)
            .build()
            .unwrap();
        assert_eq!(sim.gravity(), Vec3::new(0.0, 0.0, -9.81));
        assert_eq!(sim.neighbours().skin(), 0.3);
        assert_eq!(sim.time_step(), 1e-3);
        assert_eq!(sim.threads(), 2);
        assert_eq!(sim.spatial_sort_interval(), 0);
    }

    #[test]
    fn bad_settings_are_named() {
        let make =
            || SimulationBuilder::new(vec![sphere(0, 2.0, 0.5, 1.0)], PeriodicBox::new(10.0, 10.0), elastic(1.0e4));
        let message = |b: SimulationBuilder<LinearSpringDashpot>| b.build().unwrap_err().to_string();
        assert_eq!(message(make().time_step(-1.0)), "dt = -1 is out of range: a finite value > 0");
        assert_eq!(message(make().skin(f64::NAN)), "skin = NaN is out of range: a finite value > 0");
        assert_eq!(message(make().threads(3)), "threads = 3 is out of range: 1 or 2");
        // No particles: no contact time to derive a time step from.
        let empty = SimulationBuilder::new(Vec::new(), PeriodicBox::new(10.0, 10.0), elastic(1.0e4));
        assert!(matches!(empty.clone().build(), Err(SetupError::NoTimeStep { .. })));
        assert!(empty.time_step(1e-3).skin(0.1).build().is_ok());
    }
}
