//! Force pass: the acceleration of each particle (m/s²) from pressure (E4), the bed slope
//! (E4b) and viscosity (E5). Only the terms the scene needs are evaluated.

use crate::geometry::finite_min;
use crate::kernel::{Kernel, Shape};
use crate::step::boundary::{WallView, WallViews, for_each_ghost};
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use crate::world::terrain::Terrain;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// a_i = −g ∇h_i (E4), with ∇h from the height pass, minus g ∇b(p_i) when `slope` (E4b).
pub fn pressure_and_slope(
    g: f64,
    grad_h: &[[f64; 2]],
    terrain: Option<&Terrain>,
    p: &mut Particles,
) {
    let (x, y) = (&p.x, &p.y);
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            let [mut gx, mut gy] = grad_h[i];
            if let Some(t) = terrain {
                let [bx, by] = t.gradient(x[i], y[i]);
                gx += bx;
                gy += by;
            }
            *ax = -g * gx;
            *ay = -g * gy;
        });
}

/// The bore sensor s_i ∈ [0, 1] of the numerical viscosity: s_i = min(1, max(0, −∇·u_i)
/// l_i / √(g h_i)), the compression rate over the rate a wave crosses the support. It is
/// about 0.3 in a bore a support wide and 0 in still water and in expansions, so bores get
/// the damping they need while still water and rarefactions get none. ∇·u_i is the
/// difference-form SPH divergence Σ_j A_j (u_j − u_i)·∇W_ij over the neighbours i sees and
/// the mirror ghosts, whose velocity is their source's reflected across the wall (a ghost of
/// water moving into a wall moves out of it: the wall compresses).
pub fn bore_sensor(
    grid: &CellGrid,
    kernel: &Kernel,
    g: f64,
    views: Option<&WallViews>,
    p: &Particles,
    out: &mut Vec<f64>,
) {
    crate::kernel::with_shape!(kernel, S => bore_sensor_with::<S>(grid, kernel, g, views, p, out))
}

fn bore_sensor_with<S: Shape>(
    grid: &CellGrid,
    kernel: &Kernel,
    g: f64,
    views: Option<&WallViews>,
    p: &Particles,
    out: &mut Vec<f64>,
) {
    let (x, y, u, v, h, vol, l) = (&p.x, &p.y, &p.u, &p.v, &p.h, &p.vol, &p.l);
    out.resize(p.len(), 0.0);
    out.par_iter_mut().enumerate().for_each(|(i, s)| {
        let view = views.and_then(|v| v.get(i));
        let k = kernel.factors_at(l[i]);
        let (xi, yi, ui, vi) = (x[i], y[i], u[i], v[i]);
        let mut div = 0.0;
        grid.for_each_run_within(xi, yi, l[i], |lo, hi| {
            let mut d = div;
            grid.scan(xi, yi, x, y, lo, hi, l[i] * l[i], |j, dx, dy, r2| {
                let seen = view.map_or(1.0, |w| w.visibility([xi, yi], [xi - dx, yi - dy]));
                let dw = seen * S::dw(k, r2.sqrt());
                d += vol[j] / h[j] * dw * ((u[j] - ui) * dx + (v[j] - vi) * dy);
            });
            div = d;
        });
        if let Some(w) = view {
            for m in w.images() {
                let at = [xi, yi];
                for_each_ghost(grid, w, m, at, l[i], (x, y), |j, dx, dy, r2| {
                    let (ug, vg) = m.reflect(u[j], v[j]);
                    let dw = S::dw(k, r2.sqrt());
                    div += vol[j] / h[j] * dw * ((ug - ui) * dx + (vg - vi) * dy);
                });
            }
        }
        let c = (g * h[i]).sqrt().max(1e-12);
        *s = (-div * l[i] / c).clamp(0.0, 1.0);
    });
}

/// The coefficients of the viscous term (E5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viscosity {
    /// Kinematic viscosity μ (m²/s).
    pub mu: f64,
    /// Numerical viscosity α (dimensionless): μ_ij = α l̄_ij √(g h̄_ij) on top of μ.
    pub alpha: f64,
    /// Riemann dissipation β (dimensionless): a pair approaching at w_ij = (u_i − u_j)·(x_i −
    /// x_j)/r < 0 adds ν_ij = β l̄_ij (c̄_ij − w_ij), c̄_ij = √(g h̄_ij). That is the
    /// dissipation of a Rusanov (local Lax–Friedrichs) flux between the two particles, whose
    /// largest signal speed is c̄ + |w| (Monaghan 1997's signal velocity; the Riemann-based
    /// dissipation of Ata & Soulaïmani 2005 and of PySPH's SWE scheme). Symmetric in i and j,
    /// so momentum stays exact; it acts only under compression, so expansions, still water
    /// and the lake at rest get none.
    pub beta: f64,
    /// Shock viscosity q (dimensionless): an approaching pair adds ν_ij = min(q l̄_ij |w_ij|,
    /// [`SHOCK_CAP`] l̄_ij c̄_ij), the
    /// quadratic artificial viscosity of von Neumann & Richtmyer (1950), Monaghan's β term.
    /// Rusanov's c̄ part (`beta`) damps every compression, smooth waves too (a 5 % hump in
    /// a periodic channel loses 41 % of its energy in three crossings at β = 0.25); this one
    /// is of second order in the velocity jump, so smooth waves keep theirs (5.7 % at q = 1,
    /// against 6.3 % with the bore sensor) and bores get the damping they need.
    pub q: f64,
    /// Gravity (m/s²), for the wave speed in α's term.
    pub g: f64,
}

/// The largest shock viscosity of a pair, in units of l̄ c̄: the viscous step limit
/// 0.125 l²/ν then stays above the CFL limit C l / c at the default C = 0.25 (0.125 / 0.25 =
/// 0.5). Uncapped, the one most violent pair set the step of the whole run: the shipped
/// `channel` took 3721 steps against the bore sensor's 2029, capped 723; Stoker's errors are
/// the same or smaller (20:1 at Δx = 1.25 m: 0.168 against 0.170 %).
pub const SHOCK_CAP: f64 = 0.5;

/// Adds the viscous acceleration (E5), with the Laplacian in Brookshaw's form,
/// ∇²u_i ≈ Σ_j A_ij (u_j − u_i) · (−2 W'(r)/r), symmetrised with A_ij = 2V_j/(h_i + h_j)
/// so that the pair forces cancel (Σ_i V_i f_i = 0) and momentum is conserved.
/// `mu` is the kinematic viscosity (m²/s). `alpha` adds a numerical viscosity
/// μ_ij = α l̄_ij √(g h̄_ij) that scales with the resolution and the wave speed; it damps the
/// particle-scale modes that the difference pressure form has no repulsion against. With a
/// bore sensor ([`bore_sensor`]) and coefficient `bore`, approaching pairs
/// ((u_i − u_j)·(x_i − x_j) < 0, a condition symmetric in i and j) add
/// `bore` · max(s_i, s_j) to α (after Monaghan's artificial viscosity, switched on by
/// compression as Morris & Monaghan 1997 do): bores lose their post-shock oscillations, and
/// the rest of the flow keeps the small background α.
/// With adaptive supports the pair uses the mean support (l_i + l_j)/2, which keeps it
/// symmetric.
///
/// No viscous stress acts through a wall: pairs that a wall near i separates are skipped.
pub fn viscosity(
    grid: &CellGrid,
    kernel: &Kernel,
    c: Viscosity,
    bore: Option<(f64, &[f64])>,
    views: Option<&WallViews>,
    largest: Option<&AtomicU64>,
    p: &mut Particles,
) {
    let pairs = ViscousPairs {
        c,
        bore,
        kernel: *kernel,
        largest,
    };
    crate::kernel::with_shape!(kernel, S => viscosity_with::<S>(grid, &pairs, views, p))
}

fn viscosity_with<S: Shape>(
    grid: &CellGrid,
    pairs: &ViscousPairs,
    views: Option<&WallViews>,
    p: &mut Particles,
) {
    let flow = Flow {
        u: &p.u,
        v: &p.v,
        h: &p.h,
        vol: &p.vol,
        l: &p.l,
    };
    let (x, y) = (&p.x, &p.y);
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            let view = views.and_then(|v| v.get(i));
            let (mut sx, mut sy) = (0.0, 0.0);
            let wrap = grid.wraps(x[i], y[i], flow.l[i]);
            grid.for_each_run(x[i], y[i], flow.l[i], |lo, hi| {
                // Local sums: the closure's captures live in memory, these in registers.
                let (mut ax_, mut ay_) = (sx, sy);
                for j in lo..hi {
                    let (dx, dy) = grid.image_if(wrap, x[i] - x[j], y[i] - y[j]);
                    let r2 = dx * dx + dy * dy;
                    if j == i || !pairs.reaches(&flow, i, j, r2) {
                        continue;
                    }
                    let at = [x[i], y[i]];
                    if let Some([ex, ey]) =
                        pairs.pull::<S>(&flow, view, (i, j), at, [dx, dy], r2.sqrt())
                    {
                        ax_ += ex;
                        ay_ += ey;
                    }
                }
                (sx, sy) = (ax_, ay_);
            });
            *ax += sx;
            *ay += sy;
        });
}

/// The particle fields a pair term reads (borrowed apart from the accelerations it writes).
#[derive(Clone, Copy)]
pub struct Flow<'a> {
    /// Velocity (m/s).
    pub u: &'a [f64],
    /// Velocity (m/s).
    pub v: &'a [f64],
    /// Height (m).
    pub h: &'a [f64],
    /// Volume (m³).
    pub vol: &'a [f64],
    /// Support (m).
    pub l: &'a [f64],
}

/// E5's pair term, shared by [`viscosity`] and the balanced force pass that carries it.
#[derive(Clone, Copy)]
pub struct ViscousPairs<'a> {
    /// The coefficients.
    pub c: Viscosity,
    /// The bore coefficient and sensor, if on.
    pub bore: Option<(f64, &'a [f64])>,
    /// The scene's kernel (the pair uses it at the mean support).
    pub kernel: Kernel,
    /// Where to keep the largest (capped) shock viscosity of any pair (m²/s, as f64 bits), for
    /// the step's viscous bound: `2 q l |u|_max` bounds it too, but at a dry front, where |u|
    /// is large and the jumps small, that took 3.6× the `riemann` mode's wall time (Ritter
    /// 1D at Δx = 0.00625 m).
    pub largest: Option<&'a AtomicU64>,
}

impl ViscousPairs<'_> {
    /// True if j is within the pair's mean support (l_i + l_j)/2 of i.
    #[inline(always)]
    pub fn reaches(&self, f: &Flow, i: usize, j: usize, r2: f64) -> bool {
        let lij = 0.5 * (f.l[i] + f.l[j]);
        r2 < lij * lij
    }

    /// The viscous acceleration F (u_j − u_i) that j at offset p_i − p_j = `d` (distance `r`,
    /// within reach) gives i at `at`, weighted by how visible j is through i's `view`; None
    /// where a wall hides j.
    #[inline(always)]
    pub fn pull<S: Shape>(
        &self,
        f: &Flow,
        view: Option<WallView<'_>>,
        (i, j): (usize, usize),
        at: [f64; 2],
        [dx, dy]: [f64; 2],
        r: f64,
    ) -> Option<[f64; 2]> {
        let seen = view.map_or(1.0, |w| w.visibility(at, [at[0] - dx, at[1] - dy]));
        self.pull_seen::<S>(f, seen, (i, j), [dx, dy], r)
    }

    /// [`ViscousPairs::pull`] with j's visibility σ_ij through i's view given (1 without a
    /// view), for a walk that has it already.
    #[inline(always)]
    pub fn pull_seen<S: Shape>(
        &self,
        f: &Flow,
        seen: f64,
        (i, j): (usize, usize),
        [dx, dy]: [f64; 2],
        r: f64,
    ) -> Option<[f64; 2]> {
        if seen == 0.0 {
            return None;
        }
        let (nu, dw) = self.nu_dw::<S>(f, i, j, dx, dy, r);
        let k = -2.0 * nu * seen * dw * 2.0 * f.vol[j] / (f.h[i] + f.h[j]);
        Some([k * (f.u[j] - f.u[i]), k * (f.v[j] - f.v[i])])
    }

    /// Both particles' viscous accelerations from one evaluation of the pair: F_ij (u_j − u_i)
    /// for i and F_ji (u_i − u_j) for j, F_ij V_i / σ_ij = F_ji V_j / σ_ji, where σ_ij = `seen[0]`
    /// is how visible j is through i's view and σ_ji = `seen[1]` the converse (1 without a
    /// view). Each is the [`ViscousPairs::pull`] that particle would take, the same bits, or
    /// zero where it sees nothing.
    #[inline(always)]
    pub fn pair<S: Shape>(
        &self,
        f: &Flow,
        (i, j): (usize, usize),
        [dx, dy]: [f64; 2],
        r: f64,
        [si, sj]: [f64; 2],
    ) -> [[f64; 2]; 2] {
        let (nu, dw) = self.nu_dw::<S>(f, i, j, dx, dy, r);
        let hs = f.h[i] + f.h[j];
        let ki = -2.0 * nu * si * dw * 2.0 * f.vol[j] / hs;
        let kj = -2.0 * nu * sj * dw * 2.0 * f.vol[i] / hs;
        let (du, dv) = (f.u[j] - f.u[i], f.v[j] - f.v[i]);
        [[ki * du, ki * dv], [kj * -du, kj * -dv]]
    }

    /// The pair's viscosity ν_ij (m²/s) and the kernel's W'(r)/r at the mean support: the
    /// parts of the factor F = −4 ν_ij σ_ij (W'/r) V_j / (h_i + h_j) (a_i += F (u_j − u_i))
    /// that are symmetric in i and j.
    #[inline(always)]
    fn nu_dw<S: Shape>(
        &self,
        f: &Flow,
        i: usize,
        j: usize,
        dx: f64,
        dy: f64,
        r: f64,
    ) -> (f64, f64) {
        let Viscosity {
            mu,
            alpha,
            beta,
            q,
            g,
        } = self.c;
        let (u, v, h, l) = (f.u, f.v, f.h, f.l);
        let lij = 0.5 * (l[i] + l[j]);
        let k = S::factors(&self.kernel, lij);
        let mut a = alpha;
        if let Some((coefficient, s)) = self.bore
            && (u[i] - u[j]) * dx + (v[i] - v[j]) * dy < 0.0
        {
            a += coefficient * s[i].max(s[j]);
        }
        let c = (0.5 * g * (h[i] + h[j])).sqrt();
        let mut nu = mu + a * lij * c;
        if (beta > 0.0 || q > 0.0) && r > 0.0 {
            let w = ((u[i] - u[j]) * dx + (v[i] - v[j]) * dy) / r;
            if w < 0.0 {
                // Capped at SHOCK_CAP l̄ c̄, so no single violent pair (water thrown at a wall,
                // down a steep bed) can pull the viscous step limit below the CFL one.
                let shock = finite_min(q * lij * (-w), SHOCK_CAP * lij * c);
                nu += beta * lij * (c - w) + shock;
                // Non-negative f64s order as their bits; the max is the same in any order.
                if let Some(m) = self.largest
                    && shock > f64::from_bits(m.load(Ordering::Relaxed))
                {
                    m.fetch_max(shock.to_bits(), Ordering::Relaxed);
                }
            }
        }
        (nu, S::dw(k, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    /// A hexagonal patch of water 1 m deep, Δx = 0.05 m, with the velocity `u(x, y)`, and its
    /// grid; every particle's support and height set.
    fn patch(u: impl Fn(f64, f64) -> [f64; 2]) -> (CellGrid, Kernel, Particles) {
        let dx = 0.05;
        let kernel = Kernel::new(KernelKind::Wendland, 1.3 * dx);
        let mut p = Particles::default();
        let a = dx * (2.0 / 3f64.sqrt()).sqrt();
        let row = 0.5 * 3f64.sqrt() * a;
        for j in 0..24 {
            for i in 0..24 {
                let at = [a * (i as f64 + 0.5 * (j % 2) as f64), row * j as f64];
                // Depths vary, so the pairs' wave speeds and weights differ.
                let d = 1.0 + 0.2 * (3.0 * at[0]).sin() * (2.0 * at[1]).cos();
                p.push(at, u(at[0], at[1]), d * dx * dx, d);
            }
        }
        p.l.iter_mut().for_each(|l| *l = kernel.support());
        let mut grid = CellGrid::new(kernel.support(), [None, None]);
        grid.rebuild(&mut p);
        (grid, kernel, p)
    }

    /// Converging with a shear, so pairs approach and slide.
    fn converging(x: f64, y: f64) -> [f64; 2] {
        [-0.5 * x + 0.2 * y, -0.3 * y + 0.1 * (9.0 * x).sin()]
    }

    /// Σ V a (x and y), Σ V |a| and the power Σ V u·a of `p`'s accelerations.
    fn budget(p: &Particles) -> (f64, f64, f64, f64) {
        let (mut mx, mut my, mut scale, mut power) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..p.len() {
            mx += p.vol[i] * p.ax[i];
            my += p.vol[i] * p.ay[i];
            scale += p.vol[i] * p.ax[i].hypot(p.ay[i]);
            power += p.vol[i] * (p.u[i] * p.ax[i] + p.v[i] * p.ay[i]);
        }
        (mx, my, scale, power)
    }

    /// Only the Riemann dissipation β and the shock viscosity q.
    fn only(beta: f64, q: f64) -> Viscosity {
        Viscosity {
            mu: 0.0,
            alpha: 0.0,
            beta,
            q,
            g: 9.81,
        }
    }

    /// Zeroes `p`'s accelerations, adds those of `c`, and returns the largest shock viscosity
    /// of a pair the walk recorded.
    fn accelerate(grid: &CellGrid, kernel: &Kernel, c: Viscosity, p: &mut Particles) -> f64 {
        p.ax.iter_mut().for_each(|a| *a = 0.0);
        p.ay.iter_mut().for_each(|a| *a = 0.0);
        let largest = AtomicU64::new(0);
        viscosity(grid, kernel, c, None, None, Some(&largest), p);
        f64::from_bits(largest.load(Ordering::Relaxed))
    }

    /// The Riemann dissipation conserves momentum to rounding (the pair terms are
    /// antisymmetric), removes kinetic energy (dE/dt = −½ Σ V_i F_ij |u_i − u_j|² ≤ 0, so
    /// Σ V_i u_i·a_i < 0 where particles approach), and gives an expansion nothing at all.
    #[test]
    fn riemann_dissipation_conserves_momentum_and_dissipates() {
        let (grid, kernel, mut p) = patch(converging);
        accelerate(&grid, &kernel, only(0.25, 0.0), &mut p);
        let (mx, my, scale, power) = budget(&p);
        assert!(scale > 0.0);
        assert!(mx.hypot(my) < 1e-12 * scale, "{mx} {my} of {scale}");
        assert!(power < -1e-3 * scale, "{power} of {scale}");
        // The same with β = 0 is exactly nothing (μ = α = 0): the term is all β's.
        let mut q = p.clone();
        viscosity(&grid, &kernel, only(0.0, 0.0), None, None, None, &mut q);
        assert_eq!(q.ax, p.ax);

        // A uniform expansion: every pair separates, so no pair is damped.
        let (grid, kernel, mut e) = patch(|x, y| [0.4 * x, 0.4 * y]);
        accelerate(&grid, &kernel, only(0.25, 0.0), &mut e);
        assert!(e.ax.iter().chain(&e.ay).all(|&a| a == 0.0));
    }
    /// Zeroes `p`'s accelerations, adds the shock viscosity q's, and returns the largest pair
    /// value the walk recorded.
    fn shocked(grid: &CellGrid, kernel: &Kernel, q: f64, p: &mut Particles) -> f64 {
        accelerate(grid, kernel, only(0.0, q), p)
    }

    /// The largest ν_ij = min(q l̄ |w|, SHOCK_CAP l̄ c̄) of any approaching pair within reach,
    /// by brute force over every pair.
    fn largest_by_brute_force(grid: &CellGrid, p: &Particles, q: f64) -> f64 {
        let mut largest = 0.0f64;
        for i in 0..p.len() {
            for j in 0..p.len() {
                let (dx, dy) = grid.min_image(p.x[i] - p.x[j], p.y[i] - p.y[j]);
                let (r, lij) = ((dx * dx + dy * dy).sqrt(), 0.5 * (p.l[i] + p.l[j]));
                if i == j || r >= lij {
                    continue;
                }
                let w = ((p.u[i] - p.u[j]) * dx + (p.v[i] - p.v[j]) * dy) / r;
                let c = (0.5 * 9.81 * (p.h[i] + p.h[j])).sqrt();
                if w < 0.0 {
                    largest = largest.max((q * lij * (-w)).min(SHOCK_CAP * lij * c));
                }
            }
        }
        largest
    }

    /// The shock viscosity conserves momentum to rounding, removes kinetic energy, gives an
    /// expansion nothing, records exactly the largest capped pair value (the step bound's
    /// input), and is capped: at q = 10¹² and 10¹⁵ every approaching pair sits at
    /// SHOCK_CAP l̄ c̄, so the accelerations are the same bits.
    #[test]
    fn shock_viscosity_conserves_momentum_dissipates_and_is_capped() {
        let (grid, kernel, mut p) = patch(converging);
        let largest = shocked(&grid, &kernel, 1.0, &mut p);
        let (mx, my, scale, power) = budget(&p);
        assert!(scale > 0.0);
        assert!(mx.hypot(my) < 1e-12 * scale, "{mx} {my} of {scale}");
        assert!(power < 0.0, "{power}");
        assert_eq!(largest, largest_by_brute_force(&grid, &p, 1.0));
        // q = 1 is below the cap here (|w| ≤ 0.05 m/s against 0.5 c̄ ≈ 1.6 m/s).
        assert!(largest < 0.1 * SHOCK_CAP * kernel.support() * 9.81f64.sqrt());

        let capped = shocked(&grid, &kernel, 1e12, &mut p);
        let (ax, ay) = (p.ax.clone(), p.ay.clone());
        assert_eq!(capped, shocked(&grid, &kernel, 1e15, &mut p));
        assert_eq!((ax, ay), (p.ax.clone(), p.ay.clone()));
        assert_eq!(capped, largest_by_brute_force(&grid, &p, 1e12));
        // The cap is what binds: the deepest pair's 0.5 l c̄, 0.5 · 0.065 · √(9.81 · 1.2) at most.
        assert!(capped <= SHOCK_CAP * kernel.support() * (9.81f64 * 1.2).sqrt() + 1e-12);

        let (grid, kernel, mut e) = patch(|x, y| [0.4 * x, 0.4 * y]);
        assert_eq!(shocked(&grid, &kernel, 1.0, &mut e), 0.0);
        assert!(e.ax.iter().chain(&e.ay).all(|&a| a == 0.0));
    }
}
