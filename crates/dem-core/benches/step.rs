//! Criterion benchmark of the step loop on the fluidised 6400-particle paper bed, one thread.
//!
//! The bed (see `support/paper_bed.rs`) is spun up first, as in the LAMMPS protocol
//! (the LAMMPS benchmark deck, BENCHMARKS.md: 200 000 steps), so that the measured steps see the
//! fluidised state: about 0.5 listed pairs per particle, a handful of contacts and a
//! neighbour rebuild every ~200 steps. The diagnostics of a short window after the spin-up
//! are printed to stderr. Criterion then times batches of [`BATCH`] steps; its throughput
//! (`elem/s`) is particle-steps per second, `6400 × steps / seconds`.
//!
//! ```text
//! cargo bench -p dem-core --bench step
//! DEM_BENCH_SPINUP=50000 cargo bench -p dem-core --bench step   # shorter spin-up
//! ```
//!
//! Under `cargo test --benches` (criterion's test mode: each routine once) the spin-up is
//! cut to [`TEST_SPINUP`] steps, so the test suite stays fast.

#[path = "support/paper_bed.rs"]
mod paper_bed;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use paper_bed::{PARTICLES, PaperBed};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Steps per measured iteration.
const BATCH: u64 = 100;
/// Spin-up steps when benchmarking (the LAMMPS protocol's).
const SPINUP: u64 = 200_000;
/// Spin-up steps in criterion's test mode.
const TEST_SPINUP: u64 = 1_000;
/// Steps of the diagnostic window after the spin-up.
const DIAGNOSTIC_STEPS: u64 = 10_000;

/// True when criterion will measure (`cargo bench`), false in its test mode
/// (`cargo test --benches`, `cargo bench -- --test`).
fn benchmarking() -> bool {
    let args: Vec<String> = std::env::args().collect();
    args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--test")
}

fn spun_up_bed() -> PaperBed {
    let spinup = match std::env::var("DEM_BENCH_SPINUP") {
        Ok(s) => s.parse().expect("DEM_BENCH_SPINUP must be a number of steps"),
        Err(_) if benchmarking() => SPINUP,
        Err(_) => TEST_SPINUP,
    };
    let mut sim = paper_bed::build();
    let start = Instant::now();
    sim.run(spinup).expect("the paper bed stays stable");
    let spun = start.elapsed().as_secs_f64();
    let window = if benchmarking() { DIAGNOSTIC_STEPS } else { BATCH };
    let start = Instant::now();
    let w = paper_bed::run_window(&mut sim, window);
    let seconds = start.elapsed().as_secs_f64();
    let (_, _, zcm, _) = paper_bed::thermo(&sim);
    eprintln!(
        "paper bed: spun up {spinup} steps in {spun:.1} s; next {window} steps: {:.3e} particle-steps/s, \
         {:.2} pair contacts/step ({:.4} contacts per particle), {:.2} wall contacts/step, \
         {:.3} listed pairs per particle, {} rebuilds ({:.2} per 1000 steps), z_cm = {zcm:.2}",
        PARTICLES as f64 * window as f64 / seconds,
        w.mean_pair_contacts(),
        w.coordination(),
        w.mean_wall_contacts(),
        w.listed_per_particle(),
        w.rebuilds,
        1000.0 * w.rebuild_rate(),
    );
    sim
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper_bed_6400");
    group.throughput(Throughput::Elements(PARTICLES as u64 * BATCH));
    group.sample_size(20);
    group.warm_up_time(Duration::from_secs(3));
    group.measurement_time(Duration::from_secs(15));
    // Spun up lazily, so that a filter which skips this benchmark skips the spin-up too.
    let mut sim: Option<PaperBed> = None;
    group.bench_function(format!("{BATCH}_steps"), |b| {
        let sim = sim.get_or_insert_with(spun_up_bed);
        b.iter(|| black_box(&mut *sim).run(BATCH).expect("the paper bed stays stable"));
    });
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
