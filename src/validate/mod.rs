//! `shallows validate`: the reference cases of design.md §7, run for every model mode and
//! wall variant at several resolutions, measured against their analytic solutions, and
//! reported as a CSV, a Markdown report and PNG plots (the speed–accuracy trade).
//!
//! Each case is a function from (mode, Δx) to a [`Row`] of errors and costs; [`suite`] lists
//! the runs, [`run_suite`] runs them and [`report`] writes what they measured.

mod cases;
mod plot;
pub mod report;

use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::scene::{ModelSpec, Scene};
use crate::sim::Simulation;
use crate::step::WallModel;
use crate::step::correction::Corrections;
use crate::step::refine::Refinement;
use crate::world::dry_edges::DryEdges;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use report::{Order, orders};

/// A model mode: the corrected-kernel choices, the wall variant and the bore treatment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Short name used in the CSV and the plots.
    pub name: &'static str,
    /// Height model, kernel gradient and pressure form.
    pub corrections: Corrections,
    /// How walls enter the sums (only cases with walls tell the variants apart); `None` for
    /// the default of the pressure form.
    pub walls: Option<WallModel>,
    /// The bore viscosity (`[model] bore_viscosity`); 0: off.
    pub bore_viscosity: f64,
    /// Splitting and merging (`[model] refinement`); `None`: off.
    pub refinement: Option<Refinement>,
    /// The Riemann dissipation β (`[model] riemann_dissipation`); 0: off.
    pub riemann_dissipation: f64,
    /// The shock viscosity q (`[model] shock_viscosity`); `None` for the default of the form.
    pub shock_viscosity: Option<f64>,
    /// Generation finer towards dry edges (`[model] dry_edges`); `None`: off.
    pub dry_edges: Option<DryEdges>,
    /// The smoothing length over the spacing (`[model] smoothing_ratio`); `None`: the
    /// default 1.3.
    pub smoothing_ratio: Option<f64>,
}

/// The correction modes every case runs with: the default (the balanced form, its walls and
/// shock viscosity), the same with no bore treatment, with the bore sensor that was the
/// default before the shock viscosity, with the Riemann dissipation, and with splitting and
/// merging; the corrected difference form that was the default before the balanced one
/// (mirror walls), with and without bore viscosity; and the other corrections of the paper.
pub fn modes() -> Vec<Mode> {
    let mode = |name, corrections, walls, bore| Mode {
        name,
        corrections,
        walls,
        bore_viscosity: bore,
        refinement: None,
        riemann_dissipation: 0.0,
        shock_viscosity: None,
        dry_edges: None,
        smoothing_ratio: None,
    };
    let by = |n: &str| Corrections::named(n).expect("a named mode");
    let mirror = Some(WallModel::Mirror);
    let no_shock = |m: Mode| Mode {
        shock_viscosity: Some(0.0),
        ..m
    };
    vec![
        mode("default", Corrections::BALANCED, None, 0.0),
        no_shock(mode("default_no_bore", Corrections::BALANCED, None, 0.0)),
        no_shock(mode("sensor", Corrections::BALANCED, None, 1.0)),
        Mode {
            refinement: Some(Refinement::default()),
            ..mode("refined", Corrections::BALANCED, None, 0.0)
        },
        Mode {
            dry_edges: Some(DryEdges::default()),
            ..mode("graded", Corrections::BALANCED, None, 0.0)
        },
        // The 2D strip's error under `graded` stops falling in a bias of the kernel's
        // sampling behind the front; a wider kernel removes it (README, "Refinement and
        // contacts").
        Mode {
            dry_edges: Some(DryEdges::default()),
            smoothing_ratio: Some(1.5),
            ..mode("graded_wide", Corrections::BALANCED, None, 0.0)
        },
        // A wider kernel alone: E3's ripple over the lattice, which floors Stoker's error at
        // h = 1.3 Δx, is smaller (README, "Refinement and contacts").
        Mode {
            smoothing_ratio: Some(1.8),
            ..mode("wide", Corrections::BALANCED, None, 0.0)
        },
        no_shock(Mode {
            riemann_dissipation: 0.25,
            ..mode("riemann", Corrections::BALANCED, None, 0.0)
        }),
        mode("difference", Corrections::DIFFERENCE, mirror, 0.0),
        mode("difference_bore", Corrections::DIFFERENCE, mirror, 0.5),
        mode("lee_han", Corrections::LEE_HAN, mirror, 0.0),
        mode("corrected_e4", by("corrected_e4"), mirror, 0.0),
        mode("shepard", by("shepard_difference"), mirror, 0.0),
    ]
}

/// The wall variants the cases with walls also run with: the default mode with each wall
/// model of [`WallModel::ALL`] but its own (the variational `tables`), named
/// `default_<model>`.
pub fn wall_variants() -> Vec<Mode> {
    let default = ModelSpec::default().wall_model();
    WallModel::ALL
        .into_iter()
        .filter(|&(_, walls)| walls != default)
        .map(|(name, walls)| Mode {
            name: variant_name(name),
            corrections: Corrections::BALANCED,
            walls: Some(walls),
            bore_viscosity: 0.0,
            refinement: None,
            riemann_dissipation: 0.0,
            shock_viscosity: None,
            dry_edges: None,
            smoothing_ratio: None,
        })
        .collect()
}

/// `default_<wall model>`: the name of a wall variant, made once per model for the life of
/// the program (rows and orders carry mode names as `&'static str`).
fn variant_name(model: &'static str) -> &'static str {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static NAMES: OnceLock<Mutex<HashMap<&'static str, &'static str>>> = OnceLock::new();
    let mut names = NAMES
        .get_or_init(Default::default)
        .lock()
        .expect("not poisoned");
    names
        .entry(model)
        .or_insert_with(|| Box::leak(format!("default_{model}").into_boxed_str()))
}

/// The reference cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Case {
    /// Ritter's dry-bed dam break in a 1D channel, h₀ = 1 m, t = 0.4 s.
    Ritter1d,
    /// The same across a periodic strip 0.5 m wide, in 2D.
    Ritter2d,
    /// Stoker's wet-bed dam break, 10 m onto 5 m, t = 50 s (1D).
    Stoker,
    /// The same at a depth ratio of 5:1 (10 m onto 2 m).
    Stoker5,
    /// The same at a depth ratio of 20:1 (10 m onto 0.5 m).
    Stoker20,
    /// Thacker's planar oscillation in a paraboloid, one period (2D, moving shoreline).
    Thacker,
    /// The same measured against the bowl's rest level (the level of the same water at
    /// rest, z₀ − ζ² z₀/R² = 7.5 m), as a lake of the bowl disturbed this much would be: the
    /// shoreline draws down 10 m below the rest level on one side and runs up on the other
    /// (prebalanced.md, pitfall 3: the balanced form's known failure at a drawdown).
    ThackerRest,
    /// Lake at rest over an immersed hump (1D, periodic).
    LakeHump,
    /// Lake at rest over a raised block with vertical steps (1D, periodic).
    LakeStep,
    /// Lake at rest over bumpy 2D terrain inside walls cut at 17°.
    LakeBumpyWalls,
    /// Cylindrical dam break inside a circular wall, t = 0.3 s (after the reflection).
    Cylindrical,
}

impl Case {
    /// Every case, in report order.
    pub const ALL: [Case; 11] = [
        Case::Ritter1d,
        Case::Ritter2d,
        Case::Stoker,
        Case::Stoker5,
        Case::Stoker20,
        Case::Thacker,
        Case::ThackerRest,
        Case::LakeHump,
        Case::LakeStep,
        Case::LakeBumpyWalls,
        Case::Cylindrical,
    ];

    /// Name used in the CSV, the report and the plot files.
    pub fn name(self) -> &'static str {
        match self {
            Case::Ritter1d => "ritter_1d",
            Case::Ritter2d => "ritter_2d",
            Case::Stoker => "stoker",
            Case::Stoker5 => "stoker_5",
            Case::Stoker20 => "stoker_20",
            Case::Thacker => "thacker",
            Case::ThackerRest => "thacker_rest",
            Case::LakeHump => "lake_hump",
            Case::LakeStep => "lake_step",
            Case::LakeBumpyWalls => "lake_bumpy_walls",
            Case::Cylindrical => "cylindrical",
        }
    }

    /// True for the dam breaks onto dry land, the cases generation towards dry edges changes.
    pub fn has_dry_front(self) -> bool {
        matches!(self, Case::Ritter1d | Case::Ritter2d | Case::Cylindrical)
    }

    /// True for the cases with walls, which also run every wall variant.
    pub fn has_walls(self) -> bool {
        matches!(self, Case::LakeBumpyWalls | Case::Cylindrical)
    }

    /// Particle spacings (m), coarse to fine: the full run, or the `--quick` subset.
    pub fn resolutions(self, quick: bool) -> Vec<f64> {
        let (full, fast): (&[f64], &[f64]) = match self {
            // Four refinements in 1D and three in 2D (issue 18 asks four of both; the 2D
            // strip's fifth, Δx = 0.003125 m, would be about 1.2·10⁵ particles a graded run
            // if it took the 3.1× of the last refinement, 13 062 → 39 947).
            Case::Ritter1d => (&[0.05, 0.025, 0.0125, 0.00625, 0.003125], &[0.05, 0.025]),
            Case::Ritter2d => (&[0.05, 0.025, 0.0125, 0.00625], &[0.05]),
            Case::Stoker | Case::Stoker5 | Case::Stoker20 => {
                (&[10.0, 5.0, 2.5, 1.25], &[10.0, 5.0])
            }
            Case::Thacker | Case::ThackerRest => (&[150.0, 100.0, 50.0], &[150.0]),
            Case::LakeHump | Case::LakeStep => (&[0.2, 0.1, 0.05], &[0.2, 0.1]),
            Case::LakeBumpyWalls => (&[0.1, 0.05, 0.025], &[0.1]),
            Case::Cylindrical => (&[0.04, 0.02, 0.01], &[0.02]),
        };
        if quick { fast } else { full }.to_vec()
    }

    /// What the `front` column holds for this case.
    pub fn front_meaning(self) -> &'static str {
        match self {
            Case::Ritter1d | Case::Ritter2d => "1 %-depth front − Ritter's (m)",
            Case::Stoker | Case::Stoker5 | Case::Stoker20 => {
                "bore position − Stoker's (m); contact: the largest |Δh|/h_l within 10 Δx of the contact x₀ + u_m t, or half the way to the nearer wave"
            }
            Case::Thacker | Case::ThackerRest => "shoreline radius − R (m)",
            Case::LakeHump | Case::LakeStep | Case::LakeBumpyWalls => "max |u| / √(g h)",
            Case::Cylindrical => {
                "front radius spread over 24 sectors at t = 0.05 s, (max − min)/mean"
            }
        }
    }

    /// What the depth errors are relative to.
    pub fn error_meaning(self) -> &'static str {
        match self {
            Case::Ritter1d | Case::Ritter2d => "|h − h_Ritter| / h₀ on the fan",
            Case::Stoker | Case::Stoker5 | Case::Stoker20 => {
                "|h − h_Stoker| / h_l over [0, 2000] m"
            }
            Case::Thacker | Case::ThackerRest => "|h − h_Thacker| / z₀ at the particles",
            Case::LakeHump | Case::LakeStep | Case::LakeBumpyWalls => "|η − η₀| / η₀",
            Case::Cylindrical => "|h − azimuthal mean| / h₀ (axisymmetry)",
        }
    }
}

/// One run: a case in one mode at one resolution, what it measured and what it cost.
/// Metrics a case does not define are NaN (empty in the CSV).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The case.
    pub case: Case,
    /// The mode's name.
    pub mode: &'static str,
    /// Particle spacing Δx (m).
    pub dx: f64,
    /// Particle count.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Mean depth error (see [`Case::error_meaning`]).
    pub l1: f64,
    /// Largest depth error.
    pub linf: f64,
    /// Ritter and Stoker: the mean depth error of the reconstructed surface F2
    /// (`output::surface`) instead of E3.
    pub l1_surface: f64,
    /// Ritter and Stoker: the mean error of the particles' own heights, |h_i − h(x_i)|
    /// weighted by their areas V_i/h_i over the same window (see `cases::particle_errors`):
    /// the state the scheme computes, without E3's interpolation between particles.
    pub l1_particles: f64,
    /// Front or shock error (see [`Case::front_meaning`]).
    pub front: f64,
    /// Stoker: the largest |h − h_Stoker| / h_l within 10 Δx of the contact x₀ + u_m t,
    /// where the two bodies (of different particle volumes) meet, and no nearer than half
    /// the way to the fan's tail or the bore.
    pub contact: f64,
    /// Thacker: |water centroid − analytic| / ζ.
    pub centroid: f64,
    /// Thacker: angle between the mean velocity and the analytic one (rad).
    pub phase: f64,
    /// |V_end − V_start| / V_start.
    pub volume_error: f64,
    /// Wall time of generation and stepping (s).
    pub wall_s: f64,
    /// Particles × steps / stepping wall time.
    pub particle_steps_per_s: f64,
    /// "ok", or why the run stopped.
    pub status: String,
    /// Depth along the case's profile line: (x, SPH, analytic), for the plots.
    #[serde(skip)]
    pub profile: Vec<[f64; 3]>,
}

impl Row {
    fn new(case: Case, mode: &Mode, dx: f64) -> Row {
        Row {
            case,
            mode: mode.name,
            dx,
            particles: 0,
            steps: 0,
            l1: f64::NAN,
            linf: f64::NAN,
            front: f64::NAN,
            contact: f64::NAN,
            l1_surface: f64::NAN,
            l1_particles: f64::NAN,
            centroid: f64::NAN,
            phase: f64::NAN,
            volume_error: f64::NAN,
            wall_s: 0.0,
            particle_steps_per_s: f64::NAN,
            status: "ok".into(),
            profile: Vec::new(),
        }
    }
}

/// One planned run.
#[derive(Debug, Clone, Copy)]
pub struct Job {
    /// The case.
    pub case: Case,
    /// The mode.
    pub mode: Mode,
    /// Particle spacing (m).
    pub dx: f64,
}

/// Every run of the full suite, or of the `--quick` subset (the default mode, Lee & Han and
/// the corrected difference form, on the cheap resolutions, without the wall variants).
pub fn suite(quick: bool) -> Vec<Job> {
    let mut jobs = Vec::new();
    for case in Case::ALL {
        let mut ms = modes();
        if quick {
            ms.retain(|m| ["default", "lee_han", "difference"].contains(&m.name));
        } else if case.has_walls() {
            ms.extend(wall_variants());
        }
        // Grading towards dry edges changes only bodies that are not at rest and have a dry
        // edge: the dry-bed dam breaks.
        ms.retain(|m| m.dry_edges.is_none() || case.has_dry_front());
        for mode in ms {
            for dx in case.resolutions(quick) {
                jobs.push(Job { case, mode, dx });
            }
        }
    }
    jobs
}

/// Runs one job. A run that fails (a blow-up, a NaN) gives a row whose status says why;
/// it never stops the suite.
pub fn run(job: &Job) -> Row {
    let start = Instant::now();
    let mut row = Row::new(job.case, &job.mode, job.dx);
    let result = match job.case {
        Case::Ritter1d => cases::ritter(&job.mode, job.dx, 1, &mut row),
        Case::Ritter2d => cases::ritter(&job.mode, job.dx, 2, &mut row),
        Case::Stoker => cases::stoker(&job.mode, job.dx, 5.0, &mut row),
        Case::Stoker5 => cases::stoker(&job.mode, job.dx, 2.0, &mut row),
        Case::Stoker20 => cases::stoker(&job.mode, job.dx, 0.5, &mut row),
        Case::Thacker => cases::thacker(&job.mode, job.dx, None, &mut row),
        Case::ThackerRest => cases::thacker(&job.mode, job.dx, Some(7.5), &mut row),
        Case::LakeHump => cases::lake_1d(&job.mode, job.dx, cases::Bed::Hump, &mut row),
        Case::LakeStep => cases::lake_1d(&job.mode, job.dx, cases::Bed::Step, &mut row),
        Case::LakeBumpyWalls => cases::lake_bumpy_walls(&job.mode, job.dx, &mut row),
        Case::Cylindrical => cases::cylindrical(&job.mode, job.dx, &mut row),
    };
    if let Err(e) = result {
        row.status = format!("failed: {e}");
    }
    row.wall_s = start.elapsed().as_secs_f64();
    row
}

/// Runs every job in order, calling `progress(done, total, row)` after each.
pub fn run_suite(jobs: &[Job], mut progress: impl FnMut(usize, usize, &Row)) -> Vec<Row> {
    let mut rows = Vec::with_capacity(jobs.len());
    for (k, job) in jobs.iter().enumerate() {
        let row = run(job);
        progress(k + 1, jobs.len(), &row);
        rows.push(row);
    }
    rows
}

impl Mode {
    /// Sets this mode's choices in a model spec.
    fn apply(&self, spec: &mut ModelSpec) {
        spec.corrections = self.corrections;
        spec.walls = self.walls;
        spec.bore_viscosity = self.bore_viscosity;
        spec.refinement = self.refinement;
        spec.riemann_dissipation = self.riemann_dissipation;
        spec.shock_viscosity = self.shock_viscosity;
        spec.dry_edges = self.dry_edges;
        if let Some(r) = self.smoothing_ratio {
            spec.smoothing_ratio = r;
        }
    }
}

/// Applies a mode to a parsed scene.
fn with_mode(mut scene: Scene, mode: &Mode) -> Scene {
    mode.apply(&mut scene.model);
    scene
}

/// Steps `sim` to `end` (s), timing the stepping alone into the row.
fn advance(sim: &mut Simulation, end: f64, row: &mut Row) -> crate::error::Result<()> {
    let t0 = Instant::now();
    let steps0 = sim.steps();
    let result = sim.advance_to(end);
    let dt = t0.elapsed().as_secs_f64();
    row.particles = sim.particles().len();
    row.steps = sim.steps();
    let steps = (sim.steps() - steps0) as f64;
    row.particle_steps_per_s = sim.particles().len() as f64 * steps / dt.max(1e-9);
    let v0 = sim.volume_start();
    row.volume_error = (sim.particles().total_volume() - v0).abs() / v0;
    result
}

/// Writes validation.csv, validation.md and the PNG plots into `dir`; returns the paths.
pub fn write_all(rows: &[Row], quick: bool, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut written = Vec::new();
    let csv_path = dir.join("validation.csv");
    write_atomic(&csv_path, report::csv(rows).as_bytes())?;
    written.push(csv_path);
    let md_path = dir.join("validation.md");
    write_atomic(&md_path, report::markdown(rows, quick).as_bytes())?;
    written.push(md_path);
    written.extend(plot::all(rows, &orders(rows), dir)?);
    Ok(written)
}
