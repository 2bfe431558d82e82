//! Criterion benchmarks of the parts of a step, on two recorded states of the 6400-particle
//! paper bed (one thread):
//!
//! * `dilute`: the fluidised bed after a spin-up (default 200 000 steps, as in the LAMMPS
//!   protocol; `DEM_BENCH_SPINUP` overrides): about 0.5 listed pairs and 0.001 contacts per
//!   particle;
//! * `dense`: four touching square layers (6400 spheres) at rest on the base at rest
//!   (frictional, e_n = 0.95), settled for 20 000 steps: a resting packing with several
//!   contacts per particle.
//!
//! For each: `step` (100 fused steps: integration, gravity, walls, pairs, rebuilds as needed),
//! `forces` (the force computation alone, [`dem_core::Simulation::recompute_forces`]: gravity,
//! walls, pairs without advancing the springs), `rebuild` (one neighbour-list build, cell grid
//! and history carry-over, on a clone of the list). Throughput (`elem/s`) is particle-steps
//! (or particle-builds) per second.
//!
//! ```text
//! cargo bench -p dem-core --bench pieces
//! ```

#[path = "support/paper_bed.rs"]
#[allow(dead_code)] // the diagnostics window of the support module is used by the other bench
mod paper_bed;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_core::{LatticeBed, Rng, WallMotion};
use paper_bed::{PARTICLES, PaperBed};
use std::hint::black_box;
use std::time::Duration;

const BATCH: u64 = 100;

fn benchmarking() -> bool {
    let args: Vec<String> = std::env::args().collect();
    args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--test")
}

fn spinup() -> u64 {
    match std::env::var("DEM_BENCH_SPINUP") {
        Ok(s) => s.parse().expect("DEM_BENCH_SPINUP must be a number of steps"),
        Err(_) if benchmarking() => 200_000,
        Err(_) => 1_000,
    }
}

fn dilute() -> PaperBed {
    let mut sim = paper_bed::build();
    sim.run(spinup()).expect("the paper bed stays stable");
    sim
}

fn dense() -> PaperBed {
    let sim = paper_bed::build();
    // Four touching layers at rest on a base at rest: gravity compresses them into a resting
    // packing with several contacts per particle.
    let particles = LatticeBed {
        count: PARTICLES,
        diameter: 1.0,
        polydispersity: 0.0,
        density: 6.0 / std::f64::consts::PI,
        bottom: 0.5,
        top: 999.0,
        layer_spacing: 1.0,
        velocity_spread: 0.0,
    }
    .place(sim.domain(), &mut Rng::seed_from(1))
    .expect("the dense bed fits its box");
    let walls = sim
        .walls()
        .iter()
        .cloned()
        .map(|mut w| {
            w.motion = WallMotion::Fixed;
            w
        })
        .collect();
    let mut settled = PaperBed::builder(particles, *sim.domain(), *sim.model())
        .integrator(dem_integrators::VelocityVerlet)
        .walls(walls)
        .gravity(sim.gravity())
        .skin(0.1)
        .time_step(sim.time_step())
        .spatial_sort_interval(0)
        .build()
        .expect("a valid bed");
    settled.run(if benchmarking() { 20_000 } else { 500 }).expect("the settling bed stays stable");
    settled
}

fn describe(name: &str, sim: &PaperBed) {
    eprintln!(
        "{name}: {} listed pairs ({:.3} per particle), {} pair and {} wall contacts",
        sim.neighbours().pairs.len(),
        sim.neighbours().pairs.len() as f64 / PARTICLES as f64,
        sim.statistics().pair_contacts,
        sim.statistics().wall_contacts
    );
}

fn pieces(c: &mut Criterion) {
    for (name, make) in [("dilute", dilute as fn() -> PaperBed), ("dense", dense)] {
        let mut group = c.benchmark_group(format!("paper_bed_6400_{name}"));
        group.sample_size(20);
        group.warm_up_time(Duration::from_secs(2));
        group.measurement_time(Duration::from_secs(8));
        let mut state: Option<PaperBed> = None;
        group.throughput(Throughput::Elements(PARTICLES as u64 * BATCH));
        group.bench_function(format!("step_{BATCH}"), |b| {
            let sim = state.get_or_insert_with(|| {
                let s = make();
                describe(name, &s);
                s
            });
            b.iter(|| black_box(&mut *sim).run(BATCH).expect("stable"));
        });
        group.throughput(Throughput::Elements(PARTICLES as u64));
        group.bench_function("forces", |b| {
            let sim = state.get_or_insert_with(make);
            b.iter(|| black_box(&mut *sim).recompute_forces().expect("stable"));
        });
        group.bench_function("rebuild", |b| {
            let sim = state.get_or_insert_with(make);
            let mut list = sim.neighbours().clone();
            let particles = sim.particles().to_vec();
            let domain = *sim.domain();
            b.iter(|| black_box(&mut list).rebuild(&particles, &domain));
        });
        group.finish();
    }
}

criterion_group!(benches, pieces);
criterion_main!(benches);
