//! # shallows
//!
//! Particle-based (SPH) shallow water simulation for irregular and sparse domains, after
//! Chládek & Ďurikovič (2015), built on Lee & Han (2010) and Solenthaler et al. (2011).
//! Particles move horizontally, each carries a constant volume V, and the fluid height at a
//! particle is a kernel sum over its neighbours (E3). Equation labels (E1, E4b, …) refer to
//! `design.md`, summarised in README.md.
//!
//! Data flows one way: [`scene`] → [`world`] (terrain, particles) → [`step`] (neighbours,
//! height, forces, integrate) → [`output`] (frames, fields, reports). [`Simulation`] ties
//! them together.
//!
//! ```
//! use shallows::{Simulation, kernel::{Kernel, KernelKind}, step::Model};
//! use shallows::world::{particles::Particles, terrain::Terrain};
//!
//! // A 1 m deep, 1 m × 1 m column of water on a flat bed, spacing 0.05 m.
//! let mut p = Particles::default();
//! for j in 0..20 {
//!     for i in 0..20 {
//!         let at = [0.025 + 0.05 * i as f64, 0.025 + 0.05 * j as f64];
//!         p.push(at, [0.0, 0.0], 1.0 * 0.05 * 0.05, 1.0);
//!     }
//! }
//! let model = Model {
//!     g: 9.81,
//!     viscosity: 0.0,
//!     artificial_viscosity: 0.0,
//!     bore_viscosity: 0.0,
//!     riemann_dissipation: 0.0,
//!     shock_viscosity: 0.0,
//!     kernel: Kernel::new(KernelKind::Wendland, 1.3 * 0.05),
//!     cfl: 0.25,
//!     dx: 0.05,
//!     period: [None, None],
//!     smoothing: shallows::step::Smoothing::Fixed,
//!     corrections: shallows::step::correction::Corrections::LEE_HAN,
//!     wall_model: Default::default(),
//!     shifting: 0.0,
//!     friction: Default::default(),
//!     repulsion: 0.0,
//!     refinement: None,
//! };
//! let mut sim = Simulation::new(Terrain::Flat(0.0), p, model).unwrap();
//! sim.advance_to(0.05).unwrap();
//! assert!(sim.height_at(0.5, 0.5) < 1.0); // the column is collapsing
//! ```

pub mod analytic;
pub mod bench;
pub mod dual;
pub mod error;
pub mod geometry;
pub mod kernel;
pub mod output;
pub mod run;
pub mod scene;
pub mod setup;
pub mod sim;
pub mod step;
#[cfg(test)]
mod testing;
pub mod validate;
pub mod world;

pub use error::{Error, Result};
pub use scene::Scene;
pub use sim::Simulation;
