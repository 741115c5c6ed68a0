//! Particle refinement: splitting where a front thins, merging where water pools
//! (Vacondio et al. 2013, "Shallow water SPH for flooding with dynamic particle coalescing
//! and splitting", Adv. Water Resources 58; the splitting pattern of Vacondio et al. 2012,
//! Int. J. Numer. Meth. Fluids 69, 1377–1410).
//!
//! With an adaptive support a particle's support follows its height, l_i = l (d_i/h_i)^{1/D}
//! (design.md E3 with Vacondio's η √(V/h)), so a thinning front spreads its particles'
//! supports until the cap `max_ratio` holds them and its height cannot fall further; a pool
//! deeper than its particles' generation depth shrinks them to the floor l/2 and its height
//! saturates at 2^D d_i. Refinement keeps each particle's spacing (V_i/h_i)^{1/D} within a
//! band around Δx instead (Vacondio's area criterion): a particle whose spacing grows past
//! `split` Δx becomes daughters of smaller volume, and two neighbours whose spacings both fall
//! below `merge` Δx become one. A daughter starts at [`SMOOTHING_RATIO`] of its parent's
//! support (its reference depth set to match), a merged particle at the support of the
//! pair's summed reference depths.
//!
//! Volume, momentum and the volume-weighted centroid are exact in both (a split keeps the
//! parent's velocity and centroid; a merge places the particle at the pair's centroid with its
//! momentum). The energy a refinement moves (a merge drops the pair's relative kinetic energy;
//! both move the potential a little) is measured by the caller and kept in the energy budget
//! (`EnergyBudget::refinement`).
//! The passes are deterministic: they scan the particles in index order (the cell order of the
//! last evaluation, the same for every thread count) and draw new ids from one counter.

use crate::step::Model;
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use crate::world::walls::Walls;
use serde::{Deserialize, Serialize};

/// `[model] refinement = { split = 2.0, merge = 0.6, min_volume = 0.01 }`: when particles
/// split and merge, by their spacing (V_i/h_i)^{1/D} against Δx (Vacondio's area criterion).
/// Needs an adaptive support.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Refinement {
    /// A particle splits when its spacing grows past this times Δx, (V_i/h_i)^{1/D} > split Δx:
    /// for a particle generated at depth d, when its height falls below d / split^D. 0 never
    /// splits.
    pub split: f64,
    /// Two neighbours merge when both spacings fall below this times Δx. 0 never merges. At
    /// most split / 3: a daughter's spacing is λ^{1/D} its parent's (λ = 0.137 in 2D, ½ in 1D)
    /// and a merged pair's 2^{1/D} theirs, and neither may cross the other threshold at once.
    pub merge: f64,
    /// Smallest volume a daughter may have, as a fraction of the largest particle volume at
    /// the start: bounds how often a lineage splits (0.01: twice in 2D, six times in 1D) and so
    /// the particle count at a front.
    pub min_volume: f64,
}

impl Default for Refinement {
    fn default() -> Self {
        Refinement {
            split: 2.0,
            merge: 0.6,
            min_volume: 0.01,
        }
    }
}

/// Vacondio et al. (2012)'s hexagonal pattern: the centre daughter's share of the parent's
/// volume and each of the six vertex daughters' share, optimised there for the least density
/// error (PySPH's SWE-SPH uses the same numbers). They add up to 1 to within 1e-15; the centre
/// takes the remainder so that volume is exact.
pub const HEX_CENTRE: f64 = 0.178_705_766_141_917;
/// See [`HEX_CENTRE`].
pub const HEX_VERTEX: f64 = 0.136_882_287_617_319;
/// The vertices' distance from the centre, in the parent's smoothing lengths (l_i / 2).
pub const HEX_RADIUS: f64 = 0.4;
/// A daughter's support over its parent's (Vacondio et al.'s α = 0.9), in 1D and 2D. The
/// daughters' own relation would give √λ ≈ 0.4 of it (½ in 1D), but a support that small
/// samples the parent's unsplit neighbours too coarsely: one split in still water then moves
/// heights by 7.3 % (1D) and 34 % (2D), against 2.4 % and 8.1 % with 0.9 (measured by
/// `tests::a_split_in_still_water`, with the daughters' own support set by a switch not kept
/// in the code), and on Ritter's dam break (1D, Δx = 0.0125 m, `shallows validate --only
/// ritter_1d --modes refined`) the fan's mean error is 1.32 % against 0.27 %.
pub const SMOOTHING_RATIO: f64 = 0.9;

/// In 1D a particle splits into two halves a quarter of its spacing V/h either side: the
/// refined lattice of a uniform row, exactly.
const LINE_OFFSET: f64 = 0.25;

/// What refinement did over a run: counts, and the volume and momentum it moved (both should
/// be 0 to round-off; they are reported to show it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RefineStats {
    /// Particles split (each into 7 daughters in 2D, 2 in 1D).
    pub splits: u64,
    /// Pairs merged.
    pub merges: u64,
    /// Largest |Σ V after − Σ V before| / Σ V of a refinement (relative).
    pub volume_error: f64,
    /// Largest |Σ V u after − Σ V u before| / (Σ V · max|u|) of a refinement (relative).
    pub momentum_error: f64,
}

/// The particle count at an output time, and the refinements up to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CountRow {
    /// Time (s).
    pub t: f64,
    /// Particles.
    pub particles: usize,
    /// Splits so far.
    pub splits: u64,
    /// Merges so far.
    pub merges: u64,
}

/// What a run's refinement carries from step to step and into a checkpoint.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RefineState {
    /// Smallest volume a daughter may have (m³, m² in 1D), fixed at the start.
    pub min_volume: f64,
    /// What the refinements did.
    pub stats: RefineStats,
    /// The particle count at each output time.
    pub counts: Vec<CountRow>,
}

/// The refinement pass: its settings, its state and its reused buffers.
#[derive(Debug, Clone, Default)]
pub struct Refiner {
    settings: Option<Refinement>,
    /// The base support l (m).
    base: f64,
    /// The lattice spacing Δx (m).
    dx: f64,
    dims: u8,
    /// What the run's refinements did.
    pub state: RefineState,
    /// Per particle: the partner it would merge with (or u32::MAX).
    partner: Vec<u32>,
    /// The planned merges (lower index first) and splits.
    pairs: Vec<[u32; 2]>,
    splits: Vec<u32>,
    keep: Vec<bool>,
    before: Option<Moments>,
}

impl Refiner {
    /// The refiner of `model` for particles whose largest volume is `largest`.
    pub fn new(model: &Model, largest: f64) -> Self {
        let min_volume = model.refinement.map_or(0.0, |s| s.min_volume * largest);
        Refiner::resumed(
            model,
            RefineState {
                min_volume,
                ..Default::default()
            },
        )
    }

    /// The refiner of `model` going on from `state` (a checkpoint's).
    pub fn resumed(model: &Model, state: RefineState) -> Self {
        Refiner {
            settings: model.refinement,
            base: model.kernel.support(),
            dx: model.dx,
            dims: model.kernel.dim(),
            state,
            ..Default::default()
        }
    }

    /// True when the scene asks for refinement.
    pub fn is_on(&self) -> bool {
        self.settings.is_some()
    }

    /// Finds the particles whose heights (from the last evaluation, binned in `grid`) have
    /// left the band: the pairs to merge and the particles to split. True if there are any;
    /// [`Refiner::commit`] then carries them out.
    pub fn plan(&mut self, grid: &CellGrid, walls: Option<&Walls>, p: &Particles) -> bool {
        self.pairs.clear();
        self.splits.clear();
        let Some(s) = self.settings else { return false };
        if p.is_empty() {
            return false;
        }
        if s.merge > 0.0 {
            self.plan_merges(grid, walls, s.merge * self.dx, p);
        }
        if s.split > 0.0 {
            self.plan_splits(walls, s.split * self.dx, p);
        }
        let any = !(self.pairs.is_empty() && self.splits.is_empty());
        if any {
            self.before = Some(moments(p));
        }
        any
    }

    /// Carries out the last plan (`grid` as given to it); new particles take ids from `next_id`. Returns how many
    /// particles were split and how many pairs merged.
    pub fn commit(
        &mut self,
        grid: &CellGrid,
        p: &mut Particles,
        next_id: &mut u32,
    ) -> (usize, usize) {
        // Splits first: they change only their own slots and append, so the merge pairs'
        // indices still hold.
        for k in 0..self.splits.len() {
            self.split_one(self.splits[k] as usize, p, next_id);
        }
        self.keep.clear();
        self.keep.resize(p.len(), true);
        for k in 0..self.pairs.len() {
            let [i, j] = self.pairs[k];
            self.merge_one(grid, i as usize, j as usize, p);
            self.keep[j as usize] = false;
        }
        if !self.pairs.is_empty() {
            p.retain(&self.keep);
        }
        let done = (self.splits.len(), self.pairs.len());
        if let Some(before) = self.before.take() {
            let after = moments(p);
            let st = &mut self.state.stats;
            st.splits += done.0 as u64;
            st.merges += done.1 as u64;
            st.volume_error = st
                .volume_error
                .max((after.vol - before.vol).abs() / before.vol);
            let scale = before.vol * before.speed.max(f64::MIN_POSITIVE);
            let dm = (after.mom[0] - before.mom[0]).hypot(after.mom[1] - before.mom[1]);
            st.momentum_error = st.momentum_error.max(dm / scale);
        }
        self.pairs.clear();
        self.splits.clear();
        done
    }

    /// Records the particle count at an output time.
    pub fn log_count(&mut self, t: f64, particles: usize) {
        let st = &self.state.stats;
        self.state.counts.push(CountRow {
            t,
            particles,
            splits: st.splits,
            merges: st.merges,
        });
    }

    /// Mutual nearest neighbours that both pool (spacing < merge · Δx): the lower index keeps the
    /// merged particle and its id. A pair whose centroid has a wall closer than the pair's
    /// separation is left alone (it might lie behind a concave corner).
    fn plan_merges(&mut self, grid: &CellGrid, walls: Option<&Walls>, below: f64, p: &Particles) {
        use rayon::prelude::*;
        let n = p.len();
        let dims = self.dims;
        let pools = |i: usize| spacing(dims, p, i) < below;
        self.partner.clear();
        self.partner.resize(n, u32::MAX);
        self.partner
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, partner)| {
                if !pools(i) {
                    return;
                }
                // The nearest pooling neighbour within the particle's own support, ties to the
                // lower index (the scan order is the cell order, so the same for every run).
                let mut best = (f64::INFINITY, u32::MAX);
                grid.for_each_neighbour(p.x[i], p.y[i], p.l[i], p, |j, _, _, r2| {
                    if j != i && pools(j) && (r2, j as u32) < best {
                        best = (r2, j as u32);
                    }
                });
                *partner = best.1;
            });
        for i in 0..n {
            let j = self.partner[i];
            if j == u32::MAX || (j as usize) < i || self.partner[j as usize] != i as u32 {
                continue;
            }
            if let Some(walls) = walls {
                let (at, sep) = centroid(grid, p, i, j as usize);
                if !walls.admits(at, sep) {
                    continue;
                }
            }
            self.pairs.push([i as u32, j]);
        }
    }

    /// The particles that have thinned (spacing > split · Δx) and whose daughters would keep a
    /// volume of at least the minimum and all lie in the water, clear of the walls.
    fn plan_splits(&mut self, walls: Option<&Walls>, above: f64, p: &Particles) {
        let smallest = if self.dims == 1 { 0.5 } else { HEX_VERTEX };
        let mut at = [[0.0; 2]; 7];
        for i in 0..p.len() {
            if p.h[i] <= 0.0
                || spacing(self.dims, p, i) <= above
                || smallest * p.vol[i] < self.state.min_volume
            {
                continue;
            }
            if let Some(walls) = walls {
                let k = self.daughters(p, i, &mut at);
                let clear = 0.1 * self.base;
                if !at[..k].iter().all(|&a| walls.admits(a, clear)) {
                    continue;
                }
            }
            self.splits.push(i as u32);
        }
    }

    /// Where particle i's daughters go; returns how many there are. In 2D the centre and
    /// the hexagon of radius [`HEX_RADIUS`] smoothing lengths (vertex 0 along +x), in 1D the
    /// two halves [`LINE_OFFSET`] spacings either side.
    fn daughters(&self, p: &Particles, i: usize, at: &mut [[f64; 2]; 7]) -> usize {
        let c = [p.x[i], p.y[i]];
        if self.dims == 1 {
            let off = LINE_OFFSET * p.vol[i] / p.h[i];
            at[0] = [c[0] - off, c[1]];
            at[1] = [c[0] + off, c[1]];
            2
        } else {
            let r = HEX_RADIUS * 0.5 * p.l[i];
            at[0] = c;
            for (m, a) in at[1..].iter_mut().enumerate() {
                let phi = std::f64::consts::FRAC_PI_3 * m as f64;
                *a = [c[0] + r * phi.cos(), c[1] + r * phi.sin()];
            }
            7
        }
    }

    /// Splits particle i: the first daughter keeps its slot and id, the others are appended.
    /// Each keeps the parent's velocity, height and acceleration (the next evaluation gives
    /// them their own) and takes its share of the volume; its support starts at
    /// [`SMOOTHING_RATIO`] × the parent's, with the reference depth that gives it there.
    fn split_one(&self, i: usize, p: &mut Particles, next_id: &mut u32) {
        const LINE: [f64; 2] = [0.5, 0.5];
        const HEX: [f64; 7] = [
            HEX_CENTRE, HEX_VERTEX, HEX_VERTEX, HEX_VERTEX, HEX_VERTEX, HEX_VERTEX, HEX_VERTEX,
        ];
        let mut at = [[0.0; 2]; 7];
        let k = self.daughters(p, i, &mut at);
        let shares: &[f64] = if self.dims == 1 { &LINE } else { &HEX };
        let (vol, h, area) = (p.vol[i], p.h[i], p.area[i]);
        let d = p.depth0[i] * SMOOTHING_RATIO.powi(self.dims as i32);
        let l = SMOOTHING_RATIO * p.l[i];
        // The first daughter takes what the others leave, so the volumes add up exactly.
        let mut vol_rest = 0.0;
        for m in 1..k {
            let vm = shares[m] * vol;
            vol_rest += vm;
            p.push(at[m], [p.u[i], p.v[i]], vm, h);
            let last = p.len() - 1;
            p.id[last] = *next_id;
            *next_id += 1;
            p.depth0[last] = d;
            p.area[last] = shares[m] * area;
            p.l[last] = l;
            p.ax[last] = p.ax[i];
            p.ay[last] = p.ay[i];
        }
        p.x[i] = at[0][0];
        p.y[i] = at[0][1];
        p.vol[i] = vol - vol_rest;
        p.depth0[i] = d;
        p.area[i] = area * p.vol[i] / vol;
        p.l[i] = l;
    }

    /// Merges j into i: at their centroid, with their momentum, volume and reference depth.
    fn merge_one(&self, grid: &CellGrid, i: usize, j: usize, p: &mut Particles) {
        let (vi, vj) = (p.vol[i], p.vol[j]);
        let w = vj / (vi + vj);
        // Along the minimum image (the neighbour binning wraps the result back).
        let [x, y] = centroid(grid, p, i, j).0;
        p.x[i] = x;
        p.y[i] = y;
        p.u[i] += w * (p.u[j] - p.u[i]);
        p.v[i] += w * (p.v[j] - p.v[i]);
        let h = p.h[i] + w * (p.h[j] - p.h[i]);
        p.vol[i] = vi + vj;
        p.depth0[i] += p.depth0[j];
        p.area[i] += p.area[j];
        p.h[i] = h;
        p.l[i] = self.support(p.depth0[i], h);
        p.ax[i] += w * (p.ax[j] - p.ax[i]);
        p.ay[i] += w * (p.ay[j] - p.ay[i]);
    }

    /// The support a particle of reference depth `d` has at height `h`: l (d/h)^{1/D}, the
    /// relation the adaptive sweeps solve (they refine it from here).
    fn support(&self, d: f64, h: f64) -> f64 {
        let r = d / h;
        self.base * if self.dims == 1 { r } else { r.sqrt() }
    }
}

/// Particle i's spacing (V_i/h_i)^{1/D} (m): Δx for a particle generated on the lattice at
/// its own depth.
fn spacing(dims: u8, p: &Particles, i: usize) -> f64 {
    let a = p.vol[i] / p.h[i];
    if dims == 1 { a } else { a.sqrt() }
}

/// The volume-weighted centroid of particles i and j (along the minimum image) and their
/// separation.
fn centroid(grid: &CellGrid, p: &Particles, i: usize, j: usize) -> ([f64; 2], f64) {
    let (dx, dy) = grid.min_image(p.x[j] - p.x[i], p.y[j] - p.y[i]);
    let w = p.vol[j] / (p.vol[i] + p.vol[j]);
    ([p.x[i] + w * dx, p.y[i] + w * dy], dx.hypot(dy))
}

#[derive(Debug, Clone, Copy)]
struct Moments {
    vol: f64,
    mom: [f64; 2],
    speed: f64,
}

/// Σ V, Σ V u and max |u|.
fn moments(p: &Particles) -> Moments {
    let mut m = Moments {
        vol: 0.0,
        mom: [0.0; 2],
        speed: 0.0,
    };
    // Compensated, so that the volume check reads the refinement, not the sum's rounding.
    m.vol = p.total_volume();
    for i in 0..p.len() {
        m.mom[0] += p.vol[i] * p.u[i];
        m.mom[1] += p.vol[i] * p.v[i];
        m.speed = m.speed.max(p.u[i].hypot(p.v[i]));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Kernel, KernelKind};
    use crate::step::correction::Corrections;
    use crate::step::{Domain, Model, Smoothing, Stepper, WallModel};
    use crate::world::rest::RestLevel;
    use crate::world::terrain::Terrain;

    /// Still water on a periodic lattice of `spread` × Δx (Δx = 0.1, n × n, or n × 1 in 1D)
    /// of particles generated 1 m deep on Δx: the water is 1/spread^D m deep, and the
    /// supports `spread` × the base support, as at a front that has thinned.
    fn lake(dims: u8, n: usize, spread: f64) -> (Model, Particles) {
        let dx = 0.1;
        let s = spread * dx;
        let mut p = Particles::default();
        let rows = if dims == 1 { 1 } else { n };
        for r in 0..rows {
            for c in 0..n {
                let at = [
                    (c as f64 + 0.5) * s,
                    if dims == 1 { 0.0 } else { (r as f64 + 0.5) * s },
                ];
                p.push(at, [0.0; 2], dx.powi(dims as i32), 1.0);
            }
        }
        let len = n as f64 * s;
        let model = Model {
            g: 9.81,
            viscosity: 0.0,
            artificial_viscosity: 0.0,
            bore_viscosity: 0.0,
            riemann_dissipation: 0.0,
            shock_viscosity: 0.0,
            kernel: Kernel::with_dim(KernelKind::Wendland, 1.3 * dx, dims)
                .normalised_on_lattice(dx),
            cfl: 0.25,
            dx,
            period: [Some([0.0, len]), (dims == 2).then_some([0.0, len])],
            smoothing: Smoothing::Adaptive { max_ratio: 4.0 },
            corrections: Corrections::BALANCED,
            wall_model: WallModel::Tables,
            shifting: 0.0,
            friction: Default::default(),
            repulsion: 0.0,
            refinement: Some(Refinement::default()),
        };
        (model, p)
    }

    /// One particle of a lake at rest split: how far the heights move from 1 m once the
    /// supports have settled, and the energy the split adds.
    fn split_one_in_a_lake(dims: u8, spread: f64) -> (f64, f64) {
        let (model, mut p) = lake(dims, 16, spread);
        let depth = spread.powi(-(dims as i32));
        let (terrain, rest) = (Terrain::Flat(0.0), RestLevel::none());
        let domain = Domain {
            terrain: &terrain,
            walls: None,
            rest: &rest,
        };
        let mut st = Stepper::new(model.clone(), domain);
        st.initialise(&mut p, domain);
        let e0 = st.energy(&p, domain).total();
        let r = Refiner::new(&model, model.dx.powi(dims as i32));
        let i = p.len() / 2 + 3;
        let mut next = p.len() as u32;
        r.split_one(i, &mut p, &mut next);
        st.initialise(&mut p, domain);
        let e1 = st.energy(&p, domain).total();
        let dh = p.h.iter().fold(0.0f64, |a, &h| a.max((h - depth).abs())) / depth;
        (dh, (e1 - e0) / e0)
    }

    /// A split leaves still water nearly still: with the published α = 0.9 the heights move
    /// by at most 2.4 % (1D) and 8.1 % (2D) once the supports settle, and the energy by a few
    /// 1e-4 of itself (measured; the bounds below are those plus a margin). With the
    /// daughters' own support (α = √λ) the same split moved them by 7.3 % and 34 %, the
    /// reason for α.
    #[test]
    fn a_split_in_still_water() {
        for (dims, bound) in [(1, 0.03), (2, 0.09)] {
            for spread in [1.0, 2.0] {
                let (dh, de) = split_one_in_a_lake(dims, spread);
                assert!(
                    dh < bound,
                    "{dims}D, spread {spread}: heights moved {dh:.3e}"
                );
                assert!(de.abs() < 1e-3, "{dims}D: energy moved {de:.3e}");
            }
        }
    }

    /// Splitting and merging conserve volume, momentum and the volume-weighted centroid to
    /// round-off, and give every new particle a fresh id.
    #[test]
    fn refinement_conserves_volume_momentum_and_centroid() {
        for dims in [1u8, 2] {
            let (model, mut p) = lake(dims, 12, 1.0);
            let (terrain, rest) = (Terrain::Flat(0.0), RestLevel::none());
            let domain = Domain {
                terrain: &terrain,
                walls: None,
                rest: &rest,
            };
            let mut st = Stepper::new(model.clone(), domain);
            // A velocity field that is not uniform, so that momentum is a real check.
            for i in 0..p.len() {
                p.u[i] = (3.0 * p.y[i] + p.x[i]).sin();
                p.v[i] = (2.0 * p.x[i]).cos();
            }
            st.initialise(&mut p, domain);
            let sums = |p: &Particles| {
                let mut s = [0.0; 5];
                for i in 0..p.len() {
                    let v = p.vol[i];
                    s = [
                        s[0] + v,
                        s[1] + v * p.u[i],
                        s[2] + v * p.v[i],
                        s[3] + v * p.x[i],
                        s[4] + v * p.y[i],
                    ];
                }
                s
            };
            let before = sums(&p);
            // Thin the first half (their spacing reads 2.2 Δx) and pool the second (0.5 Δx).
            let n = p.len();
            for i in 0..n {
                p.h[i] = if i < n / 2 {
                    1.0 / 2.2f64.powi(dims as i32)
                } else {
                    1.0 / 0.5f64.powi(dims as i32)
                };
            }
            let mut r = Refiner::new(&model, model.dx.powi(dims as i32));
            assert!(r.plan(&st.grid, None, &p));
            let mut next = n as u32;
            let (splits, merges) = r.commit(&st.grid, &mut p, &mut next);
            assert!(
                splits > 0 && merges > 0,
                "{dims}D: {splits} splits, {merges} merges"
            );
            let per = if dims == 1 { 1 } else { 6 };
            assert_eq!(p.len(), n + per * splits - merges);
            let after = sums(&p);
            for k in 0..5 {
                let scale = if k == 0 { before[0] } else { before[0] * 2.0 };
                assert!(
                    (after[k] - before[k]).abs() < 1e-13 * scale,
                    "{dims}D, moment {k}: {} → {}",
                    before[k],
                    after[k]
                );
            }
            let mut ids = p.id.clone();
            ids.sort_unstable();
            ids.dedup();
            assert_eq!(ids.len(), p.len(), "ids are unique");
            assert_eq!(r.state.stats.splits, splits as u64);
            assert!(
                r.state.stats.volume_error < 1e-14,
                "{:e}",
                r.state.stats.volume_error
            );
        }
    }
}
