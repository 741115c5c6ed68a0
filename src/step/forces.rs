//! Force pass: the acceleration of each particle (m/s²) from pressure (E4), the bed slope
//! (E4b) and viscosity (E5). Only the terms the scene needs are evaluated.

use crate::kernel::Kernel;
use crate::step::boundary::{WallViews, for_each_ghost};
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use crate::world::terrain::Terrain;
use rayon::prelude::*;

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
    let (x, y, u, v, h, vol, l) = (&p.x, &p.y, &p.u, &p.v, &p.h, &p.vol, &p.l);
    out.resize(p.len(), 0.0);
    out.par_iter_mut().enumerate().for_each(|(i, s)| {
        let view = views.and_then(|v| v.get(i));
        let k = kernel.with_support(l[i]);
        let mut div = 0.0;
        grid.for_each_run(x[i], y[i], l[i], |lo, hi| {
            grid.scan(x[i], y[i], x, y, lo, hi, l[i] * l[i], |j, dx, dy, r2| {
                let seen = view.map_or(1.0, |w| w.visibility([x[i], y[i]], [x[i] - dx, y[i] - dy]));
                let dw = seen * k.dw_over_r(r2.sqrt());
                div += vol[j] / h[j] * dw * ((u[j] - u[i]) * dx + (v[j] - v[i]) * dy);
            });
        });
        if let Some(w) = view {
            for m in w.images() {
                let at = [x[i], y[i]];
                for_each_ghost(grid, w, m, at, l[i], (x, y), |j, dx, dy, r2| {
                    let (ug, vg) = m.reflect(u[j], v[j]);
                    let dw = k.dw_over_r(r2.sqrt());
                    div += vol[j] / h[j] * dw * ((ug - u[i]) * dx + (vg - v[i]) * dy);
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
    /// Gravity (m/s²), for the wave speed in α's term.
    pub g: f64,
}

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
    p: &mut Particles,
) {
    let Viscosity { mu, alpha, g } = c;
    let (x, y, u, v, h, vol, l) = (&p.x, &p.y, &p.u, &p.v, &p.h, &p.vol, &p.l);
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            let view = views.and_then(|v| v.get(i));
            let (mut sx, mut sy) = (0.0, 0.0);
            grid.for_each_run(x[i], y[i], l[i], |lo, hi| {
                for j in lo..hi {
                    let (dx, dy) = grid.min_image(x[i] - x[j], y[i] - y[j]);
                    let r2 = dx * dx + dy * dy;
                    let lij = 0.5 * (l[i] + l[j]);
                    if j == i || r2 >= lij * lij {
                        continue;
                    }
                    let seen =
                        view.map_or(1.0, |w| w.visibility([x[i], y[i]], [x[i] - dx, y[i] - dy]));
                    if seen == 0.0 {
                        continue;
                    }
                    let k = kernel.with_support(lij);
                    let mut a = alpha;
                    if let Some((coefficient, s)) = bore
                        && (u[i] - u[j]) * dx + (v[i] - v[j]) * dy < 0.0
                    {
                        a += coefficient * s[i].max(s[j]);
                    }
                    let nu = mu + a * lij * (0.5 * g * (h[i] + h[j])).sqrt();
                    let f =
                        -2.0 * nu * seen * k.dw_over_r(r2.sqrt()) * 2.0 * vol[j] / (h[i] + h[j]);
                    sx += f * (u[j] - u[i]);
                    sy += f * (v[j] - v[i]);
                }
            });
            *ax += sx;
            *ay += sy;
        });
}
