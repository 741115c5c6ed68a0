//! A running simulation: the world (terrain and particles) plus the stepper and the clock.
//! This is the library's main entry point; the CLI is a thin layer over it.

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::step::fill::FillReport;
use crate::step::{Domain, Model, StageTimes, Stepper, Terms, height};
use crate::world::openings::{Openings, OpeningsState};
use crate::world::particles::Particles;
use crate::world::rest::{self, RestBody, RestLevel};
use crate::world::walls::Walls;
use crate::world::{fluid, terrain::Terrain, terrain_walls};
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

/// Shifting coefficient of the relaxation before generation to a level: five times the
/// running default, since at rest it only has to even out the lattice where a wall cut it.
/// With the running 0.02 and 50 sweeps a box rotated 17° started at 1.7e-2 g next to its
/// walls and reached 0.15 g; relaxed at 0.1 it starts at 7e-4 g.
const RELAX_COEFFICIENT: f64 = 0.1;
/// At most this many relaxation sweeps ...
const RELAX_SWEEPS: usize = 300;
/// ... stopping once no particle moves more than this many Δx in a sweep.
const RELAX_SETTLED: f64 = 1e-3;

/// Particles start at least this many Δx from a wall: outside the non-penetration layer
/// (0.25 Δx) but less than half the hexagonal lattice's row spacing (0.465 Δx), so a lattice
/// filled up to a wall keeps its edge row. At 0.5 Δx that row was dropped wherever a fluid
/// rectangle ended on a wall, leaving a gap of 1.4 rows whose mirror image halved the height at
/// the wall (the Faroe sea box: F1 could not settle it, and still water ran at 5 c).
const START_CLEARANCE: f64 = 0.4;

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
    /// Time per stage so far.
    pub stage_times: StageTimes,
    /// The energy balance so far.
    pub energy: EnergyBudget,
    /// The wave speed still water must stay below (m/s), if the scene starts at rest.
    pub still_speed: Option<f64>,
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
    /// The largest (E − (start + inflow − outflow)) / scale seen so far. Viscosity, friction
    /// and non-penetration only take energy away, so growth is a numerical fault.
    pub largest_growth: f64,
}

impl EnergyBudget {
    /// The energy there may be now: the start's plus what entered, minus what left.
    pub fn allowed(&self) -> f64 {
        self.start + self.inflow - self.outflow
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
}

impl Memory {
    /// What scales with the particles: all but the terrain.
    pub fn per_particle_parts(&self) -> usize {
        self.particles + self.stepper
    }
}

/// A simulation in progress.
pub struct Simulation {
    terrain: Terrain,
    walls: Option<Walls>,
    particles: Particles,
    stepper: Stepper,
    time: f64,
    steps: u64,
    dt_min: f64,
    dt_max: f64,
    volume_start: f64,
    /// Wave speed above which the run is declared blown up (m/s).
    runaway_speed: f64,
    /// Step limit of the current state, if already computed.
    limit: Option<crate::step::StepLimit>,
    /// Largest relative height mismatch F1 left, 0 when no body was filled to a level.
    generation_mismatch: f64,
    /// The scene's fixed step (s), if it asks for one.
    fixed_dt: Option<f64>,
    /// Steps where the fixed step exceeded the stability limit and was clamped to it.
    clamped_steps: u64,
    /// Scene coordinates of this simulation's origin (m); see [`Scene::local_origin`].
    origin: [f64; 2],
    /// Inlets, outlets, point sources and the DEM's edge.
    openings: Openings,
    /// The rest level the balanced form measures pressure against.
    rest: RestLevel,
    /// Which bodies started at rest, and why.
    rest_bodies: Vec<RestBody>,
    /// What generation to a level did.
    fill: FillReport,
    /// Per body filled to a level: its particles' volume and its region's water (m³).
    body_volumes: Vec<BodyVolume>,
    /// The energy balance.
    energy: EnergyBudget,
    /// If the scene starts at rest, the largest wave speed there: still water that moves
    /// faster than this has blown up.
    still_speed: Option<f64>,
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

/// The walls a scene describes, from its `[[wall]]` tables, its `[terrain_walls]` and the
/// NODATA cells of a DEM read with `nodata = "wall"`.
fn scene_walls(scene: &Scene, terrain: &Terrain) -> Result<Option<Walls>> {
    let mut from_terrain: Vec<(_, &str)> = match &scene.terrain_walls {
        Some(spec) => {
            terrain_walls::walls_from_terrain(spec, terrain, scene.model.dx, &scene.path)?
        }
        None => Vec::new(),
    }
    .into_iter()
    .map(|w| (w, "[terrain_walls]"))
    .collect();
    from_terrain.extend(
        terrain_walls::nodata_walls(terrain, scene.model.dx, &scene.path)?
            .into_iter()
            .map(|w| (w, "[terrain] nodata")),
    );
    // Inlets are walls too: water cannot go back out through them, and their mirror
    // completes the neighbourhood of the rows just released.
    from_terrain.extend(
        scene
            .openings()
            .inlets
            .iter()
            .map(|i| (i.wall(), "[[inflow]]")),
    );
    if scene.wall.is_empty() && from_terrain.is_empty() {
        return Ok(None);
    }
    Walls::from_specs_and(
        &scene.wall,
        from_terrain,
        &scene.base_dir,
        &scene.path,
        scene.walls.strict,
    )
    .map(|w| Some(w.simplified(WALL_DETAIL * scene.model.dx)))
}

/// Walls are simplified to this many particle spacings (Douglas–Peucker): finer detail
/// changes no kernel sum by more than its share of the support.
pub const WALL_DETAIL: f64 = 0.05;

/// The scene's openings, with the DEM's edge as an outlet when the bed is a heightmap.
fn scene_openings(scene: &Scene, terrain: &Terrain) -> Openings {
    let mut o = scene.openings();
    o.support = scene.model.model().kernel.support();
    if let Terrain::Grid(hm) = terrain {
        // A periodic axis wraps particles back into its interval and the bed is looked up
        // clamped, so only a non-periodic axis has an edge to leave by (a 1D channel has
        // none across it).
        let m = &scene.model;
        let mut e = hm.extent();
        let open_y = m.periodic_y.is_some() || m.dimensions == 1;
        for (axis, periodic) in [(0, m.periodic_x.is_some()), (1, open_y)] {
            if periodic {
                e[axis] = f64::NEG_INFINITY;
                e[axis + 2] = f64::INFINITY;
            }
        }
        o.terrain_extent = Some(e);
    }
    o
}

/// Per body filled to a level: Σ V of its particles against ∫ (η − b)₊ dA over its region
/// inside the walls, by the midpoint rule on a grid of a quarter spacing (a sixteenth of the
/// particles' cell).
fn body_volumes(scene: &Scene, sim: &Simulation, body_of: &[usize]) -> Vec<BodyVolume> {
    use rayon::prelude::*;
    let p = &sim.particles;
    let m = &scene.model;
    let mut out = Vec::new();
    for (k, body) in scene.fluid.iter().enumerate() {
        let (Some(level), Some((lo, hi))) = (body.level, fluid::bounds(body)) else {
            continue;
        };
        let particles: f64 = (0..p.len())
            .filter(|&i| body_of[p.id[i] as usize] == k)
            .map(|i| p.vol[i])
            .sum();
        let cell = 0.25 * m.dx;
        let nx = ((hi[0] - lo[0]) / cell).ceil().max(1.0) as usize;
        let (ny, cy) = if m.dimensions == 1 {
            (1, 1.0)
        } else {
            let ny = ((hi[1] - lo[1]) / cell).ceil().max(1.0) as usize;
            (ny, (hi[1] - lo[1]) / ny as f64)
        };
        let cx = (hi[0] - lo[0]) / nx as f64;
        let region: f64 = (0..nx * ny)
            .into_par_iter()
            .map(|c| {
                let q = [
                    lo[0] + ((c % nx) as f64 + 0.5) * cx,
                    if m.dimensions == 1 {
                        0.0
                    } else {
                        lo[1] + ((c / nx) as f64 + 0.5) * cy
                    },
                ];
                if let Some(poly) = &body.polygon
                    && body.rectangle.is_none()
                    && !crate::geometry::point_in_ring(poly, q)
                {
                    return 0.0;
                }
                let d =
                    level + body.hump.map_or(0.0, |h| h.at(q)) - sim.terrain.elevation(q[0], q[1]);
                if d <= 0.0 || sim.walls.as_ref().is_some_and(|w| !w.contains(q)) {
                    return 0.0;
                }
                d * cx * cy
            })
            .sum();
        out.push(BodyVolume {
            body: k + 1,
            particles,
            region,
        });
    }
    out
}

/// The scene's rest level and which bodies are at rest (`world::rest`).
fn scene_rest(
    scene: &Scene,
    terrain: &Terrain,
    walls: Option<&Walls>,
) -> (RestLevel, Vec<RestBody>) {
    let m = &scene.model;
    rest::build(
        &scene.fluid,
        m.rest_level,
        terrain,
        walls,
        m.dx,
        m.dimensions,
        [m.periodic_x, m.periodic_y],
    )
}

/// Refuses inlets whose water would enter outside the domain (a chain drawn the wrong way
/// round: water enters on its left) and point sources outside it, instead of releasing
/// water that is removed at once or runs outside the walls.
fn check_openings_inside(scene: &Scene, o: &Openings, walls: Option<&Walls>) -> Result<()> {
    let dx = scene.model.dx;
    let inside = |q: [f64; 2]| {
        let on_terrain = o
            .terrain_extent
            .is_none_or(|e| q[0] >= e[0] && q[0] <= e[2] && q[1] >= e[1] && q[1] <= e[3]);
        on_terrain && walls.is_none_or(|w| w.admits(q, 0.25 * dx))
    };
    let mut inlet = 0;
    for (k, f) in scene.inflow.iter().enumerate() {
        for seg in 0..f.chain.len() - 1 {
            let i = &o.inlets[inlet];
            inlet += 1;
            let front = i.front(0.5 * 0.93 * dx);
            if !inside(front) {
                return Err(Error::input(
                    &scene.path,
                    format!("[[inflow]] number {}, segment {}", k + 1, seg + 1),
                    "water would enter outside the domain (outside the walls or off the DEM): it enters on the left walking along the chain",
                    "reverse the order of the chain's vertices",
                ));
            }
        }
    }
    for (k, s) in o.sources.iter().enumerate() {
        if !inside(s.at) {
            return Err(Error::input(
                &scene.path,
                format!("[[source]] number {}", k + 1),
                "the source lies outside the domain (outside the walls or off the DEM)",
                "move `at` inside the walls and the DEM",
            ));
        }
    }
    Ok(())
}

/// Bed friction from `[model] manning`; a raster is read relative to the scene file and
/// moved to the simulation's `origin`.
fn scene_friction(scene: &Scene, origin: [f64; 2]) -> Result<crate::step::friction::Friction> {
    use crate::scene::ManningSpec;
    use crate::step::friction::Friction;
    Ok(match &scene.model.manning {
        None => Friction::None,
        Some(ManningSpec::Uniform(n)) if *n == 0.0 => Friction::None,
        Some(ManningSpec::Uniform(n)) => Friction::Manning(*n),
        Some(ManningSpec::Raster { file }) => {
            let path = if file.is_absolute() {
                file.clone()
            } else {
                scene.base_dir.join(file)
            };
            let mut hm = crate::world::heightmap::Heightmap::from_asc(&path)?;
            let g = hm.origin();
            hm.set_origin([g[0] - origin[0], g[1] - origin[1]]);
            Friction::ManningRaster(hm)
        }
    })
}

/// How far from a particle walls can matter: the largest support a particle can have, and the
/// visibility fade past it.
fn wall_reach(model: &Model) -> f64 {
    let ratio = match model.smoothing {
        crate::step::Smoothing::Adaptive { max_ratio } => max_ratio.max(1.0),
        crate::step::Smoothing::Fixed => 1.0,
    };
    // Views look past the support by the visibility's fade, so that a segment whose end is
    // just beyond it already hides part of it: the near mask must answer for that radius, or
    // it answers "may be near" for every particle.
    ratio * model.kernel.support() + crate::step::boundary::FADE_PAST * model.dx
}

/// Refuses fluid body `k` of `scene` when it lies wholly outside a gridded terrain. Beyond
/// its edge a heightmap is continued flat at its edge value, which is right for water that
/// spills a little past the edge, but a body that is nowhere over the grid is almost surely
/// a mistyped coordinate (or a missing `origin`), and would run on a made-up flat bed.
fn off_the_terrain(scene: &Scene, k: usize, terrain: &Terrain, origin: [f64; 2]) -> Result<()> {
    let (Some(e), Some((lo, hi))) = (terrain.extent(), fluid::bounds(&scene.fluid[k])) else {
        return Ok(());
    };
    let apart = |a0: f64, a1: f64, b0: f64, b1: f64| a1 < b0 || a0 > b1;
    // A 1D channel lies on y = 0 whatever the grid's rows: only x counts there.
    let outside = apart(lo[0], hi[0], e[0], e[2])
        || (scene.model.dimensions == 2 && apart(lo[1], hi[1], e[1], e[3]));
    if !outside {
        return Ok(());
    }
    Err(Error::input(
        &scene.path,
        format!("[[fluid]] number {}", k + 1),
        format!(
            "this body (its box is {}) lies wholly outside the heightmap, which covers x from {} to {} and y from {} to {} (m)",
            body_box(&scene.fluid[k], origin),
            e[0] + origin[0],
            e[2] + origin[0],
            e[1] + origin[1],
            e[3] + origin[1]
        ),
        "check the body's coordinates against the DEM's (an .asc places its grid by xllcorner and yllcorner; [terrain] origin moves it)",
    ))
}

/// A fluid body's bounding box in scene coordinates (the body is in the simulation's, whose
/// origin is `origin`), for messages.
fn body_box(body: &crate::scene::FluidSpec, origin: [f64; 2]) -> String {
    match fluid::bounds(body) {
        Some((lo, hi)) => format!(
            "x from {} to {}, y from {} to {}",
            lo[0] + origin[0],
            hi[0] + origin[0],
            lo[1] + origin[1],
            hi[1] + origin[1]
        ),
        None => "empty".into(),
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
            w.set_reach(wall_reach(&model));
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
            stage_times: self.stepper.times.clone(),
            energy: self.energy,
            still_speed: self.still_speed,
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

    /// Takes up a saved state in the world `scene` describes (its terrain and walls; the
    /// fluid bodies are not generated again). The next step is bitwise the step the saved
    /// run would have taken.
    pub fn resume(scene: &Scene, state: Snapshot) -> Result<Simulation> {
        let origin = scene.local_origin();
        let terrain = scene
            .terrain
            .build_for_scene(&scene.path)?
            .translated(origin);
        let scene = &scene.to_local(origin);
        let mut walls = scene_walls(scene, &terrain)?;
        let mut model = scene.model.model();
        model.friction = scene_friction(scene, origin)?;
        let mut openings = scene_openings(scene, &terrain);
        if let Some(w) = &mut walls {
            w.set_reach(wall_reach(&model));
        }
        let Snapshot {
            mut particles,
            shift,
            time,
            steps,
            dt_range,
            volume_start,
            runaway_speed,
            generation_mismatch,
            clamped_steps,
            openings: openings_state,
            wall_corrections,
            singular_fallbacks,
            stage_times,
            energy,
            still_speed,
            setup,
        } = state;
        let st = &openings_state;
        let (ni, ns) = (openings.inlets.len(), openings.sources.len());
        if st.advanced.len() != ni
            || st.rows.len() != ni
            || st.owed.len() != ns
            || st.released.len() != ns
        {
            return Err(Error::input(
                &scene.path,
                "[[inflow]] / [[source]]",
                "the checkpoint's inlets and sources do not match the scene's",
                "resume with the scene the run was started with",
            ));
        }
        openings.state = openings_state;
        let (rest, rest_bodies) = scene_rest(scene, &terrain, walls.as_ref());
        let domain = Domain {
            terrain: &terrain,
            walls: walls.as_ref(),
            rest: &rest,
        };
        let mut stepper = Stepper::new(model, domain);
        if !stepper.restore(&mut particles, shift) {
            return Err(Error::Numerical(
                "the saved particles are not in cell order, so the state was not saved after \
                 a step; the checkpoint cannot continue the run exactly"
                    .into(),
            ));
        }
        stepper.wall_corrections = wall_corrections;
        stepper.singular_fallbacks = singular_fallbacks;
        stepper.times = stage_times;
        Ok(Simulation {
            terrain,
            walls,
            particles,
            stepper,
            time,
            steps,
            dt_min: dt_range[0],
            dt_max: dt_range[1],
            volume_start,
            runaway_speed,
            limit: None,
            generation_mismatch,
            fixed_dt: scene.time.dt,
            clamped_steps,
            origin,
            openings,
            rest,
            rest_bodies,
            fill: setup.fill,
            body_volumes: setup.body_volumes,
            energy,
            still_speed,
        })
    }

    /// Builds the world a scene describes: terrain, then particles from each fluid body.
    pub fn from_scene(scene: &Scene) -> Result<Simulation> {
        Simulation::from_scene_with(scene, &mut |_| {})
    }

    /// [`Simulation::from_scene`], calling `progress` with the fraction of generation to a
    /// level done (the one part of building a world that can take long).
    pub fn from_scene_with(scene: &Scene, progress: &mut dyn FnMut(f64)) -> Result<Simulation> {
        let terrain = scene.terrain.build_for_scene(&scene.path)?;
        Simulation::from_scene_over_with(scene, terrain, progress)
    }

    /// Like [`Simulation::from_scene`], over a bed built in code instead of the scene's
    /// `[terrain]` (validation cases and tests use analytic beds this way), in scene
    /// coordinates.
    pub fn from_scene_over(scene: &Scene, terrain: Terrain) -> Result<Simulation> {
        Simulation::from_scene_over_with(scene, terrain, &mut |_| {})
    }

    /// [`Simulation::from_scene_over`] with progress, as [`Simulation::from_scene_with`].
    pub fn from_scene_over_with(
        scene: &Scene,
        terrain: Terrain,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Simulation> {
        let origin = scene.local_origin();
        let terrain = terrain.translated(origin);
        let friction = scene_friction(scene, origin)?;
        let mut sim =
            Simulation::build(&scene.to_local(origin), terrain, friction, origin, progress)?;
        sim.origin = origin;
        Ok(sim)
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

    /// The world of a scene already in local coordinates.
    /// `origin` is the scene coordinates of the local origin, for messages only.
    fn build(
        scene: &Scene,
        terrain: Terrain,
        friction: crate::step::friction::Friction,
        origin: [f64; 2],
        progress: &mut dyn FnMut(f64),
    ) -> Result<Simulation> {
        let mut particles = Particles::default();
        // Per particle (by id, which is the push order): its body and its lattice depth.
        let mut body_of = Vec::new();
        let mut depth = Vec::new();
        // The particles of each body, to tell a body the walls leave empty.
        let mut bodies = Vec::new();
        let walls = scene_walls(scene, &terrain)?;
        for (k, body) in scene.fluid.iter().enumerate() {
            let before = particles.len();
            off_the_terrain(scene, k, &terrain, origin)?;
            if fluid::fill_between(
                body,
                scene.model.dx,
                scene.model.dimensions,
                &terrain,
                walls.as_ref(),
                &mut particles,
            ) == 0
                && fluid::fill(
                    body,
                    scene.model.dx,
                    scene.model.dimensions,
                    &terrain,
                    &mut Particles::default(),
                ) == 0
            {
                return Err(Error::input(
                    &scene.path,
                    format!("[[fluid]] number {}", k + 1),
                    "this fluid body holds no water: it is empty or entirely above its level",
                    "enlarge the region, raise the level, or lower dx",
                ));
            }
            bodies.push(before..particles.len());
            body_of.resize(particles.len(), k);
            depth.extend_from_slice(&particles.h[before..]);
        }
        // Particles dropped at the walls are renumbered, so filter their records alike.
        if let Some(w) = &walls {
            let keep: Vec<bool> = (0..particles.len())
                .map(|i| {
                    let p = [particles.x[i], particles.y[i]];
                    w.admits(p, START_CLEARANCE * scene.model.dx)
                })
                .collect();
            // A body the walls clip is meant to be; one they remove entirely is a mistake
            // (coordinates off, or a body on an island), and running without it would hide it.
            if let Some(k) = bodies.iter().position(|r| !keep[r.clone()].contains(&true)) {
                return Err(Error::input(
                    &scene.path,
                    format!("[[fluid]] number {}", k + 1),
                    format!(
                        "no part of this body lies inside the walls, 0.4 dx clear of them (its box is {})",
                        body_box(&scene.fluid[k], origin)
                    ),
                    "move the body inside the domain outline and outside islands, or check the walls' coordinates",
                ));
            }
            fn kept<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
                (0..v.len()).filter(|&i| keep[i]).map(|i| v[i]).collect()
            }
            body_of = kept(&body_of, &keep);
            depth = kept(&depth, &keep);
        }
        let openings = scene_openings(scene, &terrain);
        check_openings_inside(scene, &openings, walls.as_ref())?;
        let (rest, rest_bodies) = scene_rest(scene, &terrain, walls.as_ref());
        let mut model = scene.model.model();
        model.friction = friction;
        let mut sim = Simulation::with_rest(terrain, walls, rest, particles, model)?;
        sim.rest_bodies = rest_bodies;
        sim.fixed_dt = scene.time.dt;
        sim.openings = openings;
        sim.openings.start(sim.particles.len() as u32);
        let fed = !(scene.inflow.is_empty() && scene.source.is_empty());
        if sim.particles.is_empty() && !fed {
            return Err(Error::input(
                &scene.path,
                "[[fluid]]",
                "no fluid lies inside the walls",
                "move the fluid bodies inside the domain outline and outside islands",
            ));
        }
        // Targets (by id): a body at rest is filled so that every height is its depth below
        // the level. A body filled to a level that is not at rest (released at t = 0) is
        // filled so that its heights are those of its water columns, d_i C_i / C̄: the same
        // depth where the neighbourhood is whole, and the smoothed edge where it is cut off,
        // so its open edge is not inflated (Σ V = ∫ (η − b)₊ dA). Other bodies keep V = d A.
        let at_rest: Vec<bool> = sim.rest_bodies.iter().map(|r| r.at_rest).collect();
        let open_level: Vec<bool> = scene
            .fluid
            .iter()
            .zip(&at_rest)
            .map(|(f, &r)| f.level.is_some() && !r)
            .collect();
        let coverage = if open_level.iter().any(|&o| o) {
            let areas: Vec<f64> = {
                let p = &sim.particles;
                (0..p.len())
                    .map(|i| p.vol[i] / depth[p.id[i] as usize])
                    .collect()
            };
            let c = sim.stepper.coverage(&sim.particles, &areas);
            let mut by_id = vec![0.0; c.len()];
            for (i, &ci) in c.iter().enumerate() {
                by_id[sim.particles.id[i] as usize] = ci;
            }
            by_id
        } else {
            Vec::new()
        };
        let full: Vec<f64> = scene
            .fluid
            .iter()
            .map(|f| {
                fluid::full_coverage(
                    f,
                    scene.model.dx,
                    scene.model.dimensions,
                    &sim.model().kernel,
                )
            })
            .collect();
        let mut targets: Vec<f64> = (0..depth.len())
            .map(|id| {
                let k = body_of[id];
                if at_rest[k] {
                    depth[id]
                } else if open_level[k] {
                    depth[id] * coverage[id] / full[k]
                } else {
                    f64::NAN
                }
            })
            .collect();
        if targets.iter().any(|t| t.is_finite()) {
            if sim.walls.is_some()
                && scene.model.shifting > 0.0
                && !sim.model().corrections.balanced()
            {
                // The difference form needs the lattice relaxed against the walls first,
                // keeping each target's surface elevation η = b + d.
                let eta_by_id: Vec<f64> = {
                    let p = &sim.particles;
                    let mut e = vec![0.0; p.len()];
                    for i in 0..p.len() {
                        let id = p.id[i] as usize;
                        e[id] = targets[id] + sim.terrain.elevation(p.x[i], p.y[i]);
                    }
                    e
                };
                // Volumes are settled a sweep at a time alongside: the shifts even out
                // C = Σ A W, which is 1 only where the heights are right, so lattice and
                // volumes converge together instead of each undoing the other.
                for _ in 0..RELAX_SWEEPS {
                    let domain = Domain {
                        terrain: &sim.terrain,
                        walls: sim.walls.as_ref(),
                        rest: &sim.rest,
                    };
                    let moved = sim
                        .stepper
                        .relax(&mut sim.particles, domain, RELAX_COEFFICIENT);
                    let p = &mut sim.particles;
                    for i in 0..p.len() {
                        let id = p.id[i] as usize;
                        let d = eta_by_id[id] - sim.terrain.elevation(p.x[i], p.y[i]);
                        if targets[id].is_finite() && p.h[i] > 0.0 && d > 0.0 {
                            p.vol[i] *= d / p.h[i];
                        }
                    }
                    if moved < RELAX_SETTLED {
                        break;
                    }
                }
                let p = &sim.particles;
                for i in 0..p.len() {
                    let id = p.id[i] as usize;
                    if targets[id].is_finite() {
                        targets[id] = eta_by_id[id] - sim.terrain.elevation(p.x[i], p.y[i]);
                    }
                }
            }
            sim.fill_with(&targets, progress);
        }
        sim.body_volumes = body_volumes(scene, &sim, &body_of);
        let still = !fed
            && !sim.rest_bodies.is_empty()
            && sim.rest_bodies.iter().all(|r| r.at_rest)
            && scene
                .fluid
                .iter()
                .all(|f| f.velocity == [0.0, 0.0] && f.hump.is_none());
        if still {
            sim.watch_still_water();
        }
        Ok(sim)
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
