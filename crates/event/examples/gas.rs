//! The elastic hard-sphere gas of the tests at a size of one's choice, timed: collisions per
//! second of wall time after an equilibration of 10 collisions per particle.
//!
//! `cargo run --release -p dem-event --example gas -- [PER_SIDE (default 19: N = 6859)] [PHI (0.05)] [COLLISIONS (2e6)]`

use dem_contact::WaltonOperator;
use dem_core::Vec3;
use dem_event::{EventBox, EventSimulation, lattice_gas};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let per_side: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(19);
    let phi: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(0.05);
    let collisions: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(2e6);
    let (particles, length) = lattice_gas(per_side, phi, 1);
    let n = particles.len();
    let rule = WaltonOperator::new(1.0, -1.0, 0.0).expect("valid operator");
    let domain = EventBox::periodic(Vec3::new(length, length, length));
    let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), rule, 0.0).expect("valid gas");
    sim.run_events(5 * n as u64);
    let before = sim.counts();
    let start = Instant::now();
    while ((sim.counts().pair_collisions - before.pair_collisions) as f64) < collisions {
        sim.run_events(100_000);
    }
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
}
