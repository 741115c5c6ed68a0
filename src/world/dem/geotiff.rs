//! Single-band GeoTIFF DEMs: every integer and float sample type, their GeoKeys read for the
//! grid's place in metres, NODATA from GDAL's tag.

use std::fs;
use std::io::{BufReader, ErrorKind};
use std::path::Path;

use super::{holes_refused, not_found};
use crate::error::{Error, Result};
use crate::world::heightmap::{Heightmap, Nodata};

impl Heightmap {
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

#[cfg(test)]
mod tests {
    use std::fs;
    use std::path::PathBuf;

    use approx::assert_abs_diff_eq;
    use image::{ImageBuffer, Luma};

    use super::super::fixtures::{SMALL_ASC, assert_err_contains, temp_dir, write};
    use super::*;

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
        let _ = fs::remove_dir_all(&dir);
    }
}
