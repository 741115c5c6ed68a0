//! Running a scene from start to end and writing its outputs: the job behind
//! `shallows run`.

use crate::error::{Error, Result};
use crate::output::checkpoint::{self, Checkpoint};
use crate::output::render::{TopDown, render_top_down};
use crate::output::surface::{self, Surface};
use crate::output::{fields, oblique, particles_csv, write_atomic};
use crate::scene::Scene;
use crate::sim::{DtStats, Simulation};
use crate::step::{StageTimes, Terms};
use crate::world::particles::Particles;
use crate::world::walls::Walls;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `summary.json` records about a run.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// The scene file, absolute, so that `shallows render` can find it again.
    pub scene_file: String,
    /// `"completed"`, or `"failed: <reason>"` when the run was stopped early.
    pub status: String,
    /// Number of particles.
    pub particles: usize,
    /// Time steps taken.
    pub steps: u64,
    /// Simulated time reached (s).
    pub time: f64,
    /// Step sizes (s); absent if no step was taken.
    pub dt: Option<DtStats>,
    /// Wall-clock time of the whole run (s).
    pub wall_time: f64,
    /// Particles × steps / wall time spent stepping (outputs excluded).
    pub particle_steps_per_second: f64,
    /// Total volume at the start and at the end (m³), and their relative difference.
    pub volume_start: f64,
    /// Total volume at the end (m³).
    pub volume_end: f64,
    /// Volume that entered through inlets and sources (m³).
    pub volume_in: f64,
    /// Volume that left through outlets (m³).
    pub volume_out: f64,
    /// Volume of the particles that left the DEM's extent and were removed (m³).
    pub volume_off_terrain: f64,
    /// Particles that left through outlets, and that left the DEM's extent.
    pub particles_removed: [u64; 2],
    /// |V_end − (V_start + V_in − V_out − V_off)| / (V_start + V_in): volume is conserved
    /// to rounding, so anything above ~1e-12 is a bug.
    pub volume_relative_error: f64,
    /// The model terms this scene evaluates.
    pub terms: Terms,
    /// Time per stage (s).
    pub stage_times: StageTimes,
    /// Particle-evaluations whose gradient-correction matrix M was singular and used the
    /// uncorrected kernel instead.
    pub singular_fallbacks: u64,
    /// Wall segments in the scene.
    pub wall_segments: usize,
    /// What was repaired where the scene's wall loops touched, overlapped or crossed; absent
    /// when the walls were valid as written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_repair: Option<crate::world::region::Repair>,
    /// Particle-steps in which non-penetration moved a particle back from a wall.
    pub wall_corrections: u64,
    /// Largest relative height mismatch that generation to a level (F1) left; 0 if no body
    /// was filled to a level. Above 1e-4 still water does not start flat.
    pub generation_mismatch: f64,
    /// The steepest bed slope under the water at the start (rise over run); above 1 (45°)
    /// the bed is outside the shallow water model.
    pub steepest_wet_slope: f64,
    /// Steps where the scene's fixed `[time] dt` was above the stability limit and was
    /// clamped to it (0 without a fixed dt).
    pub dt_clamped_steps: u64,
    /// The pressure form, the wall model and the rest state the balanced form measures
    /// against: which bodies start at rest, and why.
    pub pressure: PressureReport,
    /// What generation to a level did (F1): its mismatch (goal 1e-10), solves, iterations,
    /// and the particles removed because their depth needed a volume ≤ 0.
    pub fill: crate::step::fill::FillReport,
    /// Per body filled to a level: the volume its particles hold against the water its
    /// region holds, ∫ (level − b)₊ dA inside the walls (m³).
    pub body_volumes: Vec<crate::sim::BodyVolume>,
    /// Energies at the start and the end (m⁵/s²: energy per unit density), see `energy.csv`.
    pub energy_start: crate::step::pressure::Energy,
    /// Energies at the end.
    pub energy_end: crate::step::pressure::Energy,
    /// The energy balance: the start, what inlets and sources brought, what outlets took,
    /// and the largest growth beyond it (a fraction of ½ Σ V g h).
    pub energy_budget: crate::sim::EnergyBudget,
    /// Splitting and merging, if the scene asks for them: the counts, the volume and
    /// momentum errors they left (round-off), and the particle count at every output time
    /// (the energy they moved is `energy_budget.refinement`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<crate::step::refine::RefineState>,
    /// Worker threads.
    pub threads: usize,
    /// Files written, relative to the output folder.
    pub files: Vec<String>,
}

/// Which pressure form and walls a run used, and where the balanced form had a rest level.
#[derive(Debug, Clone, Serialize)]
pub struct PressureReport {
    /// `"balanced"`, `"difference"` or `"non_difference"`.
    pub form: String,
    /// `"tables"`, `"mirror"` or `"penalty"`.
    pub walls: String,
    /// The scene-wide rest level (m), if it gives one.
    pub rest_level: Option<f64>,
    /// Per body: whether it starts at rest, at which level, and why.
    pub bodies: Vec<crate::world::rest::RestBody>,
    /// In words: where the form is measured against a rest level and where it is the plain
    /// variational form.
    pub note: String,
}

impl PressureReport {
    /// The report of `sim`.
    pub fn of(sim: &Simulation) -> PressureReport {
        let m = sim.model();
        let form = serde_json::to_value(m.corrections.pressure)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let walls = serde_json::to_value(m.wall_model)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let (rest_level, _) = sim.rest().describe();
        let bodies = sim.rest_bodies().to_vec();
        let at_rest: Vec<String> = bodies
            .iter()
            .filter(|b| b.at_rest)
            .map(|b| format!("{} (η₀ = {} m)", b.body, b.level.unwrap_or(f64::NAN)))
            .collect();
        let note = if !m.corrections.balanced() {
            "not the balanced form: no rest level is used".to_string()
        } else if at_rest.is_empty() && rest_level.is_none() {
            "no body starts at rest and the scene gives no rest_level: the plain variational form everywhere".to_string()
        } else {
            let mut parts = Vec::new();
            if !at_rest.is_empty() {
                parts.push(format!(
                    "balanced against the level of bodies {} over their regions",
                    at_rest.join(", ")
                ));
            }
            if let Some(l) = rest_level {
                parts.push(format!("against the scene's rest_level {l} m elsewhere"));
            } else {
                parts.push("the plain variational form elsewhere".into());
            }
            parts.join("; ")
        };
        PressureReport {
            form,
            walls,
            rest_level,
            bodies,
            note,
        }
    }
}

/// Receives progress as the run advances (simulated time, end time).
pub trait Progress {
    /// Called after every step.
    fn update(&mut self, time: f64, end: f64);

    /// Called as building the world (generation to a level) advances, with the fraction
    /// done; it does nothing unless a progress display wants it.
    fn setup(&mut self, _fraction: f64) {}
}

impl Progress for () {
    fn update(&mut self, _: f64, _: f64) {}
}

/// How a run saves itself as it goes.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Write `checkpoint.bin` after every this many frames (none if `None` or 0).
    pub checkpoint_every: Option<u32>,
}

/// Runs `scene` to its end time and writes frames and `summary.json` into `out`.
/// If the simulation fails part way, the frames written so far stay, `summary.json` says why
/// it stopped, and the error is returned. The folder is created only once the scene has been
/// built: a scene refused for bad input (a missing DEM, a crossing wall) leaves no folder.
pub fn run(scene: &Scene, out: &Path, progress: &mut dyn Progress) -> Result<Summary> {
    run_with(scene, out, RunOptions::default(), progress)
}

/// [`run`], saving a checkpoint every `opts.checkpoint_every` frames.
pub fn run_with(
    scene: &Scene,
    out: &Path,
    opts: RunOptions,
    progress: &mut dyn Progress,
) -> Result<Summary> {
    let wall = Instant::now();
    let sim = Simulation::from_scene_with(scene, &mut |f| progress.setup(f))?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let job = Job {
        render: render_frame(scene, &sim),
        steepest_wet_slope: sim.steepest_wet_slope(),
        sim,
        next_frame: 0,
        files: Vec::new(),
        wall_before: 0.0,
        scene_digest: scene_digest(scene),
    };
    drive(scene, out, opts, job, wall, progress)
}

/// Continues the run whose output folder is `dir` from its `checkpoint.bin`, with the
/// checkpoint interval it was started with unless `opts` gives one. The result is bitwise
/// the uninterrupted run's. Refuses a scene file changed since the checkpoint was written, and
/// a scene whose unset keys this version fills with other defaults than the writer did.
pub fn resume(dir: &Path, opts: RunOptions, progress: &mut dyn Progress) -> Result<Summary> {
    let wall = Instant::now();
    let path = dir.join(checkpoint::FILE_NAME);
    let ck = checkpoint::read(&path)?;
    let scene = Scene::load(&ck.scene_file)?;
    let digest = scene_digest(&scene);
    if digest != ck.scene_digest {
        return Err(Error::input(
            &ck.scene_file,
            "",
            format!(
                "the scene or a file it reads (DEM, walls, Manning raster) changed since {} was written, or this version of shallows fills the scene's unset keys with other defaults (the digest is of the scene as parsed, defaults included), so the saved state belongs to another world",
                path.display()
            ),
            "restore the scene file as it was, or run the scene from the start (with the shallows that wrote the checkpoint, to finish that run)",
        ));
    }
    remove_partial_files(dir)?;
    let opts = RunOptions {
        checkpoint_every: opts.checkpoint_every.or(Some(ck.every)),
    };
    let job = Job {
        sim: Simulation::resume(&scene, ck.state)?,
        next_frame: ck.next_frame,
        files: ck.files,
        wall_before: ck.wall_time,
        render: ck.render,
        steepest_wet_slope: ck.steepest_wet_slope,
        scene_digest: digest,
    };
    drive(&scene, dir, opts, job, wall, progress)
}

/// A run between frames: what [`drive`] needs to go on, fresh or from a checkpoint.
struct Job {
    sim: Simulation,
    next_frame: u32,
    files: Vec<String>,
    /// Wall-clock time spent before this process took the run up (s).
    wall_before: f64,
    render: ([f64; 4], f64),
    steepest_wet_slope: f64,
    scene_digest: u64,
}

/// The digest of the scene a checkpoint records: of its parsed content (comments and layout
/// may change; a value may not), so scenes built in code have one too, and of the files it
/// reads (the DEM, wall files, a Manning raster), so a resume refuses a changed world.
fn scene_digest(scene: &Scene) -> u64 {
    use crate::step::friction::ManningSpec;
    use crate::world::terrain::TerrainSpec;
    let mut bytes = serde_json::to_vec(scene).expect("a scene serialises");
    let mut files: Vec<&Path> = Vec::new();
    if let TerrainSpec::Heightmap { file, .. } = &scene.terrain {
        files.push(file);
    }
    files.extend(scene.wall.iter().filter_map(|w| w.file.as_deref()));
    if let Some(ManningSpec::Raster { file }) = &scene.model.manning {
        files.push(file);
    }
    for f in files {
        let path = if f.is_absolute() {
            f.to_path_buf()
        } else {
            scene.base_dir.join(f)
        };
        // A file that cannot be read fails the run elsewhere with a clear error.
        if let Ok(content) = std::fs::read(&path) {
            bytes.extend_from_slice(&checkpoint::digest(&content).to_le_bytes());
        }
    }
    checkpoint::digest(&bytes)
}

/// Deletes the temporary files (`*.part`) a killed run can leave: every output is written to
/// one first and renamed, so they are never whole outputs.
fn remove_partial_files(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_some_and(|e| e == "part") {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

/// Steps `job` frame by frame to the scene's end, writing outputs and checkpoints; writes
/// `summary.json` at the end, whether the run completed or stopped.
fn drive(
    scene: &Scene,
    out: &Path,
    opts: RunOptions,
    job: Job,
    wall: Instant,
    progress: &mut dyn Progress,
) -> Result<Summary> {
    let Job {
        mut sim,
        next_frame,
        mut files,
        wall_before,
        render: (region, depth_scale),
        steepest_wet_slope,
        scene_digest,
    } = job;
    let frames = scene.time.frames;
    let every = opts.checkpoint_every.filter(|&n| n > 0);
    let mut status = "completed".to_string();
    let mut failure = None;
    for k in next_frame..=frames {
        let t = scene.time.end * k as f64 / frames as f64;
        while sim.time() < t {
            if let Err(e) = sim.step(t) {
                status = format!("failed: {e}");
                failure = Some(e);
                break;
            }
            progress.update(sim.time(), scene.time.end);
        }
        if failure.is_some() {
            break;
        }
        sim.log_count();
        let t0 = Instant::now();
        let written = write_frame(scene, &sim, out, k, region, depth_scale).and_then(|mut f| {
            f.extend(write_energy_row(out, k, &sim)?);
            Ok(f)
        });
        match written {
            Ok(mut f) => files.append(&mut f),
            Err(e) => {
                status = format!("failed: {e}");
                failure = Some(e);
                break;
            }
        }
        if let Some(n) = every
            && k < frames
            && (k + 1) % n == 0
        {
            let ck = Checkpoint {
                scene_file: absolute(&scene.path),
                scene_digest,
                next_frame: k + 1,
                every: n,
                files: files.clone(),
                wall_time: wall_before + wall.elapsed().as_secs_f64(),
                render: (region, depth_scale),
                steepest_wet_slope,
                state: sim.snapshot(),
            };
            checkpoint::write(&out.join(checkpoint::FILE_NAME), &ck)?;
        }
        sim.add_output_time(t0.elapsed().as_secs_f64());
    }
    if failure.is_none() {
        // A finished run needs no checkpoint; a stopped one keeps its last.
        let ck = out.join(checkpoint::FILE_NAME);
        if ck.exists() {
            std::fs::remove_file(&ck).map_err(|e| Error::io(&ck, e))?;
        }
    }
    if scene.output.gif && scene.output.png && files.iter().any(|f| f.starts_with("frame_")) {
        let t0 = Instant::now();
        animation(out, &files)?;
        files.push("animation.gif".into());
        sim.add_output_time(t0.elapsed().as_secs_f64());
    }
    let times = sim.stage_times().clone();
    let stepping = times.neighbours + times.height + times.forces + times.integrate;
    let volume_end = sim.particles().total_volume();
    let n = sim.particles().len();
    let summary = Summary {
        scene: scene.name.clone(),
        scene_file: absolute(&scene.path).display().to_string(),
        status,
        particles: n,
        steps: sim.steps(),
        time: sim.time(),
        dt: sim.dt_stats(),
        wall_time: wall_before + wall.elapsed().as_secs_f64(),
        particle_steps_per_second: if stepping > 0.0 {
            n as f64 * sim.steps() as f64 / stepping
        } else {
            0.0
        },
        volume_start: sim.volume_start(),
        volume_end,
        volume_in: sim.openings().volume_in,
        volume_out: sim.openings().volume_out,
        volume_off_terrain: sim.openings().volume_off_terrain,
        particles_removed: [
            sim.openings().particles_out,
            sim.openings().particles_off_terrain,
        ],
        volume_relative_error: {
            let supplied = sim.volume_start() + sim.openings().volume_in;
            if supplied > 0.0 {
                ((volume_end - sim.volume_expected()) / supplied).abs()
            } else {
                0.0
            }
        },
        terms: sim.terms().clone(),
        stage_times: times,
        singular_fallbacks: sim.singular_fallbacks(),
        wall_segments: sim.walls().map_or(0, |w| w.segments()),
        wall_repair: sim.walls().and_then(|w| w.repair()).cloned(),
        wall_corrections: sim.wall_corrections(),
        generation_mismatch: sim.generation_mismatch(),
        steepest_wet_slope,
        dt_clamped_steps: sim.clamped_steps(),
        pressure: PressureReport::of(&sim),
        fill: *sim.fill_report(),
        body_volumes: sim.body_volumes().to_vec(),
        energy_start: sim.energy_budget().initial,
        energy_end: sim.energy(),
        energy_budget: *sim.energy_budget(),
        refinement: sim.refinement().cloned(),
        threads: rayon::current_num_threads(),
        files,
    };
    let json = serde_json::to_vec_pretty(&summary).expect("summary serialises");
    write_atomic(&out.join("summary.json"), &json)?;
    match failure {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}

/// The header of `energy.csv`.
const ENERGY_HEADER: &str =
    "frame,t,kinetic,potential,internal,total,inflow,outflow,allowed,growth";

/// Writes frame `k`'s energies into `energy.csv`: the rows of earlier frames kept, any of this
/// frame and later (left by a killed run that is being resumed) replaced. Returns the file's
/// name the first time it is written.
fn write_energy_row(out: &Path, k: u32, sim: &Simulation) -> Result<Vec<String>> {
    let path = out.join("energy.csv");
    let mut text = String::from(ENERGY_HEADER);
    text.push('\n');
    if let Ok(old) = std::fs::read_to_string(&path) {
        for line in old.lines().skip(1) {
            match line.split(',').next().and_then(|f| f.parse::<u32>().ok()) {
                Some(f) if f < k => {
                    text.push_str(line);
                    text.push('\n');
                }
                _ => {}
            }
        }
    }
    let e = sim.energy();
    let b = sim.energy_budget();
    let growth = (e.total() - b.allowed()) / b.scale.max(f64::MIN_POSITIVE);
    text.push_str(&format!(
        "{k},{},{},{},{},{},{},{},{},{}\n",
        sim.time(),
        e.kinetic,
        e.potential,
        e.internal,
        e.total(),
        b.inflow,
        b.outflow,
        b.allowed(),
        growth
    ));
    write_atomic(&path, text.as_bytes())?;
    Ok(if k == 0 {
        vec!["energy.csv".into()]
    } else {
        Vec::new()
    })
}

fn absolute(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Writes frame `k`'s PNG and CSV; returns their names.
fn write_frame(
    scene: &Scene,
    sim: &Simulation,
    out: &Path,
    k: u32,
    region: [f64; 4],
    depth_scale: f64,
) -> Result<Vec<String>> {
    let mut files = Vec::new();
    if scene.output.csv {
        let name = format!("particles_{k:04}.csv");
        write_atomic(&out.join(&name), &particles_csv(sim)?)?;
        files.push(name);
    }
    if scene.output.png && sim.model().kernel.dim() == 2 {
        let name = format!("frame_{k:04}.png");
        let cells = (scene.output.image_size as usize / 2).clamp(64, 1024);
        let Surface { bed, depth, .. } = surface::reconstruct(sim, region, cells);
        let points: Vec<[f64; 2]> = if scene.output.particles {
            let p = sim.particles();
            (0..p.len()).map(|i| [p.x[i], p.y[i]]).collect()
        } else {
            Vec::new()
        };
        let walls: Vec<(&[[f64; 2]], bool)> = sim
            .walls()
            .map(|w| {
                w.walls()
                    .iter()
                    .map(|w| (&w.points[..], w.closed))
                    .collect()
            })
            .unwrap_or_default();
        let img = render_top_down(
            &TopDown {
                bed: &bed,
                depth: &depth,
                time: sim.time(),
                depth_scale,
                dry_depth: 1e-3 * depth_scale,
                title: &scene.name,
                points: &points,
                walls: &walls,
            },
            scene.output.image_size,
        );
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| Error::io(out.join(&name), std::io::Error::other(e)))?;
        write_atomic(&out.join(&name), &png)?;
        files.push(name);
    }
    let two_d = sim.model().kernel.dim() == 2;
    if two_d && (scene.output.fields || scene.output.mesh || scene.output.oblique) {
        let cells = (scene.output.image_size as usize / 2).clamp(64, 1024);
        let mut s = surface::reconstruct(sim, region, cells);
        // Field files are georeferenced in scene coordinates.
        let o = sim.origin();
        for f in [&mut s.bed, &mut s.depth, &mut s.eta] {
            f.origin = [f.origin[0] + o[0], f.origin[1] + o[1]];
        }
        if scene.output.oblique {
            let view = oblique::default_view(&s.bed, scene.output.image_size, depth_scale);
            let img = oblique::render(&s, &view);
            let mut png = Vec::new();
            let name = format!("oblique_{k:04}.png");
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|e| Error::io(out.join(&name), std::io::Error::other(e)))?;
            write_atomic(&out.join(&name), &png)?;
            files.push(name);
        }
        if scene.output.fields {
            for (field, what) in [(&s.depth, "depth"), (&s.eta, "surface")] {
                let name = format!("{what}_{k:04}.asc");
                write_atomic(&out.join(&name), &fields::asc(field))?;
                files.push(name);
                let (png, json) = fields::png16(field, what, "m");
                let name = format!("{what}_{k:04}.png");
                write_atomic(&out.join(&name), &png)?;
                files.push(name);
                let name = format!("{what}_{k:04}.json");
                write_atomic(&out.join(&name), &json)?;
                files.push(name);
            }
        }
        if scene.output.mesh {
            let name = format!("surface_{k:04}.obj");
            write_atomic(&out.join(&name), &fields::obj(&s))?;
            files.push(name);
        }
    }
    if scene.output.vtk {
        let name = format!("particles_{k:04}.vtk");
        write_atomic(&out.join(&name), &fields::vtk(sim))?;
        files.push(name);
    }
    Ok(files)
}

/// An animated GIF of the frames named `frame_*.png` among `files`, 4 frames a second.
fn animation(out: &Path, files: &[String]) -> Result<()> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        enc.set_repeat(Repeat::Infinite)
            .map_err(|e| Error::io(out.join("animation.gif"), std::io::Error::other(e)))?;
        for name in files
            .iter()
            .filter(|f| f.starts_with("frame_") && f.ends_with(".png"))
        {
            let img = image::open(out.join(name))
                .map_err(|e| Error::io(out.join(name), std::io::Error::other(e)))?
                .to_rgba8();
            let frame =
                image::Frame::from_parts(img, 0, 0, image::Delay::from_numer_denom_ms(250, 1));
            enc.encode_frame(frame)
                .map_err(|e| Error::io(out.join("animation.gif"), std::io::Error::other(e)))?;
        }
    }
    write_atomic(&out.join("animation.gif"), &bytes)
}

/// The region every frame of a run shows and the depth at the top of its colour bar (the
/// scene's, else the initial maximum depth), both fixed at t = 0 so the frames compare.
fn render_frame(scene: &Scene, sim: &Simulation) -> ([f64; 4], f64) {
    let depth_scale = scene
        .output
        .depth_scale
        .unwrap_or_else(|| sim.particles().h.iter().cloned().fold(0.0, f64::max));
    (render_region(scene, sim), depth_scale)
}

/// The scene's render region, else the terrain's extent, else the bounding box of the walls
/// and the fluid grown by 5 % on every side, else the fluid's bounding box grown by half its
/// size on every side.
fn render_region(scene: &Scene, sim: &Simulation) -> [f64; 4] {
    if let Some(r) = scene.output.region {
        let o = sim.origin();
        return [r[0] - o[0], r[1] - o[1], r[2] - o[0], r[3] - o[1]];
    }
    if let Some(e) = sim.terrain().extent() {
        return e;
    }
    if let Some(w) = sim.walls() {
        let p = sim.particles();
        let pts = w
            .walls()
            .iter()
            .flat_map(|w| w.points.iter().copied())
            .chain((0..p.len()).map(|i| [p.x[i], p.y[i]]));
        let b = crate::geometry::bounds(pts);
        let g = 0.05 * (b[2] - b[0]).max(b[3] - b[1]);
        return [b[0] - g, b[1] - g, b[2] + g, b[3] + g];
    }
    let p = sim.particles();
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for i in 0..p.len() {
        b = [
            b[0].min(p.x[i]),
            b[1].min(p.y[i]),
            b[2].max(p.x[i]),
            b[3].max(p.y[i]),
        ];
    }
    if !b[0].is_finite() {
        return [0.0, 0.0, 1.0, 1.0];
    }
    let (gx, gy) = (0.5 * (b[2] - b[0]).max(1e-3), 0.5 * (b[3] - b[1]).max(1e-3));
    [b[0] - gx, b[1] - gy, b[2] + gx, b[3] + gy]
}

/// The default output folder for a scene file: `out/<scene file stem>`.
pub fn default_out_dir(scene_path: &Path) -> PathBuf {
    let stem = scene_path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("run");
    PathBuf::from("out").join(stem)
}

/// Re-renders a finished run in `dir` from its particle CSVs, without simulating: reads the
/// scene named in `dir/summary.json`, rebuilds each frame's particles from
/// `particles_NNNN.csv` (heights and supports are recomputed from positions and volumes, so
/// they match the run's), and writes the frames the scene's `[output]` asks for, and the GIF.
/// Returns the files written.
pub fn rerender(dir: &Path) -> Result<Vec<String>> {
    let summary_path = dir.join("summary.json");
    if !summary_path.is_file() {
        return Err(Error::input(
            dir,
            "summary.json",
            "this folder holds no summary.json, so it is not the output of a run",
            "point `shallows render` at a folder written by `shallows run`",
        ));
    }
    let text = std::fs::read_to_string(&summary_path).map_err(|e| Error::io(&summary_path, e))?;
    let summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &summary_path,
            format!("line {}", e.line()),
            format!("not a summary.json: {e}"),
            "point `shallows render` at a folder written by `shallows run`",
        )
    })?;
    let Some(scene_file) = summary["scene_file"].as_str() else {
        return Err(Error::input(
            &summary_path,
            "scene_file",
            "the summary does not name its scene file (written by an older shallows)",
            "run the scene again with this version",
        ));
    };
    let scene = Scene::load(scene_file)?;
    let first = Simulation::from_scene(&scene)?;
    let (region, depth_scale) = render_frame(&scene, &first);
    let mut files = Vec::new();
    let frames = scene.time.frames;
    for k in 0..=frames {
        let csv = dir.join(format!("particles_{k:04}.csv"));
        if !csv.exists() {
            break;
        }
        let p = read_particles(&csv, first.origin())?;
        let walls = first.walls().map(|w| Walls::new(w.walls().to_vec()));
        let terrain = first.terrain().clone();
        let mut sim = Simulation::with_walls(terrain, walls, p, first.model().clone())?;
        sim.set_time(scene.time.end * k as f64 / frames as f64);
        sim.set_origin(first.origin());
        let mut spec = scene.clone();
        spec.output.csv = false;
        spec.output.vtk = false;
        files.append(&mut write_frame(&spec, &sim, dir, k, region, depth_scale)?);
    }
    if scene.output.gif && scene.output.png && files.iter().any(|f| f.starts_with("frame_")) {
        animation(dir, &files)?;
        files.push("animation.gif".into());
    }
    Ok(files)
}

/// Particles from a `particles_NNNN.csv` (`x,y,u,v,h,V,d`, scene coordinates), moved to the
/// simulation's `origin`.
fn read_particles(path: &Path, origin: [f64; 2]) -> Result<Particles> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut p = Particles::default();
    for (n, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| {
                Error::input(
                    path,
                    format!("line {}", n + 1),
                    format!("not a number: {e}"),
                    "the CSV must be x,y,u,v,h,V,d as `shallows run` writes it",
                )
            })?;
        if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::input(
                path,
                format!("line {}", n + 1),
                format!("expected 7 finite numbers, found {}", v.len()),
                "the CSV must be x,y,u,v,h,V,d as `shallows run` writes it (a run of an older shallows: run it again)",
            ));
        }
        p.push(
            [v[0] - origin[0], v[1] - origin[1]],
            [v[2], v[3]],
            v[5],
            v[4],
        );
        *p.depth0.last_mut().expect("just pushed") = v[6];
    }
    Ok(p)
}
