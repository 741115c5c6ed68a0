//! Outputs: frames (PNG renders and particle CSVs) and the run's `summary.json`.
//!
//! Every file is written atomically (to a temporary name, then renamed), so a run that is
//! stopped leaves only whole files behind.

pub mod bitmap;
pub mod checkpoint;
pub mod fields;
pub mod oblique;
pub mod render;
pub mod surface;

use crate::error::{Error, Result};
use crate::sim::Simulation;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.part",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The particles as CSV, `x,y,u,v,h,V,d` (m, m/s, m, m³, and the reference depth d of the
/// adaptive support, m), in particle-id order, positions in
/// scene coordinates.
pub fn particles_csv(sim: &Simulation) -> Result<Vec<u8>> {
    let p = sim.particles();
    let o = sim.origin();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_unstable_by_key(|&i| p.id[i]);
    let mut s = String::with_capacity(64 * p.len() + 32);
    s.push_str("x,y,u,v,h,V,d\n");
    use std::fmt::Write as _;
    for i in order {
        let row = [
            p.x[i] + o[0],
            p.y[i] + o[1],
            p.u[i],
            p.v[i],
            p.h[i],
            p.vol[i],
            p.depth0[i],
        ];
        if let Some(bad) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::Numerical(format!(
                "particle {} has a non-finite {} at t = {} s; the CSV is not written",
                p.id[i],
                ["x", "y", "u", "v", "h", "V", "d"][bad],
                sim.time()
            )));
        }
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            row[0], row[1], row[2], row[3], row[4], row[5], row[6]
        );
    }
    Ok(s.into_bytes())
}
