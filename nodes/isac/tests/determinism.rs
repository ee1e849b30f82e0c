//! Same seed, same bits: single episodes, rollouts and the batched path.

use isac::{episode_seed, rollout, BatchedWorld, HeuristicPolicy, Policy, World, WorldConfig};

fn sweep_actions(slot: usize, m: usize) -> Vec<[f32; 6]> {
    (0..m)
        .map(|u| {
            let t = (slot * 7 + u * 3) as f32 * 0.13;
            [t.sin(), t.cos(), (t * 0.5).sin(), (t * 1.7).cos(), -(t * 0.3).sin(), (t * 2.3).sin()]
        })
        .collect()
}

fn trace(cfg: &WorldConfig, seed: u64) -> Vec<u64> {
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(seed);
    let mut bits = Vec::new();
    let mut slot = 0;
    while !w.is_done() {
        let out = w.step(&sweep_actions(slot, cfg.num_uavs)).unwrap();
        bits.push(out.reward.to_bits());
        bits.extend(w.global_state().iter().map(|v| v.to_bits() as u64));
        slot += 1;
    }
    bits
}

#[test]
fn same_seed_gives_the_same_bits() {
    let cfg = WorldConfig { num_uavs: 3, horizon: 50, ..Default::default() };
    assert_eq!(trace(&cfg, 42), trace(&cfg, 42));
    assert_ne!(trace(&cfg, 42), trace(&cfg, 43));
    let rician = WorldConfig { rician_k_db: Some(6.0), ..cfg };
    assert_eq!(trace(&rician, 5), trace(&rician, 5));
}

#[test]
fn rollouts_repeat_exactly() {
    let cfg = WorldConfig { horizon: 80, ..Default::default() };
    let run = || {
        let mut w = World::new(cfg.clone()).unwrap();
        let mut policies: Vec<Box<dyn Policy>> =
            (0..3).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
        (0..3).map(|e| rollout(&mut w, &mut policies, e, episode_seed(9, e)).unwrap()).collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn batched_stepping_equals_single_episodes() {
    let cfg = WorldConfig { num_uavs: 4, horizon: 30, ..Default::default() };
    let seeds: Vec<u64> = (0..5).map(|e| episode_seed(1, e)).collect();
    let mut batch = BatchedWorld::new(cfg.clone(), seeds.len()).unwrap();
    batch.reset(&seeds);
    let mut singles: Vec<World> = seeds
        .iter()
        .map(|&s| {
            let mut w = World::new(cfg.clone()).unwrap();
            w.reset(s);
            w
        })
        .collect();
    let n = singles[0].observation_len();
    let mut batch_obs = vec![0.0f32; seeds.len() * 4 * n];
    for slot in 0..30 {
        let joint: Vec<[f32; 6]> = (0..seeds.len()).flat_map(|e| sweep_actions(slot + e, 4)).collect();
        let outcomes = batch.step(&joint).unwrap().to_vec();
        batch.observations_into(&mut batch_obs);
        for (e, w) in singles.iter_mut().enumerate() {
            let single = w.step(&joint[e * 4..(e + 1) * 4]).unwrap();
            assert_eq!(single, outcomes[e], "episode {e} slot {slot}");
            for uav in 0..4 {
                let start = (e * 4 + uav) * n;
                assert_eq!(w.observation(uav), &batch_obs[start..start + n]);
            }
        }
    }
}

#[test]
fn episode_seeds_differ_across_runs_and_episodes() {
    let mut seen = std::collections::HashSet::new();
    for run in 0..20 {
        for e in 0..200 {
            assert!(seen.insert(episode_seed(run, e)));
        }
    }
}
