//! The kernel mass behind walls, Γ_i, and its exact gradient: the paper's B1 written as
//! Kulasegaram et al.'s (2004) wall renormalisation γ_i = 1 − Γ_i, so that the height
//! h_i = S_i / γ_i (S_i the sum over the neighbours i sees) enters the energy, and the wall
//! force is the derivative of the same quadrature that computes Γ (design.md §4, B1/B2;
//! prebalanced.md §2).
//!
//! Γ_i is the part of particle i's kernel that lies beyond the first wall along each ray from
//! p_i: in polar coordinates about p_i,
//!
//! ```text
//! Γ = ∫ G(r_wall(θ) / l) dθ,      G(q) = ∫_q^1 W₁(u) u du,
//! ```
//!
//! with W₁ the kernel at unit support and r_wall(θ) the distance to the first wall segment the
//! ray at angle θ meets (G = 0 where it meets none within the support). Along a ray through a
//! straight segment at line distance d with foot direction φ, r_wall = d / cos(θ − φ). The
//! angles are cut at every segment end seen from p_i; in each piece one segment is in front
//! (walls do not cross), and its piece has a closed form: G is a polynomial in q, so the piece
//! is a sum of ∫ secᵏ τ dτ, known at its two ends ([`WallMass::gamma`]). So corners, thin
//! walls, islands, acute spikes and segments behind one another (a peninsula seen across a
//! bay) are handled alike, and overlapping shadows are never counted twice.
//!
//! Every quantity is carried as a [`Dual`](crate::dual::Dual) number in (x, y, l), so the
//! gradient ∇Γ and the support derivative ∂Γ/∂l are the exact derivatives of the quadrature
//! (forward-mode automatic differentiation), not a second approximation: the wall force is
//! then exactly the gradient of the energy that the height defines (checked by finite
//! differences in the tests). By the divergence theorem ∇Γ = −Λ n along a long straight
//! wall, with Λ = ∫ W dS the paper's line integral (B2).

use crate::kernel::{Kernel, KernelKind};
use std::f64::consts::PI;

/// Numbers with their derivatives with respect to (x, y, l).
type Dual = crate::dual::Dual<3>;

/// Most wall segments one particle's Γ integrates over; beyond that the nearest are kept (a
/// support holds more only where the wall is resolved far below the particle spacing).
pub const MAX_SEGMENTS: usize = 64;

/// `x.rem_euclid(2π)`, bit for bit, without the division where one turn suffices: the angles
/// here lie within (−2π, 4π), and `%` (a software fmod) was a third of Γ's time.
#[inline]
fn turn(x: f64) -> f64 {
    const T: f64 = 2.0 * PI;
    if (0.0..T).contains(&x) {
        x
    } else if (T..2.0 * T).contains(&x) {
        // Exact (Sterbenz: T ≤ x < 2T), as fmod is.
        x - T
    } else if x < 0.0 && x > -T {
        // x % T = x here, and rem_euclid adds T.
        x + T
    } else {
        x.rem_euclid(T)
    }
}

/// A wall segment as Γ's quadrature sees it from the particle: the dual angles of its two
/// ends (counter-clockwise order as seen from p), its line distance d and the direction φ of
/// the perpendicular from p to its line, with its angular interval [lo, lo + width) packed
/// for the search for the segment in front, and its distance from p (m), which decides
/// whether it is within a support.
#[derive(Clone, Copy)]
struct Seg {
    lo: Dual,
    hi: Dual,
    d: Dual,
    phi: Dual,
    arc: [f64; 2],
    dist: f64,
}

/// One piece of the support between two neighbouring cuts, as far as it does not depend on
/// the support: the segment in front along its middle ray (`usize::MAX`: none), that
/// piece's ends in τ = θ − φ (φ that segment's, moved by whole turns next to the piece),
/// and, once computed, the angle integrals at those ends.
#[derive(Clone, Copy)]
struct Piece {
    front: usize,
    w: [Dual; 2],
    ints: [Option<[Dual; 8]>; 2],
}

/// Γ's working lists, one set per worker thread, reused from call to call: as arrays of
/// [`MAX_SEGMENTS`] on the stack they were zeroed on every call (15 KB; 6.9 of the 24 million
/// instructions a step the variational walls added to a 2·10⁴-particle lake in a circle).
/// A particle's Newton sweeps ask Γ at the same point for two or three supports, and what
/// depends on the point only (the end angles, the pieces, their angle integrals) is kept
/// here between those calls ([`WallMass::gamma_at_supports`]).
struct Scratch {
    /// Every segment offered, prepared (`None`: it can hide nothing from anywhere).
    prep: Vec<Option<Seg>>,
    /// The indices into `prep` of the segments that hide part of the support.
    kept: Vec<usize>,
    /// `kept` of the pieces below, to tell when they can be reused.
    pieces_for: Vec<usize>,
    /// The breakpoints: every kept end's angle in [0, 2π), with its dual, sorted.
    cuts: Vec<(f64, Dual)>,
    /// One per cut: the piece from it to the next.
    pieces: Vec<Option<Piece>>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = const {
        std::cell::RefCell::new(Scratch {
            prep: Vec::new(),
            kept: Vec::new(),
            pieces_for: Vec::new(),
            cuts: Vec::new(),
            pieces: Vec::new(),
        })
    };
}

/// The smallest γ = 1 − Γ used: a particle pressed into an acute corner keeps a finite height.
pub const MIN_GAMMA: f64 = 0.1;

/// Γ and its derivatives at one particle: value, ∂Γ/∂x, ∂Γ/∂y (1/m) and ∂Γ/∂l (1/m), at the
/// support `l` they were computed for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gamma {
    /// Kernel mass behind the walls (dimensionless, in [0, 1 − MIN_GAMMA]).
    pub value: f64,
    /// ∇Γ (1/m).
    pub grad: [f64; 2],
    /// ∂Γ/∂l (1/m).
    pub dl: f64,
    /// The support they are for (m).
    pub l: f64,
}

impl Gamma {
    /// γ = 1 − Γ, the fraction of the kernel in the water.
    #[inline]
    pub fn gamma(&self) -> f64 {
        1.0 - self.value
    }

    /// Γ carried to the support `l` to first order, Γ + ∂Γ/∂l (l − l_Γ): what the Newton sweeps
    /// on the support use within a step (the support moves by a fraction of a per cent a
    /// step, and not at all at rest), instead of integrating again.
    #[inline]
    pub fn at_support(&self, l: f64) -> Gamma {
        let value = (self.value + self.dl * (l - self.l)).clamp(0.0, 1.0 - MIN_GAMMA);
        Gamma { value, l, ..*self }
    }
}

/// The radial tail G(q) = ∫_q^1 W₁(u) u du of a 2D kernel at unit support, with
/// G'(q) = −q W₁(q); both vanish for q ≥ 1, and ∫₀^{2π} G(0) dθ = 1. G is a polynomial in q
/// (two pieces for the cubic spline, split at q = ½), so the kernel mass behind a straight
/// segment has a closed form (see [`WallMass::gamma`]).
#[derive(Debug, Clone, Copy)]
pub struct WallMass {
    /// Coefficients of q⁰ … q⁷ below `split`.
    low: [f64; 8],
    /// Coefficients of q⁰ … q⁷ from `split` to 1.
    high: [f64; 8],
    split: f64,
}

/// The coefficients of c · (a + b q)^n in powers of q, added into `out`.
fn add_binomial(out: &mut [f64; 8], c: f64, a: f64, b: f64, n: usize) {
    let mut binom = 1.0;
    for (k, o) in out.iter_mut().enumerate().take(n + 1) {
        *o += c * binom * a.powi((n - k) as i32) * b.powi(k as i32);
        binom = binom * (n - k) as f64 / (k + 1) as f64;
    }
}

/// An end of an integration interval in τ = θ − φ: an angle, or the edge of the support
/// (c sec τ = 1), where cos τ = c is known exactly; computing it as cos(acos c) would lose
/// the relative precision of c for a particle close to its wall.
#[derive(Debug, Clone, Copy)]
enum End {
    /// τ itself.
    At(Dual),
    /// τ = −acos c.
    SupportLow,
    /// τ = +acos c.
    SupportHigh,
}

impl End {
    /// (τ, sin τ, cos τ).
    fn angle(self, c: Dual) -> (Dual, Dual, Dual) {
        match self {
            End::At(t) => (t, t.sin(), t.cos()),
            End::SupportLow | End::SupportHigh => {
                let sin = (Dual::c(1.0) - c * c).sqrt();
                let t = c.acos();
                if matches!(self, End::SupportLow) {
                    (-t, -sin, c)
                } else {
                    (t, sin, c)
                }
            }
        }
    }

    fn value(self, c: f64) -> f64 {
        match self {
            End::At(t) => t.v,
            End::SupportLow => -c.acos(),
            End::SupportHigh => c.acos(),
        }
    }
}

impl WallMass {
    /// For the kernel function of `kernel` (its support is given per call).
    pub fn new(kernel: &Kernel) -> WallMass {
        match kernel.kind() {
            KernelKind::Wendland => {
                // W₁(u) = (7/π)(1 − u)⁴(1 + 4u); with s = 1 − u the integrand u W₁ is
                // (7/π)(5s⁴ − 9s⁵ + 4s⁶), so G = (7/π)(s⁵ − 1.5 s⁶ + (4/7) s⁷) at s = 1 − q.
                let mut g = [0.0; 8];
                let c = 7.0 / PI;
                add_binomial(&mut g, c, 1.0, -1.0, 5);
                add_binomial(&mut g, -1.5 * c, 1.0, -1.0, 6);
                add_binomial(&mut g, 4.0 / 7.0 * c, 1.0, -1.0, 7);
                WallMass {
                    low: g,
                    high: g,
                    split: 1.0,
                }
            }
            KernelKind::CubicSpline => {
                // W₁(u) = σ(1 − 6u² + 6u³) below u = ½ and 2σ(1 − u)³ above, σ = 40/(7π):
                // G = 2σ(s⁴/4 − s⁵/5) above ½ (s = 1 − q), and below it
                // G(½) + σ(F(½) − F(q)) with F(u) = u²/2 − 1.5u⁴ + 1.2u⁵.
                let sigma = 40.0 / (7.0 * PI);
                let mut high = [0.0; 8];
                add_binomial(&mut high, 0.5 * sigma, 1.0, -1.0, 4);
                add_binomial(&mut high, -0.4 * sigma, 1.0, -1.0, 5);
                let f_half = 0.125 - 1.5 * 0.0625 + 1.2 * 0.03125;
                let mut low = [0.0; 8];
                low[0] = sigma * (0.018_75 + f_half);
                low[2] = -0.5 * sigma;
                low[4] = 1.5 * sigma;
                low[5] = -1.2 * sigma;
                WallMass {
                    low,
                    high,
                    split: 0.5,
                }
            }
        }
    }

    /// G(q) and G'(q).
    pub fn tail(&self, q: f64) -> (f64, f64) {
        if q >= 1.0 {
            return (0.0, 0.0);
        }
        let q = q.max(0.0);
        let c = if q < self.split {
            &self.low
        } else {
            &self.high
        };
        let (mut g, mut dg) = (0.0, 0.0);
        for k in (0..8).rev() {
            g = g * q + c[k];
            if k > 0 {
                dg = dg * q + k as f64 * c[k];
            }
        }
        (g, dg)
    }

    /// ∫ secᵏ τ dτ for k = 0 … 7 at the end `e` (an antiderivative, so a piece is the
    /// difference at its two ends): ∫ sec⁰ = τ, ∫ sec = ln((1 + sin τ)/cos τ) and
    /// ∫ secᵏ = secᵏ⁻² tan/(k − 1) + (k − 2)/(k − 1) ∫ secᵏ⁻². At an angle [`End::At`] it
    /// does not depend on the support.
    fn integrals(e: End, c: Dual) -> [Dual; 8] {
        let (t, s, co) = e.angle(c);
        let sec = Dual::c(1.0) / co;
        let tan = s * sec;
        let mut i = [Dual::c(0.0); 8];
        i[0] = t;
        i[1] = ((s + 1.0) / co).ln();
        let mut p = Dual::c(1.0);
        for k in 2..8 {
            i[k] = p * tan * (1.0 / (k - 1) as f64) + i[k - 2] * ((k - 2) as f64 / (k - 1) as f64);
            p = p * sec;
        }
        i
    }

    /// ∫ G(c sec τ) dτ between the ends whose [`WallMass::integrals`] are `a` and `b`, for
    /// one polynomial piece `g`: Σ_k g_k c^k (b_k − a_k). Exact: a segment's kernel mass
    /// needs no quadrature.
    fn piece(g: &[f64; 8], c: Dual, a: &[Dual; 8], b: &[Dual; 8]) -> Dual {
        let mut total = Dual::c(0.0);
        let mut ck = Dual::c(1.0);
        for k in 0..8 {
            if g[k] != 0.0 {
                total = total + ck * (b[k] - a[k]) * g[k];
            }
            ck = ck * c;
        }
        total
    }

    /// Γ at `p` for support `l`, over the wall segments `segs` (those within `l` of `p`;
    /// more than [`MAX_SEGMENTS`] are cut to the nearest). A segment on (or within 1e-6 l of)
    /// whose line `p` lies hides nothing and is skipped.
    pub fn gamma(&self, segs: &[[[f64; 2]; 2]], p: [f64; 2], l: f64) -> Gamma {
        let segs = segs
            .iter()
            .take(MAX_SEGMENTS)
            .map(|&s| (s, f64::NEG_INFINITY));
        self.gamma_at_supports(segs, p, |at| at(l, l))
    }

    /// Γ at `p` for any supports `f` asks (`f` gets a function from (l, reach) to Γ), over
    /// the segments of `segs` whose distance from `p` (the second of each pair, m) is below
    /// `reach`: at each l the result is bit for bit [`WallMass::gamma`] over those segments
    /// in the same order. What depends on the point only (each segment's end
    /// angles, foot and φ, the pieces between the cuts, the segment in front of each, the
    /// angle integrals at their ends) is computed once: a particle's support sweeps ask
    /// Γ at one point for three supports, which differ by a fraction of a per cent and
    /// usually keep the same segments.
    pub fn gamma_at_supports<R>(
        &self,
        segs: impl IntoIterator<Item = ([[f64; 2]; 2], f64)>,
        p: [f64; 2],
        f: impl FnOnce(&mut dyn FnMut(f64, f64) -> Gamma) -> R,
    ) -> R {
        SCRATCH.with_borrow_mut(|scratch| {
            Self::prepare(scratch, segs, p);
            f(&mut |l, reach| self.gamma_in(scratch, l, reach))
        })
    }

    /// Each segment's end angles, foot and φ as seen from `p`, into `prep`.
    fn prepare(
        scratch: &mut Scratch,
        segs: impl IntoIterator<Item = ([[f64; 2]; 2], f64)>,
        p: [f64; 2],
    ) {
        let (x, y) = (Dual::var(p[0], 0), Dual::var(p[1], 1));
        scratch.prep.clear();
        scratch.pieces_for.clear();
        scratch.pieces.clear();
        scratch.cuts.clear();
        for ([a, b], dist) in segs {
            let (ax, ay) = (Dual::c(a[0]) - x, Dual::c(a[1]) - y);
            let (bx, by) = (Dual::c(b[0]) - x, Dual::c(b[1]) - y);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len = ex.hypot(ey);
            if len == 0.0 {
                scratch.prep.push(None);
                continue;
            }
            let cross = ax * by - ay * bx;
            // A tolerance, so the ends' distances need no `hypot` (which guards against an
            // overflow no coordinate here comes near, at ten times a square root's cost).
            let r = |u: f64, v: f64| (u * u + v * v).sqrt();
            if cross.v.abs() <= 1e-12 * len * (r(ax.v, ay.v) + r(bx.v, by.v)) {
                scratch.prep.push(None);
                continue;
            }
            let (ta, tb) = (ay.atan2(ax), by.atan2(bx));
            let (lo, hi) = if cross.v > 0.0 { (ta, tb) } else { (tb, ta) };
            let lo_v = turn(lo.v);
            let width = turn(hi.v - lo.v);
            // The foot of the perpendicular, F = A − (A·u) u with u the unit direction.
            let (ux, uy) = (ex / len, ey / len);
            let t = ax * ux + ay * uy;
            let (fx, fy) = (ax - t * ux, ay - t * uy);
            let d = (fx * fx + fy * fy).sqrt();
            scratch.prep.push(Some(Seg {
                lo,
                hi,
                d,
                phi: fy.atan2(fx),
                arc: [lo_v, width],
                dist,
            }));
        }
    }

    fn gamma_in(&self, scratch: &mut Scratch, l: f64, reach: f64) -> Gamma {
        let Scratch {
            prep,
            kept,
            pieces_for,
            cuts,
            pieces,
        } = scratch;
        let ll = Dual::var(l, 2);
        // Beyond the support no mass; a segment seen edge-on (p within 1e-6 l of its line)
        // shadows a sliver of angle ~ d/l, whose closed form loses all its digits.
        kept.clear();
        kept.extend(prep.iter().enumerate().filter_map(|(k, s)| {
            s.filter(|s| s.dist < reach && s.d.v < l && s.d.v >= 1e-6 * l)
                .map(|_| k)
        }));
        let seg = |k: usize| prep[kept[k]].as_ref().expect("kept segments are prepared");
        if kept != pieces_for {
            pieces_for.clone_from(kept);
            // The breakpoints: every end's angle, with its dual, sorted by value in [0, 2π).
            cuts.clear();
            for k in 0..kept.len() {
                let s = seg(k);
                for a in [s.lo, s.hi] {
                    let v = turn(a.v);
                    cuts.push((v, a + (v - a.v)));
                }
            }
            cuts.sort_by(|a, b| a.0.total_cmp(&b.0));
            pieces.clear();
            pieces.resize(cuts.len(), None);
        }
        let m = cuts.len();
        let mut total = Dual::c(0.0);
        for k in 0..m {
            let (v0, a0) = cuts[k];
            let (v1, a1) = if k + 1 < m {
                cuts[k + 1]
            } else {
                (cuts[0].0 + 2.0 * PI, cuts[0].1 + 2.0 * PI)
            };
            if v1 - v0 <= 1e-14 {
                continue;
            }
            let piece = pieces[k].get_or_insert_with(|| {
                let mid = 0.5 * (v0 + v1);
                // The segment in front along the middle ray of this piece.
                let (mut front, mut r_front) = (usize::MAX, f64::INFINITY);
                for j in 0..kept.len() {
                    let s = seg(j);
                    let [lo_v, width] = s.arc;
                    if turn(mid - lo_v) >= width {
                        continue;
                    }
                    let c = (mid - s.phi.v).cos();
                    if c <= 0.0 {
                        continue;
                    }
                    let r = s.d.v / c;
                    if r < r_front {
                        (front, r_front) = (j, r);
                    }
                }
                if front == usize::MAX {
                    return Piece {
                        front,
                        w: [Dual::c(0.0); 2],
                        ints: [None; 2],
                    };
                }
                // φ moved by whole turns next to this piece.
                let s = seg(front);
                let turns = ((mid - s.phi.v) / (2.0 * PI)).round() * 2.0 * PI;
                let phi = s.phi + turns;
                Piece {
                    front,
                    w: [a0 - phi, a1 - phi],
                    ints: [None; 2],
                }
            });
            if piece.front == usize::MAX {
                continue;
            }
            let s = seg(piece.front);
            // In τ = θ − φ the ray meets the line at d sec τ: the piece is ∫ G(c sec τ) dτ
            // over the part of [a0, a1] within the support, |τ| < acos c (c = d/l), split
            // where c sec τ = ½ for a kernel of two polynomial pieces.
            let c = s.d / ll;
            let alpha = c.v.acos();
            let [w0, w1] = piece.w;
            let u0 = if w0.v > -alpha {
                End::At(w0)
            } else {
                End::SupportLow
            };
            let u1 = if w1.v < alpha {
                End::At(w1)
            } else {
                End::SupportHigh
            };
            if u1.value(c.v) <= u0.value(c.v) {
                continue;
            }
            // The integrals at an end: kept with the piece where the end is one of its own
            // (the same dual; ±β depends on l, so never matches).
            let same = |a: Dual, b: Dual| a.v == b.v && a.d == b.d;
            let mut ints = |e: End| -> [Dual; 8] {
                match e {
                    End::At(w) if same(w, w0) => {
                        *piece.ints[0].get_or_insert_with(|| Self::integrals(e, c))
                    }
                    End::At(w) if same(w, w1) => {
                        *piece.ints[1].get_or_insert_with(|| Self::integrals(e, c))
                    }
                    _ => Self::integrals(e, c),
                }
            };
            let mass = if self.split < 1.0 && 2.0 * c.v < 1.0 {
                let beta = (c * 2.0).acos();
                let (lo, hi) = (End::At(-beta), End::At(beta));
                let mut sum = Dual::c(0.0);
                let (v0, v1) = (u0.value(c.v), u1.value(c.v));
                // (−β, β) is the inner, low piece; the rest is the outer one.
                let i0 = if v0 > -beta.v { u0 } else { lo };
                let i1 = if v1 < beta.v { u1 } else { hi };
                if i1.value(c.v) > i0.value(c.v) {
                    sum = sum + Self::piece(&self.low, c, &ints(i0), &ints(i1));
                }
                if v0 < -beta.v {
                    let e1 = if v1 < -beta.v { u1 } else { lo };
                    sum = sum + Self::piece(&self.high, c, &ints(u0), &ints(e1));
                }
                if v1 > beta.v {
                    let e0 = if v0 > beta.v { u0 } else { hi };
                    sum = sum + Self::piece(&self.high, c, &ints(e0), &ints(u1));
                }
                sum
            } else {
                Self::piece(&self.high, c, &ints(u0), &ints(u1))
            };
            // A piece's ends are shared with its neighbours, so along one wall the boundary
            // terms of the derivative cancel; they remain at a wall's tip, as they must.
            total = total + mass;
        }
        if total.v > 1.0 - MIN_GAMMA {
            return Gamma {
                value: 1.0 - MIN_GAMMA,
                grad: [0.0; 2],
                dl: 0.0,
                l,
            };
        }
        Gamma {
            value: total.v,
            grad: [total.d[0], total.d[1]],
            dl: total.d[2],
            l,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `turn` is `rem_euclid(2π)` bit for bit: at the edges of its fast paths (0, ±2π, 4π and
    /// their neighbours), at ±0, and over a million angles spread over (−8π, 8π).
    #[test]
    fn turn_is_rem_euclid() {
        let t = 2.0 * PI;
        let mut xs = vec![
            0.0,
            -0.0,
            t,
            -t,
            2.0 * t,
            -2.0 * t,
            PI,
            -PI,
            1e-300,
            -1e-300,
        ];
        for e in [0.0, t, -t, 2.0 * t] {
            xs.push(f64::from_bits(e.to_bits() + 1));
            xs.push(f64::from_bits(e.to_bits().saturating_sub(1)));
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..1_000_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            xs.push((state >> 11) as f64 / (1u64 << 53) as f64 * 4.0 * t - 2.0 * t);
        }
        for x in xs {
            assert_eq!(turn(x).to_bits(), x.rem_euclid(t).to_bits(), "x = {x:e}");
        }
    }

    fn wm() -> (WallMass, Kernel) {
        let k = Kernel::new(KernelKind::Wendland, 0.5);
        (WallMass::new(&k), k)
    }

    /// The kernel mass outside `inside` (a predicate for the water), by a 2400² midpoint
    /// sum over the support square.
    fn brute(k: &Kernel, p: [f64; 2], inside: impl Fn(f64, f64) -> bool) -> f64 {
        let l = k.support();
        let n = 2400;
        let h = 2.0 * l / n as f64;
        let mut dry = 0.0;
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (
                    p[0] - l + (i as f64 + 0.5) * h,
                    p[1] - l + (j as f64 + 0.5) * h,
                );
                if !inside(x, y) {
                    dry += k.w((x - p[0]).hypot(y - p[1])) * h * h;
                }
            }
        }
        dry
    }

    #[test]
    fn tails_integrate_the_kernels() {
        for kind in [KernelKind::Wendland, KernelKind::CubicSpline] {
            let k = Kernel::new(kind, 0.5);
            let wm = WallMass::new(&k);
            // G(0) · 2π is the whole kernel; G' = −q W₁(q).
            assert!((wm.tail(0.0).0 * 2.0 * PI - 1.0).abs() < 1e-14, "{kind:?}");
            for q in [0.1, 0.3, 0.5, 0.7, 0.95] {
                let e = 1e-6;
                let fd = (wm.tail(q + e).0 - wm.tail(q - e).0) / (2.0 * e);
                assert!((fd - wm.tail(q).1).abs() < 1e-7, "{kind:?} at {q}");
                assert!((wm.tail(q).1 + q * k.w(q)).abs() < 1e-12, "{kind:?} at {q}");
            }
            assert_eq!(wm.tail(1.0), (0.0, 0.0));
        }
    }

    #[test]
    fn straight_wall_matches_design_values() {
        // design.md §4, Wendland, support 2h: Γ = 0.5, 0.17650, 0.02851, 0.00087 at d/h = 0,
        // 0.5, 1, 1.5 (d = 0 is on the wall, skipped: use a hair off it).
        let (wm, k) = wm();
        let h = k.h();
        for (dh, want) in [(1e-5, 0.5), (0.5, 0.17650), (1.0, 0.02851), (1.5, 0.00087)] {
            let p = [0.3, dh * h];
            let segs = [
                [[-5.0, 0.0], [-1.0, 0.0]],
                [[-1.0, 0.0], [0.2, 0.0]],
                [[0.2, 0.0], [5.0, 0.0]],
            ];
            let g = wm.gamma(&segs, p, k.support());
            assert!((g.value - want).abs() < 1e-5, "d/h {dh}: {}", g.value);
        }
    }

    #[test]
    fn gamma_matches_brute_force_in_hard_geometry() {
        let l = Kernel::new(KernelKind::Wendland, 0.5).support();
        // Water in the quadrant x > 0, y > 0 (a convex domain corner); in three quadrants (a
        // concave corner, the corner of a square island); beyond a thin wall on x = 0 from
        // y = −0.2 up (its tip in the support); a 20° spike of land into the water.
        type Case = (
            &'static str,
            Vec<[[f64; 2]; 2]>,
            Box<dyn Fn(f64, f64) -> bool>,
        );
        let spike = |x: f64, y: f64| !(x > 0.0 && y.abs() < x * (10f64.to_radians()).tan());
        let t10 = 10f64.to_radians().tan();
        let cases: Vec<Case> = vec![
            (
                "domain corner",
                vec![[[3.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 3.0]]],
                Box::new(|x, y| x > 0.0 && y > 0.0),
            ),
            (
                "island corner",
                vec![[[3.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 3.0]]],
                Box::new(|x, y| x < 0.0 || y < 0.0),
            ),
            (
                "thin wall tip",
                vec![[[0.0, -0.2], [0.0, 3.0]]],
                Box::new(|x, y| x > 0.0 || y < -0.2),
            ),
            (
                "spike",
                vec![
                    [[0.0, 0.0], [3.0, 3.0 * t10]],
                    [[3.0, -3.0 * t10], [0.0, 0.0]],
                ],
                Box::new(spike),
            ),
            (
                "peninsula across a bay",
                vec![
                    [[3.0, -0.3], [-3.0, -0.3]],
                    [[0.1, -0.3], [0.1, 0.2]],
                    [[0.1, 0.2], [0.15, 0.2]],
                    [[0.15, 0.2], [0.15, -0.3]],
                ],
                Box::new(|x, y| y > -0.3 && !(x > 0.1 && x < 0.15 && y < 0.2)),
            ),
        ];
        let mut worst: f64 = 0.0;
        for (name, segs, inside) in cases {
            for p in [[0.21, 0.33], [-0.3, 0.12], [0.55, 0.05], [0.4, -0.2]] {
                if !inside(p[0], p[1]) {
                    continue;
                }
                // A thin wall: the water seen from p is on p's side only.
                let seen = |x: f64, y: f64| {
                    inside(x, y)
                        && segs.iter().all(|s| {
                            let o = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
                                (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
                            };
                            !(o(p, [x, y], s[0]) * o(p, [x, y], s[1]) < 0.0
                                && o(s[0], s[1], p) * o(s[0], s[1], [x, y]) < 0.0)
                        })
                };
                for kind in [KernelKind::Wendland, KernelKind::CubicSpline] {
                    let k = Kernel::new(kind, 0.5);
                    let g = WallMass::new(&k).gamma(&segs, p, l).value;
                    let b = brute(&k, p, seen);
                    worst = worst.max((g - b).abs());
                    assert!((g - b).abs() < 2e-5, "{name} {kind:?} at {p:?}: {g} vs {b}");
                }
            }
        }
        println!("largest |Γ − brute force| = {worst:.1e}");
    }

    /// A particle almost on the line of a segment that it sees edge-on (found at the Faroe
    /// coast: 1e-5 m off the line of a 2 km segment) gives a finite Γ, equal to its value just
    /// off that line.
    /// Γ at several supports from one prepared point, each over the segments within its
    /// reach, is Γ integrated afresh over those segments, bit for bit, in any order of the
    /// supports (the pieces and their integrals kept between calls must not leak).
    #[test]
    fn several_supports_at_one_point_are_fresh_integrations() {
        // A jagged coast of 40 segments round p, some beyond every support tried.
        let p = [0.03, -0.02];
        let mut rnd = crate::testing::uniform(7);
        let ring: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let a = 2.0 * PI * k as f64 / 40.0;
                let r = 0.25 + 0.7 * rnd();
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let segs: Vec<[[f64; 2]; 2]> = (0..40).map(|k| [ring[k], ring[(k + 1) % 40]]).collect();
        let dist: Vec<f64> = segs
            .iter()
            .map(|s| crate::geometry::segment_distance(p, s[0], s[1]))
            .collect();
        for kind in [KernelKind::Wendland, KernelKind::CubicSpline] {
            let wm = WallMass::new(&Kernel::new(kind, 0.5));
            let tries = [
                (0.8, 0.9),
                (0.8, 0.8),
                (0.85, 0.85),
                (0.6, 1.2),
                (0.8, 0.8),
                (1.1, 1.1),
            ];
            let fresh = |l: f64, reach: f64| {
                let within: Vec<_> = (0..40)
                    .filter(|&k| dist[k] < reach)
                    .map(|k| segs[k])
                    .collect();
                wm.gamma(&within, p, l)
            };
            // (Fresh integrations use the same per-thread scratch: after, not during.)
            let kept: Vec<Gamma> =
                wm.gamma_at_supports((0..40).map(|k| (segs[k], dist[k])), p, |at| {
                    tries.iter().map(|&(l, reach)| at(l, reach)).collect()
                });
            let mut massive = 0;
            for (&(l, reach), g) in tries.iter().zip(&kept) {
                assert_eq!(*g, fresh(l, reach), "{kind:?}, l = {l}, reach = {reach}");
                massive += usize::from(g.value > 0.01);
            }
            assert!(
                massive >= 4,
                "{kind:?}: the coast is in reach of the supports"
            );
        }
    }

    #[test]
    fn a_segment_seen_edge_on_gives_a_finite_mass() {
        let (wm, k) = wm();
        let l = k.support();
        let segs = vec![[[0.5, 0.0], [3.0, 0.0]], [[3.0, 0.0], [3.0, 3.0]]];
        for off in [1e-5, 1e-9, 1e-12] {
            let g = wm.gamma(&segs, [0.0, off], l);
            let far = wm.gamma(&segs, [0.0, 1e-3], l);
            assert!(
                g.value.is_finite() && g.grad.iter().all(|v| v.is_finite()),
                "{off}"
            );
            assert!(
                (g.value - far.value).abs() < 1e-3,
                "{off}: {} {}",
                g.value,
                far.value
            );
        }
    }

    #[test]
    fn gradient_is_the_exact_derivative_of_the_quadrature() {
        let (wm, k) = wm();
        let segs = vec![
            [[3.0, 0.0], [0.0, 0.0]],
            [[0.0, 0.0], [0.1, 0.7]],
            [[0.1, 0.7], [-0.6, 1.4]],
            [[0.9, 0.2], [1.0, 0.9]],
        ];
        let l = k.support();
        for p in [[0.4, 0.3], [0.8, 0.5], [0.2, 0.45], [1.3, 0.6]] {
            let g = wm.gamma(&segs, p, l);
            let e = 1e-6;
            let f = |q: [f64; 2], l: f64| wm.gamma(&segs, q, l).value;
            let fx = (f([p[0] + e, p[1]], l) - f([p[0] - e, p[1]], l)) / (2.0 * e);
            let fy = (f([p[0], p[1] + e], l) - f([p[0], p[1] - e], l)) / (2.0 * e);
            let fl = (f(p, l + e) - f(p, l - e)) / (2.0 * e);
            for (a, b) in [(g.grad[0], fx), (g.grad[1], fy), (g.dl, fl)] {
                assert!((a - b).abs() < 1e-6 * (1.0 + b.abs()), "{p:?}: {a} vs {b}");
            }
        }
    }
}
