//! The behaviour tests of the whole solver, in one test binary: each module is one concern
//! (the file names say which), and one binary links the crate once and lets the harness run
//! the modules' tests side by side (eighteen binaries took a minute more of CI to build and
//! left a core idle while the single-test ones ran).
//!
//! Run one module with `cargo test --test behaviour MODULE::`, e.g.
//! `cargo test --release --test behaviour ritter:: -- --nocapture`.

mod common;

mod bad_input;
mod balanced;
mod bores;
mod checkpoint;
mod cli;
mod conservation;
mod dem_import;
mod determinism;
mod extremes;
mod flat_water;
mod gis;
mod lake_at_rest;
mod openings;
mod refinement;
mod repair;
mod ritter;
mod validate;
mod walls;
