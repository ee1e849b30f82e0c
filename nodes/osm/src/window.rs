//! Cropping an extract to a square window in local metres and building its road graph.

use crate::read::{OsmData, OsmError};
use isac::roads::{RoadEdge, RoadGraph, RoadGraphData};
use std::collections::HashMap;

/// Local tangent-plane projection around (lat0, lon0): x east, y north, metres (equirectangular; over a
/// 500 m window its error against the geodesic is far below a metre).
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    pub lat0: f64,
    pub lon0: f64,
}

impl Projection {
    pub fn project(&self, p: [f64; 2]) -> [f64; 2] {
        let r = crate::EARTH_RADIUS_M;
        [r * self.lat0.to_radians().cos() * (p[1] - self.lon0).to_radians(), r * (p[0] - self.lat0).to_radians()]
    }

    pub fn unproject(&self, xy: [f64; 2]) -> [f64; 2] {
        let r = crate::EARTH_RADIUS_M;
        [self.lat0 + (xy[1] / r).to_degrees(), self.lon0 + (xy[0] / (r * self.lat0.to_radians().cos())).to_degrees()]
    }
}

/// A square window: centre (lat, lon) in degrees and side in metres. Local coordinates run over
/// [0, size] × [0, size] with the centre at (size/2, size/2), x east, y north.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub lat: f64,
    pub lon: f64,
    pub size_m: f64,
}

impl Window {
    pub fn projection(&self) -> Projection {
        Projection { lat0: self.lat, lon0: self.lon }
    }

    /// (lat, lon) → window metres.
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        let [x, y] = self.projection().project(p);
        [x + self.size_m / 2.0, y + self.size_m / 2.0]
    }
}

/// Liang–Barsky: the parameter range [t0, t1] of segment a→b inside [0, size]², if any.
pub(crate) fn clip(a: [f64; 2], b: [f64; 2], size: f64) -> Option<(f64, f64)> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-d[0], a[0]), (d[0], size - a[0]), (-d[1], a[1]), (d[1], size - a[1])] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 < t1).then_some((t0, t1))
}

fn lerp(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// What cropping a window gave.
#[derive(Debug, Clone)]
pub struct Cut {
    /// Every road piece inside the window, as a graph (all components).
    pub graph: RoadGraph,
    /// km of road in the window per km².
    pub density_km_per_km2: f64,
    /// Ways with at least one piece inside.
    pub ways: usize,
    /// Connected components and the share of the length the largest one holds.
    pub components: usize,
    pub largest_component_share: f64,
}

/// A graph vertex: an OSM node, or a point where a way crosses the window's edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Vertex {
    Osm(i64),
    Boundary(usize),
}

/// Crops `data` to `window`: clips each way to the square, makes a graph node at every way end, every
/// window crossing and every OSM node shared by two ways (or met twice by one), and an edge for each piece
/// of way between nodes, its polyline in window metres.
pub fn cut(data: &OsmData, window: &Window) -> Result<Cut, OsmError> {
    check_window(data, window)?;
    let size = window.size_m;
    let clipped = Clipped::of(data, window);
    if clipped.runs.is_empty() {
        return Err(OsmError::Window(format!(
            "no road inside the {size} m window at lat {}, lon {} (the extract has roads elsewhere)",
            window.lat, window.lon
        )));
    }
    let graph = RoadGraph::new(clipped.graph()).map_err(|e| OsmError::Window(e.to_string()))?;
    let components = graph.components();
    let total = graph.total_length();
    let largest: f64 = components[0].iter().map(|&e| graph.edge_length(e)).sum();
    Ok(Cut {
        density_km_per_km2: graph.density_km_per_km2(size, size),
        ways: clipped.ways,
        components: components.len(),
        largest_component_share: largest / total,
        graph,
    })
}

/// A window of positive size centred inside the extract.
fn check_window(data: &OsmData, window: &Window) -> Result<(), OsmError> {
    let [min_lat, min_lon, max_lat, max_lon] = data.bounds;
    if !(window.size_m.is_finite() && window.size_m > 0.0) {
        return Err(OsmError::Window(format!(
            "window size must be a positive number of metres, got {}",
            window.size_m
        )));
    }
    if !(min_lat..=max_lat).contains(&window.lat) || !(min_lon..=max_lon).contains(&window.lon) {
        return Err(OsmError::Window(format!(
            "window centre lat {}, lon {} lies outside the extract (lat {min_lat:.5}..{max_lat:.5}, lon \
                {min_lon:.5}..{max_lon:.5})",
            window.lat, window.lon
        )));
    }
    Ok(())
}

/// The ways clipped to the window: runs of consecutive vertices inside it (one per stretch of a way), the
/// local position of every vertex, and how many ways keep a stretch.
struct Clipped {
    runs: Vec<Vec<Vertex>>,
    osm_points: HashMap<i64, [f64; 2]>,
    boundary_points: Vec<[f64; 2]>,
    ways: usize,
}

impl Clipped {
    fn of(data: &OsmData, window: &Window) -> Self {
        let mut clipped =
            Clipped { runs: Vec::new(), osm_points: HashMap::new(), boundary_points: Vec::new(), ways: 0 };
        for way in &data.ways {
            let before = clipped.runs.len();
            clipped.clip_way(data, window, &way.refs);
            if clipped.runs.len() > before {
                clipped.ways += 1;
            }
        }
        clipped
    }

    /// Adds the stretches of one way (its node ids) that lie inside the window; a node missing from the
    /// extract ends a stretch.
    fn clip_way(&mut self, data: &OsmData, window: &Window, refs: &[i64]) {
        let mut run: Vec<Vertex> = Vec::new();
        let close = |run: &mut Vec<Vertex>, runs: &mut Vec<Vec<Vertex>>| {
            if run.len() >= 2 {
                runs.push(std::mem::take(run));
            }
            run.clear();
        };
        for pair in refs.windows(2) {
            let (Some(&ga), Some(&gb)) = (data.nodes.get(&pair[0]), data.nodes.get(&pair[1])) else {
                close(&mut run, &mut self.runs);
                continue;
            };
            let (a, b) = (window.to_local(ga), window.to_local(gb));
            let Some((t0, t1)) = clip(a, b, window.size_m) else {
                close(&mut run, &mut self.runs);
                continue;
            };
            let start = if t0 > 0.0 {
                close(&mut run, &mut self.runs);
                self.boundary_points.push(lerp(a, b, t0));
                Vertex::Boundary(self.boundary_points.len() - 1)
            } else {
                self.osm_points.insert(pair[0], a);
                Vertex::Osm(pair[0])
            };
            if run.last() != Some(&start) {
                run.push(start);
            }
            if t1 < 1.0 {
                self.boundary_points.push(lerp(a, b, t1));
                run.push(Vertex::Boundary(self.boundary_points.len() - 1));
                close(&mut run, &mut self.runs);
            } else {
                self.osm_points.insert(pair[1], b);
                run.push(Vertex::Osm(pair[1]));
            }
        }
        close(&mut run, &mut self.runs);
    }

    fn position(&self, v: Vertex) -> [f64; 2] {
        match v {
            Vertex::Osm(id) => self.osm_points[&id],
            Vertex::Boundary(i) => self.boundary_points[i],
        }
    }

    /// The road graph: a node at every run's ends and every vertex used twice, an edge for each piece
    /// of a run between two nodes (pieces of zero length dropped).
    fn graph(&self) -> RoadGraphData {
        let mut uses: HashMap<Vertex, usize> = HashMap::new();
        for v in self.runs.iter().flatten() {
            *uses.entry(*v).or_default() += 1;
        }
        let mut index: HashMap<Vertex, usize> = HashMap::new();
        let mut nodes: Vec<[f64; 2]> = Vec::new();
        let mut node_of = |v: Vertex, nodes: &mut Vec<[f64; 2]>| -> usize {
            *index.entry(v).or_insert_with(|| {
                nodes.push(self.position(v));
                nodes.len() - 1
            })
        };
        let mut edges = Vec::new();
        for run in &self.runs {
            let mut from = node_of(run[0], &mut nodes);
            let mut points = vec![self.position(run[0])];
            for (i, &v) in run.iter().enumerate().skip(1) {
                let p = self.position(v);
                if points.last().is_some_and(|q| q[0] == p[0] && q[1] == p[1]) && i + 1 < run.len() {
                    continue;
                }
                points.push(p);
                if i + 1 == run.len() || uses[&v] > 1 {
                    let to = node_of(v, &mut nodes);
                    let length: f64 = points.windows(2).map(|s| (s[0][0] - s[1][0]).hypot(s[0][1] - s[1][1])).sum();
                    if length > 0.0 {
                        edges.push(RoadEdge { from, to, points: std::mem::take(&mut points) });
                    }
                    points = vec![p];
                    from = to;
                }
            }
        }
        RoadGraphData { nodes, edges }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_keeps_the_inside_part() {
        assert_eq!(clip([-10.0, 5.0], [10.0, 5.0], 10.0), Some((0.5, 1.0)));
        assert_eq!(clip([2.0, 2.0], [3.0, 3.0], 10.0), Some((0.0, 1.0)));
        assert_eq!(clip([-5.0, -5.0], [-1.0, 20.0], 10.0), None);
        let (t0, t1) = clip([-5.0, 5.0], [15.0, 5.0], 10.0).unwrap();
        assert!((t0 - 0.25).abs() < 1e-12 && (t1 - 0.75).abs() < 1e-12);
    }

    #[test]
    fn projection_round_trips_and_matches_haversine() {
        let p = Projection { lat0: 60.17, lon0: 24.94 };
        let q = [60.1712, 24.9431];
        let back = p.unproject(p.project(q));
        assert!((back[0] - q[0]).abs() < 1e-12 && (back[1] - q[1]).abs() < 1e-12);
        let xy = p.project(q);
        let planar = xy[0].hypot(xy[1]);
        let geodesic = crate::haversine_m([60.17, 24.94], q);
        assert!((planar - geodesic).abs() < 1e-3 * geodesic, "{planar} vs {geodesic}");
    }
}
