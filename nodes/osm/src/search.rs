//! Finding the windows of an extract whose road density comes closest to a target.

use crate::read::OsmData;
use crate::window::{clip, Projection, Window};
use std::collections::HashMap;

/// A window and the road density measured in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowMatch {
    pub window: Window,
    pub density_km_per_km2: f64,
}

/// Scans window centres every `step_m` metres over the part of the extract a whole `size_m` window fits in
/// and returns, for each target density, the `top` windows closest to it (closest first; windows whose
/// centres are nearer than one window side to a better match are skipped, so the list is not one place).
pub fn search(data: &OsmData, size_m: f64, step_m: f64, targets: &[f64], top: usize) -> Vec<Vec<WindowMatch>> {
    let [min_lat, min_lon, max_lat, max_lon] = data.bounds;
    let projection = Projection { lat0: (min_lat + max_lat) / 2.0, lon0: (min_lon + max_lon) / 2.0 };
    let lo = projection.project([min_lat, min_lon]);
    let hi = projection.project([max_lat, max_lon]);
    // Segments binned by every window-sized cell their bounding box touches: a window meets at most 2×2
    // cells, so it only clips the segments binned there (each once).
    let cell = size_m;
    let segments: Vec<([f64; 2], [f64; 2])> =
        data.segments().map(|(a, b)| (projection.project(a), projection.project(b))).collect();
    let mut bins: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let cell_of = |v: f64| (v / cell).floor() as i64;
    for (i, (a, b)) in segments.iter().enumerate() {
        for cx in cell_of(a[0].min(b[0]))..=cell_of(a[0].max(b[0])) {
            for cy in cell_of(a[1].min(b[1]))..=cell_of(a[1].max(b[1])) {
                bins.entry((cx, cy)).or_default().push(i);
            }
        }
    }
    let area_km2 = size_m * size_m / 1e6;
    let mut nearby = Vec::new();
    let mut density_at = |centre: [f64; 2]| -> f64 {
        let origin = [centre[0] - size_m / 2.0, centre[1] - size_m / 2.0];
        nearby.clear();
        for cx in cell_of(origin[0])..=cell_of(origin[0]) + 1 {
            for cy in cell_of(origin[1])..=cell_of(origin[1]) + 1 {
                nearby.extend(bins.get(&(cx, cy)).into_iter().flatten().copied());
            }
        }
        nearby.sort_unstable();
        nearby.dedup();
        let length: f64 = nearby
            .iter()
            .filter_map(|&i| {
                let (a, b) = segments[i];
                let (t0, t1) =
                    clip([a[0] - origin[0], a[1] - origin[1]], [b[0] - origin[0], b[1] - origin[1]], size_m)?;
                Some((t1 - t0) * (b[0] - a[0]).hypot(b[1] - a[1]))
            })
            .sum();
        // + 0.0: an empty sum is −0.0.
        length / 1e3 / area_km2 + 0.0
    };
    let mut candidates = Vec::new();
    let mut y = lo[1] + size_m / 2.0;
    while y <= hi[1] - size_m / 2.0 {
        let mut x = lo[0] + size_m / 2.0;
        while x <= hi[0] - size_m / 2.0 {
            candidates.push(([x, y], density_at([x, y])));
            x += step_m;
        }
        y += step_m;
    }
    targets
        .iter()
        .map(|&target| {
            let mut ranked = candidates.clone();
            ranked.sort_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()));
            let mut chosen: Vec<([f64; 2], f64)> = Vec::new();
            for c in ranked {
                if chosen.len() == top {
                    break;
                }
                if chosen.iter().all(|d| (d.0[0] - c.0[0]).hypot(d.0[1] - c.0[1]) >= size_m) {
                    chosen.push(c);
                }
            }
            chosen
                .into_iter()
                .map(|(centre, density)| {
                    let [lat, lon] = projection.unproject(centre);
                    WindowMatch { window: Window { lat, lon, size_m }, density_km_per_km2: density }
                })
                .collect()
        })
        .collect()
}
