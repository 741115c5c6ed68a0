//! Neighbour search: a cell grid built by counting sort, with the particles reordered into
//! cell order so that the neighbours of a particle sit in three contiguous runs of memory.
//!
//! Cells are squares of side ≥ l (the kernel support), laid over the bounding box of the
//! *particles*, never over the terrain: memory follows the water (design.md §8). When the
//! particles are so spread out that a dense array of cells would be much larger than the
//! particle count (two ponds far apart), the grid switches to a sorted-key layout whose memory
//! is proportional to the particles alone, and cells are found by binary search.
//!
//! Supports vary per particle when the smoothing length adapts (l_i ∝ √(V_i/h_i)). Each cell
//! records the largest support among its particles, so a query visits a cell only if the
//! cell is within reach of the query point or the point is within reach of one of the
//! cell's particles. With a fixed support this is exactly the usual 3 × 3 block.

use crate::geometry::{ceil_i64, finite_max, finite_min, floor_i64, min_image_half, period_length};
use crate::world::particles::Particles;
use rayon::prelude::*;

/// Columns whose index and gap a cell walk keeps for all its rows (a walk out to 4 l₀ spans
/// 9 cells of l₀; 1D walks at `max_ratio = 32` span more and compute the rest per row).
const COLUMNS_CACHED: usize = 12;

/// Cell structure over the particles. Rebuilt (and the particles reordered) every step.
#[derive(Debug, Default)]
pub struct CellGrid {
    support: f64,
    /// Per axis: the periodic interval [a, b), if the axis wraps.
    period: [Option<[f64; 2]>; 2],
    /// Per axis: the period b − a, or +∞ on an open axis (so minimum-image is a no-op).
    period_len: [f64; 2],
    /// Half of `period_len`, kept for the minimum image of every candidate near a seam.
    half_period: [f64; 2],
    origin: [f64; 2],
    inv_cell: [f64; 2],
    dims: [i64; 2],
    dense: bool,
    /// Dense layout: first particle of each cell, length cells + 1.
    cell_start: Vec<u32>,
    /// Dense: largest support in each cell. Sparse: per occupied cell, in key order.
    cell_lmax: Vec<f64>,
    /// Sparse layout: key and first particle of each occupied cell (plus an end sentinel).
    occupied: Vec<(u64, u32)>,
    /// Largest support over all particles (m).
    lmax: f64,
    /// Cell key of each particle, in the (sorted) particle order.
    keys: Vec<u64>,
    perm: Vec<u32>,
    pairs: Vec<(u64, u32)>,
    scratch: Vec<f64>,
}

impl CellGrid {
    /// A grid with cells of side ≥ `support` (m), the scene's base kernel support.
    /// `period[axis] = Some([a, b])` makes that axis periodic with period b − a, which must
    /// hold at least three cells.
    pub fn new(support: f64, period: [Option<[f64; 2]>; 2]) -> Self {
        CellGrid {
            support,
            period,
            period_len: period.map(period_length),
            half_period: period.map(|p| 0.5 * period_length(p)),
            ..Default::default()
        }
    }

    /// Side of a cell (m): the base support. (Half-support cells scan 5.25 l² of candidates
    /// instead of 9 l², but their per-cell overhead made the height pass 10 % slower.)
    fn cell_side(&self) -> f64 {
        self.support
    }

    /// Kernel support radius the grid was built for (m).
    pub fn support(&self) -> f64 {
        self.support
    }

    /// True when the dense cell array is in use (false: sorted keys, for sparse domains).
    pub fn is_dense(&self) -> bool {
        self.dense
    }

    /// Bytes held by the grid's buffers, for memory reports.
    pub fn heap_bytes(&self) -> usize {
        self.cell_start.capacity() * 4
            + self.keys.capacity() * 8
            + self.perm.capacity() * 4
            + self.pairs.capacity() * 16
            + self.scratch.capacity() * 8
            + self.cell_lmax.capacity() * 8
            + self.occupied.capacity() * 12
    }

    /// Wraps periodic coordinates, bins the particles and reorders them into cell order.
    pub fn rebuild(&mut self, p: &mut Particles) {
        let n = p.len();
        for (axis, coords) in [&mut p.x, &mut p.y].into_iter().enumerate() {
            if let Some([a, b]) = self.period[axis] {
                let len = b - a;
                coords.par_iter_mut().for_each(|c| {
                    if *c < a || *c >= b {
                        *c = a + (*c - a).rem_euclid(len);
                        // rem_euclid can round up to exactly `len`.
                        if *c >= b {
                            *c = a;
                        }
                    }
                });
            }
        }
        let bbox = if n == 0 {
            [0.0, 0.0, 0.0, 0.0]
        } else {
            let xs = min_max(&p.x);
            let ys = min_max(&p.y);
            [xs.0, ys.0, xs.1, ys.1]
        };
        for axis in 0..2 {
            match self.period[axis] {
                Some([a, b]) => {
                    let cells = ((b - a) / self.cell_side()).floor().max(1.0);
                    self.origin[axis] = a;
                    self.dims[axis] = cells as i64;
                    self.inv_cell[axis] = cells / (b - a);
                }
                None => {
                    self.origin[axis] = bbox[axis];
                    self.inv_cell[axis] = 1.0 / self.cell_side();
                    let span = bbox[axis + 2] - bbox[axis];
                    self.dims[axis] = (span * self.inv_cell[axis]).floor() as i64 + 1;
                }
            }
        }
        let cells = (self.dims[0] as u64).saturating_mul(self.dims[1] as u64);
        self.dense = cells <= 4 * n as u64 + 1024;

        let (origin, inv, dims) = (self.origin, self.inv_cell, self.dims);
        self.keys.resize(n, 0);
        self.keys
            .par_iter_mut()
            .zip(p.x.par_iter().zip(p.y.par_iter()))
            .for_each(|(k, (&x, &y))| *k = key_of(origin, inv, dims, x, y));

        self.perm.resize(n, 0);
        if self.dense {
            let cells = cells as usize;
            self.cell_start.clear();
            self.cell_start.resize(cells + 1, 0);
            for &k in &self.keys {
                self.cell_start[k as usize + 1] += 1;
            }
            for c in 0..cells {
                self.cell_start[c + 1] += self.cell_start[c];
            }
            // Stable scatter: within a cell, particles keep their previous order, so the
            // ordering (and every sum over it) is deterministic.
            for (i, &k) in self.keys.iter().enumerate() {
                let slot = &mut self.cell_start[k as usize];
                self.perm[*slot as usize] = i as u32;
                *slot += 1;
            }
            // Scattering advanced every start to the next cell's start: shift back.
            for c in (1..=cells).rev() {
                self.cell_start[c] = self.cell_start[c - 1];
            }
            self.cell_start[0] = 0;
        } else {
            self.cell_start.clear();
            self.pairs.clear();
            self.pairs
                .extend(self.keys.iter().enumerate().map(|(i, &k)| (k, i as u32)));
            self.pairs.par_sort_unstable();
            for (dst, &(_, i)) in self.perm.iter_mut().zip(&self.pairs) {
                *dst = i;
            }
        }
        p.permute(&self.perm, &mut self.scratch);
        if !self.dense {
            self.occupied.clear();
            for (i, &(key, _)) in self.pairs.iter().enumerate() {
                if self.occupied.last().is_none_or(|&(k, _)| k != key) {
                    self.occupied.push((key, i as u32));
                }
            }
            self.occupied.push((u64::MAX, n as u32));
        }
        self.set_reach(&p.l);
    }

    /// Records the per-cell largest support after the supports `l` changed (same order as
    /// at the last rebuild). A support of 0 counts as the grid's base support.
    pub fn set_reach(&mut self, l: &[f64]) {
        let base = self.support;
        let run_max = |lo: usize, hi: usize| {
            l[lo..hi]
                .iter()
                .fold(0.0f64, |m, &v| m.max(v))
                .max(if hi > lo { base } else { 0.0 })
        };
        if self.dense {
            let starts = &self.cell_start;
            self.cell_lmax.resize(starts.len() - 1, 0.0);
            self.cell_lmax
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, m)| *m = run_max(starts[c] as usize, starts[c + 1] as usize));
        } else {
            let occ = &self.occupied;
            self.cell_lmax.resize(occ.len() - 1, 0.0);
            self.cell_lmax
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, m)| *m = run_max(occ[c].1 as usize, occ[c + 1].1 as usize));
        }
        self.lmax = self.cell_lmax.par_iter().cloned().reduce(|| 0.0, f64::max);
    }

    /// The particles of cell `key`: (first, end, largest support).
    #[inline]
    fn cell(&self, key: u64) -> (usize, usize, f64) {
        if self.dense {
            let k = key as usize;
            (
                self.cell_start[k] as usize,
                self.cell_start[k + 1] as usize,
                self.cell_lmax[k],
            )
        } else {
            let c = self.occupied.partition_point(|&(k, _)| k < key);
            if self.occupied[c].0 == key {
                let (s, e) = (self.occupied[c].1, self.occupied[c + 1].1);
                (s as usize, e as usize, self.cell_lmax[c])
            } else {
                (0, 0, 0.0)
            }
        }
    }

    /// Calls `run(lo, hi)` for runs of particles lo..hi (in the current order) that together
    /// hold every particle j with |p − p_j| < max(`reach`, l_j), among others farther away.
    /// Passes scan the runs themselves, so their inner loop is one function the compiler can
    /// keep in registers; kernels vanish beyond their support, so no distance test is needed.
    #[inline]
    pub fn for_each_run(&self, px: f64, py: f64, reach: f64, run: impl FnMut(usize, usize)) {
        self.walk::<false>(px, py, reach, 0..0, run);
    }

    /// [`CellGrid::for_each_run`] for a walk that takes nothing from the particles in `skip`:
    /// the rows and cells whose particles all lie there are left out before any test (a
    /// force walk that takes each pair once skips the particles before it in its block and
    /// the one before, which on a dense grid hold the whole row below it). The runs left
    /// hold the same particles outside `skip`, in the same order.
    #[inline]
    pub fn for_each_run_skipping(
        &self,
        px: f64,
        py: f64,
        reach: f64,
        skip: std::ops::Range<usize>,
        run: impl FnMut(usize, usize),
    ) {
        self.walk::<false>(px, py, reach, skip, run);
    }

    /// Calls `run(lo, hi)` for runs of particles that together hold every particle j with
    /// |p − p_j| < `reach`, among others farther away: [`CellGrid::for_each_run`] for a pass
    /// that sums over its own support only (with [`CellGrid::scan`]), which need not visit
    /// the cells that only a larger support elsewhere reaches into. (Where fronts have grown
    /// their supports to 4 l₀, the walk with the neighbours' supports visits 81 cells.)
    #[inline]
    pub fn for_each_run_within(&self, px: f64, py: f64, reach: f64, run: impl FnMut(usize, usize)) {
        self.walk::<true>(px, py, reach, 0..0, run);
    }

    /// The cell walk of [`CellGrid::for_each_run`] (`OWN` false: out to max(`reach`, l_j))
    /// and of [`CellGrid::for_each_run_within`] (`OWN` true: out to `reach`), leaving out
    /// the rows and cells wholly inside `skip`.
    #[inline]
    fn walk<const OWN: bool>(
        &self,
        px: f64,
        py: f64,
        reach: f64,
        skip: std::ops::Range<usize>,
        mut run: impl FnMut(usize, usize),
    ) {
        let skipped = |s: usize, e: usize| skip.start <= s && e <= skip.end;
        if self.cell_start.len() < 2 && self.occupied.len() < 2 {
            return;
        }
        let cell = [1.0 / self.inv_cell[0], 1.0 / self.inv_cell[1]];
        let ix = floor_i64((px - self.origin[0]) * self.inv_cell[0]);
        let iy = floor_i64((py - self.origin[1]) * self.inv_cell[1]);
        let [nx, ny] = self.dims;
        let far = if OWN { reach } else { reach.max(self.lmax) };
        // Fast path, all supports equal and x not wrapping here: three rows of three cells,
        // each row one run of memory, with no per-cell tests.
        if far <= self.support
            && self.dense
            && (self.period[0].is_none() || (ix > 0 && ix < nx - 1))
            && (self.period[1].is_none() || ny >= 3)
        {
            let c0 = (ix - 1).max(0);
            let c1 = (ix + 1).min(nx - 1);
            if c0 > c1 {
                return;
            }
            for dr in -1..=1 {
                let mut row = iy + dr;
                if self.period[1].is_some() {
                    row = wrap_index(row, ny);
                } else if row < 0 || row >= ny {
                    continue;
                }
                let base = (row * nx) as usize;
                let lo = self.cell_start[base + c0 as usize] as usize;
                let hi = self.cell_start[base + c1 as usize + 1] as usize;
                if lo < hi && !skipped(lo, hi) {
                    run(lo, hi);
                }
            }
            return;
        }
        // Cell offsets [−lo, hi] per axis. On a periodic axis they span at most its
        // `dims` cells, so no cell is visited twice (which would count its particles twice)
        // and none is left out when `dims` is even (two cells: offsets 0 and +1).
        let mut rings = [[0i64; 2]; 2];
        let at = [px, py];
        let home = [ix, iy];
        for (axis, r) in rings.iter_mut().enumerate() {
            let reach = ceil_i64(far * self.inv_cell[axis]);
            *r = [reach, reach];
            if self.period[axis].is_some() {
                let lo = reach.min((self.dims[axis] - 1) / 2);
                *r = [lo, reach.min(self.dims[axis] - 1 - lo)];
            }
            // Only the cells that [p − far, p + far] overlaps can pass the gap test below:
            // with supports just above the cell side, `reach` is 2 and would walk 25 cells
            // to find the 9 that matter. Same cells, same order, so the sums are unchanged.
            // Not where a periodic axis is shorter than the window: there one offset stands
            // for a cell on both sides (the brute-force test's two-cell period).
            if self.period[axis].is_none() || 2 * reach < self.dims[axis] {
                let cell_of = |c: f64| floor_i64((c - self.origin[axis]) * self.inv_cell[axis]);
                r[0] = r[0].min(home[axis] - cell_of(at[axis] - far));
                r[1] = r[1].min(cell_of(at[axis] + far) - home[axis]);
            }
        }
        // Away from the seams (see `wraps`) every cell of the walk lies inside the grid and
        // is its own nearest image: the gaps need no images and the indices no wrapping, the
        // same cells and gaps bit for bit. (The images and the wrapping were 7 % of the
        // instructions of `shallows bench`, on the walks of periodic lakes that never wrap.)
        let seam = self.wraps(px, py, reach);
        // Each column's index (−1 off the grid) and gap, once a walk instead of once a row;
        // as many as the cache holds (the widest walks, at 4 l₀ fronts, compute the rest in
        // the row loop).
        let column = |dc: i64| -> (i64, f64) {
            let col_u = ix + dc;
            let col = if seam && self.period[0].is_some() {
                wrap_index(col_u, nx)
            } else if col_u < 0 || col_u >= nx {
                return (-1, 0.0);
            } else {
                col_u
            };
            (col, self.gap(0, col_u, px, cell[0], seam))
        };
        let mut columns = [(0i64, 0.0f64); COLUMNS_CACHED];
        for (k, c) in columns.iter_mut().enumerate() {
            let dc = k as i64 - rings[0][0];
            if dc > rings[0][1] {
                break;
            }
            *c = column(dc);
        }
        for dr in -rings[1][0]..=rings[1][1] {
            let row_u = iy + dr;
            let gap_y = self.gap(1, row_u, py, cell[1], seam);
            if gap_y >= far {
                continue;
            }
            let row = if seam && self.period[1].is_some() {
                wrap_index(row_u, ny)
            } else if row_u < 0 || row_u >= ny {
                continue;
            } else {
                row_u
            };
            let base = row as u64 * nx as u64;
            // A row whose cells in reach hold only skipped particles (dense and in one piece:
            // away from the seams; walks that skip nothing do not look).
            if self.dense && !seam && !skip.is_empty() {
                let first = (ix - rings[0][0]).max(0);
                let last = (ix + rings[0][1]).min(nx - 1);
                if first > last {
                    continue;
                }
                let s = self.cell_start[(base + first as u64) as usize] as usize;
                let e = self.cell_start[(base + last as u64) as usize + 1] as usize;
                if skipped(s, e) {
                    continue;
                }
            }
            // Neighbouring cells of a row merge into one run of memory.
            let mut open: Option<(usize, usize)> = None;
            for dc in -rings[0][0]..=rings[0][1] {
                let k = (dc + rings[0][0]) as usize;
                let (col, gap_x) = if k < COLUMNS_CACHED {
                    columns[k]
                } else {
                    column(dc)
                };
                if col < 0 {
                    continue;
                }
                let (s, e, lm) = self.cell(base + col as u64);
                if s == e || skipped(s, e) {
                    continue;
                }
                let lim = if OWN { reach } else { finite_max(reach, lm) };
                if gap_x * gap_x + gap_y * gap_y >= lim * lim {
                    continue;
                }
                match open {
                    Some((lo, hi)) if hi == s => open = Some((lo, e)),
                    Some((lo, hi)) => {
                        run(lo, hi);
                        open = Some((s, e));
                    }
                    None => open = Some((s, e)),
                }
            }
            if let Some((lo, hi)) = open {
                run(lo, hi);
            }
        }
    }

    /// The distance along `axis` from the coordinate `at` to the cell of (unwrapped) index
    /// `k`, of side `side`: on a periodic axis, to the cell's nearest image, since each cell
    /// is visited once whichever image the offset loop reached it by. `seam`: the walk may
    /// cross a seam ([`CellGrid::wraps`]); if not, the cell itself is the nearest image.
    ///
    /// (Plain comparisons, not the NaN-aware `f64::max`/`min`, which cost several
    /// instructions a call: the coordinates are finite, so the result is the same.)
    #[inline(always)]
    fn gap(&self, axis: usize, k: i64, at: f64, side: f64, seam: bool) -> f64 {
        let to = |k: i64| {
            let lo = self.origin[axis] + k as f64 * side;
            finite_max(finite_max(lo - at, at - (lo + side)), 0.0)
        };
        if seam && self.period[axis].is_some() {
            let n = self.dims[axis];
            finite_min(finite_min(to(k), to(k - n)), to(k + n))
        } else {
            to(k)
        }
    }

    /// Calls `f(j, dx, dy, r²)` for the particles j in `lo..hi` with r² = |p − p_j|² < `lim2`
    /// (minimum image on periodic axes). `lo..hi` must come from a walk
    /// ([`CellGrid::for_each_run`]) from p whose reach is at most √`lim2` or the largest
    /// support, which [`CellGrid::wraps`] assumes.
    /// (A branch-free variant that first compacts the survivors into a buffer measured no
    /// faster: the filter's branch is not the bottleneck.)
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn scan(
        &self,
        px: f64,
        py: f64,
        x: &[f64],
        y: &[f64],
        lo: usize,
        hi: usize,
        lim2: f64,
        mut f: impl FnMut(usize, f64, f64, f64),
    ) {
        // Two copies of the loop, so that the one most walks take has no minimum image in it
        // (one loop with `image_if` inside, which the compiler does not unswitch, took 1.5 %
        // more instructions of `shallows bench`).
        if self.wraps(px, py, lim2.sqrt()) {
            for ((j, &xj), &yj) in (lo..hi).zip(&x[lo..hi]).zip(&y[lo..hi]) {
                let (dx, dy) = self.min_image(px - xj, py - yj);
                let r2 = dx * dx + dy * dy;
                if r2 < lim2 {
                    f(j, dx, dy, r2);
                }
            }
        } else {
            for ((j, &xj), &yj) in (lo..hi).zip(&x[lo..hi]).zip(&y[lo..hi]) {
                let (dx, dy) = (px - xj, py - yj);
                let r2 = dx * dx + dy * dy;
                if r2 < lim2 {
                    f(j, dx, dy, r2);
                }
            }
        }
    }

    /// True when a walk from p = (`px`, `py`) out to `reach` may meet a particle across a
    /// periodic seam, whose displacement then needs its minimum image; false on open axes and
    /// away from the seams, where the image is the displacement itself (bit for bit) and the
    /// passes skip it. A walk visits the cells within max(`reach`, the largest support) + 2
    /// cells of p, so farther than that from both ends of the period, every raw displacement
    /// is shorter than half the period. (The image was 12 % of the instructions of `shallows
    /// bench` at 2·10⁴ particles, on every walk, periodic or not.)
    #[inline]
    pub fn wraps(&self, px: f64, py: f64, reach: f64) -> bool {
        let far = reach.max(self.lmax);
        let at = [px, py];
        (0..2).any(|k| {
            self.period[k].is_some_and(|[a, b]| {
                let margin = far + 2.0 / self.inv_cell[k];
                at[k] - a <= margin || b - at[k] <= margin
            })
        })
    }

    /// A displacement as a walk from a point uses it: its minimum image when the walk
    /// [`wraps`](CellGrid::wraps), else itself.
    #[inline(always)]
    pub fn image_if(&self, wrap: bool, dx: f64, dy: f64) -> (f64, f64) {
        if wrap {
            self.min_image(dx, dy)
        } else {
            (dx, dy)
        }
    }

    /// Calls `f(j, dx, dy, r²)` for every particle j with r = |p − p_j| < max(`reach`, l_j),
    /// where (dx, dy) = p − p_j (minimum image on periodic axes). Includes a particle at p
    /// itself. `p` must hold the particles the grid was last rebuilt with. For passes off
    /// the hot path; hot passes use [`CellGrid::for_each_run`].
    pub fn for_each_neighbour(
        &self,
        px: f64,
        py: f64,
        reach: f64,
        p: &Particles,
        mut f: impl FnMut(usize, f64, f64, f64),
    ) {
        let (x, y, l) = (&p.x, &p.y, &p.l);
        let wrap = self.wraps(px, py, reach);
        self.for_each_run(px, py, reach, |lo, hi| {
            for j in lo..hi {
                let (dx, dy) = self.image_if(wrap, px - x[j], py - y[j]);
                let r2 = dx * dx + dy * dy;
                let lim = finite_max(reach, if l[j] > 0.0 { l[j] } else { self.support });
                if r2 < lim * lim {
                    f(j, dx, dy, r2);
                }
            }
        });
    }

    /// The shortest displacement between two points on the periodic axes
    /// ([`crate::geometry::min_image`] on each).
    #[inline(always)]
    pub fn min_image(&self, dx: f64, dy: f64) -> (f64, f64) {
        let ([px, py], [hx, hy]) = (self.period_len, self.half_period);
        (min_image_half(dx, px, hx), min_image_half(dy, py, hy))
    }
}

/// `c.rem_euclid(n)` for n > 0, without the integer division where one period suffices: a
/// walk's cell offsets span at most one period, so c lies in [−n, 2n) and this is an add or a
/// subtract instead of a 64-bit division (two per cell visited on a periodic axis).
#[inline(always)]
fn wrap_index(c: i64, n: i64) -> i64 {
    if c < 0 && c >= -n {
        c + n
    } else if c >= n && c < 2 * n {
        c - n
    } else if c >= 0 && c < n {
        c
    } else {
        c.rem_euclid(n)
    }
}

#[inline]
fn key_of(origin: [f64; 2], inv: [f64; 2], dims: [i64; 2], x: f64, y: f64) -> u64 {
    let ix = floor_i64((x - origin[0]) * inv[0]).clamp(0, dims[0] - 1);
    let iy = floor_i64((y - origin[1]) * inv[1]).clamp(0, dims[1] - 1);
    iy as u64 * dims[0] as u64 + ix as u64
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.par_iter()
        .fold(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |(lo, hi), &a| (lo.min(a), hi.max(a)),
        )
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scattered(n: usize, spread: f64, seed: u64) -> Particles {
        let mut s = seed;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut p = Particles::default();
        for _ in 0..n {
            p.push([spread * rnd(), spread * rnd()], [0.0; 2], 1.0, 1.0);
        }
        p
    }

    /// A scattered cloud whose supports are `support(u, v)` of two uniform numbers, binned
    /// on a grid of 0.5 m cells.
    fn supported_cloud(
        (n, spread, seed): (usize, f64, u64),
        period: [Option<[f64; 2]>; 2],
        support: impl Fn(f64, f64) -> f64,
    ) -> (Particles, CellGrid) {
        let mut p = scattered(n, spread, seed);
        let mut rnd = crate::testing::uniform(seed + 77);
        for l in p.l.iter_mut() {
            *l = support(rnd(), rnd());
        }
        let mut g = CellGrid::new(0.5, period);
        g.rebuild(&mut p);
        (p, g)
    }

    fn brute(p: &Particles, i: usize, l: f64, grid: &CellGrid) -> Vec<u32> {
        let mut v: Vec<u32> = (0..p.len())
            .filter(|&j| {
                let (dx, dy) = grid.min_image(p.x[i] - p.x[j], p.y[i] - p.y[j]);
                dx * dx + dy * dy < l * l
            })
            .map(|j| p.id[j])
            .collect();
        v.sort();
        v
    }

    fn check(p: &mut Particles, l: f64, period: [Option<[f64; 2]>; 2]) -> bool {
        let mut g = CellGrid::new(l, period);
        g.rebuild(p);
        for i in 0..p.len() {
            let mut found = Vec::new();
            g.for_each_neighbour(p.x[i], p.y[i], l, p, |j, _, _, _| found.push(p.id[j]));
            found.sort();
            assert_eq!(found, brute(p, i, l, &g), "particle {i}");
        }
        g.is_dense()
    }

    proptest::proptest! {
        /// Random clouds (1–400 particles, spreads 0.1–50 supports, with an optional far
        /// clump that makes the grid sparse, and either axis periodic): the grid finds exactly
        /// the brute-force neighbours of every particle.
        #[test]
        fn matches_brute_force_on_random_clouds(
            n in 1usize..400,
            spread in 0.1f64..50.0,
            seed in 1u64..u64::MAX,
            far in proptest::bool::ANY,
            wrap in 0u8..4,
        ) {
            let l = 1.0;
            let mut p = scattered(n, spread, seed);
            if far && wrap == 0 {
                let q = scattered(n, spread, seed ^ 0x9e37_79b9);
                for k in 0..q.len() {
                    p.push([q.x[k] + 1e6, q.y[k] - 4e5], [0.0; 2], 1.0, 1.0);
                }
            }
            let side = spread.max(2.5 * l);
            let period = [
                (wrap & 1 == 1).then_some([0.0, side]),
                (wrap & 2 == 2).then_some([0.0, side]),
            ];
            check(&mut p, l, period);
        }
    }

    #[test]
    fn matches_brute_force_dense() {
        let mut p = scattered(800, 10.0, 7);
        assert!(check(&mut p, 0.7, [None, None]));
    }

    #[test]
    fn matches_brute_force_sparse() {
        // Two clumps 10⁵ support radii apart: a dense grid would need ~10¹⁰ cells.
        let mut p = scattered(300, 5.0, 3);
        let far = scattered(300, 5.0, 11);
        for k in 0..far.len() {
            p.push([far.x[k] + 1e5, far.y[k] + 3e4], [0.0; 2], 1.0, 1.0);
        }
        assert!(!check(&mut p, 1.0, [None, None]));
        // Memory follows the particles, not the 10⁵ × 3·10⁴ m box they span.
        let mut g = CellGrid::new(1.0, [None, None]);
        g.rebuild(&mut p);
        assert!(
            g.heap_bytes() < 100 * p.len(),
            "{} B for {} particles",
            g.heap_bytes(),
            p.len()
        );
    }

    #[test]
    fn matches_brute_force_periodic() {
        let mut p = scattered(600, 6.0, 5);
        check(&mut p, 0.9, [Some([0.0, 6.0]), None]);
        check(&mut p, 0.9, [None, Some([0.0, 6.0])]);
        check(&mut p, 1.9, [Some([0.0, 6.0]), Some([0.0, 6.0])]);
    }

    /// A walk within its own reach among larger supports (0.5–4.5 m, cells of 0.5 m) finds
    /// every j within reach, in the order the wider walk finds them (so sums over the two are
    /// bit for bit the same), and visits fewer candidates.
    #[test]
    fn walks_within_their_own_reach_find_what_the_wide_walk_finds_there() {
        for period in [[None, None], [Some([0.0, 12.0]), Some([0.0, 12.0])]] {
            let (p, g) = supported_cloud((700, 12.0, 22), period, |u, v| 0.5 + 4.0 * u * v);
            let (mut seen_own, mut seen_wide) = (0, 0);
            for i in 0..p.len() {
                let (px, py, reach) = (p.x[i], p.y[i], 0.6);
                let within = |wide: bool, count: &mut usize| {
                    let mut found = Vec::new();
                    let mut take = |lo: usize, hi: usize| {
                        *count += hi - lo;
                        g.scan(px, py, &p.x, &p.y, lo, hi, reach * reach, |j, _, _, _| {
                            found.push(p.id[j])
                        });
                    };
                    if wide {
                        g.for_each_run(px, py, reach, &mut take);
                    } else {
                        g.for_each_run_within(px, py, reach, &mut take);
                    }
                    found
                };
                let own = within(false, &mut seen_own);
                assert_eq!(own, within(true, &mut seen_wide), "particle {i}");
                let mut sorted = own.clone();
                sorted.sort();
                assert_eq!(sorted, brute(&p, i, reach, &g), "particle {i}");
            }
            assert!(
                2 * seen_own < seen_wide,
                "{seen_own} candidates, {seen_wide} wide"
            );
        }
    }

    /// A walk that skips a range of particles hands over the same particles outside it, in
    /// the same order, as the walk that skips none, and leaves out cells (dense, periodic
    /// and sparse grids; ranges before, around and after the particle).
    #[test]
    fn skipping_walks_keep_every_particle_outside_the_skip_in_order() {
        let grids = [
            ([None, None], 12.0, 700),
            ([Some([0.0, 12.0]), Some([0.0, 12.0])], 12.0, 700),
            ([None, None], 1e5, 300),
        ];
        for (period, spread, n) in grids {
            let (p, g) = supported_cloud((n, spread, 23), period, |u, _| 0.5 + 0.8 * u);
            let (mut all, mut kept) = (0, 0);
            for i in 0..p.len() {
                let (px, py, reach) = (p.x[i], p.y[i], p.l[i]);
                for skip in [i.saturating_sub(150)..i + 1, 0..i, i..i + 300, 0..0] {
                    // What a walk hands over, less the skipped particles (which the
                    // skipping walk may still hand over in a cell it keeps).
                    let walk = |skipping: bool, count: &mut usize| {
                        let mut found = Vec::new();
                        let mut take = |lo: usize, hi: usize| {
                            *count += hi - lo;
                            found.extend((lo..hi).filter(|j| !skip.contains(j)));
                        };
                        if skipping {
                            g.for_each_run_skipping(px, py, reach, skip.clone(), &mut take);
                        } else {
                            g.for_each_run(px, py, reach, &mut take);
                        }
                        found
                    };
                    let skipping = walk(true, &mut kept);
                    let reference = walk(false, &mut all);
                    assert_eq!(skipping, reference, "particle {i}, skip {skip:?}");
                }
            }
            if period[0].is_none() && spread < 100.0 {
                assert!(
                    kept < all,
                    "{kept} candidates against {all}: nothing skipped"
                );
            }
        }
    }

    /// With per-particle supports, a query of reach r must find every j with
    /// |p − p_j| < max(r, l_j): the pairs a symmetric force pass needs.
    #[test]
    fn variable_supports_match_brute_force() {
        for period in [[None, None], [Some([0.0, 12.0]), Some([0.0, 12.0])]] {
            let mut p = scattered(700, 12.0, 21);
            let mut rnd = crate::testing::uniform(99);
            for l in p.l.iter_mut() {
                *l = 0.5 + 2.0 * rnd();
            }
            let mut g = CellGrid::new(0.5, period);
            g.rebuild(&mut p);
            for i in 0..p.len() {
                let reach = p.l[i];
                let mut found = Vec::new();
                g.for_each_neighbour(p.x[i], p.y[i], reach, &p, |j, _, _, _| found.push(p.id[j]));
                found.sort();
                let mut want: Vec<u32> = (0..p.len())
                    .filter(|&j| {
                        let (dx, dy) = g.min_image(p.x[i] - p.x[j], p.y[i] - p.y[j]);
                        let lim = reach.max(p.l[j]);
                        dx * dx + dy * dy < lim * lim
                    })
                    .map(|j| p.id[j])
                    .collect();
                want.sort();
                assert_eq!(found, want, "particle {i}");
            }
        }
    }

    /// `wrap_index` is `rem_euclid` within a period either side and beyond.
    #[test]
    fn wrap_index_is_rem_euclid() {
        for n in 1..40 {
            for c in -3 * n..3 * n {
                assert_eq!(wrap_index(c, n), c.rem_euclid(n), "{c} mod {n}");
            }
        }
        assert_eq!(wrap_index(i64::MIN, 7), i64::MIN.rem_euclid(7));
        assert_eq!(wrap_index(i64::MAX, 7), i64::MAX.rem_euclid(7));
    }

    /// Where `wraps` says no, every candidate a walk visits is its own minimum image (so the
    /// passes may skip it); and it says no for most of a wide period, or the skip buys nothing.
    #[test]
    fn wraps_only_near_seams() {
        let side = 30.0;
        let mut p = scattered(3000, side, 17);
        let mut rnd = crate::testing::uniform(5);
        for l in p.l.iter_mut() {
            // Largest support ≈ 1.5 m, half a cell short of the three cells a walk spans.
            *l = 0.6 + 0.9 * rnd();
        }
        let mut g = CellGrid::new(0.6, [Some([0.0, side]), Some([0.0, side])]);
        g.rebuild(&mut p);
        let mut inside = 0;
        for i in 0..p.len() {
            let reach = p.l[i];
            if g.wraps(p.x[i], p.y[i], reach) {
                continue;
            }
            inside += 1;
            g.for_each_run(p.x[i], p.y[i], reach, |lo, hi| {
                for j in lo..hi {
                    let d = (p.x[i] - p.x[j], p.y[i] - p.y[j]);
                    assert_eq!(g.min_image(d.0, d.1), d, "particle {i}, candidate {j}");
                }
            });
        }
        // Margin: the largest support 1.5 m + 2 cells of 0.6 m, so about
        // (30 − 2·2.7)² / 30² = 67 % of the square; below half would mean the margin grew.
        assert!(
            inside > p.len() / 2,
            "{inside} of {} skip the image",
            p.len()
        );
        // Equal supports take the walk's fast path (three rows of three cells).
        p.l.iter_mut().for_each(|l| *l = 0.6);
        let mut g = CellGrid::new(0.6, [Some([0.0, side]), Some([0.0, side])]);
        g.rebuild(&mut p);
        for i in 0..p.len() {
            if !g.wraps(p.x[i], p.y[i], 0.6) {
                g.for_each_run(p.x[i], p.y[i], 0.6, |lo, hi| {
                    for j in lo..hi {
                        let d = (p.x[i] - p.x[j], p.y[i] - p.y[j]);
                        assert_eq!(g.min_image(d.0, d.1), d, "particle {i}, candidate {j}");
                    }
                });
            }
        }
        // Open axes never wrap.
        let open = CellGrid::new(0.6, [None, None]);
        assert!(!open.wraps(0.0, 0.0, 1.0));
    }

    #[test]
    fn reorder_groups_cells_contiguously() {
        let mut p = scattered(1000, 20.0, 9);
        let mut g = CellGrid::new(1.0, [None, None]);
        g.rebuild(&mut p);
        let keys: Vec<u64> = (0..p.len())
            .map(|i| key_of(g.origin, g.inv_cell, g.dims, p.x[i], p.y[i]))
            .collect();
        assert!(keys.windows(2).all(|w| w[0] <= w[1]));
    }
}
