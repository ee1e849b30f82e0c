//! OpenStreetMap extracts to AERIS road scenes (docs/world-model.md "Road maps (OpenStreetMap)").
//!
//! [`read()`] loads the road ways of an `.osm.pbf` (crate `osmpbf`), `.osm` XML or `.osm.bz2` file;
//! [`Window`] crops a square around a latitude/longitude, projects it to local metres and builds the road
//! graph ([`cut`]); [`search`] finds the windows of an extract whose road density comes closest to a target,
//! so the paper's scenes can be rebuilt from any extract with one command.

pub mod read;
mod search;
mod window;

pub use read::{read, OsmData, OsmError, RoadFilter};
pub use search::{search, WindowMatch};
pub use window::{cut, Cut, Projection, Window};

/// ODbL attribution carried by every scene cut from OpenStreetMap data.
pub const ATTRIBUTION: &str =
    "Map data © OpenStreetMap contributors, available under the Open Database License (ODbL) 1.0, \
        https://www.openstreetmap.org/copyright";

/// Great-circle distance in metres between two (lat, lon) points in degrees (haversine, mean Earth radius).
pub fn haversine_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (la1, la2) = (a[0].to_radians(), b[0].to_radians());
    let dla = la2 - la1;
    let dlo = (b[1] - a[1]).to_radians();
    let h = (dla / 2.0).sin().powi(2) + la1.cos() * la2.cos() * (dlo / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS_M * h.sqrt().asin()
}

/// Mean Earth radius (IUGG). libosmium uses 6,372,797.56 m, 0.03% longer.
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// `file name (SHA-256 …)`: how a scene names the extract it was cut from.
pub fn source_of(path: &std::path::Path) -> Result<String, OsmError> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(path).map_err(|cause| OsmError::Io { path: path.display().to_string(), cause })?;
    let digest: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(format!("{name} (SHA-256 {digest})"))
}

/// The scene of `window`: the cut's largest connected component (what entities walk on), the density of
/// every road in the window, the source and the ODbL attribution.
pub fn build_scene(
    data: &OsmData,
    source: String,
    window: &Window,
    name: &str,
    command: String,
) -> Result<(isac::roads::RoadScene, Cut), OsmError> {
    let cut = cut(data, window)?;
    // Centimetres are plenty for ground mobility and keep the scene files small (unless rounding would
    // shrink an edge to nothing: then the metres stay as cut).
    let round = |p: [f64; 2]| [(p[0] * 100.0).round() / 100.0, (p[1] * 100.0).round() / 100.0];
    let largest = cut.graph.largest_component();
    let graph = isac::roads::RoadGraph::new(isac::roads::RoadGraphData {
        nodes: largest.nodes().iter().copied().map(round).collect(),
        edges: largest
            .edges()
            .iter()
            .map(|e| isac::roads::RoadEdge {
                from: e.from,
                to: e.to,
                points: e.points.iter().copied().map(round).collect(),
            })
            .collect(),
    })
    .unwrap_or(largest);
    let scene = isac::roads::RoadScene {
        name: name.to_owned(),
        description: format!(
            "{:.1} km/km² of road in a {} m window; {} ways, {} components, the largest ({:.0}% of the length) kept",
            cut.density_km_per_km2,
            window.size_m,
            cut.ways,
            cut.components,
            100.0 * cut.largest_component_share
        ),
        source,
        attribution: ATTRIBUTION.to_owned(),
        window: Some(isac::roads::SceneWindow { lat: window.lat, lon: window.lon, size_m: window.size_m }),
        command,
        density_km_per_km2: cut.density_km_per_km2,
        area_x: window.size_m,
        area_y: window.size_m,
        graph,
    };
    Ok((scene, cut))
}
