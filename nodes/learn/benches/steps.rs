//! Training-step time of each network at the smoke / cpu / paper sizes (batch 64 for the Transformer,
//! 256 for the MLPs, threads as set) and inference latency at batch 1 with 1 thread.
//!
//! Run: `cargo bench -p aeris-learn --bench steps` (`-- --quick` for fewer repeats, `-- --threads N`).
//! `launch_scripts/bench_pytorch.sh` times the same Transformer step in PyTorch eager for the ratio.

use aeris_learn::nets::{MlpActor, MlpConfig, TimestepInput, TransformerActor, TransformerConfig, TwinCritic};
use std::time::Instant;
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    f(); // warm-up
    median(
        (0..repeats)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

pub fn transformer_sizes() -> [(&'static str, TransformerConfig); 3] {
    let base = TransformerConfig {
        observation_len: 35,
        action_size: 6,
        context: 10,
        d_model: 64,
        layers: 2,
        heads: 4,
        max_timestep: 200,
        dropout: 0.1,
        past_actions: true,
        timestep: TimestepInput::Learned,
        past_feedback: true,
    };
    [
        ("smoke", base.clone()),
        ("cpu", TransformerConfig { context: 20, d_model: 128, layers: 3, heads: 1, ..base.clone() }),
        ("paper", TransformerConfig { context: 50, d_model: 256, layers: 6, heads: 8, ..base }),
    ]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let threads: i32 =
        args.iter().position(|a| a == "--threads").and_then(|i| args.get(i + 1)?.parse().ok()).unwrap_or(2);
    let repeats = if quick { 3 } else { 7 };
    tch::manual_seed(0);
    println!("{:<34} {:>14} {:>16}", "network (size)", "train step ms", "inference ms b1");
    for (name, cfg) in transformer_sizes() {
        tch::set_num_threads(threads);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = TransformerActor::new(&vs.root(), cfg.clone());
        let mut opt = nn::AdamW::default().build(&vs, 1e-4).unwrap();
        let (b, k) = (64i64, cfg.context as i64);
        let rtg = Tensor::randn([b, k, 1], (Kind::Float, Device::Cpu));
        let obs = Tensor::randn([b, k, 35], (Kind::Float, Device::Cpu));
        let act = Tensor::randn([b, k, 6], (Kind::Float, Device::Cpu)).tanh();
        let ts = Tensor::arange(k, (Kind::Int64, Device::Cpu)).view([1, k]).repeat([b, 1]);
        let valid = Tensor::ones([b, k], (Kind::Bool, Device::Cpu));
        let step = time(repeats, || {
            let pred = net.forward(&rtg, &obs, &act, &ts, &valid, true);
            let loss = (pred - &act).square().mean(Kind::Float);
            opt.backward_step_clip_norm(&loss, 0.25);
        });
        tch::set_num_threads(1);
        let one = |t: &Tensor| t.narrow(0, 0, 1);
        let infer = time(repeats * 3, || {
            tch::no_grad(|| {
                let _ = net.forward(&one(&rtg), &one(&obs), &one(&act), &one(&ts), &one(&valid), false);
            });
        });
        println!(
            "{:<34} {:>14.2} {:>16.3}",
            format!("transformer {name} (d{} L{} H{} K{})", cfg.d_model, cfg.layers, cfg.heads, cfg.context),
            step * 1e3,
            infer * 1e3
        );
    }
    for (name, hidden) in [("mlp actor 256-256", vec![256usize, 256]), ("mlp actor 512-512", vec![512, 512])] {
        tch::set_num_threads(threads);
        let vs = nn::VarStore::new(Device::Cpu);
        let actor =
            MlpActor::new(&vs.root(), MlpConfig { observation_len: 35, action_size: 6, hidden: hidden.clone() });
        let mut opt = nn::Adam::default().build(&vs, 3e-4).unwrap();
        let obs = Tensor::randn([256, 35], (Kind::Float, Device::Cpu));
        let target = Tensor::randn([256, 6], (Kind::Float, Device::Cpu)).tanh();
        let step = time(repeats * 3, || opt.backward_step(&(actor.forward(&obs) - &target).square().mean(Kind::Float)));
        tch::set_num_threads(1);
        let o1 = obs.narrow(0, 0, 1);
        let infer = time(repeats * 10, || {
            tch::no_grad(|| {
                let _ = actor.forward(&o1);
            });
        });
        println!("{:<34} {:>14.2} {:>16.3}", name, step * 1e3, infer * 1e3);
    }
    for hidden in [256usize, 512] {
        tch::set_num_threads(threads);
        let vs = nn::VarStore::new(Device::Cpu);
        let critic = TwinCritic::new(&vs.root(), 159, 18, &[hidden, hidden]);
        let mut opt = nn::Adam::default().build(&vs, 3e-4).unwrap();
        let s = Tensor::randn([256, 159], (Kind::Float, Device::Cpu));
        let a = Tensor::randn([256, 18], (Kind::Float, Device::Cpu));
        let y = Tensor::randn([256], (Kind::Float, Device::Cpu));
        let step = time(repeats * 3, || {
            let (q1, q2) = critic.forward(&s, &a);
            opt.backward_step(&((q1 - &y).square().mean(Kind::Float) + (q2 - &y).square().mean(Kind::Float)));
        });
        println!("{:<34} {:>14.2} {:>16}", format!("twin critic {hidden}-{hidden} (M=3)"), step * 1e3, "-");
    }
}
