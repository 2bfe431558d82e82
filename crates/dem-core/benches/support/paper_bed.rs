//! The fluidised 6400-particle paper bed, shared by the `step` bench and the
//! `paper_bed_throughput` example (included in both with `#[path]`), so the two measure the
//! same system as the LAMMPS benchmark deck of the paper's bed (BENCHMARKS.md, "LAMMPS") with `N = 6400`.
//!
//! 40 × 40 periodic box, 6400 monodisperse spheres (d = m = 1) in four lattice layers 1.5 d
//! apart from z = 0.75, Gaussian velocities of unit spread; LSD contacts (`k_n = 1e8`,
//! `e_n = 0.95`, `κ = 3/4`, `μ = 0.5`); a base vibrating with `A = 0.3 d` at
//! `f = 100 Hz` for `d = 5 mm` (`Γ ≈ 60`); a frictionless elastic lid at 1000 d; gravity
//! `(0, 0, −1)`; skin 0.1 d; `Δt = t_c/10` with the pair contact time `t_c`.

use dem_contact::{ContactModel, LinearSpringDashpot, LsdParameters, NormalDamping};
use dem_core::{LatticeBed, PeriodicBox, PlaneWall, Rng, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;

/// The simulation type of the paper bed.
pub type PaperBed = Simulation<LinearSpringDashpot, VelocityVerlet>;

/// Number of particles.
pub const PARTICLES: usize = 6400;

/// Builds the bed at time 0, as placed (not yet fluidised).
pub fn build() -> PaperBed {
    let domain = PeriodicBox::new(40.0, 40.0);
    let particles = LatticeBed {
        count: PARTICLES,
        diameter: 1.0,
        polydispersity: 0.0,
        density: 6.0 / std::f64::consts::PI,
        bottom: 0.75,
        top: 999.0,
        layer_spacing: 1.5,
        velocity_spread: 1.0,
    }
    .place(&domain, &mut Rng::seed_from(1))
    .expect("the paper bed fits its box");
    let model = LsdParameters::paper().build().expect("paper LSD parameters are valid");
    let lid_model =
        LsdParameters { normal_damping: NormalDamping::Restitution(1.0), friction: 0.0, ..LsdParameters::paper() }
            .build()
            .expect("lid LSD parameters are valid");
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency: 100.0 * (0.005f64 / 9.81).sqrt(), phase: 0.0 },
        model,
    };
    let lid = PlaneWall {
        name: "lid".into(),
        height: 1000.0,
        facing: WallFacing::Down,
        motion: WallMotion::Fixed,
        model: lid_model,
    };
    // Pair contact time: m* = m/2 = 0.5, R* = R/2 = 0.25 (linear law: the speed is ignored).
    let dt = model.contact_time(0.5, 0.25, 0.0) / 10.0;
    // Unsorted (interval 0), as the benches have always measured it.
    Simulation::builder(particles, domain, model)
        .integrator(VelocityVerlet)
        .walls(vec![base, lid])
        .gravity(Vec3::new(0.0, 0.0, -1.0))
        .skin(0.1)
        .time_step(dt)
        .spatial_sort_interval(0)
        .build()
        .expect("the paper bed is a valid simulation")
}

/// What a window of steps saw, summed over its steps.
#[derive(Clone, Copy, Debug, Default)]
pub struct Window {
    /// Steps taken.
    pub steps: u64,
    /// Samples of the counts (one every [`SAMPLE_EVERY`] steps).
    pub samples: u64,
    /// Sum over samples of the particle–particle contacts.
    pub pair_contacts: u64,
    /// Sum over samples of the particle–wall contacts.
    pub wall_contacts: u64,
    /// Sum over samples of the pair-list length.
    pub listed_pairs: u64,
    /// Neighbour-list builds during the window.
    pub rebuilds: u64,
}

impl Window {
    /// Mean particle–particle contacts per step.
    pub fn mean_pair_contacts(&self) -> f64 {
        self.pair_contacts as f64 / self.samples.max(1) as f64
    }

    /// Mean particle–wall contacts per step.
    pub fn mean_wall_contacts(&self) -> f64 {
        self.wall_contacts as f64 / self.samples.max(1) as f64
    }

    /// Mean contacts per particle, `2 × pair contacts / N` (the coordination number).
    pub fn coordination(&self) -> f64 {
        2.0 * self.mean_pair_contacts() / PARTICLES as f64
    }

    /// Mean pair-list entries per particle (LAMMPS's "Ave neighs/atom" for a half list).
    pub fn listed_per_particle(&self) -> f64 {
        self.listed_pairs as f64 / self.samples.max(1) as f64 / PARTICLES as f64
    }

    /// Neighbour-list builds per step.
    pub fn rebuild_rate(&self) -> f64 {
        self.rebuilds as f64 / self.steps.max(1) as f64
    }
}

/// Steps between samples of the contact counts in [`run_window`].
pub const SAMPLE_EVERY: u64 = 10;

/// Advances `steps` steps in runs of [`SAMPLE_EVERY`] (the engine fuses the steps of a run),
/// sampling the contact and pair counts after each run; the means are over the samples.
pub fn run_window(sim: &mut PaperBed, steps: u64) -> Window {
    let builds_before = sim.neighbours().builds();
    let mut w = Window { steps, ..Window::default() };
    let mut done = 0;
    while done < steps {
        let n = SAMPLE_EVERY.min(steps - done);
        sim.run(n).expect("the paper bed stays stable");
        done += n;
        let s = sim.statistics();
        w.pair_contacts += s.pair_contacts as u64;
        w.wall_contacts += s.wall_contacts as u64;
        w.listed_pairs += sim.neighbours().pairs.len() as u64;
        w.samples += 1;
    }
    w.rebuilds = sim.neighbours().builds() - builds_before;
    w
}

/// Total translational kinetic energy, rotational kinetic energy, centre-of-mass height and
/// highest centre, as LAMMPS's thermo columns `ke c_rke v_zcm c_zmx`.
pub fn thermo(sim: &PaperBed) -> (f64, f64, f64, f64) {
    let ps = sim.particles();
    let mut ke = 0.0;
    let mut rke = 0.0;
    let mut mz = 0.0;
    let mut mass = 0.0;
    let mut zmax = f64::NEG_INFINITY;
    for p in ps {
        let m = p.mass();
        ke += 0.5 * m * p.velocity.norm_squared();
        rke += 0.5 * p.angular_velocity.norm_squared() / p.inverse_inertia;
        mz += m * p.position.z;
        mass += m;
        zmax = zmax.max(p.position.z);
    }
    (ke, rke, mz / mass, zmax)
}
