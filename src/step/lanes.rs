//! The force walk's pairs taken once, and the support sweeps' gather and sums, four at a time
//! with AVX2 (x86-64, detected at run time), in open water with the Wendland C2 kernel in 2D
//! (the default). The sweeps' part ([`Avx2::gather`], [`Avx2::wendland_sums`]) keeps the same
//! rule, each lane the scalar loop's operations, the sums added in the scalar loop's order.
//!
//! A cell run is a span of consecutive particle indices, so four candidates j are four
//! neighbouring entries of each column: plain vector loads, no gathers, and for the pairs
//! taken once (`step::pressure`), j's sums are four neighbouring entries too. Each lane does
//! the scalar walk's operations in the scalar walk's order (a product for a product, no
//! fused multiply-add, the same comparisons for the supports' max and the kernel's cut), and
//! particle i's own sums take the lanes one after another in the walk's order, so the result
//! is the scalar walk's bit for bit. Lanes beyond every support (about two candidates in
//! three) are masked off, not branched around.
//!
//! The rare cases stay scalar: a chunk with two particles at one point, a pair within the
//! repulsion's range or a particle that holds a wall view is handed back to the scalar walk
//! whole, before anything is written. Particles that hold a view or walk across a periodic
//! seam, the bore sensor's viscosity and the other kernels never reach here.

use crate::kernel::{Factors, Kernel};
use crate::step::boundary::WallViews;
use crate::step::forces::{SHOCK_CAP, ViscousPairs};
use std::sync::atomic::{AtomicU64, Ordering};

/// What the lanes read: the particles' columns and the pair terms' constants.
#[derive(Clone, Copy)]
pub(crate) struct Lanes<'a> {
    // The columns (m, m, m, m³, m/s², m/s, m/s, m): x, y, l, V, c, u, v, h.
    x: &'a [f64],
    y: &'a [f64],
    l: &'a [f64],
    vol: &'a [f64],
    coef: &'a [f64],
    u: &'a [f64],
    v: &'a [f64],
    h: &'a [f64],
    /// Each particle's kernel factors, or one set for all.
    kf: &'a [Factors],
    viscous: Option<Viscous<'a>>,
    /// The repulsion's pair range r_c (m): pairs closer go to the scalar walk (which adds
    /// its term, zero or not).
    pair_range: f64,
    /// The wall views, where the scene has walls: a chunk with a particle that holds one
    /// goes to the scalar walk.
    views: Option<&'a WallViews>,
}

/// E5's pair constants ([`crate::step::forces::Viscosity`]) as the lanes take them.
#[derive(Clone, Copy)]
struct Viscous<'a> {
    mu: f64,
    alpha: f64,
    beta: f64,
    q: f64,
    /// ½ g, as the scalar term forms it.
    half_g: f64,
    /// The kernel's lattice factor on σ.
    norm: f64,
    largest: Option<&'a AtomicU64>,
}

/// Particle i's side of its pairs, the same for all its chunks.
#[derive(Clone, Copy)]
pub(crate) struct Side {
    // Particle i's x, y, l, V, c, u, v, h and kernel factors.
    x: f64,
    y: f64,
    l: f64,
    vol: f64,
    coef: f64,
    u: f64,
    v: f64,
    h: f64,
    kf: Factors,
}

impl<'a> Lanes<'a> {
    /// The lanes for a walk over `kernel` with these columns, or None where they do not apply
    /// (no AVX2, another kernel than 2D Wendland C2, the bore sensor's viscosity).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kernel: &Kernel,
        cols: [&'a [f64]; 8],
        kf: &'a [Factors],
        viscous: Option<&'a ViscousPairs<'a>>,
        pair_range: f64,
        views: Option<&'a WallViews>,
    ) -> Option<Lanes<'a>> {
        Avx2::detect()?;
        if kernel.shape() != crate::kernel::ShapeKind::Wendland2 {
            return None;
        }
        let viscous = match viscous {
            None => None,
            Some(vp) if vp.bore.is_some() => return None,
            Some(vp) => Some(Viscous {
                mu: vp.c.mu,
                alpha: vp.c.alpha,
                beta: vp.c.beta,
                q: vp.c.q,
                half_g: 0.5 * vp.c.g,
                norm: vp.kernel.norm(),
                largest: vp.largest,
            }),
        };
        let [x, y, l, vol, coef, u, v, h] = cols;
        Some(Lanes {
            x,
            y,
            l,
            vol,
            coef,
            u,
            v,
            h,
            kf,
            viscous,
            pair_range,
            views,
        })
    }

    /// Particle i's side.
    #[inline(always)]
    pub fn side(&self, i: usize) -> Side {
        Side {
            x: self.x[i],
            y: self.y[i],
            l: self.l[i],
            vol: self.vol[i],
            coef: self.coef[i],
            u: self.u[i],
            v: self.v[i],
            h: self.h[i],
            kf: if self.kf.len() == 1 {
                self.kf[0]
            } else {
                self.kf[i]
            },
        }
    }

    /// The pairs of i (`s`) with j0..j0 + 4, each taken once for both: i's sums into `a`
    /// (pressure x, y, viscous x, y, as the scalar walk keeps them), the four j's into `bx`,
    /// `by` from index `k0` on. False, with nothing written, where a lane needs the scalar
    /// walk (two particles at one point, a pair within the repulsion's range, a j that holds
    /// a wall view; i must hold none).
    #[inline(always)]
    pub fn chunk(
        &self,
        s: &Side,
        j0: usize,
        a: &mut [f64; 4],
        bx: &mut [f64],
        by: &mut [f64],
        k0: usize,
    ) -> bool {
        if self.views.is_some_and(|v| !v.none_among(j0, j0 + 4)) {
            return false;
        }
        let (bx, by) = (&mut bx[k0..k0 + 4], &mut by[k0..k0 + 4]);
        // SAFETY: a `Lanes` exists only where the CPU has AVX2 (`new`).
        #[cfg(target_arch = "x86_64")]
        let taken = unsafe { avx2::chunk(self, s, j0, a, bx, by) };
        #[cfg(all(test, target_arch = "x86_64"))]
        if taken {
            TAKEN.fetch_add(1, Ordering::Relaxed);
        }
        #[cfg(target_arch = "x86_64")]
        return taken;
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (s, j0, a, bx, by);
            unreachable!("lanes are built only on x86-64")
        }
    }
}

/// Proof that the CPU has AVX2, taken once where a pass is set up (not a detection a call):
/// the support sweeps' lanes are its methods.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// The proof, where the CPU has AVX2.
    pub fn detect() -> Option<Avx2> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Avx2(()));
        }
        None
    }

    /// The support sweeps' gather in open water away from periodic seams: pushes (r², r, V_j)
    /// for the particles j in `lo..hi` with r² = |p − p_j|² < `lim2`, in index order, the
    /// list `CellGrid::scan` would push, bit for bit (four candidates' r² and r at a time).
    #[inline(always)]
    pub fn gather(
        self,
        p: [f64; 2],
        (x, y, vol): (&[f64], &[f64], &[f64]),
        (lo, hi): (usize, usize),
        lim2: f64,
        out: &mut Vec<(f64, f64, f64)>,
    ) {
        // SAFETY: `self` proves AVX2 present.
        #[cfg(target_arch = "x86_64")]
        let j = unsafe { avx2::gather(p, (x, y, vol), (lo, hi), lim2, out) };
        #[cfg(not(target_arch = "x86_64"))]
        let j = lo;
        for j in j..hi {
            let (dx, dy) = (p[0] - x[j], p[1] - y[j]);
            let r2 = dx * dx + dy * dy;
            if r2 < lim2 {
                out.push((r2, r2.sqrt(), vol[j]));
            }
        }
    }

    /// The sweep's sums s = Σ V_j W(r_j) and d = Σ V_j (D W + r² W'/r) over the list's entries
    /// with r² < `lim`, for 2D Wendland C2 at factors `f`, added to `sd` in the list's order:
    /// the scalar loop's sums bit for bit (four entries' terms at a time; an entry beyond
    /// `lim` adds +0.0, which leaves a sum that starts at +0.0 unchanged).
    #[inline(always)]
    pub fn wendland_sums(
        self,
        list: &[(f64, f64, f64)],
        f: Factors,
        lim: f64,
        sd: &mut (f64, f64),
    ) {
        // SAFETY: `self` proves AVX2 present.
        #[cfg(target_arch = "x86_64")]
        let k = unsafe { avx2::sums(list, f, lim, sd) };
        #[cfg(not(target_arch = "x86_64"))]
        let k = 0;
        for &(r2, r, vj) in &list[k..] {
            if r2 < lim {
                let (w, dw_r) = <crate::kernel::Wendland2 as crate::kernel::Shape>::w_dw(f, r);
                sd.0 += vj * w;
                sd.1 += vj * (2.0 * w + r2 * dw_r);
            }
        }
    }
}

/// Chunks the lanes took whole, for the tests to see that they ran.
#[cfg(test)]
pub(crate) static TAKEN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;
    use std::f64::consts::PI;

    type V = __m256d;

    #[target_feature(enable = "avx2")]
    fn lt(a: V, b: V) -> V {
        _mm256_cmp_pd::<_CMP_LT_OQ>(a, b)
    }

    #[target_feature(enable = "avx2")]
    fn neg(a: V) -> V {
        _mm256_xor_pd(a, _mm256_set1_pd(-0.0))
    }

    /// Where `m`, a + b; elsewhere a.
    #[target_feature(enable = "avx2")]
    fn add_where(m: V, a: V, b: V) -> V {
        _mm256_blendv_pd(a, _mm256_add_pd(a, b), m)
    }

    /// Wendland C2's W'(r)/r in 2D at factors (σ, 1/h): `Wendland2::dw`, operation for
    /// operation.
    #[target_feature(enable = "avx2")]
    fn dw(sigma: V, inv_h: V, r: V) -> V {
        let q = _mm256_mul_pd(r, inv_h);
        let s = _mm256_mul_pd(_mm256_mul_pd(sigma, inv_h), inv_h);
        let t = _mm256_sub_pd(_mm256_set1_pd(1.0), _mm256_mul_pd(_mm256_set1_pd(0.5), q));
        let m5s = _mm256_mul_pd(_mm256_set1_pd(-5.0), s);
        let v = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(m5s, t), t), t);
        _mm256_and_pd(lt(q, _mm256_set1_pd(2.0)), v)
    }

    #[target_feature(enable = "avx2")]
    fn load(c: &[f64], j0: usize) -> V {
        let c = &c[j0..j0 + 4];
        // SAFETY: four f64s in bounds.
        unsafe { _mm256_loadu_pd(c.as_ptr()) }
    }

    #[target_feature(enable = "avx2")]
    fn lanes(v: V) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: four f64s.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    /// [`super::gather`]'s whole chunks of four; returns where the scalar tail starts.
    #[target_feature(enable = "avx2")]
    pub(super) fn gather(
        p: [f64; 2],
        (x, y, vol): (&[f64], &[f64], &[f64]),
        (lo, hi): (usize, usize),
        lim2: f64,
        out: &mut Vec<(f64, f64, f64)>,
    ) -> usize {
        let (px, py, lim) = (
            _mm256_set1_pd(p[0]),
            _mm256_set1_pd(p[1]),
            _mm256_set1_pd(lim2),
        );
        let mut j = lo;
        while j + 4 <= hi {
            let dx = _mm256_sub_pd(px, load(x, j));
            let dy = _mm256_sub_pd(py, load(y, j));
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let mut m = _mm256_movemask_pd(lt(r2, lim));
            if m != 0 {
                let (r2s, rs) = (lanes(r2), lanes(_mm256_sqrt_pd(r2)));
                while m != 0 {
                    let k = m.trailing_zeros() as usize;
                    out.push((r2s[k], rs[k], vol[j + k]));
                    m &= m - 1;
                }
            }
            j += 4;
        }
        j
    }

    /// [`super::wendland_sums`]' whole chunks of four; returns where the scalar tail starts.
    #[target_feature(enable = "avx2")]
    pub(super) fn sums(
        list: &[(f64, f64, f64)],
        f: Factors,
        lim: f64,
        sd: &mut (f64, f64),
    ) -> usize {
        let b = _mm256_set1_pd;
        let (sigma, inv_h) = (b(f.sigma), b(f.inv_h));
        let s2 = _mm256_mul_pd(_mm256_mul_pd(sigma, inv_h), inv_h);
        let (mut s, mut d) = *sd;
        let chunks = list.len() / 4;
        for c in list.chunks_exact(4) {
            let r2 = _mm256_setr_pd(c[0].0, c[1].0, c[2].0, c[3].0);
            let r = _mm256_setr_pd(c[0].1, c[1].1, c[2].1, c[3].1);
            let vj = _mm256_setr_pd(c[0].2, c[1].2, c[2].2, c[3].2);
            // `Wendland2::w_dw`, operation for operation.
            let q = _mm256_mul_pd(r, inv_h);
            let t = _mm256_max_pd(_mm256_sub_pd(b(1.0), _mm256_mul_pd(b(0.5), q)), b(0.0));
            let t2 = _mm256_mul_pd(t, t);
            let w = _mm256_mul_pd(
                _mm256_mul_pd(_mm256_mul_pd(sigma, t2), t2),
                _mm256_add_pd(_mm256_mul_pd(b(2.0), q), b(1.0)),
            );
            let dw = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(b(-5.0), s2), t2), t);
            let m = lt(r2, b(lim));
            let ts = lanes(_mm256_and_pd(m, _mm256_mul_pd(vj, w)));
            let td = lanes(_mm256_and_pd(
                m,
                _mm256_mul_pd(
                    vj,
                    _mm256_add_pd(_mm256_mul_pd(b(2.0), w), _mm256_mul_pd(r2, dw)),
                ),
            ));
            s = (((s + ts[0]) + ts[1]) + ts[2]) + ts[3];
            d = (((d + td[0]) + td[1]) + td[2]) + td[3];
        }
        *sd = (s, d);
        chunks * 4
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn chunk(
        ln: &Lanes,
        s: &Side,
        j0: usize,
        a: &mut [f64; 4],
        bx: &mut [f64],
        by: &mut [f64],
    ) -> bool {
        let b = _mm256_set1_pd;
        let zero = _mm256_setzero_pd();
        let (lj, li) = (load(ln.l, j0), b(s.l));
        // `near` of the scalar walk: r² < max(l_i, l_j)², with finite_max's comparison
        // (maxpd takes its first operand where it is the greater, else the second).
        let dx = _mm256_sub_pd(b(s.x), load(ln.x, j0));
        let dy = _mm256_sub_pd(b(s.y), load(ln.y, j0));
        let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        let lmax = _mm256_max_pd(li, lj);
        let near = lt(r2, _mm256_mul_pd(lmax, lmax));
        if _mm256_movemask_pd(near) == 0 {
            return true;
        }
        let r = _mm256_sqrt_pd(r2);
        let odd = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(r2, zero),
            lt(r, b(ln.pair_range)),
        );
        if _mm256_movemask_pd(_mm256_and_pd(odd, near)) != 0 {
            return false;
        }
        let vj = load(ln.vol, j0);
        let vi = b(s.vol);
        // The viscous pair (`ViscousPairs::pair` with both sides seen wholly).
        let mut vis = zero;
        let (mut eix, mut eiy, mut ejx, mut ejy) = (zero, zero, zero, zero);
        if let Some(c) = ln.viscous {
            let lij = _mm256_mul_pd(b(0.5), _mm256_add_pd(li, lj));
            vis = _mm256_and_pd(near, lt(r2, _mm256_mul_pd(lij, lij)));
            if _mm256_movemask_pd(vis) != 0 {
                // `Shape::factors` at l̄: h = l̄/2, σ = 7/(4π h²) · norm, 1/h.
                let hh = _mm256_mul_pd(b(0.5), lij);
                let den = _mm256_mul_pd(_mm256_mul_pd(b(4.0 * PI), hh), hh);
                let sigma = _mm256_mul_pd(_mm256_div_pd(b(7.0), den), b(c.norm));
                let inv_h = _mm256_div_pd(b(1.0), hh);
                let hs = _mm256_add_pd(b(s.h), load(ln.h, j0));
                let cw = _mm256_sqrt_pd(_mm256_mul_pd(b(c.half_g), hs));
                let mut nu =
                    _mm256_add_pd(b(c.mu), _mm256_mul_pd(_mm256_mul_pd(b(c.alpha), lij), cw));
                let (uj, vvj) = (load(ln.u, j0), load(ln.v, j0));
                if c.beta > 0.0 || c.q > 0.0 {
                    let w = _mm256_div_pd(
                        _mm256_add_pd(
                            _mm256_mul_pd(_mm256_sub_pd(b(s.u), uj), dx),
                            _mm256_mul_pd(_mm256_sub_pd(b(s.v), vvj), dy),
                        ),
                        r,
                    );
                    let approach = _mm256_and_pd(vis, lt(w, zero));
                    if _mm256_movemask_pd(approach) != 0 {
                        let shock = _mm256_min_pd(
                            _mm256_mul_pd(_mm256_mul_pd(b(c.q), lij), neg(w)),
                            _mm256_mul_pd(_mm256_mul_pd(b(SHOCK_CAP), lij), cw),
                        );
                        let beta =
                            _mm256_mul_pd(_mm256_mul_pd(b(c.beta), lij), _mm256_sub_pd(cw, w));
                        nu = add_where(approach, nu, _mm256_add_pd(beta, shock));
                        if let Some(m) = c.largest {
                            // Non-negative f64s order as their bits: the max of the lanes'
                            // is the max the scalar walk reaches, in any order.
                            let top = lanes(_mm256_and_pd(approach, shock))
                                .into_iter()
                                .fold(0.0, f64::max);
                            if top > f64::from_bits(m.load(Ordering::Relaxed)) {
                                m.fetch_max(top.to_bits(), Ordering::Relaxed);
                            }
                        }
                    }
                }
                let dwv = dw(sigma, inv_h, r);
                // −2 ν σ_ij W' 2 V_j / (h_i + h_j), σ_ij = 1 (x · 1 = x).
                let m = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(b(-2.0), nu), dwv), b(2.0));
                let ki = _mm256_div_pd(_mm256_mul_pd(m, vj), hs);
                let kj = _mm256_div_pd(_mm256_mul_pd(m, vi), hs);
                let du = _mm256_sub_pd(uj, b(s.u));
                let dv = _mm256_sub_pd(vvj, b(s.v));
                (eix, eiy) = (_mm256_mul_pd(ki, du), _mm256_mul_pd(ki, dv));
                (ejx, ejy) = (_mm256_mul_pd(kj, neg(du)), _mm256_mul_pd(kj, neg(dv)));
            }
        }
        // The pressure pair: s = c_i W'(r, l_i)/r [r < l_i] + c_j W'(r, l_j)/r [r < l_j].
        let (fjs, fji) = if ln.kf.len() == 1 {
            (b(ln.kf[0].sigma), b(ln.kf[0].inv_h))
        } else {
            let f = &ln.kf[j0..j0 + 4];
            (
                _mm256_setr_pd(f[0].sigma, f[1].sigma, f[2].sigma, f[3].sigma),
                _mm256_setr_pd(f[0].inv_h, f[1].inv_h, f[2].inv_h, f[3].inv_h),
            )
        };
        let ti = _mm256_mul_pd(b(s.coef), dw(b(s.kf.sigma), b(s.kf.inv_h), r));
        let tj = _mm256_mul_pd(load(ln.coef, j0), dw(fjs, fji, r));
        let sp = add_where(lt(r, li), zero, ti);
        let sp = add_where(lt(r, lj), sp, tj);
        let (vjs, vis_s) = (_mm256_mul_pd(vj, sp), _mm256_mul_pd(vi, sp));
        let (px, py) = (_mm256_mul_pd(vjs, dx), _mm256_mul_pd(vjs, dy));
        let (qx, qy) = (_mm256_mul_pd(vis_s, dx), _mm256_mul_pd(vis_s, dy));
        // j's sums: its viscous term, then its pressure term, as the scalar walk adds them.
        let mut sx = add_where(vis, load(bx, 0), ejx);
        let mut sy = add_where(vis, load(by, 0), ejy);
        sx = add_where(near, sx, qx);
        sy = add_where(near, sy, qy);
        bx.copy_from_slice(&lanes(sx));
        by.copy_from_slice(&lanes(sy));
        // i's sums, lane after lane.
        let (nm, vm) = (_mm256_movemask_pd(near), _mm256_movemask_pd(vis));
        let (px, py, eix, eiy) = (lanes(px), lanes(py), lanes(eix), lanes(eiy));
        for k in 0..4 {
            if nm & (1 << k) != 0 {
                if vm & (1 << k) != 0 {
                    a[2] += eix[k];
                    a[3] += eiy[k];
                }
                a[0] -= px[k];
                a[1] -= py[k];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{KernelKind, Shape, Wendland2};

    /// A cloud of 203 points in a 1 m square (not a multiple of four, so tails are taken).
    fn cloud() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rnd = crate::testing::uniform(11);
        let n = 203;
        let x: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let y: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let v: Vec<f64> = (0..n).map(|_| 0.01 * (0.5 + rnd())).collect();
        (x, y, v)
    }

    /// The gather in lanes pushes the scalar scan's list, entry for entry and bit for bit, over
    /// runs of every length from every start; the sums in lanes are the scalar loop's sums bit
    /// for bit, over lists with entries beyond the support and lengths of every remainder.
    #[test]
    fn sweeps_in_lanes_are_the_scalar_sweeps_bit_for_bit() {
        let (x, y, v) = cloud();
        let p = [0.43, 0.57];
        let lim2 = 0.3f64 * 0.3;
        let Some(lanes) = Avx2::detect() else {
            println!("no AVX2 here: nothing to compare");
            return;
        };
        let mut list = Vec::new();
        for lo in [0, 1, 2, 3, 17] {
            for hi in [lo, lo + 1, lo + 5, 100, 203] {
                let mut got = Vec::new();
                lanes.gather(p, (&x, &y, &v), (lo, hi), lim2, &mut got);
                let scalar: Vec<_> = (lo..hi)
                    .filter_map(|j| {
                        let (dx, dy) = (p[0] - x[j], p[1] - y[j]);
                        let r2 = dx * dx + dy * dy;
                        (r2 < lim2).then(|| (r2, r2.sqrt(), v[j]))
                    })
                    .collect();
                let bits = |l: &[(f64, f64, f64)]| -> Vec<[u64; 3]> {
                    l.iter()
                        .map(|e| [e.0.to_bits(), e.1.to_bits(), e.2.to_bits()])
                        .collect()
                };
                assert_eq!(bits(&got), bits(&scalar), "run {lo}..{hi}");
                if (lo, hi) == (0, 203) {
                    list = got;
                }
            }
        }
        assert!(list.len() > 40, "{}", list.len());
        let k = Kernel::new(KernelKind::Wendland, 0.13);
        for (l, cut) in [(0.26, 0.3), (0.2, 0.25), (0.3, 0.3)] {
            let f = k.factors_at(l);
            let lim = cut * cut;
            for len in [0, 1, 2, 3, 4, 5, 7, list.len()] {
                let mut sd = (0.0, 0.0);
                lanes.wendland_sums(&list[..len], f, lim, &mut sd);
                let (mut s, mut d) = (0.0, 0.0);
                for &(r2, r, vj) in &list[..len] {
                    if r2 < lim {
                        let (w, dw_r) = Wendland2::w_dw(f, r);
                        s += vj * w;
                        d += vj * (2.0 * w + r2 * dw_r);
                    }
                }
                assert_eq!(
                    (sd.0.to_bits(), sd.1.to_bits()),
                    (s.to_bits(), d.to_bits()),
                    "l = {l}, {len} entries"
                );
                if len == list.len() {
                    assert!(s > 0.0 && d != 0.0);
                }
            }
        }
    }
}
