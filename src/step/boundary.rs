//! The wall handler (design.md §4): per particle near a wall, the distance d and the normal n
//! (into the fluid) from parry, then
//! - B1, height compensation: h_i ← h_i / (1 − Γ(d)), Γ the kernel mass behind a straight
//!   wall at distance d, since the region behind the wall is treated as fluid at the
//!   particle's own height;
//! - B2, the boundary term of the divergence theorem for the non-difference pressure form:
//!   a_i += g h_i Λ(d) n with Λ(d) = ∫ W dS along the wall, which cancels E4's push into the
//!   wall for constant h. The difference form needs no such term: it is zero for a flat
//!   surface whatever the neighbourhood;
//! - non-penetration: a particle whose step crossed a wall is stopped short of it along its
//!   own path (so it cannot be pushed through a second wall at an acute corner), one closer
//!   than d_min is pushed out to d_min, and either loses its velocity into the wall (free
//!   slip).
//!
//! Γ and Λ are tabulated once, in units of the support l, so one table serves every
//! particle's own support.

use crate::kernel::Kernel;
use crate::world::particles::Particles;
use crate::world::walls::Walls;
use rayon::prelude::*;

const TABLE: usize = 256;

/// Γ(d) and l·Λ(d) for a straight wall, at d/l = k/(TABLE − 1).
#[derive(Debug, Clone)]
pub struct WallTables {
    gamma: Vec<f64>,
    lambda: Vec<f64>,
}

impl WallTables {
    /// Integrates the kernel once: l·Λ(q) = 2 ∫₀^√(1−q²) W(√(q² + s²)) ds and
    /// Γ(q) = ∫_q^1 l·Λ(x) dx, with the kernel scaled to support 1.
    pub fn new(kernel: &Kernel) -> Self {
        let k = kernel.with_support(1.0);
        let lam = |q: f64| {
            let smax = (1.0 - q * q).max(0.0).sqrt();
            let n = 400;
            let ds = smax / n as f64;
            2.0 * (0..n)
                .map(|i| k.w((q * q + ((i as f64 + 0.5) * ds).powi(2)).sqrt()))
                .sum::<f64>()
                * ds
        };
        let lambda: Vec<f64> = (0..TABLE)
            .map(|i| lam(i as f64 / (TABLE - 1) as f64))
            .collect();
        let mut gamma = vec![0.0; TABLE];
        // Γ by Simpson-like trapezoids on a fine grid between table points.
        for i in (0..TABLE - 1).rev() {
            let (a, b) = (
                i as f64 / (TABLE - 1) as f64,
                (i + 1) as f64 / (TABLE - 1) as f64,
            );
            let m = 16;
            let h = (b - a) / m as f64;
            let seg: f64 = (0..m).map(|j| lam(a + (j as f64 + 0.5) * h)).sum::<f64>() * h;
            gamma[i] = gamma[i + 1] + seg;
        }
        WallTables { gamma, lambda }
    }

    fn lookup(t: &[f64], q: f64) -> f64 {
        let x = q.clamp(0.0, 1.0) * (TABLE - 1) as f64;
        let i = (x as usize).min(TABLE - 2);
        let f = x - i as f64;
        t[i] * (1.0 - f) + t[i + 1] * f
    }

    /// Kernel mass behind a straight wall at distance `d` for support `l`.
    pub fn gamma(&self, d: f64, l: f64) -> f64 {
        Self::lookup(&self.gamma, d / l)
    }

    /// Λ(d) = ∫ W dS along a straight wall at distance `d` for support `l` (1/m).
    pub fn lambda(&self, d: f64, l: f64) -> f64 {
        Self::lookup(&self.lambda, d / l) / l
    }
}

/// Stops particles at walls (see the module docs); `old` holds the positions before the
/// drift. Returns the number of particles corrected.
pub fn enforce(walls: &Walls, d_min: f64, old: &[[f64; 2]], p: &mut Particles) -> usize {
    let Particles { x, y, u, v, .. } = p;
    x.par_iter_mut()
        .zip(y.par_iter_mut())
        .zip(u.par_iter_mut().zip(v.par_iter_mut()))
        .zip(old.par_iter())
        .map(|(((x, y), (u, v)), &o)| {
            let new = [*x, *y];
            let disp = (new[0] - o[0]).hypot(new[1] - o[1]);
            let Some(hit) = walls.nearest(new, disp + d_min) else {
                return 0;
            };
            let slip = |u: &mut f64, v: &mut f64, n: [f64; 2]| {
                let vn = *u * n[0] + *v * n[1];
                if vn < 0.0 {
                    *u -= vn * n[0];
                    *v -= vn * n[1];
                }
            };
            let mut moved = 0;
            if disp > 0.0
                && let Some((t, n)) = walls.crossing(o, new)
            {
                let back = (d_min / disp).min(t);
                let s = t - back;
                *x = o[0] + s * (new[0] - o[0]);
                *y = o[1] + s * (new[1] - o[1]);
                slip(u, v, n);
                moved = 1;
            } else if hit.outside {
                *x = hit.point[0] + d_min * hit.n[0];
                *y = hit.point[1] + d_min * hit.n[1];
                slip(u, v, hit.n);
                moved = 1;
            } else if hit.d < d_min {
                let to = [
                    new[0] + (d_min - hit.d) * hit.n[0],
                    new[1] + (d_min - hit.d) * hit.n[1],
                ];
                // Never push across another wall (acute corners, thin walls).
                if walls.crossing(new, to).is_none() {
                    *x = to[0];
                    *y = to[1];
                }
                slip(u, v, hit.n);
                moved = 1;
            }
            // The invariant that makes walls watertight: a particle ends every step inside the
            // walls. Where the corrections above cannot place it (a slot narrower than 2 d_min,
            // the apex of an acute corner), it goes back to where it started the step, which
            // was inside, and stops.
            if moved == 1 && !walls.contains([*x, *y]) {
                *x = o[0];
                *y = o[1];
                *u = 0.0;
                *v = 0.0;
            }
            moved
        })
        .sum()
}

/// The walls within `l` of `p`: segments grouped by normal (within 30° is the same wall, which
/// keeps its nearest segment), as (distance, normal into the fluid, distance to that
/// segment's line); at most `N` walls. A straight or gently curved wall of many segments
/// counts once, a corner as two walls.
fn wall_groups<const N: usize>(
    walls: &Walls,
    p: [f64; 2],
    l: f64,
) -> ([(f64, [f64; 2], f64); N], usize) {
    let mut groups = [(f64::INFINITY, [0.0f64; 2], 0.0f64); N];
    let mut n = 0;
    walls.for_each_segment_near(p, l, |d, nv, dl| {
        for grp in groups[..n].iter_mut() {
            if grp.1[0] * nv[0] + grp.1[1] * nv[1] > 0.866 {
                if d < grp.0 {
                    *grp = (d, nv, dl);
                }
                return;
            }
        }
        if n < N {
            groups[n] = (d, nv, dl);
            n += 1;
        }
    });
    (groups, n)
}

/// Per particle within its support l_i of a wall: the wall kernel mass Γ_i for B1 and the
/// vector Σ_c Λ(d_c) n_c for B2 (1/m); Γ = 0 and a zero vector elsewhere.
///
/// Segments near the particle are grouped into walls by their normals (within 30° is the same
/// wall; each wall keeps its nearest segment), so a straight or gently curved wall of many
/// segments counts once and a corner counts as two walls. Γ of several walls combines as
/// 1 − Π_c (1 − Γ(d_c)): exact for a kernel that factorises along the two normals, and far
/// closer at a corner than the nearest wall alone (which leaves |a| ≈ 20 g at a box corner).
pub fn wall_terms(
    t: &WallTables,
    walls: &Walls,
    p: &Particles,
    gamma: &mut Vec<f64>,
    b2: &mut Vec<[f64; 2]>,
) {
    gamma.resize(p.len(), 0.0);
    b2.resize(p.len(), [0.0; 2]);
    gamma
        .par_iter_mut()
        .zip(b2.par_iter_mut())
        .enumerate()
        .for_each(|(i, (g, v))| {
            let l = p.l[i];
            let (groups, n) = wall_groups::<4>(walls, [p.x[i], p.y[i]], l);
            let (mut keep, mut vx, mut vy) = (1.0, 0.0, 0.0);
            for &(d, nv, _) in &groups[..n] {
                keep *= 1.0 - t.gamma(d, l);
                let lam = t.lambda(d, l);
                vx += lam * nv[0];
                vy += lam * nv[1];
            }
            *g = 1.0 - keep;
            *v = [vx, vy];
        });
}

/// B1: h_i ← h_i / (1 − Γ_i), Γ capped at 0.9 so a sharp corner cannot blow a height up.
pub fn compensate_height(gamma: &[f64], p: &mut Particles) {
    p.h.par_iter_mut()
        .zip(gamma.par_iter())
        .for_each(|(h, &g)| {
            if g > 0.0 {
                *h /= 1.0 - g.min(0.9);
            }
        });
}

/// B2: a_i += g h_i Σ_c Λ(d_c) n_c, for the non-difference pressure form.
pub fn pressure_term(g: f64, b2: &[[f64; 2]], p: &mut Particles) {
    let h = &p.h;
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            *ax += g * h[i] * b2[i][0];
            *ay += g * h[i] * b2[i][1];
        });
}

/// One mirror image of a particle's neighbourhood behind a wall: neighbours j seen from the
/// point `q` stand, reflected, where the wall cut the support off. The ghost of j sits at
/// displacement p_i − p_j' = L (q − p_j), with L the reflection (or, at a corner, the product
/// of the two reflections).
#[derive(Debug, Clone, Copy, Default)]
pub struct Mirror {
    /// The pre-image of the particle: where it stands, reflected behind the wall(s) (m).
    pub q: [f64; 2],
    /// Linear part of the reflection(s), row-major.
    pub l: [f64; 4],
}

/// Up to three mirrors a particle: one per wall within its support (two at most), plus the
/// double reflection at a corner of 60°–120°.
pub type Mirrors = ([Mirror; 3], u8);

fn reflection(n: [f64; 2]) -> [f64; 4] {
    [
        1.0 - 2.0 * n[0] * n[0],
        -2.0 * n[0] * n[1],
        -2.0 * n[0] * n[1],
        1.0 - 2.0 * n[1] * n[1],
    ]
}

fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] + a[1] * b[2],
        a[0] * b[1] + a[1] * b[3],
        a[2] * b[0] + a[3] * b[2],
        a[2] * b[1] + a[3] * b[3],
    ]
}

/// The mirror-particle variant (Vacondio-style, generated on the fly from parry's nearest
/// points and normals): for each particle, the mirrors of its neighbourhood behind the walls
/// within its support. Walls are the segments near the particle grouped by normal, as in
/// [`wall_terms`].
pub fn mirrors(walls: &Walls, p: &Particles, out: &mut Vec<Mirrors>) {
    out.resize(p.len(), ([Mirror::default(); 3], 0));
    out.par_iter_mut().enumerate().for_each(|(i, m)| {
        let pi = [p.x[i], p.y[i]];
        let (groups, n) = wall_groups::<2>(walls, pi, p.l[i]);
        // M_c(x) = x − 2((x − f_c)·n_c) n_c with f_c = p_i − d_c n_c on wall c's line. The
        // line distance, not the distance to the segment: near a corner the nearest point of
        // the other wall is its end vertex, off the line.
        let reflect = |x: [f64; 2], c: usize| {
            let (_, nv, d) = groups[c];
            let f = [pi[0] - d * nv[0], pi[1] - d * nv[1]];
            let s = 2.0 * ((x[0] - f[0]) * nv[0] + (x[1] - f[1]) * nv[1]);
            [x[0] - s * nv[0], x[1] - s * nv[1]]
        };
        let mut k = 0;
        for (c, grp) in groups[..n].iter().enumerate() {
            m.0[k] = Mirror {
                q: reflect(pi, c),
                l: reflection(grp.1),
            };
            k += 1;
        }
        if n == 2 && (groups[0].1[0] * groups[1].1[0] + groups[0].1[1] * groups[1].1[1]).abs() < 0.5
        {
            // p_i − M2(M1(p_j)) = R2 R1 (q − p_j) with q = M1(M2(p_i)).
            let q = reflect(reflect(pi, 1), 0);
            m.0[k] = Mirror {
                q,
                l: mul(reflection(groups[1].1), reflection(groups[0].1)),
            };
            k += 1;
        }
        m.1 = k as u8;
    });
}

/// Calls `f(j, dx, dy, r²)` for the ghost of every particle j within `reach` of the mirror's
/// pre-image, with (dx, dy) = p_i − p_j' the displacement from the ghost.
#[inline]
pub fn for_each_ghost(
    grid: &crate::step::neighbours::CellGrid,
    m: &Mirror,
    reach: f64,
    x: &[f64],
    y: &[f64],
    mut f: impl FnMut(usize, f64, f64, f64),
) {
    let [qx, qy] = m.q;
    grid.for_each_run(qx, qy, reach, |lo, hi| {
        grid.scan(qx, qy, x, y, lo, hi, reach * reach, |j, dx, dy, r2| {
            f(j, m.l[0] * dx + m.l[1] * dy, m.l[2] * dx + m.l[3] * dy, r2);
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    /// design.md §4's checked values, support 2h: Λh and Γ at d/h = 0, 0.5, 1, 1.5.
    #[test]
    fn straight_wall_tables_match_design_values() {
        let cases = [
            (
                KernelKind::CubicSpline,
                [0.68209, 0.48393, 0.15862, 0.01635],
                [0.5, 0.19420, 0.03744, 0.00186],
            ),
            (
                KernelKind::Wendland,
                [0.74272, 0.48373, 0.13633, 0.00907],
                [0.5, 0.17650, 0.02851, 0.00087],
            ),
        ];
        for (kind, lam_h, gam) in cases {
            let h = 0.37;
            let t = WallTables::new(&Kernel::new(kind, h));
            for (k, dh) in [0.0, 0.5, 1.0, 1.5].iter().enumerate() {
                let d = dh * h;
                let l = 2.0 * h;
                assert!(
                    (t.lambda(d, l) * h - lam_h[k]).abs() < 2e-4,
                    "{kind:?} Λh at d/h={dh}: {}",
                    t.lambda(d, l) * h
                );
                assert!(
                    (t.gamma(d, l) - gam[k]).abs() < 2e-4,
                    "{kind:?} Γ at d/h={dh}: {}",
                    t.gamma(d, l)
                );
            }
        }
    }
}
