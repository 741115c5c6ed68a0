//! The wall handler (design.md §4). Per particle near a wall:
//! - a [`WallView`]: the segments within its support, which hide the neighbours behind them
//!   from every SPH sum, and, in the mirror model, the mirror images of its neighbourhood
//!   behind the walls (Vacondio-style, generated on the fly from parry's nearest points);
//! - in the `tables` model, B1, the height renormalised by the kernel mass behind the walls,
//!   h_i = S_i / (1 − Γ_i), with Γ_i and its exact derivatives from
//!   [`crate::step::wall_mass`]; the balanced form's wall force is the gradient of the energy
//!   through that height, and the non-difference form's B2 is −g h_i ∇Γ_i (the paper's
//!   g h_i Λ_i n along a straight wall). The region behind a wall is treated as fluid at the
//!   particle's own height. The difference form needs no B2: it is zero for a flat surface
//!   whatever the neighbourhood;
//! - in the `penalty` model, a distance push ([`penalty`]);
//! - in every model, non-penetration: a particle whose step crossed a wall is stopped short of
//!   it along its own path (so it cannot be pushed through a second wall at an acute corner),
//!   one closer than d_min is pushed out to d_min, and either loses its velocity into the wall
//!   (free slip).

use crate::dual::Dual;
use crate::geometry::{
    finite_max, finite_min, nearest_on_segment, segment_distance, segments_cross, segments_meet,
};
use crate::step::wall_mass::{Gamma, MAX_SEGMENTS, WallMass};
use crate::world::particles::Particles;
use crate::world::walls::Walls;
use rayon::prelude::*;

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
            let (ex, ey) = (new[0] - o[0], new[1] - o[1]);
            // Most particles stand farther than d_min plus their displacement from every
            // wall, and the near masks (then a walk of the segments listed near p) say so for
            // a fraction of the nearest-point search's cost (a best-first walk of the BVH).
            // Asked first for |e_x| + |e_y| ≥ |e|, so the square root (a `hypot`, a few per
            // cent of an open-water step) is taken only near a wall. The margin keeps a wall
            // at exactly `reach`, which `nearest` would return, on the searched side.
            if !walls.any_within(new, (ex.abs() + ey.abs() + d_min) * (1.0 + 1e-12)) {
                return 0;
            }
            let disp = ex.hypot(ey);
            let reach = disp + d_min;
            if !walls.any_within(new, reach * (1.0 + 1e-12)) {
                return 0;
            }
            let Some(hit) = walls.nearest(new, reach) else {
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
/// segment's line); at most two walls, all a mirror set reflects. A straight or gently curved
/// wall of many segments counts once, a corner as two walls.
fn wall_groups(walls: &Walls, p: [f64; 2], l: f64) -> ([(f64, [f64; 2], f64); 2], usize) {
    let mut groups = [(f64::INFINITY, [0.0f64; 2], 0.0f64); 2];
    let mut n = 0;
    walls.for_each_segment_near(p, l, |d, nv, dl, _, _| {
        if dl < 0.0 {
            // A loop segment seen from its land side is behind land already.
            return;
        }
        for grp in groups[..n].iter_mut() {
            if grp.1[0] * nv[0] + grp.1[1] * nv[1] > 0.866 {
                if d < grp.0 {
                    *grp = (d, nv, dl);
                }
                return;
            }
        }
        if n < groups.len() {
            groups[n] = (d, nv, dl);
            n += 1;
        }
    });
    (groups, n)
}

/// The wall segments within `l` of `p` into `out`, the nearest `N` if there are more (a
/// nearer one takes the farthest one's slot), and into `hides` whether each may hide water
/// from `p` ([`Walls::set_sight`]); returns how many.
pub fn segments_near<const N: usize>(
    walls: &Walls,
    p: [f64; 2],
    l: f64,
    out: &mut [[[f64; 2]; 2]; N],
    hides: &mut [bool; N],
) -> usize {
    let mut dist = [f64::INFINITY; N];
    let mut n = 0;
    walls.for_each_segment_near(p, l, |d, _, _, seg, may_hide| {
        let k = if n < N {
            n += 1;
            n - 1
        } else {
            let (far, &fd) = dist
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .expect("N > 0");
            if d >= fd {
                return;
            }
            far
        };
        dist[k] = d;
        out[k] = seg;
        hides[k] = may_hide;
    });
    n
}

/// Γ at `p` for support `l` over the walls near it (B1 of the `tables` model).
pub fn gamma_at(wm: &WallMass, walls: &Walls, p: [f64; 2], l: f64) -> Gamma {
    gamma_within(wm, walls, p, l, l)
}

/// Γ at `p` for support `l` over the wall segments within `reach` of `p` (a view's Γ takes
/// those within the fade past its support: the same Γ, with the cuts of a few more ends).
pub fn gamma_within(wm: &WallMass, walls: &Walls, p: [f64; 2], l: f64, reach: f64) -> Gamma {
    let mut segs = [[[0.0; 2]; 2]; MAX_SEGMENTS];
    let n = segments_near(walls, p, reach, &mut segs, &mut [false; MAX_SEGMENTS]);
    if n == 0 {
        return Gamma::default();
    }
    wm.gamma(&segs[..n], p, l)
}

/// Integrates each near-wall particle's Γ again at its current support, after the Newton
/// sweeps moved the supports, so the force is the exact gradient at the support the height
/// has. The sweeps now do this themselves ([`crate::step::height::adapt_support`]); this
/// stays as the reference their tests compare against.
#[cfg(test)]
pub(crate) fn update_wall_mass(wm: &WallMass, walls: &Walls, p: &Particles, views: &mut WallViews) {
    let WallViews {
        owner, gamma, near, ..
    } = views;
    gamma
        .par_iter_mut()
        .zip(owner.par_iter().zip(near.par_iter()))
        .for_each(|(g, (&i, v))| {
            let i = i as usize;
            if v.n_occluders > 0 {
                *g = gamma_at(wm, walls, [p.x[i], p.y[i]], p.l[i]);
            }
        });
}

/// The penalty variant: a_i += g (1 − d/l_i)² n for a particle at distance d < l_i from a
/// wall, n the normal into the fluid. Its strength is one g at contact, the order of the
/// pressure push it has to hold; it balances nothing exactly.
pub fn penalty(walls: &Walls, g: f64, p: &mut Particles) {
    let (x, y, l) = (&p.x, &p.y, &p.l);
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            if let Some(hit) = walls.nearest([x[i], y[i]], l[i]) {
                let s = g * (1.0 - hit.d / l[i]).powi(2);
                *ax += s * hit.n[0];
                *ay += s * hit.n[1];
            }
        });
}

/// B1 with a fixed support: h_i ← h_i / γ_i, γ_i = 1 − Γ_i (Γ is capped so that γ ≥
/// [`crate::step::wall_mass::MIN_GAMMA`]).
pub fn compensate_height(views: &WallViews, p: &mut Particles) {
    p.h.par_iter_mut().enumerate().for_each(|(i, h)| {
        if let Some(g) = views.gamma(i) {
            *h /= g.gamma();
        }
    });
}

/// B2 for the non-difference pressure form: a_i += g h_i ∇γ_i = −g h_i ∇Γ_i, which along a
/// straight wall is the paper's g h_i Λ_i n (the divergence theorem).
pub fn pressure_term(g: f64, views: &WallViews, p: &mut Particles) {
    let h = &p.h;
    p.ax.par_iter_mut()
        .zip(p.ay.par_iter_mut())
        .enumerate()
        .for_each(|(i, (ax, ay))| {
            if let Some(gm) = views.gamma(i) {
                *ax -= g * h[i] * gm.grad[0];
                *ay -= g * h[i] * gm.grad[1];
            }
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
    /// Normals (into the fluid) of the walls it reflects across, one or two.
    normals: [[f64; 2]; 2],
    n_normals: u8,
}

/// A wall segment a view keeps: its ends, and its length (m), found once a step: the
/// blocking of every pair needs it, and a `hypot` a pair and segment was a twentieth of a
/// step on the Faroe sea.
#[derive(Debug, Clone, Copy, Default)]
struct Occluder {
    seg: [[f64; 2]; 2],
    len: f64,
}

/// What [`WallViews`] keeps a view for: where its occluders and mirrors lie in the views'
/// shared lists, which occluders may hide water, and the fades. Held apart from the lists, a
/// view is 32 bytes and its segments as many as it has, instead of room for the most any
/// view has (16 occluders and 3 mirrors, 920 bytes, on every view).
#[derive(Debug, Clone, Copy, Default)]
struct ViewData {
    /// The first of its occluders in [`WallViews`]' list, and how many.
    first: u32,
    n_occluders: u8,
    /// The first of its mirrors, and how many.
    n_images: u8,
    first_image: u32,
    /// Bit k set when occluder k may hide water from the particle; visibility tests only
    /// those ([`Walls::set_sight`]: along a convex coast, none). The others still bound the
    /// mirrors' ghosts and the shifting.
    hiding: Hiding,
    /// The fade of visibility ([`WallView::visibility`]): across a segment's line, and past
    /// its ends (m).
    fade: [f64; 2],
}

/// What one particle sees of the walls near it: the mirror images of its neighbourhood behind
/// them (mirror model only), and the segments within its support, which hide from it every
/// neighbour behind them. Without the second, SPH sums reach through a thin wall or a narrow
/// island: across the Faroe sounds, heights of 2.5× the depth that generation to a level
/// could not undo. A view of [`WallViews`], copied freely.
#[derive(Debug, Clone, Copy)]
pub struct WallView<'a> {
    data: &'a ViewData,
    occluders: &'a [Occluder],
    images: &'a [Mirror],
}

/// How far visibility fades, in particle spacings: across a wall segment's line (less than
/// the 0.25 Δx particles keep from walls, so at a wall itself it is sharp) ...
pub const FADE_ACROSS: f64 = 0.2;
/// ... and past a segment's free end (the tip of an island, a convex corner, a thin wall's
/// end), where a neighbour comes into view around it.
pub const FADE_PAST: f64 = 0.5;

/// How much segment [c, d] hides b from a (0: not at all, 1: wholly), as a smooth function of
/// a and b: 1 where the line of sight crosses the segment, fading to 0 over `fade[1]` past its
/// ends and over `fade[0]` as either point comes to its line. A hard test (the line crosses
/// or not) made a neighbour pop into a particle's sum as the line of sight swept past an
/// island's corner: heights jumped and a wave among the Faroe islands gained 24 times its
/// energy in 1500 steps.
#[inline]
fn blocking<const N: usize>(
    a: [Dual<N>; 2],
    b: [Dual<N>; 2],
    ([c, d], len): ([[f64; 2]; 2], f64),
    fade: [f64; 2],
) -> Dual<N> {
    let zero = Dual::c(0.0);
    // A pair whose box is more than twice the fade from the segment's box cannot cross its
    // line within the fade of its ends (the crossing lies in the pair's box, so more than 2
    // fades from every point of the segment): the blocking below would come out exactly 0.
    // Most of a view's 16 occluders are that far from most pairs; the test saves their
    // square roots and divisions.
    // (Not f64::min/max: the points are finite, and their NaN handling was most of the
    // test's instructions.)
    let m = 2.0 * fade[1];
    let (lo, hi) = (finite_min, finite_max);
    if (0..2)
        .any(|k| lo(a[k].v, b[k].v) > hi(c[k], d[k]) + m || hi(a[k].v, b[k].v) < lo(c[k], d[k]) - m)
    {
        return zero;
    }
    let (ux, uy) = (d[0] - c[0], d[1] - c[1]);
    if len == 0.0 {
        return zero;
    }
    let (nx, ny) = (-uy / len, ux / len);
    let side = |p: [Dual<N>; 2]| (p[0] - c[0]) * nx + (p[1] - c[1]) * ny;
    let (sa, sb) = (side(a), side(b));
    if sa.v * sb.v >= 0.0 {
        return zero;
    }
    let lambda = sa / (sa - sb);
    let q = [a[0] + (b[0] - a[0]) * lambda, a[1] + (b[1] - a[1]) * lambda];
    // Distance along the segment from its nearer end, negative inside it (m).
    let t = ((q[0] - c[0]) * ux + (q[1] - c[1]) * uy) * (1.0 / len);
    let past = (t - len).max(-t);
    let along = if past.v <= 0.0 {
        Dual::c(1.0)
    } else {
        Dual::c(1.0) - (past * (1.0 / fade[1])).smoothstep()
    };
    if along.v == 0.0 {
        return zero;
    }
    along * (sa.abs() * (1.0 / fade[0])).smoothstep() * (sb.abs() * (1.0 / fade[0])).smoothstep()
}

/// Segments a particle keeps as occluders, nearest first. A support holds more only where the
/// wall is resolved more finely than a fraction of l (the 10⁴-segment curve), and there the
/// far ones hide nothing the near ones do not.
pub const OCCLUDERS: usize = 16;

/// One bit per occluder.
type Hiding = u16;
const _: () = assert!(OCCLUDERS <= Hiding::BITS as usize);

impl Mirror {
    /// A vector (a velocity) reflected as the ghosts are: the source's, mirrored across the
    /// wall(s).
    #[inline]
    pub fn reflect(&self, u: f64, v: f64) -> (f64, f64) {
        (self.l[0] * u + self.l[1] * v, self.l[2] * u + self.l[3] * v)
    }
}

impl<'a> WallView<'a> {
    /// How far past the support the view reaches (m): its fade past a segment's end.
    #[inline]
    pub fn reach_past(&self) -> f64 {
        self.data.fade[1]
    }

    /// True when a wall segment lies within the particle's support. Passes look a particle's
    /// view up only then, so particles far from walls pay one test, not one a neighbour.
    #[inline]
    pub fn near_wall(&self) -> bool {
        !self.occluders.is_empty()
    }

    /// The mirrors of the neighbourhood: one per wall within the support (two at most), plus
    /// the double reflection at a corner of 60°–120°.
    #[inline]
    pub fn images(&self) -> &'a [Mirror] {
        self.images
    }

    /// True unless the straight line from `a` (the particle) to `b` crosses a wall segment
    /// near the particle. Touching counts as seen.
    #[inline]
    pub fn sees(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        self.occluders
            .iter()
            .all(|o| !segments_cross(a, b, o.seg[0], o.seg[1]))
    }

    /// How visible `b` is from `a` (the particle) through the walls near it, σ ∈ [0, 1]: the
    /// product of 1 − the blocking of each segment (`blocking`), a smooth function of both
    /// points. Sums weight each neighbour by it.
    #[inline]
    pub fn visibility(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        let mut v = 1.0;
        let (a, b) = (a.map(Dual::<0>::c), b.map(Dual::<0>::c));
        for seg in self.hiding() {
            v *= 1.0 - blocking(a, b, seg, self.data.fade).v;
            if v == 0.0 {
                break;
            }
        }
        v
    }

    /// The occluders that may hide water from the particle, in their order (a segment left
    /// out blocks every neighbour by exactly 0, so the products are the same bit for bit).
    #[inline]
    fn hiding(&self) -> impl Iterator<Item = ([[f64; 2]; 2], f64)> + '_ {
        let mut bits = self.data.hiding;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let o = self.occluders[k];
                (o.seg, o.len)
            })
        })
    }

    /// [`WallView::visibility`] with its gradients with respect to `a` and to `b`.
    #[inline]
    pub fn visibility_grad(&self, a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2], [f64; 2]) {
        let mut v = Dual::<4>::c(1.0);
        let da = [Dual::var(a[0], 0), Dual::var(a[1], 1)];
        let db = [Dual::var(b[0], 2), Dual::var(b[1], 3)];
        for seg in self.hiding() {
            let bl = blocking(da, db, seg, self.data.fade);
            if bl.v != 0.0 {
                v = v * (Dual::c(1.0) - bl);
            }
        }
        (v.v, [v.d[0], v.d[1]], [v.d[2], v.d[3]])
    }

    /// The displacement `s` of a particle at `p` without its component into any wall segment
    /// nearer than `clearance` (m).
    pub fn slide(&self, p: [f64; 2], mut s: [f64; 2], clearance: f64) -> [f64; 2] {
        for &Occluder { seg: [a, b], .. } in self.occluders {
            let q = nearest_on_segment(p, a, b);
            let (nx, ny) = (p[0] - q[0], p[1] - q[1]);
            let d = nx.hypot(ny);
            if d > 0.0 && d < clearance {
                let (nx, ny) = (nx / d, ny / d);
                let sn = s[0] * nx + s[1] * ny;
                if sn < 0.0 {
                    s = [s[0] - sn * nx, s[1] - sn * ny];
                }
            }
        }
        s
    }

    /// True when the first wall segment that the line from `a` (the particle) to the ghost
    /// `b` meets, touching included, faces the particle along one of the mirror's walls
    /// (within 30°). So a ghost stands behind the wall it was reflected across, and a point
    /// behind two walls (inside an island, near its corner) is imaged once, by the wall the
    /// particle sees it through.
    #[inline]
    fn behind(&self, a: [f64; 2], b: [f64; 2], m: &Mirror) -> bool {
        let (mut first, mut normal) = (f64::INFINITY, [0.0; 2]);
        for &Occluder { seg: [c, d], .. } in self.occluders {
            if !segments_meet(a, b, c, d) {
                continue;
            }
            // Parameter of the crossing along a → b.
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let (fx, fy) = (d[0] - c[0], d[1] - c[1]);
            let den = ex * fy - ey * fx;
            let t = if den != 0.0 {
                ((c[0] - a[0]) * fy - (c[1] - a[1]) * fx) / den
            } else {
                0.0
            };
            if t < first {
                first = t;
                let len = fx.hypot(fy);
                let mut n = [-fy / len, fx / len];
                if n[0] * (a[0] - c[0]) + n[1] * (a[1] - c[1]) < 0.0 {
                    n = [-n[0], -n[1]];
                }
                normal = n;
            }
        }
        first.is_finite()
            && m.normals[..m.n_normals as usize]
                .iter()
                .any(|g| g[0] * normal[0] + g[1] * normal[1] > 0.866)
    }
}

fn length([c, d]: [[f64; 2]; 2]) -> f64 {
    (d[0] - c[0]).hypot(d[1] - c[1])
}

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

/// The wall views of a step, kept only for the particles that may have a wall within their
/// support (the walls' near mask says which, conservatively). A view is 32 bytes, 40 a segment
/// it keeps and 88 a mirror, and its Γ 40; a particle far from every wall costs 4 bytes here
/// instead, so a walled flood holds about as much per particle as one without walls.
#[derive(Debug, Default, Clone)]
pub struct WallViews {
    /// Per particle: its index in `near`, or `u32::MAX` when no wall can be in its support.
    slot: Vec<u32>,
    /// Per view: the particle it belongs to.
    owner: Vec<u32>,
    /// The views of the particles near a wall.
    near: Vec<ViewData>,
    /// Every view's occluders, view after view.
    occluders: Vec<Occluder>,
    /// Every view's mirrors (the mirror model only), view after view.
    images: Vec<Mirror>,
    /// Per view, the kernel mass behind the walls (`tables` model only).
    gamma: Vec<Gamma>,
    /// Per view, the (h, l, Ω) its support sweeps found, before they go to the particle
    /// ([`crate::step::height::adapt_support`]).
    swept: Vec<[f64; 3]>,
    /// The views being built, a chunk at a time, each with room for the most segments and
    /// mirrors a view keeps, before they are packed into the lists.
    building: Vec<(ViewData, [Occluder; OCCLUDERS], [Mirror; 3])>,
}

impl WallViews {
    /// Particle `i`'s view when a wall segment lies within its support, else `None`.
    #[inline]
    pub fn get(&self, i: usize) -> Option<WallView<'_>> {
        let k = self.slot[i];
        if k == u32::MAX {
            return None;
        }
        let v = self.views().get(k as usize);
        v.near_wall().then_some(v)
    }

    /// True when none of the particles `lo..hi` holds a view (a slot without a wall within
    /// its support counts as one: the answer errs towards the views).
    #[inline]
    pub fn none_among(&self, lo: usize, hi: usize) -> bool {
        self.slot[lo..hi].iter().all(|&k| k == u32::MAX)
    }

    /// The views, to look up by their index in the order of the owners.
    #[inline]
    fn views(&self) -> Views<'_> {
        Views {
            near: &self.near,
            occluders: &self.occluders,
            images: &self.images,
        }
    }

    /// The views' owners, the views, their Γ (to update) and a buffer of one (h, l, Ω) a
    /// view for the support sweeps of the particles near walls.
    pub(crate) fn for_sweeps(&mut self) -> SweepParts<'_> {
        let views = Views {
            near: &self.near,
            occluders: &self.occluders,
            images: &self.images,
        };
        (&self.owner, views, &mut self.gamma, &mut self.swept)
    }

    /// Particle `i`'s kernel mass behind the walls, when the `tables` model computed it and
    /// a wall lies within its support.
    #[inline]
    pub fn gamma(&self, i: usize) -> Option<&Gamma> {
        let k = *self.slot.get(i)?;
        if k == u32::MAX {
            return None;
        }
        self.gamma.get(k as usize).filter(|g| g.value > 0.0)
    }

    /// Bytes held, for memory reports.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.slot.capacity() * 4
            + self.owner.capacity() * 4
            + self.near.capacity() * size_of::<ViewData>()
            + self.occluders.capacity() * size_of::<Occluder>()
            + self.images.capacity() * size_of::<Mirror>()
            + self.gamma.capacity() * size_of::<Gamma>()
            + self.swept.capacity() * 24
            + self.building.capacity() * size_of::<(ViewData, [Occluder; OCCLUDERS], [Mirror; 3])>()
    }
}

/// The views as [`WallViews::for_sweeps`] lends them: view `k` by [`Views::get`].
#[derive(Clone, Copy)]
pub(crate) struct Views<'a> {
    near: &'a [ViewData],
    occluders: &'a [Occluder],
    images: &'a [Mirror],
}

impl<'a> Views<'a> {
    /// View `k`, in the order of the owners.
    #[inline]
    pub(crate) fn get(&self, k: usize) -> WallView<'a> {
        let data = &self.near[k];
        let (o, m) = (data.first as usize, data.first_image as usize);
        WallView {
            data,
            occluders: &self.occluders[o..o + data.n_occluders as usize],
            images: &self.images[m..m + data.n_images as usize],
        }
    }
}

/// [`WallViews::for_sweeps`]: owners, views, their Γ and the sweeps' (h, l, Ω) buffer.
pub(crate) type SweepParts<'a> = (&'a [u32], Views<'a>, &'a mut [Gamma], &'a mut [[f64; 3]]);

/// How many views [`wall_views`] builds at a time before packing them: a chunk's room for
/// the most segments a view keeps is 1.3 MB, against 10 MB for all the views of the Faroe
/// sea at Δx = 250 m.
const VIEW_CHUNK: usize = 2048;

/// What [`wall_views`] builds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewOptions {
    /// Mirror particles behind the walls (the mirror wall model), besides the occluders.
    pub mirrors: bool,
    /// The particle spacing Δx (m): views reach [`FADE_PAST`] Δx past the support.
    pub dx: f64,
    /// Integrate Γ at the current supports into the views (with a wall mass): the fixed
    /// support's heights and generation need it; the adaptive support sweeps integrate
    /// their own from the same segments ([`crate::step::height::adapt_support`]).
    pub gamma: bool,
}

/// Each particle's [`WallView`]: the segments within its support as occluders, and, when
/// `options.mirrors` (the mirror-particle variant, Vacondio-style, generated on the fly from parry's
/// nearest points and normals), the mirrors of its neighbourhood behind the walls within its
/// support. Walls are the segments near the particle grouped by normal. Only particles the
/// walls' near mask cannot rule out get a view (see [`WallViews`]).
pub fn wall_views(
    walls: &Walls,
    p: &Particles,
    options: ViewOptions,
    mass: Option<&WallMass>,
    out: &mut WallViews,
) {
    let dx = options.dx;
    let n = p.len();
    out.slot.resize(n, u32::MAX);
    // A view only where a wall is within the support and the fade past it, for certain: the
    // near masks are conservative (on the Faroe sea at Δx = 500 m they let 44 % of the water
    // through, where 16 % has a wall that close), and a view costs its segments and a Γ integral.
    // Particles without one would see no wall through it, so leaving it out changes nothing.
    // (`any_within` asks the masks first, so the many far particles cost one lookup, and
    // stops at the first segment in reach for the near ones.)
    out.slot.par_iter_mut().enumerate().for_each(|(i, s)| {
        let (pi, r) = ([p.x[i], p.y[i]], p.l[i] + FADE_PAST * dx);
        *s = if walls.any_within(pi, r) { 0 } else { u32::MAX };
    });
    out.owner.clear();
    for (i, s) in out.slot.iter_mut().enumerate() {
        if *s != u32::MAX {
            *s = out.owner.len() as u32;
            out.owner.push(i as u32);
        }
    }
    let views = out.owner.len();
    // The sweeps' buffer only where they sweep by the views (with a wall mass).
    let swept = if mass.is_some() { views } else { 0 };
    out.near.clear();
    out.occluders.clear();
    out.images.clear();
    out.gamma.clear();
    grow(&mut out.near, views);
    grow(&mut out.gamma, views);
    out.swept.clear();
    grow(&mut out.swept, swept);
    // Γ stays zero (no view reports one) unless the `tables` model computes it.
    out.gamma.resize(views, Gamma::default());
    out.swept.resize(swept, [0.0; 3]);
    if out.building.len() < VIEW_CHUNK.min(views) {
        out.building
            .resize(VIEW_CHUNK.min(views), Default::default());
    }
    let WallViews {
        owner,
        near,
        occluders,
        images: mirrors,
        gamma,
        building,
        ..
    } = out;
    for start in (0..views).step_by(VIEW_CHUNK) {
        let end = (start + VIEW_CHUNK).min(views);
        let chunk = &mut building[..end - start];
        chunk
            .par_iter_mut()
            .zip(gamma[start..end].par_iter_mut())
            .enumerate()
            .for_each(|(c, ((m, occ, img), gm))| {
                let i = owner[start + c] as usize;
                build_view(walls, p, i, options, mass, (m, occ, img), gm);
            });
        // Packed into the lists, an eighth of headroom when they outgrow their buffers.
        let (more_o, more_m) = chunk.iter().fold((0, 0), |(o, m), v| {
            (o + v.0.n_occluders as usize, m + v.0.n_images as usize)
        });
        grow(occluders, more_o);
        grow(mirrors, more_m);
        for (m, occ, img) in chunk.iter() {
            let mut d = *m;
            d.first = occluders.len() as u32;
            occluders.extend_from_slice(&occ[..m.n_occluders as usize]);
            d.first_image = mirrors.len() as u32;
            mirrors.extend_from_slice(&img[..m.n_images as usize]);
            near.push(d);
        }
    }
}

/// Room for `more` items in `v`, with an eighth of headroom when it must grow: growing by
/// doubling, a coast whose near band gained a few particles held twice the memory it needed.
fn grow<T>(v: &mut Vec<T>, more: usize) {
    let need = v.len() + more;
    if v.capacity() < need {
        v.reserve_exact(need + need / 8 - v.len());
    }
}

/// Particle `i`'s view ([`wall_views`]) into `m`, its occluders and mirrors, and its Γ
/// into `gm` where the options ask for it.
fn build_view(
    walls: &Walls,
    p: &Particles,
    i: usize,
    options: ViewOptions,
    mass: Option<&WallMass>,
    (m, occ, img): (&mut ViewData, &mut [Occluder; OCCLUDERS], &mut [Mirror; 3]),
    gm: &mut Gamma,
) {
    let ViewOptions {
        mirrors: images,
        dx,
        gamma: with_gamma,
    } = options;
    let pi = [p.x[i], p.y[i]];
    *m = ViewData {
        fade: [FADE_ACROSS * dx, FADE_PAST * dx],
        ..ViewData::default()
    };
    if let Some(wm) = mass {
        // One query gives both the occluders (the nearest) and Γ (all of them).
        // The segments within the support and the fade past their ends: a segment
        // whose end is just beyond the support already hides part of it.
        let mut segs = [[[0.0; 2]; 2]; MAX_SEGMENTS];
        let mut hides = [false; MAX_SEGMENTS];
        let n = segments_near(walls, pi, p.l[i] + FADE_PAST * dx, &mut segs, &mut hides);
        *gm = if n > 0 && with_gamma {
            wm.gamma(&segs[..n], pi, p.l[i])
        } else {
            Gamma::default()
        };
        let mut order: [(f64, usize); MAX_SEGMENTS] = [(0.0, 0); MAX_SEGMENTS];
        for (k, s) in segs[..n].iter().enumerate() {
            order[k] = (segment_distance(pi, s[0], s[1]), k);
        }
        order[..n].sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(_, k) in order[..n].iter().take(OCCLUDERS) {
            m.hiding |= Hiding::from(hides[k]) << m.n_occluders;
            occ[m.n_occluders as usize] = Occluder {
                seg: segs[k],
                len: length(segs[k]),
            };
            m.n_occluders += 1;
        }
        return;
    }
    let mut segs = [[[0.0; 2]; 2]; OCCLUDERS];
    let mut hides = [false; OCCLUDERS];
    let n = segments_near(walls, pi, p.l[i], &mut segs, &mut hides);
    for k in 0..n {
        occ[k] = Occluder {
            seg: segs[k],
            len: length(segs[k]),
        };
        m.hiding |= Hiding::from(hides[k]) << k;
    }
    m.n_occluders = n as u8;
    if !images || m.n_occluders == 0 {
        return;
    }
    let (groups, n) = wall_groups(walls, pi, p.l[i]);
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
        img[k] = Mirror {
            q: reflect(pi, c),
            l: reflection(grp.1),
            normals: [grp.1, [0.0; 2]],
            n_normals: 1,
        };
        k += 1;
    }
    // The double reflection fills the quadrant behind both walls of a concave corner, where
    // the particle's foot lies on both segments. Past a wall's end (a convex corner, an
    // island's tip) that quadrant is the obstacle, which the single reflections already
    // fill: a third image there counted it three times (heights 30 % high around an island).
    let on_segment = |c: usize| groups[c].0 - groups[c].2 <= 1e-9 * (1.0 + p.l[i]);
    if n == 2
        && (groups[0].1[0] * groups[1].1[0] + groups[0].1[1] * groups[1].1[1]).abs() < 0.5
        && on_segment(0)
        && on_segment(1)
    {
        // p_i − M2(M1(p_j)) = R2 R1 (q − p_j) with q = M1(M2(p_i)).
        let q = reflect(reflect(pi, 1), 0);
        img[k] = Mirror {
            q,
            l: mul(reflection(groups[1].1), reflection(groups[0].1)),
            normals: [groups[0].1, groups[1].1],
            n_normals: 2,
        };
        k += 1;
    }
    m.n_images = k as u8;
}

/// Calls `f(j, dx, dy, r²)` for the ghost of every particle j within `reach` of the mirror's
/// pre-image, with (dx, dy) = p_i − p_j' the displacement from the ghost. A ghost counts only
/// if particle `at` sees its source (ghosts are images of its own side of the wall) and does
/// not see the ghost itself: a ghost must stand behind a wall. Past the end of a wall (the
/// tip of an island, a convex corner) a reflection lands in real water, which is already
/// summed; counting it twice raised heights to 2.5× the depth along the Faroe coasts.
#[inline]
pub fn for_each_ghost(
    grid: &crate::step::neighbours::CellGrid,
    view: WallView<'_>,
    m: &Mirror,
    at: [f64; 2],
    reach: f64,
    (x, y): (&[f64], &[f64]),
    mut f: impl FnMut(usize, f64, f64, f64),
) {
    let [qx, qy] = m.q;
    grid.for_each_run_within(qx, qy, reach, |lo, hi| {
        grid.scan(qx, qy, x, y, lo, hi, reach * reach, |j, dx, dy, r2| {
            let (gx, gy) = (m.l[0] * dx + m.l[1] * dy, m.l[2] * dx + m.l[3] * dy);
            if view.sees(at, [x[j], y[j]]) && view.behind(at, [at[0] - gx, at[1] - gy], m) {
                f(j, gx, gy, r2);
            }
        });
    });
}
