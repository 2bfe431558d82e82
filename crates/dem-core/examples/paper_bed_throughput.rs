//! Throughput of the fluidised 6400-particle paper bed on one thread, measured the way the
//! project measures LAMMPS (the benchmark deck of BENCHMARKS.md): spin up, then time a run and
//! report `particle-steps/s = N × steps / seconds`.
//!
//! ```text
//! cargo run --release -p dem-core --example paper_bed_throughput [-- SPINUP STEPS]
//! ```
//!
//! Defaults: 200 000 spin-up steps, 50 000 timed steps (the LAMMPS protocol).

#[path = "../benches/support/paper_bed.rs"]
mod paper_bed;

use paper_bed::{PARTICLES, PaperBed};
use std::time::Instant;

fn print_thermo(sim: &PaperBed) {
    let (ke, rke, zcm, zmax) = paper_bed::thermo(sim);
    println!(
        "step {:>7}  t {:>9.5}  ke {:>12.4}  rke {:>10.4}  zcm {:>8.4}  zmax {:>8.4}  pairs {:>5}  listed {:>5}  builds {}",
        sim.step_count(),
        sim.time(),
        ke,
        rke,
        zcm,
        zmax,
        sim.statistics().pair_contacts,
        sim.neighbours().pairs.len(),
        sim.neighbours().builds()
    );
}

fn report(label: &str, steps: u64, seconds: f64, w: &paper_bed::Window) {
    println!("{label}: {steps} steps in {seconds:.3} s");
    println!("  particle-steps/s          {:.4e}", PARTICLES as f64 * steps as f64 / seconds);
    println!("  time per step             {:.3} ms", 1e3 * seconds / steps as f64);
    println!(
        "  mean pair contacts/step   {:.2}  ({:.4} contacts per particle, 2 x pairs / N)",
        w.mean_pair_contacts(),
        w.coordination()
    );
    println!("  mean wall contacts/step   {:.2}", w.mean_wall_contacts());
    println!("  mean listed pairs/particle {:.4}", w.listed_per_particle());
    println!(
        "  neighbour rebuilds        {}  ({:.4} per step, every {:.1} steps)",
        w.rebuilds,
        w.rebuild_rate(),
        1.0 / w.rebuild_rate()
    );
}

fn main() {
    let args: Vec<u64> =
        std::env::args().skip(1).map(|a| a.parse().expect("arguments: SPINUP STEPS (integers)")).collect();
    let spinup = args.first().copied().unwrap_or(200_000);
    let steps = args.get(1).copied().unwrap_or(50_000);

    let mut sim = paper_bed::build();
    println!("paper bed: N = {PARTICLES}, dt = {:.6e}, spin-up {spinup} steps, timed {steps} steps", sim.time_step());
    print_thermo(&sim);

    let thermo_every = 25_000;
    let start = Instant::now();
    let mut spun = paper_bed::Window::default();
    let mut done = 0;
    while done < spinup {
        let chunk = thermo_every.min(spinup - done);
        let w = paper_bed::run_window(&mut sim, chunk);
        spun.steps += w.steps;
        spun.samples += w.samples;
        spun.pair_contacts += w.pair_contacts;
        spun.wall_contacts += w.wall_contacts;
        spun.listed_pairs += w.listed_pairs;
        spun.rebuilds += w.rebuilds;
        done += chunk;
        print_thermo(&sim);
    }
    if spinup > 0 {
        report("spin-up", spinup, start.elapsed().as_secs_f64(), &spun);
    }

    let start = Instant::now();
    let timed = paper_bed::run_window(&mut sim, steps);
    let seconds = start.elapsed().as_secs_f64();
    print_thermo(&sim);
    report("timed run", steps, seconds, &timed);
}
