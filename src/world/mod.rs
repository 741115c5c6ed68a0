//! The world a step acts on: the terrain, the particles, and how a scene's fluid bodies
//! become particles.

pub mod contact;
pub mod dem;
pub mod dry_edges;
pub mod fluid;
pub mod heightmap;
pub mod openings;
pub mod outline;
pub mod particles;
pub mod region;
pub mod rest;
pub mod terrain;
pub mod terrain_walls;
pub mod walls;
