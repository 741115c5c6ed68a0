//! Bed friction: Manning's law, a = −g n² |u| u / h^{4/3} (n in s/m^{1/3}), the standard
//! closure of depth-averaged flood models (e.g. Chow, *Open-channel hydraulics*, 1959; its
//! steady state on a slope S is Manning's formula u = h^{2/3} S^{1/2} / n for a wide channel).
//!
//! Integrated implicitly, as a factor on the velocity: u ← u / (1 + dt g n² |u| / h^{4/3}).
//! The explicit form would need dt < h^{4/3} / (g n² |u|), which a thin film makes
//! arbitrarily small; the implicit one is stable at any step, only slows a particle (never
//! reverses it), and takes a film's velocity to 0 as h → 0, as friction should.

use crate::world::heightmap::Heightmap;
use crate::world::particles::Particles;
use rayon::prelude::*;
use std::path::PathBuf;

/// `[model] manning`: one roughness, or a raster of them.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ManningSpec {
    /// n everywhere (s/m^{1/3}); 0.03 is a natural channel, 0.1 a floodplain with brush.
    Uniform(f64),
    /// n per cell from an ESRI ASCII grid, relative to the scene file.
    Raster {
        /// The raster file.
        file: PathBuf,
    },
}

/// Manning's roughness n (s/m^{1/3}) over the domain.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Friction {
    /// No bed friction.
    #[default]
    None,
    /// One n everywhere.
    Manning(f64),
    /// n from a raster, bilinear between cell centres, in the simulation's coordinates.
    ManningRaster(Heightmap),
}

impl Friction {
    /// True when there is friction to apply.
    pub fn is_on(&self) -> bool {
        !matches!(self, Friction::None)
    }

    /// n at (x, y), s/m^{1/3}.
    pub fn manning_at(&self, x: f64, y: f64) -> f64 {
        match self {
            Friction::None => 0.0,
            Friction::Manning(n) => *n,
            Friction::ManningRaster(hm) => hm.elevation(x, y).max(0.0),
        }
    }
}

/// Applies Manning friction over `dt` (s) to every particle's velocity, implicitly.
pub fn apply(p: &mut Particles, friction: &Friction, g: f64, dt: f64) {
    if !friction.is_on() {
        return;
    }
    let (x, y, h) = (&p.x, &p.y, &p.h);
    p.u.par_iter_mut()
        .zip(p.v.par_iter_mut())
        .enumerate()
        .for_each(|(i, (u, v))| {
            let n = friction.manning_at(x[i], y[i]);
            let speed = u.hypot(*v);
            if n > 0.0 && speed > 0.0 {
                let factor = 1.0 + dt * g * n * n * speed / h[i].max(1e-12).powf(4.0 / 3.0);
                *u /= factor;
                *v /= factor;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A particle sliding on a flat bed under friction only: du/dt = −g n² u²/h^{4/3} has
    /// u(t) = u₀ / (1 + g n² u₀ t / h^{4/3}). The implicit factor adds exactly dt g n²/h^{4/3}
    /// to 1/u each step, so it reproduces that solution at any step size, to rounding.
    #[test]
    fn a_sliding_sheet_decays_exactly_as_the_analytic_solution() {
        let (g, n, h, u0, t) = (9.81, 0.03, 0.5, 2.0, 50.0);
        let exact = u0 / (1.0 + g * n * n * u0 * t / f64::powf(h, 4.0 / 3.0));
        for steps in [1, 7, 1000] {
            let mut p = Particles::default();
            p.push([0.0, 0.0], [u0 * 0.6, u0 * 0.8], 1.0, h);
            let dt = t / steps as f64;
            for _ in 0..steps {
                apply(&mut p, &Friction::Manning(n), g, dt);
            }
            assert!(
                (p.v[0] / p.u[0] - 0.8 / 0.6).abs() < 1e-12,
                "direction kept"
            );
            let e = (p.u[0].hypot(p.v[0]) - exact).abs() / exact;
            assert!(e < 1e-12, "{steps} steps: relative error {e:.2e}");
        }
    }

    #[test]
    fn a_raster_gives_n_per_place_and_never_negative() {
        let hm = Heightmap::new(2, 1, [0.0, 0.0], 1.0, vec![0.02, -0.01]);
        let f = Friction::ManningRaster(hm);
        assert!((f.manning_at(0.5, 0.5) - 0.02).abs() < 1e-15);
        assert_eq!(f.manning_at(1.5, 0.5), 0.0);
        assert_eq!(Friction::None.manning_at(0.0, 0.0), 0.0);
    }
}
