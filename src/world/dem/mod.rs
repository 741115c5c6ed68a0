//! Reading DEMs: one module a file format, each giving a [`Heightmap`] in metres with its
//! georeferencing, and errors that name the file, the place in it and the fix.
//!
//! - [`asc`]: ESRI ASCII grids (`.asc`), also written back for outputs.
//! - [`geotiff`]: single-band GeoTIFFs (`.tif`), any sample type, with their GeoKeys.
//! - [`png`]: 8/16-bit greyscale PNGs scaled by a cell size and an elevation range.
//!
//! NODATA cells become holes under a [`Nodata`] policy, filled by [`Heightmap`]'s own fill so
//! every reader fills them alike.

pub mod asc;
pub mod geotiff;
pub mod png;

use std::path::Path;

use crate::error::Error;
use crate::error::tried;
#[cfg(doc)]
use crate::world::heightmap::{Heightmap, Nodata};

/// The error for a DEM file that is not there, with the absolute path tried.
pub(crate) fn not_found(path: &Path) -> Error {
    Error::input(
        path,
        "",
        format!("heightmap file not found (tried {})", tried(path).display()),
        "check the `file` key in [terrain]: a relative path is resolved against the scene file's folder",
    )
}

/// The error for a DEM with holes read without a [`Nodata`] policy: `what` says how many
/// cells and which value, `place` where the first one is.
pub(crate) fn holes_refused(path: &Path, place: String, what: String) -> Error {
    Error::input(
        path,
        place,
        format!("{what}, and the scene does not say what the terrain is there"),
        "for the [terrain] DEM, say what the holes are: `nodata = \"dry\"` in [terrain] (land, filled from their neighbours) or `nodata = \"wall\"` (filled, and walled off so the water never enters); or fill the holes (e.g. gdal_fillnodata.py) or crop the DEM to the area without them",
    )
}

/// Files and checks the readers' tests share.
#[cfg(test)]
pub(crate) mod fixtures {
    use std::fs;
    use std::path::{Path, PathBuf};

    use crate::error::{Error, Result};

    /// A fresh, empty folder under the system temp dir for one test.
    pub(crate) fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("shallows_terrain_{}_{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    pub(crate) fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, text).unwrap();
        p
    }

    /// Asserts `r` is an error whose message contains every piece.
    pub(crate) fn assert_err_contains<T: std::fmt::Debug>(r: Result<T>, pieces: &[&str]) {
        let e = r.expect_err("expected an error");
        let s = e.to_string();
        for p in pieces {
            assert!(s.contains(p), "error {s:?} does not contain {p:?}");
        }
        assert!(matches!(e, Error::Input { .. }), "not an input error: {s}");
    }

    pub(crate) const SMALL_ASC: &str = "ncols 3\nNROWS 4\nxllcorner 100.0\nYllCorner 200\ncellsize 10\nNODATA_value -9999\n\
1 2 3\n\
4 5 6\n\
7 8 9\n\
10 11 12.5\n";
}
