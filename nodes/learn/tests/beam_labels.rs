//! The log's beam labels on the committed 3-UAV sample bag: never below the logged beams, cached under the
//! dataset's digest and read back equal, refused by another log; and a teacher that reaches them: trained
//! on the labels, STAR-CRDT's and BC's beams take a clear share of the headroom at the log's states, BC on
//! the logged actions none.

use aeris_bag::dataset::{load_dataset, Dataset};
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::labels::{attach_computed, BeamLabels};
use aeris_learn::offline::{self, OfflineConfig, OfflineData};
use aeris_msgs::layout::ACTION_SIZE;
use isac::{Action, BeamSearch, World};
use std::path::PathBuf;
use tch::Device;

fn sample_bag() -> Dataset {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/sample_heuristic_m3");
    load_dataset(&Bag::open(&path).unwrap(), ReadMode::Strict, false).unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aeris-labels-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn labels_never_score_below_the_log_and_only_an_episodes_last_slot_has_none() {
    let data = OfflineData::new(&sample_bag(), 0.3, 1).unwrap();
    let labels = BeamLabels::compute(&data, &data.world, &BeamSearch::default(), 2).unwrap();
    for (t, range) in data.episode_ranges().into_iter().flat_map(|r| r.clone().map(move |t| (t, r.clone()))) {
        assert_eq!(labels.labelled[t], t + 1 < range.end, "slot {t} of {range:?}");
        assert!(labels.label_reward[t] >= labels.logged_reward[t], "slot {t}");
        assert!((labels.logged_reward[t] - data.logged_reward(t)).abs() < 1e-3, "the logged reward is recomputed");
        let joint = labels.joint_action(t, data.joint_action(t));
        for uav in 0..data.num_uavs {
            let (label, logged) = (&joint[uav * ACTION_SIZE..], &data.joint_action(t)[uav * ACTION_SIZE..]);
            assert_eq!(label[..3], logged[..3], "movement stays as logged");
        }
    }
    // The recomputed label reward is the label's own slot reward at the logged end-of-slot geometry.
    let mut world = World::new(data.world.clone()).unwrap();
    let t = 17;
    world.place(&world.positions_in_state(data.end_positions(t).unwrap()).unwrap());
    let joint: Vec<Action> = labels
        .joint_action(t, data.joint_action(t))
        .chunks(ACTION_SIZE)
        .map(|c| std::array::from_fn(|i| c[i]))
        .collect();
    assert_eq!(world.slot_reward(&joint).reward, labels.label_reward[t]);
    let gain: f64 = (0..data.slot_count()).map(|t| labels.label_reward[t] - labels.logged_reward[t]).sum();
    assert!(gain > 0.0, "the heuristic's straight beams leave headroom");
}

#[test]
fn labels_are_cached_under_the_dataset_and_read_back_equal() {
    let data = OfflineData::new(&sample_bag(), 0.3, 1).unwrap();
    let dir = temp_dir("cache");
    let search = BeamSearch::default();
    let (computed, path) = BeamLabels::load_or_compute(&data, &data.world, &search, &dir, 2).unwrap();
    assert!(computed.seconds > 0.0 && path.exists());
    let (mut read, again) = BeamLabels::load_or_compute(&data, &data.world, &search, &dir, 2).unwrap();
    assert_eq!((read.seconds, &again), (0.0, &path), "read from the cache, not searched");
    read.seconds = computed.seconds;
    assert_eq!(read, computed);
    // Another search is another file; a damaged file is searched again (and replaced), not an error.
    let coarse = BeamSearch { grid: 3, ..search };
    let (_, other) = BeamLabels::load_or_compute(&data, &data.world, &coarse, &dir, 2).unwrap();
    assert_ne!(other, path);
    std::fs::write(&path, b"not a safetensors file").unwrap();
    let (mut redone, _) = BeamLabels::load_or_compute(&data, &data.world, &search, &dir, 2).unwrap();
    assert!(redone.seconds > 0.0);
    redone.seconds = computed.seconds;
    assert_eq!(redone, computed);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn labels_of_another_log_are_refused() {
    let dataset = sample_bag();
    let data = OfflineData::new(&dataset, 0.3, 1).unwrap();
    let labels = BeamLabels::compute(&data, &data.world, &BeamSearch::default(), 1).unwrap();
    let shorter = Dataset { episodes: dataset.episodes[..2].to_vec(), ..dataset.clone() };
    let mut other = OfflineData::new(&shorter, 0.3, 1).unwrap();
    let err = labels.attach_to(&mut other).unwrap_err().to_string();
    assert!(err.contains("do not belong to this log"), "{err}");
    // A method that reads labels says what it misses.
    let cfg = OfflineConfig::preset("smoke").unwrap();
    for name in ["star_crdt", "bc_labels"] {
        let err = offline::build(name, &cfg, &other, Device::Cpu).err().expect("no labels").to_string();
        assert!(err.contains("beam labels"), "{name}: {err}");
    }
}

/// Σ over `slots` of (the slot reward of the logged movement with `beams_of`'s beams − the logged reward),
/// at the logged end-of-slot geometry.
fn beam_gain(data: &OfflineData, slots: &[usize], joint: &tch::Tensor) -> f64 {
    let mut world = World::new(data.world.clone()).unwrap();
    let values = Vec::<f32>::try_from(joint.reshape([-1])).unwrap();
    let width = data.num_uavs * ACTION_SIZE;
    let mut gain = 0.0;
    for (i, &t) in slots.iter().enumerate() {
        let Some(raw) = data.end_positions(t) else { continue };
        world.place(&world.positions_in_state(raw).unwrap());
        let logged = data.joint_action(t);
        let chosen: Vec<Action> = (0..data.num_uavs)
            .map(|u| {
                std::array::from_fn(|d| {
                    let k = u * ACTION_SIZE + d;
                    if d < 3 {
                        logged[k]
                    } else {
                        values[i * width + k].clamp(-1.0, 1.0)
                    }
                })
            })
            .collect();
        gain += world.slot_reward(&chosen).reward - data.logged_reward(t);
    }
    gain
}

#[test]
fn a_teacher_of_labels_takes_a_clear_share_of_the_headroom_and_plain_cloning_none() {
    aeris_learn::set_threads(2);
    let mut data = OfflineData::new(&sample_bag(), 0.3, 1).unwrap();
    attach_computed(&mut data, 2).unwrap();
    let labels = BeamLabels::compute(&data, &data.world, &BeamSearch::default(), 2).unwrap();
    let slots = data.train.clone();
    let headroom: f64 = slots.iter().map(|&t| labels.label_reward[t] - labels.logged_reward[t]).sum();
    let cfg = OfflineConfig { critic_pretrain_steps: 0, ..OfflineConfig::preset("smoke").unwrap() };
    let mut share = std::collections::BTreeMap::new();
    for name in ["bc", "bc_labels", "star_crdt"] {
        tch::manual_seed(3);
        let mut algo = offline::build(name, &cfg, &data, Device::Cpu).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        let steps = 400;
        for step in 0..steps {
            algo.train_step(&data, &mut rng, step as f64 / steps as f64).unwrap();
        }
        let joint = tch::no_grad(|| algo.act(&data, &slots));
        share.insert(name, beam_gain(&data, &slots, &joint) / headroom);
    }
    println!("share of the training slots' beam headroom (open loop, logged movement): {share:?}");
    assert!(share["bc"].abs() < 0.1, "cloning the logged beams gains nothing: {share:?}");
    assert!(share["bc_labels"] > 0.3, "{share:?}");
    assert!(share["star_crdt"] > 0.3, "{share:?}");
}
