//! Every offline algorithm on a small real log (the committed 3-UAV sample bag): its regression losses fall,
//! it writes a checkpoint the actor node's loader accepts, and a resumed run finishes where a whole run
//! does. And a planted one-step log where the best action is known: STAR-CRDT moves toward it, BC stays at
//! the behavior mean.

use aeris_bag::dataset::{load_dataset, Dataset, Episode};
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::{self, OfflineConfig, OfflineData, ALGORITHMS};
use std::collections::BTreeMap;
use std::path::PathBuf;
use tch::{Device, Kind, Tensor};

fn sample_bag() -> Dataset {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/sample_heuristic_m3");
    load_dataset(&Bag::open(&path).unwrap(), ReadMode::Strict, false).unwrap()
}

/// `dataset` as training data with its beam labels attached (STAR-CRDT's teacher and bc_labels read them).
fn labelled_data(dataset: &Dataset, validation_fraction: f64, seed: u64) -> OfflineData {
    let mut data = OfflineData::new(dataset, validation_fraction, seed).unwrap();
    aeris_learn::labels::attach_computed(&mut data, 2).unwrap();
    data
}

/// libtorch's thread count is the process's (MKL's is global), and a test that compares two runs bit for
/// bit needs both at the count it set: the tests that set one run one at a time.
fn threads(n: usize) -> std::sync::MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    aeris_learn::set_threads(n);
    guard
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aeris-offline-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The smoke preset at γ 0.9: the critics bootstrap every transition, and with γ 0.99 their values would
/// still be growing toward r/(1 − γ) after a few hundred steps, so a TD loss could not be seen to fall.
fn config(steps: usize) -> OfflineConfig {
    OfflineConfig {
        gradient_steps: steps,
        gamma: 0.9,
        validate_every: 50,
        checkpoint_every: 100,
        ..OfflineConfig::preset("smoke").unwrap()
    }
}

#[test]
fn every_algorithm_lowers_its_losses_and_writes_a_checkpoint_the_actor_loads() {
    let _threads = threads(2);
    let dataset = sample_bag();
    let data = labelled_data(&dataset, 0.3, 1);
    assert_eq!((data.train_episodes, data.validation_episodes), (2, 1));
    let cfg = config(300);
    let world = isac::WorldConfig { horizon: 20, ..Default::default() };
    let mut failures = Vec::new();
    for name in ALGORITHMS {
        let out = temp_dir(name);
        let mut history: Vec<BTreeMap<&'static str, f64>> = Vec::new();
        let outcome = offline::train(&data, name, &cfg, &out, Device::Cpu, &mut |p| {
            history.push(p.losses.iter().cloned().collect())
        })
        .unwrap();
        assert_eq!(outcome.steps_run, 300);
        let falling = offline::build(name, &cfg, &data, Device::Cpu).unwrap().falling_losses();
        for loss in falling {
            let series: Vec<f64> = history.iter().filter_map(|h| h.get(loss).copied()).collect();
            let w = series.len() / 5;
            let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
            let (first, last) = (mean(&series[..w]), mean(&series[series.len() - w..]));
            println!("{name:>10} {loss:<20} first fifth {first:>10.4}  last fifth {last:>10.4}");
            if last >= first {
                failures.push(format!("{name}: {loss} did not fall ({first} → {last})"));
            }
        }
        // The checkpoint loads through the same function the actor node uses, and flies.
        for ckpt in [&outcome.best, &outcome.last] {
            let mut policies: Vec<Box<dyn isac::Policy>> =
                (0..3).map(|_| aeris_learn::policy_from_spec(ckpt.to_str().unwrap(), &world).unwrap()).collect();
            let mut w = isac::World::new(world.clone()).unwrap();
            let reports = isac::rollouts(&mut w, &mut policies, 5, 0..1).unwrap();
            assert!(reports[0].episode_return.is_finite(), "{name}: {}", ckpt.display());
        }
        assert_eq!(aeris_learn::checkpoint::read_sidecar(&outcome.best).unwrap().algorithm, name);
        assert!(
            outcome.curve.len() == 6 && outcome.curve.iter().all(|p| p.validation_score.is_finite()),
            "{name}: {:?}",
            outcome.curve
        );
        let _ = std::fs::remove_dir_all(&out);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_same_data_seed_and_threads_give_byte_identical_checkpoints_for_every_algorithm() {
    let _threads = threads(1);
    let data = labelled_data(&sample_bag(), 0.3, 1);
    let cfg = config(100);
    let mut differ = Vec::new();
    for name in ALGORITHMS {
        let runs: Vec<_> = (0..2)
            .map(|i| {
                let out = temp_dir(&format!("{name}-twice{i}"));
                let outcome = offline::train(&data, name, &cfg, &out, Device::Cpu, &mut |_| {}).unwrap();
                let bytes = [&outcome.best, &outcome.last].map(|c| std::fs::read(c).unwrap());
                let _ = std::fs::remove_dir_all(&out);
                bytes
            })
            .collect();
        if runs[0] != runs[1] {
            differ.push(name);
        }
    }
    assert!(differ.is_empty(), "checkpoints differ between two identical runs of {differ:?}");
    // Another seed gives other checkpoints, or the comparison above proves nothing.
    let other = |seed| {
        let out = temp_dir(&format!("seed{seed}"));
        let cfg = OfflineConfig { seed, ..cfg.clone() };
        let last = offline::train(&data, "star_crdt", &cfg, &out, Device::Cpu, &mut |_| {}).unwrap().last;
        let bytes = std::fs::read(last).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        bytes
    };
    assert_ne!(other(cfg.seed), other(cfg.seed + 1));
}

#[test]
fn an_interrupted_run_resumes_from_its_last_state_and_a_finished_one_is_not_redone() {
    let _threads = threads(1);
    let data = labelled_data(&sample_bag(), 0.3, 1);
    let out = temp_dir("resume");
    // "Interrupt" after 100 steps: a run whose budget ends there leaves the state of step 100.
    let short = OfflineConfig { gradient_steps: 100, ..config(100) };
    offline::train(&data, "star_crdt", &short, &out, Device::Cpu, &mut |_| {}).unwrap();
    // A different config in the same folder is refused, naming the folder.
    let err =
        offline::train(&data, "star_crdt", &config(200), &out, Device::Cpu, &mut |_| {}).err().expect("config changed");
    assert!(err.to_string().contains(&out.display().to_string()), "{err}");
    let _ = std::fs::remove_dir_all(&out);

    // Now a real interruption: stop the 200-step run at step 130 (state saved at 100) and resume it.
    let cfg = config(200);
    let mut seen = 0;
    struct Stop;
    let interrupted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        offline::train(&data, "star_crdt", &cfg, &out, Device::Cpu, &mut |p| {
            seen = p.step;
            if p.step == 130 {
                std::panic::panic_any(Stop);
            }
        })
    }));
    assert!(interrupted.is_err() && seen == 130);
    let resumed = offline::train(&data, "star_crdt", &cfg, &out, Device::Cpu, &mut |_| {}).unwrap();
    assert_eq!((resumed.resumed_from, resumed.steps_run), (Some(100), 100));
    assert_eq!(resumed.curve.iter().map(|p| p.step).collect::<Vec<_>>(), [50, 100, 150, 200]);
    let again = offline::train(&data, "star_crdt", &cfg, &out, Device::Cpu, &mut |_| {}).unwrap();
    assert_eq!(again.steps_run, 0, "a finished run is returned, not redone");
    assert_eq!(again.curve, resumed.curve);
    let _ = std::fs::remove_dir_all(&out);
}

/// Episodes of `SLOTS` independent slots, each with a random 4-feature observation, behavior actions
/// N(0, 0.3²) per dimension and reward −‖a − a_opt‖²: the best action is known, lies inside the log's
/// support, and does not depend on the state, so its Q is the slot's reward plus the same γ·V(s') for any
/// action (the critics bootstrap every transition but an episode's last).
fn planted_log(a_opt: [f32; 6], episodes: u32, seed: u64) -> Dataset {
    const SLOTS: usize = 4;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let behavior = Normal::new(0.0f32, 0.3).unwrap();
    let feature = Normal::new(0.0f32, 1.0).unwrap();
    let mut d = Dataset { num_uavs: 1, observation_len: 4, state_len: 4, ..Default::default() };
    for e in 0..episodes {
        let mut episode = Episode { episode: e, num_uavs: 1, complete: true, ..Default::default() };
        episode.observations = vec![Vec::new()];
        for _ in 0..SLOTS {
            let obs: Vec<f32> = (0..4).map(|_| feature.sample(&mut rng)).collect();
            let action: Vec<f32> = (0..6).map(|_| behavior.sample(&mut rng).clamp(-1.0, 1.0)).collect();
            let reward = -action.iter().zip(&a_opt).map(|(a, o)| ((a - o) as f64).powi(2)).sum::<f64>();
            episode.global_states.push(obs.clone());
            episode.joint_actions.push(action);
            episode.rewards.push(reward);
            episode.local_rewards.push(vec![reward]);
            episode.observations[0].push(obs);
            episode.action_status.push(vec![0]);
        }
        d.episodes.push(episode);
    }
    d
}

#[test]
fn star_crdt_moves_toward_the_known_best_action_while_bc_stays_at_the_behavior_mean() {
    let _threads = threads(2);
    let a_opt = [0.45f32, -0.35, 0.3, -0.25, 0.4, 0.2];
    let data = OfflineData::new(&planted_log(a_opt, 500, 7), 0.1, 3).unwrap();
    let cfg = OfflineConfig {
        gradient_steps: 800,
        validate_every: 200,
        checkpoint_every: 800,
        batch_size: 256,
        critic_pretrain_steps: 200,
        transformer: offline::config::TransformerSize {
            context: 1,
            d_model: 32,
            layers: 1,
            heads: 2,
            dropout: 0.0,
            past_actions: true,
            ..Default::default()
        },
        // a_opt moves the UAV too, and on this one-step log the IQL critic prices movement: let it correct.
        star_crdt: offline::config::StarCrdtConfig { correct_movement: true, ..Default::default() },
        ..OfflineConfig::preset("smoke").unwrap()
    };
    let slots: Vec<usize> = data.validation.clone();
    let target = Tensor::from_slice(&a_opt).view([1, 1, 6]);
    let mut distance = BTreeMap::new();
    for name in ["bc", "star_crdt"] {
        let out = temp_dir(&format!("planted-{name}"));
        tch::manual_seed(11);
        let mut algo = offline::build(name, &cfg, &data, Device::Cpu).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
        for step in 0..cfg.gradient_steps {
            algo.train_step(&data, &mut rng, step as f64 / cfg.gradient_steps as f64).unwrap();
        }
        let actions = algo.act(&data, &slots);
        let mean = actions.mean_dim(0, true, Kind::Float);
        let to_best = (&actions - &target)
            .square()
            .sum_dim_intlist(-1, false, Kind::Float)
            .sqrt()
            .mean(Kind::Float)
            .double_value(&[]);
        let mean_norm = mean.square().sum(Kind::Float).sqrt().double_value(&[]);
        println!(
            "{name:>10}: mean distance to a_opt {to_best:.3}, |mean action| {mean_norm:.3}, mean {:?}",
            Vec::<f32>::try_from(mean.view([-1])).unwrap()
        );
        distance.insert(name, (to_best, mean_norm));
        let _ = std::fs::remove_dir_all(&out);
    }
    let a_opt_norm = a_opt.iter().map(|v| v * v).sum::<f32>().sqrt() as f64;
    let (bc, star) = (distance["bc"], distance["star_crdt"]);
    // BC reproduces the behavior mean (0): its distance to a_opt is about ‖a_opt‖.
    assert!(bc.1 < 0.15 && (bc.0 - a_opt_norm).abs() < 0.2, "BC {bc:?}, ‖a_opt‖ = {a_opt_norm:.3}");
    // STAR-CRDT closes a clear part of that gap.
    assert!(star.0 < 0.7 * bc.0, "STAR-CRDT {star:?} vs BC {bc:?}");
}

#[test]
fn an_episodes_last_slot_is_a_critic_sample_toward_the_state_it_ends_in_where_the_log_holds_it() {
    let mut dataset = planted_log([0.0; 6], 4, 11);
    let final_state = vec![9.0f32, 8.0, 7.0, 6.0];
    for e in &mut dataset.episodes[..2] {
        e.final_state = Some(final_state.clone());
    }
    let data = OfflineData::new(&dataset, 0.0, 1).unwrap();
    let last_slots: Vec<usize> = data.episode_ranges().iter().map(|r| r.end - 1).collect();
    let with_final = [last_slots[0], last_slots[1]];
    let without_final = [last_slots[2], last_slots[3]];
    // One of the four episodes is held out for validation.
    let transitions: Vec<usize> = [&data.train_transitions[..], &data.validation_transitions[..]].concat();
    for t in with_final {
        assert!(transitions.contains(&t));
        // The position prefix of the final state.
        assert!(data.end_positions(t).is_some_and(|p| !p.is_empty() && final_state.starts_with(p)));
        assert!(!data.train_behavior_transitions.contains(&t), "no logged next action");
    }
    for t in without_final {
        assert!(!transitions.contains(&t) && data.end_positions(t).is_none());
    }
    assert_eq!((transitions.len(), data.train_behavior_transitions.len()), (4 * 4 - 2, data.train_episodes * 3));
    // The next state and the next observation are the final state, normalized as every state is.
    let norm = &data.state_norm;
    let expected: Vec<f32> =
        final_state.iter().zip(norm.mean.iter().zip(&norm.std)).map(|(v, (mu, sd))| (v - mu) / (sd + 1e-3)).collect();
    assert_eq!(data.next_state(with_final[0]), &expected[..]);
    let b = data.transitions(&with_final, Device::Cpu);
    // One UAV whose observation is the whole state (observation_len = state_len = 4).
    let next_obs: Vec<f32> = Vec::try_from(b.next_obs.get(0).flatten(0, -1)).unwrap();
    let obs_norm = &data.observation_norm;
    let expected_obs: Vec<f32> = final_state
        .iter()
        .zip(obs_norm.mean.iter().zip(&obs_norm.std))
        .map(|(v, (mu, sd))| (v - mu) / (sd + 1e-3))
        .collect();
    assert_eq!(next_obs, expected_obs);
}
