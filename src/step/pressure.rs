//! The balanced pressure form (prebalanced.md §2): the variational SPH shallow-water force,
//! with the internal energy per unit volume measured against the rest state,
//!
//! ```text
//! e(h, x) = g h/2 + g b − g η₀ + g H²/(2h),   H(x) = (η₀ − b(x))₊,
//! E'      = Σ_i V_i e(h_i, x_i) = ½ g Σ_i A_i (η_i − η₀)²  where the water is below η₀,
//! ```
//!
//! so that E' ≥ 0 and E' = 0 exactly on the lake at rest, whatever the particle arrangement,
//! the walls or the bed. Its forces, by the grad-h derivation with the wall renormalisation
//! h_i = S_i / γ_i (Kulasegaram et al. 2004; `wall_mass`):
//!
//! ```text
//! a_i = − Σ_j V_j [c_i ∇W(r_ij, l_i) + c_j ∇W(r_ij, l_j)] + c_i h_i ∇γ_i − g (1 − H_i/h_i) ∇b_i
//! c_i = ψ_i / (Ω_i γ_i),   ψ_i = ∂e/∂h = (g/2)(1 − H_i²/h_i²).
//! ```
//!
//! Every term is proportional to ψ or to h − H, so the lake at rest feels exactly no force.
//! With no rest level (H = 0) the form is the plain variational one, Lee & Han's E4 with the
//! grad-h terms. In the continuum it is −g∇η exactly (consistent); its discrete error scales
//! with h − H rather than with the whole pressure.
//!
//! The short-range repulsion of prebalanced.md's pitfall 1 is part of the same energy:
//! E_rep = Σ_pairs k g d̄ V̄ (1 − r/r_c)³ for r < r_c (V̄ the harmonic mean of the pair's
//! volumes, d̄ = V̄/Δx² the matching depth), and E_wall = 2 k g d_i V_i times a line integral of
//! (1 − r²/r_w²)³ over the walls within r_w (`Repulsion::wall`; (1 − d²/r_w²)^{7/2} at distance
//! d from a straight wall). Both are zero on the particles' starting lattice (nearest neighbours 1.07 Δx apart, walls
//! 0.4 Δx away), so they act only where a flow presses particles together or into a wall.
//!
//! The forces are the exact gradient of E' + E_rep + E_wall (tested by finite differences)
//! when the supports are fixed or their Newton sweeps converged, with the variational walls
//! (`tables`); mirror walls keep the exact balance at rest but are not variational.

use crate::dual::Dual;
use crate::geometry::finite_max;
use crate::kernel::{Factors, Kernel, Shape};
use crate::step::boundary::{WallView, WallViews, for_each_ghost};
use crate::step::forces::{Flow, ViscousPairs};
use crate::step::lanes::Lanes;
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use crate::world::rest::RestLevel;
use crate::world::terrain::Terrain;
use crate::world::walls::Walls;
use rayon::prelude::*;

/// The repulsion's strength k and ranges, in the scene's particle spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repulsion {
    /// k (dimensionless); 0 switches the repulsion off.
    pub strength: f64,
    /// r_c between particles (m).
    pub pair_range: f64,
    /// r_w from walls (m).
    pub wall_range: f64,
    /// Δx^D (m², or m in 1D): a particle's generation depth is V / Δx^D.
    pub cell: f64,
}

impl Repulsion {
    /// k = 0.05 by default; r_c = 0.45 Δx (prebalanced.md, pitfall 1: it kept the minimum
    /// spacing ≥ 0.30 Δx under strong waves); r_w = 0.4 Δx, inside the 0.45 Δx that particles
    /// start from walls, so that still water next to a wall feels nothing.
    pub fn new(strength: f64, dx: f64, dims: u8) -> Repulsion {
        Repulsion {
            strength,
            pair_range: 0.45 * dx,
            wall_range: 0.4 * dx,
            cell: if dims == 1 { dx } else { dx * dx },
        }
    }

    /// Pair energy (J per unit density: m⁵/s²) and −∂E/∂r, for two particles `r` apart.
    #[inline]
    fn pair(&self, g: f64, vi: f64, vj: f64, r: f64) -> (f64, f64) {
        if r >= self.pair_range || self.strength == 0.0 {
            return (0.0, 0.0);
        }
        let q = 1.0 - r / self.pair_range;
        // Harmonic means: a film particle pressed by a deep one feels an acceleration bounded
        // by its own depth (an arithmetic mean shot 1e-6 m films ahead at 47 m/s).
        let vbar = 2.0 * vi * vj / (vi + vj);
        let c = self.strength * g * (vbar / self.cell) * vbar;
        (c * q * q * q, 3.0 * c * q * q / self.pair_range)
    }

    /// A particle's wall energy and its gradient (J per unit density, and per m): twice the
    /// pair strength, so that water thrown at a wall at a fifth of its wave speed turns back
    /// before the non-penetration layer (0.15 Δx), which would take its normal velocity away.
    ///
    /// The energy is a line integral over the walls within r_w,
    /// E = c Σ_segments ∫ φ(|x − s|²/r_w²) ds / (r_w N), φ(q) = (1 − q)³, N = 32/35,
    /// so that it is c (1 − d²/r_w²)^{7/2} at distance d from a long straight wall, adds up
    /// the walls on both sides of a sound, and is smooth everywhere. A function of the
    /// nearest wall's distance alone is not: where the nearest wall changes sides (the middle
    /// of a sound narrower than 2 r_w) its force flipped at once, and a particle bouncing
    /// between the two sides of a Faroe sound made the leapfrog gain 1e-4 of the total
    /// energy at each flip (3e-3 over 2·10⁴ steps).
    fn wall(&self, walls: &Walls, g: f64, v: f64, x: [f64; 2]) -> (f64, [f64; 2]) {
        if self.strength == 0.0 {
            return (0.0, [0.0; 2]);
        }
        let r = self.wall_range;
        let p = [Dual::<2>::var(x[0] / r, 0), Dual::<2>::var(x[1] / r, 1)];
        let mut sum = Dual::<2>::c(0.0);
        walls.for_each_segment_near(x, r, |_, _, _, [a, b], _| {
            let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
            let len = ux.hypot(uy);
            if len == 0.0 {
                return;
            }
            let (tx, ty) = (ux / len, uy / len);
            // In units of r_w: the coordinate along the segment's line of its ends, and the
            // squared distance to the line.
            let (ex, ey) = (p[0] - a[0] / r, p[1] - a[1] / r);
            let t0 = -(ex * tx + ey * ty);
            let t1 = t0 + len / r;
            let delta = ex * ty - ey * tx;
            let big_a = Dual::c(1.0) - delta * delta;
            if big_a.v <= 0.0 {
                return;
            }
            let root = big_a.sqrt();
            let (lo, hi) = (t0.max(-root), t1.min(root));
            if lo.v >= hi.v {
                return;
            }
            // ∫ (A − t²)³ dt = A³ t − A² t³ + 3/5 A t⁵ − t⁷/7; clipping at t = ±√A, where the
            // integrand vanishes, adds no term to the gradient.
            let prim = |t: Dual<2>| {
                let t2 = t * t;
                let a2 = big_a * big_a;
                t * (a2 * big_a - a2 * t2 + big_a * t2 * t2 * 0.6 - t2 * t2 * t2 * (1.0 / 7.0))
            };
            sum = sum + prim(hi) - prim(lo);
        });
        if sum.v == 0.0 {
            return (0.0, [0.0; 2]);
        }
        let c = WALL_REPULSION * self.strength * g * (v / self.cell) * v * (35.0 / 32.0);
        (c * sum.v, [c * sum.d[0] / r, c * sum.d[1] / r])
    }
}

/// The wall repulsion's strength over the pair repulsion's.
const WALL_REPULSION: f64 = 2.0;

/// What the balanced pass reads besides the particles.
#[derive(Clone, Copy)]
pub struct Around<'a> {
    /// Gravitational acceleration (m/s²).
    pub g: f64,
    /// The bed.
    pub terrain: &'a Terrain,
    /// The rest level.
    pub rest: &'a RestLevel,
    /// Wall views (occluders, mirrors, and Γ in the variational wall model).
    pub views: Option<&'a WallViews>,
    /// The walls, for the wall repulsion.
    pub walls: Option<&'a Walls>,
    /// The repulsion.
    pub repulsion: Repulsion,
}

/// Per particle: the rest depth H_i (m) into `href`, and c_i = ψ_i / (Ω_i γ_i) (m/s²) into
/// `coef`. `p.h` must be the final heights (wall-renormalised).
pub fn coefficients(around: &Around, p: &Particles, href: &mut Vec<f64>, coef: &mut Vec<f64>) {
    let n = p.len();
    href.resize(n, 0.0);
    coef.resize(n, 0.0);
    let (g, t, rest, views) = (around.g, around.terrain, around.rest, around.views);
    href.par_iter_mut()
        .zip(coef.par_iter_mut())
        .enumerate()
        .for_each(|(i, (hr, c))| {
            let (x, y) = (p.x[i], p.y[i]);
            let big_h = if rest.is_none() {
                0.0
            } else {
                rest.depth(x, y, t.elevation(x, y))
            };
            let h = p.h[i];
            let r = big_h / h;
            let psi = 0.5 * g * (1.0 - r * r);
            let gamma = views.and_then(|v| v.gamma(i)).map_or(1.0, |gm| gm.gamma());
            *hr = big_h;
            *c = psi / (p.omega[i] * gamma);
        });
}

/// What the force walk reads besides the particles, the grid and the walls.
#[derive(Clone, Copy)]
pub struct ForceInputs<'a> {
    /// The rest depths H_i (m), from [`coefficients`].
    pub href: &'a [f64],
    /// The coefficients c_i (m/s²), from [`coefficients`].
    pub coef: &'a [f64],
    /// Each particle's kernel factors at its support ([`Kernel::factors_at`]), or one set
    /// for all when the support is fixed.
    pub kf: &'a [Factors],
    /// E5's viscous pair term, if it rides in the walk.
    pub viscous: Option<&'a ViscousPairs<'a>>,
}

/// The balanced accelerations (module docs) into `p.ax`, `p.ay`, replacing what was there.
/// With `inputs.viscous`, the same walk adds E5's viscous acceleration
/// ([`crate::step::forces::viscosity`]'s, to round-off: the sums run in another order) instead
/// of walking the neighbourhood again.
///
/// A pair is evaluated once for both particles (without walls its terms are antisymmetric;
/// beside them each side takes the terms its own walk would, from the same two visibilities)
/// where the two lie in one block of `block_len` consecutive particles or in two
/// neighbouring ones, which halves most of the pair work; the blocks depend on the particle
/// count only, so the result is the same on any number of threads.
pub fn accelerations(
    grid: &CellGrid,
    kernel: &Kernel,
    around: &Around,
    inputs: ForceInputs,
    p: &mut Particles,
) {
    let block = Some(block_len(p.len()));
    accelerations_in(grid, kernel, around, inputs, block, true, p);
}

/// [`accelerations`] with blocks of `block` particles, or with every pair evaluated from both
/// of its sides (`None`: the reference the tests hold the blocks to); with `lanes`, the pairs
/// taken once in open water go four at a time where the CPU allows (`step::lanes`, the same
/// bits).
fn accelerations_in(
    grid: &CellGrid,
    kernel: &Kernel,
    around: &Around,
    inputs: ForceInputs,
    block: Option<usize>,
    lanes: bool,
    p: &mut Particles,
) {
    let lanes = lanes.then_some(kernel);
    // Without walls the pair walk is compiled knowing it: no view lookups a pair.
    if around.views.is_some() {
        crate::kernel::with_shape!(kernel, S => accelerations_with::<S, true>(grid, around, inputs, block, lanes, p))
    } else {
        crate::kernel::with_shape!(kernel, S => accelerations_with::<S, false>(grid, around, inputs, block, lanes, p))
    }
}

/// The length of the force walk's blocks. A thread takes a block of consecutive
/// (cell-sorted) particles and walks them in index order, and a pair is evaluated once, by
/// the lower index, for both, when the higher lies in the same block or the next: the even blocks walk first, then the odd, so that in each pass
/// the blocks write to disjoint spans. The length depends on the particle count alone, so the
/// order of every sum, and so the result, does not depend on the thread count. With the cells
/// in rows, a block of n/32 particles spans more than the rows of cells a neighbourhood does
/// from about 10⁴ particles on; pairs farther apart in index are evaluated from both sides.
fn block_len(n: usize) -> usize {
    (n / 32).clamp(512, 8192)
}

/// Calls `f(j, x_j, y_j, l_j)` for j in lo..hi, iterating the slices together (no bounds check
/// a candidate).
#[inline(always)]
fn each(
    (x, y, l): (&[f64], &[f64], &[f64]),
    lo: usize,
    hi: usize,
    mut f: impl FnMut(usize, f64, f64, f64),
) {
    if lo >= hi {
        return;
    }
    let run = x[lo..hi].iter().zip(&y[lo..hi]).zip(&l[lo..hi]);
    for (j, ((&xj, &yj), &lj)) in (lo..hi).zip(run) {
        f(j, xj, yj, lj);
    }
}

/// A visibility σ with its gradients by the two points (`WallView::visibility_grad`).
type SeenGrad = (f64, [f64; 2], [f64; 2]);

/// σ of b from a through `view` (1 without one): the σ of `grad` where the walk has taken
/// it with its gradients already (the same bits as [`WallView::visibility`]), else computed.
#[inline(always)]
fn sigma(view: Option<WallView<'_>>, grad: Option<SeenGrad>, a: [f64; 2], b: [f64; 2]) -> f64 {
    match (view, grad) {
        (None, _) => 1.0,
        (Some(_), Some((sg, _, _))) => sg,
        (Some(v), None) => v.visibility(a, b),
    }
}

/// One kernel term of a pair taken once beside a wall: −V_j c ∂(W σ)/∂p_i into i's sums
/// `a` and −V_i c ∂(W σ)/∂p_j into j's `b`, with `w_dw` = (W, W'/r) at r, d = p_i − p_j (so
/// ∇_i W = W' d/r and ∇_j W = −W' d/r), and `seen` = σ with its gradients by p_i and by p_j
/// (σ = 1 without a view). The same products as each particle's own walk would take.
#[inline(always)]
fn pair_term(
    c: f64,
    (w, dw): (f64, f64),
    seen: Option<SeenGrad>,
    [dx, dy]: [f64; 2],
    (vi, vj): (f64, f64),
    a: &mut [f64; 4],
    b: &mut [f64; 2],
) {
    match seen {
        None => {
            a[0] -= vj * c * dw * dx;
            a[1] -= vj * c * dw * dy;
            b[0] -= vi * c * dw * -dx;
            b[1] -= vi * c * dw * -dy;
        }
        Some((sg, gi, gj)) => {
            a[0] -= vj * c * (dw * dx * sg + w * gi[0]);
            a[1] -= vj * c * (dw * dy * sg + w * gi[1]);
            b[0] -= vi * c * (dw * -dx * sg + w * gj[0]);
            b[1] -= vi * c * (dw * -dy * sg + w * gj[1]);
        }
    }
}

fn accelerations_with<S: Shape, const WALLS: bool>(
    grid: &CellGrid,
    around: &Around,
    inputs: ForceInputs,
    block: Option<usize>,
    lanes: Option<&Kernel>,
    p: &mut Particles,
) {
    let ForceInputs {
        href,
        coef,
        kf,
        viscous,
    } = inputs;
    let n = p.len();
    let (block, pairs_once) = (block.unwrap_or(block_len(n)), block.is_some());
    let flow = Flow {
        u: &p.u,
        v: &p.v,
        h: &p.h,
        vol: &p.vol,
        l: &p.l,
    };
    let (x, y, vol, l, h) = (&p.x, &p.y, &p.vol, &p.l, &p.h);
    let (g, rep) = (around.g, around.repulsion);
    let views = if WALLS { around.views } else { None };
    let flat = around.terrain.is_flat();
    let uniform = kf.len() == 1;
    let factors = |j: usize| if uniform { kf[0] } else { kf[j] };
    // Pairs once in open water four at a time (where neither particle holds a wall view),
    // where the walk takes pairs once.
    let lanes = lanes.filter(|_| pairs_once).and_then(|k| {
        let cols = [&x[..], y, l, vol, coef, &p.u, &p.v, h];
        Lanes::new(k, cols, kf, viscous, rep.pair_range, views)
    });
    // Block b's walk, writing into `bx`, `by`, which start at b's first particle and hold b
    // and the next block: b takes its pairs within itself and with the next block once, and
    // the previous block took those with b.
    let walk = |b: usize, bx: &mut [f64], by: &mut [f64]| {
        let c0 = b * block;
        let c1 = (c0 + block).min(n);
        let c2 = c0 + bx.len();
        let d0 = c0.saturating_sub(block);
        for i in c0..c1 {
            let (xi, yi) = (x[i], y[i]);
            let view = views.and_then(|v| v.get(i));
            let ki = factors(i);
            let ci = coef[i];
            let reach = l[i];
            let wrap = grid.wraps(xi, yi, reach);
            // The offset p_i − p_j and r² of a candidate within either support (so within
            // the viscosity's mean one too).
            let near = |xj: f64, yj: f64, lj: f64| {
                let (dx, dy) = grid.image_if(wrap, xi - xj, yi - yj);
                let r2 = dx * dx + dy * dy;
                let lmax = finite_max(reach, lj);
                (r2 < lmax * lmax).then_some((dx, dy, r2))
            };
            // i's side of a pair alone, for pairs farther apart than the next block (whose
            // other side j's walk takes) and for the reference walk.
            let gather = |j: usize, xj: f64, yj: f64, lj: f64, a: &mut [f64; 4]| {
                let Some((dx, dy, r2)) = near(xj, yj, lj) else {
                    return;
                };
                let r = r2.sqrt();
                let pj = [xi - dx, yi - dy];
                // σ_ij with its gradients where the pressure term takes them; the viscosity
                // reads its σ there rather than computing it again (the same bits).
                let gi = view
                    .filter(|_| r2 != 0.0 && r < reach)
                    .map(|v| v.visibility_grad([xi, yi], pj));
                if let Some(vp) = viscous
                    && vp.reaches(&flow, i, j, r2)
                {
                    let seen = sigma(view, gi, [xi, yi], pj);
                    if let Some([ex, ey]) = vp.pull_seen::<S>(&flow, seen, (i, j), [dx, dy], r) {
                        a[2] += ex;
                        a[3] += ey;
                    }
                }
                if r2 == 0.0 {
                    return;
                }
                if r < rep.pair_range {
                    // −∂E_rep/∂r pushes i away from j: a_i += f/V_i (p_i − p_j)/r. (No
                    // two particles are this close across a wall: both keep 0.25 Δx.)
                    let (_, f) = rep.pair(g, vol[i], vol[j], r);
                    a[0] += f / (vol[i] * r) * dx;
                    a[1] += f / (vol[i] * r) * dy;
                }
                // i's sum holds j weighted by σ_ij (i's view), j's holds i by σ_ji
                // (j's): a_i −= V_j c_i ∂(W_ij σ_ij)/∂p_i + V_j c_j ∂(W_ji σ_ji)/∂p_i.
                if r < reach {
                    let (w, dw) = S::w_dw(ki, r);
                    match gi {
                        None => {
                            a[0] -= vol[j] * ci * dw * dx;
                            a[1] -= vol[j] * ci * dw * dy;
                        }
                        Some((sg, ga, _)) => {
                            a[0] -= vol[j] * ci * (dw * dx * sg + w * ga[0]);
                            a[1] -= vol[j] * ci * (dw * dy * sg + w * ga[1]);
                        }
                    }
                }
                if r < lj {
                    let (w, dw) = S::w_dw(factors(j), r);
                    let cj = coef[j];
                    match views.and_then(|v| v.get(j)) {
                        None => {
                            a[0] -= vol[j] * cj * dw * dx;
                            a[1] -= vol[j] * cj * dw * dy;
                        }
                        Some(v) => {
                            let (sg, _, gb) = v.visibility_grad(pj, [xi, yi]);
                            a[0] -= vol[j] * cj * (dw * dx * sg + w * gb[0]);
                            a[1] -= vol[j] * cj * (dw * dy * sg + w * gb[1]);
                        }
                    }
                }
            };
            // A pair taken once, j > i: both sides at once, j's into the block's sums. The
            // pressure and repulsion terms are antisymmetric without walls (V_i a_i =
            // −V_j a_j), the viscous ones too (`ViscousPairs::pair`); beside a wall each
            // side's terms are the ones its own walk would take, from the same two
            // visibilities.
            let once = |j: usize,
                        xj: f64,
                        yj: f64,
                        lj: f64,
                        a: &mut [f64; 4],
                        bx: &mut [f64],
                        by: &mut [f64]| {
                let Some((dx, dy, r2)) = near(xj, yj, lj) else {
                    return;
                };
                let r = r2.sqrt();
                let k = j - c0;
                let (pi, pj) = ([xi, yi], [xi - dx, yi - dy]);
                let jview = views.and_then(|v| v.get(j));
                let open = view.is_none() && jview.is_none();
                // σ_ij and σ_ji with their gradients where the pressure terms take them (σ_ji's
                // by p_j and by p_i in the order i's has them); the viscosity reads its σ
                // there rather than computing it again (the same bits).
                let pressed = r2 != 0.0 && !open;
                let gi = view
                    .filter(|_| pressed && r < reach)
                    .map(|v| v.visibility_grad(pi, pj));
                let gj = jview.filter(|_| pressed && r < lj).map(|v| {
                    let (sg, ga, gb) = v.visibility_grad(pj, pi);
                    (sg, gb, ga)
                });
                if let Some(vp) = viscous
                    && vp.reaches(&flow, i, j, r2)
                {
                    let seen = if open {
                        [1.0, 1.0]
                    } else {
                        [sigma(view, gi, pi, pj), sigma(jview, gj, pj, pi)]
                    };
                    if seen != [0.0, 0.0] {
                        let [ei, ej] = vp.pair::<S>(&flow, (i, j), [dx, dy], r, seen);
                        a[2] += ei[0];
                        a[3] += ei[1];
                        bx[k] += ej[0];
                        by[k] += ej[1];
                    }
                }
                if r2 == 0.0 {
                    return;
                }
                let (vi, vj) = (vol[i], vol[j]);
                if r < rep.pair_range {
                    let (_, f) = rep.pair(g, vi, vj, r);
                    let f = f / r;
                    a[0] += f / vi * dx;
                    a[1] += f / vi * dy;
                    bx[k] -= f / vj * dx;
                    by[k] -= f / vj * dy;
                }
                let cj = coef[j];
                if open {
                    // a_i = −V_j (c_i ∇W(r, l_i) + c_j ∇W(r, l_j)), a_j = −(V_i/V_j) a_i.
                    let mut s = 0.0;
                    if r < reach {
                        s += ci * S::dw(ki, r);
                    }
                    if r < lj {
                        s += cj * S::dw(factors(j), r);
                    }
                    a[0] -= vj * s * dx;
                    a[1] -= vj * s * dy;
                    bx[k] += vi * s * dx;
                    by[k] += vi * s * dy;
                    return;
                }
                // i's term, W_ij σ_ij through i's view; j's, W_ji σ_ji through j's.
                let mut b = [bx[k], by[k]];
                if r < reach {
                    let vv = (vi, vj);
                    pair_term(ci, S::w_dw(ki, r), gi, [dx, dy], vv, a, &mut b);
                }
                if r < lj {
                    let vv = (vi, vj);
                    pair_term(cj, S::w_dw(factors(j), r), gj, [dx, dy], vv, a, &mut b);
                }
                [bx[k], by[k]] = b;
            };
            // The lanes where i holds no wall view and its walk crosses no seam, with i's side.
            let lanes_i = lanes
                .filter(|_| !wrap && view.is_none())
                .map(|ln| (ln, ln.side(i)));
            let mut acc = [0.0; 4];
            // With pairs once, the particles from the previous block's start up to i take
            // nothing here: their cells are left out of the walk.
            let skip = if pairs_once { d0..i + 1 } else { 0..0 };
            grid.for_each_run_skipping(xi, yi, reach, skip, |lo, hi| {
                // Local sums: the closure's captures live in memory, these in registers.
                let mut a = acc;
                let slices = (&x[..], &y[..], &l[..]);
                if pairs_once {
                    // Before the previous block; from its start up to i (those pairs are
                    // taken); after i, to the end of the next block; after that.
                    each(slices, lo, hi.min(d0), |j, xj, yj, lj| {
                        gather(j, xj, yj, lj, &mut a)
                    });
                    // Four at a time where the lanes take them, else the scalar walk up to
                    // the next four (or the end). One call of `once`, so it stays inlined:
                    // called from two places, the walls' copy was not, and took 1.0 G more
                    // instructions of `bench --walls` (2·10⁴ particles).
                    let (mut j, j2) = (lo.max(i + 1), hi.min(c2));
                    while j < j2 {
                        let end = match lanes_i {
                            Some((ln, side)) if j + 4 <= j2 => {
                                if ln.chunk(&side, j, &mut a, bx, by, j - c0) {
                                    j += 4;
                                    continue;
                                }
                                j + 4
                            }
                            _ => j2,
                        };
                        each(slices, j, end, |j, xj, yj, lj| {
                            once(j, xj, yj, lj, &mut a, bx, by)
                        });
                        j = end;
                    }
                    each(slices, lo.max(c2), hi, |j, xj, yj, lj| {
                        gather(j, xj, yj, lj, &mut a)
                    });
                } else {
                    each(slices, lo, hi, |j, xj, yj, lj| {
                        if j != i {
                            gather(j, xj, yj, lj, &mut a)
                        }
                    });
                }
                acc = a;
            });
            let [mut fx, mut fy, sx, sy] = acc;
            if let Some(v) = view {
                // Mirror ghosts carry their source's volume, support and coefficient. They
                // keep the exact balance (every term ∝ c) but are not variational.
                for m in v.images() {
                    for_each_ghost(grid, v, m, [xi, yi], reach, (x, y), |j, dx, dy, r2| {
                        if r2 == 0.0 {
                            return;
                        }
                        let r = r2.sqrt();
                        let s = ci * S::dw(ki, r) + coef[j] * S::dw(factors(j), r);
                        fx -= vol[j] * s * dx;
                        fy -= vol[j] * s * dy;
                    });
                }
                if let Some(gm) = views.and_then(|vs| vs.gamma(i)) {
                    // ∂h_i/∂x_i holds −(h_i/γ_i) ∇γ_i, and ∇γ = −∇Γ.
                    fx -= ci * h[i] * gm.grad[0];
                    fy -= ci * h[i] * gm.grad[1];
                }
                if let Some(w) = around.walls {
                    let (_, grad) = rep.wall(w, g, vol[i], [xi, yi]);
                    fx -= grad[0] / vol[i];
                    fy -= grad[1] / vol[i];
                }
            }
            if !flat {
                let [gx, gy] = around.terrain.gradient(xi, yi);
                let s = g * (1.0 - href[i] / h[i]);
                fx -= s * gx;
                fy -= s * gy;
            }
            let k = i - c0;
            bx[k] += fx + sx;
            by[k] += fy + sy;
        }
    };
    p.ax.fill(0.0);
    p.ay.fill(0.0);
    // The even blocks, then the odd: in each pass the blocks write to disjoint spans.
    for first in [0, block.min(n)] {
        p.ax[first..]
            .par_chunks_mut(2 * block)
            .zip(p.ay[first..].par_chunks_mut(2 * block))
            .enumerate()
            .for_each(|(k, (bx, by))| walk(first / block + 2 * k, bx, by));
    }
}

/// The energies of a state, each summed in particle order (J per unit density, m⁵/s²).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Energy {
    /// Σ ½ V |u|².
    pub kinetic: f64,
    /// The physical potential Σ V g (h/2 + b).
    pub potential: f64,
    /// What the balanced form conserves besides the kinetic energy: Σ V e(h, x) + E_rep +
    /// E_wall (≥ 0, and 0 on the lake at rest). Equal to `potential` minus a constant
    /// where the scene has no rest level, apart from the repulsion.
    pub internal: f64,
    /// The repulsion's share of `internal`.
    pub repulsion: f64,
}

impl Energy {
    /// Kinetic plus internal: the balanced form's conserved energy.
    pub fn total(&self) -> f64 {
        self.kinetic + self.internal
    }
}

/// The energy particle `i` carries through an opening: its own ½ V |u|² + V e(h, x), plus
/// the work V P/h its pressure P = h² ∂e/∂h = (g/2)(h² − H²) does as it crosses (the flux
/// of energy through a section is u h (½u² + e + P/h) per unit width; the repulsion it shares
/// is left out).
pub fn particle_energy(
    g: f64,
    terrain: &Terrain,
    rest: &RestLevel,
    p: &Particles,
    i: usize,
) -> f64 {
    let (x, y, v, h) = (p.x[i], p.y[i], p.vol[i], p.h[i]);
    let b = terrain.elevation(x, y);
    let (eta0, big_h) = match rest.level_at(x, y) {
        Some(level) => (level, (level - b).max(0.0)),
        None => (0.0, 0.0),
    };
    0.5 * v * (p.u[i] * p.u[i] + p.v[i] * p.v[i])
        + v * g * (0.5 * h + b - eta0 + 0.5 * big_h * big_h / h)
        + v * 0.5 * g * (h - big_h * big_h / h)
}

/// The energies of the particles' state. `p.h` must be current.
pub fn energy(grid: &CellGrid, around: &Around, p: &Particles) -> Energy {
    let (g, t, rest, rep) = (around.g, around.terrain, around.rest, around.repulsion);
    let n = p.len();
    // Summed in fixed chunks of particles, then the chunks in order, so that the result does
    // not depend on the thread count, without a per-particle buffer (32 B a particle, which
    // the peak memory of a 10⁶-particle run showed).
    let one = |i: usize| {
        let (x, y, v, h) = (p.x[i], p.y[i], p.vol[i], p.h[i]);
        let b = t.elevation(x, y);
        let kinetic = 0.5 * v * (p.u[i] * p.u[i] + p.v[i] * p.v[i]);
        let potential = v * g * (0.5 * h + b);
        let (eta0, big_h) = match rest.level_at(x, y) {
            Some(level) => (level, (level - b).max(0.0)),
            None => (0.0, 0.0),
        };
        let mut internal = v * g * (0.5 * h + b - eta0 + 0.5 * big_h * big_h / h);
        let mut repulsion = 0.0;
        if rep.strength > 0.0 {
            // Each pair once: half to each.
            grid.for_each_neighbour(x, y, rep.pair_range, p, |j, _, _, r2| {
                if j != i {
                    repulsion += 0.5 * rep.pair(g, v, p.vol[j], r2.sqrt()).0;
                }
            });
            if let Some(w) = around.walls {
                repulsion += rep.wall(w, g, v, [x, y]).0;
            }
        }
        internal += repulsion;
        [kinetic, potential, internal, repulsion]
    };
    const CHUNK: usize = 1024;
    let parts: Vec<[f64; 4]> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut e = [0.0f64; 4];
            for i in c * CHUNK..n.min((c + 1) * CHUNK) {
                let q = one(i);
                for k in 0..4 {
                    e[k] += q[k];
                }
            }
            e
        })
        .collect();
    let mut e = [0.0f64; 4];
    for q in &parts {
        for k in 0..4 {
            e[k] += q[k];
        }
    }
    Energy {
        kinetic: e[0],
        potential: e[1],
        internal: e[2],
        repulsion: e[3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;
    use crate::step::correction::Corrections;
    use crate::step::height;
    use crate::step::wall_mass::WallMass;
    use crate::step::{Domain, Model, Smoothing, Stepper, WallModel};
    use crate::world::outline::Wall;
    use crate::world::walls::Walls;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A jittered hexagonal patch of ~400 particles with uneven volumes, in a box whose left
    /// wall is cut at an angle and with a square island, over a tilted bowl, with a rest level
    /// that leaves every particle off its rest depth.
    fn setup(smoothing: Smoothing) -> (Model, Terrain, Walls, RestLevel, Particles) {
        let dx = 0.1;
        let mut p = Particles::default();
        let mut uniform = crate::testing::uniform(7);
        let mut rnd = || uniform() - 0.5;
        let a = dx * 1.0746;
        for j in 0..22 {
            for i in 0..20 {
                let x = 0.2 + a * (i as f64 + 0.5 * (j % 2) as f64) + 0.35 * dx * rnd();
                let y = 0.15 + 0.866 * a * j as f64 + 0.35 * dx * rnd();
                if x < 2.3 && y < 2.0 {
                    p.push([x, y], [0.0; 2], 0.3 * dx * dx * (1.0 + 0.4 * rnd()), 0.3);
                }
            }
        }
        // A few particles pressed close to others, so the repulsion acts.
        for k in (0..p.len()).step_by(37) {
            let (x, y) = (p.x[k] + 0.3 * dx, p.y[k] + 0.1 * dx);
            p.push([x, y], [0.0; 2], 0.3 * dx * dx, 0.3);
        }
        let walls = Walls::new(vec![
            Wall {
                points: vec![[0.1, 0.0], [2.4, 0.0], [2.4, 2.1], [0.52, 2.1]],
                closed: true,
            },
            Wall {
                points: vec![[0.9, 0.9], [0.9, 1.3], [1.3, 1.3], [1.3, 0.9]],
                closed: true,
            },
        ]);
        // In the water, at least 0.2 Δx from the walls: some within the wall repulsion's range.
        let keep: Vec<bool> = (0..p.len())
            .map(|i| walls.admits([p.x[i], p.y[i]], 0.2 * dx))
            .collect();
        p.retain(&keep);
        let terrain = Terrain::Plane {
            z0: 0.0,
            slope: [0.05, -0.03],
        };
        let model = Model {
            g: 9.81,
            viscosity: 0.0,
            artificial_viscosity: 0.0,
            bore_viscosity: 0.0,
            riemann_dissipation: 0.0,
            shock_viscosity: 0.0,
            kernel: Kernel::new(KernelKind::Wendland, 1.3 * dx),
            cfl: 0.25,
            dx,
            period: [None, None],
            smoothing,
            corrections: Corrections::BALANCED,
            wall_model: WallModel::Tables,
            shifting: 0.0,
            friction: Default::default(),
            repulsion: 0.05,
            refinement: None,
        };
        (model, terrain, walls, RestLevel::uniform(0.32), p)
    }

    fn energy_and_forces(smoothing: Smoothing, with_walls: bool) {
        let (model, terrain, walls, rest, mut p) = setup(smoothing);
        let walls = with_walls.then_some(walls);
        let domain = Domain {
            terrain: &terrain,
            walls: walls.as_ref(),
            rest: &rest,
        };
        let mut st = Stepper::new(model, domain);
        st.initialise(&mut p, domain);
        // Close pairs and near-wall particles must be in the sample for the test to mean
        // anything.
        let mut close = 0;
        for i in 0..p.len() {
            for j in 0..i {
                if (p.x[i] - p.x[j]).hypot(p.y[i] - p.y[j]) < 0.45 * 0.1 {
                    close += 1;
                }
            }
        }
        assert!(close > 3, "{close} close pairs");
        if let Some(w) = &walls {
            let pressed = (0..p.len())
                .filter(|&i| w.nearest([p.x[i], p.y[i]], 0.35 * 0.1).is_some())
                .count();
            assert!(pressed > 0, "no particle within the wall repulsion's range");
        }
        let e = |q: &Particles, st: &mut Stepper| {
            let mut q = q.clone();
            st.initialise(&mut q, domain);
            st.energy(&q, domain).internal
        };
        let mut worst: f64 = 0.0;
        let scale =
            p.ax.iter()
                .zip(&p.ay)
                .map(|(a, b)| a.hypot(*b))
                .fold(0.0, f64::max);
        // The bounds on Ω (pitfall 4 of prebalanced.md) break the energy exactly where they
        // act: leave out the particles whose sums meet a clamped neighbour.
        let clamped: Vec<usize> = (0..p.len())
            .filter(|&j| p.omega[j] <= 0.5 + 1e-12 || p.omega[j] >= 2.0 - 1e-12)
            .collect();
        let near_clamp = |i: usize| {
            clamped
                .iter()
                .any(|&j| (p.x[i] - p.x[j]).hypot(p.y[i] - p.y[j]) < 2.0 * p.l[i].max(p.l[j]))
        };
        let mut checked = 0;
        for i in (0..p.len()).step_by(5) {
            if near_clamp(i) {
                continue;
            }
            checked += 1;
            for axis in 0..2 {
                let eps = 1e-6;
                let mut plus = p.clone();
                let mut minus = p.clone();
                if axis == 0 {
                    plus.x[i] += eps;
                    minus.x[i] -= eps;
                } else {
                    plus.y[i] += eps;
                    minus.y[i] -= eps;
                }
                let fd = -(e(&plus, &mut st) - e(&minus, &mut st)) / (2.0 * eps * p.vol[i]);
                let a = if axis == 0 { p.ax[i] } else { p.ay[i] };
                worst = worst.max((a - fd).abs() / scale);
            }
        }
        println!(
            "{smoothing:?}, walls {with_walls}: {checked} particles ({} with Ω clamped left out with their neighbours), largest |a − (−∇E/V)| / max |a| = {worst:.2e}",
            clamped.len()
        );
        assert!(checked > 40, "{checked}");
        assert!(worst < 1e-5, "{worst}");
    }

    /// The adaptive scene of [`setup`] with its walls, initialised, stirred (so viscosity and
    /// the bore sensor have work), and its heights and wall views current.
    fn stirred() -> (Stepper, Terrain, Walls, RestLevel, Particles) {
        stir(true, |_| {})
    }

    /// [`stirred`] with its walls or without them, and `edit` applied to the particles
    /// before the stepper initialises them.
    fn stir(
        with_walls: bool,
        edit: impl FnOnce(&mut Particles),
    ) -> (Stepper, Terrain, Walls, RestLevel, Particles) {
        let (mut model, terrain, walls, rest, mut p) =
            setup(Smoothing::Adaptive { max_ratio: 4.0 });
        model.viscosity = 1e-3;
        model.artificial_viscosity = 0.005;
        model.bore_viscosity = 1.0;
        edit(&mut p);
        let domain = Domain {
            terrain: &terrain,
            walls: with_walls.then_some(&walls),
            rest: &rest,
        };
        let mut st = Stepper::new(model, domain);
        st.initialise(&mut p, domain);
        for i in 0..p.len() {
            p.u[i] = 0.3 * (7.0 * p.y[i]).sin();
            p.v[i] = -0.3 * (5.0 * p.x[i]).cos();
        }
        (st, terrain, walls, rest, p)
    }

    /// The stirred scene's coefficients, kernel factors and bore sensor, and its
    /// accelerations from the force walk with blocks of `block` particles, carrying E5
    /// (`fused`) or not.
    fn force_walk(block: Option<usize>, fused: bool) -> (Particles, Vec<f64>) {
        let (st, terrain, walls, rest, p) = stirred();
        let m = st.model.clone();
        let views = Some(&st.views);
        let around = Around {
            g: m.g,
            terrain: &terrain,
            rest: &rest,
            views,
            walls: Some(&walls),
            repulsion: st.repulsion(),
        };
        let (mut href, mut coef, mut bore) = (Vec::new(), Vec::new(), Vec::new());
        coefficients(&around, &p, &mut href, &mut coef);
        let kf: Vec<Factors> = p.l.iter().map(|&l| m.kernel.factors_at(l)).collect();
        crate::step::forces::bore_sensor(&st.grid, &m.kernel, m.g, views, &p, &mut bore);
        assert!(
            bore.iter().any(|&s| s > 0.0),
            "the bore sensor must act somewhere"
        );
        // Every viscous term on: α, the bore sensor, Rusanov's and the shock viscosity.
        let mut c = st.viscosity();
        (c.beta, c.q) = (0.1, 1.0);
        let pairs = ViscousPairs {
            c,
            bore: Some((m.bore_viscosity, &bore[..])),
            kernel: m.kernel,
            largest: None,
        };
        let mut q = p.clone();
        let viscous = fused.then_some(&pairs);
        let inputs = ForceInputs {
            href: &href,
            coef: &coef,
            kf: &kf,
            viscous,
        };
        accelerations_in(&st.grid, &m.kernel, &around, inputs, block, true, &mut q);
        if !fused {
            let b = Some((m.bore_viscosity, &bore[..]));
            crate::step::forces::viscosity(&st.grid, &m.kernel, c, b, views, None, &mut q);
        }
        (q, p.ax.clone())
    }

    /// The force walk of the stirred scene with its walls or without, pairs once in blocks of
    /// `block`, four at a time or not (`lanes`), with every viscous term but the bore
    /// sensor's on; its accelerations and the largest shock viscosity it kept.
    fn lane_walk(block: usize, lanes: bool, with_walls: bool) -> (Particles, u64) {
        // Two particles at one point, which the lanes hand to the scalar walk.
        let (st, terrain, walls, rest, mut p) = stir(with_walls, |p| {
            p.push([p.x[40], p.y[40]], [0.1, 0.0], p.vol[40], p.depth0[40])
        });
        let walls = with_walls.then_some(&walls);
        let m = st.model.clone();
        let around = Around {
            g: m.g,
            terrain: &terrain,
            rest: &rest,
            views: with_walls.then_some(&st.views),
            walls,
            repulsion: st.repulsion(),
        };
        let (mut href, mut coef) = (Vec::new(), Vec::new());
        coefficients(&around, &p, &mut href, &mut coef);
        let kf: Vec<Factors> = p.l.iter().map(|&l| m.kernel.factors_at(l)).collect();
        let mut c = st.viscosity();
        (c.mu, c.alpha, c.beta, c.q) = (1e-3, 0.005, 0.1, 1.0);
        let largest = AtomicU64::new(0);
        let pairs = ViscousPairs {
            c,
            bore: None,
            kernel: m.kernel,
            largest: Some(&largest),
        };
        let inputs = ForceInputs {
            href: &href,
            coef: &coef,
            kf: &kf,
            viscous: Some(&pairs),
        };
        accelerations_in(
            &st.grid,
            &m.kernel,
            &around,
            inputs,
            Some(block),
            lanes,
            &mut p,
        );
        (p, largest.load(Ordering::Relaxed))
    }

    /// The pairs taken four at a time (`step::lanes`) give the scalar walk's accelerations
    /// and largest shock viscosity bit for bit: adaptive supports, the repulsion, two
    /// particles at one point, every viscous term, one block and many, in open water and
    /// beside walls (where the particles with views stay scalar).
    #[test]
    fn pairs_in_lanes_are_the_scalar_pairs_bit_for_bit() {
        for (block, with_walls) in [(37, false), (512, false), (37, true), (512, true)] {
            let taken = crate::step::lanes::TAKEN.load(Ordering::Relaxed);
            let (a, la) = lane_walk(block, true, with_walls);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let now = crate::step::lanes::TAKEN.load(Ordering::Relaxed);
                assert!(now > taken, "the lanes did not run");
            }
            let (b, lb) = lane_walk(block, false, with_walls);
            let differ = (0..a.len())
                .filter(|&i| {
                    a.ax[i].to_bits() != b.ax[i].to_bits() || a.ay[i].to_bits() != b.ay[i].to_bits()
                })
                .count();
            assert_eq!(
                differ,
                0,
                "block {block}: {differ} of {} particles",
                a.len()
            );
            assert_eq!(la, lb, "block {block}: the largest shock viscosity");
            assert!(f64::from_bits(la) > 0.0, "the shock viscosity must act");
            let moving = (0..a.len()).filter(|&i| a.ax[i] != 0.0).count();
            assert!(moving > a.len() / 2, "{moving}");
        }
    }

    /// With every pair evaluated from both of its sides, in the cells' order, as the
    /// separate viscosity pass takes them, the force walk that carries
    /// E5 then gives the accelerations of the pressure walk followed by that pass, bit for
    /// bit, beside walls (visibility, mirrors, Γ) and with the bore sensor on.
    #[test]
    fn the_force_walk_carries_the_viscosity_bit_for_bit() {
        let ((fused, before), (apart, _)) = (force_walk(None, true), force_walk(None, false));
        let differ = (0..fused.len())
            .filter(|&i| {
                fused.ax[i].to_bits() != apart.ax[i].to_bits()
                    || fused.ay[i].to_bits() != apart.ay[i].to_bits()
            })
            .count();
        assert_eq!(differ, 0, "{differ} of {} particles", fused.len());
        // And the viscosity is really in it.
        let moved = (0..fused.len())
            .filter(|&i| fused.ax[i] != before[i])
            .count();
        assert!(moved > fused.len() / 2, "{moved}");
    }

    /// Pairs evaluated once for both particles give what evaluating them from both sides
    /// gives (above), to round-off: blocks of 37 particles (many
    /// pairs lie farther apart than the next block, and are evaluated from both sides), of
    /// all of them (every pair of two particles without a view is evaluated once), and the
    /// default length, with and without E5, beside walls. The sums
    /// only run in another order, so the difference is a few ε times the terms, which near
    /// walls and on the slope reach ~10× the resulting acceleration: bounded by 1e-14 of the
    /// largest |a|.
    #[test]
    fn pairs_evaluated_once_are_pairs_evaluated_twice() {
        for fused in [true, false] {
            let (twice, _) = force_walk(None, fused);
            let n = twice.len();
            let scale = (0..n)
                .map(|i| twice.ax[i].hypot(twice.ay[i]))
                .fold(0.0, f64::max);
            assert!(scale > 0.0);
            for block in [1, 37, n, block_len(n)] {
                let (once, _) = force_walk(Some(block), fused);
                let worst = (0..n)
                    .map(|i| (once.ax[i] - twice.ax[i]).hypot(once.ay[i] - twice.ay[i]))
                    .fold(0.0, f64::max)
                    / scale;
                let moved = (0..n)
                    .filter(|&i| once.ax[i].to_bits() != twice.ax[i].to_bits())
                    .count();
                println!(
                    "block {block}, E5 {fused}: {moved} of {n} differ in bits, largest |Δa| / max |a| = {worst:.2e}"
                );
                assert!(worst < 1e-14, "block {block}, E5 {fused}: {worst:e}");
                // The pairs really were evaluated once: the order of the sums changed (for
                // 103–108 of the 360, the rest seeing a wall or summing alike).
                assert!(moved > n / 8, "block {block}: {moved}");
            }
        }
    }

    /// Two Newton sweeps fused over one walk (with Γ integrated again between them) give the
    /// supports, heights and Ω of two separate sweeps with the views' Γ updated between,
    /// bit for bit.
    #[test]
    fn fused_support_sweeps_are_separate_sweeps() {
        let (st, _, walls, _, mut p) = stirred();
        // Off the converged supports, so the sweeps move them.
        for (i, l) in p.l.iter_mut().enumerate() {
            *l *= 1.0 + 0.03 * ((i % 7) as f64 - 3.0) / 3.0;
        }
        let m = &st.model;
        let wm = st
            .wall_mass
            .as_ref()
            .expect("the tables model holds the wall mass");
        let l0 = m.kernel.support();
        let bounds = height::SupportBounds {
            min: 0.5 * l0,
            max: 4.0 * l0,
        };
        let (mut fused, mut apart) = (p.clone(), p.clone());
        fn aw<'a>(v: &'a mut WallViews, wm: &'a WallMass, w: &'a Walls) -> height::AdaptWalls<'a> {
            height::AdaptWalls {
                views: Some(v),
                mass: Some((wm, w)),
            }
        }
        let mut grid = CellGrid::new(l0, m.period);
        grid.rebuild(&mut fused);
        grid.set_reach(&fused.l);
        let mut views = st.views.clone();
        height::adapt_support(
            &grid,
            &m.kernel,
            l0,
            bounds,
            aw(&mut views, wm, &walls),
            2,
            &mut fused,
        );
        // The same two sweeps apart. Each call starts from Γ integrated as a view's is, over
        // the segments within the fade past the support, where the second fused sweep takes
        // those within the support: the same Γ with a few more cuts, so the particles near a
        // wall agree to round-off and all others bit for bit.
        let mut views_apart = st.views.clone();
        let mut g2 = CellGrid::new(l0, m.period);
        g2.rebuild(&mut apart);
        for _ in 0..2 {
            g2.set_reach(&apart.l);
            height::adapt_support(
                &g2,
                &m.kernel,
                l0,
                bounds,
                aw(&mut views_apart, wm, &walls),
                1,
                &mut apart,
            );
        }
        // And Γ at the final supports: what boundary::update_wall_mass integrates afresh, bit
        // for bit (the sweeps took it from one query of the segments for all the supports).
        let mut fresh = views.clone();
        crate::step::boundary::update_wall_mass(wm, &walls, &fused, &mut fresh);
        let (mut massive, mut worst) = (0, 0.0f64);
        for i in 0..p.len() {
            let g = views.gamma(i);
            assert_eq!(g, fresh.gamma(i), "particle {i}");
            let pairs = [
                (fused.l[i], apart.l[i]),
                (fused.h[i], apart.h[i]),
                (fused.omega[i], apart.omega[i]),
            ];
            if g.is_some() {
                massive += 1;
                for (a, b) in pairs {
                    worst = worst.max((a - b).abs() / a.abs());
                }
            } else {
                for (a, b) in pairs {
                    assert_eq!(a.to_bits(), b.to_bits(), "particle {i}: {a} against {b}");
                }
            }
        }
        assert!(massive > 10, "{massive} particles with a wall mass");
        println!("near the walls, fused against apart: {worst:.1e}");
        assert!(
            worst < 1e-12,
            "near the walls, fused against apart: {worst:e}"
        );
        let moved = (0..p.len()).filter(|&i| fused.l[i] != p.l[i]).count();
        assert!(moved > p.len() / 2, "{moved}");
    }

    #[test]
    fn balanced_forces_are_the_gradient_of_the_energy_fixed_support() {
        energy_and_forces(Smoothing::Fixed, false);
        energy_and_forces(Smoothing::Fixed, true);
    }

    #[test]
    fn balanced_forces_are_the_gradient_of_the_energy_adaptive_support() {
        energy_and_forces(Smoothing::Adaptive { max_ratio: 4.0 }, false);
        energy_and_forces(Smoothing::Adaptive { max_ratio: 4.0 }, true);
    }
}
