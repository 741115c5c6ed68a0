//! What a validation run writes: `validation.csv`, `validation.md` and the plots, each
//! written to a temporary name and renamed, so an interrupted run leaves no half file.

use super::{Case, Row, plot};
use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
                .filter(|r| r.l1.is_finite() && r.l1 > 0.0)
                .map(|r| (r.dx.ln(), r.l1.ln()))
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
        "case,mode,dx_m,particles,steps,l1,linf,front,centroid,phase_rad,volume_error,wall_s,particle_steps_per_s,status\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{:.3},{},\"{}\"",
            r.case.name(),
            r.mode,
            r.dx,
            r.particles,
            r.steps,
            num(r.l1),
            num(r.linf),
            num(r.front),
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

/// The goals of issue 6 for the default mode, each against what the rows measured.
pub fn goals(rows: &[Row], ords: &[Order]) -> Vec<(String, String, f64, f64, bool)> {
    let find = |case: Case, dx: f64| {
        rows.iter()
            .find(|r| r.case == case && r.mode == "default" && (r.dx - dx).abs() < 1e-12)
    };
    let finest = |case: Case| {
        rows.iter()
            .filter(|r| r.case == case && r.mode == "default")
            .min_by(|a, b| a.dx.total_cmp(&b.dx))
    };
    let mut g = Vec::new();
    if let Some(r) = find(Case::Ritter1d, 0.05) {
        g.push((
            "Ritter 1D, Δx = 0.05 m: mean |Δh|/h₀".into(),
            "≤ 0.7 %".into(),
            r.l1,
            0.007,
            r.l1 <= 0.007,
        ));
    }
    if let Some(r) = find(Case::Ritter2d, 0.05) {
        g.push((
            "Ritter 2D, Δx = 0.05 m: mean |Δh|/h₀".into(),
            "≤ 0.7 %".into(),
            r.l1,
            0.007,
            r.l1 <= 0.007,
        ));
    }
    if let Some(r) = finest(Case::Stoker) {
        g.push((
            format!("Stoker, Δx = {} m: mean |Δh|/h_l", r.dx),
            "≤ 0.3 %".into(),
            r.l1,
            0.003,
            r.l1 <= 0.003,
        ));
    }
    for case in [Case::LakeHump, Case::LakeStep, Case::LakeBumpyWalls] {
        if let Some(r) = finest(case) {
            g.push((
                format!("{}, Δx = {} m: max |η − η₀|/η₀", case.name(), r.dx),
                "≤ 1e-4".into(),
                r.linf,
                1e-4,
                r.linf <= 1e-4,
            ));
        }
    }
    if let Some(r) = finest(Case::Thacker) {
        g.push((
            format!("Thacker, Δx = {} m, one period: centroid error / ζ", r.dx),
            "≤ 2 %".into(),
            r.centroid,
            0.02,
            r.centroid <= 0.02,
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
        l1.sort_by(|a, b| b.0.total_cmp(&a.0));
        let monotone = l1.windows(2).all(|w| w[1].1 < w[0].1);
        let what = format!("{}: observed order of L1", o.case.name());
        if monotone {
            g.push((what, "≥ 1".into(), o.order, 1.0, o.order >= 1.0));
        } else {
            g.push((
                format!("{what} (the error does not fall at every refinement)"),
                "≥ 1".into(),
                f64::NAN,
                1.0,
                false,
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
    for (what, target, v, bound, ok) in goals(rows, &ords) {
        let miss = if ok || !v.is_finite() {
            String::new()
        } else if bound > 0.0 && what.contains("order") {
            format!(" (short by {:.2})", bound - v)
        } else {
            format!(" ({:.1}× the target)", v / bound)
        };
        let what = what.replace('|', "\\|");
        let _ = writeln!(
            s,
            "| {what} | {target} | {} | {}{miss} |",
            short(v),
            if ok { "yes" } else { "no" }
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
            "| mode | Δx (m) | particles | steps | L1 | L∞ | front | centroid | phase (rad) | volume | wall (s) | particle-steps/s | status |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in rs {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
                r.mode,
                r.dx,
                r.particles,
                r.steps,
                short(r.l1),
                short(r.linf),
                short(r.front),
                short(r.centroid),
                short(r.phase),
                short(r.volume_error),
                r.wall_s,
                short(r.particle_steps_per_s),
                r.status
            );
        }
        let os: Vec<String> = ords
            .iter()
            .filter(|o| o.case == case)
            .map(|o| format!("{} {:.2} ({} points)", o.mode, o.order, o.points))
            .collect();
        if !os.is_empty() {
            let _ = writeln!(s, "\nObserved order of L1: {}.", os.join("; "));
        }
    }
    s
}

fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Error::io(path, e))
}

/// Writes validation.csv, validation.md and the PNG plots into `dir`; returns the paths.
pub fn write_all(rows: &[Row], quick: bool, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut written = Vec::new();
    let csv_path = dir.join("validation.csv");
    atomic_write(&csv_path, csv(rows).as_bytes())?;
    written.push(csv_path);
    let md_path = dir.join("validation.md");
    atomic_write(&md_path, markdown(rows, quick).as_bytes())?;
    written.push(md_path);
    written.extend(plot::all(rows, &orders(rows), dir)?);
    Ok(written)
}
