//! Forward-mode automatic differentiation: a number carried with its derivatives with
//! respect to N independent variables. The wall integrals (`step::wall_mass`) and the smooth
//! visibility through walls (`step::boundary`) are written once, as ordinary arithmetic on
//! these numbers, and their exact gradients come out with the values: the forces are then the
//! exact derivatives of the quantities the heights are built from.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number with its derivatives with respect to N variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// The derivatives.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant.
    #[inline]
    pub const fn c(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }

    /// The independent variable number `k` at value `v`.
    #[inline]
    pub fn var(v: f64, k: usize) -> Self {
        let mut d = [0.0; N];
        d[k] = 1.0;
        Dual { v, d }
    }

    /// f(self) given f's value `v` and derivative `dv` at self.
    #[inline]
    pub fn chain(self, v: f64, dv: f64) -> Self {
        Dual {
            v,
            d: self.d.map(|x| x * dv),
        }
    }

    /// √x.
    #[inline]
    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, if s > 0.0 { 0.5 / s } else { 0.0 })
    }

    /// cos x.
    #[inline]
    pub fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }

    /// sin x.
    #[inline]
    pub fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }

    /// ln x.
    #[inline]
    pub fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }

    /// acos x, for |x| < 1.
    #[inline]
    pub fn acos(self) -> Self {
        let s = (1.0 - self.v * self.v).max(1e-300).sqrt();
        self.chain(self.v.acos(), -1.0 / s)
    }

    /// |x| (derivative 0 at 0).
    #[inline]
    pub fn abs(self) -> Self {
        if self.v < 0.0 { -self } else { self }
    }

    /// atan2(y = self, x).
    #[inline]
    pub fn atan2(self, x: Self) -> Self {
        let r2 = self.v * self.v + x.v * x.v;
        let (gy, gx) = (x.v / r2, -self.v / r2);
        let mut d = [0.0; N];
        for ((dk, a), b) in d.iter_mut().zip(&self.d).zip(&x.d) {
            *dk = gy * a + gx * b;
        }
        Dual {
            v: self.v.atan2(x.v),
            d,
        }
    }

    /// The one of `self` and `o` with the smaller value (its derivatives with it).
    #[inline]
    pub fn min(self, o: Self) -> Self {
        if o.v < self.v { o } else { self }
    }

    /// The one with the larger value.
    #[inline]
    pub fn max(self, o: Self) -> Self {
        if o.v > self.v { o } else { self }
    }

    /// The C¹ smoothstep 3x² − 2x³ of x clamped to [0, 1].
    #[inline]
    pub fn smoothstep(self) -> Self {
        if self.v <= 0.0 {
            return Dual::c(0.0);
        }
        if self.v >= 1.0 {
            return Dual::c(1.0);
        }
        let x = self.v;
        self.chain(x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x))
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (dk, b) in d.iter_mut().zip(&o.d) {
            *dk += b;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (dk, b) in d.iter_mut().zip(&o.d) {
            *dk -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for ((dk, a), b) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *dk = a * o.v + self.v * b;
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        let mut d = [0.0; N];
        for ((dk, a), b) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *dk = (a - q * b) * inv;
        }
        Dual { v: q, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: f64) -> Self {
        Dual {
            v: self.v + o,
            ..self
        }
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: f64) -> Self {
        Dual {
            v: self.v - o,
            ..self
        }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: f64) -> Self {
        Dual {
            v: self.v * o,
            d: self.d.map(|x| x * o),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let f = |x: Dual<2>, y: Dual<2>| {
            ((x * y).sin() + (x / (y + 2.0)).sqrt().ln() - y.atan2(x).cos() * (x - y).abs())
                * ((x * 0.3).smoothstep() + 1.0)
        };
        let (x0, y0) = (0.7, -0.4);
        let r = f(Dual::var(x0, 0), Dual::var(y0, 1));
        let e = 1e-6;
        let v = |x: f64, y: f64| f(Dual::c(x), Dual::c(y)).v;
        let fx = (v(x0 + e, y0) - v(x0 - e, y0)) / (2.0 * e);
        let fy = (v(x0, y0 + e) - v(x0, y0 - e)) / (2.0 * e);
        assert!(
            (r.d[0] - fx).abs() < 1e-8 && (r.d[1] - fy).abs() < 1e-8,
            "{r:?} {fx} {fy}"
        );
    }
}
