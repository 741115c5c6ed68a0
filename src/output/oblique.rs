//! The oblique view: terrain and water seen from the south, looking north and down at an
//! angle, with the relief exaggerated so that it shows.
//!
//! An orthographic heightfield renderer. Each raster cell is a column of height
//! max(b, η); the image is drawn front to back, one image column per raster column, keeping
//! the highest pixel drawn so far in each image column, so nearer ground hides what is
//! behind it (the classic voxel-space scan, exact for a view along the raster's rows).

use super::render::{Field, depth_colour, hillshade, terrain_colour};
use super::surface::Surface;
use image::{Rgb, RgbImage};

/// View parameters.
#[derive(Debug, Clone, Copy)]
pub struct Oblique {
    /// Elevation angle of the view above the horizon (degrees).
    pub elevation_deg: f64,
    /// Vertical exaggeration: elevations are multiplied by this before projection.
    pub exaggeration: f64,
    /// Image width (pixels).
    pub width: u32,
    /// Depth at the darkest end of the water colours (m).
    pub depth_scale: f64,
}

/// Sky colour above the terrain.
const SKY: [u8; 3] = [232, 238, 244];

/// Renders `surface` obliquely (see the module docs). The image height follows from the
/// view; a column that shows water has the water colour at its top.
pub fn render(surface: &Surface, view: &Oblique) -> RgbImage {
    let (bed, depth, eta) = (&surface.bed, &surface.depth, &surface.eta);
    let (nx, ny) = (bed.nx, bed.ny);
    let px_per_cell = f64::from(view.width) / nx.max(1) as f64;
    let (s, c) = view.elevation_deg.to_radians().sin_cos();
    let (lo, hi) = bed.finite_range().unwrap_or((0.0, 1.0));
    let top = |i: usize, j: usize| -> f64 {
        let b = bed.get(i, j);
        let e = eta.get(i, j);
        if e.is_finite() { e.max(b) } else { b }
    };
    // Screen y (pixels, downwards) of the top of cell (i, j): rows recede upwards by sin,
    // heights rise by cos.
    let z0 = lo * view.exaggeration;
    let screen = |j: usize, z: f64| -> f64 {
        let back = (j as f64 + 0.5) * bed.cell * s;
        let up = (z * view.exaggeration - z0) * c;
        -(back + up) / bed.cell * px_per_cell
    };
    let zmax = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| top(i, j))
        .filter(|v| v.is_finite())
        .fold(hi, f64::max);
    let y_top = screen(ny - 1, zmax).min(screen(0, zmax));
    let y_bottom = screen(0, lo);
    let height = ((y_bottom - y_top).ceil() as u32 + 2).max(2);
    let mut img = RgbImage::from_pixel(view.width, height, Rgb(SKY));
    let shade = hillshade(bed);
    let scale = if view.depth_scale > 0.0 {
        view.depth_scale
    } else {
        1.0
    };
    let to_row = |y: f64| (y - y_top).round() as i64;
    for px in 0..view.width {
        let i = ((f64::from(px) + 0.5) / px_per_cell) as usize;
        if i >= nx {
            continue;
        }
        let mut lowest_free = i64::from(height);
        for j in 0..ny {
            let z = top(i, j);
            if !z.is_finite() {
                continue;
            }
            let row = to_row(screen(j, z)).max(0);
            if row >= lowest_free {
                continue;
            }
            let b = bed.get(i, j);
            let ground = terrain_colour(b, shade.get(i, j), (lo, hi));
            let d = depth.get(i, j);
            let rgb = if d > 0.0 {
                let w = depth_colour((d / scale).clamp(0.0, 1.0)).map(|v| f64::from(v) / 255.0);
                [0, 1, 2].map(|k| 0.25 * ground[k] + 0.75 * w[k])
            } else {
                ground
            };
            let colour = Rgb(rgb.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8));
            for y in row..lowest_free {
                img.put_pixel(px, y as u32, colour);
            }
            lowest_free = row;
        }
    }
    img
}

/// The view a run uses: 35° above the horizon, relief exaggerated so that the bed's range is
/// a tenth of the map's width.
pub fn default_view(bed: &Field, width: u32, depth_scale: f64) -> Oblique {
    let (lo, hi) = bed.finite_range().unwrap_or((0.0, 0.0));
    let extent = bed.cell * bed.nx.max(bed.ny) as f64;
    let range = (hi - lo).max(depth_scale).max(1e-9);
    Oblique {
        elevation_deg: 35.0,
        exaggeration: (0.1 * extent / range).clamp(1.0, 50.0),
        width,
        depth_scale,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat bed with water on its western half: the image has the asked width, and the
    /// columns over the western half show water colours (blue above red) while the eastern
    /// ones show ground.
    #[test]
    fn water_shows_over_the_wet_half_only() {
        let (nx, ny) = (40, 30);
        let bed = Field::new(nx, ny, [0.0, 0.0], 1.0, 0.0);
        let mut depth = Field::new(nx, ny, [0.0, 0.0], 1.0, 0.0);
        let mut eta = Field::new(nx, ny, [0.0, 0.0], 1.0, f64::NAN);
        for j in 0..ny {
            for i in 0..nx / 2 {
                depth.values[j * nx + i] = 0.5;
                eta.values[j * nx + i] = 0.5;
            }
        }
        let s = Surface { bed, depth, eta };
        let view = Oblique {
            elevation_deg: 35.0,
            exaggeration: 4.0,
            width: 400,
            depth_scale: 1.0,
        };
        let img = render(&s, &view);
        assert_eq!(img.width(), 400);
        let y = img.height() / 2;
        let west = img.get_pixel(100, y);
        let east = img.get_pixel(300, y);
        assert!(west[2] > west[0], "west {west:?} is not water");
        assert!(east[0] >= east[2], "east {east:?} is not ground");
    }
}
