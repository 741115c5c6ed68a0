//! Top-down rendering of terrain and water-depth rasters into RGB frames.
//!
//! Everything here works in SI units: lengths, elevations and depths in metres (m),
//! time in seconds (s). The output is an 8-bit sRGB [`image::RgbImage`] that can be
//! written as PNG with `img.save("frame.png")`.
//!
//! Layout of a frame produced by [`render_top_down`]:
//!
//! ```text
//! +--------------------------------------------+
//! | title                                       |
//! | +----------------------+   t = 0.400 s      |
//! | |                      |   depth (m)        |
//! | |   map (north up)     |   [colour bar] 1.00|
//! | |                      |   [          ] 0.50|
//! | +----------------------+   [          ] 0.00|
//! | |-----| 1 m                        ^N        |
//! +--------------------------------------------+
//! ```
//!
//! Text uses the bitmap font of [`super::bitmap`].

use image::{Rgb, RgbImage};

use super::bitmap::{ADVANCE, GLYPH_H, draw_text, fill_rect, fit_text, stroke_rect, text_size};

/// A regular raster: `values[j * nx + i]` is the sample at the CENTRE of cell (i, j),
/// `x = origin[0] + (i + 0.5) * cell`, `y = origin[1] + (j + 0.5) * cell`; row j = 0 is the SOUTH edge.
///
/// `origin` is the south-west corner of the raster and `cell` the cell edge length, both in
/// metres; the raster covers `nx * cell` by `ny * cell` metres. The unit of `values` depends on
/// the use (metres for elevation and depth; dimensionless for [`hillshade`]). NaN means "no data".
///
/// The fields are public, so a `Field` may be inconsistent (for example a `values` vector shorter
/// than `nx * ny`, or a non-positive `cell`); every function in this module tolerates that:
/// missing samples read as NaN and an unusable `cell` or `origin` is treated as 1 m or 0 m.
#[derive(Debug, Clone)]
pub struct Field {
    /// Number of cells west to east.
    pub nx: usize,
    /// Number of cells south to north.
    pub ny: usize,
    /// World coordinates (x east, y north) of the south-west corner of cell (0, 0), in metres.
    pub origin: [f64; 2],
    /// Cell edge length in metres (square cells), > 0.
    pub cell: f64,
    /// Row-major samples, south row first: `values[j * nx + i]`.
    pub values: Vec<f64>,
}

impl Field {
    /// A raster of `nx` by `ny` cells of edge `cell` metres whose south-west corner is at
    /// `origin` (metres), with every sample set to `fill`.
    pub fn new(nx: usize, ny: usize, origin: [f64; 2], cell: f64, fill: f64) -> Field {
        Field {
            nx,
            ny,
            origin,
            cell,
            values: vec![fill; nx.saturating_mul(ny)],
        }
    }

    /// The sample at the centre of cell (i, j) (`values[j * nx + i]`), or NaN when (i, j) is
    /// outside the raster or `values` is too short. Never panics.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if i >= self.nx || j >= self.ny {
            return f64::NAN;
        }
        j.checked_mul(self.nx)
            .and_then(|k| k.checked_add(i))
            .and_then(|k| self.values.get(k))
            .copied()
            .unwrap_or(f64::NAN)
    }

    fn has_cells(&self) -> bool {
        self.nx > 0 && self.ny > 0
    }

    /// Sanitised (origin x, origin y, cell) in metres.
    fn geometry(&self) -> (f64, f64, f64) {
        let finite_or = |v: f64, d: f64| if v.is_finite() { v } else { d };
        let cell = if self.cell.is_finite() && self.cell > 0.0 {
            self.cell
        } else {
            1.0
        };
        (
            finite_or(self.origin[0], 0.0),
            finite_or(self.origin[1], 0.0),
            cell,
        )
    }

    /// Bilinear sample at world point (x, y) in metres. Inside the outer half cell the edge
    /// value is held; outside the raster the result is NaN. Non-finite samples are skipped
    /// (weights renormalised) unless the nearest sample is itself non-finite, in which case the
    /// result is NaN, so no-data areas keep crisp edges.
    fn sample(&self, x: f64, y: f64) -> f64 {
        if !self.has_cells() {
            return f64::NAN;
        }
        let (ox, oy, cell) = self.geometry();
        let (nxf, nyf) = (self.nx as f64, self.ny as f64);
        let u = (x - ox) / cell - 0.5;
        let v = (y - oy) / cell - 0.5;
        const SLACK: f64 = 1e-6;
        if !(u >= -0.5 - SLACK
            && u <= nxf - 0.5 + SLACK
            && v >= -0.5 - SLACK
            && v <= nyf - 0.5 + SLACK)
        {
            return f64::NAN;
        }
        let u = u.clamp(0.0, nxf - 1.0);
        let v = v.clamp(0.0, nyf - 1.0);
        let i0 = (u.floor() as usize).min(self.nx - 1);
        let j0 = (v.floor() as usize).min(self.ny - 1);
        let i1 = (i0 + 1).min(self.nx - 1);
        let j1 = (j0 + 1).min(self.ny - 1);
        let fu = (u - i0 as f64).clamp(0.0, 1.0);
        let fv = (v - j0 as f64).clamp(0.0, 1.0);
        let corners = [
            (self.get(i0, j0), (1.0 - fu) * (1.0 - fv)),
            (self.get(i1, j0), fu * (1.0 - fv)),
            (self.get(i0, j1), (1.0 - fu) * fv),
            (self.get(i1, j1), fu * fv),
        ];
        let nearest =
            corners.iter().fold(
                (f64::NAN, -1.0),
                |best, &(val, w)| if w > best.1 { (val, w) } else { best },
            );
        if !nearest.0.is_finite() {
            return f64::NAN;
        }
        let (mut sum, mut wsum) = (0.0, 0.0);
        for (val, w) in corners {
            if val.is_finite() {
                sum += val * w;
                wsum += w;
            }
        }
        if wsum > 0.0 { sum / wsum } else { nearest.0 }
    }

    /// (min, max) over the finite samples, if any.
    pub fn finite_range(&self) -> Option<(f64, f64)> {
        let n = self.nx.saturating_mul(self.ny).min(self.values.len());
        self.values[..n]
            .iter()
            .filter(|v| v.is_finite())
            .fold(None, |acc, &v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }
}

/// What one top-down frame shows.
pub struct TopDown<'a> {
    /// Terrain elevation b in metres. Its grid defines the map extent. NaN = no data (grey).
    pub bed: &'a Field,
    /// Water depth h in metres, on the same grid as `bed` (another grid is sampled by world
    /// position). A sample `<= dry_depth`, or NaN, is dry.
    pub depth: &'a Field,
    /// Simulation time in seconds, shown as "t = 0.400 s".
    pub time: f64,
    /// Depth in metres mapped to the top (darkest) end of the colour map, > 0. If it is not a
    /// positive finite number, the largest finite depth is used (or 1 m if there is none).
    pub depth_scale: f64,
    /// Depth in metres at or below which a pixel shows bare terrain (negative or NaN = 0).
    pub dry_depth: f64,
    /// Drawn top-left above the map, e.g. the scene name (ASCII; other characters show as a box).
    pub title: &'a str,
    /// Optional particle positions (x, y) in metres to overlay as dots (debug view); empty = none.
    pub points: &'a [[f64; 2]],
    /// Walls to draw as dark lines: each a list of vertices (m) and whether it closes.
    pub walls: &'a [(&'a [[f64; 2]], bool)],
}

/// Colour of walls drawn over the map.
const WALL_COLOUR: [u8; 3] = [40, 20, 10];

/// Sun azimuth, degrees clockwise from north (315 = north-west).
const SUN_AZIMUTH_DEG: f64 = 315.0;
/// Sun altitude above the horizon, degrees.
const SUN_ALTITUDE_DEG: f64 = 45.0;

/// Hillshade of the bed in [0, 1] (sun azimuth 315 deg, altitude 45 deg), using the raster's
/// cell size (metres) so slopes are true: a flat bed gives sin(45 deg) = 0.7071 everywhere.
///
/// Slopes come from Horn's 3x3 weighted differences; at the raster edge the edge row/column is
/// replicated (one-sided differences). Non-finite neighbours are replaced by the centre value,
/// a non-finite centre gives NaN. The result has the same grid (nx, ny, origin, cell) as `bed`.
pub fn hillshade(bed: &Field) -> Field {
    let (nx, ny) = (bed.nx, bed.ny);
    let mut out = Field {
        nx,
        ny,
        origin: bed.origin,
        cell: bed.cell,
        values: Vec::new(),
    };
    if nx == 0 || ny == 0 {
        return out;
    }
    out.values.reserve(nx.saturating_mul(ny));
    let (_, _, cell) = bed.geometry();
    let az = SUN_AZIMUTH_DEG.to_radians();
    let alt = SUN_ALTITUDE_DEG.to_radians();
    // Unit vector towards the sun: x east, y north, z up.
    let sun = [az.sin() * alt.cos(), az.cos() * alt.cos(), alt.sin()];
    for j in 0..ny {
        let (jm, jp) = (j.saturating_sub(1), (j + 1).min(ny - 1));
        for i in 0..nx {
            let zc = bed.get(i, j);
            if !zc.is_finite() {
                out.values.push(f64::NAN);
                continue;
            }
            let z = |ii: usize, jj: usize| {
                let v = bed.get(ii, jj);
                if v.is_finite() { v } else { zc }
            };
            let (im, ip) = (i.saturating_sub(1), (i + 1).min(nx - 1));
            let dzdx = if ip > im {
                let d =
                    (z(ip, jm) - z(im, jm)) + 2.0 * (z(ip, j) - z(im, j)) + (z(ip, jp) - z(im, jp));
                d / (4.0 * (ip - im) as f64 * cell)
            } else {
                0.0
            };
            let dzdy = if jp > jm {
                let d =
                    (z(im, jp) - z(im, jm)) + 2.0 * (z(i, jp) - z(i, jm)) + (z(ip, jp) - z(ip, jm));
                d / (4.0 * (jp - jm) as f64 * cell)
            } else {
                0.0
            };
            // Surface normal (-dz/dx, -dz/dy, 1) / |.| dotted with the sun direction.
            let norm = (dzdx * dzdx + dzdy * dzdy + 1.0).sqrt();
            let shade = (-dzdx * sun[0] - dzdy * sun[1] + sun[2]) / norm;
            out.values.push(if shade.is_finite() {
                shade.clamp(0.0, 1.0)
            } else {
                0.0
            });
        }
    }
    out
}

/// The colour map used for depth, t in [0, 1] -> sRGB (t outside is clamped, NaN = 0).
///
/// A blue sequential map defined by four control points in OKLCh (lightness, chroma, hue),
/// interpolated piecewise linearly in that perceptual space: lightness falls linearly from
/// 0.95 (pale cyan, shallow) to 0.32 (deep blue), so luminance decreases monotonically with t.
pub fn depth_colour(t: f64) -> [u8; 3] {
    // (OKLab lightness, chroma, hue in degrees)
    const STOPS: [[f64; 3]; 4] = [
        [0.95, 0.045, 200.0],
        [0.74, 0.100, 225.0],
        [0.53, 0.130, 248.0],
        [0.32, 0.120, 264.0],
    ];
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let lerp = |a: f64, b: f64| a + (b - a) * f;
    let (l, c, h) = (
        lerp(STOPS[k][0], STOPS[k + 1][0]),
        lerp(STOPS[k][1], STOPS[k + 1][1]),
        lerp(STOPS[k][2], STOPS[k + 1][2]).to_radians(),
    );
    let lin = oklab_to_linear_srgb(l, c * h.cos(), c * h.sin());
    lin.map(|v| (encode_srgb(v.clamp(0.0, 1.0)) * 255.0).round() as u8)
}

/// OKLab (L, a, b) to linear-light sRGB (unclamped).
fn oklab_to_linear_srgb(l: f64, a: f64, b: f64) -> [f64; 3] {
    let l_ = l + 0.396_337_777_4 * a + 0.215_803_757_3 * b;
    let m_ = l - 0.105_561_345_8 * a - 0.063_854_172_8 * b;
    let s_ = l - 0.089_484_177_5 * a - 1.291_485_548_0 * b;
    let (l3, m3, s3) = (l_ * l_ * l_, m_ * m_ * m_, s_ * s_ * s_);
    [
        4.076_741_662_1 * l3 - 3.307_711_591_3 * m3 + 0.230_969_929_2 * s3,
        -1.268_438_004_6 * l3 + 2.609_757_401_1 * m3 - 0.341_319_396_5 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_614_7 * m3 + 1.707_614_701_0 * s3,
    ]
}

/// Linear-light [0, 1] to the sRGB transfer curve [0, 1].
fn encode_srgb(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB transfer curve [0, 1] to linear light [0, 1].
#[cfg(test)]
fn decode_srgb(v: f64) -> f64 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

// ---------------------------------------------------------------------------------------------
// Frame rendering
// ---------------------------------------------------------------------------------------------

const BACKGROUND: [u8; 3] = [246, 245, 241];
const INK: [u8; 3] = [28, 28, 32];
const FRAME: [u8; 3] = [70, 70, 76];
const POINT_COLOUR: [u8; 3] = [236, 84, 32];

/// Smallest map side (longer side), in pixels.
const MIN_MAP_PX: u32 = 64;
/// Largest map side (longer side), in pixels; with the legend the frame stays near 4096 px.
const MAX_MAP_PX: u32 = 3500;

/// Map size in pixels for a raster of nx by ny cells: the longer side is
/// max(min_map_px, cells on that side), clamped to [MIN_MAP_PX, MAX_MAP_PX]; the shorter side
/// keeps the aspect ratio (at least 1 px).
fn map_size(nx: usize, ny: usize, min_map_px: u32) -> (u32, u32) {
    let long_cells = nx.max(ny).max(1);
    let long_px = min_map_px
        .max(u32::try_from(long_cells).unwrap_or(u32::MAX))
        .clamp(MIN_MAP_PX, MAX_MAP_PX);
    let ppc = f64::from(long_px) / long_cells as f64;
    let side = |n: usize| ((n as f64 * ppc).round() as u32).clamp(1, MAX_MAP_PX);
    (side(nx.max(1)), side(ny.max(1)))
}

/// Pixel layout of a frame.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Text scale (font pixel size).
    s: u32,
    map_x: u32,
    map_y: u32,
    map_w: u32,
    map_h: u32,
    legend_x: u32,
    bar_top: u32,
    bar_w: u32,
    bar_h: u32,
    /// Top of the scale-bar row under the map.
    scale_y: u32,
    width: u32,
    height: u32,
}

impl Layout {
    fn new(map_w: u32, map_h: u32) -> Layout {
        let s = ((f64::from(map_w.max(map_h)) / 300.0).round() as u32).clamp(1, 5);
        let m = 6 * s; // margin
        let line = GLYPH_H as u32 * s; // text line height
        let map_x = m;
        let map_y = m + line + m;
        let legend_x = map_x + map_w + 2 * m;
        let legend_w = 16 * ADVANCE as u32 * s;
        // Time and "depth (m)" lines, then half a label of headroom above the top tick.
        let bar_top = map_y + 2 * (line + m) + 4 * s;
        let bar_h = (map_y + map_h).saturating_sub(bar_top + 4 * s).max(40 * s);
        let legend_bottom = bar_top + bar_h + 4 * s;
        let scale_y = map_y + map_h + m;
        let content_bottom = (scale_y + line).max(legend_bottom);
        Layout {
            s,
            map_x,
            map_y,
            map_w,
            map_h,
            legend_x,
            bar_top,
            bar_w: 14 * s,
            bar_h,
            scale_y,
            width: legend_x + legend_w + m,
            height: content_bottom + m,
        }
    }
}

/// Gentle hypsometric tint, t in [0, 1] (bed min..max) -> sRGB in [0, 1]:
/// muted green, olive, brown, light grey.
fn terrain_tint(t: f64) -> [f64; 3] {
    const STOPS: [(f64, [f64; 3]); 4] = [
        (0.0, [0.45, 0.58, 0.37]),
        (0.35, [0.60, 0.63, 0.43]),
        (0.7, [0.64, 0.54, 0.41]),
        (1.0, [0.83, 0.81, 0.78]),
    ];
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    for w in STOPS.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            let f = (t - t0) / (t1 - t0);
            return [0, 1, 2].map(|k| c0[k] + (c1[k] - c0[k]) * f);
        }
    }
    STOPS[STOPS.len() - 1].1
}

/// Hillshade relative to a flat bed (flat = 1), NaN = flat.
fn relative_shade(hs: f64) -> f64 {
    if hs.is_finite() {
        hs / SUN_ALTITUDE_DEG.to_radians().sin()
    } else {
        1.0
    }
}

/// Colour of bare terrain of elevation `b` (finite) and hillshade `hs`, sRGB in [0, 1].
pub fn terrain_colour(b: f64, hs: f64, range: (f64, f64)) -> [f64; 3] {
    let (lo, hi) = range;
    let t = if hi > lo { (b - lo) / (hi - lo) } else { 0.5 };
    let f = 0.3 + 0.7 * relative_shade(hs);
    terrain_tint(t).map(|c| (c * f).clamp(0.0, 1.0))
}

/// "No data" colour: neutral grey with faint diagonal hatching.
fn no_data_colour(px: u32, py: u32, s: u32) -> [f64; 3] {
    let v = if ((px + py) / (3 * s)).is_multiple_of(3) {
        0.52
    } else {
        0.58
    };
    [v; 3]
}

/// Water opacity for depth `h` above the dry threshold: thin films are semi-transparent and
/// opacity rises quickly to nearly opaque by about a quarter of the colour scale.
fn water_alpha(h: f64, dry: f64, scale: f64) -> f64 {
    let excess = ((h - dry) / scale).max(0.0);
    0.35 + 0.6 * (1.0 - (-excess / 0.08).exp())
}

/// Depth raster prepared for shoreline-aware interpolation, on the depth grid.
///
/// Wet cells (h > dry) keep their depth. A dry cell next to wet cells gets a "signed depth":
/// dry + (mean water-surface elevation b + h of its wet neighbours - its own bed), capped at its
/// own depth (or 0) so it stays dry. Bilinear interpolation of this field puts the shoreline
/// where the extended water surface meets the terrain, instead of drawing cell-shaped steps
/// whenever depth is clipped at zero. Only done when `bed` and `depth` share a grid; otherwise
/// the raw depth is used.
fn shoreline_depth(bed: &Field, depth: &Field, dry: f64) -> Option<Field> {
    let same_grid = bed.nx == depth.nx && bed.ny == depth.ny && bed.geometry() == depth.geometry();
    if !same_grid || !depth.has_cells() {
        return None;
    }
    let (nx, ny) = (depth.nx, depth.ny);
    let wet = |i: usize, j: usize| depth.get(i, j) > dry;
    let mut out = Field {
        nx,
        ny,
        origin: depth.origin,
        cell: depth.cell,
        values: Vec::with_capacity(nx.saturating_mul(ny)),
    };
    for j in 0..ny {
        for i in 0..nx {
            let h = depth.get(i, j);
            if wet(i, j) {
                out.values.push(h);
                continue;
            }
            let own = if h.is_finite() { h.max(0.0) } else { 0.0 };
            let b = bed.get(i, j);
            let (mut sum, mut n) = (0.0, 0u32);
            if b.is_finite() {
                for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                    for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                        let eta = bed.get(ii, jj) + depth.get(ii, jj);
                        if wet(ii, jj) && eta.is_finite() {
                            sum += eta;
                            n += 1;
                        }
                    }
                }
            }
            let v = if n > 0 {
                own.min(dry + (sum / f64::from(n) - b))
            } else {
                own
            };
            out.values.push(if v.is_finite() { v } else { own });
        }
    }
    Some(out)
}

fn to_u8(c: [f64; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

fn format_time(t: f64) -> String {
    if !t.is_finite() {
        "t = ? s".to_string()
    } else if t.abs() < 1e4 {
        format!("t = {t:.3} s")
    } else if t.abs() < 1e7 {
        format!("t = {t:.1} s")
    } else {
        format!("t = {t:.3e} s")
    }
}

/// Labels of the 5 colour-bar ticks at 0, 1/4, 1/2, 3/4, 1 of `scale` (m): the fewest
/// decimals that show every tick exactly (up to a few significant digits).
fn tick_labels(scale: f64) -> [String; 5] {
    let vals = [0.0, 0.25, 0.5, 0.75, 1.0].map(|f| f * scale);
    if !(1e-4..1e6).contains(&scale) {
        return vals.map(|v| {
            if v == 0.0 {
                "0".to_string()
            } else {
                format!("{v:.2e}")
            }
        });
    }
    let max_dec = (3 - scale.log10().floor() as i32).clamp(0, 6);
    let mut dec = 0;
    while dec < max_dec {
        let p = 10f64.powi(dec);
        if vals
            .iter()
            .all(|v| ((v * p).round() / p - v).abs() <= 1e-9 * scale)
        {
            break;
        }
        dec += 1;
    }
    vals.map(|v| format!("{v:.*}", dec as usize))
}

/// A round length (1, 2 or 5 times a power of ten) nearest to `target` metres (log scale).
fn nice_length(target: f64) -> f64 {
    if !(target.is_finite() && target > 0.0) {
        return f64::NAN;
    }
    let base = 10f64.powf(target.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .map(|k| k * base)
        .into_iter()
        .min_by(|a, b| (a / target).ln().abs().total_cmp(&(b / target).ln().abs()))
        .unwrap_or(base)
}

/// "500 m", "2 km", "20 cm", "5 mm".
fn format_length(len: f64) -> String {
    let (v, unit) = if len >= 1000.0 {
        (len / 1000.0, "km")
    } else if len >= 1.0 {
        (len, "m")
    } else if len >= 0.01 {
        (len * 100.0, "cm")
    } else {
        (len * 1000.0, "mm")
    };
    let mut num = if v >= 1e6 {
        format!("{v:.0}")
    } else {
        format!("{v:.6}")
    };
    if num.contains('.') {
        let trimmed = num.trim_end_matches('0').trim_end_matches('.').len();
        num.truncate(trimmed);
    }
    format!("{num} {unit}")
}

/// Renders the frame: the map (north up, bilinear upsampling so the map area is at least
/// `min_map_px` pixels on its longer side, keeping aspect ratio), with a legend panel on the
/// right: vertical colour bar with 5 labelled ticks and the text "depth (m)", "t = 0.400 s" above
/// it, and a scale bar (e.g. "1 m", "500 m", a round length about 1/5 of the map width) under
/// the map.
///
/// Details:
/// * The map covers the extent of `view.bed` (or of `view.depth` if the bed has no cells); its
///   longer side is max(`min_map_px`, cells on that side) pixels, at least 64 and at most 3500,
///   so the whole frame stays near 4096 px at most. A raster larger than that is downsampled.
/// * Terrain: hillshade (see [`hillshade`]) times a hypsometric tint over the bed's finite
///   min..max (a flat bed gets the mid tint at normal brightness). NaN bed = grey "no data".
/// * Water where depth > `dry_depth` (m): [`depth_colour`] of depth / `depth_scale`, blended over
///   the terrain with opacity from 0.35 (thin film) rising to 0.95, slightly modulated by the
///   hillshade. NaN depth = dry. When bed and depth share a grid, dry cells next to water get a
///   negative "depth" from the neighbouring water surface before interpolation, so shorelines
///   follow the terrain smoothly instead of showing cell-sized steps.
/// * `points` (m) are drawn as small orange dots; points outside the map are skipped.
/// * Text size scales with the map (font pixel = round(long side / 300), 1..=5).
///
/// Never panics: empty or 1x1 rasters, NaN everywhere, bad `depth_scale`/`dry_depth`, mismatched
/// grids or absurd sizes all give a valid (possibly "no data") frame.
pub fn render_top_down(view: &TopDown, min_map_px: u32) -> RgbImage {
    let extent = [view.bed, view.depth].into_iter().find(|f| f.has_cells());
    let (cnx, cny) = extent.map_or((1, 1), |f| (f.nx, f.ny));
    let (map_w, map_h) = map_size(cnx, cny, min_map_px);
    let lay = Layout::new(map_w, map_h);
    let (map_w, map_h, s) = (lay.map_w, lay.map_h, lay.s);
    let mut img = RgbImage::from_pixel(lay.width, lay.height, Rgb(BACKGROUND));

    let dry = if view.dry_depth.is_finite() {
        view.dry_depth.max(0.0)
    } else {
        0.0
    };
    let scale = if view.depth_scale.is_finite() && view.depth_scale > 0.0 {
        view.depth_scale
    } else {
        match view.depth.finite_range() {
            Some((_, hi)) if hi > 0.0 => hi,
            _ => 1.0,
        }
    };

    // World extent of the map, metres.
    let (ox, oy, cell) = extent.map_or((0.0, 0.0, 1.0), Field::geometry);
    let (wx, wy) = (cnx as f64 * cell, cny as f64 * cell);

    // --- map ---
    if extent.is_some() {
        let shade = hillshade(view.bed);
        let shore = shoreline_depth(view.bed, view.depth, dry);
        let depth = shore.as_ref().unwrap_or(view.depth);
        let range = view.bed.finite_range().unwrap_or((0.0, 0.0));
        const LUT_N: usize = 1024;
        let lut: Vec<[f64; 3]> = (0..LUT_N)
            .map(|k| depth_colour(k as f64 / (LUT_N - 1) as f64).map(|c| f64::from(c) / 255.0))
            .collect();
        for py in 0..map_h {
            let y = oy + wy * (1.0 - (f64::from(py) + 0.5) / f64::from(map_h));
            for px in 0..map_w {
                let x = ox + wx * (f64::from(px) + 0.5) / f64::from(map_w);
                let b = view.bed.sample(x, y);
                let hs = shade.sample(x, y);
                let ground = if b.is_finite() {
                    terrain_colour(b, hs, range)
                } else {
                    no_data_colour(px, py, s)
                };
                let h = depth.sample(x, y);
                let rgb = if h > dry {
                    let t = (h / scale).clamp(0.0, 1.0);
                    let water = lut[(t * (LUT_N - 1) as f64).round() as usize];
                    let a = water_alpha(h, dry, scale);
                    let m = (0.8 + 0.2 * relative_shade(hs)).clamp(0.6, 1.2);
                    [0, 1, 2].map(|k| ground[k] * (1.0 - a) + (water[k] * m).min(1.0) * a)
                } else {
                    ground
                };
                img.put_pixel(lay.map_x + px, lay.map_y + py, Rgb(to_u8(rgb)));
            }
        }
        // Walls: each segment stepped at half a pixel, dots of the line's half width.
        let to_px = |p: [f64; 2]| {
            (
                (p[0] - ox) / wx * f64::from(map_w),
                (1.0 - (p[1] - oy) / wy) * f64::from(map_h),
            )
        };
        let half = 0.5 + 0.5 * f64::from(s);
        for &(pts, closed) in view.walls {
            let n = pts.len();
            let segs = if closed { n } else { n.saturating_sub(1) };
            for k in 0..segs {
                let (a, b) = (to_px(pts[k]), to_px(pts[(k + 1) % n]));
                let len = (b.0 - a.0).hypot(b.1 - a.1);
                let steps = (2.0 * len).ceil().max(1.0) as usize;
                for t in 0..=steps {
                    let f = t as f64 / steps as f64;
                    let (cx, cy) = (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
                    let hi = half.ceil() as i64;
                    for dj in -hi..=hi {
                        for di in -hi..=hi {
                            let (qx, qy) = (cx.floor() as i64 + di, cy.floor() as i64 + dj);
                            let (ddx, ddy) = (qx as f64 + 0.5 - cx, qy as f64 + 0.5 - cy);
                            if qx >= 0
                                && qy >= 0
                                && qx < i64::from(map_w)
                                && qy < i64::from(map_h)
                                && ddx * ddx + ddy * ddy <= half * half
                            {
                                img.put_pixel(
                                    lay.map_x + qx as u32,
                                    lay.map_y + qy as u32,
                                    Rgb(WALL_COLOUR),
                                );
                            }
                        }
                    }
                }
            }
        }
        // Particles.
        let r = 0.75 + 0.75 * f64::from(s);
        let ri = r.ceil() as i64;
        for p in view.points {
            let cx = (p[0] - ox) / wx * f64::from(map_w);
            let cy = (1.0 - (p[1] - oy) / wy) * f64::from(map_h);
            if !(cx >= 0.0 && cx < f64::from(map_w) && cy >= 0.0 && cy < f64::from(map_h)) {
                continue;
            }
            let (ci, cj) = (cx.floor() as i64, cy.floor() as i64);
            for dj in -ri..=ri {
                for di in -ri..=ri {
                    let (qx, qy) = (ci + di, cj + dj);
                    let (ddx, ddy) = (qx as f64 + 0.5 - cx, qy as f64 + 0.5 - cy);
                    let inside_map =
                        qx >= 0 && qy >= 0 && qx < i64::from(map_w) && qy < i64::from(map_h);
                    if inside_map && ddx * ddx + ddy * ddy <= r * r {
                        img.put_pixel(
                            lay.map_x + qx as u32,
                            lay.map_y + qy as u32,
                            Rgb(POINT_COLOUR),
                        );
                    }
                }
            }
        }
    } else {
        for py in 0..map_h {
            for px in 0..map_w {
                let c = to_u8(no_data_colour(px, py, s));
                img.put_pixel(lay.map_x + px, lay.map_y + py, Rgb(c));
            }
        }
        let msg = "no data";
        let (tw, th) = text_size(msg, s);
        let (tx, ty) = (
            i64::from(lay.map_x) + (i64::from(map_w) - tw) / 2,
            i64::from(lay.map_y) + (i64::from(map_h) - th) / 2,
        );
        fill_rect(
            &mut img,
            tx - 2 * i64::from(s),
            ty - 2 * i64::from(s),
            tw + 4 * i64::from(s),
            th + 2 * i64::from(s),
            BACKGROUND,
        );
        draw_text(&mut img, tx as i32, ty as i32, msg, INK, s);
    }
    stroke_rect(
        &mut img,
        i64::from(lay.map_x) - 1,
        i64::from(lay.map_y) - 1,
        i64::from(map_w) + 2,
        i64::from(map_h) + 2,
        FRAME,
    );

    let si = i64::from(s);
    let m = 6 * si;
    // --- title ---
    let title = fit_text(view.title, i64::from(lay.width) - 2 * m, s);
    draw_text(&mut img, m as i32, m as i32, &title, INK, s);

    // --- legend ---
    let lx = i64::from(lay.legend_x);
    let line = GLYPH_H * si;
    let my = i64::from(lay.map_y);
    draw_text(
        &mut img,
        lx as i32,
        my as i32,
        &format_time(view.time),
        INK,
        s,
    );
    draw_text(
        &mut img,
        lx as i32,
        (my + line + m) as i32,
        "depth (m)",
        INK,
        s,
    );
    let (bt, bw, bh) = (
        i64::from(lay.bar_top),
        i64::from(lay.bar_w),
        i64::from(lay.bar_h),
    );
    for row in 0..bh {
        let t = 1.0 - (row as f64 + 0.5) / bh as f64;
        fill_rect(&mut img, lx, bt + row, bw, 1, depth_colour(t));
    }
    stroke_rect(&mut img, lx - 1, bt - 1, bw + 2, bh + 2, FRAME);
    for (k, label) in tick_labels(scale).iter().enumerate() {
        let ty = bt + ((bh - 1) as f64 * (1.0 - k as f64 / 4.0)).round() as i64;
        // Tick: a short dark mark across the bar's right edge, label well clear of it.
        fill_rect(&mut img, lx + bw - 3 * si, ty, 5 * si, si.min(2), FRAME);
        draw_text(
            &mut img,
            (lx + bw + 5 * si) as i32,
            (ty - (7 * si) / 2) as i32,
            label,
            INK,
            s,
        );
    }

    // --- scale bar ---
    let sy = i64::from(lay.scale_y);
    let len = nice_length(wx / 5.0);
    let len_px = (len / wx * f64::from(map_w)).round();
    if extent.is_some() && len_px.is_finite() && len_px >= 2.0 {
        let (x0, lp) = (i64::from(lay.map_x), len_px as i64);
        fill_rect(&mut img, x0, sy + 3 * si, lp, 2 * si, INK);
        fill_rect(&mut img, x0, sy + si, si.min(2), 6 * si, INK);
        fill_rect(
            &mut img,
            x0 + lp - si.min(2),
            sy + si,
            si.min(2),
            6 * si,
            INK,
        );
        draw_text(
            &mut img,
            (x0 + lp + 4 * si) as i32,
            sy as i32,
            &format_length(len),
            INK,
            s,
        );
    }
    // --- north arrow (right end of the scale-bar row) ---
    let (nw, _) = text_size("N", s);
    let nx0 = i64::from(lay.map_x + map_w) - nw;
    draw_text(&mut img, nx0 as i32, sy as i32, "N", INK, s);
    let ax = nx0 - 3 * si - 1; // arrow apex x
    for k in 0..7 * si {
        let half = k / 2;
        fill_rect(&mut img, ax - half, sy + k, 2 * half + 1, 1, INK);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    fn relative_luminance(c: [u8; 3]) -> f64 {
        let l = c.map(|v| decode_srgb(f64::from(v) / 255.0));
        0.2126 * l[0] + 0.7152 * l[1] + 0.0722 * l[2]
    }

    fn px(img: &RgbImage, x: u32, y: u32) -> [u8; 3] {
        img.get_pixel(x, y).0
    }

    fn view<'a>(bed: &'a Field, depth: &'a Field) -> TopDown<'a> {
        TopDown {
            bed,
            depth,
            time: 0.4,
            depth_scale: 1.0,
            dry_depth: 1e-3,
            title: "test",
            points: &[],
            walls: &[],
        }
    }

    /// A gently sloping bed so the terrain is not uniform.
    fn sloped(nx: usize, ny: usize, cell: f64) -> Field {
        let mut f = Field::new(nx, ny, [0.0, 0.0], cell, 0.0);
        for j in 0..ny {
            for i in 0..nx {
                f.values[j * nx + i] = 0.02 * (i as f64) * cell + 0.01 * (j as f64) * cell;
            }
        }
        f
    }

    #[test]
    fn field_get_and_new() {
        let mut f = Field::new(3, 2, [1.0, 2.0], 0.5, 7.0);
        assert_eq!(f.values.len(), 6);
        f.values[3 + 2] = 4.0; // (i, j) = (2, 1)
        assert_eq!(f.get(2, 1), 4.0);
        assert_eq!(f.get(0, 0), 7.0);
        assert!(f.get(3, 0).is_nan());
        assert!(f.get(0, 2).is_nan());
        f.values.truncate(2);
        assert!(f.get(2, 1).is_nan());
    }

    #[test]
    fn sample_hits_cell_centres_and_interpolates() {
        let mut f = Field::new(2, 1, [10.0, 20.0], 2.0, 0.0);
        f.values = vec![1.0, 3.0];
        assert!((f.sample(11.0, 21.0) - 1.0).abs() < 1e-12);
        assert!((f.sample(13.0, 21.0) - 3.0).abs() < 1e-12);
        assert!((f.sample(12.0, 21.0) - 2.0).abs() < 1e-12);
        assert!((f.sample(10.2, 20.1) - 1.0).abs() < 1e-12); // edge half cell holds value
        assert!(f.sample(9.0, 21.0).is_nan()); // outside
    }

    #[test]
    fn image_dimensions_follow_aspect_and_min_map_px() {
        for &(nx, ny, min_px) in &[
            (100usize, 60usize, 512u32),
            (30, 90, 400),
            (1000, 10, 256),
            (50, 50, 700),
        ] {
            let bed = sloped(nx, ny, 0.1);
            let depth = Field::new(nx, ny, [0.0, 0.0], 0.1, 0.0);
            let img = render_top_down(&view(&bed, &depth), min_px);
            // Expected map: longer side = max(min_px, cells), shorter side by aspect ratio.
            let long = f64::from(min_px.max(nx.max(ny) as u32));
            let exp_w = (nx as f64 * long / nx.max(ny) as f64).round() as u32;
            let exp_h = (ny as f64 * long / nx.max(ny) as f64).round() as u32;
            let lay = Layout::new(exp_w, exp_h);
            assert_eq!((lay.map_w, lay.map_h), (exp_w, exp_h));
            assert_eq!(img.dimensions(), (lay.width, lay.height));
            assert!(img.width() > exp_w && img.height() > exp_h);
            assert!(exp_w.max(exp_h) >= min_px);
            let aspect = f64::from(exp_w) / f64::from(exp_h);
            assert!((aspect / (nx as f64 / ny as f64) - 1.0).abs() < 0.02 + 1.0 / f64::from(exp_h));
            // The map really sits there: the frame line surrounds it.
            assert_eq!(px(&img, lay.map_x - 1, lay.map_y - 1), FRAME);
            assert_eq!(px(&img, lay.map_x + exp_w, lay.map_y + exp_h), FRAME);
            assert_ne!(
                px(&img, lay.map_x + exp_w / 2, lay.map_y + exp_h / 2),
                FRAME
            );
        }
        // Field bigger than min_map_px: one pixel per cell; huge: capped.
        let bed = Field::new(900, 300, [0.0, 0.0], 1.0, 0.0);
        let img = render_top_down(&view(&bed, &bed), 100);
        assert_eq!(img.dimensions(), {
            let l = Layout::new(900, 300);
            (l.width, l.height)
        });
        // Huge request / huge raster: the longer side is capped (a 1-cell-tall strip keeps the
        // test cheap in debug builds).
        let strip = Field::new(20_000, 1, [0.0, 0.0], 1.0, 0.0);
        for min_px in [u32::MAX, 0] {
            let img = render_top_down(&view(&strip, &strip), min_px);
            assert_eq!(Layout::new(MAX_MAP_PX, 1).width, img.width());
            assert!(
                img.width() <= 4200 && img.height() < 1000,
                "{:?}",
                img.dimensions()
            );
        }
    }

    #[test]
    fn water_is_where_the_water_is() {
        let (nx, ny) = (40, 20);
        let bed = sloped(nx, ny, 0.5);
        let mut depth = Field::new(nx, ny, [0.0, 0.0], 0.5, 0.0);
        for j in 0..ny {
            for i in 0..nx / 2 {
                depth.values[j * nx + i] = 0.5;
            }
        }
        let dry = Field::new(nx, ny, [0.0, 0.0], 0.5, 0.0);
        let wet_img = render_top_down(&view(&bed, &depth), 400);
        let dry_img = render_top_down(&view(&bed, &dry), 400);
        let lay = Layout::new(400, 200);
        assert_eq!(wet_img.dimensions(), (lay.width, lay.height));
        let mut checked = 0;
        for fy in [0.1, 0.3, 0.5, 0.7, 0.9] {
            let y = lay.map_y + (fy * f64::from(lay.map_h)) as u32;
            for fx in [0.05, 0.15, 0.25, 0.4] {
                let x = lay.map_x + (fx * f64::from(lay.map_w)) as u32;
                let c = px(&wet_img, x, y);
                assert!(
                    i32::from(c[2]) - i32::from(c[0]) > 60,
                    "west not blue: {c:?}"
                );
                let g = px(&dry_img, x, y);
                assert!(
                    i32::from(g[2]) - i32::from(g[0]) < 0,
                    "terrain is blue: {g:?}"
                );
            }
            for fx in [0.6, 0.75, 0.9, 0.99] {
                let x = lay.map_x + (fx * f64::from(lay.map_w)) as u32;
                let c = px(&wet_img, x, y);
                assert_eq!(c, px(&dry_img, x, y), "east half differs from terrain");
                assert!(i32::from(c[2]) - i32::from(c[0]) < 0, "east is blue: {c:?}");
                checked += 1;
            }
        }
        assert_eq!(checked, 20);
    }

    #[test]
    fn thin_film_is_semi_transparent() {
        let bed = sloped(10, 10, 1.0);
        let mut depth = Field::new(10, 10, [0.0, 0.0], 1.0, 0.002);
        let film = render_top_down(&view(&bed, &depth), 100);
        depth.values.fill(0.0);
        let ground = render_top_down(&view(&bed, &depth), 100);
        depth.values.fill(0.8);
        let deep = render_top_down(&view(&bed, &depth), 100);
        let lay = Layout::new(100, 100);
        let (x, y) = (lay.map_x + 50, lay.map_y + 50);
        let (f, g, d) = (px(&film, x, y), px(&ground, x, y), px(&deep, x, y));
        assert_ne!(f, g);
        let dist = |a: [u8; 3], b: [u8; 3]| {
            (0..3)
                .map(|k| (i32::from(a[k]) - i32::from(b[k])).abs())
                .sum::<i32>()
        };
        assert!(
            dist(f, g) < dist(d, g),
            "film {f:?} ground {g:?} deep {d:?}"
        );
    }

    #[test]
    fn depth_colour_is_monotonic_in_luminance() {
        let mut prev = f64::INFINITY;
        for k in 0..64 {
            let c = depth_colour(k as f64 / 63.0);
            let y = relative_luminance(c);
            assert!(
                y < prev,
                "luminance not decreasing at sample {k}: {y} >= {prev}"
            );
            assert!(c[2] >= c[0], "not bluish at {k}: {c:?}");
            prev = y;
        }
        let (a, b) = (depth_colour(0.0), depth_colour(1.0));
        assert_ne!(a, b);
        assert!(relative_luminance(a) - relative_luminance(b) > 0.5);
        assert_eq!(depth_colour(-3.0), a);
        assert_eq!(depth_colour(7.0), b);
        assert_eq!(depth_colour(f64::NAN), a);
    }

    #[test]
    fn hillshade_flat_is_sin_altitude() {
        for &(nx, ny, cell) in &[(7usize, 5usize, 0.3), (1, 1, 1.0), (1, 9, 2.0)] {
            let f = Field::new(nx, ny, [3.0, -2.0], cell, 12.5);
            let hs = hillshade(&f);
            assert_eq!((hs.nx, hs.ny, hs.values.len()), (nx, ny, nx * ny));
            for v in &hs.values {
                assert!((v - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9, "{v}");
            }
        }
    }

    #[test]
    fn hillshade_facing_sun_is_brighter() {
        // The sun is in the north-west: a plane rising to the south-east faces it.
        let make = |sx: f64, sy: f64, cell: f64| {
            let mut f = Field::new(9, 9, [0.0, 0.0], cell, 0.0);
            for j in 0..9 {
                for i in 0..9 {
                    f.values[j * 9 + i] =
                        sx * (i as f64 + 0.5) * cell + sy * (j as f64 + 0.5) * cell;
                }
            }
            f
        };
        let facing = hillshade(&make(0.5, -0.5, 1.0));
        let away = hillshade(&make(-0.5, 0.5, 1.0));
        for k in 0..81 {
            assert!(facing.values[k] > away.values[k] + 0.3);
            assert!(facing.values[k] > std::f64::consts::FRAC_1_SQRT_2);
        }
        // Exact value: normal (-0.5, 0.5, 1)/|.|, sun (-1/2, 1/2, sqrt(2)/2).
        let n = (0.5f64 * 0.5 + 0.5 * 0.5 + 1.0).sqrt();
        let exp = (0.25 + 0.25 + std::f64::consts::FRAC_1_SQRT_2) / n;
        assert!((facing.values[40] - exp).abs() < 1e-9);
        // Slopes are true: the same terrain sampled on a finer grid gives the same shade.
        let fine = hillshade(&make(0.5, -0.5, 0.01));
        assert!((fine.values[40] - exp).abs() < 1e-9);
        // NaN centre -> NaN, NaN neighbour tolerated.
        let mut f = make(0.5, -0.5, 1.0);
        f.values[40] = f64::NAN;
        let hs = hillshade(&f);
        assert!(hs.values[40].is_nan());
        assert!(hs.values[41].is_finite());
    }

    #[test]
    fn labels_and_lengths() {
        assert_eq!(tick_labels(1.0), ["0.00", "0.25", "0.50", "0.75", "1.00"]);
        assert_eq!(tick_labels(2.0), ["0.0", "0.5", "1.0", "1.5", "2.0"]);
        assert_eq!(tick_labels(40.0), ["0", "10", "20", "30", "40"]);
        assert_eq!(nice_length(0.21), 0.2);
        assert_eq!(nice_length(480.0), 500.0);
        assert_eq!(nice_length(1.1), 1.0);
        assert_eq!(format_length(1.0), "1 m");
        assert_eq!(format_length(500.0), "500 m");
        assert_eq!(format_length(2000.0), "2 km");
        assert_eq!(format_length(0.2), "20 cm");
        assert_eq!(format_length(0.005), "5 mm");
        assert_eq!(format_time(0.4), "t = 0.400 s");
        assert!(format_time(1e12).len() <= 16);
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let empty = Field::new(0, 0, [0.0, 0.0], 1.0, 0.0);
        let zero_x = Field::new(0, 5, [0.0, 0.0], 1.0, 0.0);
        let zero_y = Field::new(5, 0, [0.0, 0.0], 1.0, 0.0);
        let one = Field::new(1, 1, [0.0, 0.0], 1.0, 2.0);
        let one_wet = Field::new(1, 1, [0.0, 0.0], 1.0, 0.5);
        let nan = Field::new(8, 6, [0.0, 0.0], 1.0, f64::NAN);
        let bad_geom = Field::new(4, 4, [f64::NAN, f64::INFINITY], -1.0, 1.0);
        let zero_cell = Field::new(4, 4, [0.0, 0.0], 0.0, 1.0);
        let short = Field {
            values: vec![1.0, 2.0],
            ..Field::new(4, 4, [0.0, 0.0], 1.0, 0.0)
        };
        let inf = Field::new(3, 3, [0.0, 0.0], 1.0, f64::INFINITY);
        let mut spiky = Field::new(3, 3, [0.0, 0.0], 1e-300, 0.0);
        spiky.values[4] = f64::MAX;
        let thin = Field::new(5000, 1, [0.0, 0.0], 1e-3, 0.1);
        let fields = [
            &empty, &zero_x, &zero_y, &one, &one_wet, &nan, &bad_geom, &zero_cell, &short, &inf,
            &spiky, &thin,
        ];
        let points = [
            [0.5, 0.5],
            [f64::NAN, 1.0],
            [f64::INFINITY, 0.0],
            [-1e300, 1e300],
        ];
        let params = [
            (1.0, 0.0),
            (0.0, f64::NAN),
            (f64::NAN, -1.0),
            (-5.0, 1e9),
            (f64::INFINITY, 0.0),
        ];
        let title =
            "d\u{e9}g\u{e9}n\u{e9}r\u{e9}\nscene with a very very very very long title indeed";
        let mut k = 0;
        for bed in fields {
            let _ = hillshade(bed);
            for depth in fields {
                k += 1;
                let (ds, dd) = params[k % params.len()];
                let v = TopDown {
                    bed,
                    depth,
                    time: f64::NAN,
                    depth_scale: ds,
                    dry_depth: dd,
                    title,
                    points: &points,
                    walls: &[],
                };
                let img = render_top_down(&v, [0u32, 1, 70][k % 3]);
                assert!(img.width() > 0 && img.height() > 0);
            }
        }
        for (ds, dd) in params {
            for min_px in [0u32, 1, 70] {
                let v = TopDown {
                    depth_scale: ds,
                    dry_depth: dd,
                    ..view(&one, &one_wet)
                };
                let img = render_top_down(&v, min_px);
                assert!(img.width() > 0 && img.height() > 0);
            }
        }
        // Large time values and big raster dims.
        let v = TopDown {
            time: 123456789.0,
            ..view(&one, &one_wet)
        };
        let _ = render_top_down(&v, 300);
    }

    /// Writes the demo frame (also used to eyeball the look): $TMPDIR/render_demo.png.
    #[test]
    fn demo_image() {
        let (nx, ny, cell) = (120usize, 80usize, 0.05); // 6 m x 4 m
        let (cx, cy) = (3.0, 2.0);
        let mut bed = Field::new(nx, ny, [0.0, 0.0], cell, 0.0);
        let mut depth = Field::new(nx, ny, [0.0, 0.0], cell, 0.0);
        let eta = 0.28; // pond surface elevation (m)
        for j in 0..ny {
            for i in 0..nx {
                let x = (i as f64 + 0.5) * cell;
                let y = (j as f64 + 0.5) * cell;
                let r2 = ((x - cx) / 2.6).powi(2) + ((y - cy) / 1.8).powi(2);
                let b = 0.5 * r2
                    + 0.03 * (3.1 * x).sin() * (2.3 * y).cos()
                    + 0.05 * (-((x - 5.0).powi(2) + (y - 3.2).powi(2)) / 0.15).exp();
                bed.values[j * nx + i] = b;
                depth.values[j * nx + i] = (eta - b).max(0.0);
            }
        }
        for i in 0..8 {
            bed.values[(5 + i) * nx + 10] = f64::NAN; // a little no-data strip
        }
        let points: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let a = k as f64 * 2.399_963;
                let r = 0.12 * (k as f64).sqrt();
                [cx + 1.1 * r * a.cos(), cy + 0.8 * r * a.sin()]
            })
            .collect();
        let v = TopDown {
            bed: &bed,
            depth: &depth,
            time: 0.4,
            depth_scale: 0.3,
            dry_depth: 1e-3,
            title: "Thacker bowl (demo)",
            points: &points,
            walls: &[],
        };
        let img = render_top_down(&v, 600);
        let path = std::env::temp_dir().join("render_demo.png");
        img.save(&path).expect("write demo png");
        assert!(path.exists());
    }
}
