//! The `shallows` command: a thin layer over the library.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use shallows::Scene;
use shallows::run::{self, Progress};
use std::path::PathBuf;
use std::process::ExitCode;

/// Particle-based (SPH) shallow water simulation for irregular and sparse domains.
#[derive(Parser)]
#[command(name = "shallows", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs a scene and writes PNG frames, particle CSVs and summary.json.
    Run {
        /// The scene file (TOML; see README.md, "Scene format").
        scene: PathBuf,
        /// Output folder (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Save the whole state to OUT/checkpoint.bin after every N frames, so that
        /// `shallows resume OUT` can continue a run that was killed (removed at the end).
        #[arg(long, value_name = "N")]
        checkpoint_every: Option<u32>,
    },
    /// Continues a run from the checkpoint in its output folder; the result is bitwise the
    /// result of the uninterrupted run.
    Resume {
        /// The run's output folder (holding checkpoint.bin).
        dir: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Checkpoint interval from here on (default: the one the run was started with).
        #[arg(long, value_name = "N")]
        checkpoint_every: Option<u32>,
    },
    /// Measures particle-steps per second on a periodic lake, for each size and thread count.
    Bench {
        /// Particle counts.
        #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 100_000, 1_000_000])]
        sizes: Vec<usize>,
        /// Thread counts.
        #[arg(long = "thread-counts", value_delimiter = ',', default_values_t = [1usize, 2])]
        thread_counts: Vec<usize>,
        /// Particle-steps to time per measurement (steps = this / particles, at least 3).
        #[arg(long, default_value_t = 20_000_000)]
        work: u64,
        /// Compare the correction modes (at the given sizes, adaptive support) instead of
        /// the two smoothing modes.
        #[arg(long)]
        modes: bool,
        /// Measure the wall-handling overhead instead: a round lake of each size, without
        /// walls and inside a circular wall of this many segments.
        #[arg(long)]
        walls: Option<usize>,
        /// Write the measurements as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Time a flood over this DEM instead (e.g. terrains/olinda/olinda_dem.asc): a 3 km
        /// square body 5 m deep at each size, 10 steps from the release; reports ms/step,
        /// bytes per particle and the cost exponent over the sizes.
        #[arg(long, value_name = "DEM")]
        flood: Option<PathBuf>,
        /// Time this scene instead (any scene file): its set-up, then `--steps` steps from
        /// its start after two untimed ones, at each thread count; reports ms/step,
        /// particle-steps/s and the mean step. Run it on the same water with and without
        /// its walls to measure what they cost.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["flood", "walls", "modes"])]
        scene: Option<PathBuf>,
        /// Steps to time with `--scene`.
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
        steps: u64,
    },
    /// Reads and checks a scene without running it; prints the particle count.
    Check {
        /// The scene file.
        scene: PathBuf,
    },
    /// Runs the validation suite (Ritter, Stoker, Thacker, lakes at rest, cylindrical dam
    /// break) for every model mode and wall variant at several resolutions; writes
    /// validation.csv, validation.md and PNG plots. A run that blows up is reported in its
    /// row, not as an error.
    Validate {
        /// The subset the test suite runs: two modes, the cheap resolutions.
        #[arg(long)]
        quick: bool,
        /// Output folder.
        #[arg(long, default_value = "out/validation")]
        out: PathBuf,
        /// Only the cases whose names contain this (e.g. "ritter").
        #[arg(long)]
        only: Option<String>,
        /// Only the modes of these names, comma-separated (e.g. "default,lee_han").
        #[arg(long)]
        modes: Option<String>,
    },
    /// Re-renders a finished run from its particle CSVs without simulating it again (after
    /// changing the scene's [output] section, say).
    Render {
        /// The run's output folder (holding summary.json and particles_NNNN.csv).
        dir: PathBuf,
    },
}

/// Steps timed at each size of `bench --flood`, after two warm-up steps.
const FLOOD_STEPS: u64 = 10;

struct Bar(ProgressBar);

impl Progress for Bar {
    fn update(&mut self, time: f64, end: f64) {
        self.0.set_position((1000.0 * time / end) as u64);
        self.0.set_message(format!("t = {time:.4} s"));
    }

    fn setup(&mut self, fraction: f64) {
        self.0.set_position((1000.0 * fraction) as u64);
        self.0.set_message("generating to the level");
    }
}

/// A progress bar for building a world, shown only once it has taken more than 2 s (most
/// scenes build in a fraction of that).
struct SetupBar {
    bar: ProgressBar,
    start: std::time::Instant,
    shown: bool,
    quiet: bool,
}

impl SetupBar {
    fn new(quiet: bool) -> SetupBar {
        let bar = ProgressBar::hidden();
        bar.set_length(1000);
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% generating to the level [{elapsed}]",
            )
            .expect("valid template"),
        );
        SetupBar {
            bar,
            start: std::time::Instant::now(),
            shown: false,
            quiet,
        }
    }

    fn update(&mut self, fraction: f64) {
        if !self.shown && !self.quiet && self.start.elapsed().as_secs_f64() > 2.0 {
            self.bar
                .set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position((1000.0 * fraction) as u64);
    }
}

/// What building a scene's world found: the pressure form, the rest state, generation to a
/// level and the bodies' volumes, for `check` and `run`.
fn describe_setup(sim: &shallows::Simulation) {
    if let Some(r) = sim.walls().and_then(|w| w.repair()) {
        println!("  {r}");
    }
    let pr = run::PressureReport::of(sim);
    println!(
        "  pressure form {} with {} walls: {}",
        pr.form, pr.walls, pr.note
    );
    for b in &pr.bodies {
        println!(
            "  body {}: {} ({})",
            b.body,
            if b.at_rest { "at rest" } else { "not at rest" },
            b.reason
        );
    }
    let f = sim.fill_report();
    if f.targets > 0 {
        println!(
            "  generation to a level: heights within {:.1e} of their targets (goal 1e-10), {} solves, {} iterations{}",
            f.mismatch,
            f.solves,
            f.krylov,
            if f.removed > 0 {
                format!(
                    "; {} particles removed whose depth the kernel cannot reproduce with a positive volume (a bed rougher than the spacing, the shallowest shore)",
                    f.removed
                )
            } else {
                String::new()
            }
        );
    }
    for v in sim.body_volumes() {
        println!(
            "  body {} holds {:.6e} m³, its region {:.6e} m³ ({:+.2} %)",
            v.body,
            v.particles,
            v.region,
            100.0 * (v.particles / v.region - 1.0)
        );
    }
}

fn progress_bar(quiet: bool) -> Bar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} [{elapsed} < {eta}]")
            .expect("valid template"),
    );
    Bar(bar)
}

/// The one-line result of a run, and the warnings a user must not miss.
fn report(s: &Scene, summary: &run::Summary, out: &std::path::Path) {
    println!(
        "{}: {} particles, {} steps to t = {} s in {:.2} s ({:.3e} particle-steps/s), volume error {:.1e}; outputs in {}",
        if s.name.is_empty() { "scene" } else { &s.name },
        summary.particles,
        summary.steps,
        summary.time,
        summary.wall_time,
        summary.particle_steps_per_second,
        summary.volume_relative_error,
        out.display()
    );
    if let Some(r) = &summary.refinement {
        let first = r.counts.first().map_or(0, |c| c.particles);
        println!(
            "refinement: {} splits, {} merges; particles {} at the start, {} at the end (counts per frame in summary.json)",
            r.stats.splits, r.stats.merges, first, summary.particles
        );
    }
    let scene = s.path.display();
    if let Some(r) = &summary.wall_repair {
        eprintln!("warning: {scene}: {r}; `[walls] strict = true` refuses instead");
    }
    if summary.steepest_wet_slope > shallows::sim::STEEPEST_VALID_SLOPE {
        eprintln!(
            "warning: {scene}: the water starts on a bed as steep as {:.2} (rise over run, {:.0}°); the shallow water model assumes slopes below 1 (45°), so the flow there is not physical. Turn the steep terrain into walls with [terrain_walls] slope = 1.0, or smooth the DEM",
            summary.steepest_wet_slope,
            summary.steepest_wet_slope.atan().to_degrees()
        );
    }
    if summary.dt_clamped_steps > 0 {
        eprintln!(
            "warning: {scene}: [time] dt was above the stability limit in {} of {} steps, which took the limit instead (smallest {:.3e} s); lower dt, or remove it to take the largest stable step",
            summary.dt_clamped_steps,
            summary.steps,
            summary.dt.map_or(f64::NAN, |d| d.min)
        );
    }
    if summary.generation_mismatch > 1e-10 {
        eprintln!(
            "warning: {scene}: generation to a level left heights off their targets by up to {:.1e} (goal 1e-10), so still water does not start exactly at rest; a support clamped at its bounds or a particle without neighbours does that: refine dx",
            summary.generation_mismatch
        );
    }
    if summary.fill.removed > 0 {
        eprintln!(
            "warning: {scene}: generation to a level removed {} particles whose depth the kernel cannot reproduce with a positive volume (a bed rougher than the spacing, or the shallowest shore); refine dx to keep them",
            summary.fill.removed
        );
    }
    for v in &summary.body_volumes {
        if (v.particles / v.region - 1.0).abs() > 0.01 {
            eprintln!(
                "warning: {scene}: body {} holds {:.4e} m³ of water where its region holds {:.4e} m³ ({:+.2} %); refine dx",
                v.body,
                v.particles,
                v.region,
                100.0 * (v.particles / v.region - 1.0)
            );
        }
    }
}

fn main() -> ExitCode {
    // A closed pipe (`shallows validate | head`) should end the program quietly, as it does
    // C tools; Rust ignores SIGPIPE, so println! would panic instead.
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any other thread exists, with a valid
    // signal number and the default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if let Some(n) = cli.threads
        && let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
    {
        eprintln!("error: cannot start {n} threads: {e}");
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Validate {
            quick,
            out,
            only,
            modes,
        } => (|| {
            use shallows::validate;
            let modes: Option<Vec<&str>> = modes.as_deref().map(|m| m.split(',').collect());
            let jobs: Vec<validate::Job> = validate::suite(quick)
                .into_iter()
                .filter(|j| {
                    only.as_ref()
                        .is_none_or(|o| j.case.name().contains(o.as_str()))
                        && modes.as_ref().is_none_or(|m| m.contains(&j.mode.name))
                })
                .collect();
            let rows = validate::run_suite(&jobs, |k, n, r| {
                println!(
                    "[{k:>3}/{n}] {:<17} {:<13} dx = {:<8} L1 = {:.3e}  L∞ = {:.3e}  {:.1} s  {}",
                    r.case.name(),
                    r.mode,
                    r.dx,
                    r.l1,
                    r.linf,
                    r.wall_s,
                    r.status
                )
            });
            for p in validate::write_all(&rows, quick, &out)? {
                println!("wrote {}", p.display());
            }
            let failed = rows.iter().filter(|r| r.status != "ok").count();
            if failed > 0 {
                // A mode that blows up on a case is a measurement, not a tool failure.
                println!(
                    "{failed} of {} runs stopped early; their rows say why",
                    rows.len()
                );
            }
            Ok(())
        })(),
        Command::Run {
            scene,
            out,
            quiet,
            checkpoint_every,
        } => (|| {
            let s = Scene::load(&scene)?;
            let out = out.unwrap_or_else(|| run::default_out_dir(&scene));
            let mut bar = progress_bar(quiet);
            let opts = run::RunOptions { checkpoint_every };
            let summary = run::run_with(&s, &out, opts, &mut bar)?;
            bar.0.finish_and_clear();
            report(&s, &summary, &out);
            Ok(())
        })(),
        Command::Resume {
            dir,
            quiet,
            checkpoint_every,
        } => (|| {
            let mut bar = progress_bar(quiet);
            let opts = run::RunOptions { checkpoint_every };
            let summary = run::resume(&dir, opts, &mut bar)?;
            bar.0.finish_and_clear();
            let s = Scene::load(&summary.scene_file)?;
            report(&s, &summary, &dir);
            Ok(())
        })(),
        Command::Bench {
            sizes,
            thread_counts,
            work,
            modes,
            walls,
            json,
            flood,
            scene,
            steps,
        } => (|| {
            if let Some(path) = scene {
                let mut runs = Vec::new();
                for &t in &thread_counts {
                    let r = shallows::bench::scene(&path, t, steps)?;
                    println!(
                        "{}: {} particles, {} wall segments, {t} threads: set-up {:.2} s; {:.2} ms/step, {:.3e} particle-steps/s, mean step {:.4} s over {steps} steps, {:.0} B/particle (walls {:.2} MB)",
                        r.scene,
                        r.particles,
                        r.wall_segments,
                        r.setup_seconds,
                        1e3 * r.seconds_per_step,
                        r.particle_steps_per_second,
                        r.mean_dt,
                        r.bytes_per_particle,
                        r.wall_bytes as f64 / 1e6
                    );
                    runs.push(r);
                }
                if let Some(path) = json {
                    let bytes = serde_json::to_vec_pretty(&runs).expect("serialises");
                    shallows::output::write_atomic(&path, &bytes)?;
                }
                return Ok(());
            }
            if let Some(dem) = flood {
                let mut runs = Vec::new();
                for &n in &sizes {
                    for &t in &thread_counts {
                        // The same steps at every size: the flood's state, and so its
                        // neighbour counts, then match (a long run at 10⁴ thins the water).
                        let r = shallows::bench::flood(&dem, n, t, FLOOD_STEPS)?;
                        println!(
                            "{:>9} particles (dx = {:.2} m), {t} threads: {:.2} ms/step, {:.3e} particle-steps/s, {:.0} B/particle",
                            r.particles,
                            r.dx,
                            1e3 * r.seconds_per_step,
                            r.particle_steps_per_second,
                            r.bytes_per_particle
                        );
                        runs.push(r);
                    }
                }
                for &t in &thread_counts {
                    let at: Vec<_> = runs.iter().filter(|r| r.threads == t).cloned().collect();
                    if at.len() > 1 {
                        println!(
                            "{t} threads: cost ∝ n^{:.3}",
                            shallows::bench::cost_exponent(&at)
                        );
                    }
                }
                println!(
                    "peak resident memory {:.1} MB",
                    shallows::bench::peak_rss() as f64 / 1e6
                );
                if let Some(path) = json {
                    let bytes = serde_json::to_vec_pretty(&runs).expect("serialises");
                    shallows::output::write_atomic(&path, &bytes)?;
                }
                return Ok(());
            }
            if let Some(segments) = walls {
                for &n in &sizes {
                    for &t in &thread_counts {
                        let steps = (work / n as u64).max(3);
                        let o = shallows::bench::wall_overhead(n, segments, t, steps);
                        let a = o.without;
                        println!(
                            "{n:>9} particles, {t} threads: {:.2} ms/step without walls",
                            1e3 * a
                        );
                        let kinds = [
                            (segments, "as given", &o.raw),
                            (o.scene_segments, "as a scene simplifies them", &o.scene),
                        ];
                        for (k, how, rows) in kinds {
                            for &(model, b) in rows {
                                println!(
                                    "{n:>9} particles, {t} threads, {k} wall segments ({how}), {model:?}: {:.2} ms/step, overhead {:+.1} %",
                                    1e3 * b,
                                    100.0 * (b / a - 1.0)
                                );
                            }
                        }
                    }
                }
                return Ok(());
            }
            use shallows::bench::throughput;
            use shallows::step::Smoothing;
            use shallows::step::correction::Corrections;
            let adaptive = Smoothing::Adaptive { max_ratio: 4.0 };
            let runs: Vec<(Smoothing, Corrections)> = if modes {
                Corrections::NAMED
                    .iter()
                    .map(|&(_, c)| (adaptive, c))
                    .collect()
            } else {
                vec![
                    (Smoothing::Fixed, Corrections::default()),
                    (adaptive, Corrections::default()),
                ]
            };
            let mut all = Vec::new();
            println!(
                "{:>9} {:>7} {:>56} {:>7} {:>14} {:>10}  stages (neigh/height/forces/integ, % of step)",
                "particles", "threads", "smoothing, corrections", "steps", "p-steps/s", "ms/step"
            );
            for &n in &sizes {
                for &(smoothing, corr) in &runs {
                    for &t in &thread_counts {
                        let steps = (work / n as u64).max(3);
                        let r = throughput(n, t, steps, smoothing, corr);
                        let s = &r.stages;
                        let tot = s.neighbours + s.height + s.forces + s.integrate;
                        let mode = format!(
                            "{} {:?}/{:?}/{:?}",
                            r.smoothing, corr.height, corr.gradient, corr.pressure
                        );
                        println!(
                            "{:>9} {:>7} {:>56} {:>7} {:>14.3e} {:>10.2}  {:.0}/{:.0}/{:.0}/{:.0}",
                            r.particles,
                            t,
                            mode,
                            r.steps,
                            r.particle_steps_per_second,
                            1e3 * r.seconds_per_step,
                            100.0 * s.neighbours / tot,
                            100.0 * s.height / tot,
                            100.0 * s.forces / tot,
                            100.0 * s.integrate / tot
                        );
                        all.push(r);
                    }
                }
            }
            if let Some(path) = json {
                let bytes = serde_json::to_vec_pretty(&all).expect("serialises");
                shallows::output::write_atomic(&path, &bytes)?;
            }
            Ok(())
        })(),
        Command::Check { scene } => (|| {
            let s = Scene::load(&scene)?;
            let mut bar = SetupBar::new(false);
            let sim = shallows::Simulation::from_scene_with(&s, &mut |f| bar.update(f))?;
            bar.bar.finish_and_clear();
            println!(
                "{}: ok, {} particles, support {:.4} m, generation mismatch {:.1e}, steepest wet slope {:.2}",
                scene.display(),
                sim.particles().len(),
                sim.model().kernel.support(),
                sim.generation_mismatch(),
                sim.steepest_wet_slope()
            );
            if !(s.inflow.is_empty() && s.source.is_empty()) {
                println!(
                    "  fed by {} inlet chain(s) and {} point source(s); {} outlet(s)",
                    s.inflow.len(),
                    s.source.len(),
                    s.outflow.len()
                );
            }
            describe_setup(&sim);
            Ok(())
        })(),
        Command::Render { dir } => (|| {
            let files = shallows::run::rerender(&dir)?;
            println!("{}: {} files re-rendered", dir.display(), files.len());
            Ok(())
        })(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let e: shallows::Error = e;
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
