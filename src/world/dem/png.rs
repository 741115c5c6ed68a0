//! 8- and 16-bit greyscale PNG heightmaps: pixel values scaled to metres by a cell size and an
//! elevation range the scene (or a sidecar) gives, since a PNG carries neither.

use std::fs;
use std::io::{BufReader, ErrorKind};
use std::path::Path;

use image::codecs::png::PngDecoder;
use image::{ColorType, DynamicImage, ImageDecoder};

use super::not_found;
use crate::error::{Error, Result};
use crate::world::heightmap::Heightmap;

impl Heightmap {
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
pub(crate) fn check_png_scale(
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

#[cfg(test)]
mod tests {
    use std::fs;

    use approx::assert_abs_diff_eq;
    use image::{ImageBuffer, Luma, Rgb};

    use super::super::fixtures::{assert_err_contains, temp_dir};
    use super::*;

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
        let _ = fs::remove_dir_all(&dir);
    }
}
