//! Smoothing kernels W(r, h) in 2D (and 1D, for channel problems), with support radius
//! l = 2h (design.md §2).
//!
//! Both kernels are normalised so that ∫ W dA = 1 over the plane (∫ W dx = 1 on the line). The Wendland C2 kernel is
//! the default because it has no pairing instability (Dehnen & Aly 2012); the cubic spline is
//! the classical choice of Lee & Han (2010).

use crate::geometry::finite_max;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which kernel function a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Monaghan's M4 cubic spline, σ = 10/(7π h²).
    CubicSpline,
    /// Wendland C2, σ = 7/(4π h²); stable against particle pairing.
    #[default]
    Wendland,
}

/// A kernel with its smoothing length fixed: evaluating it is a few multiplications.
#[derive(Debug, Clone, Copy)]
pub struct Kernel {
    kind: KernelKind,
    dim: u8,
    h: f64,
    inv_h: f64,
    sigma: f64,
    /// A constant factor on W (1 for the continuum-normalised kernel): see
    /// [`Kernel::normalised_on_lattice`].
    norm: f64,
}

impl Kernel {
    /// A 2D kernel of smoothing length `h` (m); its support radius is 2h.
    pub fn new(kind: KernelKind, h: f64) -> Self {
        Kernel::with_dim(kind, h, 2)
    }

    /// A kernel in `dim` = 1 or 2 dimensions. In 1D the cubic spline has σ = 2/(3h) and the
    /// Wendland kernel is the 1D C2 function (1 − q/2)³ (1.5 q + 1), σ = 5/(8h).
    pub fn with_dim(kind: KernelKind, h: f64, dim: u8) -> Self {
        let sigma = match (kind, dim) {
            (KernelKind::CubicSpline, 1) => Cubic1::sigma(h),
            (KernelKind::Wendland, 1) => Wendland1::sigma(h),
            (KernelKind::CubicSpline, _) => Cubic2::sigma(h),
            (KernelKind::Wendland, _) => Wendland2::sigma(h),
        };
        Kernel {
            kind,
            dim: if dim == 1 { 1 } else { 2 },
            h,
            inv_h: 1.0 / h,
            sigma,
            norm: 1.0,
        }
    }

    /// The same kernel function with support radius `l` (m), and the same normalisation.
    #[inline]
    pub fn with_support(&self, l: f64) -> Self {
        let mut k = Kernel::with_dim(self.kind, 0.5 * l, self.dim);
        k.sigma *= self.norm;
        k.norm = self.norm;
        k
    }

    /// The kernel scaled by a constant so that its sum over the lattice particles are
    /// generated on (hexagonal, one particle per `dx`², rows √3/2 apart; a line of spacing
    /// `dx` in 1D) is exactly 1: Σ_j A W(r_j) = 1 with A = dx^D. On the lattice the
    /// continuum-normalised kernel sums to C̄ = 1.0088 at h = 1.3 Δx (Wendland, 2D), so a body
    /// of depth d started 0.9 % high and one filled to its level held 0.9 % too little water.
    /// Forces stay the exact gradient of the energy: the factor is a constant.
    pub fn normalised_on_lattice(self, dx: f64) -> Kernel {
        let c = self.lattice_sum(dx);
        Kernel {
            sigma: self.sigma / c,
            norm: self.norm / c,
            ..self
        }
    }

    /// Σ_j A W(r_j) over the generation lattice of spacing `dx` around one of its points.
    pub fn lattice_sum(&self, dx: f64) -> f64 {
        let l = self.support();
        if self.dim == 1 {
            let m = (l / dx).ceil() as i64 + 1;
            return (-m..=m).map(|i| dx * self.w((i as f64 * dx).abs())).sum();
        }
        let a = dx * (2.0 / 3f64.sqrt()).sqrt();
        let row = 0.5 * 3f64.sqrt() * a;
        let (mx, my) = ((l / a).ceil() as i64 + 2, (l / row).ceil() as i64 + 2);
        let mut c = 0.0;
        for j in -my..=my {
            for i in -mx..=mx {
                let x = (i as f64 + 0.5 * (j.rem_euclid(2)) as f64) * a;
                c += dx * dx * self.w(x.hypot(j as f64 * row));
            }
        }
        c
    }

    /// The constant factor on W (1 unless [`Kernel::normalised_on_lattice`]).
    pub fn norm(&self) -> f64 {
        self.norm
    }

    /// Number of space dimensions, 1 or 2.
    pub fn dim(&self) -> u8 {
        self.dim
    }

    /// The kernel function.
    pub fn kind(&self) -> KernelKind {
        self.kind
    }

    /// Smoothing length h (m).
    pub fn h(&self) -> f64 {
        self.h
    }

    /// Support radius l = 2h (m): W vanishes for r ≥ l.
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// W(r) in 1/m² (1/m in 1D).
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    self.sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    self.sigma * 0.25 * t * t * t
                } else {
                    0.0
                }
            }
            KernelKind::Wendland => {
                if q < 2.0 {
                    let t = 1.0 - 0.5 * q;
                    let t2 = t * t;
                    if self.dim == 1 {
                        self.sigma * t2 * t * (1.5 * q + 1.0)
                    } else {
                        self.sigma * t2 * t2 * (2.0 * q + 1.0)
                    }
                } else {
                    0.0
                }
            }
        }
    }

    /// dW/dr in 1/m³ (1/m² in 1D), ≤ 0. The gradient is ∇_i W_ij = dW/dr · (p_i − p_j)/r.
    #[inline]
    pub fn dw(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let s = self.sigma * self.inv_h;
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    s * (-3.0 * q + 2.25 * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    -0.75 * s * t * t
                } else {
                    0.0
                }
            }
            KernelKind::Wendland => {
                if q < 2.0 {
                    let t = 1.0 - 0.5 * q;
                    if self.dim == 1 {
                        -3.0 * s * q * t * t
                    } else {
                        -5.0 * s * q * t * t * t
                    }
                } else {
                    0.0
                }
            }
        }
    }

    /// W(r) and dW/dr / r together, 0 beyond the support. For the Wendland kernel this is
    /// branch-free (t = max(1 − q/2, 0) vanishes outside), so loops over neighbours that call
    /// it vectorise and need no distance test.
    #[inline(always)]
    pub fn w_and_dw_over_r(&self, r: f64) -> (f64, f64) {
        match self.shape() {
            ShapeKind::Wendland2 => Wendland2::w_dw(self.factors(), r),
            ShapeKind::Wendland1 => Wendland1::w_dw(self.factors(), r),
            ShapeKind::Cubic2 => Cubic2::w_dw(self.factors(), r),
            ShapeKind::Cubic1 => Cubic1::w_dw(self.factors(), r),
        }
    }

    /// dW/dr divided by r, finite at r = 0 (both kernels have dW/dr ∝ r near 0).
    /// This is what a gradient needs: ∇_i W_ij = (dW/dr / r) (p_i − p_j).
    #[inline]
    pub fn dw_over_r(&self, r: f64) -> f64 {
        match self.shape() {
            ShapeKind::Wendland2 => Wendland2::dw(self.factors(), r),
            ShapeKind::Wendland1 => Wendland1::dw(self.factors(), r),
            ShapeKind::Cubic2 => Cubic2::dw(self.factors(), r),
            ShapeKind::Cubic1 => Cubic1::dw(self.factors(), r),
        }
    }
}

/// The factors that fix a kernel's support: σ (the normalisation, with any lattice factor)
/// and 1/h. Hot loops keep one per particle instead of rebuilding a [`Kernel`] per pair.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Factors {
    /// σ, W's constant factor (1/m², or 1/m in 1D).
    pub sigma: f64,
    /// 1/h (1/m).
    pub inv_h: f64,
}

impl Kernel {
    /// This kernel's [`Factors`].
    #[inline]
    pub fn factors(&self) -> Factors {
        Factors {
            sigma: self.sigma,
            inv_h: self.inv_h,
        }
    }

    /// The [`Factors`] of the kernel with support `l`: bit for bit those of
    /// [`Kernel::with_support`]`(l)`.
    #[inline]
    pub fn factors_at(&self, l: f64) -> Factors {
        self.with_support(l).factors()
    }

    /// The kernel function as a type ([`Shape`]), for the crate's `with_shape!`.
    pub fn shape(&self) -> ShapeKind {
        match (self.kind, self.dim) {
            (KernelKind::Wendland, 1) => ShapeKind::Wendland1,
            (KernelKind::Wendland, _) => ShapeKind::Wendland2,
            (KernelKind::CubicSpline, 1) => ShapeKind::Cubic1,
            (KernelKind::CubicSpline, _) => ShapeKind::Cubic2,
        }
    }
}

/// Which [`Shape`] a kernel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    /// [`Wendland2`].
    Wendland2,
    /// [`Wendland1`].
    Wendland1,
    /// [`Cubic2`].
    Cubic2,
    /// [`Cubic1`].
    Cubic1,
}

/// A kernel function as a type, so that a pair loop is compiled once per kernel with no
/// match on the kind or dimension inside it. The arithmetic is [`Kernel`]'s, operation for
/// operation (its methods call these), so a loop written over a shape sums the same bits.
pub trait Shape: Copy + Send + Sync {
    /// σ at smoothing length `h` (m), before any lattice factor.
    fn sigma(h: f64) -> f64;

    /// The factors of `k` at support `l`: bit for bit [`Kernel::factors_at`], without its
    /// match on the kernel.
    #[inline(always)]
    fn factors(k: &Kernel, l: f64) -> Factors {
        let h = 0.5 * l;
        Factors {
            sigma: Self::sigma(h) * k.norm,
            inv_h: 1.0 / h,
        }
    }

    /// W(r) and W'(r)/r, 0 beyond the support ([`Kernel::w_and_dw_over_r`]).
    fn w_dw(f: Factors, r: f64) -> (f64, f64);
    /// W'(r)/r ([`Kernel::dw_over_r`]).
    fn dw(f: Factors, r: f64) -> f64;
}

/// Wendland C2 in 2D: W = σ (1 − q/2)⁴ (2q + 1).
#[derive(Debug, Clone, Copy)]
pub struct Wendland2;
/// Wendland C2 in 1D: W = σ (1 − q/2)³ (1.5q + 1).
#[derive(Debug, Clone, Copy)]
pub struct Wendland1;
/// Monaghan's M4 cubic spline in 2D, σ = 10/(7π h²).
#[derive(Debug, Clone, Copy)]
pub struct Cubic2;
/// Monaghan's M4 cubic spline in 1D, σ = 2/(3h).
#[derive(Debug, Clone, Copy)]
pub struct Cubic1;

impl Shape for Wendland2 {
    #[inline(always)]
    fn sigma(h: f64) -> f64 {
        7.0 / (4.0 * PI * h * h)
    }
    #[inline(always)]
    fn w_dw(f: Factors, r: f64) -> (f64, f64) {
        let q = r * f.inv_h;
        let s2 = f.sigma * f.inv_h * f.inv_h;
        let t = finite_max(1.0 - 0.5 * q, 0.0);
        let t2 = t * t;
        (f.sigma * t2 * t2 * (2.0 * q + 1.0), -5.0 * s2 * t2 * t)
    }
    #[inline(always)]
    fn dw(f: Factors, r: f64) -> f64 {
        let q = r * f.inv_h;
        let s = f.sigma * f.inv_h * f.inv_h;
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            -5.0 * s * t * t * t
        } else {
            0.0
        }
    }
}

impl Shape for Wendland1 {
    #[inline(always)]
    fn sigma(h: f64) -> f64 {
        5.0 / (8.0 * h)
    }
    #[inline(always)]
    fn w_dw(f: Factors, r: f64) -> (f64, f64) {
        let q = r * f.inv_h;
        let s2 = f.sigma * f.inv_h * f.inv_h;
        let t = finite_max(1.0 - 0.5 * q, 0.0);
        let t2 = t * t;
        (f.sigma * t2 * t * (1.5 * q + 1.0), -3.0 * s2 * t2)
    }
    #[inline(always)]
    fn dw(f: Factors, r: f64) -> f64 {
        let q = r * f.inv_h;
        let s = f.sigma * f.inv_h * f.inv_h;
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            -3.0 * s * t * t
        } else {
            0.0
        }
    }
}

/// The cubic spline's W and W'/r, one formula in 1D and 2D (only σ differs).
#[inline(always)]
fn cubic_w_dw(f: Factors, r: f64) -> (f64, f64) {
    let q = r * f.inv_h;
    let w = if q < 1.0 {
        f.sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        f.sigma * 0.25 * t * t * t
    } else {
        0.0
    };
    (w, cubic_dw(f, r))
}

#[inline(always)]
fn cubic_dw(f: Factors, r: f64) -> f64 {
    let q = r * f.inv_h;
    let s = f.sigma * f.inv_h * f.inv_h;
    if q < 1.0 {
        s * (-3.0 + 2.25 * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        -0.75 * s * t * t / q
    } else {
        0.0
    }
}

impl Shape for Cubic2 {
    #[inline(always)]
    fn sigma(h: f64) -> f64 {
        10.0 / (7.0 * PI * h * h)
    }
    #[inline(always)]
    fn w_dw(f: Factors, r: f64) -> (f64, f64) {
        cubic_w_dw(f, r)
    }
    #[inline(always)]
    fn dw(f: Factors, r: f64) -> f64 {
        cubic_dw(f, r)
    }
}

impl Shape for Cubic1 {
    #[inline(always)]
    fn sigma(h: f64) -> f64 {
        2.0 / (3.0 * h)
    }
    #[inline(always)]
    fn w_dw(f: Factors, r: f64) -> (f64, f64) {
        cubic_w_dw(f, r)
    }
    #[inline(always)]
    fn dw(f: Factors, r: f64) -> f64 {
        cubic_dw(f, r)
    }
}

/// Runs `$body` with the type `$S` bound to `$kernel`'s [`Shape`]: the match on the kernel
/// happens here, once, outside the loops that `$body` compiles for each shape.
macro_rules! with_shape {
    ($kernel:expr, $S:ident => $body:expr) => {
        match $kernel.shape() {
            $crate::kernel::ShapeKind::Wendland2 => {
                type $S = $crate::kernel::Wendland2;
                $body
            }
            $crate::kernel::ShapeKind::Wendland1 => {
                type $S = $crate::kernel::Wendland1;
                $body
            }
            $crate::kernel::ShapeKind::Cubic2 => {
                type $S = $crate::kernel::Cubic2;
                $body
            }
            $crate::kernel::ShapeKind::Cubic1 => {
                type $S = $crate::kernel::Cubic1;
                $body
            }
        }
    };
}
pub(crate) use with_shape;

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const KINDS: [KernelKind; 2] = [KernelKind::CubicSpline, KernelKind::Wendland];

    /// ∫ W dA = 2π ∫ W(r) r dr, by composite Simpson on [0, 2h].
    fn integral(k: &Kernel, f: impl Fn(f64) -> f64) -> f64 {
        let n = 20_000;
        let l = k.support();
        let dr = l / n as f64;
        let mut s = 0.0;
        for i in 0..=n {
            let r = i as f64 * dr;
            let wgt = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += wgt * f(r) * r;
        }
        2.0 * PI * s * dr / 3.0
    }

    #[test]
    fn kernels_are_normalised() {
        for kind in KINDS {
            for h in [0.013, 1.0, 170.0] {
                let k = Kernel::new(kind, h);
                assert_relative_eq!(integral(&k, |r| k.w(r)), 1.0, max_relative = 1e-10);
            }
        }
    }

    #[test]
    fn kernels_are_normalised_in_1d() {
        for kind in KINDS {
            let k = Kernel::with_dim(kind, 0.37, 1);
            // ∫ W dx = 2 ∫_0^l W dr by the midpoint rule.
            let n = 100_000;
            let dr = k.support() / n as f64;
            let s: f64 = (0..n).map(|i| k.w((i as f64 + 0.5) * dr)).sum();
            assert_relative_eq!(2.0 * s * dr, 1.0, max_relative = 1e-8);
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        for (kind, dim) in [(KINDS[0], 1), (KINDS[1], 1), (KINDS[0], 2), (KINDS[1], 2)] {
            let k = Kernel::with_dim(kind, 0.7, dim);
            for i in 1..200 {
                let r = i as f64 * k.support() / 200.0;
                let e = 1e-6;
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                assert!((k.dw(r) - fd).abs() < 1e-7, "{kind:?} r={r}");
                assert_relative_eq!(k.dw_over_r(r) * r, k.dw(r), epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn fused_evaluation_matches_separate_calls() {
        for (kind, dim) in [(KINDS[0], 1), (KINDS[1], 1), (KINDS[0], 2), (KINDS[1], 2)] {
            let k = Kernel::with_dim(kind, 0.4, dim);
            for i in 0..=100 {
                let r = i as f64 * 0.009;
                let (w, d) = k.w_and_dw_over_r(r);
                assert_relative_eq!(w, k.w(r), max_relative = 1e-14);
                assert_relative_eq!(d, k.dw_over_r(r), max_relative = 1e-14);
            }
        }
    }

    proptest::proptest! {
        /// Over supports from 2 mm to 20 km, in 1D and 2D: W_h(r) = W_1(r/h) / h^dim (the
        /// kernel is one shape, scaled), W ≥ 0 falls monotonically to exactly 0 at r = 2h,
        /// and dW/dr ≤ 0 agrees with the fused evaluation the passes use.
        #[test]
        fn kernels_are_one_scaled_decreasing_shape(
            h in 1e-3f64..1e4,
            q in 0.0f64..2.4,
            dq in 1e-6f64..0.5,
            wendland in proptest::bool::ANY,
            dim in 1u8..=2,
        ) {
            let kind = if wendland { KernelKind::Wendland } else { KernelKind::CubicSpline };
            let (k, unit) = (Kernel::with_dim(kind, h, dim), Kernel::with_dim(kind, 1.0, dim));
            let scale = h.powi(dim as i32);
            proptest::prop_assert!(
                (k.w(q * h) * scale - unit.w(q)).abs() <= 1e-12 * unit.w(0.0)
            );
            proptest::prop_assert!(unit.w(q) >= 0.0 && unit.w(q) >= unit.w(q + dq));
            proptest::prop_assert!(unit.dw(q) <= 0.0);
            if q >= 2.0 {
                proptest::prop_assert!(unit.w(q) == 0.0 && unit.dw(q) == 0.0);
            } else {
                proptest::prop_assert!(unit.w(q) > 0.0);
            }
            let r = q * h;
            let (w, d) = k.w_and_dw_over_r(r);
            proptest::prop_assert!((w - k.w(r)).abs() <= 1e-13 * k.w(0.0));
            if r > 0.0 {
                proptest::prop_assert!((d * r - k.dw(r)).abs() <= 1e-12 * unit.dw(1.0).abs() / (h * scale));
            }
        }
    }

    /// The pair loops build each pair's kernel through its shape ([`Shape::factors`]); the
    /// factors must be [`Kernel::with_support`]'s bit for bit, or the fused passes would
    /// not sum what the separate ones did.
    #[test]
    fn shape_factors_are_the_kernels_bits() {
        for (kind, dim) in [(KINDS[0], 1), (KINDS[1], 1), (KINDS[0], 2), (KINDS[1], 2)] {
            let k = Kernel::with_dim(kind, 0.065, dim).normalised_on_lattice(0.05);
            for l in [0.013, 0.1, 0.13, 0.1337, 0.52, 7.0] {
                let f = with_shape!(k, S => S::factors(&k, l));
                let g = k.factors_at(l);
                assert_eq!(
                    f.sigma.to_bits(),
                    g.sigma.to_bits(),
                    "{kind:?} {dim}D l={l}"
                );
                assert_eq!(
                    f.inv_h.to_bits(),
                    g.inv_h.to_bits(),
                    "{kind:?} {dim}D l={l}"
                );
                let kl = k.with_support(l);
                assert_relative_eq!(
                    kl.w(0.3 * l),
                    k.w(0.3 * k.support()) * k.h().powi(dim as i32) / (0.5 * l).powi(dim as i32),
                    max_relative = 1e-12
                );
            }
        }
    }

    #[test]
    fn support_is_compact_and_w_is_positive_inside() {
        for kind in KINDS {
            let k = Kernel::new(kind, 0.5);
            assert_eq!(k.w(1.0), 0.0);
            assert_eq!(k.dw(1.0), 0.0);
            assert!(k.w(0.999) > 0.0);
            assert!(k.dw(0.3) < 0.0);
        }
    }

    /// The 2D gradient ∇W(x) = dW/dr x/r against central differences of W(|x|).
    #[test]
    fn gradient_vector_matches_finite_differences() {
        for kind in KINDS {
            let k = Kernel::new(kind, 1.0);
            for &(x, y) in &[(0.3, 0.1), (-0.9, 0.6), (1.2, -1.1), (0.05, -0.02)] {
                let r = f64::hypot(x, y);
                let e = 1e-6;
                let fx = (k.w(f64::hypot(x + e, y)) - k.w(f64::hypot(x - e, y))) / (2.0 * e);
                let fy = (k.w(f64::hypot(x, y + e)) - k.w(f64::hypot(x, y - e))) / (2.0 * e);
                let g = k.dw_over_r(r);
                assert!((g * x - fx).abs() < 1e-7 && (g * y - fy).abs() < 1e-7);
            }
        }
    }
}
