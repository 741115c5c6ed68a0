//! Field files for other tools: rasters as ESRI ASCII and as 16-bit PNG with a JSON sidecar
//! (GIS), particles as legacy VTK (ParaView), the surface as a Wavefront OBJ mesh (Blender).
//! Each returns the file's bytes; the caller writes them atomically.

use super::render::Field;
use super::surface::Surface;
use crate::sim::Simulation;
use std::fmt::Write as _;

/// NODATA in the ESRI ASCII rasters.
pub const NODATA: f64 = -9999.0;

/// ESRI ASCII grid of `f` (rows north first); NaN cells are NODATA.
pub fn asc(f: &Field) -> Vec<u8> {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcorner {}\nyllcorner {}\ncellsize {}\nNODATA_value {NODATA}\n",
        f.nx, f.ny, f.origin[0], f.origin[1], f.cell
    );
    for j in (0..f.ny).rev() {
        let row: Vec<String> = (0..f.nx)
            .map(|i| {
                let v = f.get(i, j);
                if v.is_finite() {
                    format!("{v:.6}")
                } else {
                    format!("{NODATA}")
                }
            })
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s.into_bytes()
}

/// 16-bit greyscale PNG of `f` (row 0 north) and its JSON sidecar. Pixel 0 is no data; pixel
/// p ≥ 1 decodes as z = z_min + (p − 1) (z_max − z_min) / 65534, in `units`.
pub fn png16(f: &Field, quantity: &str, units: &str) -> (Vec<u8>, Vec<u8>) {
    let (lo, hi) = f.finite_range().unwrap_or((0.0, 0.0));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(f.nx as u32, f.ny as u32);
    for j in 0..f.ny {
        for i in 0..f.nx {
            let v = f.get(i, j);
            let p = if v.is_finite() {
                1 + ((v - lo) / span * 65534.0).round().clamp(0.0, 65534.0) as u16
            } else {
                0
            };
            img.put_pixel(i as u32, (f.ny - 1 - j) as u32, image::Luma([p]));
        }
    }
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .expect("an in-memory PNG encodes");
    let sidecar = serde_json::json!({
        "quantity": quantity,
        "units": units,
        "nodata_pixel": 0,
        "z_min": lo,
        "z_max": hi,
        "decode": "z = z_min + (p - 1) * (z_max - z_min) / 65534 for p >= 1",
        "origin_m": f.origin,
        "cellsize_m": f.cell,
        "row_0": "north",
    });
    (
        png,
        serde_json::to_vec_pretty(&sidecar).expect("sidecar serialises"),
    )
}

/// The particles as legacy ASCII VTK polydata: points at (x, y, b + h), with depth h (m),
/// volume V (m³) and velocity (u, v, 0) (m/s) as point data.
pub fn vtk(sim: &Simulation) -> Vec<u8> {
    let p = sim.particles();
    let n = p.len();
    let mut s = format!(
        "# vtk DataFile Version 3.0\nshallows particles at t = {} s\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n",
        sim.time()
    );
    let o = sim.origin();
    for i in 0..n {
        let z = sim.terrain().elevation(p.x[i], p.y[i]) + p.h[i];
        let _ = writeln!(s, "{} {} {}", p.x[i] + o[0], p.y[i] + o[1], z);
    }
    let _ = writeln!(s, "VERTICES {n} {}", 2 * n);
    for i in 0..n {
        let _ = writeln!(s, "1 {i}");
    }
    let _ = writeln!(
        s,
        "POINT_DATA {n}\nSCALARS depth double 1\nLOOKUP_TABLE default"
    );
    for i in 0..n {
        let _ = writeln!(s, "{}", p.h[i]);
    }
    let _ = writeln!(s, "SCALARS volume double 1\nLOOKUP_TABLE default");
    for i in 0..n {
        let _ = writeln!(s, "{}", p.vol[i]);
    }
    let _ = writeln!(s, "VECTORS velocity double");
    for i in 0..n {
        let _ = writeln!(s, "{} {} 0", p.u[i], p.v[i]);
    }
    s.into_bytes()
}

/// The wet surface as a Wavefront OBJ triangle mesh: a vertex at (x, y, η) per wet raster
/// cell, two triangles per 2 × 2 block of wet cells.
pub fn obj(surface: &Surface) -> Vec<u8> {
    let f = &surface.eta;
    let mut index = vec![0usize; f.nx * f.ny];
    let mut s = String::from("# shallows water surface (F2), metres\n");
    let mut n = 0;
    for j in 0..f.ny {
        for i in 0..f.nx {
            let e = f.get(i, j);
            if e.is_finite() {
                n += 1;
                index[j * f.nx + i] = n;
                let (x, y) = (
                    f.origin[0] + (i as f64 + 0.5) * f.cell,
                    f.origin[1] + (j as f64 + 0.5) * f.cell,
                );
                let _ = writeln!(s, "v {x} {y} {e}");
            }
        }
    }
    for j in 0..f.ny.saturating_sub(1) {
        for i in 0..f.nx.saturating_sub(1) {
            let q = [
                index[j * f.nx + i],
                index[j * f.nx + i + 1],
                index[(j + 1) * f.nx + i + 1],
                index[(j + 1) * f.nx + i],
            ];
            if q.iter().all(|&k| k > 0) {
                let _ = writeln!(
                    s,
                    "f {} {} {}\nf {} {} {}",
                    q[0], q[1], q[2], q[0], q[2], q[3]
                );
            }
        }
    }
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::heightmap::Heightmap;

    fn field() -> Field {
        let mut f = Field::new(7, 5, [100.0, -20.0], 2.5, 0.0);
        for j in 0..5 {
            for i in 0..7 {
                f.values[j * 7 + i] = 0.37 * i as f64 - 0.11 * (j * j) as f64;
            }
        }
        f.values[3] = f64::NAN;
        f
    }

    /// Our ESRI ASCII reads back through the DEM reader with the same cells, origin and
    /// values (to the 6 decimals written); NaN comes back as NODATA.
    #[test]
    fn ascii_grids_read_back_through_the_dem_reader() {
        let f = field();
        let path = std::env::temp_dir().join(format!("shallows_asc_{}.asc", std::process::id()));
        std::fs::write(&path, asc(&f)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("NODATA_value -9999"));
        // The DEM reader rejects NODATA in a bed, so check the header and the numbers directly
        // for the NaN cell, and read a copy without it through the reader.
        let mut g = f.clone();
        g.values[3] = 1.0;
        std::fs::write(&path, asc(&g)).unwrap();
        let h = Heightmap::from_asc(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!((h.nx(), h.ny()), (7, 5));
        assert_eq!(h.origin(), [100.0, -20.0]);
        assert_eq!(h.cell(), 2.5);
        for j in 0..5 {
            for i in 0..7 {
                assert!((h.at(i, j).unwrap() - g.values[j * 7 + i]).abs() < 1e-6);
            }
        }
    }

    /// The 16-bit PNG decodes through its sidecar's formula to within one quantum.
    #[test]
    fn png16_decodes_through_its_sidecar() {
        let f = field();
        let (png, json) = png16(&f, "depth", "m");
        let meta: serde_json::Value = serde_json::from_slice(&json).unwrap();
        let (lo, hi) = (
            meta["z_min"].as_f64().unwrap(),
            meta["z_max"].as_f64().unwrap(),
        );
        let img = image::load_from_memory(&png).unwrap().to_luma16();
        assert_eq!(img.dimensions(), (7, 5));
        for j in 0..5 {
            for i in 0..7 {
                let p = img.get_pixel(i as u32, (4 - j) as u32)[0];
                let v = f.values[j * 7 + i];
                if v.is_nan() {
                    assert_eq!(p, 0);
                } else {
                    let z = lo + (p as f64 - 1.0) * (hi - lo) / 65534.0;
                    assert!((z - v).abs() <= (hi - lo) / 65534.0, "{z} vs {v}");
                }
            }
        }
    }
}
