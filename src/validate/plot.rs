//! The validation plots, drawn with plotters through its bitmap backend and a bundled font
//! (DejaVu Sans, `assets/fonts/`, Bitstream Vera licence), so they need nothing from the
//! system: depth profiles against the analytic solutions, log-log convergence with the
//! observed orders, and the Pareto front of error against wall time.

use super::{Case, Row, report::Order, report::orders_of};
use crate::error::{Error, Result};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT: &str = "sans-serif";

fn register(path: &Path) -> Result<()> {
    static FONT_OK: OnceLock<bool> = OnceLock::new();
    let ok = *FONT_OK.get_or_init(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        register_font(FONT, FontStyle::Normal, bytes).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(fail(
            path,
            "the bundled font assets/fonts/DejaVuSans.ttf does not parse",
        ))
    }
}

/// Series colours: Okabe and Ito's colour-blind-safe set (less its black, which draws the
/// exact solutions, and its yellow, too pale on white), then nine more, so that the fifteen
/// modes a case can run (the correction modes, the front and bore measures and the wall
/// variants) each have their own.
fn colour(k: usize) -> RGBColor {
    const C: [RGBColor; 15] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(166, 86, 40),
        RGBColor(110, 110, 110),
        RGBColor(117, 112, 179),
        RGBColor(153, 0, 0),
        RGBColor(128, 128, 0),
        RGBColor(200, 0, 200),
        RGBColor(0, 128, 128),
        RGBColor(60, 200, 60),
        RGBColor(0, 0, 128),
    ];
    C[k % C.len()]
}

/// The colour of a mode: by its place among all the suite's modes ([`super::modes`], then
/// [`super::wall_variants`]), so that a mode keeps its colour in every plot and panel.
fn mode_colour(name: &str) -> RGBColor {
    let k = super::modes()
        .into_iter()
        .chain(super::wall_variants())
        .position(|m| m.name == name);
    // A mode outside the suite (none is plotted) takes the colour after the suite's.
    colour(k.unwrap_or(super::modes().len() + super::wall_variants().len()))
}

fn fail(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the plot: {e}")),
    )
}

/// Modes in the order they first appear.
fn modes_of<'a>(rows: impl Iterator<Item = &'a Row>) -> Vec<&'static str> {
    let mut m = Vec::new();
    for r in rows {
        if !m.contains(&r.mode) {
            m.push(r.mode);
        }
    }
    m
}

/// Writes every plot into `dir`; returns their paths.
pub fn all(rows: &[Row], ords: &[Order], dir: &Path) -> Result<Vec<PathBuf>> {
    register(dir)?;
    let mut out = Vec::new();
    for case in Case::ALL {
        if case == Case::LakeBumpyWalls {
            continue; // a 2D field: its numbers are in the report
        }
        let path = dir.join(format!("profile_{}.png", case.name()));
        if profile(rows, case, &path)? {
            out.push(path);
        }
    }
    let l1 = |r: &Row| r.l1;
    let path = dir.join("convergence.png");
    log_panels(rows, ords, &path, false, (l1, "mean depth error L1"))?;
    out.push(path);
    // The particles' own heights, without E3's ripple and lattice normalisation between
    // particles (`cases::particle_errors`): Ritter and Stoker only.
    let particles = |r: &Row| r.l1_particles;
    let path = dir.join("convergence_particles.png");
    let what = "mean error L1 of the particles' own heights";
    log_panels(
        rows,
        &orders_of(rows, particles),
        &path,
        false,
        (particles, what),
    )?;
    out.push(path);
    let path = dir.join("pareto.png");
    log_panels(rows, ords, &path, true, (l1, "mean depth error L1"))?;
    out.push(path);
    Ok(out)
}

/// Depth profiles of each mode at its finest resolution, with the analytic solution.
/// Returns false when no run of the case has a profile.
fn profile(rows: &[Row], case: Case, path: &Path) -> Result<bool> {
    let rs: Vec<&Row> = rows
        .iter()
        .filter(|r| r.case == case && !r.profile.is_empty())
        .collect();
    if rs.is_empty() {
        return Ok(false);
    }
    let finest: Vec<&Row> = modes_of(rs.iter().copied())
        .into_iter()
        .filter_map(|m| {
            rs.iter()
                .filter(|r| r.mode == m)
                .min_by(|a, b| a.dx.total_cmp(&b.dx))
                .copied()
        })
        .collect();
    let pts = finest.iter().flat_map(|r| r.profile.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        for &v in &p[1..] {
            if v.is_finite() {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
        }
    }
    let pad = 0.05 * (y1 - y0).max(1e-9);
    let (what, reference) = match case {
        Case::LakeHump | Case::LakeStep => ("surface η (m)", "η₀"),
        Case::Cylindrical => ("depth h (m) at angle 0", "azimuthal mean (default)"),
        _ => ("depth h (m)", "analytic"),
    };
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: each mode at its finest Δx", case.name()),
            (FONT, 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| fail(path, e))?;
    chart
        .configure_mesh()
        .x_desc(if case == Case::Cylindrical {
            "r (m)"
        } else {
            "x (m)"
        })
        .y_desc(what)
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| fail(path, e))?;
    let exact = finest
        .iter()
        .find(|r| r.mode == "default")
        .unwrap_or(&finest[0]);
    chart
        .draw_series(LineSeries::new(
            exact.profile.iter().map(|p| (p[0], p[2])),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| fail(path, e))?
        .label(reference)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for r in finest {
        let c = mode_colour(r.mode);
        chart
            .draw_series(LineSeries::new(
                r.profile.iter().map(|p| (p[0], p[1])),
                c.stroke_width(1),
            ))
            .map_err(|e| fail(path, e))?
            .label(format!("{} (Δx = {})", r.mode, r.dx))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| fail(path, e))?;
    root.present().map_err(|e| fail(path, e))?;
    Ok(true)
}

/// One panel a case, log-log, one curve a mode: L1 against Δx (convergence, the legend
/// giving each observed order), or L1 against wall time (the Pareto front: down and left is
/// better).
fn log_panels(
    rows: &[Row],
    ords: &[Order],
    path: &Path,
    pareto: bool,
    (err, what): (fn(&Row) -> f64, &str),
) -> Result<()> {
    let root = BitMapBackend::new(path, (1600, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(path, e))?;
    let title = if pareto {
        format!("Pareto front: {what} against wall time")
    } else {
        format!("Convergence: {what} against particle spacing")
    };
    let (top, body) = root.split_vertically(40);
    top.titled(&title, (FONT, 24)).map_err(|e| fail(path, e))?;
    let panels = body.split_evenly((2, 4));
    for (panel, case) in panels.iter().zip(Case::ALL) {
        let rs: Vec<&Row> = rows
            .iter()
            .filter(|r| r.case == case && r.status == "ok" && err(r).is_finite() && err(r) > 0.0)
            .collect();
        let x = |r: &Row| if pareto { r.wall_s.max(1e-3) } else { r.dx };
        if rs.is_empty() {
            panel
                .titled(case.name(), (FONT, 18))
                .map_err(|e| fail(path, e))?;
            continue;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for r in &rs {
            x0 = x0.min(x(r));
            x1 = x1.max(x(r));
            y0 = y0.min(err(r));
            y1 = y1.max(err(r));
        }
        let (x0, x1, y0, y1) = (x0 / 1.5, x1 * 1.5, y0 / 2.0, y1 * 2.0);
        let mut chart = ChartBuilder::on(panel)
            .caption(case.name(), (FONT, 18))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| fail(path, e))?;
        chart
            .configure_mesh()
            .x_desc(if pareto { "wall time (s)" } else { "Δx (m)" })
            .y_desc("L1")
            .x_labels(4)
            .y_labels(5)
            .label_style((FONT, 12))
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(|e| fail(path, e))?;
        for mode in modes_of(rs.iter().copied()) {
            let c = mode_colour(mode);
            let mut pts: Vec<(f64, f64)> = rs
                .iter()
                .filter(|r| r.mode == mode)
                .map(|r| (x(r), err(r)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let label = match ords.iter().find(|o| o.case == case && o.mode == mode) {
                Some(o) if !pareto => format!("{mode}: order {:.2}", o.order),
                _ => mode.to_string(),
            };
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| fail(path, e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(|e| fail(path, e))?;
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 11))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(path, e))?;
    }
    root.present().map_err(|e| fail(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    /// No two of the suite's modes share a colour, so each has one in every plot.
    #[test]
    fn every_mode_has_its_own_colour() {
        let jobs = super::super::suite(false);
        let modes: BTreeSet<&str> = jobs.iter().map(|j| j.mode.name).collect();
        let colours: BTreeSet<(u8, u8, u8)> = modes
            .iter()
            .map(|m| {
                let c = mode_colour(m);
                (c.0, c.1, c.2)
            })
            .collect();
        assert_eq!(colours.len(), modes.len(), "{} modes", modes.len());
        assert_eq!(mode_colour("default"), colour(0));
    }
}
