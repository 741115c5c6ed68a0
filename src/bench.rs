//! Throughput benchmark behind `shallows bench`: particle-steps per second on a periodic
//! lake with a swirling velocity field, so neighbour lists change every step as in a real
//! flow. Timing lives here, never in tests.

use crate::geometry::Rect;
use crate::scene::ModelSpec;
use crate::sim::Simulation;
use crate::step::correction::Corrections;
use crate::step::{Model, Smoothing, StageTimes, WallModel};
use crate::world::fluid::FluidSpec;
use crate::world::{fluid, particles::Particles, terrain::Terrain};
use serde::Serialize;
use std::time::Instant;

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Particles.
    pub particles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Smoothing mode.
    pub smoothing: String,
    /// Corrections.
    pub corrections: Corrections,
    /// Steps timed.
    pub steps: u64,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Seconds per step.
    pub seconds_per_step: f64,
    /// Time per stage over the timed steps (s).
    pub stages: StageTimes,
}

/// Builds a periodic lake of about `n` particles (Δx = 0.05 m, depth 1 m).
pub fn lake(n: usize, smoothing: Smoothing, corrections: Corrections) -> Simulation {
    let dx = 0.05;
    let side = (n as f64).sqrt() * dx;
    let mut p = Particles::default();
    let body = FluidSpec {
        rectangle: Some(Rect {
            min: [0.0, 0.0],
            max: [side, side],
        }),
        polygon: None,
        depth: Some(1.0),
        level: None,
        velocity: [0.0, 0.0],
        rest: None,
        hump: None,
    };
    fluid::fill(&body, dx, 2, &Terrain::Flat(0.0), &mut p);
    let k = 2.0 * std::f64::consts::PI / side;
    for i in 0..p.len() {
        p.u[i] = 0.3 * (k * p.y[i]).sin();
        p.v[i] = 0.3 * (k * p.x[i]).cos();
    }
    // The scene defaults, so the benchmark measures what a scene would run.
    let model = ModelSpec {
        dx,
        smoothing,
        corrections,
        periodic_x: Some([0.0, side]),
        periodic_y: Some([0.0, side]),
        ..ModelSpec::default()
    }
    .model();
    Simulation::new(Terrain::Flat(0.0), p, model).expect("benchmark lake is valid")
}

/// Times `steps` steps of a lake of about `n` particles on `threads` threads.
pub fn throughput(
    n: usize,
    threads: usize,
    steps: u64,
    smoothing: Smoothing,
    corrections: Corrections,
) -> Throughput {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut sim = lake(n, smoothing, corrections);
        // Warm-up: buffers reach their size, caches fill.
        for _ in 0..2 {
            sim.step(f64::INFINITY).expect("benchmark step");
        }
        let before = sim.stage_times().clone();
        let t0 = Instant::now();
        for _ in 0..steps {
            sim.step(f64::INFINITY).expect("benchmark step");
        }
        let secs = t0.elapsed().as_secs_f64();
        let stages = sim.stage_times().since(&before);
        let particles = sim.particles().len();
        Throughput {
            particles,
            threads,
            smoothing: match smoothing {
                Smoothing::Fixed => "fixed".into(),
                Smoothing::Adaptive { max_ratio } => format!("adaptive(max_ratio={max_ratio})"),
            },
            corrections,
            steps,
            particle_steps_per_second: particles as f64 * steps as f64 / secs,
            seconds_per_step: secs / steps as f64,
            stages,
        }
    })
}

/// The cost of wall handling, for the same particles: step times of a round lake with and
/// without a circular wall.
#[derive(Debug, Clone)]
pub struct WallOverhead {
    /// Step time without walls (s).
    pub without: f64,
    /// Step time inside the circle as given, for each wall model (s).
    pub raw: Vec<(WallModel, f64)>,
    /// Segments left after the simplification every scene applies
    /// ([`crate::setup::WALL_DETAIL`] × Δx).
    pub scene_segments: usize,
    /// Step time inside the simplified circle, for each wall model (s).
    pub scene: Vec<(WallModel, f64)>,
}

/// Step times of a round lake of about `n` particles without walls, and inside a circular
/// wall of `segments` segments with each wall model, both as given to [`Walls::new`] and as a
/// scene would run it (simplified to [`crate::setup::WALL_DETAIL`] × Δx).
///
/// [`Walls::new`]: crate::world::walls::Walls::new
pub fn wall_overhead(n: usize, segments: usize, threads: usize, steps: u64) -> WallOverhead {
    use crate::world::outline::{Interior, Wall, clean};
    use crate::world::walls::Walls;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let dx = 0.05;
        let radius = (n as f64 / std::f64::consts::PI).sqrt() * dx;
        let ring = |r: f64, k: usize| -> Vec<[f64; 2]> {
            (0..k)
                .map(|i| {
                    let a = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
                    [r * a.cos(), r * a.sin()]
                })
                .collect()
        };
        let body = FluidSpec {
            rectangle: None,
            polygon: Some(ring(radius, 720)),
            depth: Some(1.0),
            level: None,
            velocity: [0.0, 0.0],
            rest: None,
            hump: None,
        };
        let mut p = Particles::default();
        fluid::fill(&body, dx, 2, &Terrain::Flat(0.0), &mut p);
        // Fixed support: with an adaptive one the free edge of the wall-less lake grows its
        // supports, and the comparison would time different neighbourhoods.
        let model = ModelSpec {
            dx,
            smoothing: Smoothing::Fixed,
            ..ModelSpec::default()
        }
        .model();
        let time = |walls: Option<Walls>, wall_model: WallModel| {
            let model = Model {
                wall_model,
                ..model.clone()
            };
            let mut sim = Simulation::with_walls(Terrain::Flat(0.0), walls, p.clone(), model)
                .expect("valid lake");
            // Steps of 1 µs: the particles stay where they are, so both runs time the same
            // configuration (a free edge would otherwise spread and change the neighbour counts).
            sim.step(sim.time() + 1e-6).expect("step");
            let t0 = Instant::now();
            for _ in 0..steps {
                sim.step(sim.time() + 1e-6).expect("step");
            }
            t0.elapsed().as_secs_f64() / steps as f64
        };
        let wall =
            clean(&ring(radius + 0.6 * dx, segments), true, Interior::Water).expect("circle");
        let raw = vec![wall];
        let simplified = Walls::new(raw.clone()).simplified(crate::setup::WALL_DETAIL * dx);
        let scene = simplified.walls().to_vec();
        let each = |walls: &[Wall]| -> Vec<(WallModel, f64)> {
            WallModel::ALL
                .iter()
                .map(|&(_, m)| (m, time(Some(Walls::new(walls.to_vec())), m)))
                .collect()
        };
        WallOverhead {
            without: time(None, WallModel::Mirror),
            raw: each(&raw),
            scene_segments: simplified.segments(),
            scene: each(&scene),
        }
    })
}

/// One size of the flood benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct Flood {
    /// Particles.
    pub particles: usize,
    /// Particle spacing (m).
    pub dx: f64,
    /// Worker threads.
    pub threads: usize,
    /// Steps timed.
    pub steps: u64,
    /// Wall-clock seconds per step.
    pub seconds_per_step: f64,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Heap bytes per particle: the particle arrays, the neighbour grid and the step's
    /// buffers (the heightmap, which does not scale with the particles, excluded).
    pub bytes_per_particle: f64,
    /// Time per stage over the timed steps (s).
    pub stages: StageTimes,
}

/// A flood of about `n` particles over the DEM at `dem` (the shipped Olinda DEM): a 3 km ×
/// 3 km body 5 m deep released in the hills, with the scene defaults (adaptive support,
/// corrected difference form). Times `steps` steps after two warm-up steps.
pub fn flood(
    dem: &std::path::Path,
    n: usize,
    threads: usize,
    steps: u64,
) -> crate::error::Result<Flood> {
    let terrain = Terrain::Grid(crate::world::heightmap::Heightmap::from_asc(dem)?);
    let dx = 3000.0 / (n as f64).sqrt();
    let text = format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\nviscosity = 5.0\n[time]\nend = 600.0\n[[fluid]]\nrectangle = {{ min = [1500.0, 4500.0], max = [4500.0, 7500.0] }}\ndepth = 5.0\n"
    );
    let scene = crate::Scene::parse(&text, std::path::Path::new("flood benchmark"))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut sim = Simulation::from_scene_over(&scene, terrain)?;
        for _ in 0..2 {
            sim.step(f64::INFINITY)?;
        }
        let before = sim.stage_times().clone();
        let t0 = Instant::now();
        for _ in 0..steps {
            sim.step(f64::INFINITY)?;
        }
        let secs = t0.elapsed().as_secs_f64();
        let particles = sim.particles().len();
        Ok(Flood {
            particles,
            dx,
            threads,
            steps,
            seconds_per_step: secs / steps as f64,
            particle_steps_per_second: particles as f64 * steps as f64 / secs,
            bytes_per_particle: sim.memory().per_particle_parts() as f64 / particles as f64,
            stages: sim.stage_times().since(&before),
        })
    })
}

/// A scene stepped for timing ([`scene`]).
#[derive(Debug, Clone, Serialize)]
pub struct SceneRun {
    /// The scene file.
    pub scene: String,
    /// Particles after the timed steps.
    pub particles: usize,
    /// Wall segments, as the scene simplified them.
    pub wall_segments: usize,
    /// Worker threads.
    pub threads: usize,
    /// Seconds to read the scene and generate its water (the F1 solves included).
    pub setup_seconds: f64,
    /// Steps timed.
    pub steps: u64,
    /// Wall-clock seconds per step.
    pub seconds_per_step: f64,
    /// Particle-steps per second (the mean particle count over the timed steps).
    pub particle_steps_per_second: f64,
    /// Simulated seconds per step: the stable step the scene's flow allows.
    pub mean_dt: f64,
    /// Heap bytes per particle ([`Flood::bytes_per_particle`]).
    pub bytes_per_particle: f64,
    /// Heap bytes of the walls' lists and near masks, which do not scale with the particles.
    pub wall_bytes: usize,
    /// Time per stage over the timed steps (s).
    pub stages: StageTimes,
}

/// Times `steps` steps of the scene at `path` on `threads` threads, after two untimed
/// steps from its start; the set-up is timed apart. For the cost of a user's own scene, and
/// for the comparisons the README makes (the same sea with and without its coasts).
pub fn scene(path: &std::path::Path, threads: usize, steps: u64) -> crate::error::Result<SceneRun> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let t0 = Instant::now();
        let scene = crate::Scene::load(path)?;
        let mut sim = Simulation::from_scene(&scene)?;
        let setup_seconds = t0.elapsed().as_secs_f64();
        for _ in 0..2 {
            sim.step(f64::INFINITY)?;
        }
        let before = sim.stage_times().clone();
        let (time0, t1) = (sim.time(), Instant::now());
        let mut particle_steps = 0;
        for _ in 0..steps {
            particle_steps += sim.particles().len();
            sim.step(f64::INFINITY)?;
        }
        let secs = t1.elapsed().as_secs_f64();
        let particles = sim.particles().len();
        Ok(SceneRun {
            scene: path.display().to_string(),
            particles,
            wall_segments: sim.walls().map_or(0, |w| w.segments()),
            threads,
            setup_seconds,
            steps,
            seconds_per_step: secs / steps as f64,
            particle_steps_per_second: particle_steps as f64 / secs,
            mean_dt: (sim.time() - time0) / steps as f64,
            bytes_per_particle: sim.memory().per_particle_parts() as f64 / particles.max(1) as f64,
            wall_bytes: sim.memory().walls,
            stages: sim.stage_times().since(&before),
        })
    })
}

/// The exponent b of cost ∝ n^b: the least-squares slope of log(seconds per step) against
/// log(particles).
pub fn cost_exponent(runs: &[Flood]) -> f64 {
    let pts: Vec<(f64, f64)> = runs
        .iter()
        .map(|r| ((r.particles as f64).ln(), r.seconds_per_step.ln()))
        .collect();
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / m, sy / m);
    let cov: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let var: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    cov / var
}

/// Peak resident memory of this process so far (bytes), from getrusage.
pub fn peak_rss() -> usize {
    #[cfg(unix)]
    // SAFETY: getrusage writes only into the zeroed struct we pass, for this process.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut u) == 0 {
            return u.ru_maxrss as usize * 1024;
        }
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cost_exponent_of_a_power_law_is_its_power() {
        let run = |n: usize, t: f64| Flood {
            particles: n,
            dx: 1.0,
            threads: 1,
            steps: 1,
            seconds_per_step: t,
            particle_steps_per_second: 0.0,
            bytes_per_particle: 0.0,
            stages: StageTimes::default(),
        };
        let runs: Vec<Flood> = [1e4, 1e5, 1e6]
            .iter()
            .map(|&n| run(n as usize, 3e-7 * f64::powf(n, 1.05)))
            .collect();
        assert!((cost_exponent(&runs) - 1.05).abs() < 1e-9);
    }
}
