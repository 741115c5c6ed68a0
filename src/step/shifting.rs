//! Particle shifting (after Lind et al. 2012): a small position correction, each step, that
//! moves particles down the gradient of their kernel partition sum C_i = Σ_j A_j W_ij, from
//! crowded to sparse places. The difference pressure form has no repulsion between particles,
//! so without it particles can cluster; next to walls they random-walk into the
//! non-penetration layer. Shifting is applied only where the neighbourhood is complete
//! (C_i ≥ 0.95, counting mirror ghosts behind walls), never at free surfaces, where ∇C is the
//! surface itself and shifting would spread the water.

use crate::kernel::Kernel;
use crate::step::boundary::{WallViews, for_each_ghost};
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use rayon::prelude::*;

/// How strongly particles are shifted, and where walls restrict it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shift {
    /// The shifting coefficient D (dimensionless).
    pub coefficient: f64,
    /// Within this distance of a wall (m) a shift keeps only its component along the wall.
    pub clearance: f64,
}

/// δr_i = −D l_i² ∇C_i for particles with a complete neighbourhood, capped at 0.05 l_i.
///
/// Within `clearance` (m) of a wall a shift keeps only its component along the wall: where
/// the wall is not mirrored completely (a jagged coast, the tip of an island) C is low towards
/// it, and shifting would press the particle into the non-penetration layer every step,
/// where it would rattle for ever (at the Faroes, relaxation never settled).
pub fn compute(
    grid: &CellGrid,
    kernel: &Kernel,
    views: Option<&WallViews>,
    shift: Shift,
    p: &Particles,
    out: &mut Vec<[f64; 2]>,
) {
    let Shift {
        coefficient,
        clearance,
    } = shift;
    let (x, y, vol, h, l) = (&p.x, &p.y, &p.vol, &p.h, &p.l);
    out.resize(p.len(), [0.0; 2]);
    out.par_iter_mut().enumerate().for_each(|(i, s)| {
        let k = kernel.with_support(l[i]);
        let (xi, yi) = (x[i], y[i]);
        let view = views.and_then(|v| v.get(i));
        let (mut c, mut gx, mut gy) = (0.0, 0.0, 0.0);
        let mut add = |j: usize, dx: f64, dy: f64, r2: f64, seen: f64| {
            let (w, dw) = k.w_and_dw_over_r(r2.sqrt());
            let a = seen * vol[j] / h[j];
            c += a * w;
            gx += a * dw * dx;
            gy += a * dw * dy;
        };
        grid.for_each_run_within(xi, yi, l[i], |lo, hi| {
            grid.scan(xi, yi, x, y, lo, hi, l[i] * l[i], |j, dx, dy, r2| {
                let seen = view.map_or(1.0, |v| v.visibility([xi, yi], [xi - dx, yi - dy]));
                if seen > 0.0 {
                    add(j, dx, dy, r2, seen);
                }
            });
        });
        if let Some(v) = view {
            for m in v.images() {
                for_each_ghost(grid, v, m, [xi, yi], l[i], (x, y), |j, dx, dy, r2| {
                    add(j, dx, dy, r2, 1.0)
                });
            }
        }
        *s = if c >= 0.95 {
            let (mut sx, mut sy) = (
                -coefficient * l[i] * l[i] * gx,
                -coefficient * l[i] * l[i] * gy,
            );
            if let Some(v) = view {
                [sx, sy] = v.slide([xi, yi], [sx, sy], clearance);
            }
            let len = sx.hypot(sy);
            let cap = 0.05 * l[i];
            if len > cap {
                sx *= cap / len;
                sy *= cap / len;
            }
            [sx, sy]
        } else {
            [0.0, 0.0]
        };
    });
}

/// Moves the particles by the shifts.
pub fn apply(p: &mut Particles, shift: &[[f64; 2]]) {
    p.x.par_iter_mut()
        .zip(p.y.par_iter_mut())
        .zip(shift.par_iter())
        .for_each(|((x, y), s)| {
            *x += s[0];
            *y += s[1];
        });
}
