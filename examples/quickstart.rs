//! Builds a scene in code, steps it, asks for the water height at a point, and saves a PNG.
//!
//! Run with `cargo run --release --example quickstart`; writes `quickstart.png`.

use shallows::geometry::Rect;
use shallows::output::render::{TopDown, render_top_down};
use shallows::output::surface;
use shallows::scene::{ModelSpec, OutputSpec, Scene, TimeSpec};
use shallows::world::fluid::FluidSpec;
use shallows::world::terrain::TerrainSpec;
use shallows::{Result, Simulation};

fn main() -> Result<()> {
    // A square column of water, 1 m deep, collapsing onto a gently sloping dry beach.
    let scene = Scene {
        name: "quickstart".into(),
        terrain: TerrainSpec::Plane {
            z0: 0.0,
            slope: [0.02, 0.0],
        },
        model: ModelSpec {
            dx: 0.04,
            ..ModelSpec::default()
        },
        time: TimeSpec {
            end: 0.5,
            frames: 1,
            dt: None,
        },
        fluid: vec![FluidSpec {
            rectangle: Some(Rect {
                min: [-0.5, -0.5],
                max: [0.5, 0.5],
            }),
            polygon: None,
            depth: Some(1.0),
            level: None,
            velocity: [0.0, 0.0],
            rest: None,
            hump: None,
        }],
        wall: Vec::new(),
        walls: Default::default(),
        terrain_walls: None,
        inflow: Vec::new(),
        outflow: Vec::new(),
        source: Vec::new(),
        output: OutputSpec::default(),
        base_dir: ".".into(),
        path: "quickstart (in code)".into(),
    };
    let mut sim = Simulation::from_scene(&scene)?;
    println!(
        "{} particles, support {:.3} m",
        sim.particles().len(),
        sim.model().kernel.support()
    );
    for t in [0.1, 0.25, 0.5] {
        sim.advance_to(t)?;
        println!(
            "t = {t:.2} s: h(0, 0) = {:.4} m, h(1, 0) = {:.4} m after {} steps",
            sim.height_at(0.0, 0.0),
            sim.height_at(1.0, 0.0),
            sim.steps()
        );
    }
    let region = [-2.5, -2.5, 2.5, 2.5];
    let surface::Surface { bed, depth, .. } = surface::reconstruct(&sim, region, 300);
    let img = render_top_down(
        &TopDown {
            bed: &bed,
            depth: &depth,
            time: sim.time(),
            depth_scale: 1.0,
            dry_depth: 1e-3,
            title: "quickstart",
            points: &[],
            walls: &[],
        },
        600,
    );
    img.save("quickstart.png")
        .map_err(|e| shallows::Error::io("quickstart.png", std::io::Error::other(e)))?;
    println!("wrote quickstart.png");
    Ok(())
}
