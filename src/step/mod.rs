//! One time step, as a pipeline of small passes over the particles:
//! kick → drift → [neighbours] → [height] → [forces] → kick (design.md §6).
//!
//! Each pass lives in its own module. A pass that a scene does not need (the slope term on a
//! flat bed, viscosity at μ = 0) is not run at all.

pub mod boundary;
pub mod correction;
pub mod fill;
pub mod forces;
pub mod friction;
pub mod height;
pub mod integrate;
mod lanes;
pub mod neighbours;
pub mod pressure;
pub mod refine;
pub mod shifting;
pub mod wall_mass;

use crate::kernel::Kernel;
use crate::world::particles::Particles;
use crate::world::rest::RestLevel;
use crate::world::terrain::Terrain;
use crate::world::walls::Walls;
use correction::{Corrections, HeightModel, PressureForm};
use neighbours::CellGrid;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;
use wall_mass::WallMass;

/// Newton sweeps on the adaptive support per step. One sweep leaves h and l inconsistent
/// enough that the variational force no longer conserves energy: a jittered lake at rest
/// gained 4× its energy in 3000 steps. Two sweeps conserve it to 1e-4 (tests/behaviour/conservation.rs).
const ADAPT_SWEEPS: usize = 2;

/// Non-penetration distance from walls, in particle spacings: with the balanced form, whose
/// wall repulsion turns particles back from 0.4 Δx, the layer is thinner, since it takes a
/// particle's normal velocity away (energy lost at every touch).
const D_MIN: f64 = 0.25;
const D_MIN_BALANCED: f64 = 0.15;

/// Closer than this to a wall (in particle spacings: the clearance particles start with),
/// shifting moves a particle only along the wall.
const SHIFT_CLEARANCE: f64 = 0.3;

/// The physical and numerical parameters of the SPH model.
#[derive(Debug, Clone)]
pub struct Model {
    /// Gravitational acceleration g (m/s²).
    pub g: f64,
    /// Kinematic viscosity μ (m²/s) of E5.
    pub viscosity: f64,
    /// Numerical viscosity α: adds μ = α l √(g h) to E5 (see [`forces::viscosity`]). The
    /// viscosity pass is off only when μ, α, the bore viscosity, the Riemann dissipation and
    /// the shock viscosity are all 0.
    pub artificial_viscosity: f64,
    /// Bore viscosity: approaching pairs in a bore add this times the bore sensor to α
    /// (see [`forces::bore_sensor`]); 0 switches the sensor off.
    pub bore_viscosity: f64,
    /// Riemann dissipation β: approaching pairs add ν_ij = β l̄_ij (c̄_ij − w_ij) to E5
    /// (see [`forces::Viscosity::beta`]); 0 = off.
    pub riemann_dissipation: f64,
    /// Shock viscosity q: approaching pairs add ν_ij = min(q l̄_ij |w_ij|, [`forces::SHOCK_CAP`]
    /// l̄_ij c̄_ij) to E5 (see [`forces::Viscosity::q`]); 0 = off.
    pub shock_viscosity: f64,
    /// Smoothing kernel, with its smoothing length.
    pub kernel: Kernel,
    /// CFL number C of dt = C min_i l_i / (√(g h_i) + |u_i|) (design.md §6).
    pub cfl: f64,
    /// Initial particle spacing Δx (m); sets η = l/Δx for adaptive supports.
    pub dx: f64,
    /// Per axis, the periodic interval [a, b) if that axis wraps around.
    pub period: [Option<[f64; 2]>; 2],
    /// Fixed or adaptive support radius.
    pub smoothing: Smoothing,
    /// The corrected kernels (design.md §3).
    pub corrections: Corrections,
    /// How walls enter the sums: mirror particles or straight-wall tables.
    pub wall_model: WallModel,
    /// Particle-shifting coefficient D (0: off); see [`shifting`].
    pub shifting: f64,
    /// Bed friction (Manning), applied implicitly with each half kick.
    pub friction: friction::Friction,
    /// Strength k of the balanced form's short-range repulsion ([`pressure::Repulsion`];
    /// 0: off).
    pub repulsion: f64,
    /// Particle splitting and merging ([`refine`]; none: off). Needs an adaptive support.
    pub refinement: Option<refine::Refinement>,
}

/// How the kernel support l_i is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum Smoothing {
    /// l_i = l for every particle (Lee & Han 2010). A lone particle keeps the height
    /// V W(0), about a third of the initial depth, so dry fronts cannot thin out.
    Fixed,
    /// l_i = l (d_i/h_i)^{1/D} with d_i the particle's reference depth (Vacondio et al.
    /// 2013: l = η √(V/h) for a lattice particle of V = d Δx², η = l/Δx), so a thinning front
    /// spreads its particles' supports and its height can fall towards 0. Supports stay
    /// within [l/2, `max_ratio` · l]: the cap bounds the neighbour search and sets the floor
    /// height of a lone particle to its own V W(0, max_ratio · l) (it is held there).
    Adaptive {
        /// Largest support over the base support l.
        max_ratio: f64,
    },
}

/// How walls enter the SPH sums (design.md §4). Non-penetration applies to both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WallModel {
    /// Mirror particles, generated on the fly from parry's nearest points and normals: the
    /// neighbourhood reflected behind each wall within the support (and doubly reflected at
    /// corners), so the truncated sums are completed by the lattice itself.
    #[default]
    Mirror,
    /// B1 and B2 from the kernel mass behind the walls, Γ, integrated exactly over the
    /// region beyond the first wall along each ray ([`wall_mass`]): the height is
    /// renormalised, h = S/(1 − Γ), and with the balanced form the wall force is the exact
    /// gradient of the energy (Kulasegaram's γ = 1 − Γ). The default with the balanced form.
    Tables,
    /// No wall terms in the sums; a distance penalty a += g (1 − d/l)² n pushes particles
    /// within one support away from the wall, after the authors' 2010 flood paper
    /// (v += c (2l − d) n). The crude baseline the other two are measured against.
    Penalty,
}

impl WallModel {
    /// Every wall model by its scene name (`[model] walls`), for the validation, the CLI's
    /// benchmarks and the tests.
    pub const ALL: [(&'static str, WallModel); 3] = [
        ("mirror", WallModel::Mirror),
        ("tables", WallModel::Tables),
        ("penalty", WallModel::Penalty),
    ];

    /// The model's scene name.
    pub fn name(self) -> &'static str {
        WallModel::ALL
            .iter()
            .find(|(_, m)| *m == self)
            .map_or("", |(n, _)| n)
    }
}

/// What the fluid moves over and between, and the state it rests in: the bed, the walls and
/// the rest level.
#[derive(Clone, Copy)]
pub struct Domain<'a> {
    /// The bed b(x, y).
    pub terrain: &'a Terrain,
    /// The walls, if the scene has any.
    pub walls: Option<&'a Walls>,
    /// The rest level the balanced form measures pressure against.
    pub rest: &'a RestLevel,
}

/// The terms a scene switched on, as reported in `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct Terms {
    /// E3/E4: always on.
    pub pressure: bool,
    /// E4b: off on a flat bed.
    pub terrain_slope: bool,
    /// E5: off when μ = 0.
    pub viscosity: bool,
    /// The height model, kernel gradient and pressure form in use.
    pub corrections: Corrections,
    /// Wall handling (B1, B2 for the non-difference form, non-penetration).
    pub walls: bool,
}

/// Wall-clock seconds spent in each stage, summed over the run.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// Binning and reordering (s).
    pub neighbours: f64,
    /// Height pass (s).
    pub height: f64,
    /// Force passes (s).
    pub forces: f64,
    /// Kicks, drifts and the time-step reduction (s).
    pub integrate: f64,
    /// Frames, CSVs and renders (s); filled in by the output layer.
    pub output: f64,
}

/// What [`Stepper::step_with`] calls between the drift and the evaluation: the particles and
/// their positions before the drift.
pub type Between<'a> = &'a mut dyn FnMut(&mut Particles, &[[f64; 2]]);

impl StageTimes {
    /// The time spent in each stage since `before` (the output stage excluded), for timing a
    /// span of steps.
    pub fn since(&self, before: &StageTimes) -> StageTimes {
        StageTimes {
            neighbours: self.neighbours - before.neighbours,
            height: self.height - before.height,
            forces: self.forces - before.forces,
            integrate: self.integrate - before.integrate,
            output: 0.0,
        }
    }
}

/// Runs the passes of a step; owns the neighbour grid and scratch buffers so that a step
/// allocates nothing once the buffers have grown to the particle count.
#[derive(Debug)]
pub struct Stepper {
    model: Model,
    terms: Terms,
    grid: CellGrid,
    grad_h: Vec<[f64; 2]>,
    /// Bed elevation at each particle, for the difference form on η.
    bed: Vec<f64>,
    /// The kernel mass behind walls, for the `tables` wall model.
    wall_mass: Option<WallMass>,
    /// Balanced form: per particle, the rest depth H_i and c_i = ψ_i/(Ω_i γ_i).
    href: Vec<f64>,
    coef: Vec<f64>,
    /// Per particle: the walls it sees (occluders, and mirrors in the mirror model).
    views: boundary::WallViews,
    /// Per particle: the shift to apply after the next drift.
    shift: Vec<[f64; 2]>,
    /// Per particle: the bore sensor of the numerical viscosity.
    bore: Vec<f64>,
    /// The largest shock viscosity of any pair in the last force evaluation (m²/s, f64
    /// bits), for the viscous step bound.
    shock_nu: AtomicU64,
    /// Each particle's kernel factors at its support, for the force sweep.
    kf: Vec<crate::kernel::Factors>,
    /// Positions before the drift, for the wall-crossing test.
    old: Vec<[f64; 2]>,
    /// Particle-steps in which non-penetration moved a particle, summed over the run.
    pub wall_corrections: u64,
    /// Time per stage so far.
    pub times: StageTimes,
    /// Particle-evaluations whose correction matrix M was singular and fell back to the
    /// uncorrected kernel, summed over the run.
    pub singular_fallbacks: u64,
}

impl Stepper {
    /// A stepper for `model` over `terrain`; decides once which terms the scene needs.
    pub fn new(model: Model, domain: Domain) -> Self {
        let terrain = domain.terrain;
        let has_walls = domain.walls.is_some_and(|w| !w.is_empty());
        let terms = Terms {
            pressure: true,
            terrain_slope: !terrain.is_flat(),
            viscosity: model.viscosity > 0.0
                || model.artificial_viscosity > 0.0
                || model.bore_viscosity > 0.0
                || model.riemann_dissipation > 0.0
                || model.shock_viscosity > 0.0,
            corrections: model.corrections,
            walls: has_walls,
        };
        let grid = CellGrid::new(model.kernel.support(), model.period);
        let wall_mass = (has_walls && model.wall_model == WallModel::Tables)
            .then(|| WallMass::new(&model.kernel));
        Stepper {
            model,
            terms,
            grid,
            grad_h: Vec::new(),
            bed: Vec::new(),
            wall_mass,
            href: Vec::new(),
            coef: Vec::new(),
            views: boundary::WallViews::default(),
            old: Vec::new(),
            shift: Vec::new(),
            bore: Vec::new(),
            shock_nu: Default::default(),
            kf: Vec::new(),
            wall_corrections: 0,
            times: StageTimes::default(),
            singular_fallbacks: 0,
        }
    }

    /// The model being stepped.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Which terms are evaluated.
    pub fn terms(&self) -> &Terms {
        &self.terms
    }

    /// Bytes held by the stepper: the neighbour grid and the per-particle scratch buffers.
    pub fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes()
            + self.grad_h.capacity() * 16
            + self.bed.capacity() * 8
            + self.views.heap_bytes()
            + self.href.capacity() * 8
            + self.coef.capacity() * 8
            + self.shift.capacity() * 16
            + self.bore.capacity() * 8
            + self.kf.capacity() * 16
            + self.old.capacity() * 16
    }

    /// The neighbour grid, valid for the particle order after the last step.
    pub fn grid(&self) -> &CellGrid {
        &self.grid
    }

    /// The shifts the last evaluation computed, to be applied after the next drift: the one
    /// piece of a step's state that lives in the stepper, so a checkpoint saves it.
    pub fn pending_shift(&self) -> &[[f64; 2]] {
        &self.shift
    }

    /// Takes up a saved state exactly where it stopped, without evaluating: positions,
    /// heights, supports and accelerations are the saved ones, and `shift` is what the
    /// saved run's last evaluation computed. The grid is rebuilt over the particles, whose
    /// saved order is already cell order, so the rebuild is the identity permutation and
    /// every later sum runs in the order it would have run uninterrupted.
    /// Returns false if the rebuild did reorder them (the state was not saved after a step).
    pub fn restore(&mut self, p: &mut Particles, shift: Vec<[f64; 2]>) -> bool {
        let before = p.id.clone();
        self.grid.rebuild(p);
        self.shift = shift;
        before == p.id
    }

    /// Sets every support to the base support and, for adaptive supports, iterates the
    /// support update to convergence at the initial positions; then evaluates forces.
    pub fn initialise(&mut self, p: &mut Particles, domain: Domain) {
        let l0 = self.model.kernel.support();
        p.l.iter_mut().for_each(|l| *l = l0);
        p.omega.iter_mut().for_each(|o| *o = 1.0);
        if let Smoothing::Adaptive { .. } = self.model.smoothing {
            self.grid.rebuild(p);
            let walls = domain.walls.filter(|_| self.terms.walls);
            // Each sweep moves l by at most 25 %; 30 sweeps settle it to round-off. The walls
            // are seen again at each support (a step's sweeps carry Γ to first order only).
            for _ in 0..30 {
                self.wall_pass(p, walls, false);
                self.adapt(p, walls, 1);
            }
        }
        self.evaluate(p, domain);
        if self.model.corrections.height == HeightModel::Shepard {
            // E7's areas start from the summed height at t = 0, then follow continuity.
            // (The first evaluation divided by Σ A W with areas V/depth; redo it.)
            self.grid.rebuild(p);
            let walls = domain.walls.filter(|_| self.terms.walls);
            self.wall_pass(p, walls, false);
            self.raw_height(p, walls);
            for i in 0..p.len() {
                p.area[i] = p.vol[i] / p.h[i];
            }
            self.evaluate(p, domain);
        }
    }

    /// Wall data for the current particle order: mirrors, or the B1/B2 table terms; Γ at
    /// the current supports when `gamma` or the support is fixed (the adaptive sweeps
    /// integrate their own).
    fn wall_pass(&mut self, p: &Particles, walls: Option<&Walls>, gamma: bool) {
        let Some(w) = walls.filter(|_| self.terms.walls) else {
            return;
        };
        let mirror = self.model.wall_model == WallModel::Mirror;
        let dx = self.model.dx;
        let options = boundary::ViewOptions {
            mirrors: mirror,
            dx,
            gamma: gamma || self.model.smoothing == Smoothing::Fixed,
        };
        boundary::wall_views(w, p, options, self.wall_mass.as_ref(), &mut self.views);
    }

    /// Heights (and, with a fixed support, the raw gradient Σ V ∇W): with the variational
    /// walls, h = S/γ, and Γ is left at the final supports for the forces.
    fn raw_height(&mut self, p: &mut Particles, walls: Option<&Walls>) {
        match self.model.smoothing {
            Smoothing::Fixed => {
                self.grad_h.resize(p.len(), [0.0; 2]);
                let v = self.terms.walls.then_some(&self.views);
                height::height_and_gradient(&self.grid, &self.model.kernel, v, p, &mut self.grad_h);
                if walls.is_some() && self.wall_mass.is_some() {
                    boundary::compensate_height(&self.views, p);
                }
            }
            Smoothing::Adaptive { .. } => {
                // With the variational walls this leaves Γ at the final supports, so the forces
                // see the walls' exact mass.
                self.adapt(p, walls, ADAPT_SWEEPS);
            }
        }
    }

    /// `sweeps` Newton sweeps on the adaptive supports ([`height::adapt_support`]).
    fn adapt(&mut self, p: &mut Particles, walls: Option<&Walls>, sweeps: usize) {
        if let Smoothing::Adaptive { max_ratio } = self.model.smoothing {
            let l0 = self.model.kernel.support();
            let bounds = height::SupportBounds {
                min: 0.5 * l0,
                max: max_ratio * l0,
            };
            let around = height::AdaptWalls {
                views: self.terms.walls.then_some(&mut self.views),
                mass: walls.zip(self.wall_mass.as_ref()).map(|(w, m)| (m, w)),
            };
            let kernel = &self.model.kernel;
            height::adapt_support(&self.grid, kernel, l0, bounds, around, sweeps, p);
            self.grid.set_reach(&p.l);
        }
    }

    /// Recomputes neighbours, heights and accelerations at the current positions.
    pub fn evaluate(&mut self, p: &mut Particles, domain: Domain) {
        let terrain = domain.terrain;
        let t0 = Instant::now();
        self.grid.rebuild(p);
        let walls = domain.walls.filter(|_| self.terms.walls);
        self.wall_pass(p, walls, false);
        let t1 = Instant::now();
        let c = self.model.corrections;
        // Plain E4 with a fixed support comes out of the height pass itself.
        self.raw_height(p, walls);
        if c.balanced() {
            self.balanced(p, domain, walls, t0, t1);
            return;
        }
        // Only the other forms read ∇h (the balanced adaptive step holds no such buffer).
        self.grad_h.resize(p.len(), [0.0; 2]);
        let kernel = &self.model.kernel;
        let shepard = c.height == HeightModel::Shepard;
        if shepard {
            correction::shepard(
                &self.grid,
                kernel,
                self.terms.walls.then_some(&self.views),
                p,
            );
        }
        let tables = walls.is_some() && self.model.wall_model == WallModel::Tables;
        let plain = c.plain_pressure();
        if plain && matches!(self.model.smoothing, Smoothing::Adaptive { .. }) {
            height::gradient_adaptive(
                &self.grid,
                kernel,
                self.terms.walls.then_some(&self.views),
                p,
                &mut self.grad_h,
            );
        }
        let difference = c.pressure == PressureForm::Difference;
        let bed_in_sph = difference && self.terms.terrain_slope;
        if bed_in_sph {
            self.bed.resize(p.len(), 0.0);
            self.bed
                .par_iter_mut()
                .zip(p.x.par_iter().zip(p.y.par_iter()))
                .for_each(|(b, (&x, &y))| *b = terrain.elevation(x, y));
        }
        if !plain || shepard {
            let bed = bed_in_sph.then_some(&self.bed[..]);
            let n = correction::gradient(
                &self.grid,
                kernel,
                c,
                correction::Want {
                    gradient: !plain,
                    divergence: shepard,
                },
                correction::Around {
                    bed,
                    views: self.terms.walls.then_some(&self.views),
                },
                p,
                &mut self.grad_h,
            );
            self.singular_fallbacks += n as u64;
        }
        let t2 = Instant::now();
        // The difference form already holds the bed (∇η); otherwise add E4b analytically.
        let slope = (self.terms.terrain_slope && !bed_in_sph).then_some(terrain);
        forces::pressure_and_slope(self.model.g, &self.grad_h, slope, p);
        if tables && !difference {
            boundary::pressure_term(self.model.g, &self.views, p);
        }
        if let Some(w) = walls.filter(|_| self.model.wall_model == WallModel::Penalty) {
            boundary::penalty(w, self.model.g, p);
        }
        self.viscosity_and_shifting(p);
        let t3 = Instant::now();
        self.times.neighbours += (t1 - t0).as_secs_f64();
        self.times.height += (t2 - t1).as_secs_f64();
        self.times.forces += (t3 - t2).as_secs_f64();
    }

    /// The balanced form's passes after the heights: coefficients, then one force sweep.
    fn balanced(
        &mut self,
        p: &mut Particles,
        domain: Domain,
        walls: Option<&Walls>,
        t0: Instant,
        t1: Instant,
    ) {
        let around = pressure::Around {
            g: self.model.g,
            terrain: domain.terrain,
            rest: domain.rest,
            views: self.terms.walls.then_some(&self.views),
            walls,
            repulsion: self.repulsion(),
        };
        pressure::coefficients(&around, p, &mut self.href, &mut self.coef);
        let t2 = Instant::now();
        let kernel = self.model.kernel;
        if matches!(self.model.smoothing, Smoothing::Fixed) {
            // One support for all: one set of factors (16 B/particle saved).
            self.kf.clear();
            self.kf.push(kernel.factors_at(kernel.support()));
        } else {
            self.kf.resize(p.len(), Default::default());
            self.kf
                .par_iter_mut()
                .zip(p.l.par_iter())
                .for_each(|(f, &l)| *f = kernel.factors_at(l));
        }
        // The bore sensor first: the viscosity that rides in the force sweep reads it.
        let (visc, bore) = (self.viscosity(), self.model.bore_viscosity);
        if self.terms.viscosity && bore > 0.0 {
            let g = self.model.g;
            forces::bore_sensor(&self.grid, &kernel, g, around.views, p, &mut self.bore);
        }
        let shock_nu = &self.shock_nu;
        shock_nu.store(0, Ordering::Relaxed);
        let viscous = self.terms.viscosity.then(|| forces::ViscousPairs {
            c: visc,
            bore: (bore > 0.0).then_some((bore, &self.bore[..])),
            kernel,
            largest: (self.model.shock_viscosity > 0.0).then_some(shock_nu),
        });
        let inputs = pressure::ForceInputs {
            href: &self.href,
            coef: &self.coef,
            kf: &self.kf,
            viscous: viscous.as_ref(),
        };
        pressure::accelerations(&self.grid, &kernel, &around, inputs, p);
        self.shifting(p);
        let t3 = Instant::now();
        self.times.neighbours += (t1 - t0).as_secs_f64();
        self.times.height += (t2 - t1).as_secs_f64();
        self.times.forces += (t3 - t2).as_secs_f64();
    }

    /// The non-penetration distance (m).
    fn d_min(&self) -> f64 {
        let f = if self.model.corrections.balanced() {
            D_MIN_BALANCED
        } else {
            D_MIN
        };
        f * self.model.dx
    }

    /// The balanced form's repulsion for this model.
    pub fn repulsion(&self) -> pressure::Repulsion {
        let strength = if self.model.corrections.balanced() {
            self.model.repulsion
        } else {
            0.0
        };
        pressure::Repulsion::new(strength, self.model.dx, self.model.kernel.dim())
    }

    /// The energies of the current state ([`pressure::energy`]); heights must be current.
    /// Only the balanced form measures its internal energy against the rest level; the
    /// others against a still datum (the physical potential energy).
    pub fn energy(&self, p: &Particles, domain: Domain) -> pressure::Energy {
        let none = RestLevel::none();
        let around = pressure::Around {
            g: self.model.g,
            terrain: domain.terrain,
            rest: self.energy_rest(domain.rest, &none),
            views: self.terms.walls.then_some(&self.views),
            walls: domain.walls.filter(|_| self.terms.walls),
            repulsion: self.repulsion(),
        };
        pressure::energy(&self.grid, &around, p)
    }

    /// The rest level the energy is measured against: the scene's with the balanced form,
    /// none with the others.
    pub fn energy_rest<'a>(&self, rest: &'a RestLevel, none: &'a RestLevel) -> &'a RestLevel {
        if self.model.corrections.balanced() {
            rest
        } else {
            none
        }
    }

    /// E5's coefficients.
    fn viscosity(&self) -> forces::Viscosity {
        let m = &self.model;
        forces::Viscosity {
            mu: m.viscosity,
            alpha: m.artificial_viscosity,
            beta: m.riemann_dissipation,
            q: m.shock_viscosity,
            g: m.g,
        }
    }

    /// E5 (and the bore sensor), then particle shifting, each when the scene asks for it.
    fn viscosity_and_shifting(&mut self, p: &mut Particles) {
        if self.terms.viscosity {
            let m = &self.model;
            if m.bore_viscosity > 0.0 {
                forces::bore_sensor(
                    &self.grid,
                    &m.kernel,
                    m.g,
                    self.terms.walls.then_some(&self.views),
                    p,
                    &mut self.bore,
                );
            }
            self.set_shock_viscosity_max(0.0);
            let m = &self.model;
            forces::viscosity(
                &self.grid,
                &m.kernel,
                self.viscosity(),
                (m.bore_viscosity > 0.0).then_some((m.bore_viscosity, &self.bore[..])),
                self.terms.walls.then_some(&self.views),
                (m.shock_viscosity > 0.0).then_some(&self.shock_nu),
                p,
            );
        }
        self.shifting(p);
    }

    /// Particle shifting, when the scene asks for it.
    fn shifting(&mut self, p: &mut Particles) {
        if self.model.shifting > 0.0 {
            shifting::compute(
                &self.grid,
                &self.model.kernel,
                self.terms.walls.then_some(&self.views),
                shifting::Shift {
                    coefficient: self.model.shifting,
                    clearance: SHIFT_CLEARANCE * self.model.dx,
                },
                p,
                &mut self.shift,
            );
        }
    }

    /// One relaxation sweep at rest: evaluates, then moves the particles by shifts of
    /// coefficient `coefficient` only (velocities untouched), keeping them inside the walls.
    /// Used before generation to a level, so the lattice cut by a wall at any angle starts as
    /// an even layer instead of the ragged edge of a lattice. Returns the largest shift over
    /// Δx, so a caller can stop once the lattice has settled.
    pub fn relax(&mut self, p: &mut Particles, domain: Domain, coefficient: f64) -> f64 {
        let running = self.model.shifting;
        self.model.shifting = coefficient;
        self.evaluate(p, domain);
        self.model.shifting = running;
        self.old.resize(p.len(), [0.0; 2]);
        for (o, (&x, &y)) in self.old.iter_mut().zip(p.x.iter().zip(&p.y)) {
            *o = [x, y];
        }
        shifting::apply(p, &self.shift);
        if let Some(w) = domain.walls.filter(|_| self.terms.walls) {
            boundary::enforce(w, self.d_min(), &self.old, p);
        }
        let largest = self
            .shift
            .iter()
            .map(|s| s[0].hypot(s[1]))
            .fold(0.0, f64::max);
        largest / self.model.dx
    }

    /// One kick-drift-kick step of length `dt` (s). Accelerations must be current
    /// (from [`Stepper::evaluate`] or the previous step).
    pub fn step(&mut self, p: &mut Particles, domain: Domain, dt: f64) {
        self.step_with(p, domain, dt, None);
    }

    /// [`Stepper::step`], calling `between` after the drift and before the evaluation, with
    /// the particles and their positions before the drift: the one place particles may be
    /// added or removed (inlets, outlets), so the evaluation and the second half kick
    /// already see the new set.
    pub fn step_with(
        &mut self,
        p: &mut Particles,
        domain: Domain,
        dt: f64,
        between: Option<Between>,
    ) {
        let t0 = Instant::now();
        integrate::kick(p, 0.5 * dt);
        friction::apply(p, &self.model.friction, self.model.g, 0.5 * dt);
        let walls = domain.walls.filter(|_| self.terms.walls);
        if walls.is_some() || between.is_some() {
            self.old.resize(p.len(), [0.0; 2]);
            self.old
                .par_iter_mut()
                .zip(p.x.par_iter().zip(p.y.par_iter()))
                .for_each(|(o, (&x, &y))| *o = [x, y]);
        }
        integrate::drift(p, dt);
        if self.model.shifting > 0.0 && self.shift.len() == p.len() {
            shifting::apply(p, &self.shift);
        }
        if let Some(w) = walls {
            let n = boundary::enforce(w, self.d_min(), &self.old, p);
            self.wall_corrections += n as u64;
        }
        if self.model.corrections.height == HeightModel::Shepard {
            correction::evolve_area(p, dt);
        }
        if let Some(between) = between {
            between(p, &self.old);
        }
        self.times.integrate += t0.elapsed().as_secs_f64();
        self.evaluate(p, domain);
        let t1 = Instant::now();
        integrate::kick(p, 0.5 * dt);
        friction::apply(p, &self.model.friction, self.model.g, 0.5 * dt);
        self.times.integrate += t1.elapsed().as_secs_f64();
    }

    /// The largest shock viscosity q l̄ |w| of any pair in the last force evaluation (m²/s;
    /// 0 without `shock_viscosity`): the next step's viscous bound.
    pub fn shock_viscosity_max(&self) -> f64 {
        f64::from_bits(self.shock_nu.load(Ordering::Relaxed))
    }

    /// Sets [`Stepper::shock_viscosity_max`], for a run resumed from a checkpoint.
    pub fn set_shock_viscosity_max(&mut self, nu: f64) {
        self.shock_nu.store(nu.to_bits(), Ordering::Relaxed);
    }

    /// The largest stable step (s): the CFL limit C min_i l_i / (√(g h_i) + |u_i|), a force
    /// limit 0.25 min_i √(l_i / |a_i|) and the viscous limit 0.125 l²/ν, with ν the largest
    /// viscosity of any pair (bounded a priori for μ, α, the bore and Riemann terms, measured
    /// by the last force evaluation for the shock viscosity). Infinite for fluid at rest under
    /// g = 0. Also reports the fastest particle, for blow-up detection.
    pub fn stable_dt(&self, p: &Particles) -> StepLimit {
        let mut lim = integrate::limits(p, self.model.g);
        let mut dt = (self.model.cfl * lim.cfl_time).min(0.25 * lim.force_time);
        if self.terms.viscosity {
            // The numerical part is bounded by α l c, so its limit is 0.125 l / (α c).
            let l = self.model.kernel.support();
            // The Riemann part is β l (c̄ − w) with c̄ − w ≤ c_max + 2|u|_max ≤ 2 max(c + |u|).
            let alpha = self.model.artificial_viscosity
                + self.model.bore_viscosity
                + 2.0 * self.model.riemann_dissipation;
            // The shock part, q l̄ |w|, as the last force evaluation found it at its largest.
            let shock = self.shock_viscosity_max();
            let nu = self.model.viscosity + alpha * l * lim.max_wave_speed + shock;
            dt = dt.min(0.125 * l * l / nu);
        }
        lim.dt = dt;
        lim
    }
}

/// What limits the time step, and the state that a blow-up check needs.
#[derive(Debug, Clone, Copy)]
pub struct StepLimit {
    /// The stable step (s).
    pub dt: f64,
    /// max_i √(g h_i) + |u_i| (m/s).
    pub max_wave_speed: f64,
    /// min_i l_i / (√(g h_i) + |u_i|) (s).
    pub cfl_time: f64,
    /// min_i √(l_i / |a_i|) (s).
    pub force_time: f64,
    /// Index (current order) of the particle with the largest wave speed, or of the first
    /// particle whose state is not finite.
    pub worst: usize,
    /// False if any position, velocity, height or acceleration is NaN or infinite.
    pub finite: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`WallModel::ALL`]'s names are the ones a scene file uses, so validation and the CLI
    /// name each model as the user writes it.
    #[test]
    fn wall_model_names_are_the_scene_names() {
        for (name, model) in WallModel::ALL {
            let parsed: WallModel = serde_json::from_str(&format!("\"{name}\"")).unwrap();
            assert_eq!(parsed, model, "{name}");
            assert_eq!(model.name(), name);
        }
    }
}
