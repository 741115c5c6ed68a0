//! Building a simulation from a scene: the terrain, the walls the scene and its DEM describe,
//! the particles of each fluid body, the rest level, the openings and the friction, then
//! generation to a level (F1) so that still water starts flat; and taking up a checkpoint in
//! the same world.
//!
//! Everything here runs once, before the first step; [`crate::sim`] is the running simulation.

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::sim::{BodyVolume, START_CLEARANCE, Simulation, Snapshot, prepare_walls};
use crate::step::{Domain, Stepper};
use crate::world::openings::Openings;
use crate::world::particles::Particles;
use crate::world::rest::{self, RestBody, RestLevel};
use crate::world::walls::Walls;
use crate::world::{fluid, terrain::Terrain, terrain_walls};

/// Shifting coefficient of the relaxation before generation to a level: five times the
/// running default, since at rest it only has to even out the lattice where a wall cut it.
/// With the running 0.02 and 50 sweeps a box rotated 17° started at 1.7e-2 g next to its
/// walls and reached 0.15 g; relaxed at 0.1 it starts at 7e-4 g.
const RELAX_COEFFICIENT: f64 = 0.1;
/// At most this many relaxation sweeps ...
const RELAX_SWEEPS: usize = 300;
/// ... stopping once no particle moves more than this many Δx in a sweep.
const RELAX_SETTLED: f64 = 1e-3;

/// The walls a scene describes, from its `[[wall]]` tables, its `[terrain_walls]` and the
/// NODATA cells of a DEM read with `nodata = "wall"`.
fn scene_walls(scene: &Scene, terrain: &Terrain) -> Result<Option<Walls>> {
    let mut from_terrain: Vec<(_, &str)> = match &scene.terrain_walls {
        Some(spec) => {
            terrain_walls::walls_from_terrain(spec, terrain, scene.model.dx, &scene.path)?
        }
        None => Vec::new(),
    }
    .into_iter()
    .map(|w| (w, "[terrain_walls]"))
    .collect();
    from_terrain.extend(
        terrain_walls::nodata_walls(terrain, scene.model.dx, &scene.path)?
            .into_iter()
            .map(|w| (w, "[terrain] nodata")),
    );
    // Inlets are walls too: water cannot go back out through them, and their mirror
    // completes the neighbourhood of the rows just released.
    from_terrain.extend(
        scene
            .openings()
            .inlets
            .iter()
            .map(|i| (i.wall(), "[[inflow]]")),
    );
    if scene.wall.is_empty() && from_terrain.is_empty() {
        return Ok(None);
    }
    Walls::from_specs_and(
        &scene.wall,
        from_terrain,
        &scene.base_dir,
        &scene.path,
        scene.walls.strict,
    )
    .map(|w| Some(w.simplified(WALL_DETAIL * scene.model.dx)))
}

/// Walls are simplified to this many particle spacings (Douglas–Peucker): finer detail
/// changes no kernel sum by more than its share of the support.
pub const WALL_DETAIL: f64 = 0.05;

/// The scene's openings, with the DEM's edge as an outlet when the bed is a heightmap.
fn scene_openings(scene: &Scene, terrain: &Terrain) -> Openings {
    let mut o = scene.openings();
    o.support = scene.model.model().kernel.support();
    if let Terrain::Grid(hm) = terrain {
        // A periodic axis wraps particles back into its interval and the bed is looked up
        // clamped, so only a non-periodic axis has an edge to leave by (a 1D channel has
        // none across it).
        let m = &scene.model;
        let mut e = hm.extent();
        let open_y = m.periodic_y.is_some() || m.dimensions == 1;
        for (axis, periodic) in [(0, m.periodic_x.is_some()), (1, open_y)] {
            if periodic {
                e[axis] = f64::NEG_INFINITY;
                e[axis + 2] = f64::INFINITY;
            }
        }
        o.terrain_extent = Some(e);
    }
    o
}

/// Per body filled to a level: Σ V of its particles against ∫ (η − b)₊ dA over its region
/// inside the walls, by the midpoint rule on a grid of a quarter spacing (a sixteenth of the
/// particles' cell).
fn body_volumes(scene: &Scene, sim: &Simulation, body_of: &[usize]) -> Vec<BodyVolume> {
    use rayon::prelude::*;
    let p = &sim.particles;
    let m = &scene.model;
    let mut out = Vec::new();
    for (k, body) in scene.fluid.iter().enumerate() {
        let (Some(level), Some((lo, hi))) = (body.level, fluid::bounds(body)) else {
            continue;
        };
        let particles: f64 = (0..p.len())
            .filter(|&i| body_of[p.id[i] as usize] == k)
            .map(|i| p.vol[i])
            .sum();
        let cell = 0.25 * m.dx;
        let nx = ((hi[0] - lo[0]) / cell).ceil().max(1.0) as usize;
        let (ny, cy) = if m.dimensions == 1 {
            (1, 1.0)
        } else {
            let ny = ((hi[1] - lo[1]) / cell).ceil().max(1.0) as usize;
            (ny, (hi[1] - lo[1]) / ny as f64)
        };
        let cx = (hi[0] - lo[0]) / nx as f64;
        let region: f64 = (0..nx * ny)
            .into_par_iter()
            .map(|c| {
                let q = [
                    lo[0] + ((c % nx) as f64 + 0.5) * cx,
                    if m.dimensions == 1 {
                        0.0
                    } else {
                        lo[1] + ((c / nx) as f64 + 0.5) * cy
                    },
                ];
                if let Some(poly) = &body.polygon
                    && body.rectangle.is_none()
                    && !crate::geometry::point_in_ring(poly, q)
                {
                    return 0.0;
                }
                let d =
                    level + body.hump.map_or(0.0, |h| h.at(q)) - sim.terrain.elevation(q[0], q[1]);
                if d <= 0.0 || sim.walls.as_ref().is_some_and(|w| !w.contains(q)) {
                    return 0.0;
                }
                d * cx * cy
            })
            .sum();
        out.push(BodyVolume {
            body: k + 1,
            particles,
            region,
        });
    }
    out
}

/// The scene's rest level and which bodies are at rest (`world::rest`).
fn scene_rest(
    scene: &Scene,
    terrain: &Terrain,
    walls: Option<&Walls>,
) -> (RestLevel, Vec<RestBody>) {
    let m = &scene.model;
    rest::build(
        &scene.fluid,
        m.rest_level,
        terrain,
        walls,
        m.dx,
        m.dimensions,
        [m.periodic_x, m.periodic_y],
    )
}

/// Refuses inlets whose water would enter outside the domain (a chain drawn the wrong way
/// round: water enters on its left) and point sources outside it, instead of releasing
/// water that is removed at once or runs outside the walls.
fn check_openings_inside(scene: &Scene, o: &Openings, walls: Option<&Walls>) -> Result<()> {
    let dx = scene.model.dx;
    let inside = |q: [f64; 2]| {
        let on_terrain = o
            .terrain_extent
            .is_none_or(|e| q[0] >= e[0] && q[0] <= e[2] && q[1] >= e[1] && q[1] <= e[3]);
        on_terrain && walls.is_none_or(|w| w.admits(q, 0.25 * dx))
    };
    let mut inlet = 0;
    for (k, f) in scene.inflow.iter().enumerate() {
        for seg in 0..f.chain.len() - 1 {
            let i = &o.inlets[inlet];
            inlet += 1;
            let front = i.front(0.5 * 0.93 * dx);
            if !inside(front) {
                return Err(Error::input(
                    &scene.path,
                    format!("[[inflow]] number {}, segment {}", k + 1, seg + 1),
                    "water would enter outside the domain (outside the walls or off the DEM): it enters on the left walking along the chain",
                    "reverse the order of the chain's vertices",
                ));
            }
        }
    }
    for (k, s) in o.sources.iter().enumerate() {
        if !inside(s.at) {
            return Err(Error::input(
                &scene.path,
                format!("[[source]] number {}", k + 1),
                "the source lies outside the domain (outside the walls or off the DEM)",
                "move `at` inside the walls and the DEM",
            ));
        }
    }
    Ok(())
}

/// Bed friction from `[model] manning`; a raster is read relative to the scene file and
/// moved to the simulation's `origin`.
fn scene_friction(scene: &Scene, origin: [f64; 2]) -> Result<crate::step::friction::Friction> {
    use crate::step::friction::Friction;
    use crate::step::friction::ManningSpec;
    Ok(match &scene.model.manning {
        None => Friction::None,
        Some(ManningSpec::Uniform(n)) if *n == 0.0 => Friction::None,
        Some(ManningSpec::Uniform(n)) => Friction::Manning(*n),
        Some(ManningSpec::Raster { file }) => {
            let path = if file.is_absolute() {
                file.clone()
            } else {
                scene.base_dir.join(file)
            };
            let mut hm = crate::world::heightmap::Heightmap::from_asc(&path)?;
            let g = hm.origin();
            hm.set_origin([g[0] - origin[0], g[1] - origin[1]]);
            Friction::ManningRaster(hm)
        }
    })
}

/// Refuses fluid body `k` of `scene` when it lies wholly outside a gridded terrain. Beyond
/// its edge a heightmap is continued flat at its edge value, which is right for water that
/// spills a little past the edge, but a body that is nowhere over the grid is almost surely
/// a mistyped coordinate (or a missing `origin`), and would run on a made-up flat bed.
fn off_the_terrain(scene: &Scene, k: usize, terrain: &Terrain, origin: [f64; 2]) -> Result<()> {
    let (Some(e), Some((lo, hi))) = (terrain.extent(), fluid::bounds(&scene.fluid[k])) else {
        return Ok(());
    };
    let apart = |a0: f64, a1: f64, b0: f64, b1: f64| a1 < b0 || a0 > b1;
    // A 1D channel lies on y = 0 whatever the grid's rows: only x counts there.
    let outside = apart(lo[0], hi[0], e[0], e[2])
        || (scene.model.dimensions == 2 && apart(lo[1], hi[1], e[1], e[3]));
    if !outside {
        return Ok(());
    }
    Err(Error::input(
        &scene.path,
        format!("[[fluid]] number {}", k + 1),
        format!(
            "this body (its box is {}) lies wholly outside the heightmap, which covers x from {} to {} and y from {} to {} (m)",
            body_box(&scene.fluid[k], origin),
            e[0] + origin[0],
            e[2] + origin[0],
            e[1] + origin[1],
            e[3] + origin[1]
        ),
        "check the body's coordinates against the DEM's (an .asc places its grid by xllcorner and yllcorner; [terrain] origin moves it)",
    ))
}

/// A fluid body's bounding box in scene coordinates (the body is in the simulation's, whose
/// origin is `origin`), for messages.
fn body_box(body: &crate::world::fluid::FluidSpec, origin: [f64; 2]) -> String {
    match fluid::bounds(body) {
        Some((lo, hi)) => format!(
            "x from {} to {}, y from {} to {}",
            lo[0] + origin[0],
            hi[0] + origin[0],
            lo[1] + origin[1],
            hi[1] + origin[1]
        ),
        None => "empty".into(),
    }
}

impl Simulation {
    /// Builds the world a scene describes: terrain, then particles from each fluid body.
    pub fn from_scene(scene: &Scene) -> Result<Simulation> {
        Simulation::from_scene_with(scene, &mut |_| {})
    }

    /// [`Simulation::from_scene`], calling `progress` with the fraction of generation to a
    /// level done (the one part of building a world that can take long).
    pub fn from_scene_with(scene: &Scene, progress: &mut dyn FnMut(f64)) -> Result<Simulation> {
        let terrain = scene.terrain.build_for_scene(&scene.path)?;
        Simulation::from_scene_over_with(scene, terrain, progress)
    }

    /// Like [`Simulation::from_scene`], over a bed built in code instead of the scene's
    /// `[terrain]` (validation cases and tests use analytic beds this way), in scene
    /// coordinates.
    pub fn from_scene_over(scene: &Scene, terrain: Terrain) -> Result<Simulation> {
        Simulation::from_scene_over_with(scene, terrain, &mut |_| {})
    }

    /// [`Simulation::from_scene_over`] with progress, as [`Simulation::from_scene_with`].
    pub fn from_scene_over_with(
        scene: &Scene,
        terrain: Terrain,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Simulation> {
        let origin = scene.local_origin();
        let terrain = terrain.translated(origin);
        let friction = scene_friction(scene, origin)?;
        let mut sim =
            Simulation::build(&scene.to_local(origin), terrain, friction, origin, progress)?;
        sim.origin = origin;
        Ok(sim)
    }

    /// The world of a scene already in local coordinates.
    /// `origin` is the scene coordinates of the local origin, for messages only.
    fn build(
        scene: &Scene,
        terrain: Terrain,
        friction: crate::step::friction::Friction,
        origin: [f64; 2],
        progress: &mut dyn FnMut(f64),
    ) -> Result<Simulation> {
        let mut particles = Particles::default();
        // Per particle (by id, which is the push order): its body and its lattice depth.
        let mut body_of = Vec::new();
        let mut depth = Vec::new();
        // Per particle: settled to its depth although its body is not at rest.
        let mut settled = Vec::new();
        // The particles of each body, to tell a body the walls leave empty.
        let mut bodies = Vec::new();
        let walls = scene_walls(scene, &terrain)?;
        let (rest, rest_bodies) = scene_rest(scene, &terrain, walls.as_ref());
        let dim = scene.model.dimensions;
        for (k, body) in scene.fluid.iter().enumerate() {
            let before = particles.len();
            off_the_terrain(scene, k, &terrain, origin)?;
            // A body at rest keeps its edges where they are: grading them buys nothing and
            // its finest particles would set the step. A body filled to a level meets the
            // land along its shore, where its depth already tapers to zero: graded, the
            // Olinda reservoir (Δx = 25 m, its first 120 s) took 12× the particles and 16× the
            // wall time, and generation to its level left heights 77 % off (31 % with only
            // the edges deeper than a quarter of its depth graded). So only bodies of a
            // `depth` are graded.
            let others = |q: [f64; 2]| {
                scene
                    .fluid
                    .iter()
                    .enumerate()
                    .any(|(j, f)| j != k && fluid::wets(f, dim, &terrain, q))
            };
            let grading = scene
                .model
                .dry_edges
                .filter(|_| body.depth.is_some() && !rest_bodies.get(k).is_some_and(|r| r.at_rest))
                .map(|edges| {
                    let g = fluid::Grading {
                        edges,
                        others: &others,
                        period: [scene.model.periodic_x, scene.model.periodic_y],
                    };
                    let map =
                        fluid::edge_map(body, scene.model.dx, dim, &terrain, walls.as_ref(), &g);
                    (edges, map)
                });
            if fluid::fill_between(
                body,
                scene.model.dx,
                dim,
                &terrain,
                walls.as_ref(),
                grading.as_ref().map(|(e, m)| (*e, m)),
                &mut particles,
            ) == 0
                && fluid::fill(
                    body,
                    scene.model.dx,
                    scene.model.dimensions,
                    &terrain,
                    &mut Particles::default(),
                ) == 0
            {
                return Err(Error::input(
                    &scene.path,
                    format!("[[fluid]] number {}", k + 1),
                    "this fluid body holds no water: it is empty or entirely above its level",
                    "enlarge the region, raise the level, or lower dx",
                ));
            }
            bodies.push(before..particles.len());
            body_of.resize(particles.len(), k);
            depth.extend_from_slice(&particles.h[before..]);
            // A graded body's levels meet at seams where the sums are a few per cent off its
            // depth (2.1 % on the shipped dam break); its particles a support (2h = 2.6 Δx) or
            // more from a dry edge are settled to their depth below, those nearer keep the taper.
            let clear = 2.0 * scene.model.smoothing_ratio * scene.model.dx;
            settled.extend((before..particles.len()).map(|i| {
                grading.as_ref().is_some_and(|(_, map)| {
                    !map.is_empty() && map.distance([particles.x[i], particles.y[i]]) >= clear
                })
            }));
        }
        // Where bodies of different depths meet, the shallow side's supports are graded up
        // (world::contact); the walls' filter below keeps what it set.
        crate::world::contact::grade(
            &mut particles,
            &body_of,
            scene.model.dx,
            scene.model.contact_band,
        );
        // Particles dropped at the walls are renumbered, so filter their records alike.
        if let Some(w) = &walls {
            let keep: Vec<bool> = (0..particles.len())
                .map(|i| {
                    let p = [particles.x[i], particles.y[i]];
                    w.admits(p, START_CLEARANCE * scene.model.dx)
                })
                .collect();
            // A body the walls clip is meant to be; one they remove entirely is a mistake
            // (coordinates off, or a body on an island), and running without it would hide it.
            if let Some(k) = bodies.iter().position(|r| !keep[r.clone()].contains(&true)) {
                return Err(Error::input(
                    &scene.path,
                    format!("[[fluid]] number {}", k + 1),
                    format!(
                        "no part of this body lies inside the walls, 0.4 dx clear of them (its box is {})",
                        body_box(&scene.fluid[k], origin)
                    ),
                    "move the body inside the domain outline and outside islands, or check the walls' coordinates",
                ));
            }
            fn kept<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
                (0..v.len()).filter(|&i| keep[i]).map(|i| v[i]).collect()
            }
            body_of = kept(&body_of, &keep);
            depth = kept(&depth, &keep);
            settled = kept(&settled, &keep);
        }
        let openings = scene_openings(scene, &terrain);
        check_openings_inside(scene, &openings, walls.as_ref())?;
        let mut model = scene.model.model();
        model.friction = friction;
        let mut sim = Simulation::with_rest(terrain, walls, rest, particles, model)?;
        sim.rest_bodies = rest_bodies;
        sim.fixed_dt = scene.time.dt;
        sim.openings = openings;
        sim.openings.start(sim.particles.len() as u32);
        let fed = !(scene.inflow.is_empty() && scene.source.is_empty());
        if sim.particles.is_empty() && !fed {
            return Err(Error::input(
                &scene.path,
                "[[fluid]]",
                "no fluid lies inside the walls",
                "move the fluid bodies inside the domain outline and outside islands",
            ));
        }
        // Targets (by id): a body at rest is filled so that every height is its depth below
        // the level. A body filled to a level that is not at rest (released at t = 0) is
        // filled so that its heights are those of its water columns, d_i C_i / C̄: the same
        // depth where the neighbourhood is whole, and the smoothed edge where it is cut off,
        // so its open edge is not inflated (Σ V = ∫ (η − b)₊ dA). Other bodies keep V = d A.
        let at_rest: Vec<bool> = sim.rest_bodies.iter().map(|r| r.at_rest).collect();
        let open_level: Vec<bool> = scene
            .fluid
            .iter()
            .zip(&at_rest)
            .map(|(f, &r)| f.level.is_some() && !r)
            .collect();
        let coverage = if open_level.iter().any(|&o| o) {
            let areas: Vec<f64> = {
                let p = &sim.particles;
                (0..p.len())
                    .map(|i| p.vol[i] / depth[p.id[i] as usize])
                    .collect()
            };
            let c = sim.stepper.coverage(&sim.particles, &areas);
            let mut by_id = vec![0.0; c.len()];
            for (i, &ci) in c.iter().enumerate() {
                by_id[sim.particles.id[i] as usize] = ci;
            }
            by_id
        } else {
            Vec::new()
        };
        let full: Vec<f64> = scene
            .fluid
            .iter()
            .map(|f| {
                fluid::full_coverage(
                    f,
                    scene.model.dx,
                    scene.model.dimensions,
                    &sim.model().kernel,
                )
            })
            .collect();
        let mut targets: Vec<f64> = (0..depth.len())
            .map(|id| {
                let k = body_of[id];
                if at_rest[k] || settled[id] {
                    depth[id]
                } else if open_level[k] {
                    depth[id] * coverage[id] / full[k]
                } else {
                    f64::NAN
                }
            })
            .collect();
        if targets.iter().any(|t| t.is_finite()) {
            if sim.walls.is_some()
                && scene.model.shifting > 0.0
                && !sim.model().corrections.balanced()
            {
                // The difference form needs the lattice relaxed against the walls first,
                // keeping each target's surface elevation η = b + d.
                let eta_by_id: Vec<f64> = {
                    let p = &sim.particles;
                    let mut e = vec![0.0; p.len()];
                    for i in 0..p.len() {
                        let id = p.id[i] as usize;
                        e[id] = targets[id] + sim.terrain.elevation(p.x[i], p.y[i]);
                    }
                    e
                };
                // Volumes are settled a sweep at a time alongside: the shifts even out
                // C = Σ A W, which is 1 only where the heights are right, so lattice and
                // volumes converge together instead of each undoing the other.
                for _ in 0..RELAX_SWEEPS {
                    let domain = Domain {
                        terrain: &sim.terrain,
                        walls: sim.walls.as_ref(),
                        rest: &sim.rest,
                    };
                    let moved = sim
                        .stepper
                        .relax(&mut sim.particles, domain, RELAX_COEFFICIENT);
                    let p = &mut sim.particles;
                    for i in 0..p.len() {
                        let id = p.id[i] as usize;
                        let d = eta_by_id[id] - sim.terrain.elevation(p.x[i], p.y[i]);
                        if targets[id].is_finite() && p.h[i] > 0.0 && d > 0.0 {
                            p.vol[i] *= d / p.h[i];
                        }
                    }
                    if moved < RELAX_SETTLED {
                        break;
                    }
                }
                let p = &sim.particles;
                for i in 0..p.len() {
                    let id = p.id[i] as usize;
                    if targets[id].is_finite() {
                        targets[id] = eta_by_id[id] - sim.terrain.elevation(p.x[i], p.y[i]);
                    }
                }
            }
            sim.fill_with(&targets, progress);
        }
        sim.body_volumes = body_volumes(scene, &sim, &body_of);
        let still = !fed
            && !sim.rest_bodies.is_empty()
            && sim.rest_bodies.iter().all(|r| r.at_rest)
            && scene
                .fluid
                .iter()
                .all(|f| f.velocity == [0.0, 0.0] && f.hump.is_none());
        if still {
            sim.watch_still_water();
        }
        Ok(sim)
    }

    /// Takes up a saved state in the world `scene` describes (its terrain and walls; the
    /// fluid bodies are not generated again). The next step is bitwise the step the saved
    /// run would have taken.
    pub fn resume(scene: &Scene, state: Snapshot) -> Result<Simulation> {
        let origin = scene.local_origin();
        let terrain = scene
            .terrain
            .build_for_scene(&scene.path)?
            .translated(origin);
        let scene = &scene.to_local(origin);
        let mut walls = scene_walls(scene, &terrain)?;
        let mut model = scene.model.model();
        model.friction = scene_friction(scene, origin)?;
        let mut openings = scene_openings(scene, &terrain);
        if let Some(w) = &mut walls {
            prepare_walls(w, &model);
        }
        let Snapshot {
            mut particles,
            shift,
            time,
            steps,
            dt_range,
            volume_start,
            runaway_speed,
            generation_mismatch,
            clamped_steps,
            openings: openings_state,
            wall_corrections,
            singular_fallbacks,
            shock_viscosity_max,
            stage_times,
            energy,
            still_speed,
            refine,
            setup,
        } = state;
        let st = &openings_state;
        let (ni, ns) = (openings.inlets.len(), openings.sources.len());
        if st.advanced.len() != ni
            || st.rows.len() != ni
            || st.owed.len() != ns
            || st.released.len() != ns
        {
            return Err(Error::input(
                &scene.path,
                "[[inflow]] / [[source]]",
                "the checkpoint's inlets and sources do not match the scene's",
                "resume with the scene the run was started with",
            ));
        }
        openings.state = openings_state;
        let (rest, rest_bodies) = scene_rest(scene, &terrain, walls.as_ref());
        let domain = Domain {
            terrain: &terrain,
            walls: walls.as_ref(),
            rest: &rest,
        };
        let mut stepper = Stepper::new(model, domain);
        if !stepper.restore(&mut particles, shift) {
            return Err(Error::Numerical(
                "the saved particles are not in cell order, so the state was not saved after \
                 a step; the checkpoint cannot continue the run exactly"
                    .into(),
            ));
        }
        stepper.wall_corrections = wall_corrections;
        stepper.singular_fallbacks = singular_fallbacks;
        stepper.set_shock_viscosity_max(shock_viscosity_max);
        stepper.times = stage_times;
        let refiner = crate::step::refine::Refiner::resumed(stepper.model(), refine);
        Ok(Simulation {
            terrain,
            walls,
            particles,
            stepper,
            time,
            steps,
            dt_min: dt_range[0],
            dt_max: dt_range[1],
            volume_start,
            runaway_speed,
            limit: None,
            generation_mismatch,
            fixed_dt: scene.time.dt,
            clamped_steps,
            origin,
            openings,
            rest,
            rest_bodies,
            fill: setup.fill,
            body_volumes: setup.body_volumes,
            energy,
            still_speed,
            refiner,
        })
    }
}
