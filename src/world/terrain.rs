//! TEMPORARY stub, replaced by the real module.
use serde::{Deserialize, Serialize};
use std::path::Path;
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerrainSpec {
    Flat { #[serde(default)] elevation: f64 },
    Plane { #[serde(default)] z0: f64, slope: [f64; 2] },
}
impl TerrainSpec {
    pub fn build(&self, _base_dir: &Path) -> crate::Result<Terrain> {
        Ok(match *self { TerrainSpec::Flat { elevation } => Terrain::Flat(elevation), TerrainSpec::Plane { z0, slope } => Terrain::Plane { z0, slope } })
    }
}
#[derive(Debug)]
pub enum Terrain { Flat(f64), Plane { z0: f64, slope: [f64; 2] } }
impl Terrain {
    pub fn elevation(&self, x: f64, y: f64) -> f64 { match *self { Terrain::Flat(z) => z, Terrain::Plane { z0, slope } => z0 + slope[0] * x + slope[1] * y } }
    pub fn gradient(&self, _x: f64, _y: f64) -> [f64; 2] { match *self { Terrain::Flat(_) => [0.0; 2], Terrain::Plane { slope, .. } => slope } }
    pub fn is_flat(&self) -> bool { matches!(self, Terrain::Flat(_)) }
    pub fn extent(&self) -> Option<[f64; 4]> { None }
}
