//! Height pass: the fluid height h_i = Σ_j V_j W_ij (E3) and, in the same sweep over the
//! neighbours, the raw height gradient ∇h_i = Σ_j V_j ∇W_ij that the pressure term E4 needs.
//! Fusing the two halves the neighbour traffic of the plain model.

use crate::kernel::Kernel;
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use rayon::prelude::*;

/// Computes `p.h` (m) by E3 and stores ∇h (dimensionless) in `grad`.
pub fn height_and_gradient(
    grid: &CellGrid,
    kernel: &Kernel,
    p: &mut Particles,
    grad: &mut [[f64; 2]],
) {
    let (x, y, vol) = (&p.x, &p.y, &p.vol);
    p.h.par_iter_mut()
        .zip(grad.par_iter_mut())
        .enumerate()
        .for_each(|(i, (h, g))| {
            let (mut hs, mut gx, mut gy) = (0.0, 0.0, 0.0);
            grid.for_each_neighbour(x[i], y[i], x, y, |j, dx, dy, r2| {
                let r = r2.sqrt();
                hs += vol[j] * kernel.w(r);
                let f = vol[j] * kernel.dw_over_r(r);
                gx += f * dx;
                gy += f * dy;
            });
            *h = hs;
            *g = [gx, gy];
        });
}

/// The plain SPH estimate of the height at an arbitrary point, h(p) = Σ_j V_j W(p − p_j) (m).
pub fn height_at(grid: &CellGrid, kernel: &Kernel, p: &Particles, at: [f64; 2]) -> f64 {
    let mut h = 0.0;
    grid.for_each_neighbour(at[0], at[1], &p.x, &p.y, |j, _, _, r2| {
        h += p.vol[j] * kernel.w(r2.sqrt());
    });
    h
}
