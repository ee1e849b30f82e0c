//! The networks on tiny inputs: shapes, the causal and padding masks, checkpoints that round-trip exactly,
//! and checkpoints that do not fit being refused with a clear message.

use aeris_learn::checkpoint::{self, Architecture, Normalization, Sidecar};
use aeris_learn::nets::{
    MlpActor, MlpConfig, TimestepInput, TransformerActor, TransformerConfig, TwinCritic, ValueNet,
};
use aeris_learn::{LearnError, LearnedPolicy};
use isac::Policy;
use tch::{nn, Device, Kind, Tensor};

fn tiny_transformer() -> TransformerConfig {
    TransformerConfig {
        observation_len: 35,
        action_size: 6,
        context: 5,
        d_model: 32,
        layers: 2,
        heads: 4,
        max_timestep: 200,
        dropout: 0.0,
        past_actions: true,
        timestep: TimestepInput::Learned,
        past_feedback: true,
    }
}

fn inputs(b: i64, k: i64) -> (Tensor, Tensor, Tensor, Tensor, Tensor) {
    tch::manual_seed(3);
    (
        Tensor::randn([b, k, 1], (Kind::Float, Device::Cpu)),
        Tensor::randn([b, k, 35], (Kind::Float, Device::Cpu)),
        Tensor::randn([b, k, 6], (Kind::Float, Device::Cpu)).tanh(),
        Tensor::arange(k, (Kind::Int64, Device::Cpu)).view([1, k]).repeat([b, 1]),
        Tensor::ones([b, k], (Kind::Bool, Device::Cpu)),
    )
}

fn temp(label: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("aeris-learn-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn shapes_of_every_network() {
    let vs = nn::VarStore::new(Device::Cpu);
    let actor = MlpActor::new(&vs.root(), MlpConfig { observation_len: 35, action_size: 6, hidden: vec![16, 16] });
    let a = actor.forward(&Tensor::randn([7, 35], (Kind::Float, Device::Cpu)));
    assert_eq!(a.size(), [7, 6]);
    assert!(a.abs().max().double_value(&[]) < 1.0);
    let critic = TwinCritic::new(&vs.root(), 159, 18, &[32, 32]);
    let (q1, q2) = critic.forward(
        &Tensor::randn([4, 159], (Kind::Float, Device::Cpu)),
        &Tensor::randn([4, 18], (Kind::Float, Device::Cpu)),
    );
    assert_eq!((q1.size(), q2.size()), (vec![4], vec![4]));
    let v = ValueNet::new(&vs.root(), 159, &[32]);
    assert_eq!(v.forward(&Tensor::randn([4, 159], (Kind::Float, Device::Cpu))).size(), [4]);
    let dt = TransformerActor::new(&vs.root(), tiny_transformer());
    let (r, o, act, t, valid) = inputs(3, 5);
    let out = dt.forward(&r, &o, &act, &t, &valid, false);
    assert_eq!(out.size(), [3, 5, 6]);
}

#[test]
fn a_later_token_never_changes_an_earlier_output() {
    let vs = nn::VarStore::new(Device::Cpu);
    let dt = TransformerActor::new(&vs.root(), tiny_transformer());
    let (r, o, act, t, valid) = inputs(2, 5);
    let base = dt.forward(&r, &o, &act, &t, &valid, false);
    for later in 1..5i64 {
        // Change everything of slot `later`: its return, observation and action tokens.
        let (r2, o2, a2) = (r.copy(), o.copy(), act.copy());
        let _ = r2.narrow(1, later, 1).fill_(9.0);
        let _ = o2.narrow(1, later, 1).fill_(-3.0);
        let _ = a2.narrow(1, later, 1).fill_(0.7);
        let out = dt.forward(&r2, &o2, &a2, &t, &valid, false);
        let before = (out.narrow(1, 0, later) - base.narrow(1, 0, later)).abs().max().double_value(&[]);
        assert!(before < 1e-6, "slot {later} changed earlier outputs by {before}");
        let at = (out.narrow(1, later, 1) - base.narrow(1, later, 1)).abs().max().double_value(&[]);
        assert!(at > 1e-4, "slot {later}'s own output must depend on its observation");
    }
    // The action token of a slot comes after its observation token: it does not change that slot's output.
    let a3 = act.copy();
    let _ = a3.narrow(1, 2, 1).fill_(-0.9);
    let out = dt.forward(&r, &o, &a3, &t, &valid, false);
    assert!((out.narrow(1, 0, 3) - base.narrow(1, 0, 3)).abs().max().double_value(&[]) < 1e-6);
}

#[test]
fn without_past_actions_the_actions_are_not_read_but_the_history_is() {
    let vs = nn::VarStore::new(Device::Cpu);
    let dt = TransformerActor::new(&vs.root(), TransformerConfig { past_actions: false, ..tiny_transformer() });
    let (r, o, act, t, valid) = inputs(2, 5);
    let base = dt.forward(&r, &o, &act, &t, &valid, false);
    assert_eq!(base.size(), [2, 5, 6]);
    let other = dt.forward(&r, &o, &act.neg(), &t, &valid, false);
    assert!((other - &base).abs().max().double_value(&[]) < 1e-6, "an action token was read");
    // An earlier observation still reaches the last slot's action.
    let o2 = o.copy();
    let _ = o2.narrow(1, 1, 1).fill_(-3.0);
    let out = dt.forward(&r, &o2, &act, &t, &valid, false);
    assert!((out.narrow(1, 4, 1) - base.narrow(1, 4, 1)).abs().max().double_value(&[]) > 1e-4);
    // A checkpoint written before the option existed had action tokens.
    let json = serde_json::to_value(tiny_transformer()).unwrap();
    let mut old = json.as_object().unwrap().clone();
    old.remove("past_actions");
    let read: TransformerConfig = serde_json::from_value(serde_json::Value::Object(old)).unwrap();
    assert!(read.past_actions);
}

#[test]
fn padding_is_never_attended() {
    let vs = nn::VarStore::new(Device::Cpu);
    let dt = TransformerActor::new(&vs.root(), tiny_transformer());
    let (r, o, act, t, _) = inputs(1, 5);
    // The first two slots are left padding.
    let valid = Tensor::from_slice(&[false, false, true, true, true]).view([1, 5]);
    let base = dt.forward(&r, &o, &act, &t, &valid, false);
    let o2 = o.copy();
    let _ = o2.narrow(1, 0, 2).fill_(42.0);
    let out = dt.forward(&r, &o2, &act, &t, &valid, false);
    let diff = (out.narrow(1, 2, 3) - base.narrow(1, 2, 3)).abs().max().double_value(&[]);
    assert!(diff < 1e-6, "padding leaked into real outputs by {diff}");
    assert!(!bool::try_from(out.isnan().any()).unwrap(), "padded rows stay finite");
}

fn save_mlp(dir: &std::path::Path, hidden: Vec<usize>) -> std::path::PathBuf {
    let vs = nn::VarStore::new(Device::Cpu);
    let config = MlpConfig { observation_len: 35, action_size: 6, hidden };
    let _actor = MlpActor::new(&vs.root(), config.clone());
    let sidecar = Sidecar::new(
        Architecture::MlpActor(config),
        Normalization { mean: vec![0.1; 35], std: vec![2.0; 35] },
        "test",
        serde_json::json!({}),
    );
    checkpoint::save(&vs, &sidecar, &dir.join("actor")).unwrap()
}

#[test]
fn save_then_load_gives_identical_actions() {
    let dir = temp("roundtrip");
    let path = save_mlp(&dir, vec![16, 16]);
    let obs: Vec<f32> = (0..35).map(|i| (i as f32 * 0.37).sin()).collect();
    let mut a = LearnedPolicy::load(&path, 35).unwrap();
    let mut b = LearnedPolicy::load(&path, 35).unwrap();
    assert_eq!(a.act(&obs).unwrap(), b.act(&obs).unwrap());

    // The Transformer too, through its history.
    let vs = nn::VarStore::new(Device::Cpu);
    let _dt = TransformerActor::new(&vs.root(), tiny_transformer());
    let sidecar = Sidecar::new(
        Architecture::TransformerActor { config: tiny_transformer(), return_scale: 100.0, target_return: 500.0 },
        Normalization::identity(35),
        "test",
        serde_json::json!({}),
    );
    let path = checkpoint::save(&vs, &sidecar, &dir.join("dt.safetensors")).unwrap();
    let mut a = LearnedPolicy::load(&path, 35).unwrap();
    let mut b = LearnedPolicy::load(&path, 35).unwrap();
    for step in 0..8 {
        let o: Vec<f32> = obs.iter().map(|x| x + step as f32 * 0.01).collect();
        assert_eq!(a.act(&o).unwrap(), b.act(&o).unwrap(), "step {step}");
    }
    a.reset();
    let mut fresh = LearnedPolicy::load(&path, 35).unwrap();
    assert_eq!(a.act(&obs).unwrap(), fresh.act(&obs).unwrap(), "reset forgets the history");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn checkpoints_that_do_not_fit_are_refused_clearly() {
    let dir = temp("mismatch");
    let path = save_mlp(&dir, vec![16, 16]);
    let err = LearnedPolicy::load(&path, 41).err().unwrap();
    assert!(matches!(err, LearnError::Mismatch { .. }) && err.to_string().contains("35 observation features"), "{err}");
    // A sidecar that lies about the architecture: the weights do not fit.
    let meta = dir.join("actor.json");
    let text = std::fs::read_to_string(&meta).unwrap().replace("16", "24");
    std::fs::write(&meta, text).unwrap();
    let err = LearnedPolicy::load(&path, 35).err().unwrap().to_string();
    assert!(
        err.contains("do not fit") && err.contains("in the weights") && err.contains("[16") && err.contains("[24"),
        "{err}"
    );
    assert!(!err.contains('\n'), "one line, no libtorch backtrace: {err}");
    // Another layout version.
    let text = std::fs::read_to_string(&meta).unwrap().replace("\"layout_version\": 1", "\"layout_version\": 7");
    std::fs::write(&meta, text).unwrap();
    assert!(LearnedPolicy::load(&path, 35).err().unwrap().to_string().contains("layout 7"));
    // No sidecar at all.
    std::fs::remove_file(&meta).unwrap();
    assert!(LearnedPolicy::load(&path, 35).err().unwrap().to_string().contains("no sidecar"));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_residual_actor_starts_at_its_base_and_moves_off_it_where_the_network_says() {
    let dir = temp("residual");
    let world = isac::WorldConfig::default();
    let heuristic = isac::HeuristicPolicy::new(&world);
    let n = heuristic.observation_len();
    let config = MlpConfig { observation_len: n, action_size: 6, hidden: vec![32, 32] };
    let sidecar = |label| {
        Sidecar::new(Architecture::MlpActor(config.clone()), Normalization::identity(n), label, serde_json::json!({}))
    };
    let mut world_model = isac::World::new(world.clone()).unwrap();
    world_model.reset(3);
    let observations: Vec<Vec<f32>> = (0..world.num_uavs).map(|u| world_model.observation(u)).collect();

    // Full-size weights: tanh(atanh(h) + net), where a plain actor on the same weights gives tanh(net).
    let vs = nn::VarStore::new(Device::Cpu);
    let mut actor = MlpActor::new(&vs.root(), config.clone());
    let plain = checkpoint::save(&vs, &sidecar("plain"), &dir.join("plain")).unwrap();
    let residual = checkpoint::save(&vs, &sidecar("res").residual_on(heuristic.clone()), &dir.join("res")).unwrap();
    // Shrunk to start near zero: the same network's output at 1%, on top of the heuristic.
    actor.start_near_zero();
    let near = checkpoint::save(&vs, &sidecar("near").residual_on(heuristic.clone()), &dir.join("near")).unwrap();
    let load = |path| LearnedPolicy::load(path, n).unwrap();
    let (mut plain, mut residual, mut near) = (load(&plain), load(&residual), load(&near));
    let pre_image = |v: f32| v.clamp(-1.0 + 1e-6, 1.0 - 1e-6).atanh();
    let (mut moved, mut moved_near, mut checked) = (0.0f32, 0.0f32, 0);
    for obs in &observations {
        let h = heuristic.action(obs).unwrap();
        let (p, r, s) = (plain.act(obs).unwrap(), residual.act(obs).unwrap(), near.act(obs).unwrap());
        for j in 0..6 {
            moved = moved.max((r[j] - h[j]).abs());
            moved_near = moved_near.max((s[j] - h[j]).abs());
            // The weights are unseeded (tests share libtorch's generator), so a plain output can round
            // to ±1 in f32: its pre-image, which the shrunk actor scales, is lost; such a dimension
            // proves nothing either way.
            if p[j].abs() > 1.0 - 1e-4 {
                continue;
            }
            checked += 1;
            let expected = (p[j].atanh() + pre_image(h[j])).tanh();
            assert!((r[j] - expected).abs() < 1e-4, "dimension {j}: {} against {expected}", r[j]);
            // atanh of a plain output near ±1 has f32 rounding of about 1e-2 (times 0.01 here).
            let expected_near = (0.01 * p[j].atanh() + pre_image(h[j])).tanh();
            assert!((s[j] - expected_near).abs() < 1e-3, "shrunk, dimension {j}: {} against {expected_near}", s[j]);
        }
    }
    assert!(checked >= observations.len() * 3, "only {checked} unsaturated dimensions to check");
    assert!(
        moved > 0.05 && moved_near < moved / 5.0,
        "full-size moves the action off the base ({moved}), shrunk far less ({moved_near})"
    );

    // A base for another observation layout is refused by name.
    let other = isac::HeuristicPolicy::new(&isac::WorldConfig { num_users: Some(12), ..world.clone() });
    assert_ne!(other.observation_len(), n, "the test needs another layout");
    let wrong = checkpoint::save(&vs, &sidecar("wrong").residual_on(other), &dir.join("wrong")).unwrap();
    let err = LearnedPolicy::load(&wrong, n).err().unwrap();
    assert!(err.to_string().contains("residual base reads"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}
