//! ESRI ASCII grids (`.asc`): read with their header's georeferencing and NODATA value, and
//! written back in the same form for outputs.

use std::fs;
use std::io::ErrorKind;
use std::path::Path;

use super::{holes_refused, not_found};
use crate::error::{Error, Result};
use crate::world::heightmap::{Heightmap, Nodata};

impl Heightmap {
    /// Reads an ESRI ASCII grid (`.asc`).
    ///
    /// Header keys (case-insensitive, any order): `ncols`, `nrows`, `xllcorner` or `xllcenter`,
    /// `yllcorner` or `yllcenter`, `cellsize`, optional `NODATA_value`. The first data row is the
    /// NORTH edge; it becomes the last row here. The origin is the SW corner from the header.
    /// Cells equal to NODATA_value, or NaN, are refused; [`Heightmap::from_asc_with`] accepts
    /// them under a [`Nodata`] policy.
    pub fn from_asc(path: &Path) -> Result<Heightmap> {
        Heightmap::from_asc_with(path, None)
    }

    /// Like [`Heightmap::from_asc`]; with `nodata` given, NODATA and NaN cells are holes,
    /// filled as [`Nodata`] describes and kept in [`Heightmap::holes`].
    pub fn from_asc_with(path: &Path, nodata: Option<Nodata>) -> Result<Heightmap> {
        let bytes = match fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == ErrorKind::NotFound => return Err(not_found(path)),
            Err(e) => return Err(Error::io(path, e)),
        };
        let text = match String::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                let at = e.utf8_error().valid_up_to();
                let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
                return Err(Error::input(
                    path,
                    format!("line {line}"),
                    "not a text file (invalid UTF-8): is this really an ESRI ASCII grid?",
                    "export the DEM as ESRI ASCII grid (.asc) text",
                ));
            }
        };
        parse_asc(&text, path, nodata)
    }
    /// Writes the grid as ESRI ASCII text (first data row = north, `xllcorner`/`yllcorner` = the
    /// SW corner). Values are written in Rust's shortest round-trip form, so reading the text back
    /// with [`Heightmap::from_asc`] gives the same numbers.
    pub fn to_asc_string(&self) -> String {
        let mut s = format!(
            "ncols {}\nnrows {}\nxllcorner {}\nyllcorner {}\ncellsize {}\n",
            self.nx(),
            self.ny(),
            self.origin()[0],
            self.origin()[1],
            self.cell()
        );
        for j in (0..self.ny()).rev() {
            let row = &self.values()[j * self.nx()..(j + 1) * self.nx()];
            let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }

    /// Writes [`Heightmap::to_asc_string`] to `path`.
    pub fn write_asc(&self, path: &Path) -> Result<()> {
        fs::write(path, self.to_asc_string()).map_err(|e| Error::io(path, e))
    }
}

/// The header keys of an ESRI ASCII grid, lower-cased.
const ASC_KEYS: [&str; 8] = [
    "ncols",
    "nrows",
    "xllcorner",
    "xllcenter",
    "yllcorner",
    "yllcenter",
    "cellsize",
    "nodata_value",
];

fn header_ends(last_header_line: usize) -> String {
    if last_header_line == 0 {
        "the file has no header: it starts".to_string()
    } else {
        format!("the header ends at line {last_header_line}")
    }
}

/// Parses the text of an ESRI ASCII grid read from `path` (used in the errors).
fn parse_asc(text: &str, path: &Path, policy: Option<Nodata>) -> Result<Heightmap> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().peekable();
    // (value, line number) per key, in the order of ASC_KEYS.
    let mut header: [Option<(f64, usize)>; 8] = [None; 8];
    let mut header_end = 0; // number of the last header line
    while let Some(&(n, line)) = lines.peek() {
        let lineno = n + 1;
        let mut tokens = line.split_whitespace();
        let Some(first) = tokens.next() else {
            // blank line inside the header
            lines.next();
            continue;
        };
        let key = first.to_ascii_lowercase();
        let Some(k) = ASC_KEYS.iter().position(|&a| a == key) else {
            if first.parse::<f64>().is_ok() {
                break; // the data starts here
            }
            let shown: String = first.escape_debug().collect();
            let fix = if key == "dx" || key == "dy" {
                "this grid has non-square cells (dx/dy); resample it to square cells and write a single `cellsize`".to_string()
            } else {
                format!(
                    "the header keys are ncols, nrows, xllcorner (or xllcenter), yllcorner (or yllcenter), cellsize and NODATA_value; rename or remove `{shown}`"
                )
            };
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("unknown header key `{shown}` (is this really an ESRI ASCII grid?)"),
                fix,
            ));
        };
        lines.next();
        header_end = lineno;
        let Some(raw) = tokens.next() else {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("header key `{first}` has no value"),
                format!("write `{first} VALUE` on this line"),
            ));
        };
        if let Some(extra) = tokens.next() {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!(
                    "header line `{}` has more than one value (`{extra}` is extra)",
                    line.trim()
                ),
                format!("write `{first} VALUE` on this line"),
            ));
        }
        if let Some((_, before)) = header[k] {
            return Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("header key `{first}` repeated (first given on line {before})"),
                "keep one of the two lines",
            ));
        }
        let value: f64 = match raw.parse() {
            Ok(v) if f64::is_finite(v) => v,
            _ => {
                return Err(Error::input(
                    path,
                    format!("line {lineno}"),
                    format!("header key `{first}`: `{raw}` is not a finite number"),
                    format!("write a number after `{first}`"),
                ));
            }
        };
        header[k] = Some((value, lineno));
    }

    let missing = |name: &str| {
        Error::input(
            path,
            format!("line {}", header_end + 1),
            format!("{} without `{name}`", header_ends(header_end)),
            format!("add a `{name} VALUE` line to the header"),
        )
    };
    let count = |k: usize, name: &str| -> Result<usize> {
        let (v, lineno) = header[k].ok_or_else(|| missing(name))?;
        if v >= 1.0 && v.fract() == 0.0 && v <= 1e9 {
            Ok(v as usize)
        } else {
            Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("`{name}` must be a positive whole number, got {v}"),
                format!(
                    "write the number of {} of the grid after `{name}`",
                    if name == "ncols" { "columns" } else { "rows" }
                ),
            ))
        }
    };
    let ncols = count(0, "ncols")?;
    let nrows = count(1, "nrows")?;
    let (cell, cell_line) = header[6].ok_or_else(|| missing("cellsize"))?;
    if cell <= 0.0 {
        return Err(Error::input(
            path,
            format!("line {cell_line}"),
            format!("`cellsize` must be a positive number of metres, got {cell}"),
            "write the side of one cell in metres after `cellsize`",
        ));
    }
    let corner = |corner_k: usize, centre_k: usize, axis: char| -> Result<f64> {
        match (header[corner_k], header[centre_k]) {
            (Some((v, _)), None) => Ok(v),
            (None, Some((v, _))) => Ok(v - 0.5 * cell),
            (Some(_), Some((_, lineno))) => Err(Error::input(
                path,
                format!("line {lineno}"),
                format!("both `{axis}llcorner` and `{axis}llcenter` are given"),
                format!("keep only one of `{axis}llcorner` and `{axis}llcenter`"),
            )),
            (None, None) => Err(Error::input(
                path,
                format!("line {}", header_end + 1),
                format!(
                    "{} without `{axis}llcorner` (or `{axis}llcenter`)",
                    header_ends(header_end)
                ),
                format!(
                    "add a `{axis}llcorner VALUE` line (the {axis} of the grid's SW corner, metres) to the header"
                ),
            )),
        }
    };
    let x0 = corner(2, 3, 'x')?;
    let y0 = corner(4, 5, 'y')?;
    let nodata = header[7].map(|(v, _)| v);
    let expected = ncols
        .checked_mul(nrows)
        .filter(|&n| n <= 1 << 31)
        .ok_or_else(|| {
            Error::input(
                path,
                "header",
                format!("a grid of {ncols} x {nrows} cells is too large"),
                "crop or coarsen the DEM",
            )
        })?;

    // Data: normally one row per line, north first; rows wrapped over several lines are accepted
    // as long as the total count is right.
    let mut values: Vec<f64> = Vec::with_capacity(expected.min(1 << 24));
    let mut lines_of_values: Vec<(usize, usize)> = Vec::new(); // (line number, count)
    let mut first_hole: Option<(usize, usize, &str)> = None; // (value index, line, text)
    let mut holes = 0usize;
    for (n, line) in lines {
        let lineno = n + 1;
        let mut on_line = 0;
        for tok in line.split_whitespace() {
            let v: f64 = match tok.parse() {
                Ok(v) => v,
                Err(_) => {
                    let offset = tok.as_ptr() as usize - line.as_ptr() as usize;
                    let column = line[..offset].chars().count() + 1;
                    return Err(Error::input(
                        path,
                        format!("line {lineno}, column {column}"),
                        format!(
                            "`{tok}` is not a number (value {} of the line)",
                            on_line + 1
                        ),
                        "every value after the header must be a number; mark holes with NODATA_value",
                    ));
                }
            };
            // −9999 is every GIS tool's NODATA; with no NODATA_value line it would be read as
            // a pit 9999 m deep, so it is refused with the line to add.
            if nodata.is_none() && v == -9999.0 {
                return Err(Error::input(
                    path,
                    format!("line {lineno}"),
                    "the value -9999 appears but the header declares no NODATA_value, so it would be read as a pit 9999 m deep",
                    "add the header line `NODATA_value -9999` (then choose [terrain] nodata = \"wall\" or \"dry\")",
                ));
            }
            if v.is_nan() || v.is_infinite() || nodata == Some(v) {
                holes += 1;
                if first_hole.is_none() {
                    first_hole = Some((values.len(), lineno, tok));
                }
            }
            values.push(v);
            on_line += 1;
        }
        if on_line > 0 {
            lines_of_values.push((lineno, on_line));
        }
    }
    if values.len() != expected {
        let mut message = format!(
            "expected ncols x nrows = {ncols} x {nrows} = {expected} values, found {}",
            values.len()
        );
        if let Some((row, &(lineno, k))) = lines_of_values
            .iter()
            .enumerate()
            .find(|(_, (_, k))| *k != ncols)
        {
            message.push_str(&format!(
                "; data row {} (line {lineno}) has {k} values, expected {ncols}",
                row + 1
            ));
        } else {
            message.push_str(&format!(
                "; found {} data rows of {ncols} values, expected nrows = {nrows}",
                lines_of_values.len()
            ));
        }
        let place = match lines_of_values.iter().find(|(_, k)| *k != ncols) {
            Some((lineno, _)) => format!("line {lineno}"),
            None => format!(
                "line {}",
                lines_of_values.last().map_or(header_end, |l| l.0)
            ),
        };
        return Err(Error::input(
            path,
            place,
            message,
            "make the header's ncols/nrows match the data (one line of ncols values per row)",
        ));
    }
    if let Some((k, lineno, tok)) = first_hole
        && policy.is_none()
    {
        let what = match nodata {
            Some(nd) => format!("NODATA ({nd}) or NaN"),
            None => "NaN".to_string(),
        };
        return Err(holes_refused(
            path,
            format!(
                "line {lineno}, row {} col {} (counted from 1 at the north-west corner, as in the file)",
                k / ncols + 1,
                k % ncols + 1
            ),
            format!("{holes} cell(s) are {what} (this one is `{tok}`)"),
        ));
    }
    let mut z = vec![0.0; expected];
    for (r, row) in values.chunks_exact(ncols).enumerate() {
        let j = nrows - 1 - r;
        z[j * ncols..(j + 1) * ncols].copy_from_slice(row);
    }
    match policy {
        Some(p) if holes > 0 => {
            // NODATA values become NaN, the one marker `with_holes` reads.
            for v in &mut z {
                if nodata == Some(*v) {
                    *v = f64::NAN;
                }
            }
            Heightmap::with_holes(ncols, nrows, [x0, y0], cell, z, p, path)
        }
        _ => Ok(Heightmap::from_parts(ncols, nrows, [x0, y0], cell, z)),
    }
}

#[cfg(test)]
mod tests {
    use std::fs;

    use approx::assert_abs_diff_eq;

    use super::super::fixtures::{SMALL_ASC, assert_err_contains, temp_dir, write};
    use super::*;

    #[test]
    fn asc_reads_north_first_and_round_trips() {
        let dir = temp_dir("asc_round_trip");
        let p = write(&dir, "small.asc", SMALL_ASC);
        let h = Heightmap::from_asc(&p).unwrap();
        assert_eq!(
            (h.nx(), h.ny(), h.cell(), h.origin()),
            (3, 4, 10.0, [100.0, 200.0])
        );
        // First data row is the north edge: its first value is the NW corner cell.
        assert_eq!(h.at(0, 3), Some(1.0));
        assert_eq!(h.at(2, 3), Some(3.0));
        // Last data row is the south edge.
        assert_eq!(h.at(0, 0), Some(10.0));
        assert_eq!(h.at(2, 0), Some(12.5));
        // Centre of the SW cell is (105, 205); of the NE cell (125, 235).
        assert_eq!(h.elevation(105.0, 205.0), 10.0);
        assert_eq!(h.elevation(125.0, 235.0), 3.0);
        // Halfway between the two southern-most centres of column 0: (10 + 7) / 2.
        assert_abs_diff_eq!(h.elevation(105.0, 210.0), 8.5, epsilon = 1e-12);
        // Going north from row 0 to row 1 in column 0 drops by 3 m over 10 m.
        assert_abs_diff_eq!(h.gradient(105.0, 210.0)[1], -0.3, epsilon = 1e-12);
        assert_eq!(h.min_max(), (1.0, 12.5));

        // Write and read back: the same grid.
        let q = dir.join("again.asc");
        h.write_asc(&q).unwrap();
        assert_eq!(Heightmap::from_asc(&q).unwrap(), h);

        // xllcenter / yllcenter give the centre of the SW cell.
        let c = SMALL_ASC
            .replace("xllcorner 100.0", "xllcenter 105")
            .replace("YllCorner 200", "yllcenter 205");
        let h2 = Heightmap::from_asc(&write(&dir, "centre.asc", &c)).unwrap();
        assert_eq!(h2.origin(), [100.0, 200.0]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn asc_rows_wrapped_over_lines_are_accepted() {
        let dir = temp_dir("asc_wrapped");
        let text = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4 5\n6\n";
        let h = Heightmap::from_asc(&write(&dir, "w.asc", text)).unwrap();
        assert_eq!(h.values(), &[4.0, 5.0, 6.0, 1.0, 2.0, 3.0]);
        let _ = fs::remove_dir_all(&dir);
    }
    #[test]
    fn an_undeclared_minus_9999_is_refused_as_nodata() {
        let text = "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n-9999 4\n";
        let e = parse_asc(text, Path::new("holes.asc"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("holes.asc") && e.contains("line 7") && e.contains("NODATA_value -9999"),
            "{e}"
        );
    }

    #[test]
    fn asc_errors_name_file_and_place() {
        let dir = temp_dir("asc_errors");
        let case = |name: &str, text: &str| Heightmap::from_asc(&write(&dir, name, text));

        assert_err_contains(
            Heightmap::from_asc(&dir.join("nowhere.asc")),
            &["nowhere.asc", "not found", "tried"],
        );
        assert_err_contains(
            case(
                "nocell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\n1 2\n",
            ),
            &["nocell.asc", "line 5", "cellsize"],
        );
        assert_err_contains(
            case(
                "badcell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize ten\n1 2\n",
            ),
            &["badcell.asc", "line 5", "`ten` is not a finite number"],
        );
        assert_err_contains(
            case(
                "badn.asc",
                "ncols 2.5\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n",
            ),
            &["badn.asc", "line 1", "ncols"],
        );
        assert_err_contains(
            case(
                "unknown.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncelsize 1\n1 2\n",
            ),
            &["unknown.asc", "line 5", "unknown header key `celsize`"],
        );
        assert_err_contains(
            case(
                "zerocell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 0\n1 2\n",
            ),
            &["zerocell.asc", "line 5", "positive"],
        );
        assert_err_contains(
            case(
                "negcell.asc",
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -3\n1 2\n",
            ),
            &["negcell.asc", "line 5", "positive"],
        );
        let head = "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n";
        assert_err_contains(
            case("short.asc", &format!("{head}1 2 3\n4 5\n7 8 9\n")),
            &[
                "short.asc",
                "line 8",
                "expected 3",
                "found 8",
                "data row 2",
                "has 2 values",
            ],
        );
        assert_err_contains(
            case("fewrows.asc", &format!("{head}1 2 3\n4 5 6\n")),
            &["fewrows.asc", "found 6", "found 2 data rows", "nrows = 3"],
        );
        assert_err_contains(
            case("word.asc", &format!("{head}1 2 3\n4 x 6\n7 8 9\n")),
            &["word.asc", "line 8, column 3", "`x` is not a number"],
        );
        assert_err_contains(
            case(
                "nodata.asc",
                &format!("{head}1 2 3\n4 5 -9999\n-9999 8 9\n"),
            ),
            &[
                "nodata.asc",
                "line 8",
                "row 2 col 3",
                "2 cell(s)",
                "this one is `-9999`",
                "fill the holes",
                "crop the DEM",
            ],
        );
        assert_err_contains(
            case("nan.asc", &format!("{head}1 NaN 3\n4 5 6\n7 8 9\n")),
            &[
                "nan.asc",
                "line 7",
                "row 1 col 2",
                "1 cell(s)",
                "fill the holes",
            ],
        );
        assert_err_contains(
            case("binary.asc", "ncols 1\n\u{0}\u{0}"),
            &["binary.asc", "line 2", "\\0"],
        );
        // Invalid UTF-8.
        let p = dir.join("latin1.asc");
        fs::write(&p, b"ncols 1\nnrows 1\n\xff\xfe").unwrap();
        assert_err_contains(Heightmap::from_asc(&p), &["latin1.asc", "line 3", "UTF-8"]);
        let _ = fs::remove_dir_all(&dir);
    }
}
