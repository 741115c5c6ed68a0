//! The paper's corrected kernels (design.md §3), each a separate scene choice:
//!
//! - Shepard height (E7): h_i ← Σ_j V_j W_ij / Σ_j A_j W_ij. The area A_j must not come from
//!   the same sum (pitfall 2): here it is evolved by continuity, dA_i/dt = A_i ∇·u_i,
//!   starting from V_i/h_i at t = 0.
//! - Gradient correction (E8–E9): ∇W̄_ij = M_i⁻¹ ∇W_ij with
//!   M_i = Σ_j A_j ∇W_ij ⊗ (p_j − p_i), so that M ≈ +I in a full neighbourhood (pitfall 1)
//!   and the corrected gradient of any linear field is exact.
//! - Pressure form: non-difference Σ_j V_j ∇W_ij (E4, plus the analytic bed slope E4b) or
//!   difference Σ_j A_j (η_j − η_i) ∇W_ij on the free surface η = b + h. The difference form
//!   takes the bed through the same SPH operator as the depth, so a lake at rest (all η_i
//!   equal) feels exactly zero force over any terrain, however the particles are arranged
//!   and wherever its shoreline runs: it is well balanced. With the correction it is also
//!   exact for a linear surface (pitfall 3).
//!
//! An ill-conditioned M (a front, a filament, a lone particle: pitfall 4) is detected by
//! det M / (tr M / 2)² below [`MIN_CONDITION`], and that particle falls back to the
//! uncorrected kernel. Fallbacks are counted.

use crate::kernel::Kernel;
use crate::step::boundary::{WallViews, for_each_ghost};
use crate::step::neighbours::CellGrid;
use crate::world::particles::Particles;
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the height is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeightModel {
    /// E3, the plain sum.
    #[default]
    Sum,
    /// E7, Shepard-normalised with continuity-evolved areas.
    Shepard,
}

/// Which kernel gradient the pressure term uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GradientModel {
    /// ∇W_ij as it is (E4).
    #[default]
    Plain,
    /// M_i⁻¹ ∇W_ij (E8–E9).
    Corrected,
}

/// How the height gradient is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureForm {
    /// Σ_j V_j ∇W_ij: pushes outward wherever the neighbourhood is cut off.
    NonDifference,
    /// Σ_j A_j (η_j − η_i) ∇W_ij with η = b + h: zero for a flat surface whatever the
    /// neighbourhood and the terrain; replaces the analytic slope term E4b.
    Difference,
    /// The variational form measured against the rest state (prebalanced.md,
    /// [`crate::step::pressure`]): exactly zero on a lake at rest for any arrangement, and
    /// energy-conserving with a non-negative energy. Needs the plain gradient.
    #[default]
    Balanced,
}

/// The three choices together. The default is E3 with the balanced variational form
/// ([`Corrections::BALANCED`]); [`Corrections::DIFFERENCE`] is the corrected difference form
/// that was the default before it (README, "What each correction costs and what it buys"),
/// and [`Corrections::LEE_HAN`] the uncorrected baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Corrections {
    /// Height model.
    pub height: HeightModel,
    /// Kernel gradient.
    pub gradient: GradientModel,
    /// Pressure form.
    pub pressure: PressureForm,
}

impl Corrections {
    /// Plain Lee & Han (2010): E3 and the non-difference E4 with the analytic slope E4b.
    pub const LEE_HAN: Corrections = Corrections {
        height: HeightModel::Sum,
        gradient: GradientModel::Plain,
        pressure: PressureForm::NonDifference,
    };

    /// The default: E3 with the balanced variational pressure form.
    pub const BALANCED: Corrections = Corrections {
        height: HeightModel::Sum,
        gradient: GradientModel::Plain,
        pressure: PressureForm::Balanced,
    };

    /// E3 with the corrected difference form on η (E8–E9): well balanced over any bed, but
    /// not variational (unstable beside walls; README, "Limits").
    pub const DIFFERENCE: Corrections = Corrections {
        height: HeightModel::Sum,
        gradient: GradientModel::Corrected,
        pressure: PressureForm::Difference,
    };

    /// Every mode the validation, the CLI's benchmarks and the tests compare, by name.
    pub const NAMED: [(&'static str, Corrections); 7] = [
        ("balanced", Corrections::BALANCED),
        ("lee_han", Corrections::LEE_HAN),
        (
            "corrected_e4",
            Corrections {
                height: HeightModel::Sum,
                gradient: GradientModel::Corrected,
                pressure: PressureForm::NonDifference,
            },
        ),
        (
            "plain_difference",
            Corrections {
                height: HeightModel::Sum,
                gradient: GradientModel::Plain,
                pressure: PressureForm::Difference,
            },
        ),
        ("difference", Corrections::DIFFERENCE),
        (
            "shepard_difference",
            Corrections {
                height: HeightModel::Shepard,
                gradient: GradientModel::Corrected,
                pressure: PressureForm::Difference,
            },
        ),
        (
            "shepard_lee_han",
            Corrections {
                height: HeightModel::Shepard,
                gradient: GradientModel::Plain,
                pressure: PressureForm::NonDifference,
            },
        ),
    ];

    /// The mode of [`Corrections::NAMED`] called `name`.
    pub fn named(name: &str) -> Option<Corrections> {
        Corrections::NAMED
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, c)| c)
    }

    /// True for the balanced variational form.
    pub fn balanced(&self) -> bool {
        self.pressure == PressureForm::Balanced
    }

    /// True when the pressure gradient is the plain, non-difference E4, which the height pass
    /// can produce itself.
    pub fn plain_pressure(&self) -> bool {
        self.gradient == GradientModel::Plain && self.pressure == PressureForm::NonDifference
    }
}

/// Below this det M / (tr M / 2)², M counts as singular. 1 for an isotropic neighbourhood,
/// about 0.5 at a straight free edge; a filament one particle wide gives ≈ 0.
pub const MIN_CONDITION: f64 = 0.05;

/// Shepard pass (E7): divides the summed height by Σ_j A_j W_ij, bounded to [0.5, 2] so a
/// nearly empty neighbourhood cannot double a height. Returns nothing; `p.h` is updated.
pub fn shepard(grid: &CellGrid, kernel: &Kernel, views: Option<&WallViews>, p: &mut Particles) {
    let (x, y, area, l) = (&p.x, &p.y, &p.area, &p.l);
    p.h.par_iter_mut().enumerate().for_each(|(i, h)| {
        let k = kernel.with_support(l[i]);
        let (xi, yi) = (x[i], y[i]);
        let view = views.and_then(|v| v.get(i));
        let mut s = 0.0;
        grid.for_each_run_within(xi, yi, l[i], |lo, hi| {
            grid.scan(xi, yi, x, y, lo, hi, l[i] * l[i], |j, dx, dy, r2| {
                let seen = view.map_or(1.0, |v| v.visibility([xi, yi], [xi - dx, yi - dy]));
                s += seen * area[j] * k.w(r2.sqrt());
            });
        });
        if let Some(v) = view {
            for mi in v.images() {
                for_each_ghost(grid, v, mi, [xi, yi], l[i], (x, y), |j, _, _, r2| {
                    s += area[j] * k.w(r2.sqrt());
                });
            }
        }
        *h /= s.clamp(0.5, 2.0);
    });
}

/// What surrounds the particles, for the gradient pass.
#[derive(Clone, Copy, Default)]
pub struct Around<'a> {
    /// Bed elevation at each particle: the difference form then differentiates η = b + h.
    pub bed: Option<&'a [f64]>,
    /// What each particle sees of the walls: neighbours behind a wall are left out, and
    /// mirror ghosts join the neighbourhoods.
    pub views: Option<&'a WallViews>,
}

/// What [`gradient`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Want {
    /// The corrected or difference-form height gradient.
    pub gradient: bool,
    /// The (uncorrected) velocity divergence ∇·u, for the continuity-evolved areas of E7.
    pub divergence: bool,
}

/// The corrected or difference-form height gradient, into `grad` when `want.gradient`; with
/// `bed` (b at each particle) the difference form differentiates η = b + h. Also ∇·u
/// (uncorrected) into `p.div` when `want.divergence`, for the continuity-evolved areas of E7.
/// Returns how many particles fell back to the uncorrected kernel because their M was
/// singular.
pub fn gradient(
    grid: &CellGrid,
    kernel: &Kernel,
    c: Corrections,
    want: Want,
    around: Around,
    p: &mut Particles,
    grad: &mut [[f64; 2]],
) -> usize {
    let (x, y, u, v, vol, h, l) = (&p.x, &p.y, &p.u, &p.v, &p.vol, &p.h, &p.l);
    let (bed, views) = (around.bed, around.views);
    let one_d = kernel.dim() == 1;
    let difference = c.pressure == PressureForm::Difference;
    let correct = c.gradient == GradientModel::Corrected;
    grad.par_iter_mut()
        .zip(p.div.par_iter_mut())
        .enumerate()
        .map(|(i, (g, div))| {
            let k = kernel.with_support(l[i]);
            let eta = |j: usize| h[j] + bed.map_or(0.0, |b| b[j]);
            let (xi, yi, eta_i) = (x[i], y[i], eta(i));
            let view = views.and_then(|v| v.get(i));
            let mut m = Matrix2::<f64>::zeros();
            let (mut gx, mut gy, mut d) = (0.0, 0.0, 0.0);
            let mut pair =
                |j: usize, dx: f64, dy: f64, r2: f64, (uj, vj): (f64, f64), seen: f64| {
                    // ∇W_ij = W'/r (p_i − p_j) = W'/r (dx, dy), weighted by the visibility.
                    let f = seen * k.dw_over_r(r2.sqrt());
                    let (wx, wy) = (f * dx, f * dy);
                    let a = vol[j] / h[j];
                    if correct {
                        // M += A_j ∇W_ij ⊗ (p_j − p_i), and p_j − p_i = −(dx, dy).
                        m.m11 -= a * wx * dx;
                        m.m12 -= a * wx * dy;
                        m.m21 -= a * wy * dx;
                        m.m22 -= a * wy * dy;
                    }
                    let s = if difference {
                        a * (eta(j) - eta_i)
                    } else {
                        vol[j]
                    };
                    gx += s * wx;
                    gy += s * wy;
                    if want.divergence {
                        // ∇·u_i = Σ A_j (u_j − u_i)·∇W_ij.
                        d += a * ((uj - u[i]) * wx + (vj - v[i]) * wy);
                    }
                };
            grid.for_each_run_within(xi, yi, l[i], |lo, hi| {
                grid.scan(xi, yi, x, y, lo, hi, l[i] * l[i], |j, dx, dy, r2| {
                    if j != i {
                        let seen = view.map_or(1.0, |w| w.visibility([xi, yi], [xi - dx, yi - dy]));
                        if seen > 0.0 {
                            pair(j, dx, dy, r2, (u[j], v[j]), seen);
                        }
                    }
                });
            });
            if let Some(vw) = view {
                // Ghosts carry their source's volume, height and surface elevation, and its
                // velocity reflected across the wall.
                for mi in vw.images() {
                    for_each_ghost(grid, vw, mi, [xi, yi], l[i], (x, y), |j, dx, dy, r2| {
                        if r2 > 0.0 {
                            pair(j, dx, dy, r2, mi.reflect(u[j], v[j]), 1.0);
                        }
                    });
                }
            }
            let mut fell_back = 0;
            if correct && want.gradient {
                if one_d {
                    m.m12 = 0.0;
                    m.m21 = 0.0;
                    m.m22 = 1.0;
                }
                match invert(&m) {
                    Some(mi) => {
                        let corrected = mi * Vector2::new(gx, gy);
                        (gx, gy) = (corrected.x, corrected.y);
                    }
                    None => fell_back = 1,
                }
            }
            if want.gradient {
                *g = [gx, gy];
            }
            if want.divergence {
                *div = d;
            }
            fell_back
        })
        .sum()
}

/// The correction matrix M_i of particle `i`, for tests and diagnostics.
pub fn matrix(grid: &CellGrid, kernel: &Kernel, p: &Particles, i: usize) -> Matrix2<f64> {
    let k = kernel.with_support(p.l[i]);
    let mut m = Matrix2::zeros();
    grid.for_each_neighbour(p.x[i], p.y[i], p.l[i], p, |j, dx, dy, r2| {
        if j != i && r2 < p.l[i] * p.l[i] {
            let f = k.dw_over_r(r2.sqrt()) * p.vol[j] / p.h[j];
            m.m11 -= f * dx * dx;
            m.m12 -= f * dx * dy;
            m.m21 -= f * dy * dx;
            m.m22 -= f * dy * dy;
        }
    });
    m
}

/// Inverse of the correction matrix M, or `None` when it is ill-conditioned:
/// det / (tr/2)² < [`MIN_CONDITION`], or a trace that is not positive. (nalgebra's own
/// `try_inverse` refuses only an exactly singular matrix; M needs the conditioning test.)
pub fn invert(m: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let det = m.m11 * m.m22 - m.m12 * m.m21;
    let half_tr = 0.5 * (m.m11 + m.m22);
    if half_tr.is_nan()
        || half_tr <= 0.0
        || det < MIN_CONDITION * half_tr * half_tr
        || !det.is_finite()
    {
        return None;
    }
    let inv = 1.0 / det;
    Some(Matrix2::new(
        m.m22 * inv,
        -m.m12 * inv,
        -m.m21 * inv,
        m.m11 * inv,
    ))
}

/// Advances the areas by continuity over a step of `dt`: A_i ← A_i exp(dt ∇·u_i).
pub fn evolve_area(p: &mut Particles, dt: f64) {
    p.area
        .par_iter_mut()
        .zip(p.div.par_iter())
        .for_each(|(a, &d)| *a *= (dt * d).exp());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    /// Particles on a hexagonal lattice of spacing 0.1 m, jittered by ±`jitter` · 0.1 m,
    /// kept where `keep(x, y)`; heights from the linear field h = 2 + 0.3 x − 0.7 y.
    fn patch(jitter: f64, keep: impl Fn(f64, f64) -> bool) -> Particles {
        let mut p = Particles::default();
        let mut uniform = crate::testing::uniform(12345);
        let mut rnd = || uniform() - 0.5;
        for j in 0..40 {
            for i in 0..40 {
                let x = 0.1 * (i as f64 + 0.5 * (j % 2) as f64) + 0.1 * jitter * rnd();
                let y = 0.0866 * j as f64 + 0.1 * jitter * rnd();
                if keep(x, y) {
                    p.push(
                        [x, y],
                        [0.0; 2],
                        0.01 * (1.0 + 0.3 * rnd()),
                        2.0 + 0.3 * x - 0.7 * y,
                    );
                }
            }
        }
        p
    }

    fn corrected_gradient(mut p: Particles) -> (Particles, Vec<[f64; 2]>, usize) {
        let kernel = Kernel::new(KernelKind::Wendland, 0.13);
        let l = kernel.support();
        p.l.iter_mut().for_each(|v| *v = l);
        let mut grid = CellGrid::new(l, [None, None]);
        grid.rebuild(&mut p);
        // The heights are the linear field itself (not an SPH sum): the test is of the
        // gradient operator alone.
        for i in 0..p.len() {
            p.h[i] = 2.0 + 0.3 * p.x[i] - 0.7 * p.y[i];
        }
        let c = Corrections {
            height: HeightModel::Sum,
            gradient: GradientModel::Corrected,
            pressure: PressureForm::Difference,
        };
        let mut g = vec![[0.0; 2]; p.len()];
        let n = gradient(
            &grid,
            &kernel,
            c,
            Want {
                gradient: true,
                divergence: false,
            },
            Around::default(),
            &mut p,
            &mut g,
        );
        (p, g, n)
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn corrected_gradient_of_a_linear_field_is_exact() {
        type Keep = Box<dyn Fn(f64, f64) -> bool>;
        let cases: [(&str, Keep); 3] = [
            ("jittered interior", Box::new(|_, _| true)),
            ("next to a free edge", Box::new(|x, _| x < 2.0)),
            (
                "sparse patch",
                Box::new(|x, y| (x * 7.3 + y * 3.1).sin() > 0.3),
            ),
        ];
        for (name, keep) in cases {
            let (p, g, fallbacks) = corrected_gradient(patch(0.3, keep));
            let mut worst: f64 = 0.0;
            let mut checked = 0;
            for i in 0..p.len() {
                if p.x[i] < 0.3 || p.x[i] > 3.6 || p.y[i] < 0.3 || p.y[i] > 3.1 {
                    continue; // the lattice's own outer boundary
                }
                if invert(&matrix_of(&p, i)).is_none() {
                    continue; // fell back by design
                }
                worst = worst.max((g[i][0] - 0.3).abs()).max((g[i][1] + 0.7).abs());
                checked += 1;
            }
            println!("{name}: {checked} particles, max error {worst:.2e}, {fallbacks} fallbacks");
            assert!(checked > 100, "{name}");
            assert!(worst < 1e-10, "{name}: {worst}");
        }
    }

    fn matrix_of(p: &Particles, i: usize) -> Matrix2<f64> {
        let kernel = Kernel::new(KernelKind::Wendland, 0.13);
        let mut q = p.clone();
        let mut grid = CellGrid::new(kernel.support(), [None, None]);
        // Rebuilding reorders; find particle i again by id.
        let id = p.id[i];
        grid.rebuild(&mut q);
        let k = q.id.iter().position(|&v| v == id).unwrap();
        matrix(&grid, &kernel, &q, k)
    }

    #[test]
    fn correction_matrix_is_identity_in_a_full_neighbourhood() {
        // Unjittered lattice with V = h A so that A_j = V_j / h_j is the lattice cell area.
        let kernel = Kernel::new(KernelKind::Wendland, 1.3 * 0.1);
        let mut p = Particles::default();
        for j in 0..30 {
            for i in 0..30 {
                let x = 0.1 * (i as f64 + 0.5 * (j % 2) as f64);
                p.push(
                    [x, 0.0866025 * j as f64],
                    [0.0; 2],
                    1.0 * 0.1 * 0.0866025,
                    1.0,
                );
            }
        }
        p.l.iter_mut().for_each(|v| *v = kernel.support());
        let mut grid = CellGrid::new(kernel.support(), [None, None]);
        grid.rebuild(&mut p);
        let i = (0..p.len())
            .min_by(|&a, &b| {
                let d = |k: usize| (p.x[k] - 1.5).hypot(p.y[k] - 1.3);
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let m = matrix(&grid, &kernel, &p, i);
        println!("M = {m:?}");
        // The lattice sum approximates ∫ −W'/r d⊗d dA = I to the kernel's discretisation error.
        assert!(
            (m.m11 - 1.0).abs() < 0.02 && (m.m22 - 1.0).abs() < 0.02,
            "{m:?}"
        );
        assert!(m.m12.abs() < 1e-3 && m.m21.abs() < 1e-3, "{m:?}");
    }

    #[test]
    fn invert_detects_singular_and_inverts_regular() {
        assert!(invert(&Matrix2::new(1.0, 0.0, 0.0, 1e-3)).is_none());
        assert!(invert(&Matrix2::zeros()).is_none());
        assert!(invert(&-Matrix2::identity()).is_none());
        let m = Matrix2::new(2.0, 0.5, 0.3, 1.5);
        let mi = invert(&m).unwrap();
        assert!((m * mi - Matrix2::identity()).amax() < 1e-15);
    }
}
