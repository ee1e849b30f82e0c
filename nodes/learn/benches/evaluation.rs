//! Evaluation throughput: episodes per second of `trainer evaluate` for each actor kind, one row at a time
//! (a policy instance per UAV stepping one episode after another, batch 1) against batched (every episode
//! in lockstep, the actor once per slot on all episode × UAV rows). Random weights: the cost does not
//! depend on them. M = 3, horizon 200.
//!
//! Run: `cargo bench -p aeris-learn --bench evaluation` (`-- --quick`: fewer episodes, no paper size).

use aeris_learn::checkpoint::{self, Architecture, Normalization, Sidecar};
use aeris_learn::nets::{MlpActor, MlpConfig, TimestepInput, TransformerActor, TransformerConfig};
use isac::{World, WorldConfig};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{nn, Device};

fn transformer(dir: &Path, name: &str, config: TransformerConfig) -> PathBuf {
    let vs = nn::VarStore::new(Device::Cpu);
    let _net = TransformerActor::new(&vs.root(), config.clone());
    let n = config.observation_len;
    let arch = Architecture::TransformerActor { config, return_scale: 500.0, target_return: 400.0 };
    let sidecar = Sidecar::new(arch, Normalization::identity(n), "bench", serde_json::Value::Null);
    checkpoint::save(&vs, &sidecar, &dir.join(name)).unwrap()
}

fn mlp(dir: &Path, n: usize) -> PathBuf {
    let vs = nn::VarStore::new(Device::Cpu);
    let config = MlpConfig { observation_len: n, action_size: 6, hidden: vec![256, 256] };
    let _net = MlpActor::new(&vs.root(), config.clone());
    let sidecar =
        Sidecar::new(Architecture::MlpActor(config), Normalization::identity(n), "bench", serde_json::Value::Null);
    checkpoint::save(&vs, &sidecar, &dir.join("mlp")).unwrap()
}

fn one_at_a_time(cfg: &WorldConfig, spec: &str, episodes: u64) -> f64 {
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<_> = (0..cfg.num_uavs).map(|_| aeris_learn::policy_from_spec(spec, cfg).unwrap()).collect();
    let start = Instant::now();
    isac::rollouts(&mut world, &mut policies, 5, 0..episodes).unwrap();
    episodes as f64 / start.elapsed().as_secs_f64()
}

fn batched(cfg: &WorldConfig, spec: &str, episodes: u64) -> f64 {
    let start = Instant::now();
    aeris_learn::evaluation::evaluate(cfg, spec, episodes, 5, None).unwrap();
    episodes as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    aeris_learn::set_threads(2);
    let dir = std::env::temp_dir().join(format!("aeris-bench-eval-{}", std::process::id()));
    let cfg = WorldConfig { num_uavs: 3, ..Default::default() };
    let n = cfg.observation_layout().len();
    let base = TransformerConfig {
        observation_len: n,
        action_size: 6,
        context: 20,
        d_model: 128,
        layers: 3,
        heads: 4,
        max_timestep: cfg.horizon,
        dropout: 0.1,
        past_actions: true,
        timestep: TimestepInput::Learned,
        past_feedback: true,
    };
    let mut kinds: Vec<(&str, String, u64)> = vec![
        ("heuristic", "heuristic".into(), 10),
        ("MLP 256-256", mlp(&dir, n).display().to_string(), 10),
        ("Transformer d 128 × 3, K 20, (R, o, a)", transformer(&dir, "cpu", base.clone()).display().to_string(), 2),
        (
            "Transformer d 128 × 3, K 20, (R, o)",
            transformer(&dir, "cpu_noact", TransformerConfig { past_actions: false, ..base.clone() })
                .display()
                .to_string(),
            2,
        ),
        (
            "Transformer cpu preset, K 1, (R, o)",
            transformer(&dir, "cpu_k1", TransformerConfig { context: 1, past_actions: false, ..base.clone() })
                .display()
                .to_string(),
            4,
        ),
    ];
    if !quick {
        let paper = TransformerConfig { context: 50, d_model: 256, layers: 6, heads: 8, ..base };
        kinds.push(("Transformer paper, K 50, (R, o, a)", transformer(&dir, "paper", paper).display().to_string(), 1));
    }
    let episodes = if quick { 10 } else { 50 };
    println!("M = 3, horizon {}, {episodes} episodes batched ({} rows), 2 threads", cfg.horizon, episodes * 3);
    println!("{:<36} {:>16} {:>16} {:>9}", "actor", "batch 1 ep/s", "batched ep/s", "speed-up");
    for (name, spec, alone_episodes) in &kinds {
        let alone = one_at_a_time(&cfg, spec, *alone_episodes);
        let together = batched(&cfg, spec, episodes as u64);
        println!("{name:<36} {alone:>16.2} {together:>16.2} {:>8.1}×", together / alone);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
