//! What a validation run writes: `validation.csv`, `validation.md` and the plots, each
//! written to a temporary name and renamed, so an interrupted run leaves no half file.

use super::{Case, Row};
use std::fmt::Write as _;

/// The observed order of convergence of one case in one mode: the least-squares slope of
/// log L1 against log Δx over its resolutions.
#[derive(Debug, Clone)]
pub struct Order {
    /// The case.
    pub case: Case,
    /// The mode's name.
    pub mode: &'static str,
    /// The slope p of L1 ∝ Δx^p.
    pub order: f64,
    /// How many resolutions it rests on.
    pub points: usize,
}

/// The observed orders, for every (case, mode) with at least two finite, positive errors.
pub fn orders(rows: &[Row]) -> Vec<Order> {
    orders_of(rows, |r| r.l1)
}

/// The observed orders of the error `err` picks from a row (see [`orders`]).
pub fn orders_of(rows: &[Row], err: impl Fn(&Row) -> f64) -> Vec<Order> {
    let mut out = Vec::new();
    for case in Case::ALL {
        let mut modes: Vec<&'static str> = Vec::new();
        for r in rows.iter().filter(|r| r.case == case) {
            if !modes.contains(&r.mode) {
                modes.push(r.mode);
            }
        }
        for mode in modes {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.case == case && r.mode == mode && r.status == "ok")
                .filter(|r| err(r).is_finite() && err(r) > 0.0)
                .map(|r| (r.dx.ln(), err(r).ln()))
                .collect();
            if pts.len() < 2 {
                continue;
            }
            let n = pts.len() as f64;
            let (mx, my) = (
                pts.iter().map(|p| p.0).sum::<f64>() / n,
                pts.iter().map(|p| p.1).sum::<f64>() / n,
            );
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            out.push(Order {
                case,
                mode,
                order: sxy / sxx,
                points: pts.len(),
            });
        }
    }
    out
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6e}")
    } else {
        String::new()
    }
}

fn short(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "–".into()
    }
}

/// The rows as CSV, one line a run.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "case,mode,dx_m,particles,steps,l1,linf,l1_surface,l1_particles,front,contact,centroid,phase_rad,volume_error,wall_s,particle_steps_per_s,status\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},\"{}\"",
            r.case.name(),
            r.mode,
            r.dx,
            r.particles,
            r.steps,
            num(r.l1),
            num(r.linf),
            num(r.l1_surface),
            num(r.l1_particles),
            num(r.front),
            num(r.contact),
            num(r.centroid),
            num(r.phase),
            num(r.volume_error),
            r.wall_s,
            num(r.particle_steps_per_s),
            r.status.replace('"', "'")
        );
    }
    s
}

/// One goal of issue 6: a measured value against a bound, from above or from below.
#[derive(Debug, Clone)]
pub struct Goal {
    /// What is measured, and where.
    pub what: String,
    /// The bound.
    pub bound: f64,
    /// True for a lower bound (an order of convergence), false for an upper one (an error).
    pub at_least: bool,
    /// The measured value; NaN where there is nothing meaningful to measure.
    pub measured: f64,
    /// The bound's unit when it is not a fraction shown in per cent (e.g. "Δx").
    pub unit: &'static str,
}

impl Goal {
    fn at_most(what: impl Into<String>, measured: f64, bound: f64) -> Goal {
        Goal {
            what: what.into(),
            bound,
            at_least: false,
            measured,
            unit: "",
        }
    }

    /// An upper bound in `unit`, shown as a plain number.
    fn at_most_in(what: impl Into<String>, measured: f64, bound: f64, unit: &'static str) -> Goal {
        Goal {
            unit,
            ..Goal::at_most(what, measured, bound)
        }
    }

    fn at_least(what: impl Into<String>, measured: f64, bound: f64) -> Goal {
        Goal {
            at_least: true,
            ..Goal::at_most(what, measured, bound)
        }
    }

    /// True when the measured value is within the bound (never for NaN).
    pub fn met(&self) -> bool {
        if self.at_least {
            self.measured >= self.bound
        } else {
            self.measured <= self.bound
        }
    }

    /// The bound as the report writes it.
    fn target(&self) -> String {
        let (sign, b) = (if self.at_least { "≥" } else { "≤" }, self.bound);
        if !self.unit.is_empty() {
            format!("{sign} {b} {}", self.unit)
        } else if !self.at_least && b >= 1e-3 {
            // Rounded so that 0.007 prints as 0.7, not 0.7000000000000001.
            format!("{sign} {} %", (1e6 * 100.0 * b).round() / 1e6)
        } else {
            format!("{sign} {}", short_bound(b))
        }
    }

    /// By how much a missed goal is missed ("" when met or unmeasured).
    fn miss(&self) -> String {
        if self.met() || !self.measured.is_finite() {
            String::new()
        } else if self.at_least {
            format!(" (short by {:.2})", self.bound - self.measured)
        } else {
            format!(" ({:.1}× the target)", self.measured / self.bound)
        }
    }
}

fn short_bound(b: f64) -> String {
    if b >= 0.1 {
        format!("{b}")
    } else {
        format!("{b:.0e}")
    }
}

/// True when the errors of (Δx, error) points fall at every refinement (the points sorted
/// coarse to fine here).
fn falls_at_every_refinement(points: &mut [(f64, f64)]) -> bool {
    points.sort_by(|a, b| b.0.total_cmp(&a.0));
    points.windows(2).all(|w| w[1].1 < w[0].1)
}

/// The goals for the default mode (issues 6, 14 and 18; Ritter's also for the splitting
/// mode), each against what the rows measured.
pub fn goals(rows: &[Row], ords: &[Order]) -> Vec<Goal> {
    let find = |case: Case, dx: f64| {
        rows.iter()
            .find(|r| r.case == case && r.mode == "default" && (r.dx - dx).abs() < 1e-12)
    };
    let finest = |case: Case| {
        rows.iter()
            .filter(|r| r.case == case && r.mode == "default")
            .min_by(|a, b| a.dx.total_cmp(&b.dx))
    };
    let falls = |case: Case| {
        let mut l1: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.case == case && r.mode == "default" && r.status == "ok")
            .map(|r| (r.dx, r.l1))
            .collect();
        l1.len() >= 2 && falls_at_every_refinement(&mut l1)
    };
    let mut g = Vec::new();
    // Issue 18's goals: the fan within 0.7 % at Δx = 0.05 m, and the 1 %-depth front within
    // 2 Δx of Ritter's at every Δx; the default and the splitting mode.
    for mode in ["default", "refined", "graded", "graded_wide"] {
        for (case, name) in [(Case::Ritter1d, "Ritter 1D"), (Case::Ritter2d, "Ritter 2D")] {
            let runs: Vec<&Row> = rows
                .iter()
                .filter(|r| r.case == case && r.mode == mode && r.status == "ok")
                .collect();
            if let Some(r) = runs.iter().find(|r| (r.dx - 0.05).abs() < 1e-12) {
                g.push(Goal::at_most(
                    format!("{name} ({mode}), Δx = 0.05 m: mean |Δh|/h₀"),
                    r.l1,
                    0.007,
                ));
            }
            if !runs.is_empty() {
                let worst = runs
                    .iter()
                    .map(|r| r.front.abs() / r.dx)
                    .fold(0.0f64, f64::max);
                let mut fronts: Vec<(f64, f64)> =
                    runs.iter().map(|r| (r.dx, r.front.abs())).collect();
                let falls = falls_at_every_refinement(&mut fronts);
                g.push(Goal::at_most_in(
                    format!(
                        "{name} ({mode}): largest |front error| over the resolutions, in Δx{}",
                        if falls {
                            ", falling at every refinement"
                        } else {
                            " (does NOT fall at every refinement)"
                        }
                    ),
                    if falls { worst } else { f64::NAN },
                    2.0,
                    "Δx",
                ));
            }
        }
    }
    for (case, ratio) in [
        (Case::Stoker, "2:1"),
        (Case::Stoker5, "5:1"),
        (Case::Stoker20, "20:1"),
    ] {
        if let Some(r) = finest(case) {
            g.push(Goal::at_most(
                format!(
                    "Stoker {ratio}, Δx = {} m: mean |Δh|/h_l{}",
                    r.dx,
                    if falls(case) {
                        ", falling at every refinement"
                    } else {
                        " (does NOT fall at every refinement)"
                    }
                ),
                if falls(case) { r.l1 } else { f64::NAN },
                0.003,
            ));
            g.push(Goal::at_most(
                format!(
                    "Stoker {ratio}, Δx = {} m: the height error at the contact / h_l",
                    r.dx
                ),
                r.contact,
                0.02,
            ));
        }
    }
    for case in [Case::LakeHump, Case::LakeStep, Case::LakeBumpyWalls] {
        if let Some(r) = finest(case) {
            g.push(Goal::at_most(
                format!("{}, Δx = {} m: max |η − η₀|/η₀", case.name(), r.dx),
                r.linf,
                1e-8,
            ));
        }
    }
    if let Some(r) = finest(Case::Thacker) {
        g.push(Goal::at_most(
            format!("Thacker, Δx = {} m, one period: centroid error / ζ", r.dx),
            r.centroid,
            0.02,
        ));
    }
    if let Some(r) = find(Case::Cylindrical, 0.02) {
        g.push(Goal::at_most(
            "cylindrical, Δx = 0.02 m: front spread before the wall".to_string(),
            r.front,
            0.02,
        ));
    }
    // An order is only meaningful against an analytic reference (not the cylindrical case's
    // axisymmetry) and where the error falls at every refinement (not from a blow-up at a
    // coarse Δx to a settled fine one).
    for o in ords.iter().filter(|o| o.mode == "default" && o.points >= 3) {
        if o.case == Case::Cylindrical {
            continue;
        }
        let mut l1: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.case == o.case && r.mode == "default" && r.status == "ok")
            .map(|r| (r.dx, r.l1))
            .collect();
        // A lake at rest held to round-off has no order: its error is the rounding of the
        // sums, not a discretisation error (its goal is the bound on |η − η₀| above).
        if l1.iter().all(|&(_, e)| e < 1e-10) {
            continue;
        }
        let what = format!("{}: observed order of L1", o.case.name());
        // 0.8 (issue 18): a bore or a dry front bounds the order of L1 by 1.
        if falls_at_every_refinement(&mut l1) {
            g.push(Goal::at_least(what, o.order, 0.8));
        } else {
            g.push(Goal::at_least(
                format!("{what} (the error does not fall at every refinement)"),
                f64::NAN,
                0.8,
            ));
        }
    }
    // The same for the reconstructed surface F2 and for the particles' own heights, where
    // E3's ripple and normalisation between particles do not floor the error (see
    // `cases::line_errors` and `cases::particle_errors`).
    for (of, err) in [
        (
            "the surface F2",
            (|r: &Row| r.l1_surface) as fn(&Row) -> f64,
        ),
        ("the particles' heights", |r: &Row| r.l1_particles),
    ] {
        for o in orders_of(rows, err)
            .iter()
            .filter(|o| o.mode == "default" && o.points >= 3)
        {
            g.push(Goal::at_least(
                format!("{}: observed order of L1 of {of}", o.case.name()),
                o.order,
                0.8,
            ));
        }
    }
    g
}

/// The Markdown report: goals, then per case a table of every run and the observed orders.
pub fn markdown(rows: &[Row], quick: bool) -> String {
    let ords = orders(rows);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# shallows validation report{}\n\nProduced by `shallows validate{}`. Every number below is measured; plots are in this folder.\n",
        if quick { " (quick subset)" } else { "" },
        if quick { " --quick" } else { "" }
    );
    let _ = writeln!(s, "## Goals (default mode)\n");
    let _ = writeln!(s, "| goal | target | measured | met |\n|---|---|---|---|");
    for goal in goals(rows, &ords) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {}{} |",
            goal.what.replace('|', "\\|"),
            goal.target(),
            short(goal.measured),
            if goal.met() { "yes" } else { "no" },
            goal.miss()
        );
    }
    for case in Case::ALL {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.case == case).collect();
        if rs.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "\n## {}\n\nErrors: {}. Front: {}.\n",
            case.name(),
            case.error_meaning(),
            case.front_meaning()
        );
        let _ = writeln!(
            s,
            "| mode | Δx (m) | particles | steps | L1 | L∞ | L1 (F2) | L1 (particles) | front | contact | centroid | phase (rad) | volume | wall (s) | particle-steps/s | status |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in rs {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
                r.mode,
                r.dx,
                r.particles,
                r.steps,
                short(r.l1),
                short(r.linf),
                short(r.l1_surface),
                short(r.l1_particles),
                short(r.front),
                short(r.contact),
                short(r.centroid),
                short(r.phase),
                short(r.volume_error),
                r.wall_s,
                short(r.particle_steps_per_s),
                r.status
            );
        }
        let kinds: [(&str, Vec<Order>); 3] = [
            ("", ords.to_vec()),
            (
                " of the reconstructed surface F2",
                orders_of(rows, |r| r.l1_surface),
            ),
            (
                " of the particles' heights",
                orders_of(rows, |r| r.l1_particles),
            ),
        ];
        for (of, ords) in kinds {
            let os: Vec<String> = ords
                .iter()
                .filter(|o| o.case == case)
                .map(|o| format!("{} {:.2} ({} points)", o.mode, o.order, o.points))
                .collect();
            if !os.is_empty() {
                let _ = writeln!(s, "\nObserved order of L1{of}: {}.", os.join("; "));
            }
        }
    }
    s
}
