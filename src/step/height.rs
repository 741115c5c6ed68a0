//! Height pass: the fluid height h_i = Σ_j V_j W(r_ij, l_i) (E3).
//!
//! With a fixed support the same sweep also sums the raw height gradient
//! ∇h_i = Σ_j V_j ∇W_ij that the pressure term E4 needs, halving the neighbour traffic.
//! With an adaptive support (l_i = η √(V_i/h_i), Vacondio et al. 2013), the sweep takes one
//! Newton step on l_i from its previous value and computes the grad-h factor Ω_i; the
//! gradient then needs the neighbours' new l_j and Ω_j, so it moves to the force pass.

use crate::geometry::finite_max;
use crate::kernel::{Kernel, Shape, ShapeKind};
use crate::step::boundary::{WallView, WallViews, for_each_ghost, gamma_within};
use crate::step::lanes::Avx2;
use crate::step::neighbours::CellGrid;
use crate::step::wall_mass::{Gamma, MAX_SEGMENTS, WallMass};
use crate::world::particles::Particles;
use crate::world::walls::Walls;
use rayon::prelude::*;

/// Fixed support: computes `p.h` (m) by E3 and stores ∇h (dimensionless) in `grad`.
pub fn height_and_gradient(
    grid: &CellGrid,
    kernel: &Kernel,
    views: Option<&WallViews>,
    p: &mut Particles,
    grad: &mut [[f64; 2]],
) {
    let (x, y, vol) = (&p.x, &p.y, &p.vol);
    let l = kernel.support();
    let l2 = l * l;
    p.h.par_iter_mut()
        .zip(grad.par_iter_mut())
        .enumerate()
        .for_each(|(i, (h, g))| {
            let (xi, yi) = (x[i], y[i]);
            let view = views.and_then(|v| v.get(i));
            let (mut hs, mut gx, mut gy) = (0.0, 0.0, 0.0);
            grid.for_each_run_within(xi, yi, l, |lo, hi| {
                grid.scan(xi, yi, x, y, lo, hi, l2, |j, dx, dy, r2| {
                    let seen = view.map_or(1.0, |v| v.visibility([xi, yi], [xi - dx, yi - dy]));
                    if seen == 0.0 {
                        return;
                    }
                    let (w, dw) = kernel.w_and_dw_over_r(r2.sqrt());
                    let vj = vol[j] * seen;
                    hs += vj * w;
                    gx += vj * dw * dx;
                    gy += vj * dw * dy;
                });
            });
            if let Some(v) = view {
                for mi in v.images() {
                    for_each_ghost(grid, v, mi, [xi, yi], l, (x, y), |j, dx, dy, r2| {
                        let (w, dw) = kernel.w_and_dw_over_r(r2.sqrt());
                        hs += vol[j] * w;
                        gx += vol[j] * dw * dx;
                        gy += vol[j] * dw * dy;
                    });
                }
            }
            *h = hs;
            *g = [gx, gy];
        });
}

/// The smallest grad-h factor Ω used: a lone particle's tends to 0 (its height is scale
/// free), and the forces divide by it. Near walls Ω falls to 0.5; the bound, where it acts,
/// breaks the energy (prebalanced.md, pitfall 4), so it is set well below.
const OMEGA_MIN: f64 = 0.2;

/// Bounds on the adaptive support, as multiples of the scene's base support l₀.
#[derive(Debug, Clone, Copy)]
pub struct SupportBounds {
    /// Smallest support (m).
    pub min: f64,
    /// Largest support (m): caps the cost of a sparse front and sets its floor height.
    pub max: f64,
}

/// How [`adapt_support`] sees the walls: the views, and with the variational walls their
/// kernel mass, which it integrates again at each new support between sweeps.
#[derive(Default)]
pub struct AdaptWalls<'a> {
    /// The wall views (occluders, mirrors, Γ), if the scene has walls; with the variational
    /// walls their Γ is left at the final supports.
    pub views: Option<&'a mut WallViews>,
    /// The variational walls' mass tables and the walls, if that model is on.
    pub mass: Option<(&'a WallMass, &'a Walls)>,
}

/// Adaptive support: `sweeps` damped Newton steps on F(l) = h(l) l^D − d_i l₀^D = 0 per
/// particle from its previous l_i (D = 1 or 2 dimensions; d_i its reference depth `depth0`,
/// l₀ the base support), then h_i = d_i l₀^D / l_i^D (the relation the step solves) and the
/// grad-h factor Ω_i = 1 + (l_i / D h_i) ∂h_i/∂l_i. For a particle of the lattice (V = d Δx²)
/// the relation is Vacondio et al.'s l = η √(V/h), η = l₀/Δx.
///
/// Each sweep needs only the particle's own support, so the sweeps run one after another
/// per particle over one walk of the cells: the neighbours within 1.02 l are kept in a
/// per-thread list with their distances and visibility (gathered again should a sweep grow l
/// past that), and each sweep sums over the list in the walk's order (the sums are those of
/// separate sweeps bit for bit).
///
/// With the variational walls, h(l) = S(l)/γ(l) for the particles near a wall, with
/// γ = 1 − Γ and ∂γ/∂l from the views' Γ ([`crate::step::wall_mass::Gamma::at_support`]), so
/// that the relation, Ω and the energy all see the same renormalised height; between sweeps
/// Γ is integrated again at the new support, and at the end at the final one, into the views
/// (for the forces). Those particles are swept per view: one BVH query a particle for the
/// segments of all its tries, and Γ's geometry, which depends on the point only, computed
/// once ([`WallMass::gamma_at_supports`]); the results are the separate integrations' bit for
/// bit.
#[allow(clippy::too_many_arguments)]
pub fn adapt_support(
    grid: &CellGrid,
    kernel: &Kernel,
    base: f64,
    bounds: SupportBounds,
    walls: AdaptWalls,
    sweeps: usize,
    p: &mut Particles,
) {
    crate::kernel::with_shape!(kernel, S => adapt_with::<S>(grid, kernel, base, bounds, walls, sweeps, p))
}

/// One neighbour (or mirror ghost) kept for the sweeps: r², r and its volume times its
/// visibility.
type Seen = (f64, f64, f64);

thread_local! {
    /// The adapt sweeps' neighbour list, one per worker thread, reused from step to step.
    static SEEN: std::cell::RefCell<(Vec<Seen>, Vec<Seen>)> = const {
        std::cell::RefCell::new((Vec::new(), Vec::new()))
    };
}

#[allow(clippy::too_many_arguments)]
fn adapt_with<S: Shape>(
    grid: &CellGrid,
    kernel: &Kernel,
    base: f64,
    bounds: SupportBounds,
    walls: AdaptWalls,
    sweeps: usize,
    p: &mut Particles,
) {
    let AdaptWalls { views, mass } = walls;
    let ctx = Sweeps {
        grid,
        kernel,
        dim: kernel.dim() as f64,
        base_d: base.powi(kernel.dim() as i32),
        bounds,
        sweeps,
        lanes: Avx2::detect().filter(|_| kernel.shape() == ShapeKind::Wendland2),
    };
    let (x, y, vol, depth0) = (&p.x, &p.y, &p.vol, &p.depth0);
    let cloud = (&x[..], &y[..], &vol[..], &depth0[..]);
    // With the variational walls, the particles a wall is near are swept by the views
    // below, which integrate their Γ again at the new supports and keep it.
    let by_views = |i: usize| mass.is_some() && views.as_ref().is_some_and(|v| v.get(i).is_some());
    {
        let views = views.as_deref();
        p.h.par_iter_mut()
            .zip(p.l.par_iter_mut())
            .zip(p.omega.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((h, l), omega))| {
                if !by_views(i) {
                    let view = views.and_then(|v| v.get(i));
                    adapt_one::<S>(&ctx, cloud, i, view, None, None, (h, l, omega));
                }
            });
    }
    let (Some(views), Some((wm, w))) = (views, mass) else {
        return;
    };
    let (hs, ls, omegas) = (&p.h, &p.l, &p.omega);
    let (owner, near, gamma, swept) = views.for_sweeps();
    // A sweep takes l to at most max(1.25 l, the smallest support), so within `sweeps` of
    // them l stays below 1.25^sweeps max(l, smallest): the segments within that of the
    // particle hold those within every support it will try, one BVH query instead of one a
    // try.
    let reach = 1.25f64.powi(sweeps as i32);
    owner
        .par_iter()
        .zip(gamma.par_iter_mut())
        .zip(swept.par_iter_mut())
        .enumerate()
        .for_each(|(k, ((&i, g), out))| {
            let (i, v) = (i as usize, near.get(k));
            if !v.near_wall() {
                return;
            }
            let pi = [x[i], y[i]];
            let (mut h, mut l, mut omega) = (hs[i], ls[i], omegas[i]);
            // Γ at the support the sweeps start from is integrated as the view's would be,
            // over the segments within the fade past the support.
            let start = l + v.reach_past();
            // (A part in 10⁹ more: the sweeps' own products round.)
            let far = (reach * l.max(bounds.min) * (1.0 + 1e-9)).max(start);
            *g = NEAR.with_borrow_mut(|segs| {
                segs.clear();
                w.for_each_segment_near(pi, far, |d, _, _, seg, _| segs.push((seg, d)));
                // `within(l, reach)`: Γ at support l over the segments within reach.
                let mut sweep = |within: &mut dyn FnMut(f64, f64) -> Gamma| {
                    let g0 = within(l, start);
                    let gamma0 = (g0.value > 0.0).then_some(g0);
                    // The final support often equals the one the second sweep was given
                    // Γ at (a converged Newton step moves it by nothing): that Γ is kept,
                    // the same numbers as integrating again.
                    let mut last: Option<Gamma> = None;
                    let mut exact = |l: f64| match last {
                        Some(g) if g.l == l => g,
                        _ => {
                            let g = within(l, l);
                            last = Some(g);
                            g
                        }
                    };
                    let out = (&mut h, &mut l, &mut omega);
                    adapt_one::<S>(&ctx, cloud, i, Some(v), gamma0, Some(&mut exact), out);
                    exact(l)
                };
                if segs.len() > MAX_SEGMENTS {
                    // More than Γ integrates: each support keeps its nearest, as a query does.
                    return sweep(&mut |l, reach| gamma_within(wm, w, pi, l, reach));
                }
                wm.gamma_at_supports(segs.iter().copied(), pi, |at| {
                    sweep(&mut |l, reach| {
                        debug_assert!(reach <= far, "{reach} past the segments' {far}");
                        // What boundary::gamma_within gives: no segment within reach, no Γ.
                        if segs.iter().all(|s| s.1 >= reach) {
                            Gamma::default()
                        } else {
                            at(l, reach)
                        }
                    })
                })
            });
            *out = [h, l, omega];
        });
    for (k, (&i, &[h, l, omega])) in owner.iter().zip(swept.iter()).enumerate() {
        if near.get(k).near_wall() {
            let i = i as usize;
            (p.h[i], p.l[i], p.omega[i]) = (h, l, omega);
        }
    }
}

thread_local! {
    /// The wall segments near the particle the views' sweeps are on, with their distances.
    static NEAR: std::cell::RefCell<Vec<([[f64; 2]; 2], f64)>> = const {
        std::cell::RefCell::new(Vec::new())
    };
}

/// What the support sweeps of every particle share.
struct Sweeps<'a> {
    grid: &'a CellGrid,
    kernel: &'a Kernel,
    dim: f64,
    base_d: f64,
    bounds: SupportBounds,
    sweeps: usize,
    /// The lanes (`step::lanes`), where the kernel is 2D Wendland C2 and the CPU has AVX2.
    lanes: Option<Avx2>,
}

/// The sweeps of particle `i` ([`adapt_support`]) from its (h, l, Ω) in `out`; `gamma0` is its
/// Γ at its current support and `gamma_at_l` integrates Γ at another (the variational walls).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn adapt_one<S: Shape>(
    ctx: &Sweeps,
    (x, y, vol, depth0): (&[f64], &[f64], &[f64], &[f64]),
    i: usize,
    view: Option<WallView<'_>>,
    gamma0: Option<Gamma>,
    mut gamma_at_l: Option<&mut dyn FnMut(f64) -> Gamma>,
    (h, l, omega): (&mut f64, &mut f64, &mut f64),
) {
    let Sweeps {
        grid,
        kernel,
        dim,
        base_d,
        bounds,
        sweeps,
        lanes,
    } = *ctx;
    let pow_d = |l: f64| if kernel.dim() == 1 { l } else { l * l };
    let (xi, yi) = (x[i], y[i]);
    SEEN.with_borrow_mut(|(real, ghosts)| {
        // The neighbours within `reach`, in the walk's order.
        let gather = |reach: f64, real: &mut Vec<Seen>, ghosts: &mut Vec<Seen>| {
            real.clear();
            ghosts.clear();
            let lim = reach * reach;
            grid.for_each_run_within(xi, yi, reach, |lo, hi| match view {
                // Open water, every neighbour wholly seen: its volume as it is (V·1 = V).
                None if let Some(ln) = lanes.filter(|_| !grid.wraps(xi, yi, lim.sqrt())) => {
                    ln.gather([xi, yi], (x, y, vol), (lo, hi), lim, real)
                }
                None => grid.scan(xi, yi, x, y, lo, hi, lim, |j, _, _, r2| {
                    real.push((r2, r2.sqrt(), vol[j]));
                }),
                Some(v) => grid.scan(xi, yi, x, y, lo, hi, lim, |j, dx, dy, r2| {
                    let seen = v.visibility([xi, yi], [xi - dx, yi - dy]);
                    if seen != 0.0 {
                        real.push((r2, r2.sqrt(), vol[j] * seen));
                    }
                }),
            });
            if let Some(v) = view {
                for mi in v.images() {
                    for_each_ghost(grid, v, mi, [xi, yi], reach, (x, y), |j, _, _, r2| {
                        ghosts.push((r2, r2.sqrt(), vol[j]));
                    });
                }
            }
            reach
        };
        // A support moves by a fraction of a per cent a step, so a list a little wider
        // than l serves every sweep; one that outgrows it is gathered again.
        let mut gathered = gather(*l * GATHER_MARGIN, real, ghosts);
        let mut gamma_now = gamma0;
        for sweep in 0..sweeps {
            let l0 = *l;
            if l0 > gathered {
                gathered = gather(l0 * GATHER_MARGIN, real, ghosts);
            }
            let f = kernel.factors_at(l0);
            let lim = l0 * l0;
            // The real neighbours, then the ghosts: two loops, not one over a chain, whose
            // per-item switch between its halves cost 9 % of the sweeps' instructions. The
            // real ones four at a time where the lanes apply (the same sums, bit for bit).
            let mut sd = (0.0, 0.0);
            let scalar: &[Seen] = match lanes {
                Some(ln) => {
                    ln.wendland_sums(real, f, lim, &mut sd);
                    &[]
                }
                None => real,
            };
            let (mut s, mut d) = sd;
            for list in [scalar, &ghosts[..]] {
                for &(r2, r, vj) in list {
                    if r2 < lim {
                        let (w, dw_r) = S::w_dw(f, r);
                        s += vj * w;
                        d += vj * (dim * w + r2 * dw_r);
                    }
                }
            }
            // h = s/γ near a wall: ∂h/∂l = −d/(l γ) − s γ_l/γ², with γ_l = −∂Γ/∂l.
            let (gamma, gamma_l) = match gamma_now {
                Some(g) => (g.at_support(l0).gamma(), -g.dl),
                None => (1.0, 0.0),
            };
            let hs = s / gamma;
            let dh_dl = -d / (l0 * gamma) - s * gamma_l / (gamma * gamma);
            let fl = hs * pow_d(l0) - base_d * depth0[i];
            let df = pow_d(l0) * (dh_dl + dim * hs / l0);
            // Newton where it is well posed; damped to ±25 % a step so a particle that
            // lost its neighbours grows its support gradually instead of jumping.
            let step = if df > 0.0 {
                -fl / df
            } else if fl < 0.0 {
                0.25 * l0
            } else {
                -0.2 * l0
            };
            let ln = (l0 + step)
                .clamp(0.8 * l0, 1.25 * l0)
                .clamp(bounds.min, bounds.max);
            *l = ln;
            if ln == l0 && (ln == bounds.min || ln == bounds.max) {
                // Held at a bound (a small particle among deep water, a lone one at a
                // front): the support is fixed there, so the height is the sum itself
                // and Ω = 1. The relation's h would disagree with the sum the forces
                // differentiate, and energy would not be conserved (a stirred beach
                // gained 9× its energy).
                *h = hs;
                *omega = 1.0;
            } else {
                *h = base_d * depth0[i] / pow_d(ln);
                // Ω → 0 for a lone particle (its h is scale free); bounded so forces
                // stay finite.
                *omega = (1.0 + l0 * dh_dl / (dim * hs)).clamp(OMEGA_MIN, 2.0);
            }
            // Γ at the new support for the next sweep (exact, not first order: carrying
            // it left the energy drifting 1.5e-3 in 1500 steps of a wave among islands).
            if let (Some(at), true) = (gamma_at_l.as_mut(), sweep + 1 < sweeps) {
                let g = at(ln);
                gamma_now = (g.value > 0.0).then_some(g);
            }
        }
    });
}

/// How much wider than the support the adapt sweeps' neighbour list is gathered.
const GATHER_MARGIN: f64 = 1.02;

/// For particle `i` with the kernel `k` at its support l: s = Σ_j V_j W(r_ij, l) over the
/// neighbours it sees and the mirror ghosts (E3), and d = Σ_j V_j (D W + r W') so that
/// ∂s/∂l = −d / l (W = f(r/l)/l^D). `vol` may be any volumes, not only the particles' own:
/// generation to a level applies this sum as a linear operator on trial volumes.
#[inline]
pub fn support_sums(
    grid: &CellGrid,
    k: &Kernel,
    view: Option<crate::step::boundary::WallView<'_>>,
    (x, y, vol): (&[f64], &[f64], &[f64]),
    i: usize,
) -> (f64, f64) {
    crate::kernel::with_shape!(k, S => support_sums_with::<S>(grid, k, view, (x, y, vol), i))
}

#[inline(always)]
fn support_sums_with<S: Shape>(
    grid: &CellGrid,
    k: &Kernel,
    view: Option<crate::step::boundary::WallView<'_>>,
    (x, y, vol): (&[f64], &[f64], &[f64]),
    i: usize,
) -> (f64, f64) {
    let l0 = k.support();
    let f = k.factors();
    let dim = k.dim() as f64;
    let (xi, yi) = (x[i], y[i]);
    let (mut s, mut d) = (0.0, 0.0);
    grid.for_each_run_within(xi, yi, l0, |lo, hi| {
        // Local sums: the closure's captures live in memory, these in registers.
        let (mut s_, mut d_) = (s, d);
        grid.scan(xi, yi, x, y, lo, hi, l0 * l0, |j, dx, dy, r2| {
            // Each neighbour weighted by how visible it is through the walls (1 in open water).
            let seen = view.map_or(1.0, |v| v.visibility([xi, yi], [xi - dx, yi - dy]));
            if seen == 0.0 {
                return;
            }
            let (w, dw_r) = S::w_dw(f, r2.sqrt());
            let vj = vol[j] * seen;
            s_ += vj * w;
            d_ += vj * (dim * w + r2 * dw_r);
        });
        (s, d) = (s_, d_);
    });
    if let Some(v) = view {
        for mi in v.images() {
            for_each_ghost(grid, v, mi, [xi, yi], l0, (x, y), |j, _, _, r2| {
                let (w, dw_r) = S::w_dw(f, r2.sqrt());
                s += vol[j] * w;
                d += vol[j] * (dim * w + r2 * dw_r);
            });
        }
    }
    (s, d)
}

/// Pressure gradient with adaptive supports, from the variational form
/// ∇h_i = ½ Σ_j V_j [∇W(r_ij, l_i)/Ω_i + ∇W(r_ij, l_j)/Ω_j], which reduces to E4's
/// Σ_j V_j ∇W_ij when every l_j = l and Ω = 1 and conserves momentum exactly. Mirror ghosts
/// join the sum as they join the height's.
pub fn gradient_adaptive(
    grid: &CellGrid,
    kernel: &Kernel,
    views: Option<&WallViews>,
    p: &Particles,
    grad: &mut [[f64; 2]],
) {
    let (x, y, vol, l, om) = (&p.x, &p.y, &p.vol, &p.l, &p.omega);
    grad.par_iter_mut().enumerate().for_each(|(i, g)| {
        let view = views.and_then(|v| v.get(i));
        let ki = kernel.with_support(l[i]);
        let inv_om_i = 1.0 / om[i];
        let (xi, yi) = (x[i], y[i]);
        let (mut gx, mut gy) = (0.0, 0.0);
        let wrap = grid.wraps(xi, yi, l[i]);
        grid.for_each_run(xi, yi, l[i], |lo, hi| {
            for j in lo..hi {
                let (dx, dy) = grid.image_if(wrap, xi - x[j], yi - y[j]);
                let r2 = dx * dx + dy * dy;
                let reach = finite_max(l[i], l[j]);
                if r2 >= reach * reach {
                    continue;
                }
                let seen = view.map_or(1.0, |v| v.visibility([xi, yi], [xi - dx, yi - dy]));
                if seen == 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let kj = kernel.with_support(l[j]);
                let f = 0.5
                    * vol[j]
                    * seen
                    * (ki.w_and_dw_over_r(r).1 * inv_om_i + kj.w_and_dw_over_r(r).1 / om[j]);
                gx += f * dx;
                gy += f * dy;
            }
        });
        if let Some(v) = view {
            for mi in v.images() {
                for_each_ghost(grid, v, mi, [xi, yi], l[i], (x, y), |j, dx, dy, r2| {
                    if r2 == 0.0 {
                        return;
                    }
                    let r = r2.sqrt();
                    let kj = kernel.with_support(l[j]);
                    let f = 0.5
                        * vol[j]
                        * (ki.w_and_dw_over_r(r).1 * inv_om_i + kj.w_and_dw_over_r(r).1 / om[j]);
                    gx += f * dx;
                    gy += f * dy;
                });
            }
        }
        *g = [gx, gy];
    });
}

/// The SPH estimate of the height at an arbitrary point, h(p) = Σ_j V_j W(p − p_j, l_j)
/// (m), each particle spreading its volume over its own support.
pub fn height_at(grid: &CellGrid, kernel: &Kernel, p: &Particles, at: [f64; 2]) -> f64 {
    let mut h = 0.0;
    grid.for_each_neighbour(at[0], at[1], 0.0, p, |j, _, _, r2| {
        h += p.vol[j] * kernel.with_support(p.l[j]).w(r2.sqrt());
    });
    h
}
