//! The elastic hard-sphere gas of the tests at a size of one's choice, timed: collisions per
//! second of wall time after an equilibration.
//!
//! `cargo run --release -p dem-event --example gas -- [PER_SIDE (default 19: N = 6859)] [PHI (0.05)] [COLLISIONS (2e6)] [EQUILIBRATION]`
//!
//! The equilibration is 5 N events, or EQUILIBRATION collisions per particle where given.
//!
//! `PER_SIDE` as `n=N` places exactly N spheres on an FCC lattice instead ([`dem_event::fcc_gas`],
//! the start of `dem bench --model walton --gas`).

use dem_contact::WaltonOperator;
use dem_core::Vec3;
use dem_event::{EventBox, EventSimulation, fcc_gas, lattice_gas};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let phi: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(0.05);
    let collisions: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(2e6);
    let (particles, length) = match args.first().and_then(|a| a.strip_prefix("n=")) {
        Some(n) => fcc_gas(n.parse().expect("n=N: a count"), phi, 1).expect("an FCC start at this phi"),
        None => lattice_gas(args.first().and_then(|a| a.parse().ok()).unwrap_or(19), phi, 1),
    };
    let n = particles.len();
    let rule = WaltonOperator::new(1.0, -1.0, 0.0).expect("valid operator");
    let domain = EventBox::periodic(Vec3::new(length, length, length));
    let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), rule, 0.0).expect("valid gas");
    match args.get(3).and_then(|a| a.parse::<u64>().ok()) {
        // EQUILIBRATION collisions per particle (two particles each).
        Some(per_particle) => {
            while sim.counts().pair_collisions < per_particle * n as u64 / 2 {
                sim.run_events(10_000);
            }
        }
        None => {
            sim.run_events(5 * n as u64);
        }
    }
    let before = sim.counts();
    let start = Instant::now();
    timed(&mut sim, before.pair_collisions + collisions as u64);
    let wall = start.elapsed().as_secs_f64();
    let after = sim.counts();
    let pairs = (after.pair_collisions - before.pair_collisions) as f64;
    let events = (after.events() - before.events()) as f64;
    println!(
        "N = {n}, phi = {phi}: {:.3e} collisions/s, {:.3e} events/s ({:.2} cell crossings per collision, {:.2} stale pops per event), {wall:.2} s",
        pairs / wall,
        events / wall,
        (after.cell_crossings - before.cell_crossings) as f64 / pairs,
        (after.stale - before.stale) as f64 / events
    );
    println!("timed: {events} events, {pairs} collisions");
}

/// The timed run, to `until` pair collisions in all; apart so that a profiler can count it
/// alone (`valgrind --tool=callgrind --collect-atstart=no --toggle-collect='gas::timed'`).
#[inline(never)]
fn timed(sim: &mut EventSimulation<WaltonOperator>, until: u64) {
    while sim.counts().pair_collisions < until {
        sim.run_events(10_000);
    }
}
