//! `dem`: discrete-element simulation of granular matter from the command line.

use clap::{Parser, Subcommand};

/// jemalloc, configured (`.cargo/config.toml`) to back its memory with transparent huge
/// pages: on a bed larger than the L2 cache the step streams the particle records, and with
/// 4 KiB pages it also missed the TLB every 27 records (BENCHMARKS.md).
#[cfg(all(target_os = "linux", not(target_env = "msvc")))]
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;
use dem_cli::bench::{BenchOptions, GAS_EQUILIBRATION, GasBenchOptions, run_bench, run_gas_bench};

use dem_cli::collide::{
    Impact, ModelArgs, ModelChoice, collide_once, convergence, convergence_changes, convergence_csv, history_csv,
    sweep, sweep_compare, sweep_csv, write_convergence_figures, write_sweep_figures,
};
use dem_cli::load_scenario;
use dem_cli::output::atomic_write;
use dem_cli::progress_bar::TerminalProgress;
use dem_cli::signals::{self, StopRequest};
use dem_core::Vec3;
use dem_scenario::driver::{self, Fresh, default_out, signal_of};
use dem_scenario::progress::{Progress, Quiet};
use dem_scenario::registry::Registry;
use dem_scenario::run::{RunControl, RunSummary};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "dem", version, about = "Soft-sphere DEM of vibrated granular beds")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario (the built-in `default` one if no FILE or --preset is given).
    Run(RunArgs),
    /// One binary collision (or `collide sweep`): beta, psi1, psi2, X, the regime and more.
    Collide(Box<CollideArgs>),
    /// Analyse the dumps of a run (DIR) or one dump file: profiles, distributions, collisions,
    /// summary.json and figures.
    Analyze(Box<dem_cli::analyze::AnalyzeArgs>),
    /// Throughput of the paper's bed (the LAMMPS benchmark protocol): particle-steps per second;
    /// with --model walton --gas, of the event-driven hard-sphere gas: collisions per second.
    Bench(BenchArgs),
    /// The kappa study: a grid of runs (kappa x mu) in parallel, resumable, with a report.
    Study(Box<dem_cli::study::StudyArgs>),
}

#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// Particles (box side 40 sqrt(N/6400) d, four layers).
    #[arg(long, default_value_t = 6400)]
    n: usize,
    /// Spin-up steps before timing.
    #[arg(long, default_value_t = 200_000)]
    spinup: u64,
    /// Timed steps.
    #[arg(long, default_value_t = 50_000)]
    steps: u64,
    /// Time step of the spin-up as t_c/N (default: that of the timed run, as the LAMMPS deck
    /// does; set 10 with `--dt-over-tc 100` to time t_c/100 steps on the fluidised bed).
    #[arg(long)]
    spinup_dt_over_tc: Option<f64>,
    /// Stepping threads: 1 or 2 (two blocks of particles stepped at once; bit-identical).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Verlet skin (d); 0.1 in the LAMMPS deck.
    #[arg(long, default_value_t = 0.1)]
    skin: f64,
    /// Re-sort the particles by cell every this many neighbour-list builds (0: never).
    #[arg(long, default_value_t = 20)]
    sort_every: u64,
    /// Time step as t_c/N (10 in the LAMMPS protocol; 100 for the paper's production stage).
    #[arg(long, default_value_t = 10.0)]
    dt_over_tc: f64,
    /// Time the steps with dem run's in-run analysis: collision tracking with force histories
    /// and profile samples every this many steps (0: none).
    #[arg(long, default_value_t = 0)]
    analysis_every: u64,
    /// After the timed run, this many rounds of --steps steps on one thread then --steps on
    /// two, on the same bed: the two-thread speed-up measured interleaved in time (0: none).
    #[arg(long, default_value_t = 0)]
    compare_threads: u64,
    /// Keep the energy ledger while stepping, as `dem run` does by default (the LAMMPS
    /// protocol books no energies, so the bench does not unless asked).
    #[arg(long)]
    ledger: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// The contact model: lsd (the soft-sphere bed, the default), walton (Walton's hard
    /// spheres run event by event; for now only with --gas) or walton-fitted (the bed's fitted
    /// hard-sphere twin, event by event, beside the soft run).
    #[arg(long, value_enum)]
    model: Option<BenchModel>,
    /// With --model walton-fitted: the event-driven bed is timed over this many times the soft
    /// timed run's simulated time (--steps x dt), so that its timing is not too short to read.
    #[arg(long, default_value_t = 10.0)]
    event_time_factor: f64,
    /// With --model walton: the elastic smooth hard-sphere gas (periodic, no gravity) of --n
    /// spheres at solid fraction --phi, equilibrated by 10 collisions per particle, then timed
    /// over --collisions collisions: collisions per second.
    #[arg(long, conflicts_with_all = [
        "spinup", "steps", "spinup_dt_over_tc", "threads", "skin", "sort_every", "dt_over_tc",
        "analysis_every", "compare_threads", "ledger",
    ])]
    gas: bool,
    /// Solid fraction of the gas (with --gas).
    #[arg(long, requires = "gas")]
    phi: Option<f64>,
    /// Pair collisions timed (with --gas).
    #[arg(long, requires = "gas", default_value_t = 1_000_000)]
    collisions: u64,
    /// Seed of the gas's lattice sites and velocities (with --gas).
    #[arg(long, requires = "gas", default_value_t = 1)]
    seed: u64,
}

/// `dem bench --model`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum BenchModel {
    /// The linear spring-dashpot soft spheres of the paper's bed.
    Lsd,
    /// Walton's hard spheres, event by event.
    Walton,
    /// The paper's bed of hard spheres with the operator fitted to its soft contact, event by
    /// event, beside the soft engine's timed run.
    WaltonFitted,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, allow_negative_numbers = true)]
struct CollideArgs {
    #[command(subcommand)]
    sweep: Option<CollideCommand>,
    #[command(flatten)]
    model: ModelArgs,
    /// psi1 = kappa v_s/(mu v_n) (tangential velocity along +x, no spin).
    #[arg(long, group = "impact")]
    psi1: Option<f64>,
    /// X = 3.5 mu (1 + e_n) v_n/v_s.
    #[arg(long, group = "impact")]
    x: Option<f64>,
    /// Angle between the approach velocity and -z, degrees (0 = head-on).
    #[arg(long, group = "impact")]
    impact_angle: Option<f64>,
    /// Velocity of the moving sphere VX,VY,VZ (the target is below it: VZ < 0).
    #[arg(long, group = "impact", value_parser = parse_vector, allow_hyphen_values = true)]
    velocity: Option<Vec3>,
    /// Angular velocity of the moving sphere WX,WY,WZ (with --velocity).
    #[arg(long, requires = "velocity", value_parser = parse_vector, allow_hyphen_values = true)]
    angular_velocity: Option<Vec3>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write the force history (t,overlap,f_n,f_t,mu_f_n,slipping) to this CSV file.
    #[arg(long)]
    history: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum CollideCommand {
    /// Collisions at log-spaced X, written as CSV.
    Sweep(SweepArgs),
    /// Time-step convergence of beta(X) for both first-increment options (the paper's
    /// appendix B): CSV, JSON of the largest changes, and figures.
    Convergence(ConvergenceArgs),
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct ConvergenceArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Smallest X.
    #[arg(long, default_value_t = 0.1)]
    x_min: f64,
    /// Largest X.
    #[arg(long, default_value_t = 20.0)]
    x_max: f64,
    /// Collisions per sweep.
    #[arg(long, default_value_t = 60)]
    points: usize,
    /// Resolutions N (dt = t_c/N), comma-separated, coarse to fine.
    #[arg(long = "resolutions", value_delimiter = ',', default_value = "20,50,100,1000")]
    resolutions: Vec<f64>,
    /// X up to which the largest change of beta is reported (the paper's range: 4).
    #[arg(long, default_value_t = 4.0)]
    x_limit: f64,
    /// Output directory: convergence.csv, convergence.json, convergence_*.png/svg.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct SweepArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Smallest X.
    #[arg(long, default_value_t = 0.1)]
    x_min: f64,
    /// Largest X.
    #[arg(long, default_value_t = 20.0)]
    x_max: f64,
    /// Number of collisions.
    #[arg(long, default_value_t = 100)]
    points: usize,
    /// Output CSV (x,psi1,psi2,beta,regime,e_n_measured).
    #[arg(long)]
    out: PathBuf,
    /// Run several models (comma-separated, e.g. lsd,hertz-mindlin,walton) and add a `model`
    /// column.
    #[arg(long, value_delimiter = ',', value_enum)]
    compare: Vec<ModelChoice>,
}

fn parse_vector(s: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got '{s}'"));
    }
    let mut v = [0.0; 3];
    for (slot, part) in v.iter_mut().zip(&parts) {
        *slot = part.trim().parse().map_err(|_| format!("'{part}' is not a number"))?;
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Scenario file (TOML).
    file: Option<PathBuf>,
    /// Built-in scenario: default, paper.
    #[arg(long)]
    preset: Option<String>,
    /// Override a value: section.key=value (repeatable), e.g. --set contact.mu=0.3 --set stages.0.steps=1000.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Output directory (default runs/NAME-TIMESTAMP, the scenario name and the UTC time). An existing run directory is
    /// refused unless --overwrite.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the run directory given by --out (its outputs are deleted first).
    #[arg(long, requires = "out")]
    overwrite: bool,
    /// Continue the run in DIR from its last checkpoint (no FILE, --preset, --set or --out).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "preset", "set", "out", "overwrite", "print_config"])]
    resume: Option<PathBuf>,
    /// Stop after this many steps in total (counted from the start of the run; events for an
    /// event-driven run), writing a checkpoint: continue later with --resume (for job time
    /// limits).
    #[arg(long, value_name = "STEPS")]
    stop_after: Option<u64>,
    /// Stop at the first step that reaches this simulated time (tau, counted from the start of
    /// the run; an event-driven run stops with its clock at it), writing a checkpoint as
    /// --stop-after does.
    #[arg(long, value_name = "TIME")]
    stop_at_time: Option<f64>,
    /// Stepping threads: 1 or 2 (bit-identical trajectories; steps with in-run collision
    /// tracking or sampling use one). Two only pay with the second core free. Default 1, or
    /// with --resume the thread count the run had.
    #[arg(long)]
    threads: Option<usize>,
    /// Print the resolved scenario and exit.
    #[arg(long)]
    print_config: bool,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            // A usage error exits 1 like every other error (README, "exit status"); --help and
            // --version succeed.
            return if e.use_stderr() { ExitCode::FAILURE } else { ExitCode::SUCCESS };
        }
    };
    match cli.command {
        Command::Run(args) => {
            let stop = stop_on_signals();
            finish_stoppable(run(args, &stop))
        }
        Command::Collide(args) => finish(collide_command(*args)),
        Command::Bench(args) => finish(bench_command(args)),
        Command::Analyze(args) => finish(dem_cli::analyze::analyze(&args).map(|_| ())),
        Command::Study(mut args) => {
            // The points run as children of this binary unless --dem names another.
            if args.dem.is_none() {
                match std::env::current_exe() {
                    Ok(exe) => args.dem = Some(exe),
                    Err(e) => return finish(Err(format!("cannot find the dem executable: {e} (name it with --dem)"))),
                }
            }
            let stop = stop_on_signals();
            finish_stoppable(dem_cli::study::study(&args, Some(&stop)))
        }
    }
}

/// The commands that run for long (`run`, `study`) stop cleanly on SIGTERM, SIGINT and SIGHUP
/// (module `dem_cli::signals`); the others keep the default action of these signals.
fn stop_on_signals() -> StopRequest {
    let stop = StopRequest::new();
    if let Err(e) = signals::install(&stop) {
        eprintln!("warning: cannot install the signal handlers ({e}): a signal will end the run without a checkpoint");
    }
    stop
}

/// Exit status 128 + the signal's number for a command stopped by a signal, as a shell reports
/// a process killed by it.
fn finish_stoppable(result: Result<Option<i32>, String>) -> ExitCode {
    match result {
        Ok(Some(signal)) => ExitCode::from((128 + signal).clamp(0, 255) as u8),
        Ok(None) => ExitCode::SUCCESS,
        Err(message) => finish(Err(message)),
    }
}

fn bench_command(args: BenchArgs) -> Result<(), String> {
    match (args.model, args.gas) {
        (Some(BenchModel::Walton), true) => return gas_bench_command(&args),
        (Some(BenchModel::Walton), false) => {
            return Err("--model walton needs --gas for now (the bed: --model walton-fitted)".into());
        }
        (Some(BenchModel::WaltonFitted), true) | (_, true) => return Err("--gas needs --model walton".into()),
        (Some(BenchModel::WaltonFitted), false) => return hard_bed_bench_command(&args),
        (_, false) => {}
    }
    let options = bench_options(&args);
    if !args.json {
        eprintln!("paper bed, N = {}: {} spin-up steps, then {} timed steps...", args.n, args.spinup, args.steps);
    }
    let r = run_bench(&options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{:.4e} particle-steps/s ({:.2} ns per particle-step): N = {}, {} steps in {:.3} s, {} thread(s); \
             {:.2} contacts/step, {:.3} listed pairs/particle, {} rebuilds",
            r.particle_steps_per_s,
            r.ns_per_particle_step,
            r.n,
            r.steps,
            r.wall_s,
            r.threads,
            r.mean_contacts,
            r.listed_pairs_per_particle,
            r.neighbour_rebuilds
        );
        if let Some(c) = &r.thread_comparison {
            for (k, ((one, two), ratio)) in c.one_thread.iter().zip(&c.two_threads).zip(&c.ratios).enumerate() {
                println!("round {}: 1 thread {one:.4e}, 2 threads {two:.4e} particle-steps/s: {ratio:.3}x", k + 1);
            }
            println!(
                "two threads against one over {} rounds of {} steps: median {:.3}x, fastest rounds {:.3}x",
                c.rounds, c.steps, c.median_ratio, c.best_ratio
            );
        }
    }
    Ok(())
}

/// `dem bench --model walton-fitted`.
fn hard_bed_bench_command(args: &BenchArgs) -> Result<(), String> {
    let options = bench_options(args);
    if !args.json {
        eprintln!(
            "paper bed, N = {}: the soft engine ({} spin-up steps, {} timed), then its fitted hard-sphere twin event by event...",
            args.n, args.spinup, args.steps
        );
    }
    let r = dem_cli::bench::run_hard_bed_bench(&options, args.event_time_factor)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?);
    } else {
        println!(
            "walton-fitted: {:.4e} events/s (pair {:.3e}, wall {:.3e}, cell {:.3e}, other {:.3e}); {:.4} tau per wall second, \
             {:.1}x the soft engine's {:.4} at dt = t_c/{} (N = {}, TC fraction {:.2e})",
            r.events_per_s,
            r.pair_events_per_s,
            r.wall_events_per_s,
            r.cell_events_per_s,
            r.other_events_per_s,
            r.simulated_time_per_wall_s,
            r.speedup_over_soft,
            r.soft_simulated_time_per_wall_s,
            r.soft.dt_over_tc,
            r.n,
            r.tc_fraction
        );
    }
    Ok(())
}

/// The soft bench's options from the arguments.
fn bench_options(args: &BenchArgs) -> BenchOptions {
    BenchOptions {
        n: args.n,
        spinup: args.spinup,
        steps: args.steps,
        threads: args.threads,
        dt_over_tc: args.dt_over_tc,
        spinup_dt_over_tc: args.spinup_dt_over_tc.unwrap_or(args.dt_over_tc),
        analysis_every: args.analysis_every,
        skin: args.skin,
        sort_every: args.sort_every,
        compare_threads: args.compare_threads,
        energy_ledger: args.ledger,
    }
}

/// `dem bench --model walton --gas`.
fn gas_bench_command(args: &BenchArgs) -> Result<(), String> {
    let phi = args.phi.ok_or("--gas needs --phi (the solid fraction)")?;
    let options = GasBenchOptions { n: args.n, phi, collisions: args.collisions, seed: args.seed };
    if !args.json {
        eprintln!(
            "elastic hard-sphere gas, N = {}, phi = {phi}: {} collisions per particle of equilibration, then {} timed collisions...",
            args.n, GAS_EQUILIBRATION, args.collisions
        );
    }
    let r = run_gas_bench(&options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{:.4e} collisions/s, {:.4e} events/s: N = {}, phi = {}, {} collisions and {} cell crossings ({} stale contacts) in {:.3} s",
            r.collisions_per_s, r.events_per_s, r.n, r.phi, r.pair_collisions, r.cell_crossings, r.stale, r.wall_s
        );
    }
    Ok(())
}

fn finish(result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn convergence_command(c: ConvergenceArgs) -> Result<(), String> {
    let rows = convergence(&c.model, c.x_min, c.x_max, c.points, &c.resolutions).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&c.out).map_err(|e| format!("cannot create {}: {e}", c.out.display()))?;
    let csv = c.out.join("convergence.csv");
    atomic_write(&csv, convergence_csv(&rows).as_bytes()).map_err(|e| e.to_string())?;
    let mut changes = convergence_changes(&rows, c.x_limit);
    changes.extend(convergence_changes(&rows, f64::INFINITY).into_iter().filter(|_| c.x_limit < c.x_max));
    for ch in &changes {
        eprintln!(
            "first increment {:16} t_c/{} -> t_c/{}: max |d beta| = {:.4} at X = {:.3} (X <= {})",
            ch.first_increment, ch.coarse, ch.fine, ch.max_beta_change, ch.at_x, ch.x_limit
        );
    }
    let json = serde_json::to_string_pretty(&changes).map_err(|e| e.to_string())?;
    atomic_write(&c.out.join("convergence.json"), json.as_bytes()).map_err(|e| e.to_string())?;
    eprintln!("{} collisions written to {}", rows.len(), csv.display());
    let figures = write_convergence_figures(&rows, &c.model, &c.out)
        .map_err(|e| format!("{e} (the CSV {} was written)", csv.display()))?;
    for f in figures {
        eprintln!("figure {}", f.display());
    }
    Ok(())
}

fn collide_command(args: CollideArgs) -> Result<(), String> {
    if let Some(CollideCommand::Convergence(c)) = args.sweep {
        return convergence_command(c);
    }
    if let Some(CollideCommand::Sweep(s)) = args.sweep {
        let compare = !s.compare.is_empty();
        let rows = if compare {
            sweep_compare(&s.model, &s.compare, s.x_min, s.x_max, s.points)
        } else {
            sweep(&s.model, s.x_min, s.x_max, s.points)
        }
        .map_err(|e| e.to_string())?;
        atomic_write(&s.out, sweep_csv(&rows, compare).as_bytes()).map_err(|e| e.to_string())?;
        eprintln!("{} collisions written to {}", rows.len(), s.out.display());
        let figures = write_sweep_figures(&rows, &s.model, &s.out)
            .map_err(|e| format!("{e} (the CSV {} was written)", s.out.display()))?;
        for f in figures {
            eprintln!("figure {}", f.display());
        }
        return Ok(());
    }
    let impact = match (args.psi1, args.x, args.impact_angle, args.velocity) {
        (Some(p), ..) => Impact::Psi1(p),
        (_, Some(x), ..) => Impact::X(x),
        (_, _, Some(a), _) => Impact::Angle(a),
        (_, _, _, Some(v)) => Impact::Velocity(v, args.angular_velocity.unwrap_or_else(Vec3::zeros)),
        _ => return Err("give the impact: --psi1, --x, --impact-angle or --velocity".into()),
    };
    let (report, history) = collide_once(&args.model, impact).map_err(|e| e.to_string())?;
    if let Some(path) = &args.history {
        atomic_write(path, history_csv(&history).as_bytes()).map_err(|e| e.to_string())?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{} {:?}: beta = {:.6}, psi1 = {:.6}, psi2 = {:.6}, X = {:.6}, regime = {}, e_n = {:.6}, t_c = {:.6e}",
            report.model,
            report.target,
            report.beta,
            report.psi1,
            report.psi2,
            report.x,
            report.regime,
            report.e_n_measured,
            report.contact_time
        );
    }
    Ok(())
}

fn report_done(summary: &RunSummary, out: &std::path::Path, quiet: bool) {
    if !quiet {
        let how = match (&summary.signal, summary.status.as_str()) {
            (Some(signal), _) => format!("stopped by {signal} (continue with --resume)"),
            (None, "stopped") => "stopped (continue with --resume)".into(),
            _ => "done".into(),
        };
        eprintln!(
            "{how}: {} steps in {:.1} s ({:.3e} particle-steps/s); outputs in {}",
            summary.steps,
            summary.wall_s,
            summary.particle_steps_per_s,
            out.display()
        );
    }
}

/// The progress display: none with `--quiet`, else a bar on a terminal, lines otherwise.
fn progress(quiet: bool) -> Box<dyn Progress> {
    if quiet { Box::new(Quiet) } else { Box::new(TerminalProgress::new()) }
}

fn run(args: RunArgs, stop: &StopRequest) -> Result<Option<i32>, String> {
    if let Some(threads) = args.threads
        && !(1..=2).contains(&threads)
    {
        return Err(format!("--threads = {threads} is out of range: allowed 1 or 2"));
    }
    if let Some(t) = args.stop_at_time
        && !(t.is_finite() && t > 0.0)
    {
        return Err(format!("--stop-at-time = {t} is out of range: allowed a finite time > 0 (tau)"));
    }
    let control = RunControl {
        stop_after: args.stop_after,
        stop_at_time: args.stop_at_time,
        threads: args.threads.unwrap_or(1),
        stop: Some(stop.clone()),
        ..RunControl::default()
    };
    if let Some(dir) = &args.resume {
        let mut display = progress(args.quiet);
        let summary = driver::resume(&Registry::builtin(), dir, args.threads, control.clone(), display.as_mut(), None)
            .map_err(|e| e.to_string())?;
        report_done(&summary, dir, args.quiet);
        return Ok(signal_of(&summary, &control));
    }
    let (scenario, source) =
        load_scenario(args.file.as_deref(), args.preset.as_deref(), &args.set).map_err(|e| e.to_string())?;
    if args.print_config {
        print!("{scenario}");
        return Ok(None);
    }
    let out = args.out.clone().unwrap_or_else(|| default_out(&scenario.name));
    let mut display = progress(args.quiet);
    let fresh = Fresh { out: out.clone(), overwrite: args.overwrite, control };
    let summary = driver::run_fresh(&Registry::builtin(), &scenario, &source, &fresh, display.as_mut(), None)
        .map_err(|e| e.to_string())?;
    report_done(&summary, &out, args.quiet);
    Ok(signal_of(&summary, &fresh.control))
}
