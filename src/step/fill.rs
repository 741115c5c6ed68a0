//! Generation to a level (F1, design.md §5) as a proper solve: the volumes V_i such that
//! every computed height equals its target, h_i(V) = t_i, to 1e-12 relative.
//!
//! With the supports frozen the height is linear in the volumes, h = K V with
//! K_ij = W(r_ij, l_i)/γ_i (E3, walls and mirror ghosts included), and the Wendland matrix is
//! positive definite for distinct points (prebalanced.md, pitfall 5). The supports are known
//! before the volumes: an adaptive support follows l_i = l₀ (d_i/h_i)^{1/D} with d_i the
//! particle's reference depth, so at h_i = t_i it is l₀ (d_i/t_i)^{1/D} (l₀ itself for a body
//! at rest, whose reference depth is its target). So one linear solve gives the volumes:
//! restarted GMRES, matrix-free (one height sum per iteration) and Jacobi-preconditioned,
//! refined until the heights match. The multiplicative update V ← V t/h that F1 used before
//! converges the smooth part of the error at once but stalls on the particle-scale part that
//! walls and shores leave. (Solving for the supports as well, with Vacondio's l = η √(V/h),
//! is ill posed: a particle with few neighbours has a height that does not depend on its own
//! volume, and Newton's method on the coupled system did not converge at the Faroe coast.)
//!
//! A particle whose target needs a volume ≤ 0 is too thin to hold still at this spacing (the
//! outermost row of a beach, a sliver at a wall): it is removed, counted, and the rest solved
//! again. Particles without a target keep their volumes; their adaptive supports follow the
//! new heights around them, and the solve is repeated until they settle.

use super::{Domain, Smoothing, Stepper, height};
use crate::world::particles::Particles;
use rayon::prelude::*;
use serde::Serialize;

/// Stop when every |h_i − t_i| / t_i is below this.
pub const TOLERANCE: f64 = 1e-12;
/// Refinements (and rounds with the untargeted particles' supports) at most.
const MAX_ROUNDS: usize = 12;
/// GMRES restart length.
const RESTART: usize = 40;
/// GMRES iterations at most per solve.
const MAX_KRYLOV: usize = 3000;

/// What a fill did.
#[derive(Debug, Clone, Copy, Default, Serialize, serde::Deserialize, PartialEq)]
pub struct FillReport {
    /// Largest |h_i / t_i − 1| left over the particles with a target.
    pub mismatch: f64,
    /// Linear solves (refinements included).
    pub solves: usize,
    /// GMRES iterations (height sums) over all solves.
    pub krylov: usize,
    /// Particles removed because their target needed a volume ≤ 0.
    pub removed: usize,
    /// Particles with a target.
    pub targets: usize,
}

impl Stepper {
    /// Solves for the volumes of the particles whose `targets[id]` is finite so that their
    /// heights equal the targets (m); the others keep their volumes. A targeted particle's
    /// support is frozen at l₀ (d_i/t_i)^{1/D} (d_i its `depth0`). Calls `progress` with the
    /// fraction done. Leaves heights, supports and forces evaluated.
    pub fn fill(
        &mut self,
        p: &mut Particles,
        domain: Domain,
        targets: &[f64],
        progress: &mut dyn FnMut(f64),
    ) -> FillReport {
        let mut report = FillReport::default();
        let walls = domain.walls.filter(|_| self.terms.walls);
        let l0 = self.model.kernel.support();
        let (adaptive, lmin, lmax) = match self.model.smoothing {
            Smoothing::Adaptive { max_ratio } => (true, 0.5 * l0, max_ratio * l0),
            Smoothing::Fixed => (false, l0, l0),
        };
        let dim = self.model.kernel.dim() as f64;
        'restart: loop {
            self.grid.rebuild(p);
            let n = p.len();
            let t: Vec<f64> = (0..n).map(|i| targets[p.id[i] as usize]).collect();
            let unknown: Vec<usize> = (0..n).filter(|&i| t[i].is_finite()).collect();
            report.targets = unknown.len();
            if unknown.is_empty() {
                break;
            }
            let others = unknown.len() < n;
            for &i in &unknown {
                p.l[i] = if adaptive {
                    (l0 * (p.depth0[i] / t[i]).powf(1.0 / dim)).clamp(lmin, lmax)
                } else {
                    l0
                };
            }
            let frozen: Vec<f64> = unknown.iter().map(|&i| p.l[i]).collect();
            let mut start = None;
            for _ in 0..MAX_ROUNDS {
                self.grid.set_reach(&p.l);
                self.wall_pass(p, walls, true);
                let (h, _) = self.heights_with(p, &p.vol);
                let r: Vec<f64> = unknown.iter().map(|&i| t[i] - h[i]).collect();
                let worst = unknown
                    .iter()
                    .zip(&r)
                    .map(|(&i, ri)| (ri / t[i]).abs())
                    .fold(0.0, f64::max);
                report.mismatch = worst;
                let first = *start.get_or_insert(worst.max(TOLERANCE));
                progress(
                    ((first / worst.max(TOLERANCE)).ln() / (first / TOLERANCE).ln())
                        .clamp(0.0, 0.99),
                );
                if worst < TOLERANCE {
                    break;
                }
                let diag: Vec<f64> = unknown
                    .iter()
                    .map(|&i| {
                        let w0 = self.model.kernel.with_support(p.l[i]).w(0.0);
                        w0 / self.views_gamma(i).map_or(1.0, |g| g.gamma())
                    })
                    .collect();
                let (dv, its) = self.gmres(p, &unknown, &diag, &r, 1e-10);
                report.krylov += its;
                report.solves += 1;
                let bad: Vec<usize> = unknown
                    .iter()
                    .zip(&dv)
                    .filter(|&(&i, &d)| p.vol[i] + d <= 0.0)
                    .map(|(&i, _)| i)
                    .collect();
                if !bad.is_empty() {
                    if std::env::var("SHALLOWS_DEBUG_FILL").is_ok() {
                        for &i in &bad {
                            eprintln!(
                                "fill: removes {} at ({:.4}, {:.4}), t {:.3e}",
                                p.id[i], p.x[i], p.y[i], t[i]
                            );
                        }
                    }
                    let mut keep = vec![true; n];
                    for &i in &bad {
                        keep[i] = false;
                    }
                    report.removed += bad.len();
                    p.retain(&keep);
                    continue 'restart;
                }
                for (k, &i) in unknown.iter().enumerate() {
                    p.vol[i] += dv[k];
                }
                if adaptive && others {
                    // The particles without a target adapt to the new heights around them.
                    for _ in 0..2 {
                        self.adapt(p, walls, 1);
                    }
                    for (k, &i) in unknown.iter().enumerate() {
                        p.l[i] = frozen[k];
                    }
                }
            }
            break;
        }
        progress(1.0);
        // The stepper's own evaluation: at the solution its Newton sweeps on l do not move.
        self.evaluate(p, domain);
        let mut worst = 0.0f64;
        for i in 0..p.len() {
            let t = targets[p.id[i] as usize];
            if t.is_finite() {
                worst = worst.max((p.h[i] / t - 1.0).abs());
            }
        }
        report.mismatch = worst;
        report
    }

    /// C_i = Σ_j A_j W(r_ij, l₀)/γ_i at the base support l₀ for the areas `area` (m²), over
    /// what each particle sees (mirror ghosts included): 1 in a whole neighbourhood of a
    /// lattice, less where it is cut off. The particles must be as the last evaluation left
    /// them.
    pub fn coverage(&self, p: &Particles, area: &[f64]) -> Vec<f64> {
        let views = self.terms.walls.then_some(&self.views);
        let k = self.model.kernel;
        (0..p.len())
            .into_par_iter()
            .map(|i| {
                let view = views.and_then(|v| v.get(i));
                let (s, _) = height::support_sums(&self.grid, &k, view, (&p.x, &p.y, area), i);
                s / self.views_gamma(i).map_or(1.0, |g| g.gamma())
            })
            .collect()
    }

    fn views_gamma(&self, i: usize) -> Option<crate::step::wall_mass::Gamma> {
        self.terms
            .walls
            .then(|| self.views.gamma(i).copied())
            .flatten()
    }

    /// h_i = S_i(vol)/γ_i at the current supports, and ∂h_i/∂l_i (for the real volumes).
    fn heights_with(&self, p: &Particles, vol: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let views = self.terms.walls.then_some(&self.views);
        let kernel = &self.model.kernel;
        (0..p.len())
            .into_par_iter()
            .map(|i| {
                let view = views.and_then(|v| v.get(i));
                let k = kernel.with_support(p.l[i]);
                let (s, d) = height::support_sums(&self.grid, &k, view, (&p.x, &p.y, vol), i);
                let (g, gl) = self
                    .views_gamma(i)
                    .map_or((1.0, 0.0), |g| (g.gamma(), -g.dl));
                let l = p.l[i];
                (s / g, -d / (l * g) - s * gl / (g * g))
            })
            .unzip()
    }

    /// K x for the unknowns' volume changes `x` (zero for the other particles).
    fn apply(&self, p: &Particles, unknown: &[usize], x: &[f64]) -> Vec<f64> {
        let mut full = vec![0.0; p.len()];
        for (k, &i) in unknown.iter().enumerate() {
            full[i] = x[k];
        }
        let views = self.terms.walls.then_some(&self.views);
        let kernel = &self.model.kernel;
        unknown
            .par_iter()
            .map(|&i| {
                let view = views.and_then(|v| v.get(i));
                let kk = kernel.with_support(p.l[i]);
                let (s, _) = height::support_sums(&self.grid, &kk, view, (&p.x, &p.y, &full), i);
                let g = self.views_gamma(i).map_or(1.0, |g| g.gamma());
                s / g
            })
            .collect()
    }

    /// Restarted GMRES on K x = r with right Jacobi preconditioning, to |K x − r| ≤ `tol` |r|
    /// (2-norms). Returns x and the iterations taken.
    fn gmres(
        &self,
        p: &Particles,
        unknown: &[usize],
        diag: &[f64],
        r: &[f64],
        tol: f64,
    ) -> (Vec<f64>, usize) {
        let m = unknown.len();
        let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
        let norm = |a: &[f64]| dot(a, a).sqrt();
        let mut x = vec![0.0; m];
        let b_norm = norm(r);
        if b_norm == 0.0 {
            return (x, 0);
        }
        let goal = tol * b_norm;
        let mut its = 0;
        let mut res: Vec<f64> = r.to_vec();
        while its < MAX_KRYLOV {
            let beta = norm(&res);
            if beta <= goal {
                break;
            }
            let mut v: Vec<Vec<f64>> = vec![res.iter().map(|q| q / beta).collect()];
            let mut hmat = vec![[0.0f64; RESTART + 1]; RESTART];
            let (mut cs, mut sn) = ([0.0f64; RESTART], [0.0f64; RESTART]);
            let mut gvec = [0.0f64; RESTART + 1];
            gvec[0] = beta;
            let mut k_used = 0;
            for k in 0..RESTART {
                its += 1;
                let z: Vec<f64> = v[k].iter().zip(diag).map(|(a, d)| a / d).collect();
                let mut w = self.apply(p, unknown, &z);
                for (j, vj) in v.iter().enumerate() {
                    let hjk = dot(&w, vj);
                    hmat[k][j] = hjk;
                    w.iter_mut().zip(vj).for_each(|(a, b)| *a -= hjk * b);
                }
                let wn = norm(&w);
                hmat[k][k + 1] = wn;
                // Givens rotations.
                for j in 0..k {
                    let t = cs[j] * hmat[k][j] + sn[j] * hmat[k][j + 1];
                    hmat[k][j + 1] = -sn[j] * hmat[k][j] + cs[j] * hmat[k][j + 1];
                    hmat[k][j] = t;
                }
                let den = hmat[k][k].hypot(hmat[k][k + 1]);
                cs[k] = hmat[k][k] / den;
                sn[k] = hmat[k][k + 1] / den;
                hmat[k][k] = den;
                hmat[k][k + 1] = 0.0;
                gvec[k + 1] = -sn[k] * gvec[k];
                gvec[k] *= cs[k];
                k_used = k + 1;
                if gvec[k + 1].abs() <= goal || wn == 0.0 {
                    break;
                }
                v.push(w.iter().map(|a| a / wn).collect());
            }
            // Back substitution, then x += M⁻¹ V y.
            let mut y = [0.0f64; RESTART];
            for i in (0..k_used).rev() {
                let mut s = gvec[i];
                for j in i + 1..k_used {
                    s -= hmat[j][i] * y[j];
                }
                y[i] = s / hmat[i][i];
            }
            for (j, yj) in y.iter().enumerate().take(k_used) {
                for (q, (xq, vq)) in x.iter_mut().zip(&v[j]).enumerate() {
                    *xq += yj * vq / diag[q];
                }
            }
            let jx = self.apply(p, unknown, &x);
            res = r.iter().zip(&jx).map(|(a, b)| a - b).collect();
        }
        (x, its)
    }
}
