//! The terrain: the bed elevation `b(x, y)` under the water column.
//!
//! Everything here is in metres: scene coordinates `x` (east) and `y` (north), elevations `b`
//! (positive up, the same datum as the free surface `eta = b + h`). The solver needs `b` to place
//! the free surface and its gradient `grad b` for the bed-slope source term (E4b in the design
//! doc), so every terrain answers both, and the gradient is the exact derivative of the
//! interpolant, not a finite difference.
//!
//! A terrain is described in the scene by a [`TerrainSpec`] (TOML table `[terrain]`) and built
//! into a [`Terrain`] with [`TerrainSpec::build`]. Gridded terrains are held as a [`Heightmap`],
//! read from an ESRI ASCII grid (`.asc`) or an 8/16-bit greyscale PNG.

use std::fs;
use std::io::{BufReader, ErrorKind};
use std::path::{Path, PathBuf};

use image::codecs::png::PngDecoder;
use image::{ColorType, DynamicImage, ImageDecoder};

use crate::{Error, Result};

/// How a scene describes its terrain (TOML table `[terrain]`, selected by `kind`).
///
/// All lengths and elevations are in metres.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerrainSpec {
    /// `b = elevation` everywhere.
    Flat {
        /// Bed elevation, metres (default 0).
        #[serde(default)]
        elevation: f64,
    },
    /// `b = z0 + slope[0]*x + slope[1]*y`.
    Plane {
        /// Bed elevation at the scene origin, metres (default 0).
        #[serde(default)]
        z0: f64,
        /// Bed gradient `[db/dx, db/dy]`, metres per metre.
        slope: [f64; 2],
    },
    /// `b = z0 * |p - centre|^2 / radius^2`  (Thacker's basin).
    Paraboloid {
        /// Bed elevation at distance `radius` from the centre, metres.
        z0: f64,
        /// Radius at which `b = z0`, metres; must be positive.
        radius: f64,
        /// Lowest point of the basin, metres (default `[0, 0]`).
        #[serde(default)]
        centre: [f64; 2],
    },
    /// A gridded DEM: ESRI ASCII `.asc`, or 8/16-bit greyscale `.png`.
    Heightmap {
        /// The DEM file, relative to the scene file's folder (or absolute).
        file: PathBuf,
        /// PNG only: metres per pixel (else from the sidecar `NAME.json`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        cell_size: Option<f64>,
        /// PNG only: elevation of pixel value 0, metres (else from the sidecar).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        z_min: Option<f64>,
        /// PNG only: elevation of the largest pixel value (255 or 65535), metres
        /// (else from the sidecar).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        z_max: Option<f64>,
        /// SW corner of the grid in scene coordinates, metres. Default `[0, 0]` for a PNG; for an
        /// `.asc` the default comes from its `xllcorner`/`yllcorner` (or `xllcenter`/`yllcenter`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        origin: Option<[f64; 2]>,
    },
}

impl TerrainSpec {
    /// Builds the terrain; `base_dir` is the folder relative paths are resolved against.
    ///
    /// Errors about the spec's own values (a non-positive radius, say) name no file, since the
    /// scene file is not known here; [`TerrainSpec::build_for_scene`] names it.
    pub fn build(&self, base_dir: &Path) -> Result<Terrain> {
        self.build_inner(base_dir, Path::new(""))
    }

    /// Like [`TerrainSpec::build`], for a spec read from `scene_file`: relative paths are
    /// resolved against the scene file's folder, and errors in the spec name the scene file.
    pub fn build_for_scene(&self, scene_file: &Path) -> Result<Terrain> {
        let base = scene_file.parent().unwrap_or(Path::new(""));
        self.build_inner(base, scene_file)
    }

    fn build_inner(&self, base_dir: &Path, scene: &Path) -> Result<Terrain> {
        match self {
            TerrainSpec::Flat { elevation } => {
                finite_key(*elevation, scene, "elevation")?;
                Ok(Terrain::Flat(*elevation))
            }
            TerrainSpec::Plane { z0, slope } => {
                finite_key(*z0, scene, "z0")?;
                finite_key(slope[0], scene, "slope")?;
                finite_key(slope[1], scene, "slope")?;
                Ok(Terrain::Plane {
                    z0: *z0,
                    slope: *slope,
                })
            }
            TerrainSpec::Paraboloid { z0, radius, centre } => {
                finite_key(*z0, scene, "z0")?;
                finite_key(centre[0], scene, "centre")?;
                finite_key(centre[1], scene, "centre")?;
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(Error::input(
                        scene,
                        "[terrain] radius",
                        format!(
                            "the paraboloid radius must be a positive number of metres, got {radius}"
                        ),
                        "set `radius` to the distance from the centre at which the bed reaches z0, e.g. radius = 1000.0",
                    ));
                }
                Ok(Terrain::Paraboloid {
                    z0: *z0,
                    radius: *radius,
                    centre: *centre,
                })
            }
            TerrainSpec::Heightmap {
                file,
                cell_size,
                z_min,
                z_max,
                origin,
            } => {
                let path = if file.is_absolute() {
                    file.clone()
                } else {
                    base_dir.join(file)
                };
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(|e| e.to_ascii_lowercase());
                // Named against the scene's `file` key: that is where the fix goes.
                if !scene.as_os_str().is_empty()
                    && matches!(ext.as_deref(), Some("asc" | "png"))
                    && fs::metadata(&path).is_err_and(|e| e.kind() == ErrorKind::NotFound)
                {
                    return Err(Error::input(
                        scene,
                        "[terrain] file",
                        format!(
                            "heightmap file `{}` not found (tried {})",
                            file.display(),
                            tried(&path).display()
                        ),
                        "check the `file` key in [terrain]: a relative path is resolved against the scene file's folder",
                    ));
                }
                let mut hm = match ext.as_deref() {
                    Some("asc") => {
                        for (key, value) in
                            [("cell_size", cell_size), ("z_min", z_min), ("z_max", z_max)]
                        {
                            if value.is_some() {
                                return Err(Error::input(
                                    scene,
                                    format!("[terrain] {key}"),
                                    format!(
                                        "`{key}` only applies to PNG heightmaps, but `{}` is an ESRI ASCII grid whose header sets its cell size and elevations",
                                        file.display()
                                    ),
                                    format!("remove `{key}` from [terrain]"),
                                ));
                            }
                        }
                        Heightmap::from_asc(&path)?
                    }
                    Some("png") => {
                        if !path.is_file() {
                            return Err(not_found(&path));
                        }
                        let (cell, lo, hi) = png_params(&path, scene, *cell_size, *z_min, *z_max)?;
                        Heightmap::from_png(&path, cell, lo, hi)?
                    }
                    _ => {
                        return Err(Error::input(
                            scene,
                            "[terrain] file",
                            format!(
                                "cannot tell the heightmap format of `{}`: its name ends neither in .asc nor in .png",
                                file.display()
                            ),
                            "give an ESRI ASCII grid (.asc) or an 8/16-bit greyscale PNG (.png)",
                        ));
                    }
                };
                if let Some(o) = origin {
                    finite_key(o[0], scene, "origin")?;
                    finite_key(o[1], scene, "origin")?;
                    hm.origin = *o;
                }
                Ok(Terrain::Grid(hm))
            }
        }
    }
}

/// A built terrain: evaluates the bed elevation `b(x, y)` (metres) and its gradient.
#[derive(Debug, Clone, PartialEq)]
pub enum Terrain {
    /// `b = value` everywhere.
    Flat(f64),
    /// `b = z0 + slope[0]*x + slope[1]*y`.
    Plane {
        /// Elevation at the origin, metres.
        z0: f64,
        /// `[db/dx, db/dy]`, metres per metre.
        slope: [f64; 2],
    },
    /// `b = z0 * |p - centre|^2 / radius^2`.
    Paraboloid {
        /// Elevation at distance `radius` from the centre, metres.
        z0: f64,
        /// Positive radius, metres.
        radius: f64,
        /// Centre of the basin, metres.
        centre: [f64; 2],
    },
    /// Bilinear interpolation of a gridded DEM.
    Grid(Heightmap),
}

impl Terrain {
    /// The same bed in coordinates whose origin is `o` (scene coordinates, m): the returned
    /// terrain's b(x, y) is this one's b(x + o_x, y + o_y).
    pub fn translated(&self, o: [f64; 2]) -> Terrain {
        match self {
            Terrain::Flat(z) => Terrain::Flat(*z),
            Terrain::Plane { z0, slope } => Terrain::Plane {
                z0: z0 + slope[0] * o[0] + slope[1] * o[1],
                slope: *slope,
            },
            Terrain::Paraboloid { z0, radius, centre } => Terrain::Paraboloid {
                z0: *z0,
                radius: *radius,
                centre: [centre[0] - o[0], centre[1] - o[1]],
            },
            Terrain::Grid(hm) => {
                let mut hm = hm.clone();
                let g = hm.origin();
                hm.set_origin([g[0] - o[0], g[1] - o[1]]);
                Terrain::Grid(hm)
            }
        }
    }

    /// Bed elevation `b(x, y)` in metres at scene point `(x, y)` (metres).
    #[inline]
    pub fn elevation(&self, x: f64, y: f64) -> f64 {
        match self {
            Terrain::Flat(b) => *b,
            Terrain::Plane { z0, slope } => z0 + slope[0] * x + slope[1] * y,
            Terrain::Paraboloid { z0, radius, centre } => {
                let dx = x - centre[0];
                let dy = y - centre[1];
                z0 * (dx * dx + dy * dy) / (radius * radius)
            }
            Terrain::Grid(h) => h.elevation(x, y),
        }
    }

    /// Analytic gradient of the interpolant (for the grid: derivative of the bilinear patch).
    ///
    /// Returns `[db/dx, db/dy]` (metres per metre), the slope that enters the E4b source term.
    #[inline]
    pub fn gradient(&self, x: f64, y: f64) -> [f64; 2] {
        match self {
            Terrain::Flat(_) => [0.0, 0.0],
            Terrain::Plane { slope, .. } => *slope,
            Terrain::Paraboloid { z0, radius, centre } => {
                let k = 2.0 * z0 / (radius * radius);
                [k * (x - centre[0]), k * (y - centre[1])]
            }
            Terrain::Grid(h) => h.gradient(x, y),
        }
    }

    /// True when the gradient is zero everywhere, so the solver can skip the slope term.
    pub fn is_flat(&self) -> bool {
        match self {
            Terrain::Flat(_) => true,
            Terrain::Plane { slope, .. } => slope[0] == 0.0 && slope[1] == 0.0,
            Terrain::Paraboloid { z0, .. } => *z0 == 0.0,
            Terrain::Grid(h) => {
                let (lo, hi) = h.min_max();
                lo == hi
            }
        }
    }

    /// [xmin, ymin, xmax, ymax] of the data, None for analytic (unbounded) terrains.
    ///
    /// For a grid this is the outer edge of its cells, metres.
    pub fn extent(&self) -> Option<[f64; 4]> {
        match self {
            Terrain::Grid(h) => Some(h.extent()),
            _ => None,
        }
    }
}

/// A gridded DEM of `nx * ny` square cells of side `cell` metres.
///
/// Values are bed elevations (metres) sampled at cell CENTRES: value `(i, j)` sits at
/// `x = origin[0] + (i + 0.5) * cell`, `y = origin[1] + (j + 0.5) * cell`. Storage is row-major with
/// row 0 = SOUTH (`z[j * nx + i]`). Between centres the surface is bilinear; beyond the outer
/// centres it is extended as a constant (clamped), so the gradient component across the edge is
/// zero there.
#[derive(Debug, Clone, PartialEq)]
pub struct Heightmap {
    nx: usize,
    ny: usize,
    origin: [f64; 2],
    cell: f64,
    z: Vec<f64>,
    min: f64,
    max: f64,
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
    fn from_parts(nx: usize, ny: usize, origin: [f64; 2], cell: f64, z: Vec<f64>) -> Heightmap {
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
        }
    }

    /// Reads an ESRI ASCII grid (`.asc`).
    ///
    /// Header keys (case-insensitive, any order): `ncols`, `nrows`, `xllcorner` or `xllcenter`,
    /// `yllcorner` or `yllcenter`, `cellsize`, optional `NODATA_value`. The first data row is the
    /// NORTH edge; it becomes the last row here. The origin is the SW corner from the header.
    /// Cells equal to NODATA_value, or NaN, are refused for now.
    pub fn from_asc(path: &Path) -> Result<Heightmap> {
        let bytes = match fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == ErrorKind::NotFound => return Err(not_found(path)),
            Err(e) => return Err(Error::io(path, e)),
        };
        let text = match String::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                let at = e.utf8_error().valid_up_to();
                let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
                return Err(Error::input(
                    path,
                    format!("line {line}"),
                    "not a text file (invalid UTF-8): is this really an ESRI ASCII grid?",
                    "export the DEM as ESRI ASCII grid (.asc) text",
                ));
            }
        };
        parse_asc(&text, path)
    }

    /// Reads an 8- or 16-bit greyscale PNG: pixel `p` becomes `z_min + p * (z_max - z_min) / maxval`
    /// metres (`maxval` = 255 or 65535), each pixel one cell of `cell` metres. Row 0 of the PNG is
    /// NORTH. The origin is `[0, 0]`.
    pub fn from_png(path: &Path, cell: f64, z_min: f64, z_max: f64) -> Result<Heightmap> {
        check_png_scale(path, "cell size", "z_min", "z_max", cell, z_min, z_max)?;
        let mut file = match fs::File::open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == ErrorKind::NotFound => return Err(not_found(path)),
            Err(e) => return Err(Error::io(path, e)),
        };
        check_png_signature(&mut file, path)?;
        let corrupt = |e: image::ImageError| match e {
            image::ImageError::Limits(_) => Error::input(
                path,
                "",
                format!("the PNG is too large to load: {e}"),
                "crop or coarsen the DEM (at most 512 MiB of pixel data)",
            ),
            _ => Error::input(
                path,
                "after the 8-byte signature",
                format!("not a readable PNG (corrupt or cut short): {e}"),
                "re-export the heightmap as an 8- or 16-bit greyscale PNG",
            ),
        };
        let decoder = PngDecoder::with_limits(BufReader::new(file), image::Limits::default())
            .map_err(corrupt)?;
        let colour = decoder.color_type();
        match colour {
            ColorType::L8 | ColorType::L16 => {}
            ColorType::La8 | ColorType::La16 => {
                return Err(Error::input(
                    path,
                    "colour type",
                    "the PNG is greyscale with an alpha channel (or a transparency key); a heightmap has no transparency",
                    "save it as plain 8- or 16-bit greyscale without alpha",
                ));
            }
            other => return Err(colour_error(path, other)),
        }
        let image = DynamicImage::from_decoder(decoder).map_err(corrupt)?;
        let (w, h) = (image.width() as usize, image.height() as usize);
        let (raw, maxval): (Vec<f64>, f64) = match image {
            DynamicImage::ImageLuma8(b) => {
                (b.into_raw().into_iter().map(f64::from).collect(), 255.0)
            }
            DynamicImage::ImageLuma16(b) => {
                (b.into_raw().into_iter().map(f64::from).collect(), 65535.0)
            }
            other => return Err(colour_error(path, other.color())),
        };
        if w == 0 || h == 0 || raw.len() != w * h {
            return Err(Error::input(
                path,
                "",
                format!(
                    "the PNG decoded to {w} x {h} pixels with {} values",
                    raw.len()
                ),
                "re-export the heightmap as an 8- or 16-bit greyscale PNG",
            ));
        }
        let scale = (z_max - z_min) / maxval;
        let mut z = vec![0.0; w * h];
        for (r, row) in raw.chunks_exact(w).enumerate() {
            let j = h - 1 - r;
            for (dst, &p) in z[j * w..(j + 1) * w].iter_mut().zip(row) {
                *dst = z_min + p * scale;
            }
        }
        Ok(Heightmap::from_parts(w, h, [0.0, 0.0], cell, z))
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

    /// Writes the grid as ESRI ASCII text (first data row = north, `xllcorner`/`yllcorner` = the
    /// SW corner). Values are written in Rust's shortest round-trip form, so reading the text back
    /// with [`Heightmap::from_asc`] gives the same numbers.
    pub fn to_asc_string(&self) -> String {
        let mut s = format!(
            "ncols {}\nnrows {}\nxllcorner {}\nyllcorner {}\ncellsize {}\n",
            self.nx, self.ny, self.origin[0], self.origin[1], self.cell
        );
        for j in (0..self.ny).rev() {
            let row = &self.z[j * self.nx..(j + 1) * self.nx];
            let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }

    /// Writes [`Heightmap::to_asc_string`] to `path`.
    pub fn write_asc(&self, path: &Path) -> Result<()> {
        fs::write(path, self.to_asc_string()).map_err(|e| Error::io(path, e))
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

/// `path` made absolute through its folder, where that folder exists: the path a user can
/// check.
pub(crate) fn tried(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    fs::canonicalize(dir)
        .map(|d| d.join(path.file_name().unwrap_or_default()))
        .unwrap_or_else(|_| path.to_path_buf())
}

fn not_found(path: &Path) -> Error {
    Error::input(
        path,
        "",
        format!("heightmap file not found (tried {})", tried(path).display()),
        "check the `file` key in [terrain]: a relative path is resolved against the scene file's folder",
    )
}

fn finite_key(v: f64, scene: &Path, key: &str) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::input(
            scene,
            format!("[terrain] {key}"),
            format!("`{key}` must be a finite number, got {v}"),
            format!("give `{key}` a finite value in metres"),
        ))
    }
}

/// Checks that `file` starts with the PNG signature and rewinds it. A file that does not is
/// named by what it looks like, since a DEM saved as GeoTIFF or ESRI ASCII and renamed .png
/// is the likely mistake, and each has its own fix.
fn check_png_signature(file: &mut fs::File, path: &Path) -> Result<()> {
    use std::io::{Read, Seek};
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    let mut head = Vec::with_capacity(8);
    (&mut *file)
        .take(8)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    file.rewind().map_err(|e| Error::io(path, e))?;
    if head == SIGNATURE {
        return Ok(());
    }
    let bytes: Vec<String> = head.iter().map(|b| format!("{b:02x}")).collect();
    let (what, fix) = if head.starts_with(b"II*\0") || head.starts_with(b"MM\0*") {
        (
            "not a PNG: the file is a TIFF (GeoTIFF?) image".to_string(),
            "convert it to an ESRI ASCII grid (e.g. gdal_translate -of AAIGrid dem.tif dem.asc) and point [terrain] file at the .asc",
        )
    } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
        (
            "not a PNG: the file is a JPEG image".to_string(),
            "JPEG is lossy and has no elevations; export the DEM as a 16-bit greyscale PNG or an ESRI ASCII grid",
        )
    } else if head.to_ascii_lowercase().starts_with(b"ncols") {
        (
            "not a PNG: the file is an ESRI ASCII grid (text)".to_string(),
            "rename it to .asc and drop cell_size, z_min and z_max from [terrain]",
        )
    } else {
        (
            format!(
                "not a PNG file: it starts with the bytes [{}], not the PNG signature [89 50 4e 47 0d 0a 1a 0a]",
                bytes.join(" ")
            ),
            "re-export the heightmap as an 8- or 16-bit greyscale PNG",
        )
    };
    Err(Error::input(
        path,
        "bytes 1-8 (the PNG signature)",
        what,
        fix,
    ))
}

fn colour_error(path: &Path, colour: ColorType) -> Error {
    Error::input(
        path,
        "colour type",
        format!(
            "the PNG is a colour image ({colour:?}); a heightmap must be 8- or 16-bit greyscale"
        ),
        "convert it to greyscale (one channel, 8 or 16 bits) before using it as a heightmap",
    )
}

/// Checks a PNG's cell size and elevation range; the names say where each value came from.
fn check_png_scale(
    file: &Path,
    cell_name: &str,
    lo_name: &str,
    hi_name: &str,
    cell: f64,
    z_min: f64,
    z_max: f64,
) -> Result<()> {
    if !(cell.is_finite() && cell > 0.0) {
        return Err(Error::input(
            file,
            cell_name,
            format!("the cell size must be a positive number of metres per pixel, got {cell}"),
            "give the real ground size of one pixel in metres",
        ));
    }
    for (name, v) in [(lo_name, z_min), (hi_name, z_max)] {
        if !v.is_finite() {
            return Err(Error::input(
                file,
                name,
                format!("the elevation must be a finite number of metres, got {v}"),
                "give a finite elevation in metres",
            ));
        }
    }
    if z_max < z_min {
        return Err(Error::input(
            file,
            hi_name,
            format!(
                "the elevation of the largest pixel value ({z_max}) is below that of pixel value 0 ({z_min})"
            ),
            format!("swap {lo_name} and {hi_name}"),
        ));
    }
    Ok(())
}

/// Cell size and elevation range of a PNG heightmap: the scene's keys where given, the rest from
/// the sidecar `NAME.json` (keys `cellsize_m`, `min_elevation_m`, `max_elevation_m`).
fn png_params(
    png: &Path,
    scene: &Path,
    cell: Option<f64>,
    z_min: Option<f64>,
    z_max: Option<f64>,
) -> Result<(f64, f64, f64)> {
    if let (Some(c), Some(lo), Some(hi)) = (cell, z_min, z_max) {
        check_png_scale(
            scene,
            "[terrain] cell_size",
            "[terrain] z_min",
            "[terrain] z_max",
            c,
            lo,
            hi,
        )?;
        return Ok((c, lo, hi));
    }
    let sidecar = png.with_extension("json");
    let sidecar_name = sidecar
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = match fs::read_to_string(&sidecar) {
        Ok(t) => t,
        Err(e) if e.kind() == ErrorKind::NotFound => {
            let missing: Vec<&str> = [("cell_size", cell), ("z_min", z_min), ("z_max", z_max)]
                .into_iter()
                .filter(|(_, v)| v.is_none())
                .map(|(k, _)| k)
                .collect();
            return Err(Error::input(
                png,
                "[terrain]",
                format!(
                    "a PNG heightmap needs its cell size and elevation range, but [terrain] lacks {} and there is no sidecar {} (tried {})",
                    missing.join(", "),
                    sidecar_name,
                    sidecar.display()
                ),
                format!(
                    "add cell_size (metres per pixel), z_min and z_max (metres) to [terrain], or put a sidecar {sidecar_name} with keys cellsize_m, min_elevation_m, max_elevation_m next to the PNG"
                ),
            ));
        }
        Err(e) => return Err(Error::io(&sidecar, e)),
    };
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &sidecar,
            format!("line {}, column {}", e.line(), e.column()),
            format!("the sidecar is not valid JSON: {e}"),
            "fix the JSON, or give cell_size, z_min and z_max in [terrain] instead",
        )
    })?;
    let get = |key: &str| -> Result<f64> {
        match json.get(key) {
            Some(v) => v.as_f64().ok_or_else(|| {
                Error::input(
                    &sidecar,
                    format!("key `{key}`"),
                    format!("`{key}` must be a number, found {v}"),
                    format!("write `{key}` as a plain number of metres"),
                )
            }),
            None => Err(Error::input(
                &sidecar,
                format!("key `{key}`"),
                format!("the sidecar has no `{key}`"),
                format!(
                    "add `{key}` to {sidecar_name}, or give the matching key in [terrain] (cell_size, z_min, z_max)"
                ),
            )),
        }
    };
    let (c, c_name) = match cell {
        Some(c) => (c, "[terrain] cell_size"),
        None => (get("cellsize_m")?, "key `cellsize_m`"),
    };
    let (lo, lo_name) = match z_min {
        Some(v) => (v, "[terrain] z_min"),
        None => (get("min_elevation_m")?, "key `min_elevation_m`"),
    };
    let (hi, hi_name) = match z_max {
        Some(v) => (v, "[terrain] z_max"),
        None => (get("max_elevation_m")?, "key `max_elevation_m`"),
    };
    // Each value is reported against the file it came from.
    let file_of = |name: &str| {
        if name.starts_with('[') {
            scene
        } else {
            sidecar.as_path()
        }
    };
    if !(c.is_finite() && c > 0.0) {
        return Err(Error::input(
            file_of(c_name),
            c_name,
            format!("the cell size must be a positive number of metres per pixel, got {c}"),
            "give the real ground size of one pixel in metres",
        ));
    }
    for (name, v) in [(lo_name, lo), (hi_name, hi)] {
        if !v.is_finite() {
            return Err(Error::input(
                file_of(name),
                name,
                format!("the elevation must be a finite number of metres, got {v}"),
                "give a finite elevation in metres",
            ));
        }
    }
    if hi < lo {
        return Err(Error::input(
            file_of(hi_name),
            hi_name,
            format!(
                "the elevation of the largest pixel value ({hi}) is below that of pixel value 0 ({lo})"
            ),
            format!("swap the values of {lo_name} and {hi_name}"),
        ));
    }
    Ok((c, lo, hi))
}

/// The header keys of an ESRI ASCII grid, lower-cased.
const ASC_KEYS: [&str; 8] = [
    "ncols",
    "nrows",
    "xllcorner",
    "xllcenter",
    "yllcorner",
    "yllcenter",
    "cellsize",
    "nodata_value",
];

fn header_ends(last_header_line: usize) -> String {
    if last_header_line == 0 {
        "the file has no header: it starts".to_string()
    } else {
        format!("the header ends at line {last_header_line}")
    }
}

/// Parses the text of an ESRI ASCII grid read from `path` (used in the errors).
fn parse_asc(text: &str, path: &Path) -> Result<Heightmap> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().peekable();
    // (value, line number) per key, in the order of ASC_KEYS.
    let mut header: [Option<(f64, usize)>; 8] = [None; 8];
    let mut header_end = 0; // number of the last header line
    while let Some(&(n, line)) = lines.peek() {
        let lineno = n + 1;
        let mut tokens = line.split_whitespace();
        let Some(first) = tokens.next() else {
            // blank line inside the header
            lines.next();
            continue;
        };
        let key = first.to_ascii_lowercase();
        let Some(k) = ASC_KEYS.iter().position(|&a| a == key) else {
            if first.parse::<f64>().is_ok() {
                break; // the data starts here
            }
            let shown: String = first.escape_debug().collect();
            let fix = if key == "dx" || key == "dy" {
                "this grid has non-square cells (dx/dy); resample it to square cells and write a single `cellsize`".to_string()
            } else {
                format!(
                    "the header keys are ncols, nrows, xllcorner (or xllcenter), yllcorner (or yllcenter), cellsize and NODATA_value; rename or remove `{shown}`"
                )
            };
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("unknown header key `{shown}` (is this really an ESRI ASCII grid?)"),
                fix,
            ));
        };
        lines.next();
        header_end = lineno;
        let Some(raw) = tokens.next() else {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("header key `{first}` has no value"),
                format!("write `{first} VALUE` on this line"),
            ));
        };
        if let Some(extra) = tokens.next() {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!(
                    "header line `{}` has more than one value (`{extra}` is extra)",
                    line.trim()
                ),
                format!("write `{first} VALUE` on this line"),
            ));
        }
        if let Some((_, before)) = header[k] {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("header key `{first}` repeated (first given on line {before})"),
                "keep one of the two lines",
            ));
        }
        let value: f64 = match raw.parse() {
            Ok(v) if f64::is_finite(v) => v,
            _ => {
                return Err(Error::input(
                    path,
                    format!("line {lineno}"),
                    format!("header key `{first}`: `{raw}` is not a finite number"),
                    format!("write a number after `{first}`"),
                ));
            }
        };
        header[k] = Some((value, lineno));
    }

    let missing = |name: &str| {
        Error::input(
            path,
            format!("line {}", header_end + 1),
            format!("{} without `{name}`", header_ends(header_end)),
            format!("add a `{name} VALUE` line to the header"),
        )
    };
    let count = |k: usize, name: &str| -> Result<usize> {
        let (v, lineno) = header[k].ok_or_else(|| missing(name))?;
        if v >= 1.0 && v.fract() == 0.0 && v <= 1e9 {
            Ok(v as usize)
        } else {
            Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("`{name}` must be a positive whole number, got {v}"),
                format!(
                    "write the number of {} of the grid after `{name}`",
                    if name == "ncols" { "columns" } else { "rows" }
                ),
            ))
        }
    };
    let ncols = count(0, "ncols")?;
    let nrows = count(1, "nrows")?;
    let (cell, cell_line) = header[6].ok_or_else(|| missing("cellsize"))?;
    if cell <= 0.0 {
        return Err(Error::input(
            path,
            format!("line {cell_line}"),
            format!("`cellsize` must be a positive number of metres, got {cell}"),
            "write the side of one cell in metres after `cellsize`",
        ));
    }
    let corner = |corner_k: usize, centre_k: usize, axis: char| -> Result<f64> {
        match (header[corner_k], header[centre_k]) {
            (Some((v, _)), None) => Ok(v),
            (None, Some((v, _))) => Ok(v - 0.5 * cell),
            (Some(_), Some((_, lineno))) => Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("both `{axis}llcorner` and `{axis}llcenter` are given"),
                format!("keep only one of `{axis}llcorner` and `{axis}llcenter`"),
            )),
            (None, None) => Err(Error::input(
                path,
                format!("line {}", header_end + 1),
                format!(
                    "{} without `{axis}llcorner` (or `{axis}llcenter`)",
                    header_ends(header_end)
                ),
                format!(
                    "add a `{axis}llcorner VALUE` line (the {axis} of the grid's SW corner, metres) to the header"
                ),
            )),
        }
    };
    let x0 = corner(2, 3, 'x')?;
    let y0 = corner(4, 5, 'y')?;
    let nodata = header[7].map(|(v, _)| v);
    let expected = ncols
        .checked_mul(nrows)
        .filter(|&n| n <= 1 << 31)
        .ok_or_else(|| {
            Error::input(
                path,
                "header",
                format!("a grid of {ncols} x {nrows} cells is too large"),
                "crop or coarsen the DEM",
            )
        })?;

    // Data: normally one row per line, north first; rows wrapped over several lines are accepted
    // as long as the total count is right.
    let mut values: Vec<f64> = Vec::with_capacity(expected.min(1 << 24));
    let mut lines_of_values: Vec<(usize, usize)> = Vec::new(); // (line number, count)
    let mut first_hole: Option<(usize, usize, &str)> = None; // (value index, line, text)
    let mut holes = 0usize;
    for (n, line) in lines {
        let lineno = n + 1;
        let mut on_line = 0;
        for tok in line.split_whitespace() {
            let v: f64 = match tok.parse() {
                Ok(v) => v,
                Err(_) => {
                    let offset = tok.as_ptr() as usize - line.as_ptr() as usize;
                    let column = line[..offset].chars().count() + 1;
                    return Err(Error::input(
                        path,
                        format!("line {lineno}, column {column}"),
                        format!(
                            "`{tok}` is not a number (value {} of the line)",
                            on_line + 1
                        ),
                        "every value after the header must be a number; mark holes with NODATA_value",
                    ));
                }
            };
            if v.is_nan() || v.is_infinite() || nodata == Some(v) {
                holes += 1;
                if first_hole.is_none() {
                    first_hole = Some((values.len(), lineno, tok));
                }
            }
            values.push(v);
            on_line += 1;
        }
        if on_line > 0 {
            lines_of_values.push((lineno, on_line));
        }
    }
    if values.len() != expected {
        let mut message = format!(
            "expected ncols x nrows = {ncols} x {nrows} = {expected} values, found {}",
            values.len()
        );
        if let Some((row, &(lineno, k))) = lines_of_values
            .iter()
            .enumerate()
            .find(|(_, (_, k))| *k != ncols)
        {
            message.push_str(&format!(
                "; data row {} (line {lineno}) has {k} values, expected {ncols}",
                row + 1
            ));
        } else {
            message.push_str(&format!(
                "; found {} data rows of {ncols} values, expected nrows = {nrows}",
                lines_of_values.len()
            ));
        }
        let place = match lines_of_values.iter().find(|(_, k)| *k != ncols) {
            Some((lineno, _)) => format!("line {lineno}"),
            None => format!(
                "line {}",
                lines_of_values.last().map_or(header_end, |l| l.0)
            ),
        };
        return Err(Error::input(
            path,
            place,
            message,
            "make the header's ncols/nrows match the data (one line of ncols values per row)",
        ));
    }
    if let Some((k, lineno, tok)) = first_hole {
        let what = match nodata {
            Some(nd) => format!("NODATA ({nd}) or NaN"),
            None => "NaN".to_string(),
        };
        return Err(Error::input(
            path,
            format!(
                "line {lineno}, row {} col {} (counted from 1 at the north-west corner, as in the file)",
                k / ncols + 1,
                k % ncols + 1
            ),
            format!(
                "{holes} cell(s) are {what} (this one is `{tok}`); holes in the terrain are not supported yet, anywhere in the grid"
            ),
            "fill the holes (e.g. gdal_fillnodata.py) or crop the DEM to the area without them",
        ));
    }
    let mut z = vec![0.0; expected];
    for (r, row) in values.chunks_exact(ncols).enumerate() {
        let j = nrows - 1 - r;
        z[j * ncols..(j + 1) * ncols].copy_from_slice(row);
    }
    Ok(Heightmap::from_parts(ncols, nrows, [x0, y0], cell, z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use image::{ImageBuffer, Luma, Rgb};

    /// A fresh, empty folder under the system temp dir for one test.
    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("shallows_terrain_{}_{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, text).unwrap();
        p
    }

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
        assert_eq!(Terrain::Grid(h).extent(), Some([10.0, -5.0, 27.5, 7.5]));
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
    fn analytic_terrains() {
        let p = Terrain::Paraboloid {
            z0: 2.0,
            radius: 10.0,
            centre: [1.0, 1.0],
        };
        // |(4,5) - (1,1)|^2 = 25, so b = 2 * 25 / 100.
        assert_abs_diff_eq!(p.elevation(4.0, 5.0), 0.5, epsilon = 1e-15);
        let g = p.gradient(4.0, 5.0);
        assert_abs_diff_eq!(g[0], 0.12, epsilon = 1e-15);
        assert_abs_diff_eq!(g[1], 0.16, epsilon = 1e-15);
        assert!(!p.is_flat());
        assert_eq!(p.extent(), None);

        let pl = Terrain::Plane {
            z0: 1.0,
            slope: [0.01, -0.02],
        };
        assert_abs_diff_eq!(pl.elevation(100.0, 50.0), 1.0, epsilon = 1e-15);
        assert_eq!(pl.gradient(3.0, 4.0), [0.01, -0.02]);
        assert!(!pl.is_flat());
        assert!(
            Terrain::Plane {
                z0: 3.0,
                slope: [0.0, 0.0]
            }
            .is_flat()
        );
        let fl = Terrain::Flat(-2.5);
        assert_eq!(fl.elevation(7.0, 8.0), -2.5);
        assert_eq!(fl.gradient(7.0, 8.0), [0.0, 0.0]);
        assert!(fl.is_flat());
        assert!(Terrain::Grid(Heightmap::new(2, 2, [0.0, 0.0], 1.0, vec![4.0; 4])).is_flat());
        let (h, _) = plane_grid();
        assert!(!Terrain::Grid(h).is_flat());
    }

    const SMALL_ASC: &str = "ncols 3\nNROWS 4\nxllcorner 100.0\nYllCorner 200\ncellsize 10\nNODATA_value -9999\n\
1 2 3\n\
4 5 6\n\
7 8 9\n\
10 11 12.5\n";

    #[test]
    fn asc_reads_north_first_and_round_trips() {
        let dir = temp_dir("asc_round_trip");
        let p = write(&dir, "small.asc", SMALL_ASC);
        let h = Heightmap::from_asc(&p).unwrap();
        assert_eq!(
            (h.nx(), h.ny(), h.cell(), h.origin()),
            (3, 4, 10.0, [100.0, 200.0])
        );
        // First data row is the north edge: its first value is the NW corner cell.
        assert_eq!(h.at(0, 3), Some(1.0));
        assert_eq!(h.at(2, 3), Some(3.0));
        // Last data row is the south edge.
        assert_eq!(h.at(0, 0), Some(10.0));
        assert_eq!(h.at(2, 0), Some(12.5));
        // Centre of the SW cell is (105, 205); of the NE cell (125, 235).
        assert_eq!(h.elevation(105.0, 205.0), 10.0);
        assert_eq!(h.elevation(125.0, 235.0), 3.0);
        // Halfway between the two southern-most centres of column 0: (10 + 7) / 2.
        assert_abs_diff_eq!(h.elevation(105.0, 210.0), 8.5, epsilon = 1e-12);
        // Going north from row 0 to row 1 in column 0 drops by 3 m over 10 m.
        assert_abs_diff_eq!(h.gradient(105.0, 210.0)[1], -0.3, epsilon = 1e-12);
        assert_eq!(h.min_max(), (1.0, 12.5));

        // Write and read back: the same grid.
        let q = dir.join("again.asc");
        h.write_asc(&q).unwrap();
        assert_eq!(Heightmap::from_asc(&q).unwrap(), h);

        // xllcenter / yllcenter give the centre of the SW cell.
        let c = SMALL_ASC
            .replace("xllcorner 100.0", "xllcenter 105")
            .replace("YllCorner 200", "yllcenter 205");
        let h2 = Heightmap::from_asc(&write(&dir, "centre.asc", &c)).unwrap();
        assert_eq!(h2.origin(), [100.0, 200.0]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn asc_rows_wrapped_over_lines_are_accepted() {
        let dir = temp_dir("asc_wrapped");
        let text = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4 5\n6\n";
        let h = Heightmap::from_asc(&write(&dir, "w.asc", text)).unwrap();
        assert_eq!(h.values(), &[4.0, 5.0, 6.0, 1.0, 2.0, 3.0]);
        let _ = fs::remove_dir_all(&dir);
    }

    /// Asserts `r` is an error whose message contains every piece.
    fn assert_err_contains<T: std::fmt::Debug>(r: Result<T>, pieces: &[&str]) {
        let e = r.expect_err("expected an error");
        let s = e.to_string();
        for p in pieces {
            assert!(s.contains(p), "error {s:?} does not contain {p:?}");
        }
        assert!(matches!(e, Error::Input { .. }), "not an input error: {s}");
    }

    #[test]
    fn asc_errors_name_file_and_place() {
        let dir = temp_dir("asc_errors");
        let case = |name: &str, text: &str| Heightmap::from_asc(&write(&dir, name, text));

        assert_err_contains(
            Heightmap::from_asc(&dir.join("nowhere.asc")),
            &["nowhere.asc", "not found", "tried"],
        );
        assert_err_contains(
            case(
                "nocell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\n1 2\n",
            ),
            &["nocell.asc", "line 5", "cellsize"],
        );
        assert_err_contains(
            case(
                "badcell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize ten\n1 2\n",
            ),
            &["badcell.asc", "line 5", "`ten` is not a finite number"],
        );
        assert_err_contains(
            case(
                "badn.asc",
                "ncols 2.5\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n",
            ),
            &["badn.asc", "line 1", "ncols"],
        );
        assert_err_contains(
            case(
                "unknown.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncelsize 1\n1 2\n",
            ),
            &["unknown.asc", "line 5", "unknown header key `celsize`"],
        );
        assert_err_contains(
            case(
                "zerocell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 0\n1 2\n",
            ),
            &["zerocell.asc", "line 5", "positive"],
        );
        assert_err_contains(
            case(
                "negcell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -3\n1 2\n",
            ),
            &["negcell.asc", "line 5", "positive"],
        );
        let head = "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n";
        assert_err_contains(
            case("short.asc", &format!("{head}1 2 3\n4 5\n7 8 9\n")),
            &[
                "short.asc",
                "line 8",
                "expected 3",
                "found 8",
                "data row 2",
                "has 2 values",
            ],
        );
        assert_err_contains(
            case("fewrows.asc", &format!("{head}1 2 3\n4 5 6\n")),
            &["fewrows.asc", "found 6", "found 2 data rows", "nrows = 3"],
        );
        assert_err_contains(
            case("word.asc", &format!("{head}1 2 3\n4 x 6\n7 8 9\n")),
            &["word.asc", "line 8, column 3", "`x` is not a number"],
        );
        assert_err_contains(
            case(
                "nodata.asc",
                &format!("{head}1 2 3\n4 5 -9999\n-9999 8 9\n"),
            ),
            &[
                "nodata.asc",
                "line 8",
                "row 2 col 3",
                "2 cell(s)",
                "this one is `-9999`",
                "fill the holes",
                "crop the DEM",
            ],
        );
        assert_err_contains(
            case("nan.asc", &format!("{head}1 NaN 3\n4 5 6\n7 8 9\n")),
            &[
                "nan.asc",
                "line 7",
                "row 1 col 2",
                "1 cell(s)",
                "fill the holes",
            ],
        );
        assert_err_contains(
            case("binary.asc", "ncols 1\n\u{0}\u{0}"),
            &["binary.asc", "line 2", "\\0"],
        );
        // Invalid UTF-8.
        let p = dir.join("latin1.asc");
        fs::write(&p, b"ncols 1\nnrows 1\n\xff\xfe").unwrap();
        assert_err_contains(Heightmap::from_asc(&p), &["latin1.asc", "line 3", "UTF-8"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn png_16_bit_decodes_with_north_first() {
        let dir = temp_dir("png16");
        // 3 x 2 pixels; row 0 (top) is north.
        let pixels: Vec<u16> = vec![0, 1000, 65535, 2000, 3000, 4000];
        let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_raw(3, 2, pixels).unwrap();
        let p = dir.join("tiny.png");
        img.save(&p).unwrap();
        // z = -2 + p * 65.535 / 65535 = -2 + p / 1000.
        let h = Heightmap::from_png(&p, 5.0, -2.0, 63.535).unwrap();
        assert_eq!(
            (h.nx(), h.ny(), h.cell(), h.origin()),
            (3, 2, 5.0, [0.0, 0.0])
        );
        assert_abs_diff_eq!(h.at(0, 1).unwrap(), -2.0, epsilon = 1e-12); // NW = pixel 0
        assert_abs_diff_eq!(h.at(1, 1).unwrap(), -1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(h.at(2, 1).unwrap(), 63.535, epsilon = 1e-12); // NE = 65535
        assert_abs_diff_eq!(h.at(0, 0).unwrap(), 0.0, epsilon = 1e-12); // SW = 2000
        assert_abs_diff_eq!(h.at(2, 0).unwrap(), 2.0, epsilon = 1e-12); // SE = 4000
        // Centre of the SE cell.
        assert_abs_diff_eq!(h.elevation(12.5, 2.5), 2.0, epsilon = 1e-12);

        // The same through a spec with a sidecar, partly overridden by the scene.
        fs::write(
            dir.join("tiny.json"),
            r#"{"cellsize_m": 5.0, "min_elevation_m": -2.0, "max_elevation_m": 63.535}"#,
        )
        .unwrap();
        let spec = TerrainSpec::Heightmap {
            file: "tiny.png".into(),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin: Some([100.0, 50.0]),
        };
        let Terrain::Grid(g) = spec.build(&dir).unwrap() else {
            panic!("not a grid")
        };
        assert_eq!(g.origin(), [100.0, 50.0]);
        assert_abs_diff_eq!(g.at(2, 0).unwrap(), 2.0, epsilon = 1e-12);
        let spec = TerrainSpec::Heightmap {
            file: "tiny.png".into(),
            cell_size: Some(2.0),
            z_min: None,
            z_max: None,
            origin: None,
        };
        let Terrain::Grid(g) = spec.build(&dir).unwrap() else {
            panic!("not a grid")
        };
        assert_eq!((g.cell(), g.origin()), (2.0, [0.0, 0.0]));
        assert_abs_diff_eq!(g.at(1, 1).unwrap(), -1.0, epsilon = 1e-12);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn png_8_bit_decodes() {
        let dir = temp_dir("png8");
        let img: ImageBuffer<Luma<u8>, Vec<u8>> =
            ImageBuffer::from_raw(2, 2, vec![0, 51, 102, 255]).unwrap();
        let p = dir.join("eight.png");
        img.save(&p).unwrap();
        // z_min 10, z_max 60: z = 10 + p * 50 / 255.
        let h = Heightmap::from_png(&p, 1.0, 10.0, 60.0).unwrap();
        assert_abs_diff_eq!(h.at(0, 1).unwrap(), 10.0, epsilon = 1e-12);
        assert_abs_diff_eq!(h.at(1, 1).unwrap(), 20.0, epsilon = 1e-12);
        assert_abs_diff_eq!(h.at(0, 0).unwrap(), 30.0, epsilon = 1e-12);
        assert_abs_diff_eq!(h.at(1, 0).unwrap(), 60.0, epsilon = 1e-12);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn png_errors_name_file_and_place() {
        let dir = temp_dir("png_errors");
        let rgb: ImageBuffer<Rgb<u8>, Vec<u8>> =
            ImageBuffer::from_raw(1, 1, vec![1, 2, 3]).unwrap();
        rgb.save(dir.join("colour.png")).unwrap();
        assert_err_contains(
            Heightmap::from_png(&dir.join("colour.png"), 1.0, 0.0, 1.0),
            &["colour.png", "colour type", "greyscale"],
        );
        fs::write(
            dir.join("corrupt.png"),
            b"\x89PNG\r\n\x1a\nthis is not a png",
        )
        .unwrap();
        assert_err_contains(
            Heightmap::from_png(&dir.join("corrupt.png"), 1.0, 0.0, 1.0),
            &["corrupt.png", "not a readable PNG"],
        );
        assert_err_contains(
            Heightmap::from_png(&dir.join("missing.png"), 1.0, 0.0, 1.0),
            &["missing.png", "not found", "tried"],
        );
        let grey: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(1, 1, vec![7]).unwrap();
        grey.save(dir.join("lonely.png")).unwrap();
        assert_err_contains(
            Heightmap::from_png(&dir.join("lonely.png"), 0.0, 0.0, 1.0),
            &["lonely.png", "cell size", "positive"],
        );
        let spec = |file: &str, cell_size: Option<f64>| TerrainSpec::Heightmap {
            file: file.into(),
            cell_size,
            z_min: None,
            z_max: Some(3.0),
            origin: None,
        };
        // No sidecar and not all three keys.
        assert_err_contains(
            spec("lonely.png", Some(1.0)).build(&dir),
            &["lonely.png", "[terrain]", "z_min", "lonely.json"],
        );
        // A sidecar without one key, and one with bad JSON on line 2.
        grey.save(dir.join("half.png")).unwrap();
        fs::write(dir.join("half.json"), r#"{"cellsize_m": 2.0}"#).unwrap();
        assert_err_contains(
            spec("half.png", None).build(&dir),
            &["half.json", "min_elevation_m"],
        );
        grey.save(dir.join("broken.png")).unwrap();
        fs::write(dir.join("broken.json"), "{\n  \"cellsize_m\": ,\n}").unwrap();
        assert_err_contains(
            spec("broken.png", None).build(&dir),
            &["broken.json", "line 2"],
        );
        grey.save(dir.join("flat.png")).unwrap();
        fs::write(
            dir.join("flat.json"),
            r#"{"cellsize_m": -5, "min_elevation_m": 0, "max_elevation_m": 1}"#,
        )
        .unwrap();
        assert_err_contains(
            spec("flat.png", None).build(&dir),
            &["flat.json", "cellsize_m", "positive"],
        );
        // The missing png is reported before its missing sidecar.
        assert_err_contains(
            spec("absent.png", None).build(&dir),
            &["absent.png", "not found"],
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn spec_errors_name_scene_and_key() {
        let dir = temp_dir("spec_errors");
        let scene = dir.join("scene.toml");
        let bad = TerrainSpec::Paraboloid {
            z0: 1.0,
            radius: 0.0,
            centre: [0.0, 0.0],
        };
        assert_err_contains(
            bad.build_for_scene(&scene),
            &["scene.toml", "[terrain] radius", "positive"],
        );
        let bad = TerrainSpec::Paraboloid {
            z0: 1.0,
            radius: -4.0,
            centre: [0.0, 0.0],
        };
        assert_err_contains(bad.build(&dir), &["[terrain] radius", "-4"]);
        write(&dir, "grid.asc", SMALL_ASC);
        let asc_with_png_key = TerrainSpec::Heightmap {
            file: "grid.asc".into(),
            cell_size: Some(3.0),
            z_min: None,
            z_max: None,
            origin: None,
        };
        assert_err_contains(
            asc_with_png_key.build_for_scene(&scene),
            &["scene.toml", "[terrain] cell_size", "grid.asc"],
        );
        let tif = TerrainSpec::Heightmap {
            file: "dem.tif".into(),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin: None,
        };
        assert_err_contains(
            tif.build_for_scene(&scene),
            &["scene.toml", "[terrain] file", "dem.tif"],
        );
        // A relative asc resolves against the scene's folder; origin overrides the header.
        let ok = TerrainSpec::Heightmap {
            file: "grid.asc".into(),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin: Some([0.0, 0.0]),
        };
        let t = ok.build_for_scene(&scene).unwrap();
        assert_eq!(t.extent(), Some([0.0, 0.0, 30.0, 40.0]));
        assert_eq!(t.elevation(5.0, 5.0), 10.0);
        let _ = fs::remove_dir_all(&dir);
    }

    #[derive(Debug, serde::Deserialize)]
    struct Scene {
        terrain: TerrainSpec,
    }

    fn parse(text: &str) -> std::result::Result<TerrainSpec, toml::de::Error> {
        toml::from_str::<Scene>(text).map(|s| s.terrain)
    }

    #[test]
    fn spec_parses_from_toml() {
        assert_eq!(
            parse("[terrain]\nkind = \"plane\"\nslope = [0.01, -0.5]\n").unwrap(),
            TerrainSpec::Plane {
                z0: 0.0,
                slope: [0.01, -0.5]
            }
        );
        assert_eq!(
            parse("[terrain]\nkind = \"flat\"\n").unwrap(),
            TerrainSpec::Flat { elevation: 0.0 }
        );
        assert_eq!(
            parse("[terrain]\nkind = \"flat\"\nelevation = -3\n").unwrap(),
            TerrainSpec::Flat { elevation: -3.0 }
        );
        assert_eq!(
            parse("[terrain]\nkind = \"paraboloid\"\nz0 = 1.5\nradius = 2000.0\ncentre = [10.0, 20.0]\n")
                .unwrap(),
            TerrainSpec::Paraboloid {
                z0: 1.5,
                radius: 2000.0,
                centre: [10.0, 20.0]
            }
        );
        assert_eq!(
            parse("[terrain]\nkind = \"heightmap\"\nfile = \"dem/x.png\"\ncell_size = 30.0\nz_min = -5.0\nz_max = 120.0\norigin = [1.0, 2.0]\n")
                .unwrap(),
            TerrainSpec::Heightmap {
                file: "dem/x.png".into(),
                cell_size: Some(30.0),
                z_min: Some(-5.0),
                z_max: Some(120.0),
                origin: Some([1.0, 2.0]),
            }
        );
        assert_eq!(
            parse("[terrain]\nkind = \"heightmap\"\nfile = \"a.asc\"\n").unwrap(),
            TerrainSpec::Heightmap {
                file: "a.asc".into(),
                cell_size: None,
                z_min: None,
                z_max: None,
                origin: None,
            }
        );
        // Serialising and reading back gives the same spec.
        let spec = TerrainSpec::Heightmap {
            file: "a.asc".into(),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin: Some([5.0, 6.0]),
        };
        #[derive(serde::Serialize)]
        struct Out<'a> {
            terrain: &'a TerrainSpec,
        }
        let text = toml::to_string(&Out { terrain: &spec }).unwrap();
        assert_eq!(parse(&text).unwrap(), spec);
    }

    #[test]
    fn spec_rejects_unknown_keys_and_kinds() {
        let e = parse("[terrain]\nkind = \"plane\"\nslope = [0.0, 0.0]\nslop = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("slop"), "{e}");
        let e = parse("[terrain]\nkind = \"volcano\"\n").unwrap_err();
        assert!(e.to_string().contains("volcano"), "{e}");
        assert!(parse("[terrain]\nkind = \"plane\"\n").is_err()); // slope is required
        assert!(parse("[terrain]\nkind = \"paraboloid\"\nz0 = 1.0\n").is_err()); // radius too
    }

    #[test]
    fn try_new_refuses_bad_grids() {
        assert!(Heightmap::try_new(0, 1, [0.0, 0.0], 1.0, vec![]).is_err());
        assert!(Heightmap::try_new(2, 2, [0.0, 0.0], 1.0, vec![1.0; 3]).is_err());
        assert!(Heightmap::try_new(1, 1, [0.0, 0.0], 0.0, vec![1.0]).is_err());
        assert_err_contains(
            Heightmap::try_new(2, 1, [0.0, 0.0], 1.0, vec![1.0, f64::NAN]),
            &["cell (i = 1, j = 0)", "fill the holes"],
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
