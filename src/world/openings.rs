//! Open boundaries: where water enters the domain (inlets and point sources) and where it
//! leaves (outlets, and the edge of a DEM).
//!
//! - **Inlet.** A straight segment that is also a wall: water enters on its left (walking
//!   from its first vertex to its second), as rows of particles laid along it, half a row
//!   spacing in front of it. The rows follow the flat-generation rule of the fluid bodies,
//!   V = d · A with the hexagonal lattice's area A = Δx² per particle, so a row of n
//!   particles over an inlet of width W carries d · W · s of water for a row spacing s. A row
//!   leaves every s / u seconds at the inlet velocity u = Q(t) / (d W) (or u given), so the
//!   discharge is Q(t) to within one row's volume at any time. Being a wall, the inlet
//!   mirrors the particles in front of it, so their heights and pressures are those of the
//!   fluid continued behind it, and no particle can go back out through it.
//! - **Point source.** A discharge Q(t) released as particles of volume d Δx² at a point,
//!   each at the point of a 64-point golden-angle spiral over a disc of radius 0.5 Δx that is
//!   farthest from the water already there, so that releases do not pile up.
//! - **Outlet.** A polyline that particles crossing it (in the step's drift) leave through:
//!   they are removed and their volume is counted as outflow. A DEM's edge is an outlet too:
//!   particles leaving the terrain's extent are removed and counted, so no lookup ever leaves
//!   the grid.

use crate::geometry::{min_image, period_length};
use crate::world::outline::Wall;
use crate::world::particles::Particles;
use serde::{Deserialize, Serialize};

/// `[[inflow]]`: an inlet. Each segment of `chain` is an inlet of its own width and is also a
/// wall; water enters on the left walking along the chain (from its first vertex to its
/// last), at `depth`, with the discharge `discharge` (m³/s, through the whole chain, shared
/// by width) or the velocity `velocity` (m/s, normal to the chain).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InflowSpec {
    /// Vertices (m), at least 2.
    pub chain: Vec<[f64; 2]>,
    /// Depth of the entering water (m).
    pub depth: f64,
    /// Q (m³/s): a number, or a hydrograph `[[t, Q], ...]` (s, m³/s), linear between points.
    #[serde(default)]
    pub discharge: Option<Hydrograph>,
    /// Or a velocity normal to the inlet (m/s).
    #[serde(default)]
    pub velocity: Option<f64>,
}

/// `[[outflow]]`: particles crossing `chain` leave the domain, and their volume is counted.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutflowSpec {
    /// Vertices (m), at least 2.
    pub chain: Vec<[f64; 2]>,
}

/// `[[source]]`: a discharge released at a point.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// Where (m).
    pub at: [f64; 2],
    /// Q (m³/s): a number or a hydrograph `[[t, Q], ...]`.
    pub discharge: Hydrograph,
    /// Each particle carries the lattice volume of this depth, depth · Δx² (m; default 0.1).
    #[serde(default = "default_source_depth")]
    pub depth: f64,
}

fn default_source_depth() -> f64 {
    0.1
}

/// A discharge (m³/s) in time: constant, or piecewise linear through `[t (s), Q (m³/s)]`
/// points in increasing t, held constant before the first and after the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Hydrograph {
    /// The same discharge at every time.
    Constant(f64),
    /// `[[t, Q], ...]`.
    Table(Vec<[f64; 2]>),
}

impl Hydrograph {
    /// Q(t), m³/s.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Hydrograph::Constant(q) => *q,
            Hydrograph::Table(pts) => {
                let Some(first) = pts.first() else {
                    return 0.0;
                };
                if t <= first[0] {
                    return first[1];
                }
                for w in pts.windows(2) {
                    let ([t0, q0], [t1, q1]) = (w[0], w[1]);
                    if t <= t1 {
                        return if t1 > t0 {
                            q0 + (q1 - q0) * (t - t0) / (t1 - t0)
                        } else {
                            q1
                        };
                    }
                }
                pts[pts.len() - 1][1]
            }
        }
    }

    /// ∫ Q dt from `t0` to `t1` (m³), exact for the piecewise-linear table.
    pub fn volume(&self, t0: f64, t1: f64) -> f64 {
        match self {
            Hydrograph::Constant(q) => q * (t1 - t0),
            Hydrograph::Table(pts) => {
                // Trapezoids between t0, the breakpoints inside (t0, t1) and t1: Q is linear
                // between them, so the sum is exact (and allocates nothing in a step).
                let inside = pts.iter().map(|p| p[0]).filter(|&t| t > t0 && t < t1);
                let mut prev = t0;
                let mut sum = 0.0;
                for t in inside.chain(std::iter::once(t1)) {
                    sum += 0.5 * (self.at(prev) + self.at(t)) * (t - prev);
                    prev = t;
                }
                sum
            }
        }
    }

    /// This hydrograph times `f` (the share of an inlet's width).
    pub fn scaled(&self, f: f64) -> Hydrograph {
        match self {
            Hydrograph::Constant(q) => Hydrograph::Constant(q * f),
            Hydrograph::Table(pts) => {
                Hydrograph::Table(pts.iter().map(|p| [p[0], p[1] * f]).collect())
            }
        }
    }

    /// The first problem with this hydrograph, if any, as text for an error message.
    pub fn problem(&self) -> Option<String> {
        match self {
            Hydrograph::Constant(q) if !(q.is_finite() && *q >= 0.0) => Some(format!(
                "the discharge {q} must be a finite flow ≥ 0 in m³/s"
            )),
            Hydrograph::Table(pts) if pts.is_empty() => Some("the table is empty".into()),
            Hydrograph::Table(pts) => {
                if let Some(p) = pts
                    .iter()
                    .find(|p| !(p[0].is_finite() && p[1].is_finite() && p[1] >= 0.0))
                {
                    return Some(format!(
                        "the point {p:?} must be [t in s, Q ≥ 0 in m³/s], both finite"
                    ));
                }
                pts.windows(2).find(|w| w[1][0] <= w[0][0]).map(|w| {
                    format!(
                        "times must increase: {} s is followed by {} s",
                        w[0][0], w[1][0]
                    )
                })
            }
            _ => None,
        }
    }
}

/// How fast water enters through an inlet.
#[derive(Debug, Clone, PartialEq)]
pub enum InletFlow {
    /// Discharge Q(t) (m³/s) through the whole inlet.
    Discharge(Hydrograph),
    /// A fixed velocity normal to the inlet (m/s).
    Velocity(f64),
}

/// One inlet: a straight segment with its flow and the depth of the water entering.
#[derive(Debug, Clone, PartialEq)]
pub struct Inlet {
    /// First vertex (m); water enters on the left walking to `b`.
    pub a: [f64; 2],
    /// Second vertex (m).
    pub b: [f64; 2],
    /// Depth of the entering water (m).
    pub depth: f64,
    /// Discharge or velocity.
    pub flow: InletFlow,
}

/// A point source: a discharge released at a point as particles of volume `depth` Δx².
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// Where (m).
    pub at: [f64; 2],
    /// Discharge Q(t) (m³/s).
    pub discharge: Hydrograph,
    /// Depth whose lattice volume each particle carries (m).
    pub depth: f64,
}

/// An outlet: particles crossing this polyline leave the domain.
#[derive(Debug, Clone, PartialEq)]
pub struct Outlet {
    /// Vertices (m).
    pub points: Vec<[f64; 2]>,
}

/// Where the openings stand: what a checkpoint must save to continue exactly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpeningsState {
    /// Per inlet: distance the inflow has advanced since its last row (m).
    pub advanced: Vec<f64>,
    /// Per inlet: rows released so far (alternate rows are staggered, as in the lattice).
    pub rows: Vec<u64>,
    /// Per source: volume owed but not yet released (m³).
    pub owed: Vec<f64>,
    /// Per source: particles released so far.
    pub released: Vec<u64>,
    /// The next particle id to hand out.
    pub next_id: u32,
    /// Volume that entered through inlets and sources (m³).
    pub volume_in: f64,
    /// Volume that left through outlets (m³).
    pub volume_out: f64,
    /// Volume of particles that left the terrain's extent (m³).
    pub volume_off_terrain: f64,
    /// Particles that left through outlets.
    pub particles_out: u64,
    /// Particles that left the terrain's extent.
    pub particles_off_terrain: u64,
}

/// A scene's open boundaries and their state.
#[derive(Debug, Clone, Default)]
pub struct Openings {
    /// Inlets.
    pub inlets: Vec<Inlet>,
    /// Point sources.
    pub sources: Vec<Source>,
    /// Outlets.
    pub outlets: Vec<Outlet>,
    /// The terrain's extent [xmin, ymin, xmax, ymax] when particles leaving it are removed.
    pub terrain_extent: Option<[f64; 4]>,
    /// Where they stand.
    pub state: OpeningsState,
    /// Particle spacing Δx (m).
    pub dx: f64,
    /// The kernel's base support (m), which released particles start with.
    pub support: f64,
    /// The periodic intervals of x and y (m), if any: a source's room is measured across
    /// the seam.
    pub period: [Option<[f64; 2]>; 2],
    /// Scratch: which particles stay, reused so that a step allocates nothing.
    pub(crate) keep: Vec<bool>,
    /// Scratch: the water round a source, as offsets from it (m).
    pub(crate) near: Vec<[f64; 2]>,
}

/// The hexagonal lattice of the fluid bodies: spacing a along a row, rows s = a √3/2 apart,
/// so a · s = Δx².
fn lattice(dx: f64) -> (f64, f64) {
    let a = dx * (2.0 / 3f64.sqrt()).sqrt();
    (a, 0.5 * 3f64.sqrt() * a)
}

impl Inlet {
    fn width(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }

    /// The unit normal into the domain (left of a → b).
    fn normal(&self) -> [f64; 2] {
        let w = self.width();
        [-(self.b[1] - self.a[1]) / w, (self.b[0] - self.a[0]) / w]
    }

    /// The point `d` (m) in front of the inlet's middle, on the side water enters.
    pub fn front(&self, d: f64) -> [f64; 2] {
        let n = self.normal();
        [
            0.5 * (self.a[0] + self.b[0]) + d * n[0],
            0.5 * (self.a[1] + self.b[1]) + d * n[1],
        ]
    }

    /// Inflow velocity at time t (m/s).
    pub fn velocity(&self, t: f64) -> f64 {
        match &self.flow {
            InletFlow::Velocity(u) => *u,
            InletFlow::Discharge(q) => q.at(t) / (self.depth * self.width()),
        }
    }

    /// The wall the inlet also is.
    pub fn wall(&self) -> Wall {
        Wall {
            points: vec![self.a, self.b],
            closed: false,
        }
    }
}

impl Openings {
    /// True when the scene has no openings and no terrain edge to remove particles at.
    pub fn is_empty(&self) -> bool {
        self.inlets.is_empty()
            && self.sources.is_empty()
            && self.outlets.is_empty()
            && self.terrain_extent.is_none()
    }

    /// The largest step (s) the openings allow at time `t`: the CFL limit of the water they
    /// release, C l / (√(g d) + u), so that a step never carries a released row past its
    /// neighbours (and an empty domain, which has no limit of its own, still fills row by
    /// row instead of in one leap).
    pub fn max_dt(&self, t: f64, cfl: f64, g: f64) -> f64 {
        let l = self.support;
        let inlets = self.inlets.iter().map(|i| {
            let u = i.velocity(t).max(0.0);
            cfl * l / ((g * i.depth).sqrt() + u)
        });
        // A source releases at most about 4 particles a step, so they do not land on one
        // spot all at once.
        let sources = self.sources.iter().map(|s| {
            let q = s.discharge.at(t).max(1e-300);
            (cfl * l / (g * s.depth).sqrt()).min(4.0 * s.depth * self.dx * self.dx / q)
        });
        inlets.chain(sources).fold(f64::INFINITY, f64::min)
    }

    /// Sets up the state for `n` particles with ids below `next_id`.
    pub fn start(&mut self, next_id: u32) {
        self.state.advanced = vec![0.0; self.inlets.len()];
        self.state.rows = vec![0; self.inlets.len()];
        self.state.owed = vec![0.0; self.sources.len()];
        self.state.released = vec![0; self.sources.len()];
        self.state.next_id = next_id;
    }

    /// Removes the particles that crossed an outlet or left the terrain in the last drift,
    /// from `before` (the positions before it) to where the drift, the shift and the wall
    /// correction put them, counting their volume; returns how many went. `leaving` sees each
    /// leaving particle before it goes (for the energy it carries away).
    pub fn remove_leaving(
        &mut self,
        p: &mut Particles,
        before: &[[f64; 2]],
        leaving: &mut dyn FnMut(&Particles, usize),
    ) -> usize {
        if self.outlets.is_empty() && self.terrain_extent.is_none() {
            return 0;
        }
        self.keep.clear();
        self.keep.resize(p.len(), true);
        let mut gone = 0;
        for (i, keep) in self.keep.iter_mut().enumerate() {
            let now = [p.x[i], p.y[i]];
            if let Some(e) = self.terrain_extent
                && !(now[0] >= e[0] && now[0] <= e[2] && now[1] >= e[1] && now[1] <= e[3])
            {
                *keep = false;
                self.state.volume_off_terrain += p.vol[i];
                self.state.particles_off_terrain += 1;
                leaving(p, i);
                gone += 1;
                continue;
            }
            let from = before[i];
            let crossed = self.outlets.iter().any(|o| {
                o.points
                    .windows(2)
                    .any(|s| segments_cross(from, now, s[0], s[1]))
            });
            if crossed {
                *keep = false;
                self.state.volume_out += p.vol[i];
                self.state.particles_out += 1;
                leaving(p, i);
                gone += 1;
            }
        }
        if gone > 0 {
            p.retain(&self.keep);
        }
        gone
    }

    /// Releases the water due over [t, t + dt] from inlets and sources; returns how many
    /// particles were added.
    pub fn release(&mut self, p: &mut Particles, t: f64, dt: f64) -> usize {
        let before = p.len();
        let (a, s) = lattice(self.dx);
        for (k, inlet) in self.inlets.iter().enumerate() {
            let u = inlet.velocity(t + 0.5 * dt).max(0.0);
            self.state.advanced[k] += u * dt;
            let n = (inlet.width() / a).round().max(1.0) as usize;
            let along = inlet.width() / n as f64;
            let vol = inlet.depth * along * s;
            let nrm = inlet.normal();
            let dir = [
                (inlet.b[0] - inlet.a[0]) / inlet.width(),
                (inlet.b[1] - inlet.a[1]) / inlet.width(),
            ];
            while self.state.advanced[k] >= s {
                self.state.advanced[k] -= s;
                // The row left half a spacing in front of the inlet and has since moved on by
                // what the clock has left over.
                let off = 0.5 * s + self.state.advanced[k];
                let stagger = if self.state.rows[k].is_multiple_of(2) {
                    0.25
                } else {
                    -0.25
                };
                self.state.rows[k] += 1;
                for i in 0..n {
                    let f = (i as f64 + 0.5 + stagger) * along;
                    let at = [
                        inlet.a[0] + f * dir[0] + off * nrm[0],
                        inlet.a[1] + f * dir[1] + off * nrm[1],
                    ];
                    let v = [u * nrm[0], u * nrm[1]];
                    push(
                        &mut self.state,
                        p,
                        (at, v),
                        (vol, inlet.depth),
                        self.support,
                    );
                }
                self.state.volume_in += vol * n as f64;
            }
        }
        for (k, src) in self.sources.iter().enumerate() {
            self.state.owed[k] += src.discharge.volume(t, t + dt);
            let vol = src.depth * self.dx * self.dx;
            if self.state.owed[k] < vol {
                continue;
            }
            // Each particle goes where the water round the source leaves the most room, so
            // that a release does not land on a neighbour: one dropped 0.3 Δx from the last
            // one piled the released water up and kicked it apart (README, "Open
            // boundaries").
            let reach = SOURCE_RADIUS * self.dx + self.dx;
            let [lx, ly] = self.period.map(period_length);
            self.near.clear();
            for i in 0..p.len() {
                let off = [
                    min_image(p.x[i] - src.at[0], lx),
                    min_image(p.y[i] - src.at[1], ly),
                ];
                if off[0].hypot(off[1]) < reach {
                    self.near.push(off);
                }
            }
            while self.state.owed[k] >= vol {
                self.state.owed[k] -= vol;
                self.state.released[k] += 1;
                let off = roomiest(SOURCE_RADIUS * self.dx, &self.near);
                self.near.push(off);
                let at = [src.at[0] + off[0], src.at[1] + off[1]];
                push(
                    &mut self.state,
                    p,
                    (at, [0.0, 0.0]),
                    (vol, src.depth),
                    self.support,
                );
                self.state.volume_in += vol;
            }
        }
        p.len() - before
    }
}

/// The radius, in spacings, of the disc a source spreads its particles over.
const SOURCE_RADIUS: f64 = 0.5;

/// Of 64 points on a golden-angle spiral over the disc of `radius` round a source, the
/// first farthest from every point of `near` (all as offsets from the source; the spiral's
/// first point, 0.09 of the radius out, when `near` is empty).
fn roomiest(radius: f64, near: &[[f64; 2]]) -> [f64; 2] {
    let mut best = (f64::NEG_INFINITY, [0.0, 0.0]);
    for m in 0..64 {
        let r = radius * ((m as f64 + 0.5) / 64.0).sqrt();
        let phi = 2.399_963_229_728_653 * m as f64;
        let c = [r * phi.cos(), r * phi.sin()];
        let room = near
            .iter()
            .map(|q| (q[0] - c[0]).hypot(q[1] - c[1]))
            .fold(f64::INFINITY, f64::min);
        if room > best.0 {
            best = (room, c);
        }
    }
    best.1
}

/// Adds a particle (position and velocity, volume and depth) with the next free id and the
/// base support.
fn push(
    state: &mut OpeningsState,
    p: &mut Particles,
    (at, vel): ([f64; 2], [f64; 2]),
    (vol, depth): (f64, f64),
    support: f64,
) {
    p.push(at, vel, vol, depth);
    let last = p.len() - 1;
    p.id[last] = state.next_id;
    p.l[last] = support;
    state.next_id += 1;
}

/// Whether segment p0–p1 crosses segment q0–q1 (touching at p1 counts; at p0 does not, so a
/// particle sitting on an outlet is removed once, when it arrives).
fn segments_cross(p0: [f64; 2], p1: [f64; 2], q0: [f64; 2], q1: [f64; 2]) -> bool {
    use crate::geometry::orient;
    let d1 = orient(q0, q1, p0);
    let d2 = orient(q0, q1, p1);
    let d3 = orient(p0, p1, q0);
    let d4 = orient(p0, p1, q1);
    d1 * d2 <= 0.0 && d1 != 0.0 && d3 * d4 <= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hydrograph_interpolates_and_integrates_exactly() {
        let h = Hydrograph::Table(vec![[0.0, 0.0], [10.0, 20.0], [30.0, 0.0]]);
        assert_eq!(h.at(-5.0), 0.0);
        assert_eq!(h.at(5.0), 10.0);
        assert_eq!(h.at(20.0), 10.0);
        assert_eq!(h.at(99.0), 0.0);
        // Triangle of base 30 s and height 20 m³/s: 300 m³.
        assert!((h.volume(0.0, 30.0) - 300.0).abs() < 1e-12);
        assert!((h.volume(5.0, 20.0) - (75.0 + 150.0)).abs() < 1e-12);
        assert!((h.volume(-10.0, 40.0) - 300.0).abs() < 1e-12);
        assert!(
            Hydrograph::Table(vec![[1.0, 1.0], [1.0, 2.0]])
                .problem()
                .is_some()
        );
        assert!(Hydrograph::Constant(-1.0).problem().is_some());
        assert!(h.problem().is_none());
    }

    #[test]
    fn an_inlet_releases_its_discharge_to_within_one_row() {
        let q = 2.0;
        let mut o = Openings {
            inlets: vec![Inlet {
                a: [0.0, 1.0],
                b: [0.0, 0.0],
                depth: 0.5,
                flow: InletFlow::Discharge(Hydrograph::Constant(q)),
            }],
            dx: 0.05,
            ..Default::default()
        };
        o.start(0);
        let mut p = Particles::default();
        let dt = 1e-3;
        for k in 0..1000 {
            o.release(&mut p, k as f64 * dt, dt);
        }
        let (_, s) = lattice(0.05);
        let row = 0.5 * 1.0 * s;
        assert!((o.state.volume_in - q * 1.0).abs() <= row + 1e-12);
        assert!((p.total_volume() - o.state.volume_in).abs() < 1e-12);
        // Water enters on the left of a → b, here towards +x, moving at Q / (d W) = 4 m/s.
        assert!(p.x.iter().all(|&x| x > 0.0));
        assert!(p.u.iter().all(|&u| (u - 4.0).abs() < 1e-12));
        let mut ids = p.id.clone();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), p.len(), "ids are unique");
    }

    #[test]
    fn outlets_and_the_terrain_edge_remove_and_count() {
        let mut o = Openings {
            outlets: vec![Outlet {
                points: vec![[1.0, -1.0], [1.0, 1.0]],
            }],
            terrain_extent: Some([-5.0, -5.0, 5.0, 5.0]),
            dx: 0.1,
            ..Default::default()
        };
        o.start(3);
        let mut p = Particles::default();
        p.push([1.05, 0.0], [1.0, 0.0], 1.0, 1.0); // crossed x = 1 in the last 0.1 s
        p.push([0.5, 0.0], [1.0, 0.0], 2.0, 1.0); // has not
        p.push([5.5, 0.0], [0.0, 0.0], 4.0, 1.0); // off the terrain
        p.push([1.05, 2.0], [1.0, 0.0], 8.0, 1.0); // passed beside the outlet's end
        // Where they were before the drift: the first was shifted across at rest (its
        // velocity does not tell).
        let before = [[0.98, 0.0], [0.4, 0.0], [5.5, 0.0], [0.95, 2.0]];
        p.u[0] = 0.0;
        assert_eq!(o.remove_leaving(&mut p, &before, &mut |_, _| {}), 2);
        assert_eq!(p.id, vec![1, 3]);
        assert_eq!(o.state.volume_out, 1.0);
        assert_eq!(o.state.volume_off_terrain, 4.0);
        assert_eq!(
            (o.state.particles_out, o.state.particles_off_terrain),
            (1, 1)
        );
    }

    /// Openings of one source of `discharge` (m³/s) releasing 0.2 m particles at Δx = 0.1 m,
    /// started with no particles.
    fn one_source(at: [f64; 2], discharge: f64, period: [Option<[f64; 2]>; 2]) -> Openings {
        let mut o = Openings {
            sources: vec![Source {
                at,
                discharge: Hydrograph::Constant(discharge),
                depth: 0.2,
            }],
            dx: 0.1,
            period,
            ..Default::default()
        };
        o.start(0);
        o
    }

    #[test]
    fn a_point_source_spreads_its_releases_over_its_disc() {
        let mut o = one_source([3.0, 4.0], 0.01, [None, None]);
        let mut p = Particles::default();
        for k in 0..100 {
            o.release(&mut p, k as f64 * 0.01, 0.01);
        }
        // 0.01 m³ in 1 s as particles of 0.2 · 0.01 = 0.002 m³: 5 of them.
        assert_eq!(p.len(), 5);
        assert!((o.state.volume_in + o.state.owed[0] - 0.01).abs() < 1e-12);
        // Within the disc of 0.5 Δx, and spread over it: the farthest-point choice keeps at
        // least half the best spacing of 5 points in a disc of radius R (2R sin 36° = 1.18 R;
        // the greedy choice is within 2× of it), less the 64-point spiral's grain.
        let radius = SOURCE_RADIUS * 0.1;
        let mut closest = f64::INFINITY;
        for i in 0..p.len() {
            assert!((p.x[i] - 3.0).hypot(p.y[i] - 4.0) <= radius + 1e-12);
            for j in 0..i {
                closest = closest.min((p.x[i] - p.x[j]).hypot(p.y[i] - p.y[j]));
            }
        }
        println!("closest pair {closest:.4} m, disc radius {radius} m");
        assert!(closest > 0.5 * radius, "{closest}");
    }

    /// Room is measured across a periodic seam: water just across it counts. A source on
    /// the seam x = 0 of a period [0, 10) with a particle at x = 9.99 (0.01 m away through
    /// the seam) puts its release well clear of it; measured without the wrap, the particle
    /// is 9.99 m off, and the release lands 0.005 m from the source, 0.015 m from it.
    #[test]
    fn a_source_on_a_periodic_seam_sees_the_water_across_it() {
        let mut o = one_source([0.0, 4.0], 0.003, [Some([0.0, 10.0]), None]);
        let mut p = Particles::default();
        p.push([9.99, 4.0], [0.0, 0.0], 0.002, 0.2);
        o.release(&mut p, 0.0, 1.0);
        assert_eq!(p.len(), 2);
        let dx = p.x[1] - 9.99;
        let d = (dx - 10.0 * (dx / 10.0).round()).hypot(p.y[1] - 4.0);
        println!("released {d:.4} m from the particle across the seam");
        assert!(d > 0.5 * SOURCE_RADIUS * 0.1, "{d}");
    }
}
