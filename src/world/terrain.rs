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
//! read from a GeoTIFF (`.tif`), an ESRI ASCII grid (`.asc`) or an 8/16-bit greyscale PNG.
//!
//! A DEM keeps its georeferencing: a GeoTIFF or an `.asc` in UTM places its grid in UTM
//! metres, and the simulation works relative to a local origin near the water
//! ([`crate::scene::Scene::local_origin`]) and writes its outputs back in the DEM's own
//! coordinates. NODATA cells are refused unless the scene says what they are
//! (`[terrain] nodata`, see [`Nodata`]).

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
    /// A gridded DEM: GeoTIFF `.tif`/`.tiff`, ESRI ASCII `.asc`, or 8/16-bit greyscale `.png`.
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
        /// `.asc` the default comes from its `xllcorner`/`yllcorner` (or `xllcenter`/`yllcenter`),
        /// for a GeoTIFF from its ModelTiepointTag and ModelPixelScaleTag.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        origin: Option<[f64; 2]>,
        /// `.asc` and `.tif` only: what the NODATA (and NaN) cells are. Default: none allowed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        nodata: Option<Nodata>,
    },
}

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
                nodata,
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
                    && matches!(ext.as_deref(), Some("asc" | "png" | "tif" | "tiff"))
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
                // The keys that scale a PNG's pixel values mean nothing for formats that
                // carry their own cell size and elevations.
                let no_png_keys = |format: &str| -> Result<()> {
                    for (key, value) in
                        [("cell_size", cell_size), ("z_min", z_min), ("z_max", z_max)]
                    {
                        if value.is_some() {
                            return Err(Error::input(
                                scene,
                                format!("[terrain] {key}"),
                                format!(
                                    "`{key}` only applies to PNG heightmaps, but `{}` is {format} whose header sets its cell size and elevations",
                                    file.display()
                                ),
                                format!("remove `{key}` from [terrain]"),
                            ));
                        }
                    }
                    Ok(())
                };
                let mut hm = match ext.as_deref() {
                    Some("asc") => {
                        no_png_keys("an ESRI ASCII grid")?;
                        Heightmap::from_asc_with(&path, *nodata)?
                    }
                    Some("tif" | "tiff") => {
                        no_png_keys("a GeoTIFF")?;
                        Heightmap::from_geotiff_with(&path, *nodata)?
                    }
                    Some("png") => {
                        if nodata.is_some() {
                            return Err(Error::input(
                                scene,
                                "[terrain] nodata",
                                format!(
                                    "`nodata` applies to GeoTIFF and ESRI ASCII DEMs, but `{}` is a PNG, which has no NODATA cells",
                                    file.display()
                                ),
                                "remove `nodata` from [terrain]",
                            ));
                        }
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
                                "cannot tell the heightmap format of `{}`: its name ends neither in .tif, .tiff, .asc nor .png",
                                file.display()
                            ),
                            "give a GeoTIFF (.tif), an ESRI ASCII grid (.asc) or an 8/16-bit greyscale PNG (.png)",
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
            holes: None,
        }
    }

    /// A grid whose non-finite values are holes, filled and remembered under `policy`.
    /// `path` names the file in the error for a grid that is all holes.
    fn with_holes(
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

    /// Reads an ESRI ASCII grid (`.asc`).
    ///
    /// Header keys (case-insensitive, any order): `ncols`, `nrows`, `xllcorner` or `xllcenter`,
    /// `yllcorner` or `yllcenter`, `cellsize`, optional `NODATA_value`. The first data row is the
    /// NORTH edge; it becomes the last row here. The origin is the SW corner from the header.
    /// Cells equal to NODATA_value, or NaN, are refused; [`Heightmap::from_asc_with`] accepts
    /// them under a [`Nodata`] policy.
    pub fn from_asc(path: &Path) -> Result<Heightmap> {
        Heightmap::from_asc_with(path, None)
    }

    /// Like [`Heightmap::from_asc`]; with `nodata` given, NODATA and NaN cells are holes,
    /// filled as [`Nodata`] describes and kept in [`Heightmap::holes`].
    pub fn from_asc_with(path: &Path, nodata: Option<Nodata>) -> Result<Heightmap> {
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
        parse_asc(&text, path, nodata)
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

    /// Reads a single-band GeoTIFF (`.tif`): samples of any integer type, f32 or f64, taken
    /// as metres. Holes (NaN, or the GDAL_NODATA value) are refused; see
    /// [`Heightmap::from_geotiff_with`].
    ///
    /// The georeferencing is kept: ModelPixelScaleTag (33550) gives the cell (it must be
    /// square), ModelTiepointTag (33922) ties raster point (i, j) to model point (x, y). The
    /// raster's row 0 is NORTH, so the SW corner is (x − i·s, y + j·s − nrows·s); under
    /// GTRasterTypeGeoKey = PixelIsPoint the tiepoint is a cell's centre, half a cell in from
    /// its corner, as GDAL reads it. An axis-aligned ModelTransformationTag (34264) is read
    /// the same way; a rotated or sheared one is refused, as are geographic coordinates
    /// (degrees are not metres) and linear or vertical units other than the metre.
    pub fn from_geotiff(path: &Path) -> Result<Heightmap> {
        Heightmap::from_geotiff_with(path, None)
    }

    /// Like [`Heightmap::from_geotiff`]; with `nodata` given, NODATA and NaN cells are holes,
    /// filled as [`Nodata`] describes and kept in [`Heightmap::holes`].
    pub fn from_geotiff_with(path: &Path, nodata: Option<Nodata>) -> Result<Heightmap> {
        use tiff::decoder::{Decoder, DecodingResult, Limits};
        use tiff::tags::Tag;
        let mut file = match fs::File::open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == ErrorKind::NotFound => return Err(not_found(path)),
            Err(e) => return Err(Error::io(path, e)),
        };
        check_tiff_signature(&mut file, path)?;
        let corrupt = |e: tiff::TiffError| match e {
            tiff::TiffError::LimitsExceeded => Error::input(
                path,
                "",
                format!("the TIFF is too large to load: {e}"),
                "crop or coarsen the DEM (at most 256 MiB of samples)",
            ),
            tiff::TiffError::UnsupportedError(_) => Error::input(
                path,
                "",
                format!("the TIFF uses a feature the reader does not support: {e}"),
                "re-export it as a plain single-band GeoTIFF, e.g. gdal_translate -of GTiff -co COMPRESS=DEFLATE in.tif out.tif",
            ),
            tiff::TiffError::IoError(ref io) if io.kind() != ErrorKind::UnexpectedEof => {
                Error::io(path, std::io::Error::new(io.kind(), e.to_string()))
            }
            _ => Error::input(
                path,
                "",
                format!("not a readable TIFF (corrupt or cut short): {e}"),
                "re-export the DEM as a single-band GeoTIFF",
            ),
        };
        let mut dec = Decoder::new(BufReader::new(file))
            .map_err(corrupt)?
            .with_limits(Limits::default());
        let (w, h) = dec.dimensions().map_err(corrupt)?;
        let (w, h) = (w as usize, h as usize);
        let bands: u16 = dec
            .find_tag_unsigned(Tag::SamplesPerPixel)
            .map_err(corrupt)?
            .unwrap_or(1);
        if bands != 1 {
            return Err(Error::input(
                path,
                "tag SamplesPerPixel (277)",
                format!(
                    "the TIFF has {bands} bands per cell (RGB or multi-band); a DEM has one, the elevation"
                ),
                "extract the elevation band, e.g. gdal_translate -b 1 in.tif out.tif",
            ));
        }
        let photometric: u16 = dec
            .find_tag_unsigned(Tag::PhotometricInterpretation)
            .map_err(corrupt)?
            .unwrap_or(1);
        if photometric == 3 {
            return Err(Error::input(
                path,
                "tag PhotometricInterpretation (262)",
                "the TIFF is a palette image: its values index colours, they are not elevations",
                "export the elevations themselves as a single-band GeoTIFF",
            ));
        }
        let geo = GeoRef::read(&mut dec, path, h)?;
        let gdal_nodata = match dec.find_tag(Tag::GdalNodata).map_err(corrupt)? {
            None => None,
            Some(v) => {
                let text = v.into_string().unwrap_or_default();
                let text = text.trim_matches(|c: char| c == '\0' || c.is_whitespace());
                match text.parse::<f64>() {
                    Ok(v) => Some((v, text.to_string())),
                    Err(_) => {
                        return Err(Error::input(
                            path,
                            "tag GDAL_NODATA (42113)",
                            format!("the NODATA value `{}` is not a number", text.escape_debug()),
                            "set a numeric NODATA value, e.g. gdal_edit.py -a_nodata -9999 dem.tif",
                        ));
                    }
                }
            }
        };
        let raster = dec.read_image().map_err(corrupt)?;
        // Samples as f64 (exact for every type but 64-bit integers beyond 2^53, far beyond
        // any elevation), and the NODATA value as the samples store it: an f32 raster
        // holds the f32 nearest GDAL's decimal text.
        let nd_text = gdal_nodata.as_ref().map(|(_, t)| t.clone());
        let gdal_nodata = gdal_nodata.map(|(v, _)| v);
        let (raw, nd): (Vec<f64>, Option<f64>) = match raster {
            DecodingResult::U8(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::I8(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::U16(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::I16(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::U32(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::I32(v) => (v.into_iter().map(f64::from).collect(), gdal_nodata),
            DecodingResult::U64(v) => (v.into_iter().map(|x| x as f64).collect(), gdal_nodata),
            DecodingResult::I64(v) => (v.into_iter().map(|x| x as f64).collect(), gdal_nodata),
            DecodingResult::F16(v) => (
                v.into_iter().map(|x| x.to_f64()).collect(),
                gdal_nodata.map(|n| f64::from(n as f32)),
            ),
            DecodingResult::F32(v) => (
                v.into_iter().map(f64::from).collect(),
                gdal_nodata.map(|n| f64::from(n as f32)),
            ),
            DecodingResult::F64(v) => (v, gdal_nodata),
        };
        if w == 0 || h == 0 || raw.len() != w * h {
            return Err(Error::input(
                path,
                "",
                format!(
                    "the TIFF decoded to {w} x {h} cells with {} values",
                    raw.len()
                ),
                "re-export the DEM as a single-band GeoTIFF",
            ));
        }
        let is_hole = |v: f64| !v.is_finite() || nd == Some(v);
        let holes = raw.iter().filter(|&&v| is_hole(v)).count();
        if holes > 0 && nodata.is_none() {
            let k = raw.iter().position(|&v| is_hole(v)).unwrap_or(0);
            let what = match &nd_text {
                Some(n) => format!("NODATA (GDAL_NODATA = {n}) or NaN"),
                None => "NaN".to_string(),
            };
            let this = match &nd_text {
                Some(n) if nd == Some(raw[k]) => format!("the NODATA value {n}"),
                _ => format!("{}", raw[k]),
            };
            return Err(holes_refused(
                path,
                format!(
                    "row {} col {} (counted from 1 at the north-west corner)",
                    k / w + 1,
                    k % w + 1
                ),
                format!("{holes} cell(s) are {what} (this one is {this})"),
            ));
        }
        let mut z = vec![0.0; w * h];
        for (r, row) in raw.chunks_exact(w).enumerate() {
            let j = h - 1 - r;
            for (dst, &v) in z[j * w..(j + 1) * w].iter_mut().zip(row) {
                *dst = if is_hole(v) { f64::NAN } else { v };
            }
        }
        match nodata {
            Some(p) if holes > 0 => Heightmap::with_holes(w, h, geo.origin, geo.cell, z, p, path),
            _ => Ok(Heightmap::from_parts(w, h, geo.origin, geo.cell, z)),
        }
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
            "rename it to .tif (a GeoTIFF is read with its georeferencing) and drop cell_size, z_min and z_max from [terrain]",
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

/// Checks that `file` starts with a TIFF (or BigTIFF) header and rewinds it; a DEM in another
/// format renamed .tif is named by what it is.
fn check_tiff_signature(file: &mut fs::File, path: &Path) -> Result<()> {
    use std::io::{Read, Seek};
    let mut head = Vec::with_capacity(8);
    (&mut *file)
        .take(8)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    file.rewind().map_err(|e| Error::io(path, e))?;
    let tiff = [b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"];
    if tiff.iter().any(|t| head.starts_with(*t)) {
        return Ok(());
    }
    let (what, fix) = if head.starts_with(&[0x89, b'P', b'N', b'G']) {
        (
            "not a TIFF: the file is a PNG image".to_string(),
            "rename it to .png and give cell_size, z_min and z_max (or a sidecar NAME.json)",
        )
    } else if head.to_ascii_lowercase().starts_with(b"ncols") {
        (
            "not a TIFF: the file is an ESRI ASCII grid (text)".to_string(),
            "rename it to .asc",
        )
    } else {
        let bytes: Vec<String> = head.iter().map(|b| format!("{b:02x}")).collect();
        (
            format!(
                "not a TIFF file: it starts with the bytes [{}], not `II*\\0` or `MM\\0*`",
                bytes.join(" ")
            ),
            "export the DEM as a GeoTIFF (e.g. gdal_translate -of GTiff in out.tif) or an ESRI ASCII grid",
        )
    };
    Err(Error::input(path, "bytes 1-4 (the TIFF header)", what, fix))
}

/// Where a GeoTIFF's grid lies: the SW corner and the (square) cell, metres.
struct GeoRef {
    origin: [f64; 2],
    cell: f64,
}

/// GeoKey numbers (GeoTIFF 1.1, section 7) and the values read here.
const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const PROJ_LINEAR_UNITS: u16 = 3076;
const VERTICAL_UNITS: u16 = 4099;
const MODEL_TYPE_GEOGRAPHIC: u16 = 2;
const RASTER_PIXEL_IS_POINT: u16 = 2;
const UNIT_METRE: u16 = 9001;

impl GeoRef {
    /// Reads the georeferencing of a raster of `h` rows.
    fn read<R: std::io::Read + std::io::Seek>(
        dec: &mut tiff::decoder::Decoder<R>,
        path: &Path,
        h: usize,
    ) -> Result<GeoRef> {
        use tiff::tags::Tag;
        let numbers = |dec: &mut tiff::decoder::Decoder<R>, tag: Tag, name: &str| {
            let bad = |why: String| {
                Error::input(
                    path,
                    format!("tag {name} ({})", tag.to_u16()),
                    why,
                    "re-write the georeferencing, e.g. gdal_translate -a_ullr or gdal_edit.py",
                )
            };
            match dec.find_tag(tag) {
                Ok(None) => Ok(None),
                Ok(Some(v)) => doubles(v)
                    .map(Some)
                    .ok_or_else(|| bad("the tag does not hold numbers".into())),
                Err(e) => Err(bad(format!("the tag cannot be read: {e}"))),
            }
        };
        let keys = match dec.find_tag(Tag::GeoKeyDirectoryTag) {
            Ok(Some(v)) => doubles(v).unwrap_or_default(),
            _ => Vec::new(),
        };
        // Header (4 shorts: version, revision, minor, count), then 4 shorts per key: id,
        // location (0 = the value is the next short), count, value.
        let key = |id: u16| -> Option<u16> {
            keys.get(4..)?
                .chunks_exact(4)
                .find(|k| k[0] == f64::from(id) && k[1] == 0.0)
                .map(|k| k[3] as u16)
        };
        let key_place =
            |id: u16, name: &str| format!("tag GeoKeyDirectoryTag (34735), {name} ({id})");
        if key(GT_MODEL_TYPE) == Some(MODEL_TYPE_GEOGRAPHIC) {
            return Err(Error::input(
                path,
                key_place(GT_MODEL_TYPE, "GTModelTypeGeoKey"),
                "the DEM is in geographic coordinates (latitude and longitude in degrees); the solver needs metres",
                "reproject it to a metric projection such as UTM, e.g. gdalwarp -t_srs EPSG:32725 -tr 30 30 in.tif out.tif (choose the UTM zone of the area)",
            ));
        }
        for (id, name, what) in [
            (PROJ_LINEAR_UNITS, "ProjLinearUnitsGeoKey", "horizontal"),
            (VERTICAL_UNITS, "VerticalUnitsGeoKey", "vertical"),
        ] {
            if let Some(u) = key(id)
                && u != UNIT_METRE
            {
                return Err(Error::input(
                    path,
                    key_place(id, name),
                    format!(
                        "the {what} unit is EPSG unit {u}, not the metre (9001); the solver works in metres"
                    ),
                    "convert the DEM to metres, e.g. gdalwarp -t_srs with a metric CRS (and gdal_calc.py to scale feet of elevation)",
                ));
            }
        }
        let point = key(GT_RASTER_TYPE) == Some(RASTER_PIXEL_IS_POINT);
        let scale = numbers(dec, Tag::ModelPixelScaleTag, "ModelPixelScaleTag")?;
        let ties = numbers(dec, Tag::ModelTiepointTag, "ModelTiepointTag")?;
        let transform = numbers(dec, Tag::ModelTransformationTag, "ModelTransformationTag")?;
        // (raster point (i, j), model point (x, y), cell sizes along x and along -y).
        let (ij, xy, sx, sy) = match (transform, scale, ties) {
            (Some(m), _, _) => {
                let place = "tag ModelTransformationTag (34264)";
                if m.len() != 16 {
                    return Err(Error::input(
                        path,
                        place,
                        format!(
                            "the transformation has {} values, not the 16 of a 4 x 4 matrix",
                            m.len()
                        ),
                        "re-write the georeferencing, e.g. with gdal_translate",
                    ));
                }
                // x = m0 i + m1 j + m3, y = m4 i + m5 j + m7.
                if m[1] != 0.0 || m[4] != 0.0 {
                    return Err(Error::input(
                        path,
                        place,
                        format!(
                            "the grid is rotated or sheared (x = {} i + {} j + {}, y = {} i + {} j + {}); the solver needs rows running east-west",
                            m[0], m[1], m[3], m[4], m[5], m[7]
                        ),
                        "warp it to a north-up grid, e.g. gdalwarp in.tif out.tif",
                    ));
                }
                ([0.0, 0.0], [m[3], m[7]], m[0], -m[5])
            }
            (None, Some(s), Some(t)) => {
                if s.len() < 2 {
                    return Err(Error::input(
                        path,
                        "tag ModelPixelScaleTag (33550)",
                        format!("the pixel scale has {} value(s), not 3 (x, y, z)", s.len()),
                        "re-write the georeferencing, e.g. gdal_translate -a_ullr",
                    ));
                }
                if t.len() != 6 {
                    return Err(Error::input(
                        path,
                        "tag ModelTiepointTag (33922)",
                        format!(
                            "the raster is tied to the map by {} values ({} control points), not one tiepoint of 6: it is not a regular grid",
                            t.len(),
                            t.len() / 6
                        ),
                        "warp it to a regular grid, e.g. gdalwarp -t_srs EPSG:<utm zone> in.tif out.tif",
                    ));
                }
                ([t[0], t[1]], [t[3], t[4]], s[0], s[1])
            }
            (None, None, _) | (None, _, None) => {
                return Err(Error::input(
                    path,
                    "tags ModelPixelScaleTag (33550) and ModelTiepointTag (33922)",
                    "the TIFF has no georeferencing (no pixel scale and tiepoint), so its cell size and position are unknown",
                    "georeference it (e.g. gdal_translate -a_srs EPSG:<code> -a_ullr <west> <north> <east> <south> in.tif out.tif), or save it as a 16-bit PNG and give cell_size, z_min and z_max",
                ));
            }
        };
        let all = [ij[0], ij[1], xy[0], xy[1], sx, sy];
        if !(all.iter().all(|v| v.is_finite()) && sx > 0.0 && sy > 0.0) {
            return Err(Error::input(
                path,
                "tags ModelPixelScaleTag (33550) and ModelTiepointTag (33922)",
                format!(
                    "the cell size must be positive and the tiepoint finite, got cells of {sx} x {sy} and raster ({}, {}) at ({}, {})",
                    ij[0], ij[1], xy[0], xy[1]
                ),
                "re-write the georeferencing of a north-up grid, e.g. gdalwarp in.tif out.tif",
            ));
        }
        if (sx - sy).abs() > 1e-9 * sx.max(sy) {
            return Err(Error::input(
                path,
                "tag ModelPixelScaleTag (33550)",
                format!("the cells are not square: {sx} m east-west by {sy} m north-south"),
                format!(
                    "resample to square cells, e.g. gdalwarp -tr {s} {s} -r bilinear in.tif out.tif",
                    s = sx.min(sy)
                ),
            ));
        }
        let half = if point { 0.5 } else { 0.0 };
        let west = xy[0] - (ij[0] + half) * sx;
        let north = xy[1] + (ij[1] + half) * sy;
        let origin = [west, north - h as f64 * sy];
        Ok(GeoRef { origin, cell: sx })
    }
}

/// The numbers of a TIFF tag's value, whatever their type.
fn doubles(v: tiff::decoder::ifd::Value) -> Option<Vec<f64>> {
    use tiff::decoder::ifd::Value;
    match v {
        Value::List(items) => items
            .into_iter()
            .map(|x| doubles(x).and_then(|d| (d.len() == 1).then(|| d[0])))
            .collect(),
        Value::Byte(x) => Some(vec![f64::from(x)]),
        Value::Short(x) => Some(vec![f64::from(x)]),
        Value::SignedByte(x) => Some(vec![f64::from(x)]),
        Value::SignedShort(x) => Some(vec![f64::from(x)]),
        Value::Signed(x) => Some(vec![f64::from(x)]),
        Value::Unsigned(x) => Some(vec![f64::from(x)]),
        Value::SignedBig(x) => Some(vec![x as f64]),
        Value::UnsignedBig(x) => Some(vec![x as f64]),
        Value::Float(x) => Some(vec![f64::from(x)]),
        Value::Double(x) => Some(vec![x]),
        _ => None,
    }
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
fn parse_asc(text: &str, path: &Path, policy: Option<Nodata>) -> Result<Heightmap> {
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
            // −9999 is every GIS tool's NODATA; with no NODATA_value line it would be read as
            // a pit 9999 m deep, so it is refused with the line to add.
            if nodata.is_none() && v == -9999.0 {
                return Err(Error::input(
                    path,
                    format!("line {lineno}"),
                    "the value -9999 appears but the header declares no NODATA_value, so it would be read as a pit 9999 m deep",
                    "add the header line `NODATA_value -9999` (then choose [terrain] nodata = \"wall\" or \"dry\")",
                ));
            }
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
    if let Some((k, lineno, tok)) = first_hole
        && policy.is_none()
    {
        let what = match nodata {
            Some(nd) => format!("NODATA ({nd}) or NaN"),
            None => "NaN".to_string(),
        };
        return Err(holes_refused(
            path,
            format!(
                "line {lineno}, row {} col {} (counted from 1 at the north-west corner, as in the file)",
                k / ncols + 1,
                k % ncols + 1
            ),
            format!("{holes} cell(s) are {what} (this one is `{tok}`)"),
        ));
    }
    let mut z = vec![0.0; expected];
    for (r, row) in values.chunks_exact(ncols).enumerate() {
        let j = nrows - 1 - r;
        z[j * ncols..(j + 1) * ncols].copy_from_slice(row);
    }
    match policy {
        Some(p) if holes > 0 => {
            // NODATA values become NaN, the one marker `with_holes` reads.
            for v in &mut z {
                if nodata == Some(*v) {
                    *v = f64::NAN;
                }
            }
            Heightmap::with_holes(ncols, nrows, [x0, y0], cell, z, p, path)
        }
        _ => Ok(Heightmap::from_parts(ncols, nrows, [x0, y0], cell, z)),
    }
}

/// The error for a DEM with holes read without a [`Nodata`] policy: `what` says how many
/// cells and which value, `place` where the first one is.
fn holes_refused(path: &Path, place: String, what: String) -> Error {
    Error::input(
        path,
        place,
        format!("{what}, and the scene does not say what the terrain is there"),
        "for the [terrain] DEM, say what the holes are: `nodata = \"dry\"` in [terrain] (land, filled from their neighbours) or `nodata = \"wall\"` (filled, and walled off so the water never enters); or fill the holes (e.g. gdal_fillnodata.py) or crop the DEM to the area without them",
    )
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
    fn an_undeclared_minus_9999_is_refused_as_nodata() {
        let text = "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n-9999 4\n";
        let e = parse_asc(text, Path::new("holes.asc"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("holes.asc") && e.contains("line 7") && e.contains("NODATA_value -9999"),
            "{e}"
        );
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
            nodata: None,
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
            nodata: None,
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
            nodata: None,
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
            nodata: None,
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
            nodata: None,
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
            nodata: None,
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
                nodata: None,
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
                nodata: None,
            }
        );
        // Serialising and reading back gives the same spec.
        let spec = TerrainSpec::Heightmap {
            file: "a.asc".into(),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin: Some([5.0, 6.0]),
            nodata: None,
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

    /// Georeferencing tags for a synthetic GeoTIFF.
    #[derive(Default)]
    struct Geo {
        scale: Option<Vec<f64>>,
        tie: Option<Vec<f64>>,
        transform: Option<Vec<f64>>,
        keys: Option<Vec<u16>>,
        nodata: Option<&'static str>,
    }

    /// The usual north-up georeferencing: cells of `cell` m, the NW corner at `nw`.
    fn north_up(cell: f64, nw: [f64; 2]) -> Geo {
        Geo {
            scale: Some(vec![cell, cell, 0.0]),
            tie: Some(vec![0.0, 0.0, 0.0, nw[0], nw[1], 0.0]),
            ..Geo::default()
        }
    }

    /// Writes a one-image TIFF of colour type `C` with the tags of `geo`; `data` is
    /// row-major, row 0 = north, as a TIFF stores it.
    fn write_tif<C: tiff::encoder::colortype::ColorType>(
        path: &Path,
        size: (u32, u32),
        data: &[C::Inner],
        geo: &Geo,
    ) where
        [C::Inner]: tiff::encoder::TiffValue,
    {
        use tiff::encoder::{Compression, Predictor};
        write_tif_packed::<C>(
            path,
            size,
            data,
            geo,
            Compression::Uncompressed,
            Predictor::None,
        );
    }

    /// [`write_tif`], compressed.
    fn write_tif_packed<C: tiff::encoder::colortype::ColorType>(
        path: &Path,
        (w, h): (u32, u32),
        data: &[C::Inner],
        geo: &Geo,
        compression: tiff::encoder::Compression,
        predictor: tiff::encoder::Predictor,
    ) where
        [C::Inner]: tiff::encoder::TiffValue,
    {
        use tiff::tags::Tag;
        let mut f = fs::File::create(path).unwrap();
        let mut enc = tiff::encoder::TiffEncoder::new(&mut f)
            .unwrap()
            .with_compression(compression)
            .with_predictor(predictor);
        let mut img = enc.new_image::<C>(w, h).unwrap();
        let d = img.encoder();
        if let Some(v) = &geo.scale {
            d.write_tag(Tag::ModelPixelScaleTag, &v[..]).unwrap();
        }
        if let Some(v) = &geo.tie {
            d.write_tag(Tag::ModelTiepointTag, &v[..]).unwrap();
        }
        if let Some(v) = &geo.transform {
            d.write_tag(Tag::ModelTransformationTag, &v[..]).unwrap();
        }
        if let Some(v) = &geo.keys {
            d.write_tag(Tag::GeoKeyDirectoryTag, &v[..]).unwrap();
        }
        if let Some(v) = geo.nodata {
            d.write_tag(Tag::GdalNodata, v).unwrap();
        }
        img.write_data(data).unwrap();
    }

    fn olinda(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("terrains/olinda")
            .join(name)
    }

    /// The shipped Olinda GeoTIFF (f32, UTM 25S) and the same DEM converted to ESRI ASCII
    /// with its UTM corner: the same grid, cell by cell, and the same place on the map.
    #[test]
    fn geotiff_gives_the_grid_of_the_native_asc() {
        let tif = Heightmap::from_geotiff(&olinda("olinda_dem_utm25s.tif")).unwrap();
        let asc = Heightmap::from_asc(&olinda("olinda_dem_native.asc")).unwrap();
        assert_eq!((tif.nx(), tif.ny()), (asc.nx(), asc.ny()));
        assert_eq!((tif.nx(), tif.ny()), (111, 111));
        let d_cell = (tif.cell() - asc.cell()).abs();
        let d_origin = (tif.origin()[0] - asc.origin()[0])
            .abs()
            .max((tif.origin()[1] - asc.origin()[1]).abs());
        let d_z = tif
            .values()
            .iter()
            .zip(asc.values())
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        eprintln!(
            "olinda tif vs native asc: |d cell| = {d_cell:e} m, |d origin| = {d_origin:e} m, max |d z| = {d_z:e} m; tif origin {:?}, cell {}",
            tif.origin(),
            tif.cell()
        );
        assert!(d_cell < 1e-9, "cell {} vs {}", tif.cell(), asc.cell());
        assert!(
            d_origin < 1e-3,
            "origin {:?} vs {:?}",
            tif.origin(),
            asc.origin()
        );
        assert!(d_z < 1e-3, "max |tif - asc| = {d_z}");
        assert_eq!(tif.min_max(), (-1.0, 88.0));
        // The tiepoint (raster (0, 0) at (288776.25000080315, 9120760.750028737)) is the NW
        // corner: 111 cells up from the SW corner.
        assert_abs_diff_eq!(
            tif.origin()[1] + 111.0 * tif.cell(),
            9_120_760.750_028_737,
            epsilon = 1e-6
        );
        // Through a spec, like .asc: the file's georeferencing, unless `origin` overrides it.
        let spec = |origin| TerrainSpec::Heightmap {
            file: olinda("olinda_dem_utm25s.tif"),
            cell_size: None,
            z_min: None,
            z_max: None,
            origin,
            nodata: None,
        };
        let t = spec(None).build(Path::new("")).unwrap();
        assert_eq!(t.extent(), Some(tif.extent()));
        let t = spec(Some([0.0, 0.0])).build(Path::new("")).unwrap();
        assert_eq!(t.extent().unwrap()[..2], [0.0, 0.0]);
    }

    #[test]
    fn geotiff_sample_types_flip_rows_and_keep_georeferencing() {
        use tiff::encoder::colortype::{Gray8, Gray16, Gray32Float, Gray64Float, GrayI16, GrayI32};
        let dir = temp_dir("tif_types");
        // 3 x 2 cells of 10 m, NW corner at (500000, 7000020): SW corner at (500000, 7000000).
        let geo = north_up(10.0, [500_000.0, 7_000_020.0]);
        let p = dir.join("i16.tif");
        write_tif::<GrayI16>(&p, (3, 2), &[-5, 0, 7, 100, -32768, 32767], &geo);
        let h = Heightmap::from_geotiff(&p).unwrap();
        assert_eq!(
            (h.nx(), h.ny(), h.cell(), h.origin()),
            (3, 2, 10.0, [500_000.0, 7_000_000.0])
        );
        // Raster row 0 is north, stored here as row 1.
        assert_eq!(h.values(), &[100.0, -32768.0, 32767.0, -5.0, 0.0, 7.0]);
        assert_eq!(h.elevation(500_005.0, 7_000_015.0), -5.0); // the NW cell's centre
        let p = dir.join("u16.tif");
        write_tif::<Gray16>(&p, (3, 2), &[0, 1, 2, 3, 4, 65535], &geo);
        let h = Heightmap::from_geotiff(&p).unwrap();
        assert_eq!(h.values(), &[3.0, 4.0, 65535.0, 0.0, 1.0, 2.0]);
        let p = dir.join("u8.tif");
        write_tif::<Gray8>(&p, (3, 2), &[0, 1, 2, 3, 4, 255], &geo);
        assert_eq!(
            Heightmap::from_geotiff(&p).unwrap().values(),
            &[3.0, 4.0, 255.0, 0.0, 1.0, 2.0]
        );
        let p = dir.join("i32.tif");
        write_tif::<GrayI32>(&p, (3, 2), &[-1, 2, -3, 4, -5, 6], &geo);
        assert_eq!(
            Heightmap::from_geotiff(&p).unwrap().values(),
            &[4.0, -5.0, 6.0, -1.0, 2.0, -3.0]
        );
        let p = dir.join("f64.tif");
        write_tif::<Gray64Float>(&p, (3, 2), &[0.125, 1e-3, 2.0, 3.0, 4.0, 5.5], &geo);
        assert_eq!(
            Heightmap::from_geotiff(&p).unwrap().values(),
            &[3.0, 4.0, 5.5, 0.125, 1e-3, 2.0]
        );
        // f32 with GDAL's NODATA text: without a policy the holes are refused, naming the
        // first one as the file holds it and suggesting the two policies.
        let geo_nd = Geo {
            nodata: Some("-3.4028234663852886e+38"),
            ..north_up(10.0, [500_000.0, 7_000_020.0])
        };
        let p = dir.join("f32.tif");
        write_tif::<Gray32Float>(
            &p,
            (3, 2),
            &[1.5, f32::MIN, 2.5, f32::NAN, 4.0, 5.0],
            &geo_nd,
        );
        assert_err_contains(
            Heightmap::from_geotiff(&p),
            &[
                "f32.tif",
                "row 1 col 2",
                "2 cell(s) are NODATA (GDAL_NODATA = -3.4028234663852886e+38) or NaN",
                "row 1 col 2",
                "(this one is the NODATA value -3.4028234663852886e+38)",
                "nodata = \"dry\"",
                "nodata = \"wall\"",
            ],
        );
        let h = Heightmap::from_geotiff_with(&p, Some(Nodata::Dry)).unwrap();
        let holes = h.holes().unwrap();
        assert_eq!(holes.policy, Nodata::Dry);
        assert_eq!(holes.mask, vec![true, false, false, false, true, false]);
        // Both holes touch known cells, so both are filled in the first ring, each from its
        // known neighbours only. The NODATA cell (north row, col 2) touches 1.5 and 2.5
        // beside it and 4 and 5 to the south (and the NaN cell, a hole).
        let v = h.values();
        assert_eq!(v[4], (1.5 + 2.5 + 4.0 + 5.0) / 4.0);
        // The NaN cell (south-west) touches 4 (east), 1.5 (north) and the NODATA cell
        // (north-east, a hole of the same ring, so not used).
        assert_eq!(v[0], (4.0 + 1.5) / 2.0);
        assert!(v.iter().all(|z| z.is_finite()));
        // PixelIsPoint (GTRasterTypeGeoKey 1025 = 2): the tiepoint is the NW cell's centre.
        let point = Geo {
            keys: Some(vec![1, 1, 0, 1, 1025, 0, 1, 2]),
            ..north_up(10.0, [500_005.0, 7_000_015.0])
        };
        let p = dir.join("point.tif");
        write_tif::<GrayI16>(&p, (3, 2), &[0; 6], &point);
        assert_eq!(
            Heightmap::from_geotiff(&p).unwrap().origin(),
            [500_000.0, 7_000_000.0]
        );
        // A tiepoint at another raster point, (i, j) = (2, 1): the SE cell's NW corner.
        let tied = Geo {
            scale: Some(vec![10.0, 10.0, 0.0]),
            tie: Some(vec![2.0, 1.0, 0.0, 500_020.0, 7_000_010.0, 0.0]),
            ..Geo::default()
        };
        let p = dir.join("tied.tif");
        write_tif::<GrayI16>(&p, (3, 2), &[0; 6], &tied);
        assert_eq!(
            Heightmap::from_geotiff(&p).unwrap().origin(),
            [500_000.0, 7_000_000.0]
        );
        // An axis-aligned ModelTransformationTag says the same.
        let affine = Geo {
            transform: Some(vec![
                10.0,
                0.0,
                0.0,
                500_000.0,
                0.0,
                -10.0,
                0.0,
                7_000_020.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                1.0,
            ]),
            ..Geo::default()
        };
        let p = dir.join("affine.tif");
        write_tif::<GrayI16>(&p, (3, 2), &[0; 6], &affine);
        let h = Heightmap::from_geotiff(&p).unwrap();
        assert_eq!((h.origin(), h.cell()), ([500_000.0, 7_000_000.0], 10.0));
        // Compressed as GDAL writes them (Deflate or LZW, the horizontal predictor for
        // integers; PackBits): the same values.
        use tiff::encoder::{Compression, DeflateLevel, Predictor};
        let big: Vec<i16> = (0..40 * 30).map(|k| (k % 97) as i16 - 40).collect();
        let want: Vec<f64> = (0..30)
            .rev()
            .flat_map(|r| big[r * 40..(r + 1) * 40].iter().map(|&v| f64::from(v)))
            .collect();
        let geo = north_up(10.0, [500_000.0, 7_000_300.0]);
        for (name, c, pr) in [
            (
                "deflate.tif",
                Compression::Deflate(DeflateLevel::Balanced),
                Predictor::Horizontal,
            ),
            ("lzw.tif", Compression::Lzw, Predictor::Horizontal),
            ("packbits.tif", Compression::Packbits, Predictor::None),
        ] {
            let p = dir.join(name);
            write_tif_packed::<GrayI16>(&p, (40, 30), &big, &geo, c, pr);
            assert_eq!(
                Heightmap::from_geotiff(&p).unwrap().values(),
                &want[..],
                "{name}"
            );
        }
        let p = dir.join("lzw_f32.tif");
        let bigf: Vec<f32> = big.iter().map(|&v| f32::from(v) * 0.25).collect();
        write_tif_packed::<Gray32Float>(
            &p,
            (40, 30),
            &bigf,
            &geo,
            Compression::Lzw,
            Predictor::None,
        );
        let h = Heightmap::from_geotiff(&p).unwrap();
        assert!(h.values().iter().zip(&want).all(|(a, b)| *a == 0.25 * b));
        // Projected, in metres: accepted.
        let metres = Geo {
            keys: Some(vec![1, 1, 0, 2, 1024, 0, 1, 1, 3076, 0, 1, 9001]),
            ..north_up(10.0, [500_000.0, 7_000_020.0])
        };
        let p = dir.join("metres.tif");
        write_tif::<GrayI16>(&p, (3, 2), &[0; 6], &metres);
        assert!(Heightmap::from_geotiff(&p).is_ok());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn geotiff_errors_name_file_tag_and_fix() {
        use tiff::encoder::colortype::{GrayI16, RGB8};
        let dir = temp_dir("tif_errors");
        let good = north_up(10.0, [0.0, 20.0]);
        let p = dir.join("whole.tif");
        write_tif::<GrayI16>(&p, (30, 20), &[3; 600], &good);
        let bytes = fs::read(&p).unwrap();
        // Cut short: every length from the header to the last byte gives an error naming
        // the file, never a panic or a wrong grid.
        let cut = dir.join("cut.tif");
        for len in [0, 3, 8, 20, 100, bytes.len() / 2, bytes.len() - 1] {
            fs::write(&cut, &bytes[..len]).unwrap();
            let e = Heightmap::from_geotiff(&cut).expect_err("a cut TIFF");
            assert!(e.to_string().contains("cut.tif"), "{len} bytes: {e}");
        }
        fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        assert_err_contains(
            Heightmap::from_geotiff(&cut),
            &["cut.tif", "corrupt or cut short"],
        );
        assert_err_contains(
            Heightmap::from_geotiff(&dir.join("missing.tif")),
            &["missing.tif", "not found", "tried"],
        );
        let case = |name: &str, geo: Geo| {
            let p = dir.join(name);
            write_tif::<GrayI16>(&p, (3, 2), &[0; 6], &geo);
            Heightmap::from_geotiff(&p)
        };
        assert_err_contains(
            case(
                "oblong.tif",
                Geo {
                    scale: Some(vec![10.0, 5.0, 0.0]),
                    ..north_up(10.0, [0.0, 0.0])
                },
            ),
            &[
                "oblong.tif",
                "ModelPixelScaleTag (33550)",
                "not square",
                "gdalwarp -tr 5 5",
            ],
        );
        assert_err_contains(
            case(
                "rotated.tif",
                Geo {
                    transform: Some(vec![
                        8.0, 6.0, 0.0, 0.0, 6.0, -8.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                        1.0,
                    ]),
                    ..Geo::default()
                },
            ),
            &[
                "rotated.tif",
                "ModelTransformationTag (34264)",
                "rotated",
                "gdalwarp",
            ],
        );
        assert_err_contains(
            case("bare.tif", Geo::default()),
            &[
                "bare.tif",
                "ModelPixelScaleTag",
                "no georeferencing",
                "gdal_translate",
            ],
        );
        assert_err_contains(
            case(
                "gcps.tif",
                Geo {
                    tie: Some(vec![0.0; 12]),
                    ..north_up(10.0, [0.0, 0.0])
                },
            ),
            &["gcps.tif", "ModelTiepointTag (33922)", "2 control points"],
        );
        assert_err_contains(
            case(
                "degrees.tif",
                Geo {
                    keys: Some(vec![1, 1, 0, 1, 1024, 0, 1, 2]),
                    ..north_up(0.000833, [-35.0, -8.0])
                },
            ),
            &[
                "degrees.tif",
                "GTModelTypeGeoKey (1024)",
                "degrees",
                "gdalwarp -t_srs",
            ],
        );
        assert_err_contains(
            case(
                "feet.tif",
                Geo {
                    keys: Some(vec![1, 1, 0, 1, 3076, 0, 1, 9002]),
                    ..north_up(10.0, [0.0, 0.0])
                },
            ),
            &["feet.tif", "ProjLinearUnitsGeoKey (3076)", "9002", "metre"],
        );
        assert_err_contains(
            case(
                "badnodata.tif",
                Geo {
                    nodata: Some("none"),
                    ..north_up(10.0, [0.0, 0.0])
                },
            ),
            &["badnodata.tif", "GDAL_NODATA (42113)", "`none`"],
        );
        let p = dir.join("rgb.tif");
        write_tif::<RGB8>(&p, (2, 1), &[1, 2, 3, 4, 5, 6], &good);
        assert_err_contains(
            Heightmap::from_geotiff(&p),
            &[
                "rgb.tif",
                "SamplesPerPixel (277)",
                "3 bands",
                "gdal_translate -b 1",
            ],
        );
        // Every cell NODATA: nothing to fill from, whatever the policy.
        let p = dir.join("empty.tif");
        write_tif::<GrayI16>(
            &p,
            (2, 2),
            &[-9999; 4],
            &Geo {
                nodata: Some("-9999"),
                ..north_up(1.0, [0.0, 2.0])
            },
        );
        assert_err_contains(
            Heightmap::from_geotiff_with(&p, Some(Nodata::Wall)),
            &["empty.tif", "every one of the 2 x 2 cells"],
        );
        // Other formats named .tif are named by what they are.
        write(&dir, "text.tif", SMALL_ASC);
        assert_err_contains(
            Heightmap::from_geotiff(&dir.join("text.tif")),
            &["text.tif", "bytes 1-4", "ESRI ASCII", "rename it to .asc"],
        );
        let grey: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(1, 1, vec![7]).unwrap();
        grey.save(dir.join("picture.png")).unwrap();
        fs::rename(dir.join("picture.png"), dir.join("picture.tif")).unwrap();
        assert_err_contains(
            Heightmap::from_geotiff(&dir.join("picture.tif")),
            &["picture.tif", "a PNG image", "rename it to .png"],
        );
        // Through a spec: the PNG keys are refused, as for an .asc.
        write_tif::<GrayI16>(&dir.join("dem.tif"), (3, 2), &[0; 6], &good);
        let spec = TerrainSpec::Heightmap {
            file: "dem.tif".into(),
            cell_size: Some(1.0),
            z_min: None,
            z_max: None,
            origin: None,
            nodata: None,
        };
        assert_err_contains(
            spec.build_for_scene(&dir.join("s.toml")),
            &["s.toml", "[terrain] cell_size", "a GeoTIFF"],
        );
        let _ = fs::remove_dir_all(&dir);
    }

    /// A 7 x 7 bowl, b = (i − 3)² + (j − 3)² (metres, cell 1 m), with a 3 x 3 block of NODATA
    /// in the middle.
    fn bowl_with_a_hole() -> String {
        let mut s =
            "ncols 7\nnrows 7\nxllcorner 100\nyllcorner 200\ncellsize 1\nNODATA_value -9999\n"
                .to_string();
        for r in 0..7i32 {
            let row: Vec<String> = (0..7i32)
                .map(|c| {
                    if (2..=4).contains(&r) && (2..=4).contains(&c) {
                        "-9999".to_string()
                    } else {
                        format!("{}", (c - 3).pow(2) + (r - 3).pow(2))
                    }
                })
                .collect();
            s.push_str(&row.join(" "));
            s.push('\n');
        }
        s
    }

    #[test]
    fn nodata_dry_fills_each_hole_with_its_neighbours_mean() {
        let dir = temp_dir("nodata_dry");
        let p = write(&dir, "bowl.asc", &bowl_with_a_hole());
        // Without a policy: refused, with the hint.
        assert_err_contains(
            Heightmap::from_asc(&p),
            &[
                "bowl.asc",
                "line 9, row 3 col 3",
                "9 cell(s) are NODATA (-9999) or NaN",
                "the scene does not say",
                "nodata = \"dry\"",
                "nodata = \"wall\"",
            ],
        );
        let h = Heightmap::from_asc_with(&p, Some(Nodata::Dry)).unwrap();
        let holes = h.holes().unwrap();
        assert_eq!(holes.policy, Nodata::Dry);
        assert_eq!(holes.mask.iter().filter(|&&m| m).count(), 9);
        let at = |i: usize, j: usize| h.at(i, j).unwrap();
        let b = |i: i32, j: i32| f64::from((i - 3).pow(2) + (j - 3).pow(2));
        // A corner of the block, (2, 2): its known neighbours are the five outside the block.
        let corner = (b(1, 1) + b(2, 1) + b(3, 1) + b(1, 2) + b(1, 3)) / 5.0;
        assert_abs_diff_eq!(at(2, 2), corner, epsilon = 1e-12);
        // An edge cell, (3, 2): three known neighbours below it.
        assert_abs_diff_eq!(
            at(3, 2),
            (b(2, 1) + b(3, 1) + b(4, 1)) / 3.0,
            epsilon = 1e-12
        );
        // The centre, filled in the second ring: the mean of the eight cells round it.
        let ring: f64 = [
            (2, 2),
            (3, 2),
            (4, 2),
            (2, 3),
            (4, 3),
            (2, 4),
            (3, 4),
            (4, 4),
        ]
        .iter()
        .map(|&(i, j)| at(i, j))
        .sum();
        assert_abs_diff_eq!(at(3, 3), ring / 8.0, epsilon = 1e-12);
        // By symmetry every corner and every edge cell gets the same.
        for (i, j) in [(4, 2), (2, 4), (4, 4)] {
            assert_abs_diff_eq!(at(i, j), corner, epsilon = 1e-12);
        }
        // The valid cells are untouched, and the bed and its slope are finite everywhere.
        assert_eq!(at(0, 0), 18.0);
        let t = Terrain::Grid(h.clone());
        for k in 0..=70 {
            for l in 0..=70 {
                let (x, y) = (100.0 + 0.1 * k as f64, 200.0 + 0.1 * l as f64);
                assert!(t.elevation(x, y).is_finite());
                let g = t.gradient(x, y);
                assert!(g[0].is_finite() && g[1].is_finite(), "at ({x}, {y})");
            }
        }
        // The mask travels with the grid into local coordinates.
        let Terrain::Grid(local) = t.translated([100.0, 200.0]) else {
            panic!("not a grid")
        };
        assert_eq!(local.origin(), [0.0, 0.0]);
        assert_eq!(local.holes(), h.holes());
        // Through a spec, from TOML.
        let spec =
            parse("[terrain]\nkind = \"heightmap\"\nfile = \"bowl.asc\"\nnodata = \"dry\"\n")
                .unwrap();
        let Terrain::Grid(g) = spec.build(&dir).unwrap() else {
            panic!("not a grid")
        };
        assert_eq!(g, h);
        let e = parse("[terrain]\nkind = \"heightmap\"\nfile = \"bowl.asc\"\nnodata = \"sea\"\n")
            .unwrap_err();
        assert!(
            e.to_string().contains("wall") && e.to_string().contains("dry"),
            "{e}"
        );
        // A DEM without holes read with a policy is an ordinary grid.
        let plain = write(&dir, "plain.asc", SMALL_ASC);
        let h = Heightmap::from_asc_with(&plain, Some(Nodata::Wall)).unwrap();
        assert_eq!(h, Heightmap::from_asc(&plain).unwrap());
        assert!(h.holes().is_none());
        // PNGs have no NODATA: the key is refused.
        let grey: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(1, 1, vec![7]).unwrap();
        grey.save(dir.join("g.png")).unwrap();
        let png = TerrainSpec::Heightmap {
            file: "g.png".into(),
            cell_size: Some(1.0),
            z_min: Some(0.0),
            z_max: Some(1.0),
            origin: None,
            nodata: Some(Nodata::Dry),
        };
        assert_err_contains(
            png.build_for_scene(&dir.join("s.toml")),
            &["s.toml", "[terrain] nodata", "PNG"],
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
