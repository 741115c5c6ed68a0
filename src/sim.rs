//! A running simulation: the world (terrain and particles) plus the stepper and the clock.
//! This is the library's main entry point; [`crate::setup`] builds one from a scene, the CLI
//! is a thin layer over both.

use crate::error::{Error, Result};
#[cfg(doc)]
use crate::scene::Scene;
use crate::step::fill::FillReport;
use crate::step::refine::{RefineState, Refiner};
use crate::step::{Domain, Model, StageTimes, Stepper, Terms, height};
use crate::world::openings::{Openings, OpeningsState};
use crate::world::particles::Particles;
use crate::world::rest::{RestBody, RestLevel};
use crate::world::terrain::Terrain;
use crate::world::walls::Walls;
use serde::Serialize;

/// Step-size statistics over a run (s).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DtStats {
    /// Smallest step taken (s).
    pub min: f64,
    /// Mean step (s).
    pub mean: f64,
    /// Largest step taken (s).
    pub max: f64,
}

/// Particles start at least this many Δx from a wall: outside the non-penetration layer
/// (0.25 Δx) but less than half the hexagonal lattice's row spacing (0.465 Δx), so a lattice
/// filled up to a wall keeps its edge row. At 0.5 Δx that row was dropped wherever a fluid
/// rectangle ended on a wall, leaving a gap of 1.4 rows whose mirror image halved the height at
/// the wall (the Faroe sea box: F1 could not settle it, and still water ran at 5 c).
pub(crate) const START_CLEARANCE: f64 = 0.4;

/// Everything a run carries from one step to the next, bit for bit: what a checkpoint
/// saves, so that a resumed run continues exactly as the uninterrupted one would have.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The particles in their current (cell) order, with heights, supports and accelerations.
    pub particles: Particles,
    /// Shifts computed by the last evaluation, applied after the next drift (m).
    pub shift: Vec<[f64; 2]>,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Smallest and largest step so far (s).
    pub dt_range: [f64; 2],
    /// Volume at the start (m³).
    pub volume_start: f64,
    /// Blow-up threshold on the wave speed (m/s), fixed at the start.
    pub runaway_speed: f64,
    /// What generation to a level left (relative).
    pub generation_mismatch: f64,
    /// Steps whose fixed dt was clamped to the stability limit.
    pub clamped_steps: u64,
    /// Where the inlets, sources and outlets stand.
    pub openings: OpeningsState,
    /// Non-penetration corrections so far.
    pub wall_corrections: u64,
    /// Singular-matrix fallbacks so far.
    pub singular_fallbacks: u64,
    /// The largest shock viscosity of the last force evaluation (m²/s), which bounds the
    /// next step.
    pub shock_viscosity_max: f64,
    /// Time per stage so far.
    pub stage_times: StageTimes,
    /// The energy balance so far.
    pub energy: EnergyBudget,
    /// The wave speed still water must stay below (m/s), if the scene starts at rest.
    pub still_speed: Option<f64>,
    /// What splitting and merging did so far.
    pub refine: RefineState,
    /// What generation to a level did, and the bodies' volumes.
    pub setup: SetupReport,
}

/// What building the world did that a report needs later: generation to a level and the
/// volumes of the bodies filled to one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct SetupReport {
    /// Generation to a level.
    pub fill: FillReport,
    /// Per body filled to a level.
    pub body_volumes: Vec<BodyVolume>,
}

/// The energy a run started with and what its open boundaries added and took away: the
/// balance that `energy.csv` and `summary.json` report, and that the run is held to
/// (m⁵/s², energy per unit density: multiply by ρ for joules).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EnergyBudget {
    /// Kinetic plus internal energy at the start.
    pub start: f64,
    /// The energies at the start, by kind.
    pub initial: crate::step::pressure::Energy,
    /// What inlets and sources released: the new particles' kinetic and internal energy.
    pub inflow: f64,
    /// What outlets and the DEM's edge took: the leaving particles' energy.
    pub outflow: f64,
    /// The scale growth is measured against: ½ Σ V g h at the start, plus what entered.
    pub scale: f64,
    /// What splitting and merging moved: the energy after each refinement minus before.
    pub refinement: f64,
    /// The largest (E − (start + inflow − outflow)) / scale seen so far. Viscosity, friction
    /// and non-penetration only take energy away, so growth is a numerical fault.
    pub largest_growth: f64,
}

impl EnergyBudget {
    /// The energy there may be now: the start's plus what entered, minus what left.
    pub fn allowed(&self) -> f64 {
        self.start + self.inflow - self.outflow + self.refinement
    }
}

/// Energy may grow beyond its budget by at most this fraction of the budget's scale before a
/// run is stopped as failed. Time integration and the clamps of the model (prebalanced.md,
/// pitfall 4) move it by far less; the non-variational forms (the difference form, a bed step
/// sharper than the spacing) by a few per cent; still water blowing up to the wave speed by
/// about half the scale.
pub const ENERGY_GROWTH_LIMIT: f64 = 0.1;

/// The energy is checked every this many steps (one pass over the particles and their close
/// pairs).
const ENERGY_CHECK_EVERY: u64 = 20;

/// Heap memory by part (bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Memory {
    /// The particle arrays.
    pub particles: usize,
    /// The neighbour grid and the step's scratch buffers.
    pub stepper: usize,
    /// The heightmap, if the bed is one.
    pub terrain: usize,
    /// The walls' own lists and near masks (parry's polylines not counted).
    pub walls: usize,
}

impl Memory {
    /// What scales with the particles: all but the terrain and the walls.
    pub fn per_particle_parts(&self) -> usize {
        self.particles + self.stepper
    }
}

/// A simulation in progress.
pub struct Simulation {
    pub(crate) terrain: Terrain,
    pub(crate) walls: Option<Walls>,
    pub(crate) particles: Particles,
    pub(crate) stepper: Stepper,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) dt_min: f64,
    pub(crate) dt_max: f64,
    pub(crate) volume_start: f64,
    /// Wave speed above which the run is declared blown up (m/s).
    pub(crate) runaway_speed: f64,
    /// Step limit of the current state, if already computed.
    pub(crate) limit: Option<crate::step::StepLimit>,
    /// Largest relative height mismatch F1 left, 0 when no body was filled to a level.
    pub(crate) generation_mismatch: f64,
    /// The scene's fixed step (s), if it asks for one.
    pub(crate) fixed_dt: Option<f64>,
    /// Steps where the fixed step exceeded the stability limit and was clamped to it.
    pub(crate) clamped_steps: u64,
    /// Scene coordinates of this simulation's origin (m); see [`Scene::local_origin`].
    pub(crate) origin: [f64; 2],
    /// Inlets, outlets, point sources and the DEM's edge.
    pub(crate) openings: Openings,
    /// The rest level the balanced form measures pressure against.
    pub(crate) rest: RestLevel,
    /// Which bodies started at rest, and why.
    pub(crate) rest_bodies: Vec<RestBody>,
    /// What generation to a level did.
    pub(crate) fill: FillReport,
    /// Per body filled to a level: its particles' volume and its region's water (m³).
    pub(crate) body_volumes: Vec<BodyVolume>,
    /// The energy balance.
    pub(crate) energy: EnergyBudget,
    /// If the scene starts at rest, the largest wave speed there: still water that moves
    /// faster than this has blown up.
    pub(crate) still_speed: Option<f64>,
    /// Splitting and merging, if the scene asks for them.
    pub(crate) refiner: Refiner,
}

/// The water a body filled to a level holds, as particles and as its region's integral.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct BodyVolume {
    /// The body's number in the scene (1-based).
    pub body: usize,
    /// Σ V_i over the body's particles (m³).
    pub particles: f64,
    /// ∫ (η − b)₊ dA over the body's region inside the walls (m³): what it should hold.
    pub region: f64,
}

/// Prepares walls for `model`'s particles. The near-wall masks (`Walls::set_reaches`) answer
/// for the largest support a particle can have and the visibility fade past it, with
/// adaptive supports also for 1.5 l₀ and for l₀ (a particle at its reference depth, as the
/// water at rest), and for Δx, the non-penetration test's radius. The
/// sight (`Walls::set_sight`) is the largest support with the support sweeps' 2 % margin
/// (5 % here), so that the views skip the segments that cannot hide water; not on a
/// periodic domain.
pub(crate) fn prepare_walls(walls: &mut Walls, model: &Model) {
    let ratio = match model.smoothing {
        crate::step::Smoothing::Adaptive { max_ratio } => max_ratio.max(1.0),
        crate::step::Smoothing::Fixed => 1.0,
    };
    // Views look past the support by the visibility's fade, so that a segment whose end is
    // just beyond it already hides part of it: the near mask must answer for that radius, or
    // it answers "may be near" for every particle.
    let fade = crate::step::boundary::FADE_PAST * model.dx;
    let l0 = model.kernel.support();
    // And one for the non-penetration test after each drift (`boundary::enforce`), which asks
    // for d_min plus the step's displacement, well under Δx: with only the support's masks,
    // every particle within a few supports of a coast searched the BVH for its nearest wall
    // every step.
    walls.set_reaches(&[
        model.dx,
        1.02 * l0 + fade,
        ratio.min(1.5) * l0 + fade,
        ratio * l0 + fade,
    ]);
    if model.period.iter().all(Option::is_none) {
        walls.set_sight(1.05 * ratio * l0);
    }
}

/// A step that would leave more than this many steps to the next output time is a stall:
/// the step size collapsed (a velocity of 10¹² m/s, say), and the run would never end.
const MAX_STEPS_TO_GO: f64 = 1e9;

/// The steepest bed slope the model is meant for: 1, that is 45°.
pub const STEEPEST_VALID_SLOPE: f64 = 1.0;

impl Simulation {
    /// Builds a simulation from particles already placed, and evaluates heights and forces.
    pub fn new(terrain: Terrain, particles: Particles, model: Model) -> Result<Simulation> {
        Simulation::with_walls(terrain, None, particles, model)
    }

    /// Like [`Simulation::new`], with walls. Particles outside the walls, or closer to one
    /// than 0.4 Δx, are dropped first: they would start in or next to the wall's
    /// non-penetration layer.
    pub fn with_walls(
        terrain: Terrain,
        walls: Option<Walls>,
        particles: Particles,
        model: Model,
    ) -> Result<Simulation> {
        Simulation::with_rest(terrain, walls, RestLevel::none(), particles, model)
    }

    /// Like [`Simulation::with_walls`], with the rest level the balanced pressure form
    /// measures pressure against (`world::rest`).
    pub fn with_rest(
        terrain: Terrain,
        walls: Option<Walls>,
        rest: RestLevel,
        particles: Particles,
        model: Model,
    ) -> Result<Simulation> {
        let mut particles = particles;
        let mut walls = walls;
        if let Some(w) = &mut walls {
            prepare_walls(w, &model);
        }
        if let Some(w) = &walls {
            let keep: Vec<bool> = (0..particles.len())
                .map(|i| {
                    let p = [particles.x[i], particles.y[i]];
                    w.admits(p, START_CLEARANCE * model.dx)
                })
                .collect();
            if keep.iter().any(|k| !k) {
                let old = std::mem::take(&mut particles);
                for i in (0..old.len()).filter(|&i| keep[i]) {
                    particles.push(
                        [old.x[i], old.y[i]],
                        [old.u[i], old.v[i]],
                        old.vol[i],
                        old.h[i],
                    );
                }
            }
        }
        particles.shrink_to_fit();
        let domain = Domain {
            terrain: &terrain,
            walls: walls.as_ref(),
            rest: &rest,
        };
        let mut stepper = Stepper::new(model, domain);
        stepper.initialise(&mut particles, domain);
        let lim = stepper.stable_dt(&particles);
        if !lim.finite {
            return Err(Error::Numerical(format!(
                "the initial state is not finite at particle {} (x = {}, y = {})",
                particles.id[lim.worst], particles.x[lim.worst], particles.y[lim.worst]
            )));
        }
        // A wave speed 100× the fastest initial one (or than √(g · 1 m)) is a blow-up, not
        // physics: the shallow-water model has no mechanism that amplifies speeds that much.
        let g = stepper.model().g;
        let runaway_speed = 100.0 * lim.max_wave_speed.max((g * 1.0).sqrt()).max(1.0);
        let volume_start = particles.total_volume();
        let largest = particles.vol.iter().fold(0.0f64, |a, &v| a.max(v));
        let refiner = Refiner::new(stepper.model(), largest);
        Ok(Simulation {
            terrain,
            walls,
            particles,
            stepper,
            time: 0.0,
            steps: 0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            volume_start,
            runaway_speed,
            limit: None,
            generation_mismatch: 0.0,
            fixed_dt: None,
            clamped_steps: 0,
            origin: [0.0, 0.0],
            openings: Openings::default(),
            rest,
            rest_bodies: Vec::new(),
            fill: FillReport::default(),
            body_volumes: Vec::new(),
            energy: EnergyBudget::default(),
            still_speed: None,
            refiner,
        }
        .with_energy_start())
    }

    /// The state to save in a checkpoint.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            particles: self.particles.clone(),
            shift: self.stepper.pending_shift().to_vec(),
            time: self.time,
            steps: self.steps,
            dt_range: [self.dt_min, self.dt_max],
            volume_start: self.volume_start,
            runaway_speed: self.runaway_speed,
            generation_mismatch: self.generation_mismatch,
            clamped_steps: self.clamped_steps,
            openings: self.openings.state.clone(),
            wall_corrections: self.stepper.wall_corrections,
            singular_fallbacks: self.stepper.singular_fallbacks,
            shock_viscosity_max: self.stepper.shock_viscosity_max(),
            stage_times: self.stepper.times.clone(),
            energy: self.energy,
            still_speed: self.still_speed,
            refine: self.refiner.state.clone(),
            setup: SetupReport {
                fill: self.fill,
                body_volumes: self.body_volumes.clone(),
            },
        }
    }

    /// Sets the energy balance's start to the current state.
    fn with_energy_start(mut self) -> Simulation {
        self.restart_energy();
        self
    }

    /// The energy balance starts over from the current state (after generation to a level
    /// changed the volumes, say).
    fn restart_energy(&mut self) {
        let e = self.energy();
        let g = self.model().g;
        let p = &self.particles;
        let scale: f64 = (0..p.len()).map(|i| 0.5 * g * p.vol[i] * p.h[i]).sum();
        self.energy = EnergyBudget {
            start: e.total(),
            initial: e,
            inflow: 0.0,
            outflow: 0.0,
            scale,
            largest_growth: 0.0,
            refinement: 0.0,
        };
    }

    /// The energies of the current state: kinetic, physical potential, and the internal
    /// energy the pressure form conserves (with the balanced form 0 on the lake at rest).
    pub fn energy(&self) -> crate::step::pressure::Energy {
        let domain = Domain {
            terrain: &self.terrain,
            walls: self.walls.as_ref(),
            rest: &self.rest,
        };
        self.stepper.energy(&self.particles, domain)
    }

    /// The energy balance so far.
    pub fn energy_budget(&self) -> &EnergyBudget {
        &self.energy
    }

    /// Sets every particle's velocity to `f(id, [x, y])` (m/s, scene coordinates relative to
    /// [`Simulation::origin`]), evaluates the forces again (viscosity depends on velocity) and
    /// starts the energy balance over: for perturbing a state at rest.
    pub fn set_velocities(&mut self, mut f: impl FnMut(u32, [f64; 2]) -> [f64; 2]) {
        let p = &mut self.particles;
        for i in 0..p.len() {
            [p.u[i], p.v[i]] = f(p.id[i], [p.x[i], p.y[i]]);
        }
        let domain = Domain {
            terrain: &self.terrain,
            walls: self.walls.as_ref(),
            rest: &self.rest,
        };
        self.stepper.evaluate(&mut self.particles, domain);
        self.limit = None;
        self.restart_energy();
    }

    /// Declares the current state still water: from now on the run fails if any particle
    /// moves faster than the fastest wave speed now. `from_scene` does this for scenes whose
    /// bodies all start at rest, with no inflow.
    pub fn watch_still_water(&mut self) {
        let lim = self.stepper.stable_dt(&self.particles);
        self.still_speed = Some(lim.max_wave_speed);
    }

    /// Scene coordinates (m) of the origin the simulation works relative to: particle
    /// positions, the terrain, the walls and [`Simulation::height_at`] are all relative to
    /// it. `[0, 0]` unless the scene lies beyond ±10⁵ m (UTM coordinates, say), where
    /// absolute coordinates would cost precision; outputs add it back.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// Places this simulation at `origin` in scene coordinates, for one rebuilt from
    /// saved particles that are already local.
    pub(crate) fn set_origin(&mut self, origin: [f64; 2]) {
        self.origin = origin;
    }

    /// Generation to a level (F1, design.md §5): solves for the volumes so that every
    /// computed height h_i equals its target depth (m), to 1e-12 relative
    /// ([`crate::step::fill`]), so still water starts flat and, with the balanced form,
    /// exactly at rest. `targets` is indexed by particle id; NaN leaves a particle's volume
    /// alone. Returns the largest relative height mismatch left.
    pub fn settle_volumes(&mut self, targets: &[f64]) -> f64 {
        self.fill_with(targets, &mut |_| {})
    }

    /// [`Simulation::settle_volumes`], calling `progress` with the fraction done.
    pub fn fill_with(&mut self, targets: &[f64], progress: &mut dyn FnMut(f64)) -> f64 {
        let domain = Domain {
            terrain: &self.terrain,
            walls: self.walls.as_ref(),
            rest: &self.rest,
        };
        self.fill = self
            .stepper
            .fill(&mut self.particles, domain, targets, progress);
        self.volume_start = self.particles.total_volume();
        self.limit = None;
        self.generation_mismatch = self.fill.mismatch;
        self.restart_energy();
        self.fill.mismatch
    }

    /// What generation to a level did: its mismatch, iterations and removed particles.
    pub fn fill_report(&self) -> &FillReport {
        &self.fill
    }

    /// Which bodies started at rest, and why (see `world::rest`).
    pub fn rest_bodies(&self) -> &[RestBody] {
        &self.rest_bodies
    }

    /// The rest level the balanced form measures pressure against.
    pub fn rest(&self) -> &RestLevel {
        &self.rest
    }

    /// Per body filled to a level: the volume its particles hold and the water its region
    /// holds, ∫ (level − b)₊ dA inside the walls (m³).
    pub fn body_volumes(&self) -> &[BodyVolume] {
        &self.body_volumes
    }

    /// The largest relative mismatch |d_i/h_i − 1| that generation to a level (F1) left
    /// between a particle's height and its target depth; 0 if no body was filled to a level.
    /// Above 1e-4 the iteration did not converge and still water will not start flat.
    pub fn generation_mismatch(&self) -> f64 {
        self.generation_mismatch
    }

    /// The steepest bed slope |∇b| under the water now (dimensionless, rise over run).
    /// The shallow water equations assume a hydrostatic, nearly horizontal flow; beyond
    /// [`STEEPEST_VALID_SLOPE`] the bed term g ∇b is outside the model, and `shallows run`
    /// warns (turn such terrain into walls with `[terrain_walls] slope`).
    pub fn steepest_wet_slope(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| {
                let [bx, by] = self.terrain.gradient(p.x[i], p.y[i]);
                bx.hypot(by)
            })
            .fold(0.0, f64::max)
    }

    /// Steps where the scene's fixed `dt` exceeded the stability limit and was clamped to it.
    pub fn clamped_steps(&self) -> u64 {
        self.clamped_steps
    }

    /// Sets a fixed time step (s), clamped to the stability limit at every step; `None` for
    /// the largest stable step.
    pub fn set_fixed_dt(&mut self, dt: Option<f64>) {
        self.fixed_dt = dt;
    }

    /// Heap bytes the simulation holds, by part: what a memory budget is measured on.
    pub fn memory(&self) -> Memory {
        Memory {
            particles: self.particles.heap_bytes(),
            stepper: self.stepper.heap_bytes(),
            terrain: match &self.terrain {
                Terrain::Grid(hm) => hm.values().len() * 8,
                _ => 0,
            },
            walls: self.walls.as_ref().map_or(0, Walls::heap_bytes),
        }
    }

    /// Volumes through the open boundaries so far: what entered, what left through outlets
    /// and what left the DEM's extent (m³), with the particle counts.
    pub fn openings(&self) -> &OpeningsState {
        &self.openings.state
    }

    /// The volume there should be now (m³): the start's plus what entered, minus what left.
    pub fn volume_expected(&self) -> f64 {
        let o = &self.openings.state;
        self.volume_start + o.volume_in - o.volume_out - o.volume_off_terrain
    }

    /// Sets the clock (s), for a state rebuilt from saved particles.
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The particles (in cell order; use `id` to track one).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The walls, if any.
    pub fn walls(&self) -> Option<&Walls> {
        self.walls.as_ref()
    }

    /// Particle-steps in which non-penetration moved a particle back from a wall.
    pub fn wall_corrections(&self) -> u64 {
        self.stepper.wall_corrections
    }

    /// The model.
    pub fn model(&self) -> &Model {
        self.stepper.model()
    }

    /// Terms evaluated each step.
    pub fn terms(&self) -> &Terms {
        self.stepper.terms()
    }

    /// Time per stage so far.
    pub fn stage_times(&self) -> &StageTimes {
        &self.stepper.times
    }

    /// Adds output time to the stage report.
    pub fn add_output_time(&mut self, seconds: f64) {
        self.stepper.times.output += seconds;
    }

    /// Particle-evaluations whose correction matrix was singular and fell back to the
    /// uncorrected kernel (design.md §3, pitfall 4).
    pub fn singular_fallbacks(&self) -> u64 {
        self.stepper.singular_fallbacks
    }

    /// Total volume at the start (m³).
    pub fn volume_start(&self) -> f64 {
        self.volume_start
    }

    /// Step-size statistics; `None` before the first step.
    pub fn dt_stats(&self) -> Option<DtStats> {
        (self.steps > 0).then(|| DtStats {
            min: self.dt_min,
            mean: self.time / self.steps as f64,
            max: self.dt_max,
        })
    }

    /// Calls `f(j, r²)` for every particle j whose support reaches the point (x, y).
    pub fn for_each_particle_near(&self, x: f64, y: f64, mut f: impl FnMut(usize, f64)) {
        self.stepper
            .grid()
            .for_each_neighbour(x, y, 0.0, &self.particles, |j, _, _, r2| f(j, r2));
    }

    /// Water height h at a point (m): the SPH sum E3 evaluated there.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        height::height_at(
            self.stepper.grid(),
            &self.model().kernel,
            &self.particles,
            [x, y],
        )
    }

    /// Takes one step, of the stable size but not past `t_max`; returns the step taken (s).
    pub fn step(&mut self, t_max: f64) -> Result<f64> {
        // The limit of the state the last step ended in, computed once by its health check.
        let lim = match self.limit.take() {
            Some(l) => l,
            None => self.stepper.stable_dt(&self.particles),
        };
        let remaining = t_max - self.time;
        // (An infinite t_max asks for one free step: no output time to stall before.)
        if remaining.is_finite()
            && remaining / lim.dt > MAX_STEPS_TO_GO
            && lim.finite
            && !self.particles.is_empty()
        {
            let p = &self.particles;
            let i = lim.worst;
            return Err(Error::Numerical(format!(
                "stalled: the stable step fell to {:.3e} s at particle {} (x = {:.6}, y = {:.6}, \
                 speed {:.3e} m/s, depth {:.3e} m), t = {:.6} s, so reaching t = {t_max} s would \
                 take more than 10⁹ steps; likely cause: a velocity or depth far beyond the \
                 scene's scale (check [[fluid]] velocity and depth, and dx)",
                lim.dt,
                p.id[i],
                p.x[i] + self.origin[0],
                p.y[i] + self.origin[1],
                p.u[i].hypot(p.v[i]),
                p.h[i],
                self.time
            )));
        }
        let cfl = self.stepper.model().cfl;
        let g = self.stepper.model().g;
        let lim_dt = lim.dt.min(self.openings.max_dt(self.time, cfl, g));
        let mut step = lim_dt;
        if let Some(fixed) = self.fixed_dt {
            // A fixed step above the limit would blow up: take the limit, and count it.
            if fixed > lim_dt {
                self.clamped_steps += 1;
            } else {
                step = fixed;
            }
        }
        let mut dt = step.min(remaining);
        // Avoid a sliver step just before an output time: split the rest in two instead.
        if step < remaining && remaining < 1.5 * step {
            dt = 0.5 * remaining;
        }
        if dt.is_nan() || dt <= 0.0 {
            return Ok(0.0);
        }
        let domain = Domain {
            terrain: &self.terrain,
            walls: self.walls.as_ref(),
            rest: &self.rest,
        };
        let t0 = self.time;
        let openings = &mut self.openings;
        if openings.is_empty() {
            self.stepper.step(&mut self.particles, domain, dt);
        } else {
            let g = self.stepper.model().g;
            let none = RestLevel::none();
            let rest = self.stepper.energy_rest(&self.rest, &none);
            let terrain = &self.terrain;
            let mut e_out = 0.0;
            let first_new = openings.state.next_id;
            let mut between = |p: &mut Particles, before: &[[f64; 2]]| {
                openings.remove_leaving(p, before, &mut |p, i| {
                    e_out += crate::step::pressure::particle_energy(g, terrain, rest, p, i)
                });
                openings.release(p, t0, dt);
            };
            self.stepper
                .step_with(&mut self.particles, domain, dt, Some(&mut between));
            self.energy.outflow += e_out;
            if self.openings.state.next_id > first_new {
                // What the released particles bring, at the heights their first evaluation gave
                // them: water pushed into water ahead of it is compressed, and the inlet does
                // that work too.
                let p = &self.particles;
                for i in 0..p.len() {
                    if p.id[i] >= first_new {
                        self.energy.inflow +=
                            crate::step::pressure::particle_energy(g, &self.terrain, rest, p, i);
                        self.energy.scale += 0.5 * g * p.vol[i] * p.h[i];
                    }
                }
            }
        }
        self.refine();
        self.steps += 1;
        self.time = if dt == remaining {
            t_max
        } else {
            self.time + dt
        };
        self.dt_min = self.dt_min.min(dt);
        self.dt_max = self.dt_max.max(dt);
        self.check_health()?;
        Ok(dt)
    }

    /// Splits and merges the particles whose spacings left the refinement band, then
    /// evaluates the new state (so the next step starts from consistent heights and forces)
    /// and books the energy the change moved.
    fn refine(&mut self) {
        if !self.refiner.is_on()
            || !self
                .refiner
                .plan(self.stepper.grid(), self.walls.as_ref(), &self.particles)
        {
            return;
        }
        let before = self.energy().total();
        self.refiner.commit(
            self.stepper.grid(),
            &mut self.particles,
            &mut self.openings.state.next_id,
        );
        let domain = Domain {
            terrain: &self.terrain,
            walls: self.walls.as_ref(),
            rest: &self.rest,
        };
        self.stepper.evaluate(&mut self.particles, domain);
        self.energy.refinement += self.energy().total() - before;
    }

    /// What splitting and merging did so far, if the scene asks for them.
    pub fn refinement(&self) -> Option<&RefineState> {
        self.refiner.is_on().then_some(&self.refiner.state)
    }

    /// Records the particle count now (the run loop calls it at each output time).
    pub fn log_count(&mut self) {
        if self.refiner.is_on() {
            self.refiner.log_count(self.time, self.particles.len());
        }
    }

    /// Steps until `t` (s) exactly.
    pub fn advance_to(&mut self, t: f64) -> Result<()> {
        while self.time < t {
            self.step(t)?;
        }
        Ok(())
    }

    /// Stops a run whose state is no longer finite or whose speeds ran away.
    fn check_health(&mut self) -> Result<()> {
        let lim = self.stepper.stable_dt(&self.particles);
        self.limit = Some(lim);
        let p = &self.particles;
        if p.is_empty() {
            return Ok(());
        }
        let i = lim.worst;
        let at = format!(
            "particle {} at (x = {:.6}, y = {:.6}), t = {:.6} s, step {}",
            p.id[i],
            p.x[i] + self.origin[0],
            p.y[i] + self.origin[1],
            self.time,
            self.steps
        );
        if !lim.finite {
            return Err(Error::Numerical(format!(
                "state became NaN or infinite at {at}; likely cause: a time step above the \
                 stability limit or an isolated particle; lower cfl or raise smoothing_ratio"
            )));
        }
        if lim.max_wave_speed > self.runaway_speed {
            let cause = self.steep_bed_at(i).unwrap_or_else(|| {
                "particles too close (pairing) or a CFL number too high; lower cfl or raise \
                 artificial_viscosity"
                    .to_string()
            });
            return Err(Error::Numerical(format!(
                "blow-up: wave speed {:.3e} m/s exceeds {:.3e} m/s at {at}; likely cause: {cause}",
                lim.max_wave_speed, self.runaway_speed
            )));
        }
        if self.steps.is_multiple_of(ENERGY_CHECK_EVERY) {
            self.check_energy()?;
        }
        Ok(())
    }

    /// The steep-bed explanation of a failure at particle `i`, if the bed there is steeper
    /// than the model holds.
    fn steep_bed_at(&self, i: usize) -> Option<String> {
        let p = &self.particles;
        let [bx, by] = self.terrain.gradient(p.x[i], p.y[i]);
        (bx.hypot(by) > STEEPEST_VALID_SLOPE).then(|| {
            format!(
                "the bed there is as steep as {:.2} (above 1, 45°), where the shallow water \
                 model does not hold and water accelerates without bound; turn such terrain \
                 into walls with [terrain_walls] slope = 1.0",
                bx.hypot(by)
            )
        })
    }

    /// Stops a run whose still water moves faster than its waves, or whose energy grew
    /// beyond what its open boundaries supplied (by more than [`ENERGY_GROWTH_LIMIT`] of its
    /// scale): either is a numerical fault, not physics, however finite the state still is.
    fn check_energy(&mut self) -> Result<()> {
        let p = &self.particles;
        let fastest = (0..p.len())
            .map(|i| (p.u[i].hypot(p.v[i]), i))
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        let at = |i: usize| {
            format!(
                "particle {} at (x = {:.6}, y = {:.6}), t = {:.6} s, step {}",
                p.id[i],
                p.x[i] + self.origin[0],
                p.y[i] + self.origin[1],
                self.time,
                self.steps
            )
        };
        let form = if self.model().corrections.balanced() {
            "the balanced pressure form with"
        } else {
            "a pressure form that does not conserve energy, or"
        };
        let walls = format!("{:?}", self.model().wall_model).to_lowercase();
        let cause = self.steep_bed_at(fastest.1).unwrap_or_else(|| {
            format!(
                "{form} a wall model that is not variational ({walls}), or a time step too large for the flow (lower cfl)"
            )
        });
        if let Some(c) = self.still_speed
            && fastest.0 > c
        {
            return Err(Error::Numerical(format!(
                "still water moved at {:.3e} m/s, faster than its wave speed {c:.3e} m/s, at {}; likely cause: {form} the {walls} wall model not holding this water at rest (README, \"Walls\")",
                fastest.0,
                at(fastest.1)
            )));
        }
        let e = self.energy().total();
        let b = &mut self.energy;
        let growth = (e - b.allowed()) / b.scale.max(f64::MIN_POSITIVE);
        b.largest_growth = b.largest_growth.max(growth);
        if growth > ENERGY_GROWTH_LIMIT {
            return Err(Error::Numerical(format!(
                "energy blow-up: the energy grew to {e:.6e} m⁵/s², {:.2} % of its scale {:.3e} above what the run started with and its openings supplied ({:.6e}), by t = {:.6} s (step {}); fastest at {}; likely cause: {cause}",
                100.0 * growth,
                b.scale,
                b.allowed(),
                self.time,
                self.steps,
                at(fastest.1)
            )));
        }
        Ok(())
    }
}
