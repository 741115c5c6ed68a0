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
//! read by [`crate::world::dem`] from a GeoTIFF (`.tif`), an ESRI ASCII grid (`.asc`) or an
//! 8/16-bit greyscale PNG (its cell size and elevations from the scene or a sidecar, here).
//!
//! A DEM keeps its georeferencing: a GeoTIFF or an `.asc` in UTM places its grid in UTM
//! metres, and the simulation works relative to a local origin near the water
//! ([`crate::scene::Scene::local_origin`]) and writes its outputs back in the DEM's own
//! coordinates. NODATA cells are refused unless the scene says what they are
//! (`[terrain] nodata`, see [`Nodata`]).

use std::fs;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use crate::error::tried;
use crate::error::{Error, Result};
use crate::world::dem::not_found;
use crate::world::dem::png::check_png_scale;
use crate::world::heightmap::{Heightmap, Nodata};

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
                    hm.set_origin(*o);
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

#[cfg(test)]
mod tests {
    use std::fs;

    use approx::assert_abs_diff_eq;
    use image::{ImageBuffer, Luma};

    use super::*;
    use crate::world::dem::fixtures::{SMALL_ASC, assert_err_contains, temp_dir, write};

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
        let tilted = Heightmap::new(2, 2, [0.0, 0.0], 1.0, vec![0.0, 1.0, 2.0, 3.0]);
        assert!(!Terrain::Grid(tilted).is_flat());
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

    fn olinda_tif() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/olinda/olinda_dem_utm25s.tif")
    }

    /// A PNG heightmap through a spec: the sidecar gives what the scene leaves out, and the
    /// scene's keys override it.
    #[test]
    fn png_spec_reads_its_sidecar() {
        let dir = temp_dir("png_sidecar");
        let pixels: Vec<u16> = vec![0, 1000, 65535, 2000, 3000, 4000];
        let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_raw(3, 2, pixels).unwrap();
        img.save(dir.join("tiny.png")).unwrap();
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

    /// A PNG's cell size and elevations must come from the scene or a sidecar; errors name the
    /// one to fix.
    #[test]
    fn png_spec_errors_name_sidecar_and_key() {
        let dir = temp_dir("png_spec_errors");
        let grey: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(1, 1, vec![7]).unwrap();
        grey.save(dir.join("lonely.png")).unwrap();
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

    /// A GeoTIFF through a spec keeps the file's georeferencing unless `origin` overrides it,
    /// and refuses the PNG keys.
    #[test]
    fn geotiff_spec_keeps_georeferencing_and_refuses_png_keys() {
        let tif = Heightmap::from_geotiff(&olinda_tif()).unwrap();
        let spec = |origin| TerrainSpec::Heightmap {
            file: olinda_tif(),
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
        let dir = temp_dir("tif_spec");
        let spec = TerrainSpec::Heightmap {
            file: olinda_tif(),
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
}
