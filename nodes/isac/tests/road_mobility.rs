//! Road-constrained ground mobility on the shipped OpenStreetMap scenes (launch_scripts/scenes/).

use isac::roads::{RoadGraph, RoadPosition, RoadScene};
use isac::{HeuristicPolicy, Mobility, Policy, World, WorldConfig};
use rand::SeedableRng;
use std::path::PathBuf;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_scripts/scenes")).join(name)
}

const SCENES: [&str; 3] = ["helsinki_grid.yaml", "kotka_corridor.yaml", "kotka_sparse.yaml"];

/// Distance from `p` to the nearest road polyline.
fn off_road(graph: &RoadGraph, p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for e in graph.edges() {
        for s in e.points.windows(2) {
            let (a, b) = (s[0], s[1]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let t = (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1])).clamp(0.0, 1.0);
            best = best.min((p[0] - a[0] - t * ab[0]).hypot(p[1] - a[1] - t * ab[1]));
        }
    }
    best
}

fn road_world(scene: &str, uavs: usize) -> World {
    World::new(WorldConfig {
        num_uavs: uavs,
        mobility: Mobility::Road,
        road_scene: Some(scene_path(scene)),
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn users_and_targets_stay_on_the_roads_within_speed() {
    for scene in SCENES {
        let mut world = road_world(scene, 3);
        let graph = world.roads().unwrap().clone();
        let v_max = world.config().ground_max_speed;
        let mut policies: Vec<Box<dyn Policy>> = (0..3)
            .map(|u| {
                let _ = u;
                Box::new(HeuristicPolicy::new(world.config())) as Box<dyn Policy>
            })
            .collect();
        let mut obs = vec![0.0; world.observation_len()];
        let (mut worst_off, mut fastest) = (0.0f64, 0.0f64);
        for episode in 0..2 {
            world.reset(1000 + episode);
            let mut before: Vec<[f64; 2]> = world.user_positions().chain(world.target_positions()).collect();
            while !world.is_done() {
                let actions: Vec<_> = (0..3)
                    .map(|u| {
                        world.observe_into(u, &mut obs);
                        policies[u].act(&obs).unwrap()
                    })
                    .collect();
                world.step(&actions).unwrap();
                let now: Vec<[f64; 2]> = world.user_positions().chain(world.target_positions()).collect();
                for (a, b) in before.iter().zip(&now) {
                    worst_off = worst_off.max(off_road(&graph, *b));
                    fastest = fastest.max((a[0] - b[0]).hypot(a[1] - b[1]));
                }
                before = now;
            }
        }
        println!("{scene}: farthest from a road {worst_off:.2e} m, fastest {fastest:.4} m/slot (v_max {v_max})");
        assert!(worst_off < 1e-6, "{scene}: an entity left the road by {worst_off} m");
        assert!(fastest <= v_max + 1e-9, "{scene}: {fastest} m in one slot");
    }
}

#[test]
fn a_long_walk_reaches_every_edge_of_every_scene() {
    for scene in SCENES {
        let graph = RoadScene::from_yaml_file(&scene_path(scene)).unwrap().graph;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut seen = vec![false; graph.edges().len()];
        let mut walkers: Vec<RoadPosition> = (0..8).map(|_| RoadPosition::uniform(&graph, &mut rng)).collect();
        // The world's defaults: v_max 0.5 m/slot, σ_v 0.2.
        let cfg = WorldConfig::default();
        let (v_max, mut slots) = (cfg.ground_max_speed, 0);
        while seen.iter().any(|s| !s) && slots < 2_000_000 {
            for w in &mut walkers {
                seen[w.edge] = true;
                w.walk_entering(&graph, v_max, cfg.ground_speed_sigma, &mut rng, &mut |e| seen[e] = true);
                assert!(w.speed <= v_max);
            }
            slots += 1;
        }
        let missed = seen.iter().filter(|s| !**s).count();
        println!("{scene}: all {} edges visited after {slots} slots of 8 walkers", graph.edges().len());
        assert_eq!(missed, 0, "{scene}: {missed} edges never reached");
    }
}

#[test]
fn road_worlds_are_deterministic_and_bad_scenes_are_named() {
    let mut a = road_world("kotka_sparse.yaml", 3);
    let mut b = road_world("kotka_sparse.yaml", 3);
    a.reset(5);
    b.reset(5);
    let hover = vec![[0.0f32; 6]; 3];
    for _ in 0..50 {
        assert_eq!(a.step(&hover).unwrap().reward.to_bits(), b.step(&hover).unwrap().reward.to_bits());
    }
    assert_eq!(a.user_positions().collect::<Vec<_>>(), b.user_positions().collect::<Vec<_>>());

    let missing =
        WorldConfig { mobility: Mobility::Road, road_scene: Some("no/such/scene.yaml".into()), ..Default::default() };
    let err = World::new(missing).unwrap_err().to_string();
    assert!(err.contains("no/such/scene.yaml"), "{err}");
    let small = WorldConfig {
        mobility: Mobility::Road,
        road_scene: Some(scene_path("kotka_sparse.yaml")),
        area_x: 300.0,
        ..Default::default()
    };
    let err = World::new(small).unwrap_err().to_string();
    assert!(err.contains("covers 500 m × 500 m but the world's area is 300 m × 500 m"), "{err}");
}
