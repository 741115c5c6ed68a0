//! Checkpoints: a run's whole state at a frame boundary, so that `shallows resume` continues
//! it after a crash or a `kill -9` exactly as the uninterrupted run would have gone on.
//!
//! The file is `checkpoint.bin` in the run's output folder, written atomically (a killed run
//! leaves the previous checkpoint whole). Layout, all little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `SHLWCKP1` |
//! | 8 | header length L (u64) |
//! | L | header, JSON (the private `Header`); floats that must survive exactly are stored as their bits |
//! | 8·n each | the particle arrays x, y, u, v, V, h, l, Ω, A, ∇·u, a_x, a_y, shift_x, shift_y (f64) |
//! | 4·n | particle ids (u32) |
//! | 8 | FNV-1a 64 checksum of everything before it |
//!
//! Floats are saved bit for bit, never through decimal text, because a resumed run must
//! reproduce the uninterrupted one to the last bit.

use crate::error::{Error, Result};
use crate::sim::{EnergyBudget, SetupReport, Snapshot};
use crate::step::StageTimes;
use crate::world::openings::OpeningsState;
use crate::world::particles::Particles;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SHLWCKP1";

/// The checkpoint's file name inside a run's output folder.
pub const FILE_NAME: &str = "checkpoint.bin";

/// A run stopped at a frame boundary: the simulation state and what the run loop needs to go
/// on (the next frame, the files written so far, the render frame fixed at t = 0).
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The scene file, absolute.
    pub scene_file: PathBuf,
    /// FNV-1a 64 digest of the scene's content, so a resume refuses a changed scene.
    pub scene_digest: u64,
    /// The frame to write next.
    pub next_frame: u32,
    /// Checkpoint interval in frames the run was started with.
    pub every: u32,
    /// Files written so far, relative to the output folder.
    pub files: Vec<String>,
    /// Wall-clock time the run had spent when it was saved (s).
    pub wall_time: f64,
    /// Region every frame shows, and the depth at the top of the colour bar (fixed at t = 0).
    pub render: ([f64; 4], f64),
    /// Steepest bed slope under the water at the start.
    pub steepest_wet_slope: f64,
    /// The simulation.
    pub state: Snapshot,
}

/// The JSON part of the file. Exact floats travel as `u64` bits.
#[derive(Serialize, Deserialize)]
struct Header {
    scene_file: String,
    scene_digest: u64,
    next_frame: u32,
    every: u32,
    files: Vec<String>,
    wall_time: u64,
    render_region: [u64; 4],
    depth_scale: u64,
    steepest_wet_slope: u64,
    particles: usize,
    shift: bool,
    time: u64,
    steps: u64,
    dt_range: [u64; 2],
    volume_start: u64,
    runaway_speed: u64,
    generation_mismatch: u64,
    clamped_steps: u64,
    openings: OpeningsBits,
    wall_corrections: u64,
    singular_fallbacks: u64,
    /// The shock viscosity's bound on the next step, as bits (absent before it existed).
    #[serde(default)]
    shock_viscosity_max: u64,
    stage_times: StageTimes,
    /// The energy balance: start, inflow, outflow, scale, largest growth, and the initial
    /// kinetic, potential, internal and repulsion energies.
    energy: [u64; 9],
    /// The speed still water must stay below, if the scene started at rest.
    still_speed: Option<u64>,
    /// What splitting and merging did (absent in a checkpoint of a run without), and the
    /// energy they moved, as bits.
    #[serde(default)]
    refine: crate::step::refine::RefineState,
    #[serde(default)]
    energy_refinement: u64,
    /// Generation's report (diagnostics, not state).
    setup: SetupReport,
}

/// [`OpeningsState`] with its floats as bits: the inlet clocks decide when the next row
/// leaves, so they must survive exactly.
#[derive(Serialize, Deserialize, Default)]
struct OpeningsBits {
    advanced: Vec<u64>,
    rows: Vec<u64>,
    owed: Vec<u64>,
    released: Vec<u64>,
    next_id: u32,
    volumes: [u64; 3],
    particles_out: u64,
    particles_off_terrain: u64,
}

impl OpeningsBits {
    fn of(s: &OpeningsState) -> Self {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect();
        OpeningsBits {
            advanced: bits(&s.advanced),
            rows: s.rows.clone(),
            owed: bits(&s.owed),
            released: s.released.clone(),
            next_id: s.next_id,
            volumes: [s.volume_in, s.volume_out, s.volume_off_terrain].map(f64::to_bits),
            particles_out: s.particles_out,
            particles_off_terrain: s.particles_off_terrain,
        }
    }

    fn state(self) -> OpeningsState {
        let floats = |v: Vec<u64>| v.into_iter().map(f64::from_bits).collect();
        let [vin, vout, voff] = self.volumes.map(f64::from_bits);
        OpeningsState {
            advanced: floats(self.advanced),
            rows: self.rows,
            owed: floats(self.owed),
            released: self.released,
            next_id: self.next_id,
            volume_in: vin,
            volume_out: vout,
            volume_off_terrain: voff,
            particles_out: self.particles_out,
            particles_off_terrain: self.particles_off_terrain,
        }
    }
}

/// FNV-1a, 64 bit: a checksum against truncated or damaged files, not a cryptographic hash.
pub fn digest(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Writes `ck` to `path` atomically.
pub fn write(path: &Path, ck: &Checkpoint) -> Result<()> {
    let s = &ck.state;
    let p = &s.particles;
    let n = p.len();
    let shift = s.shift.len() == n && n > 0;
    let header = Header {
        scene_file: ck.scene_file.display().to_string(),
        scene_digest: ck.scene_digest,
        next_frame: ck.next_frame,
        every: ck.every,
        files: ck.files.clone(),
        wall_time: ck.wall_time.to_bits(),
        render_region: ck.render.0.map(f64::to_bits),
        depth_scale: ck.render.1.to_bits(),
        steepest_wet_slope: ck.steepest_wet_slope.to_bits(),
        particles: n,
        shift,
        time: s.time.to_bits(),
        steps: s.steps,
        dt_range: s.dt_range.map(f64::to_bits),
        volume_start: s.volume_start.to_bits(),
        runaway_speed: s.runaway_speed.to_bits(),
        generation_mismatch: s.generation_mismatch.to_bits(),
        clamped_steps: s.clamped_steps,
        openings: OpeningsBits::of(&s.openings),
        wall_corrections: s.wall_corrections,
        singular_fallbacks: s.singular_fallbacks,
        shock_viscosity_max: s.shock_viscosity_max.to_bits(),
        stage_times: s.stage_times.clone(),
        energy: [
            s.energy.start,
            s.energy.inflow,
            s.energy.outflow,
            s.energy.scale,
            s.energy.largest_growth,
            s.energy.initial.kinetic,
            s.energy.initial.potential,
            s.energy.initial.internal,
            s.energy.initial.repulsion,
        ]
        .map(f64::to_bits),
        still_speed: s.still_speed.map(f64::to_bits),
        refine: s.refine.clone(),
        energy_refinement: s.energy.refinement.to_bits(),
        setup: s.setup.clone(),
    };
    let json = serde_json::to_vec(&header).expect("the header serialises");
    let mut bytes = Vec::with_capacity(32 + json.len() + n * ((Particles::COLUMNS + 2) * 8 + 4));
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for a in p.columns() {
        a.iter()
            .for_each(|v| bytes.extend_from_slice(&v.to_le_bytes()));
    }
    if shift {
        for c in 0..2 {
            s.shift
                .iter()
                .for_each(|d| bytes.extend_from_slice(&d[c].to_le_bytes()));
        }
    }
    p.id.iter()
        .for_each(|v| bytes.extend_from_slice(&v.to_le_bytes()));
    let sum = digest(&bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
    super::write_atomic(path, &bytes)
}

/// Reads a checkpoint, refusing a file that is truncated, damaged or not a checkpoint.
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            Error::input(
                path,
                "",
                "no checkpoint here",
                "start the run with `shallows run SCENE --checkpoint-every N`; only such runs can be resumed",
            )
        } else {
            Error::io(path, e)
        }
    })?;
    from_bytes(&bytes, path)
}

/// Decodes a checkpoint's bytes; `path` is only used in messages. Any byte string either
/// decodes or gives an error (the fuzz target `checkpoint` drives this).
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Checkpoint> {
    let damaged = |what: &str| {
        Error::input(
            path,
            what,
            "the checkpoint is damaged or truncated",
            "run the scene again; checkpoints are written atomically, so this file was altered after it was written",
        )
    };
    if bytes.len() < 24 || &bytes[..8] != MAGIC {
        return Err(Error::input(
            path,
            "first 8 bytes",
            "not a shallows checkpoint (or one from another version)",
            "point `shallows resume` at the output folder of `shallows run --checkpoint-every N`",
        ));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    if digest(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
        return Err(damaged("checksum"));
    }
    let hlen = u64::from_le_bytes(body[8..16].try_into().expect("8 bytes")) as usize;
    let end = 16usize.checked_add(hlen).ok_or_else(|| damaged("header"))?;
    let json = body.get(16..end).ok_or_else(|| damaged("header"))?;
    let h: Header = serde_json::from_slice(json).map_err(|_| damaged("header"))?;
    let n = h.particles;
    let columns = Particles::COLUMNS + if h.shift { 2 } else { 0 };
    let mut rest = &body[end..];
    if n.checked_mul(8 * columns + 4) != Some(rest.len()) {
        return Err(damaged("particle arrays"));
    }
    let mut take_f64 = || {
        let (a, b) = rest.split_at(8 * n);
        rest = b;
        a.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect::<Vec<f64>>()
    };
    // In the order of `Particles::columns`, which the writer used.
    let mut p = Particles {
        x: take_f64(),
        y: take_f64(),
        u: take_f64(),
        v: take_f64(),
        vol: take_f64(),
        h: take_f64(),
        l: take_f64(),
        omega: take_f64(),
        area: take_f64(),
        div: take_f64(),
        ax: take_f64(),
        ay: take_f64(),
        depth0: take_f64(),
        id: Vec::new(),
    };
    let shift = if h.shift {
        let (sx, sy) = (take_f64(), take_f64());
        sx.into_iter().zip(sy).map(|(a, b)| [a, b]).collect()
    } else {
        Vec::new()
    };
    p.id = rest
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    Ok(Checkpoint {
        scene_file: PathBuf::from(h.scene_file),
        scene_digest: h.scene_digest,
        next_frame: h.next_frame,
        every: h.every,
        files: h.files,
        wall_time: f64::from_bits(h.wall_time),
        render: (
            h.render_region.map(f64::from_bits),
            f64::from_bits(h.depth_scale),
        ),
        steepest_wet_slope: f64::from_bits(h.steepest_wet_slope),
        state: Snapshot {
            particles: p,
            shift,
            time: f64::from_bits(h.time),
            steps: h.steps,
            dt_range: h.dt_range.map(f64::from_bits),
            volume_start: f64::from_bits(h.volume_start),
            runaway_speed: f64::from_bits(h.runaway_speed),
            generation_mismatch: f64::from_bits(h.generation_mismatch),
            clamped_steps: h.clamped_steps,
            openings: h.openings.state(),
            wall_corrections: h.wall_corrections,
            singular_fallbacks: h.singular_fallbacks,
            shock_viscosity_max: f64::from_bits(h.shock_viscosity_max),
            stage_times: h.stage_times,
            energy: {
                let [start, inflow, outflow, scale, largest_growth, k, p, i, r] =
                    h.energy.map(f64::from_bits);
                EnergyBudget {
                    start,
                    initial: crate::step::pressure::Energy {
                        kinetic: k,
                        potential: p,
                        internal: i,
                        repulsion: r,
                    },
                    inflow,
                    outflow,
                    scale,
                    largest_growth,
                    refinement: f64::from_bits(h.energy_refinement),
                }
            },
            still_speed: h.still_speed.map(f64::from_bits),
            refine: h.refine,
            setup: h.setup,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut p = Particles::default();
        for i in 0..7 {
            let f = i as f64;
            // Values with no short decimal form: a text format would round them.
            p.push(
                [f / 3.0, f.sqrt()],
                [f.sin(), -f / 7.0],
                0.1 + f / 9.0,
                1.0 / 3.0 + f,
            );
            p.ax[i] = f.exp();
            p.l[i] = std::f64::consts::PI * f;
        }
        p.id.reverse();
        Checkpoint {
            scene_file: "/tmp/s.toml".into(),
            scene_digest: digest(b"scene"),
            next_frame: 3,
            every: 1,
            files: vec!["frame_0000.png".into()],
            wall_time: 1.5,
            render: ([0.1, 0.2, 1.0 / 3.0, 7.0], 0.3),
            steepest_wet_slope: 0.25,
            state: Snapshot {
                shift: (0..7)
                    .map(|i| [i as f64 * 1e-17, -(i as f64) / 11.0])
                    .collect(),
                particles: p,
                time: 0.1 + 0.2,
                steps: 42,
                dt_range: [1e-4 / 3.0, 2e-3 / 7.0],
                volume_start: 2.0f64.sqrt(),
                runaway_speed: 313.0,
                generation_mismatch: 1e-5,
                clamped_steps: 3,
                openings: OpeningsState {
                    advanced: vec![0.1 / 3.0],
                    rows: vec![5],
                    volume_in: 2.0 / 3.0,
                    next_id: 99,
                    ..Default::default()
                },
                wall_corrections: 9,
                singular_fallbacks: 2,
                shock_viscosity_max: 0.7,
                stage_times: StageTimes::default(),
                energy: EnergyBudget {
                    start: 1.0 / 3.0,
                    initial: crate::step::pressure::Energy {
                        kinetic: 0.25,
                        potential: 1.0 / 7.0,
                        internal: 0.1,
                        repulsion: 1e-9,
                    },
                    inflow: 0.1,
                    outflow: 0.2,
                    scale: 7.0,
                    largest_growth: -1e-9,
                    refinement: -1.0 / 9.0,
                },
                still_speed: Some(3.0f64.sqrt()),
                refine: crate::step::refine::RefineState {
                    min_volume: 0.01,
                    stats: crate::step::refine::RefineStats {
                        splits: 4,
                        merges: 2,
                        volume_error: 1e-16,
                        momentum_error: 2e-16,
                    },
                    counts: vec![crate::step::refine::CountRow {
                        t: 0.1,
                        particles: 31,
                        splits: 4,
                        merges: 2,
                    }],
                },
                setup: Default::default(),
            },
        }
    }

    #[test]
    fn round_trips_bit_for_bit() {
        let dir = std::env::temp_dir().join(format!("shallows-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(FILE_NAME);
        let a = sample();
        write(&path, &a).unwrap();
        let b = read(&path).unwrap();
        let (pa, pb) = (&a.state.particles, &b.state.particles);
        for (x, y) in pa.columns().into_iter().zip(pb.columns()) {
            let bits = |v: &Vec<f64>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(x), bits(y));
        }
        assert_eq!(pa.id, pb.id);
        assert_eq!(a.state.shift, b.state.shift);
        assert_eq!(a.state.time.to_bits(), b.state.time.to_bits());
        assert_eq!(a.state.dt_range, b.state.dt_range);
        assert_eq!(a.render, b.render);
        assert_eq!((a.next_frame, a.state.steps), (b.next_frame, b.state.steps));
        assert_eq!(a.files, b.files);
        assert_eq!(a.state.openings, b.state.openings);
        assert_eq!(a.state.refine, b.state.refine);
        assert_eq!(a.state.energy, b.state.energy);

        // One flipped bit anywhere is refused, as is a truncated file.
        let mut bytes = std::fs::read(&path).unwrap();
        let k = bytes.len() / 2;
        bytes[k] ^= 0x10;
        std::fs::write(&path, &bytes).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("damaged"), "{e}");
        bytes[k] ^= 0x10;
        std::fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("damaged"));
        std::fs::write(&path, b"not a checkpoint at all, just text").unwrap();
        assert!(
            read(&path)
                .unwrap_err()
                .to_string()
                .contains("not a shallows checkpoint")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
