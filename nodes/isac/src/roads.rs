//! Road graphs for road-constrained ground mobility (docs/world-model.md "World model" and "Road maps
//! (OpenStreetMap)"): the graph, the scene file that ships it, an entity's place on it and its walk, and synthetic
//! scenes for tests. Loading OpenStreetMap data lives in the `aeris-osm` crate; this module only knows local metres.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum RoadError {
    #[error("cannot read road scene {path}: {source}")]
    Read {
        path: String,
        // In the message, not the chain: `{:#}` would print it twice.
        source: std::io::Error,
    },
    #[error("bad road scene {path}: {source}")]
    Parse { path: String, source: serde_yaml::Error },
    #[error("bad road graph: {0}")]
    Invalid(String),
}

fn invalid<T>(reason: impl Into<String>) -> Result<T, RoadError> {
    Err(RoadError::Invalid(reason.into()))
}

/// One road between two graph nodes, drawn as a polyline in local metres (first and last point are the
/// nodes' positions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadEdge {
    pub from: usize,
    pub to: usize,
    pub points: Vec<[f64; 2]>,
}

/// The serialized form: what a scene file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadGraphData {
    /// Intersections, dead ends and window-boundary cuts, in local metres.
    pub nodes: Vec<[f64; 2]>,
    pub edges: Vec<RoadEdge>,
}

/// An undirected road graph with per-edge arc lengths, checked on construction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RoadGraphData", into = "RoadGraphData")]
pub struct RoadGraph {
    data: RoadGraphData,
    /// `[edge][i]`: arc length from the edge's first point to its point i.
    cumulative: Vec<Vec<f64>>,
    /// `[node]`: (edge, leaves the node forward, i.e. the node is the edge's `from`).
    incident: Vec<Vec<(usize, bool)>>,
}

impl From<RoadGraph> for RoadGraphData {
    fn from(graph: RoadGraph) -> Self {
        graph.data
    }
}

impl TryFrom<RoadGraphData> for RoadGraph {
    type Error = RoadError;
    fn try_from(data: RoadGraphData) -> Result<Self, RoadError> {
        RoadGraph::new(data)
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl RoadGraph {
    /// Checks indices, finiteness and that every polyline runs from its `from` node to its `to` node.
    pub fn new(data: RoadGraphData) -> Result<RoadGraph, RoadError> {
        if data.edges.is_empty() {
            return invalid("the graph has no edges");
        }
        if let Some(i) = data.nodes.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return invalid(format!("node {i} has a non-finite position"));
        }
        let mut cumulative = Vec::with_capacity(data.edges.len());
        let mut incident = vec![Vec::new(); data.nodes.len()];
        for (i, edge) in data.edges.iter().enumerate() {
            if edge.from >= data.nodes.len() || edge.to >= data.nodes.len() {
                return invalid(format!(
                    "edge {i} joins node {} and {}, but there are {} nodes",
                    edge.from,
                    edge.to,
                    data.nodes.len()
                ));
            }
            if edge.points.len() < 2 || edge.points.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
                return invalid(format!("edge {i} needs at least two finite points"));
            }
            const SNAP: f64 = 1e-3;
            if distance(edge.points[0], data.nodes[edge.from]) > SNAP
                || distance(edge.points[edge.points.len() - 1], data.nodes[edge.to]) > SNAP
            {
                return invalid(format!(
                    "edge {i}'s polyline does not run from node {} to node {}",
                    edge.from, edge.to
                ));
            }
            let mut arc = Vec::with_capacity(edge.points.len());
            let mut total = 0.0;
            arc.push(0.0);
            for pair in edge.points.windows(2) {
                total += distance(pair[0], pair[1]);
                arc.push(total);
            }
            if total <= 0.0 {
                return invalid(format!("edge {i} has zero length"));
            }
            cumulative.push(arc);
            incident[edge.from].push((i, true));
            incident[edge.to].push((i, false));
        }
        Ok(RoadGraph { data, cumulative, incident })
    }

    pub fn nodes(&self) -> &[[f64; 2]] {
        &self.data.nodes
    }

    pub fn edges(&self) -> &[RoadEdge] {
        &self.data.edges
    }

    pub fn edge_length(&self, edge: usize) -> f64 {
        *self.cumulative[edge].last().expect("edges have two points")
    }

    /// Σ edge lengths, metres.
    pub fn total_length(&self) -> f64 {
        (0..self.data.edges.len()).map(|e| self.edge_length(e)).sum()
    }

    /// Road length per area: km of road per km² of a `area_x` × `area_y` metre window.
    pub fn density_km_per_km2(&self, area_x: f64, area_y: f64) -> f64 {
        (self.total_length() / 1e3) / (area_x * area_y / 1e6)
    }

    /// Edges incident to `node`: (edge, whether the edge leaves it forward).
    pub fn incident(&self, node: usize) -> &[(usize, bool)] {
        &self.incident[node]
    }

    /// The point `offset` metres along `edge` from its `from` end (clamped to the edge).
    pub fn point_at(&self, edge: usize, offset: f64) -> [f64; 2] {
        let arc = &self.cumulative[edge];
        let points = &self.data.edges[edge].points;
        let offset = offset.clamp(0.0, arc[arc.len() - 1]);
        let i = arc.partition_point(|&s| s <= offset).clamp(1, arc.len() - 1);
        let span = arc[i] - arc[i - 1];
        let t = if span > 0.0 { (offset - arc[i - 1]) / span } else { 0.0 };
        let (a, b) = (points[i - 1], points[i]);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// The smallest axis-aligned box holding every point: ([min_x, min_y], [max_x, max_y]).
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in self.data.edges.iter().flat_map(|e| &e.points) {
            for axis in 0..2 {
                lo[axis] = lo[axis].min(p[axis]);
                hi[axis] = hi[axis].max(p[axis]);
            }
        }
        (lo, hi)
    }

    /// Connected components as lists of edge indices, largest total length first.
    pub fn components(&self) -> Vec<Vec<usize>> {
        let mut component_of = vec![usize::MAX; self.data.nodes.len()];
        let mut count = 0;
        for start in 0..self.data.nodes.len() {
            if component_of[start] != usize::MAX {
                continue;
            }
            component_of[start] = count;
            let mut stack = vec![start];
            while let Some(node) = stack.pop() {
                for &(edge, forward) in &self.incident[node] {
                    let e = &self.data.edges[edge];
                    let other = if forward { e.to } else { e.from };
                    if component_of[other] == usize::MAX {
                        component_of[other] = count;
                        stack.push(other);
                    }
                }
            }
            count += 1;
        }
        let mut components = vec![Vec::new(); count];
        for (i, edge) in self.data.edges.iter().enumerate() {
            components[component_of[edge.from]].push(i);
        }
        components.retain(|c| !c.is_empty());
        let length = |c: &Vec<usize>| c.iter().map(|&e| self.edge_length(e)).sum::<f64>();
        components.sort_by(|a, b| length(b).total_cmp(&length(a)));
        components
    }

    /// The subgraph of the largest connected component, nodes renumbered, so that every edge is reachable
    /// from every other (the walk below never leaves a component).
    pub fn largest_component(&self) -> RoadGraph {
        let keep = &self.components()[0];
        let mut index = vec![usize::MAX; self.data.nodes.len()];
        let mut nodes = Vec::new();
        let mut edges = Vec::with_capacity(keep.len());
        for &e in keep {
            let edge = &self.data.edges[e];
            for node in [edge.from, edge.to] {
                if index[node] == usize::MAX {
                    index[node] = nodes.len();
                    nodes.push(self.data.nodes[node]);
                }
            }
            edges.push(RoadEdge { from: index[edge.from], to: index[edge.to], points: edge.points.clone() });
        }
        RoadGraph::new(RoadGraphData { nodes, edges }).expect("a component of a valid graph is valid")
    }
}

/// A road-constrained entity's place: on `edge`, `offset` metres from its `from` end, heading toward `to`
/// when `forward`, moving `speed` metres per slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadPosition {
    pub edge: usize,
    pub offset: f64,
    pub forward: bool,
    pub speed: f64,
}

impl RoadPosition {
    /// Uniform over the graph's length (edge by length, offset uniform), random heading, at rest.
    pub fn uniform<R: Rng>(graph: &RoadGraph, rng: &mut R) -> RoadPosition {
        let mut s = rng.random_range(0.0..graph.total_length());
        let mut edge = graph.edges().len() - 1;
        for e in 0..graph.edges().len() {
            let length = graph.edge_length(e);
            if s < length {
                edge = e;
                break;
            }
            s -= length;
        }
        let offset = s.min(graph.edge_length(edge));
        RoadPosition { edge, offset, forward: rng.random_bool(0.5), speed: 0.0 }
    }

    pub fn point(&self, graph: &RoadGraph) -> [f64; 2] {
        graph.point_at(self.edge, self.offset)
    }

    /// One slot: speed ← clip(speed + N(0, σ_v²), 0, v_max), then that far along the road; at a node a
    /// uniformly random next edge other than the one arrived on (a U-turn only at a dead end).
    pub fn walk<R: Rng>(&mut self, graph: &RoadGraph, max_speed: f64, speed_sigma: f64, rng: &mut R) {
        self.walk_entering(graph, max_speed, speed_sigma, rng, &mut |_| {});
    }

    /// [`walk`](Self::walk), calling `entered` with every edge turned onto (a fast walker can cross a short
    /// edge within one slot).
    pub fn walk_entering<R: Rng>(
        &mut self,
        graph: &RoadGraph,
        max_speed: f64,
        speed_sigma: f64,
        rng: &mut R,
        entered: &mut dyn FnMut(usize),
    ) {
        let noise: f64 = StandardNormal.sample(rng);
        self.speed = (self.speed + speed_sigma * noise).clamp(0.0, max_speed);
        let mut remaining = self.speed;
        // A short edge can be crossed several times in one slot; the bound keeps a degenerate graph finite.
        for _ in 0..10_000 {
            let length = graph.edge_length(self.edge);
            let ahead = if self.forward { length - self.offset } else { self.offset };
            if remaining < ahead {
                self.offset += if self.forward { remaining } else { -remaining };
                return;
            }
            remaining -= ahead;
            let edge = &graph.edges()[self.edge];
            let node = if self.forward { edge.to } else { edge.from };
            let arrived = (self.edge, !self.forward);
            let choices = graph.incident(node);
            let onward: Vec<(usize, bool)> = choices.iter().copied().filter(|&c| c != arrived).collect();
            let (next, forward) = if onward.is_empty() { arrived } else { onward[rng.random_range(0..onward.len())] };
            self.edge = next;
            entered(next);
            self.forward = forward;
            self.offset = if forward { 0.0 } else { graph.edge_length(next) };
        }
    }
}

/// Where a scene came from: the OSM window it was cut from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneWindow {
    /// Window centre, WGS 84 degrees.
    pub lat: f64,
    pub lon: f64,
    /// Side of the square window, metres.
    pub size_m: f64,
}

/// A road scene file: a graph in the world's local metres plus what a reader needs to trust and cite it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadScene {
    pub name: String,
    pub description: String,
    /// The input it was built from (file name and SHA-256), or "synthetic".
    pub source: String,
    /// Licence and attribution of the data (ODbL for OpenStreetMap).
    pub attribution: String,
    /// The cut window; absent for synthetic scenes.
    pub window: Option<SceneWindow>,
    /// The command that rebuilds this file.
    pub command: String,
    /// km of kept road inside the window per km² (every component).
    pub density_km_per_km2: f64,
    /// Side lengths of the local frame, metres (the world's area must match).
    pub area_x: f64,
    pub area_y: f64,
    /// The largest connected component: the graph entities walk on.
    pub graph: RoadGraph,
}

impl RoadScene {
    pub fn from_yaml_file(path: &Path) -> Result<RoadScene, RoadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| RoadError::Read { path: path.display().to_string(), source })?;
        Self::from_yaml_str(&text).map_err(|e| match e {
            RoadError::Parse { source, .. } => RoadError::Parse { path: path.display().to_string(), source },
            other => other,
        })
    }

    pub fn from_yaml_str(text: &str) -> Result<RoadScene, RoadError> {
        let scene: RoadScene =
            serde_yaml::from_str(text).map_err(|source| RoadError::Parse { path: "<text>".into(), source })?;
        let (lo, hi) = scene.graph.bounds();
        const SLACK: f64 = 1e-6;
        if lo[0] < -SLACK || lo[1] < -SLACK || hi[0] > scene.area_x + SLACK || hi[1] > scene.area_y + SLACK {
            return invalid(format!(
                "scene `{}` has road points outside its {} m × {} m area (bounds {:?} .. {:?})",
                scene.name, scene.area_x, scene.area_y, lo, hi
            ));
        }
        Ok(scene)
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("a scene always serializes")
    }
}

/// Synthetic road layouts at a target density, for tests and for users without OSM data.
pub mod synthetic {
    use super::*;

    /// The three layouts of the paper's scenes.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Layout {
        /// Evenly spaced streets in both directions.
        Grid,
        /// Two parallel arterials along x with full-height cross streets.
        Corridor,
        /// One through road along x with dead-end branches.
        Sparse,
    }

    impl std::str::FromStr for Layout {
        type Err = String;
        fn from_str(s: &str) -> Result<Self, String> {
            match s {
                "grid" => Ok(Layout::Grid),
                "corridor" => Ok(Layout::Corridor),
                "sparse" => Ok(Layout::Sparse),
                other => Err(format!("unknown layout `{other}` (grid | corridor | sparse)")),
            }
        }
    }

    /// Splits straight segments at their mutual crossings and joins coincident endpoints into one graph.
    pub fn graph_from_segments(segments: &[[[f64; 2]; 2]]) -> Result<RoadGraph, RoadError> {
        // Parameters along each segment where it must be cut.
        let mut cuts: Vec<Vec<f64>> = segments.iter().map(|_| vec![0.0, 1.0]).collect();
        for i in 0..segments.len() {
            for j in i + 1..segments.len() {
                let ([p, p2], [q, q2]) = (segments[i], segments[j]);
                let r = [p2[0] - p[0], p2[1] - p[1]];
                let s = [q2[0] - q[0], q2[1] - q[1]];
                let cross = r[0] * s[1] - r[1] * s[0];
                if cross.abs() < 1e-12 {
                    continue;
                }
                let qp = [q[0] - p[0], q[1] - p[1]];
                let t = (qp[0] * s[1] - qp[1] * s[0]) / cross;
                let u = (qp[0] * r[1] - qp[1] * r[0]) / cross;
                const EPS: f64 = 1e-9;
                if (-EPS..=1.0 + EPS).contains(&t) && (-EPS..=1.0 + EPS).contains(&u) {
                    cuts[i].push(t.clamp(0.0, 1.0));
                    cuts[j].push(u.clamp(0.0, 1.0));
                }
            }
        }
        let mut nodes: Vec<[f64; 2]> = Vec::new();
        let mut node_at = |p: [f64; 2]| -> usize {
            match nodes.iter().position(|n| distance(*n, p) < 1e-6) {
                Some(i) => i,
                None => {
                    nodes.push(p);
                    nodes.len() - 1
                }
            }
        };
        let mut edges = Vec::new();
        for (segment, ts) in segments.iter().zip(&mut cuts) {
            ts.sort_by(f64::total_cmp);
            ts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
            let at = |t: f64| {
                [
                    segment[0][0] + t * (segment[1][0] - segment[0][0]),
                    segment[0][1] + t * (segment[1][1] - segment[0][1]),
                ]
            };
            for pair in ts.windows(2) {
                let (a, b) = (at(pair[0]), at(pair[1]));
                if distance(a, b) < 1e-6 {
                    continue;
                }
                let (from, to) = (node_at(a), node_at(b));
                edges.push(RoadEdge { from, to, points: vec![a, b] });
            }
        }
        RoadGraph::new(RoadGraphData { nodes, edges })
    }

    /// A `layout` road graph over `area_x` × `area_y` metres whose density is `density` km/km² (the last
    /// street is cut short to hit it).
    pub fn scene(layout: Layout, density: f64, area_x: f64, area_y: f64) -> Result<RoadScene, RoadError> {
        let area_km2 = area_x * area_y / 1e6;
        let mut budget = density * area_km2 * 1e3;
        if !(budget.is_finite() && budget > 0.0) {
            return invalid(format!("target density must be positive, got {density}"));
        }
        let mut segments: Vec<[[f64; 2]; 2]> = Vec::new();
        let mut take = |segment: [[f64; 2]; 2], budget: &mut f64| -> bool {
            let length = distance(segment[0], segment[1]);
            if *budget <= 1e-9 {
                return false;
            }
            let t = (*budget / length).min(1.0);
            let end = [
                segment[0][0] + t * (segment[1][0] - segment[0][0]),
                segment[0][1] + t * (segment[1][1] - segment[0][1]),
            ];
            segments.push([segment[0], end]);
            *budget -= length * t;
            true
        };
        let across = |y: f64| [[0.0, y], [area_x, y]];
        let down = |x: f64| [[x, 0.0], [x, area_y]];
        match layout {
            Layout::Grid => {
                // n streets each way fill the budget: n (area_x + area_y) ≈ budget.
                let n = (budget / (area_x + area_y)).ceil().max(1.0) as usize;
                for i in 0..n {
                    let f = (i as f64 + 0.5) / n as f64;
                    take(across(f * area_y), &mut budget);
                    take(down(f * area_x), &mut budget);
                }
            }
            Layout::Corridor => {
                take(across(0.46 * area_y), &mut budget);
                take(across(0.54 * area_y), &mut budget);
                let n = (budget / area_y).ceil().max(1.0) as usize;
                for i in 0..n {
                    take(down((i as f64 + 0.5) / n as f64 * area_x), &mut budget);
                }
            }
            Layout::Sparse => {
                let spine = 0.5 * area_y;
                take(across(spine), &mut budget);
                let n = (budget / (0.4 * area_y)).ceil().max(1.0) as usize;
                for i in 0..n {
                    let x = (i as f64 + 0.5) / n as f64 * area_x;
                    let end = if i % 2 == 0 { spine + 0.4 * area_y } else { spine - 0.4 * area_y };
                    take([[x, spine], [x, end]], &mut budget);
                }
            }
        }
        let graph = graph_from_segments(&segments)?;
        let density = graph.density_km_per_km2(area_x, area_y);
        let name = format!("synthetic_{}", format!("{layout:?}").to_lowercase());
        Ok(RoadScene {
            name: name.clone(),
            description: format!("synthetic {layout:?} layout at {density:.1} km/km²"),
            source: "synthetic".into(),
            attribution: "synthetic, no map data".into(),
            window: None,
            command: format!("osm-scene synth --layout {} --density {density}", format!("{layout:?}").to_lowercase()),
            density_km_per_km2: density,
            area_x,
            area_y,
            graph: graph.largest_component(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::synthetic::{scene, Layout};
    use super::*;
    use rand::SeedableRng;

    fn on_graph(graph: &RoadGraph, p: [f64; 2]) -> bool {
        graph.edges().iter().any(|e| {
            e.points.windows(2).any(|s| {
                let (a, b) = (s[0], s[1]);
                let ab = [b[0] - a[0], b[1] - a[1]];
                let t =
                    (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1])).clamp(0.0, 1.0);
                distance(p, [a[0] + t * ab[0], a[1] + t * ab[1]]) < 1e-6
            })
        })
    }

    #[test]
    fn synthetic_layouts_hit_their_density_and_stay_connected() {
        for (layout, density) in [(Layout::Grid, 72.6), (Layout::Corridor, 15.5), (Layout::Sparse, 9.8)] {
            let s = scene(layout, density, 500.0, 500.0).unwrap();
            assert!((s.density_km_per_km2 - density).abs() < 1e-6, "{layout:?}: {}", s.density_km_per_km2);
            assert_eq!(s.graph.components().len(), 1);
            // The last street may be a spur off the network; what entities walk on is nearly all of it.
            assert!(s.graph.density_km_per_km2(500.0, 500.0) > 0.9 * density, "{layout:?}");
            let back = RoadScene::from_yaml_str(&s.to_yaml()).unwrap();
            assert_eq!(back, s);
        }
    }

    #[test]
    fn crossing_segments_meet_at_a_node() {
        let g = synthetic::graph_from_segments(&[[[0.0, 5.0], [10.0, 5.0]], [[5.0, 0.0], [5.0, 10.0]]]).unwrap();
        assert_eq!(g.edges().len(), 4);
        assert_eq!(g.nodes().len(), 5);
        let centre = g.nodes().iter().position(|p| distance(*p, [5.0, 5.0]) < 1e-9).unwrap();
        assert_eq!(g.incident(centre).len(), 4);
        assert!((g.total_length() - 20.0).abs() < 1e-12);
    }

    #[test]
    fn bad_graphs_and_scenes_are_named() {
        let err = RoadGraph::new(RoadGraphData {
            nodes: vec![[0.0, 0.0]],
            edges: vec![RoadEdge { from: 0, to: 3, points: vec![[0.0, 0.0], [1.0, 0.0]] }],
        });
        assert!(err.unwrap_err().to_string().contains("edge 0 joins node 0 and 3"));
        let err = RoadGraph::new(RoadGraphData { nodes: vec![], edges: vec![] });
        assert!(err.unwrap_err().to_string().contains("no edges"));
        let err = RoadGraph::new(RoadGraphData {
            nodes: vec![[0.0, 0.0], [1.0, 0.0]],
            edges: vec![RoadEdge { from: 0, to: 1, points: vec![[0.0, 0.0], [9.0, 0.0]] }],
        });
        assert!(err.unwrap_err().to_string().contains("does not run from node 0 to node 1"));
        let mut s = scene(Layout::Grid, 20.0, 500.0, 500.0).unwrap();
        s.area_x = 100.0;
        assert!(RoadScene::from_yaml_str(&s.to_yaml()).unwrap_err().to_string().contains("outside its 100 m"));
        assert!(RoadScene::from_yaml_str("name: x\n").unwrap_err().to_string().contains("missing field"));
    }

    #[test]
    fn walkers_stay_on_the_graph_within_speed_and_reach_every_edge() {
        for layout in [Layout::Grid, Layout::Corridor, Layout::Sparse] {
            let s = scene(layout, 12.0, 500.0, 500.0).unwrap();
            let g = &s.graph;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let mut seen = vec![false; g.edges().len()];
            let mut walkers: Vec<RoadPosition> = (0..6).map(|_| RoadPosition::uniform(g, &mut rng)).collect();
            // Faster than v_max so a test run covers the map; the speed bound is checked at that speed.
            let v_max = 25.0;
            for _ in 0..20_000 {
                for w in &mut walkers {
                    let before = w.point(g);
                    w.walk_entering(g, v_max, 8.0, &mut rng, &mut |e| seen[e] = true);
                    let after = w.point(g);
                    assert!(on_graph(g, after), "{layout:?}: {after:?} off the road");
                    assert!(distance(before, after) <= v_max + 1e-9);
                    assert!(w.speed >= 0.0 && w.speed <= v_max);
                    seen[w.edge] = true;
                }
            }
            let missed = seen.iter().filter(|s| !**s).count();
            assert_eq!(missed, 0, "{layout:?}: {missed} of {} edges never visited", seen.len());
        }
    }

    #[test]
    fn dead_ends_turn_walkers_around() {
        let g = synthetic::graph_from_segments(&[[[0.0, 0.0], [10.0, 0.0]]]).unwrap();
        let mut w = RoadPosition { edge: 0, offset: 9.0, forward: true, speed: 3.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        w.walk(&g, 3.0, 0.0, &mut rng);
        assert!(!w.forward);
        assert!((w.offset - 8.0).abs() < 1e-12);
    }
}
