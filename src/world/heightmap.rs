//! The gridded bed: a DEM's cells as a bilinear surface, and what its NODATA cells became.
//!
//! Read from files by [`crate::world::dem`]; used by [`crate::world::terrain::Terrain::Grid`].

use std::path::Path;

use crate::error::{Error, Result};

/// What a scene makes of the NODATA cells of a DEM (`[terrain] nodata`).
///
/// Either way the holes are filled for the bed lookups by a dilation fill: each NODATA cell
/// next to valid ones takes the mean of its valid neighbours (of the 8 around it), then the
/// next ring inwards the mean of the cells filled before it, and so on. The bed so continues
/// the surrounding terrain without a step, so the slope term sees no cliff at the hole's
/// edge; the fill is a smooth guess, not data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Nodata {
    /// The holes are walls: loops round them keep every particle out (for areas outside the
    /// survey, or masked buildings). See [`crate::world::terrain_walls::nodata_walls`].
    Wall,
    /// The holes are ordinary land on the filled bed: dry unless water reaches them.
    Dry,
}

/// The NODATA cells of a heightmap that was read with a [`Nodata`] policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Holes {
    /// What the scene made of them.
    pub policy: Nodata,
    /// One flag per cell, row-major with row 0 = south like the values: true on a hole.
    pub mask: Vec<bool>,
}

/// A gridded DEM of `nx * ny` square cells of side `cell` metres.
///
/// Values are bed elevations (metres) sampled at cell CENTRES: value `(i, j)` sits at
/// `x = origin[0] + (i + 0.5) * cell`, `y = origin[1] + (j + 0.5) * cell`. Storage is row-major with
/// row 0 = SOUTH (`z[j * nx + i]`). Between centres the surface is bilinear; beyond the outer
/// centres it is extended as a constant (clamped), so the gradient component across the edge is
/// zero there.
///
/// A DEM read with a [`Nodata`] policy keeps which cells were holes ([`Heightmap::holes`]);
/// their values are the dilation fill.
#[derive(Debug, Clone, PartialEq)]
pub struct Heightmap {
    nx: usize,
    ny: usize,
    origin: [f64; 2],
    cell: f64,
    z: Vec<f64>,
    min: f64,
    max: f64,
    holes: Option<Holes>,
}

impl Heightmap {
    /// A heightmap from values in metres, row-major with row 0 = south; `origin` is the SW corner
    /// of the grid and `cell` the side of a cell, both in metres.
    ///
    /// # Panics
    /// If `nx` or `ny` is 0, `z.len() != nx * ny`, `cell` is not positive and finite, or a value
    /// or the origin is not finite. Use [`Heightmap::try_new`] for data that comes from a user.
    pub fn new(nx: usize, ny: usize, origin: [f64; 2], cell: f64, z: Vec<f64>) -> Heightmap {
        match Heightmap::try_new(nx, ny, origin, cell, z) {
            Ok(h) => h,
            Err(e) => panic!("Heightmap::new: {e}"),
        }
    }

    /// Like [`Heightmap::new`], returning an error instead of panicking.
    pub fn try_new(
        nx: usize,
        ny: usize,
        origin: [f64; 2],
        cell: f64,
        z: Vec<f64>,
    ) -> Result<Heightmap> {
        let nowhere = Path::new("");
        if nx == 0 || ny == 0 {
            return Err(Error::input(
                nowhere,
                "heightmap size",
                format!("a heightmap needs at least one cell, got {nx} x {ny}"),
                "give nx >= 1 and ny >= 1",
            ));
        }
        if Some(z.len()) != nx.checked_mul(ny) {
            return Err(Error::input(
                nowhere,
                "heightmap values",
                format!("expected nx * ny = {nx} * {ny} values, found {}", z.len()),
                "pass one value per cell",
            ));
        }
        if !(cell.is_finite() && cell > 0.0) {
            return Err(Error::input(
                nowhere,
                "heightmap cell size",
                format!("the cell size must be a positive number of metres, got {cell}"),
                "pass a positive cell size",
            ));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(Error::input(
                nowhere,
                "heightmap origin",
                format!("the origin must be finite, got {origin:?}"),
                "pass a finite origin",
            ));
        }
        if let Some(k) = z.iter().position(|v| !v.is_finite()) {
            let count = z.iter().filter(|v| !v.is_finite()).count();
            return Err(Error::input(
                nowhere,
                format!("cell (i = {}, j = {})", k % nx, k / nx),
                format!("{count} value(s) are not finite numbers"),
                "fill the holes or crop the DEM",
            ));
        }
        Ok(Heightmap::from_parts(nx, ny, origin, cell, z))
    }

    /// Assumes the checks of `try_new` have been done.
    pub(crate) fn from_parts(
        nx: usize,
        ny: usize,
        origin: [f64; 2],
        cell: f64,
        z: Vec<f64>,
    ) -> Heightmap {
        let (min, max) = z
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        Heightmap {
            nx,
            ny,
            origin,
            cell,
            z,
            min,
            max,
            holes: None,
        }
    }

    /// A grid whose non-finite values are holes, filled and remembered under `policy`.
    /// `path` names the file in the error for a grid that is all holes.
    pub(crate) fn with_holes(
        nx: usize,
        ny: usize,
        origin: [f64; 2],
        cell: f64,
        mut z: Vec<f64>,
        policy: Nodata,
        path: &Path,
    ) -> Result<Heightmap> {
        let mask: Vec<bool> = z.iter().map(|v| !v.is_finite()).collect();
        if mask.iter().all(|&h| h) {
            return Err(Error::input(
                path,
                "",
                format!(
                    "every one of the {nx} x {ny} cells is NODATA or NaN: there is no terrain to fill the holes from"
                ),
                "check the NODATA value (GDAL_NODATA or NODATA_value) and the band: is this the elevation raster?",
            ));
        }
        fill_holes(nx, ny, &mut z, &mask);
        let mut hm = Heightmap::from_parts(nx, ny, origin, cell, z);
        hm.holes = Some(Holes { policy, mask });
        Ok(hm)
    }

    /// Number of cells west to east.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Number of cells south to north.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Side of a cell, metres.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// SW corner of the grid (not of the first centre), metres.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// Moves the grid so that its SW corner is at `origin` (metres).
    pub fn set_origin(&mut self, origin: [f64; 2]) {
        self.origin = origin;
    }

    /// The values (metres), row-major, row 0 = south.
    pub fn values(&self) -> &[f64] {
        &self.z
    }

    /// The value of cell `(i, j)` (column `i` from the west, row `j` from the south), metres.
    pub fn at(&self, i: usize, j: usize) -> Option<f64> {
        if i < self.nx && j < self.ny {
            Some(self.z[j * self.nx + i])
        } else {
            None
        }
    }

    /// `[xmin, ymin, xmax, ymax]`: the outer edges of the cells, metres.
    pub fn extent(&self) -> [f64; 4] {
        [
            self.origin[0],
            self.origin[1],
            self.origin[0] + self.nx as f64 * self.cell,
            self.origin[1] + self.ny as f64 * self.cell,
        ]
    }

    /// Smallest and largest value, metres.
    pub fn min_max(&self) -> (f64, f64) {
        (self.min, self.max)
    }

    /// The NODATA cells and the scene's policy for them; `None` for a DEM without holes (or
    /// one read without a policy, which refuses holes).
    pub fn holes(&self) -> Option<&Holes> {
        self.holes.as_ref()
    }

    /// Bed elevation at `(x, y)` (metres): bilinear between cell centres, clamped beyond them.
    #[inline]
    pub fn elevation(&self, x: f64, y: f64) -> f64 {
        let ax = axis(x - self.origin[0], self.cell, self.nx);
        let ay = axis(y - self.origin[1], self.cell, self.ny);
        let [z00, z10, z01, z11] = self.corners(&ax, &ay);
        let (fx, fy) = (ax.frac, ay.frac);
        (1.0 - fy) * ((1.0 - fx) * z00 + fx * z10) + fy * ((1.0 - fx) * z01 + fx * z11)
    }

    /// `[db/dx, db/dy]` (metres per metre): the exact derivative of the bilinear patch holding
    /// `(x, y)`. On a line between two patches the patch to the east / north is used; beyond the
    /// outer centres the component across the edge is zero.
    #[inline]
    pub fn gradient(&self, x: f64, y: f64) -> [f64; 2] {
        let ax = axis(x - self.origin[0], self.cell, self.nx);
        let ay = axis(y - self.origin[1], self.cell, self.ny);
        let [z00, z10, z01, z11] = self.corners(&ax, &ay);
        let (fx, fy) = (ax.frac, ay.frac);
        let gx = if ax.inside {
            ((1.0 - fy) * (z10 - z00) + fy * (z11 - z01)) / self.cell
        } else {
            0.0
        };
        let gy = if ay.inside {
            ((1.0 - fx) * (z01 - z00) + fx * (z11 - z10)) / self.cell
        } else {
            0.0
        };
        [gx, gy]
    }

    #[inline]
    fn corners(&self, ax: &Axis, ay: &Axis) -> [f64; 4] {
        let r0 = ay.i0 * self.nx;
        let r1 = ay.i1 * self.nx;
        [
            self.z[r0 + ax.i0],
            self.z[r0 + ax.i1],
            self.z[r1 + ax.i0],
            self.z[r1 + ax.i1],
        ]
    }
}

/// Where a coordinate falls along one axis of the grid.
struct Axis {
    /// Lower and upper centre index of the patch.
    i0: usize,
    i1: usize,
    /// Fraction of the way from centre `i0` to centre `i1`, in [0, 1].
    frac: f64,
    /// False beyond the outer centres (clamped, so no slope along this axis).
    inside: bool,
}

/// `t` is the distance from the grid's SW corner along the axis, metres.
#[inline]
fn axis(t: f64, cell: f64, n: usize) -> Axis {
    if n < 2 {
        return Axis {
            i0: 0,
            i1: 0,
            frac: 0.0,
            inside: false,
        };
    }
    let u = t / cell - 0.5; // continuous centre index
    let last = (n - 1) as f64;
    if u < 0.0 {
        Axis {
            i0: 0,
            i1: 1,
            frac: 0.0,
            inside: false,
        }
    } else if u > last {
        Axis {
            i0: n - 2,
            i1: n - 1,
            frac: 1.0,
            inside: false,
        }
    } else {
        // u in [0, last], or NaN (which gives index 0 and a NaN result, never a panic).
        let i0 = (u.floor() as usize).min(n - 2);
        Axis {
            i0,
            i1: i0 + 1,
            frac: u - i0 as f64,
            inside: true,
        }
    }
}

/// The dilation fill of [`Nodata`]: the holes (`hole[k]`) next to known cells take the mean
/// of their known neighbours (8-connected), then the holes next to those, ring by ring,
/// each ring from the cells known before it. Every hole gets a value as long as one cell is
/// known. Linear in the number of cells: each hole is queued once, by breadth-first layers.
fn fill_holes(nx: usize, ny: usize, z: &mut [f64], hole: &[bool]) {
    let neighbours = |k: usize| {
        let (i, j) = ((k % nx) as isize, (k / nx) as isize);
        (-1..=1isize)
            .flat_map(move |dj| (-1..=1isize).map(move |di| (i + di, j + dj)))
            .filter(move |&(a, b)| {
                (a, b) != (i, j) && a >= 0 && b >= 0 && (a as usize) < nx && (b as usize) < ny
            })
            .map(move |(a, b)| b as usize * nx + a as usize)
    };
    let mut known: Vec<bool> = hole.iter().map(|h| !h).collect();
    let mut queued = known.clone();
    let mut ring: Vec<usize> = (0..z.len())
        .filter(|&k| hole[k] && neighbours(k).any(|n| known[n]))
        .collect();
    for &k in &ring {
        queued[k] = true;
    }
    while !ring.is_empty() {
        let filled: Vec<f64> = ring
            .iter()
            .map(|&k| {
                let (sum, n) = neighbours(k)
                    .filter(|&n| known[n])
                    .fold((0.0, 0usize), |(s, c), n| (s + z[n], c + 1));
                sum / n as f64
            })
            .collect();
        for (&k, v) in ring.iter().zip(filled) {
            z[k] = v;
            known[k] = true;
        }
        let mut next = Vec::new();
        for &k in &ring {
            for n in neighbours(k) {
                if !queued[n] {
                    queued[n] = true;
                    next.push(n);
                }
            }
        }
        ring = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// Small deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn plane_grid() -> (Heightmap, impl Fn(f64, f64) -> f64) {
        let (nx, ny, origin, cell) = (7, 5, [10.0, -5.0], 2.5);
        let f = |x: f64, y: f64| 3.0 + 0.2 * x - 0.1 * y;
        let mut z = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let x = origin[0] + (i as f64 + 0.5) * cell;
                let y = origin[1] + (j as f64 + 0.5) * cell;
                z.push(f(x, y));
            }
        }
        (Heightmap::new(nx, ny, origin, cell, z), f)
    }

    #[test]
    fn bilinear_reproduces_a_plane_and_its_gradient() {
        let (h, f) = plane_grid();
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        // Centres span x in [11.25, 26.25], y in [-3.75, 6.25].
        for _ in 0..200 {
            let x = 11.25 + 15.0 * rng.next();
            let y = -3.75 + 10.0 * rng.next();
            assert_abs_diff_eq!(h.elevation(x, y), f(x, y), epsilon = 1e-12);
            let g = h.gradient(x, y);
            assert_abs_diff_eq!(g[0], 0.2, epsilon = 1e-12);
            assert_abs_diff_eq!(g[1], -0.1, epsilon = 1e-12);
        }
        // Exactly on the centres, including the corners.
        assert_abs_diff_eq!(h.elevation(11.25, -3.75), f(11.25, -3.75), epsilon = 1e-12);
        assert_abs_diff_eq!(h.elevation(26.25, 6.25), f(26.25, 6.25), epsilon = 1e-12);
    }

    #[test]
    fn clamped_beyond_the_outer_centres() {
        let (h, f) = plane_grid();
        // West of the first centre column: constant in x, still sloped in y.
        assert_abs_diff_eq!(h.elevation(-100.0, 1.0), f(11.25, 1.0), epsilon = 1e-12);
        let g = h.gradient(-100.0, 1.0);
        assert_eq!(g[0], 0.0);
        assert_abs_diff_eq!(g[1], -0.1, epsilon = 1e-12);
        // North-east beyond both: the corner value, no slope.
        assert_abs_diff_eq!(h.elevation(1e6, 1e6), f(26.25, 6.25), epsilon = 1e-12);
        assert_eq!(h.gradient(1e6, 1e6), [0.0, 0.0]);
        // Between the grid edge and the outer centre: still clamped.
        assert_abs_diff_eq!(h.elevation(10.5, -4.5), f(11.25, -3.75), epsilon = 1e-12);
        assert_eq!(h.extent(), [10.0, -5.0, 27.5, 7.5]);
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (nx, ny, cell) = (9, 6, 3.0);
        let mut rng = Rng(12345);
        let z: Vec<f64> = (0..nx * ny).map(|_| 50.0 * rng.next() - 10.0).collect();
        let h = Heightmap::new(nx, ny, [-4.0, 2.0], cell, z);
        let eps = 1e-5;
        for _ in 0..300 {
            // A patch between centres (i, i+1) and (j, j+1), away from its edges.
            let i = (rng.next() * (nx - 1) as f64) as usize;
            let j = (rng.next() * (ny - 1) as f64) as usize;
            let x = -4.0 + (i as f64 + 0.5 + 0.1 + 0.8 * rng.next()) * cell;
            let y = 2.0 + (j as f64 + 0.5 + 0.1 + 0.8 * rng.next()) * cell;
            let fd_x = (h.elevation(x + eps, y) - h.elevation(x - eps, y)) / (2.0 * eps);
            let fd_y = (h.elevation(x, y + eps) - h.elevation(x, y - eps)) / (2.0 * eps);
            let g = h.gradient(x, y);
            assert_abs_diff_eq!(g[0], fd_x, epsilon = 1e-7);
            assert_abs_diff_eq!(g[1], fd_y, epsilon = 1e-7);
        }
    }
    #[test]
    fn try_new_refuses_bad_grids() {
        assert!(Heightmap::try_new(0, 1, [0.0, 0.0], 1.0, vec![]).is_err());
        assert!(Heightmap::try_new(2, 2, [0.0, 0.0], 1.0, vec![1.0; 3]).is_err());
        assert!(Heightmap::try_new(1, 1, [0.0, 0.0], 0.0, vec![1.0]).is_err());
        let e = Heightmap::try_new(2, 1, [0.0, 0.0], 1.0, vec![1.0, f64::NAN]).unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("cell (i = 1, j = 0)") && e.contains("fill the holes"),
            "{e}"
        );
        // A single cell is a constant terrain.
        let one = Heightmap::new(1, 1, [0.0, 0.0], 1.0, vec![7.0]);
        assert_eq!(one.elevation(-3.0, 9.0), 7.0);
        assert_eq!(one.gradient(0.5, 0.5), [0.0, 0.0]);
        // NaN coordinates give NaN, not a panic.
        assert!(one.elevation(f64::NAN, 0.0).is_finite());
        let (h, _) = plane_grid();
        assert!(h.elevation(f64::NAN, 0.0).is_nan());
    }
}
