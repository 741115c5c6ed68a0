//! Scene files (TOML): what to simulate, and how accurately.
//!
//! A scene is read in full and checked before anything runs. Every mistake (an unknown key,
//! a wrong type, a value out of range) is an [`Error::Input`] that names the file, the line
//! and the key. The format is documented in README.md, section "Scene format".

use crate::error::{Error, Result};
use crate::kernel::{Kernel, KernelKind};
use crate::step::correction::Corrections;
use crate::step::friction::ManningSpec;
use crate::step::{Model, Smoothing, WallModel};
use crate::world::fluid::FluidSpec;
use crate::world::openings::{InflowSpec, OutflowSpec, SourceSpec};
use crate::world::terrain::TerrainSpec;
use crate::world::terrain_walls::TerrainWallSpec;
use crate::world::walls::WallSpec;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The most particles a scene may ask for: 100 times the largest benchmarked run (10⁶), far
/// beyond what a run finishes on a workstation, so only a unit slip reaches it.
pub const MAX_PARTICLES: f64 = 1e8;

/// The balanced form's default shock viscosity q (README, "Bores"): as accurate as the bore
/// sensor on Stoker's dam breaks in 0.4–0.6× its wall time, and kinder to smooth waves.
pub const BALANCED_SHOCK_VISCOSITY: f64 = 1.0;

/// A whole scene, as written in the file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Shown in renders and reports.
    #[serde(default)]
    pub name: String,
    /// The bed b(x, y).
    pub terrain: TerrainSpec,
    /// Physics and numerics.
    #[serde(default)]
    pub model: ModelSpec,
    /// How long to run and how often to write frames.
    pub time: TimeSpec,
    /// Initial water bodies.
    #[serde(default)]
    pub fluid: Vec<FluidSpec>,
    /// Walls: domain outlines, islands, obstacles and thin walls.
    #[serde(default)]
    pub wall: Vec<WallSpec>,
    /// `[walls]`: how the walls are read.
    #[serde(default)]
    pub walls: WallOptions,
    /// Walls from the terrain: where it is too steep, or never wet.
    #[serde(default)]
    pub terrain_walls: Option<TerrainWallSpec>,
    /// Inlets: water entering through a segment of wall at a discharge or velocity.
    #[serde(default)]
    pub inflow: Vec<InflowSpec>,
    /// Outlets: lines particles leave the domain through.
    #[serde(default)]
    pub outflow: Vec<OutflowSpec>,
    /// Point sources.
    #[serde(default)]
    pub source: Vec<SourceSpec>,
    /// What to write.
    #[serde(default)]
    pub output: OutputSpec,
    /// Folder that relative paths in the scene are resolved against (not in the file).
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file the scene came from (not in the file).
    #[serde(skip)]
    pub path: PathBuf,
}

/// `[walls]`: options for all of a scene's walls.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallOptions {
    /// Refuse loops that touch, overlap or cross, naming the first contact, instead of
    /// merging them into the water region they mean (the default: GIS data as it comes).
    pub strict: bool,
}

/// `[model]`: the SPH model and its numerical parameters.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSpec {
    /// Gravitational acceleration (m/s²).
    pub g: f64,
    /// Kinematic viscosity μ (m²/s) of E5.
    pub viscosity: f64,
    /// Numerical viscosity α (dimensionless): μ += α l √(g h). Needed for stability by the
    /// difference pressure form, which has no repulsion between particles.
    pub artificial_viscosity: f64,
    /// Bore viscosity (dimensionless; 0 = off, the default): approaching particles in a bore
    /// add this times the bore sensor (0 in still water and expansions, ≈ 0.3 in a bore) to
    /// α. It removes the oscillations behind a bore (README "Bores"); it was the balanced
    /// form's default (1.0) before the shock viscosity, which is as accurate in fewer steps
    /// and needs no sensor pass.
    pub bore_viscosity: f64,
    /// Riemann dissipation β (dimensionless; 0 = off, the default): approaching pairs add
    /// ν_ij = β l̄_ij (c̄_ij − w_ij) to E5's viscosity, the dissipation of a Rusanov flux
    /// between the pair (README "Bores"). 0.25 with `shock_viscosity = 0` matches the bore
    /// sensor's accuracy on Stoker's dam breaks in 0.5–0.7× the steps.
    pub riemann_dissipation: f64,
    /// Shock viscosity q (dimensionless; 0 = off): approaching pairs add
    /// ν_ij = min(q l̄_ij |w_ij|, 0.5 l̄_ij c̄_ij) to E5 (`forces::SHOCK_CAP`), second order in
    /// the velocity jump, so bores are damped and smooth waves are not (README "Bores").
    /// Default: [`BALANCED_SHOCK_VISCOSITY`] (1.0) with the balanced form (it acts only where
    /// particles approach, so still water stays exactly still), 0 with the others.
    pub shock_viscosity: Option<f64>,
    /// `"wendland"` (default) or `"cubic_spline"`.
    pub kernel: KernelKind,
    /// Particle spacing Δx (m).
    pub dx: f64,
    /// Smoothing length over spacing, h/Δx; the kernel support is l = 2h.
    pub smoothing_ratio: f64,
    /// CFL number C (design.md §6).
    pub cfl: f64,
    /// `{ kind = "fixed" }` or `{ kind = "adaptive", max_ratio = 4 }` (default).
    pub smoothing: Smoothing,
    /// The corrected kernels: `{ height = "sum" | "shepard", gradient = "plain" |
    /// "corrected", pressure = "non_difference" | "difference" }`.
    pub corrections: Corrections,
    /// How walls enter the sums: `"tables"` (B1/B2, the kernel mass behind the walls in the
    /// height and its exact gradient in the force), `"mirror"` (mirror particles) or
    /// `"penalty"` (a distance push, the baseline). Default: `"tables"` with the balanced
    /// pressure form, `"mirror"` with the others.
    pub walls: Option<WallModel>,
    /// Strength k of the balanced form's short-range repulsion between particles closer than
    /// 0.45 Δx and from walls closer than 0.35 Δx (0 = off; inactive on the lattice particles
    /// start on). Default 0.05.
    pub repulsion: f64,
    /// A rest level for the whole scene (m), such as sea level: the balanced form measures
    /// pressure against it wherever no body at rest gives its own. Default: none.
    pub rest_level: Option<f64>,
    /// Particle-shifting coefficient D (default 0 = off; 0.02 is the tested value). The
    /// difference pressure form has no repulsion between particles, so a lattice that is not
    /// perfect (one cut by a wall at an angle, or stirred by a flow) clumps without it; but a
    /// shifted particle keeps its volume, so over a sloping bed shifting undoes generation to a
    /// level (README, "Particle shifting"). See [`crate::step::shifting`].
    pub shifting: f64,
    /// 2 (default) or 1: a 1D channel along x, particles on y = 0, volumes per unit width.
    pub dimensions: u8,
    /// Make x periodic over [a, b) (m).
    pub periodic_x: Option<[f64; 2]>,
    /// Make y periodic over [a, b) (m).
    pub periodic_y: Option<[f64; 2]>,
    /// Manning's bed roughness n (s/m^{1/3}): a number, or `{ file = "n.asc" }`, an ESRI
    /// ASCII raster of n in the terrain's coordinates. Absent: no bed friction.
    pub manning: Option<ManningSpec>,
    /// Particle splitting at thinning fronts and merging in pools: `{ split = 2.0,
    /// merge = 0.6, min_volume = 0.01 }` (README, "Refinement and contacts"). Absent: off. Needs the
    /// adaptive smoothing.
    pub refinement: Option<crate::step::refine::Refinement>,
    /// Where two fluid bodies generated at different depths meet, the shallower body's
    /// reference depths (so its supports) are graded up to the deeper one's over this many
    /// spacings from the contact (`world::contact`; 0 = off). Default 40.
    pub contact_band: f64,
    /// Bodies of a `depth` that are not at rest generated finer towards their dry edges,
    /// `{ band = 10.0, finest = 0.25 }` (`world::dry_edges`; README, "Refinement and contacts"): for dam
    /// breaks onto dry land. Absent: off.
    pub dry_edges: Option<crate::world::dry_edges::DryEdges>,
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            g: 9.81,
            viscosity: 0.0,
            artificial_viscosity: 0.005,
            bore_viscosity: 0.0,
            riemann_dissipation: 0.0,
            shock_viscosity: None,
            kernel: KernelKind::Wendland,
            dx: 0.05,
            smoothing_ratio: 1.3,
            cfl: 0.25,
            smoothing: Smoothing::Adaptive { max_ratio: 4.0 },
            corrections: Corrections::default(),
            walls: None,
            repulsion: 0.05,
            rest_level: None,
            shifting: 0.0,
            dimensions: 2,
            periodic_x: None,
            periodic_y: None,
            manning: None,
            refinement: None,
            contact_band: 40.0,
            dry_edges: None,
        }
    }
}

impl ModelSpec {
    /// The smoothing kernel this spec describes, normalised on the lattice particles are
    /// generated on ([`Kernel::normalised_on_lattice`]).
    pub fn kernel(&self) -> Kernel {
        Kernel::with_dim(self.kernel, self.smoothing_ratio * self.dx, self.dimensions)
            .normalised_on_lattice(self.dx)
    }

    /// The model this spec describes.
    pub fn model(&self) -> Model {
        Model {
            g: self.g,
            viscosity: self.viscosity,
            artificial_viscosity: self.artificial_viscosity,
            bore_viscosity: self.bore_viscosity,
            riemann_dissipation: self.riemann_dissipation,
            shock_viscosity: self.shock_viscosity(),
            kernel: self.kernel(),
            cfl: self.cfl,
            dx: self.dx,
            period: [self.periodic_x, self.periodic_y],
            smoothing: self.smoothing,
            corrections: self.corrections,
            wall_model: self.wall_model(),
            shifting: self.shifting,
            friction: Default::default(),
            repulsion: self.repulsion,
            refinement: self.refinement,
        }
    }

    /// The shock viscosity in use: the scene's, else [`BALANCED_SHOCK_VISCOSITY`] with the
    /// balanced form and 0 with the others.
    pub fn shock_viscosity(&self) -> f64 {
        self.shock_viscosity
            .unwrap_or(if self.corrections.balanced() {
                BALANCED_SHOCK_VISCOSITY
            } else {
                0.0
            })
    }

    /// The wall model in use: the scene's, else `tables` with the balanced form (the
    /// variational walls) and `mirror` with the others.
    pub fn wall_model(&self) -> WallModel {
        self.walls.unwrap_or(if self.corrections.balanced() {
            WallModel::Tables
        } else {
            WallModel::Mirror
        })
    }
}

/// `[time]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Simulated end time (s).
    pub end: f64,
    /// Number of output frames after the initial one, evenly spaced up to `end`.
    #[serde(default = "default_frames")]
    pub frames: u32,
    /// A fixed time step (s) instead of the adaptive one. A step above the stability limit
    /// (CFL, force and viscous limits) is clamped to the limit, counted, and reported.
    #[serde(default)]
    pub dt: Option<f64>,
}

fn default_frames() -> u32 {
    10
}

/// `[output]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Write a PNG per frame.
    pub png: bool,
    /// Write a particle CSV per frame.
    pub csv: bool,
    /// Region shown in renders, [xmin, ymin, xmax, ymax] (m); default: the terrain's extent,
    /// or the initial fluid's bounding box grown by half its size on each side.
    pub region: Option<[f64; 4]>,
    /// Pixels on the longer side of the map.
    pub image_size: u32,
    /// Depth at the top of the colour bar (m); default: the initial maximum depth.
    pub depth_scale: Option<f64>,
    /// Per frame, the depth and surface-elevation rasters (F2) as ESRI ASCII and as 16-bit
    /// PNG with a JSON sidecar.
    pub fields: bool,
    /// Per frame, the particles as legacy VTK (for ParaView).
    pub vtk: bool,
    /// Per frame, the water surface (F2) as a Wavefront OBJ mesh (for Blender).
    pub mesh: bool,
    /// Particles drawn as dots over the top-down renders (a debugging view).
    pub particles: bool,
    /// An animated GIF of the PNG frames, `animation.gif`.
    pub gif: bool,
    /// Per frame, an oblique 3D view of terrain and water, `oblique_NNNN.png`.
    pub oblique: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            png: true,
            csv: true,
            region: None,
            image_size: 800,
            depth_scale: None,
            fields: false,
            vtk: false,
            mesh: false,
            particles: false,
            gif: true,
            oblique: false,
        }
    }
}

/// Coordinates beyond this (m) are worked in relative to a local origin: a float near
/// 10⁷ m (UTM northings) resolves only 2e-9 m, which a dam break amplifies to 2.5e-6 m in
/// depth within 0.2 s (`tests/behaviour/extremes.rs`); below 10⁵ m the resolution is 1.5e-11 m.
pub const LOCAL_ORIGIN_ABOVE: f64 = 1e5;

impl Scene {
    /// The origin the simulation works relative to (m, scene coordinates): `[0, 0]` for
    /// scenes within ±10⁵ m, else the south-west corner of the fluid's bounding box,
    /// rounded towards zero to whole kilometres. Outputs are written in scene coordinates.
    pub fn local_origin(&self) -> [f64; 2] {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for f in &self.fluid {
            let pts: Vec<[f64; 2]> = match (&f.rectangle, &f.polygon) {
                (Some(r), _) => vec![r.min, r.max],
                (None, Some(poly)) => poly.clone(),
                (None, None) => Vec::new(),
            };
            for q in pts {
                b = [
                    b[0].min(q[0]),
                    b[1].min(q[1]),
                    b[2].max(q[0]),
                    b[3].max(q[1]),
                ];
            }
        }
        let openings = self
            .inflow
            .iter()
            .flat_map(|f| f.chain.iter().copied())
            .chain(self.source.iter().map(|f| f.at));
        for q in openings {
            b = [
                b[0].min(q[0]),
                b[1].min(q[1]),
                b[2].max(q[0]),
                b[3].max(q[1]),
            ];
        }
        if !b.iter().all(|v| v.is_finite()) || b.iter().all(|v| v.abs() <= LOCAL_ORIGIN_ABOVE) {
            return [0.0, 0.0];
        }
        [(b[0] / 1e3).trunc() * 1e3, (b[1] / 1e3).trunc() * 1e3]
    }

    /// The scene with every coordinate it holds moved to the origin `o`: fluid bodies,
    /// walls (through their offset), periodic bounds, the terrain-wall and render regions.
    /// The terrain itself is built in scene coordinates and moved with
    /// [`crate::world::terrain::Terrain::translated`].
    pub fn to_local(&self, o: [f64; 2]) -> Scene {
        let mut s = self.clone();
        if o == [0.0, 0.0] {
            return s;
        }
        let sub = |q: [f64; 2]| [q[0] - o[0], q[1] - o[1]];
        for f in &mut s.fluid {
            if let Some(r) = &mut f.rectangle {
                r.min = sub(r.min);
                r.max = sub(r.max);
            }
            if let Some(poly) = &mut f.polygon {
                poly.iter_mut().for_each(|q| *q = sub(*q));
            }
        }
        for w in &mut s.wall {
            w.offset = sub(w.offset);
        }
        for f in &mut s.inflow {
            f.chain.iter_mut().for_each(|q| *q = sub(*q));
        }
        for f in &mut s.outflow {
            f.chain.iter_mut().for_each(|q| *q = sub(*q));
        }
        for f in &mut s.source {
            f.at = sub(f.at);
        }
        for (axis, per) in [&mut s.model.periodic_x, &mut s.model.periodic_y]
            .into_iter()
            .enumerate()
        {
            if let Some([a, b]) = per {
                *per = Some([*a - o[axis], *b - o[axis]]);
            }
        }
        if let Some(tw) = &mut s.terrain_walls
            && let Some(r) = &mut tw.region
        {
            r.min = sub(r.min);
            r.max = sub(r.max);
        }
        if let Some(r) = &mut s.output.region {
            *r = [r[0] - o[0], r[1] - o[1], r[2] - o[0], r[3] - o[1]];
        }
        s
    }

    /// Reads and checks a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::input(
                    path,
                    "",
                    "scene file not found",
                    "check the path; scenes that ship are in terrains/",
                )
            } else {
                Error::io(path, e)
            }
        })?;
        // A scene saved in another encoding (or a binary passed by mistake) is an input
        // error at a line, not an I/O failure: the file was read, its content is wrong.
        let text = String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
            Error::input(
                path,
                format!("line {line}"),
                "not UTF-8 text: is this really a TOML scene?",
                "save the scene as UTF-8 text",
            )
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut scene = Scene::parse(&text, path)?;
        scene.base_dir = base;
        scene.path = path.to_path_buf();
        Ok(scene)
    }

    /// Parses and checks scene text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Scene> {
        let scene: Scene = toml::from_str(text).map_err(|e| {
            let message = e.message().trim().to_string();
            let place = e
                .span()
                .map(|s| {
                    // A missing top-level table has an empty span at the start of the file.
                    if s.is_empty() && message.starts_with("missing field") {
                        return "top level".to_string();
                    }
                    // In a table selected by `kind` ([terrain]) an unknown key's error points
                    // at the table's header; the key's own line is the place to fix.
                    let at = message
                        .strip_prefix("unknown field `")
                        .and_then(|m| m.split('`').next())
                        .and_then(|k| key_line_in_table(text, s.start, k))
                        .unwrap_or(s.start);
                    match key_at(text, at) {
                        Some(key) => format!("line {}, {key}", line_at(text, at)),
                        None => format!("line {}", line_at(text, at)),
                    }
                })
                .unwrap_or_default();
            let fix = toml_fix(&message);
            Error::input(path, place, message, fix)
        })?;
        scene.check(text, path)?;
        Ok(scene)
    }

    /// Inlets, outlets and sources: finite vertices, positive depths, one flow per inlet.
    fn check_openings(&self, text: &str, path: &Path) -> Result<()> {
        let finite = |pts: &[[f64; 2]]| pts.iter().all(|q| q[0].is_finite() && q[1].is_finite());
        for (k, f) in self.inflow.iter().enumerate() {
            let place = format!("[[inflow]] number {}", k + 1);
            let err = |msg: String, fix: &str| Error::input(path, place.clone(), msg, fix);
            if f.chain.len() < 2 || !finite(&f.chain) {
                return Err(err(
                    "the inlet needs a chain of at least 2 finite vertices".into(),
                    "e.g. chain = [[0, 0], [0, 10]]: water enters on the left walking along it",
                ));
            }
            if let Some(w) = f.chain.windows(2).position(|w| w[0] == w[1]) {
                return Err(err(
                    format!(
                        "vertices {} and {} coincide: a segment of zero width",
                        w + 1,
                        w + 2
                    ),
                    "remove the repeated vertex",
                ));
            }
            if !(f.depth.is_finite() && f.depth > 0.0) {
                return Err(err(
                    format!("depth = {} must be a positive depth in metres", f.depth),
                    "e.g. depth = 1.0",
                ));
            }
            match (&f.discharge, f.velocity) {
                (Some(q), None) => {
                    if let Some(problem) = q.problem() {
                        return Err(err(
                            format!("discharge: {problem}"),
                            "e.g. discharge = 50.0, or discharge = [[0, 0], [600, 50], [3600, 10]]",
                        ));
                    }
                }
                (None, Some(u)) if u.is_finite() && u >= 0.0 => {}
                (None, Some(u)) => {
                    return Err(err(
                        format!("velocity = {u} must be a finite speed ≥ 0 in m/s"),
                        "e.g. velocity = 1.5",
                    ));
                }
                _ => {
                    return Err(err(
                        "give exactly one of discharge and velocity".into(),
                        "e.g. discharge = 50.0 (m³/s), or velocity = 1.5 (m/s)",
                    ));
                }
            }
        }
        for (k, f) in self.outflow.iter().enumerate() {
            if f.chain.len() < 2 || !finite(&f.chain) {
                return Err(Error::input(
                    path,
                    format!("[[outflow]] number {}", k + 1),
                    "the outlet needs a chain of at least 2 finite vertices",
                    "e.g. chain = [[100, 0], [100, 50]]",
                ));
            }
        }
        for (k, f) in self.source.iter().enumerate() {
            let place = format!("[[source]] number {}", k + 1);
            if !(finite(&[f.at]) && f.depth.is_finite() && f.depth > 0.0) {
                return Err(Error::input(
                    path,
                    place,
                    "`at` must be a finite point and `depth` a positive depth (m)",
                    "e.g. at = [10, 20], discharge = 0.5, depth = 0.1",
                ));
            }
            if let Some(problem) = f.discharge.problem() {
                return Err(Error::input(
                    path,
                    place,
                    format!("discharge: {problem}"),
                    "e.g. discharge = 0.5, or discharge = [[0, 0.5], [3600, 0]]",
                ));
            }
        }
        if let Some(ManningSpec::Uniform(n)) = self.model.manning
            && !(n.is_finite() && n >= 0.0)
        {
            return Err(Error::input(
                path,
                place_of(text, "model", "manning"),
                format!("manning = {n} must be a roughness ≥ 0 in s/m^(1/3)"),
                "e.g. manning = 0.03 for a natural channel",
            ));
        }
        Ok(())
    }

    /// The scene's open boundaries, in its own coordinates.
    pub fn openings(&self) -> crate::world::openings::Openings {
        use crate::world::openings::{Inlet, InletFlow, Openings, Outlet, Source};
        let mut o = Openings {
            dx: self.model.dx,
            period: [self.model.periodic_x, self.model.periodic_y],
            ..Default::default()
        };
        for f in &self.inflow {
            // The discharge is shared among the segments by width.
            let total: f64 = f
                .chain
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            for w in f.chain.windows(2) {
                let width = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
                let flow = match (&f.discharge, f.velocity) {
                    (Some(q), _) => InletFlow::Discharge(q.scaled(width / total)),
                    (None, Some(u)) => InletFlow::Velocity(u),
                    (None, None) => InletFlow::Velocity(0.0),
                };
                o.inlets.push(Inlet {
                    a: w[0],
                    b: w[1],
                    depth: f.depth,
                    flow,
                });
            }
        }
        for f in &self.outflow {
            o.outlets.push(Outlet {
                points: f.chain.clone(),
            });
        }
        for f in &self.source {
            o.sources.push(Source {
                at: f.at,
                discharge: f.discharge.clone(),
                depth: f.depth,
            });
        }
        o
    }

    fn check(&self, text: &str, path: &Path) -> Result<()> {
        let bad = |table: &str, key: &str, msg: String, fix: &str| {
            Error::input(path, place_of(text, table, key), msg, fix)
        };
        self.check_openings(text, path)?;
        if self.fluid.is_empty() && self.inflow.is_empty() && self.source.is_empty() {
            return Err(Error::input(
                path,
                "[[fluid]]",
                "the scene has no water: it holds no [[fluid]], [[inflow]] or [[source]] table",
                "add a body, e.g. [[fluid]] with rectangle = { min = [0, 0], max = [1, 1] } and depth = 0.5",
            ));
        }
        let m = &self.model;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(m.dx) {
            return Err(bad(
                "model",
                "dx",
                format!("dx = {} must be a positive length in metres", m.dx),
                "set the particle spacing, e.g. dx = 0.05",
            ));
        }
        if m.dimensions != 1 && m.dimensions != 2 {
            return Err(bad(
                "model",
                "dimensions",
                format!("dimensions = {} must be 1 or 2", m.dimensions),
                "use 2 for a map, 1 for a channel along x",
            ));
        }
        if m.dimensions == 1 && m.periodic_y.is_some() {
            return Err(bad(
                "model",
                "periodic_y",
                "a 1D scene has no y axis to wrap".into(),
                "remove periodic_y",
            ));
        }
        // Coefficients that must be finite and ≥ 0: key, value, unit, fix.
        let non_negative = [
            ("g", m.g, " (m/s²)", "use g = 9.81"),
            (
                "viscosity",
                m.viscosity,
                " (m²/s)",
                "use 0 for inviscid flow",
            ),
            (
                "artificial_viscosity",
                m.artificial_viscosity,
                "",
                "0.005 is the default",
            ),
            (
                "riemann_dissipation",
                m.riemann_dissipation,
                "",
                "0 (off) is the default; 0.25 is the measured choice for bores",
            ),
            (
                "bore_viscosity",
                m.bore_viscosity,
                "",
                "0 (off) is the default; the shock viscosity treats bores",
            ),
            (
                "shock_viscosity",
                m.shock_viscosity(),
                "",
                "1.0 is the default with the balanced form; 0 switches it off",
            ),
            (
                "repulsion",
                m.repulsion,
                "",
                "0.05 is the default; 0 switches it off",
            ),
        ];
        for (key, value, unit, fix) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(
                    "model",
                    key,
                    format!("{key} = {value} must be ≥ 0{unit}"),
                    fix,
                ));
            }
        }
        if let Some(level) = m.rest_level
            && !level.is_finite()
        {
            return Err(bad(
                "model",
                "rest_level",
                format!("rest_level = {level} must be a finite elevation in metres"),
                "e.g. rest_level = 0.0 for a sea at datum",
            ));
        }
        if m.corrections.balanced()
            && m.corrections.gradient == crate::step::correction::GradientModel::Corrected
        {
            return Err(bad(
                "model",
                "corrections",
                "the balanced pressure form needs the plain gradient: M⁻¹ would break the energy it conserves".into(),
                "use corrections = { gradient = \"plain\", pressure = \"balanced\" }, or pressure = \"difference\" for the corrected difference form",
            ));
        }
        for (k, f) in self.fluid.iter().enumerate() {
            if let Some(h) = f.hump {
                let ok = h.at.iter().all(|v| v.is_finite())
                    && h.radius.is_finite()
                    && h.radius > 0.0
                    && h.height.is_finite();
                if !ok || f.level.is_none() {
                    return Err(Error::input(
                        path,
                        format!("[[fluid]] number {}, hump", k + 1),
                        "a hump needs a finite centre `at`, a positive `radius` and a finite `height` (m), on a body filled to a `level`",
                        "e.g. level = 50.0 with hump = { at = [0, 0], radius = 5000.0, height = 5.0 }",
                    ));
                }
            }
        }
        if !(m.smoothing_ratio.is_finite() && (0.8..=4.0).contains(&m.smoothing_ratio)) {
            return Err(bad(
                "model",
                "smoothing_ratio",
                format!(
                    "smoothing_ratio = {} is outside [0.8, 4]",
                    m.smoothing_ratio
                ),
                "h/Δx between 1.2 and 2 is usual; default 1.3",
            ));
        }
        if !(m.cfl.is_finite() && m.cfl > 0.0 && m.cfl <= 1.0) {
            return Err(bad(
                "model",
                "cfl",
                format!("cfl = {} must be in (0, 1]", m.cfl),
                "0.25 is safe",
            ));
        }
        if let Smoothing::Adaptive { max_ratio } = m.smoothing
            && !(max_ratio.is_finite() && (1.0..=64.0).contains(&max_ratio))
        {
            return Err(bad(
                "model",
                "smoothing",
                format!("max_ratio = {max_ratio} is outside [1, 64]"),
                "4 lets a front thin to 1/16 of its lone-particle height",
            ));
        }
        if !(m.contact_band.is_finite() && (0.0..=1000.0).contains(&m.contact_band)) {
            return Err(bad(
                "model",
                "contact_band",
                format!(
                    "contact_band = {} is outside [0, 1000] spacings",
                    m.contact_band
                ),
                "40 (0 switches the grading off)",
            ));
        }
        if let Some(e) = m.dry_edges {
            let band_ok = e.band.is_finite() && e.band > 0.0 && e.band <= 1000.0;
            let finest_ok = e
                .finest
                .is_none_or(|f| f.is_finite() && (1.0 / 64.0..=1.0).contains(&f));
            if !(band_ok && finest_ok) {
                return Err(bad(
                    "model",
                    "dry_edges",
                    format!(
                        "band = {}, finest = {:?}: the band must lie in (0, 1000] spacings and finest in [1/64, 1]",
                        e.band, e.finest
                    ),
                    "dry_edges = { band = 10.0 } (remove it to switch the grading off)",
                ));
            }
        }
        if let Some(r) = m.refinement {
            let max_ratio = match m.smoothing {
                Smoothing::Adaptive { max_ratio } => max_ratio,
                Smoothing::Fixed => {
                    return Err(bad(
                        "model",
                        "refinement",
                        "refinement needs an adaptive support: with a fixed one no particle's support tells that it thins or pools".to_string(),
                        "remove `smoothing = { kind = \"fixed\" }` or the refinement",
                    ));
                }
            };
            let finite = r.split.is_finite() && r.merge.is_finite() && r.min_volume.is_finite();
            if !finite || r.split < 0.0 || r.merge < 0.0 || !(0.0..1.0).contains(&r.min_volume) {
                return Err(bad(
                    "model",
                    "refinement",
                    format!(
                        "split = {}, merge = {}, min_volume = {}: each must be a finite number ≥ 0, min_volume below 1",
                        r.split, r.merge, r.min_volume
                    ),
                    "the defaults are split = 2.0, merge = 0.6, min_volume = 0.01",
                ));
            }
            if r.split > 0.0 && !(r.split > 1.0 && r.split < max_ratio) {
                return Err(bad(
                    "model",
                    "refinement",
                    format!(
                        "split = {} must lie in (1, max_ratio = {max_ratio}): a particle splits when its spacing passes split × Δx, and its support, which follows the spacing, stops at max_ratio",
                        r.split
                    ),
                    "split = 2.0",
                ));
            }
            if r.merge > 0.0 && !(r.merge > 0.5 && (r.split == 0.0 || 3.0 * r.merge <= r.split)) {
                return Err(bad(
                    "model",
                    "refinement",
                    format!(
                        "merge = {} must lie in (0.5, split / 3 = {}]: spacings cannot fall far below Δx / 2 (the supports stop at half the base support), and daughters of a split (spacing ≈ 0.37 split Δx) must not merge at once",
                        r.merge,
                        r.split / 3.0
                    ),
                    "merge = 0.6 with split = 2.0",
                ));
            }
        }
        let l = m.kernel().support();
        for (key, per) in [("periodic_x", m.periodic_x), ("periodic_y", m.periodic_y)] {
            if let Some([a, b]) = per
                && !(a.is_finite() && b.is_finite() && b - a >= 3.0 * l)
            {
                return Err(bad(
                    "model",
                    key,
                    format!(
                        "{key} = [{a}, {b}] must span at least three kernel supports (3 × {l} m)"
                    ),
                    "widen the interval or lower dx",
                ));
            }
        }
        if !positive(self.time.end) {
            return Err(bad(
                "time",
                "end",
                format!("end = {} must be a positive time in seconds", self.time.end),
                "e.g. end = 1.0",
            ));
        }
        if let Some(dt) = self.time.dt
            && !positive(dt)
        {
            return Err(bad(
                "time",
                "dt",
                format!("dt = {dt} must be a positive time in seconds"),
                "e.g. dt = 1e-3, or remove it to take the largest stable step",
            ));
        }
        if let Some(dt) = self.time.dt
            && self.time.end / dt > 1e9
        {
            return Err(bad(
                "time",
                "dt",
                format!(
                    "dt = {dt} s would take more than 10⁹ steps to reach end = {} s",
                    self.time.end
                ),
                "raise dt, or remove it to take the largest stable step",
            ));
        }
        if self.time.frames == 0 {
            return Err(bad(
                "time",
                "frames",
                "frames must be at least 1".into(),
                "e.g. frames = 10",
            ));
        }
        for (k, f) in self.fluid.iter().enumerate() {
            let place = format!("[[fluid]] number {}", k + 1);
            let err = |msg: String, fix: &str| Error::input(path, place.clone(), msg, fix);
            match (&f.rectangle, &f.polygon) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(err(
                        "give exactly one of `rectangle` or `polygon`".into(),
                        "e.g. rectangle = { min = [0, 0], max = [2, 1] }",
                    ));
                }
                (Some(r), None) => {
                    if !(r.min.iter().chain(&r.max).all(|v| v.is_finite())
                        && r.max[0] > r.min[0]
                        && r.max[1] > r.min[1])
                    {
                        return Err(err(
                            format!("rectangle min {:?} must be below max {:?}", r.min, r.max),
                            "swap the corners",
                        ));
                    }
                }
                (None, Some(poly)) => {
                    if poly.len() < 3 || poly.iter().flatten().any(|v| !v.is_finite()) {
                        return Err(err(
                            "polygon needs at least 3 finite vertices".into(),
                            "list the vertices as [[x, y], ...]",
                        ));
                    }
                }
            }
            match (f.depth, f.level) {
                (Some(d), None) if positive(d) => {}
                (Some(d), None) => {
                    return Err(err(
                        format!("depth = {d} must be positive (m)"),
                        "e.g. depth = 1.0",
                    ));
                }
                (None, Some(l)) if l.is_finite() => {}
                _ => {
                    return Err(err(
                        "give exactly one of `depth` (m) or `level` (surface elevation, m)".into(),
                        "e.g. depth = 1.0",
                    ));
                }
            }
            if f.velocity.iter().any(|v| !v.is_finite()) {
                return Err(err(
                    "velocity must be finite".into(),
                    "e.g. velocity = [0, 0]",
                ));
            }
        }
        // Building the scene starts by filling the bodies with particles, so a dx or a body
        // in the wrong unit (dx in millimetres, coordinates in kilometres: 10¹⁰ particles)
        // would hang the program for hours, or exhaust memory, before any other check.
        let particles: f64 = self
            .fluid
            .iter()
            .map(|f| {
                let Some((lo, hi)) = crate::world::fluid::bounds(f) else {
                    return 0.0;
                };
                if m.dimensions == 1 {
                    (hi[0] - lo[0]) / m.dx
                } else if let Some(p) = &f.polygon {
                    crate::geometry::signed_area(p).abs() / (m.dx * m.dx)
                } else {
                    (hi[0] - lo[0]) * (hi[1] - lo[1]) / (m.dx * m.dx)
                }
            })
            .sum();
        if particles.is_nan() || particles > MAX_PARTICLES {
            return Err(bad(
                "model",
                "dx",
                format!(
                    "dx = {} m would fill the fluid bodies with about {particles:.1e} particles, more than the {MAX_PARTICLES:.0e} a scene may have",
                    m.dx
                ),
                "dx and the fluid coordinates are in metres: check both for a unit slip, or coarsen dx",
            ));
        }
        if let Some(r) = self.output.region
            && !(r.iter().all(|v| v.is_finite()) && r[2] > r[0] && r[3] > r[1])
        {
            return Err(bad(
                "output",
                "region",
                format!("region {r:?} must be [xmin, ymin, xmax, ymax] with min < max"),
                "e.g. region = [0, 0, 10, 5]",
            ));
        }
        if !(16..=8192).contains(&self.output.image_size) {
            return Err(bad(
                "output",
                "image_size",
                format!(
                    "image_size = {} is outside [16, 8192]",
                    self.output.image_size
                ),
                "e.g. image_size = 800",
            ));
        }
        Ok(())
    }
}

/// 1-based line of a byte offset.
fn line_at(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The key a TOML error at byte `offset` concerns, as "key [table] name" (or "[[table]]
/// number k, key name" in an array of tables, "key name" at the top): the key written before
/// the last `=` ahead of the offset on its line, else the key the line starts with (an unknown
/// key's error points at the key itself). On a table header, "table [name]"; None on a line
/// without a key.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = &text[start..end];
    if line.trim_start().starts_with('[') {
        // A missing key's error points at its table's header.
        return Some(format!("table {}", line.trim()));
    }
    let head = &text[start..offset];
    let key = match head.rfind('=') {
        Some(eq) => {
            let k = head[..eq].trim_end();
            let from = k
                .char_indices()
                .rev()
                .find(|&(_, c)| !(c.is_alphanumeric() || "_-.\"".contains(c)))
                .map_or(0, |(i, c)| i + c.len_utf8());
            &k[from..]
        }
        None => line[head.len()..].split('=').next().unwrap_or("").trim(),
    };
    let key = key.trim_matches('"');
    if key.is_empty() || key.contains(char::is_whitespace) {
        return None;
    }
    // The table the line is in: the last header above it, counted if it is an array.
    let mut table = None;
    let mut counts: Vec<(String, usize)> = Vec::new();
    for l in text[..start].lines() {
        let t = l.trim();
        if let Some(rest) = t.strip_prefix("[[") {
            let name = rest.split("]]").next().unwrap_or("").trim().to_string();
            let k = match counts.iter_mut().find(|(n, _)| *n == name) {
                Some((_, k)) => {
                    *k += 1;
                    *k
                }
                None => {
                    counts.push((name.clone(), 1));
                    1
                }
            };
            table = Some(format!("[[{name}]] number {k}, key {key}"));
        } else if let Some(rest) = t.strip_prefix('[') {
            let name = rest.split(']').next().unwrap_or("").trim();
            table = Some(format!("key [{name}] {key}"));
        }
    }
    Some(table.unwrap_or_else(|| format!("key {key}")))
}

/// The byte offset of the line that sets `key` in the table whose header starts the line at
/// `offset`, if that line is a header and the key is set in its table.
fn key_line_in_table(text: &str, offset: usize, key: &str) -> Option<usize> {
    let start = text.get(..offset)?.rfind('\n').map_or(0, |i| i + 1);
    let mut lines = text[start..].split_inclusive('\n');
    let mut at = start
        + lines
            .next()
            .filter(|l| l.trim_start().starts_with('['))?
            .len();
    for line in lines {
        let t = line.trim_start();
        if t.starts_with('[') {
            return None;
        }
        if t.split('=').next().is_some_and(|k| k.trim() == key) && t.contains('=') {
            return Some(at + (line.len() - t.len()));
        }
        at += line.len();
    }
    None
}

/// What to do about a TOML or type error, by its message.
fn toml_fix(message: &str) -> String {
    let number = ["expected f64", "expected u8", "expected u32"]
        .iter()
        .any(|t| message.contains(t));
    if message.starts_with("invalid type: string") && number {
        "write a plain number, without quotes or units: lengths are in metres, times in seconds (e.g. dx = 0.05, not \"5 cm\")".into()
    } else if message.starts_with("invalid type") {
        "write the value as the type the message names, e.g. png = true, frames = 10, slope = [0.01, 0] (README.md, \"Scene format\")".into()
    } else if message.starts_with("unknown variant") {
        "use one of the values listed above".into()
    } else if message.starts_with("unknown field") {
        "check the spelling against the keys listed above, or remove the key (README.md, \"Scene format\")".into()
    } else if message.starts_with("missing field") {
        "add the key; README.md, \"Scene format\", shows every table with its keys".into()
    } else {
        "see the scene format in README.md".into()
    }
}

/// "line N, key [table] key" when the key is written in the file, else "key [table] key".
fn place_of(text: &str, table: &str, key: &str) -> String {
    let mut current = String::new();
    for (n, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix('[') {
            current = rest
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
            continue;
        }
        if current == table
            && let Some((k, _)) = t.split_once('=')
            && k.trim() == key
        {
            return format!("line {}, key [{table}] {key}", n + 1);
        }
    }
    format!("key [{table}] {key}")
}

#[cfg(test)]
mod tests {
    use super::*;

    const RITTER: &str = r#"
name = "test"
[terrain]
kind = "flat"
[model]
dx = 0.1
[time]
end = 0.4
[[fluid]]
rectangle = { min = [0, 0], max = [2, 1] }
depth = 1.0
"#;

    fn err_of(text: &str) -> String {
        Scene::parse(text, Path::new("s.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn parses_a_minimal_scene_with_defaults() {
        let s = Scene::parse(RITTER, Path::new("s.toml")).unwrap();
        assert_eq!(s.model.g, 9.81);
        assert_eq!(s.time.frames, 10);
        assert_eq!(s.fluid[0].depth, Some(1.0));
        assert!((s.model.kernel().support() - 0.26).abs() < 1e-15);
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let e = err_of(&RITTER.replace("dx = 0.1", "dx = 0.1\nviscosty = 0.1"));
        assert!(
            e.contains("s.toml") && e.contains("line 7") && e.contains("viscosty"),
            "{e}"
        );
    }

    proptest::proptest! {
        /// The parser never panics: a valid scene cut at a random place, with random bytes
        /// spliced in, either parses or gives an error that names the file. (A stand-in for
        /// `cargo fuzz`, which needs a nightly toolchain; this runs in CI.)
        #[test]
        fn mutated_scenes_parse_or_fail_cleanly(
            cut in 0usize..200,
            len in 0usize..40,
            junk in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..24),
        ) {
            let bytes = RITTER.as_bytes();
            let at = cut.min(bytes.len());
            let end = (at + len).min(bytes.len());
            let mut text = bytes[..at].to_vec();
            text.extend_from_slice(&junk);
            text.extend_from_slice(&bytes[end..]);
            let text = String::from_utf8_lossy(&text);
            if let Err(e) = Scene::parse(&text, Path::new("fuzz.toml")) {
                proptest::prop_assert!(e.to_string().contains("fuzz.toml"), "{}", e);
            }
        }
    }

    #[test]
    fn a_scene_without_water_says_so() {
        let e = err_of("[terrain]\nkind = \"flat\"\n[time]\nend = 1.0\n");
        assert!(
            e.contains("s.toml") && e.contains("no [[fluid]], [[inflow]] or [[source]] table"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_names_the_line() {
        let e = err_of(&RITTER.replace("dx = 0.1", "dx = \"fine\""));
        assert!(e.contains("line 6, key [model] dx"), "{e}");
        assert!(e.contains("without quotes or units"), "{e}");
        let e = err_of(&RITTER.replace("depth = 1.0", "depth = [1]"));
        assert!(e.contains("line 11, [[fluid]] number 1, key depth"), "{e}");
        // In [terrain], selected by `kind`, the error points at the header; the key's
        // own line is found.
        let e = err_of(&RITTER.replace("kind = \"flat\"", "kind = \"flat\"\nslope = 1"));
        assert!(e.contains("line 5, key [terrain] slope"), "{e}");
    }

    #[test]
    fn bad_value_names_the_key_and_line() {
        let e = err_of(&RITTER.replace("dx = 0.1", "dx = -0.1"));
        assert!(e.contains("line 6") && e.contains("[model] dx"), "{e}");
        let e = err_of(&RITTER.replace("depth = 1.0", "depth = 1.0\nlevel = 2.0"));
        assert!(e.contains("[[fluid]] number 1"), "{e}");
    }

    /// Each coefficient that must be ≥ 0 refuses a negative value and NaN, naming its key.
    #[test]
    fn negative_coefficients_are_refused_by_name() {
        for key in [
            "g",
            "viscosity",
            "artificial_viscosity",
            "bore_viscosity",
            "riemann_dissipation",
            "shock_viscosity",
            "repulsion",
        ] {
            for value in ["-0.5", "nan"] {
                let e = err_of(&RITTER.replace("dx = 0.1", &format!("dx = 0.1\n{key} = {value}")));
                assert!(
                    e.contains(&format!("[model] {key}")) && e.contains("must be ≥ 0"),
                    "{key} = {value}: {e}"
                );
            }
        }
    }
}
