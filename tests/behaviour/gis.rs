//! Reading what GIS users have (issue 15): ESRI Shapefiles and GeoJSON through their crates,
//! attribute filters, and files in degrees refused with the command that reprojects them.
use crate::common::*;
use shallows::Simulation;
use shallows::world::region::water_area;
use std::path::Path;

/// Two buildings sharing a wall and a shed: (the `type` attribute, the footprint).
fn footprints() -> Vec<(&'static str, Vec<[f64; 2]>)> {
    vec![
        (
            "building",
            vec![[2.5, -1.5], [4.0, -1.5], [4.0, 1.5], [2.5, 1.5]],
        ),
        (
            "building",
            vec![[4.0, -1.5], [5.5, -1.5], [5.5, 1.5], [4.0, 1.5]],
        ),
        ("shed", vec![[6.0, 2.0], [6.5, 2.0], [6.5, 2.5], [6.0, 2.5]]),
    ]
}

fn write_shapefile(path: &Path, prj: Option<&str>) {
    use shapefile::dbase::{FieldName, FieldValue, Record, TableWriterBuilder};
    let table =
        TableWriterBuilder::new().add_character_field(FieldName::try_from("type").unwrap(), 16);
    let mut w = shapefile::Writer::from_path(path, table).unwrap();
    for (kind, ring) in footprints() {
        let mut pts: Vec<shapefile::Point> = ring
            .iter()
            .map(|p| shapefile::Point::new(p[0], p[1]))
            .collect();
        pts.push(pts[0]);
        let poly = shapefile::Polygon::new(shapefile::PolygonRing::Outer(pts));
        let mut rec = Record::default();
        rec.insert(
            "type".to_string(),
            FieldValue::Character(Some(kind.to_string())),
        );
        w.write_shape_and_record(&poly, &rec).unwrap();
    }
    drop(w);
    if let Some(prj) = prj {
        std::fs::write(path.with_extension("prj"), prj).unwrap();
    }
}

fn write_geojson(path: &Path, crs: Option<&str>) {
    let features: Vec<String> = footprints()
        .iter()
        .map(|(kind, ring)| {
            let mut r: Vec<String> = ring.iter().map(|p| format!("[{}, {}]", p[0], p[1])).collect();
            r.push(r[0].clone());
            format!(
                r#"{{"type": "Feature", "properties": {{"type": "{kind}"}}, "geometry": {{"type": "Polygon", "coordinates": [[{}]]}}}}"#,
                r.join(", ")
            )
        })
        .collect();
    let crs = crs.map_or(String::new(), |c| {
        format!(r#""crs": {{"type": "name", "properties": {{"name": "{c}"}}}}, "#)
    });
    std::fs::write(
        path,
        format!(
            r#"{{"type": "FeatureCollection", {crs}"features": [{}]}}"#,
            features.join(", ")
        ),
    )
    .unwrap();
}

fn scene_with(file: &Path, filter: &str) -> String {
    format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.1\n[time]\nend = 1.0\n[[wall]]\nloop = [[-4, -4], [8, -4], [8, 4], [-4, 4]]\n[[wall]]\nfile = \"{}\"\ninterior = \"land\"\n{filter}[[fluid]]\nrectangle = {{ min = [-4, -4], max = [2, 4] }}\ndepth = 0.3\n",
        file.display()
    )
}

/// The same footprints as a Shapefile and as GeoJSON give identical walls: the two buildings
/// merged into one block, the shed left out by the filter (96 − 9 m² of water), or kept
/// without it (96 − 9 − 0.25 m²).
#[test]
fn a_shapefile_and_a_geojson_of_the_same_polygons_give_the_same_walls() {
    let dir = tmp_dir("gis-same");
    let (shp, json) = (dir.join("fp.shp"), dir.join("fp.geojson"));
    write_shapefile(
        &shp,
        Some(r#"PROJCS["WGS 84 / UTM zone 29N",GEOGCS["WGS 84"]]"#),
    );
    write_geojson(&json, Some("urn:ogc:def:crs:EPSG::32629"));
    for (filter, area) in [
        ("filter = { type = \"building\" }\n", 96.0 - 9.0),
        ("", 96.0 - 9.0 - 0.25),
    ] {
        let walls = |f: &Path| {
            let sim = Simulation::from_scene(&scene(&scene_with(f, filter)))
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let w = sim.walls().unwrap();
            (
                w.walls().to_vec(),
                water_area(w.walls()),
                w.repair().cloned(),
            )
        };
        let (a, area_a, repair) = walls(&shp);
        let (b, area_b, _) = walls(&json);
        assert_eq!(a, b, "filter {filter:?}");
        assert!((area_a - area).abs() < 1e-9 * area && (area_b - area).abs() < 1e-9 * area);
        assert_eq!(repair.expect("the buildings share a wall").merged, 2);
        println!(
            "filter {filter:?}: {} walls, water {area_a} m² from both files",
            a.len()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A filter nothing matches is an error naming the filter, not an empty wall set.
#[test]
fn a_filter_that_matches_nothing_is_refused() {
    let dir = tmp_dir("gis-nomatch");
    let json = dir.join("fp.geojson");
    write_geojson(&json, None);
    let e = Simulation::from_scene(&scene(&scene_with(
        &json,
        "filter = { type = \"church\" }\n",
    )))
    .err()
    .expect("refused")
    .to_string();
    assert!(
        e.contains("no feature of the 3 matches") && e.contains("church"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Files in degrees are refused with the ogr2ogr command that reprojects them: a Shapefile
/// whose `.prj` is geographic, a GeoJSON naming CRS84, and a GeoJSON without `crs` (WGS 84 by
/// RFC 7946) whose coordinates are plausible degrees spanning less than 2 units.
#[test]
fn files_in_degrees_are_refused_with_the_reprojection_command() {
    let dir = tmp_dir("gis-degrees");
    let shp = dir.join("geo.shp");
    write_shapefile(&shp, Some(r#"GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984"]]"#));
    let named = dir.join("named.geojson");
    write_geojson(&named, Some("urn:ogc:def:crs:OGC:1.3:CRS84"));
    let tiny = dir.join("tiny.geojson");
    std::fs::write(
        &tiny,
        r#"{"type": "Polygon", "coordinates": [[[-6.8, 62.0], [-6.7, 62.0], [-6.7, 62.1], [-6.8, 62.0]]]}"#,
    )
    .unwrap();
    for f in [&shp, &named, &tiny] {
        let e = Simulation::from_scene(&scene(&scene_with(f, "")))
            .err()
            .unwrap_or_else(|| panic!("{}: read as metres", f.display()))
            .to_string();
        assert!(
            e.contains("longitude and latitude in degrees") && e.contains("ogr2ogr -t_srs EPSG:"),
            "{}: {e}",
            f.display()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
