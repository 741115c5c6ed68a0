//! Scenes built in code for the behaviour tests.

use shallows::analytic::{ritter_depth, ritter_front, ritter_valid_from};
use shallows::world::heightmap::Heightmap;
use shallows::world::terrain::Terrain;
use shallows::{Scene, Simulation};
use std::path::Path;

pub const G: f64 = 9.81;

/// Runs `f` on a pool of `threads` worker threads (for the tests that compare thread counts).
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// Parses a scene written inline.
pub fn scene(text: &str) -> Scene {
    Scene::parse(text, Path::new("inline.toml")).expect("test scene parses")
}

/// Ritter's dam break: a 2 m column of depth 1 m on [0, 2], dam at x = 2, dry bed.
/// `dims` = 1 for a 1D channel, 2 for a periodic strip of width `width`.
pub fn ritter(dims: u8, dx: f64, max_ratio: f64, width: f64) -> Simulation {
    Simulation::from_scene(&ritter_scene(dims, dx, max_ratio, width)).expect("builds")
}

/// The scene of [`ritter`].
pub fn ritter_scene(dims: u8, dx: f64, max_ratio: f64, width: f64) -> Scene {
    let periodic = if dims == 2 {
        format!("periodic_y = [0.0, {width}]")
    } else {
        String::new()
    };
    scene(&format!(
        r#"
[terrain]
kind = "flat"
[model]
dimensions = {dims}
dx = {dx}
smoothing = {{ kind = "adaptive", max_ratio = {max_ratio} }}
{periodic}
[time]
end = 0.4
[[fluid]]
rectangle = {{ min = [0.0, 0.0], max = [2.0, {width}] }}
depth = 1.0
"#
    ))
}

/// Mean |h − h_Ritter| / h0 over 400 points between the point where the finite column's back
/// wave has reached (left of it Ritter's infinite-reservoir solution no longer holds) and
/// the analytic front, on the line y = `y`.
pub fn ritter_error(sim: &Simulation, y: f64) -> f64 {
    let t = sim.time();
    let (x0, x1) = (
        ritter_valid_from(t, 1.0, 2.0, 2.0, G),
        ritter_front(t, 1.0, 2.0, G),
    );
    let n = 400;
    (0..n)
        .map(|k| {
            let x = x0 + (x1 - x0) * (k as f64 + 0.5) / n as f64;
            (sim.height_at(x, y) - ritter_depth(x, t, 1.0, 2.0, G)).abs()
        })
        .sum::<f64>()
        / n as f64
}

/// The front: the largest x where the SPH height on y = `y` is at least `frac` · h0,
/// scanned in steps of 1 mm; and Ritter's position of that same depth.
pub fn ritter_front_at(sim: &Simulation, y: f64, frac: f64) -> (f64, f64) {
    let t = sim.time();
    let mut x = ritter_front(t, 1.0, 2.0, G) + 0.5;
    while x > 2.0 && sim.height_at(x, y) < frac {
        x -= 1e-3;
    }
    // h = (4/9g)(c0 − ξ/2)² = frac  ⇒  ξ = 2(c0 − √(9 g frac / 4)).
    let c0 = G.sqrt();
    let xi = 2.0 * (c0 - (9.0 * G * frac / 4.0).sqrt());
    (x, 2.0 + xi * t)
}

/// A valley of two planes of slope 0.1 joined by a rounded bottom, b = 0.1 √(x² + 0.1²),
/// periodic in y, filled to η₀ = 0.15 m: the shorelines (|x| ≈ 1.5 m) lie on the planes.
/// (Without walls, a single plane cannot hold a lake.)
pub fn valley() -> (Terrain, f64, [f64; 4]) {
    let (nx, ny, cell) = (81, 25, 0.05);
    let z: Vec<f64> = (0..nx * ny)
        .map(|k| 0.1 * (-2.0 + cell * (k % nx) as f64).hypot(0.1))
        .collect();
    let hm = Heightmap::new(nx, ny, [-2.0 - 0.5 * cell, -0.1], cell, z);
    (Terrain::Grid(hm), 0.15, [-1.6, 0.0, 1.6, 1.0])
}

/// A bowl of depth 0.5 m with the relief of the shipped Jacksboro DEM (a 40 × 40 cell patch,
/// scaled to ±5 cm) on top, filled to η₀ = 0.45 m.
pub fn bumpy_bowl() -> (Terrain, f64, [f64; 4]) {
    let dem = Heightmap::from_asc(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/terrains/jacksboro/jacksboro_fault.asc"
    )))
    .expect("shipped DEM");
    let (n, cell) = (101, 0.1);
    let mut patch = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            // 40 DEM cells (3 km) over the 10 m bowl.
            let (dx, dy) = (dem.cell() * 0.4 * i as f64, dem.cell() * 0.4 * j as f64);
            let o = dem.origin();
            patch.push(dem.elevation(o[0] + 8000.0 + dx, o[1] + 12000.0 + dy));
        }
    }
    let mean = patch.iter().sum::<f64>() / patch.len() as f64;
    let amp = patch.iter().map(|z| (z - mean).abs()).fold(0.0, f64::max);
    let z: Vec<f64> = patch
        .iter()
        .enumerate()
        .map(|(k, zd)| {
            let (x, y) = (cell * (k % n) as f64, cell * (k / n) as f64);
            let r2 = (x - 5.0).powi(2) + (y - 5.0).powi(2);
            0.5 * r2 / 16.0 + 0.05 * (zd - mean) / amp
        })
        .collect();
    let hm = Heightmap::new(n, n, [-0.5 * cell, -0.5 * cell], cell, z);
    (Terrain::Grid(hm), 0.45, [0.0, 0.0, 10.0, 10.0])
}

/// How many particles stand outside the water the walls bound (on land, or through a wall).
pub fn particles_on_land(sim: &Simulation) -> usize {
    let (p, w) = (sim.particles(), sim.walls().expect("walls"));
    (0..p.len())
        .filter(|&i| !w.contains([p.x[i], p.y[i]]))
        .count()
}

/// max |u| / c₀ and max |η − η₀| / h₀ over the particles of still water at `level` (c₀ = √(g h₀), h₀ the deepest).
pub fn stillness(sim: &Simulation, level: f64, h0: f64) -> (f64, f64) {
    let p = sim.particles();
    let (mut u, mut e) = (0.0f64, 0.0f64);
    for i in 0..p.len() {
        u = u.max(p.u[i].hypot(p.v[i]));
        let eta = sim.terrain().elevation(p.x[i], p.y[i]) + p.h[i];
        e = e.max((eta - level).abs());
    }
    (u / (G * h0).sqrt(), e / h0)
}

/// A fresh, empty scratch folder for one test: `<tmp>/shallows-<name>-<pid>`.
pub fn tmp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("shallows-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
