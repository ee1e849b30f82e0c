//! Write → read → dataset, in-process (no DDS): the dataset holds exactly what the world computed.

use aeris_bag::dataset::load_dataset_with_report;
use aeris_bag::*;
use aeris_sitl::record_in_process;
use isac::{HeuristicPolicy, Policy, World, WorldConfig};

fn temp(label: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("aeris-bag-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn make_bag(label: &str, options: WriterOptions, episodes: u64) -> (std::path::PathBuf, Vec<isac::EpisodeReport>) {
    let dir = temp(label);
    let cfg = WorldConfig { horizon: 40, ..Default::default() };
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..3).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
    let mut w = BagWriter::create(&dir, options).unwrap();
    let reports = record_in_process(&mut w, &mut world, &mut policies, 5, 0..episodes).unwrap();
    w.finish().unwrap();
    (dir, reports)
}

#[test]
fn dataset_from_a_bag_holds_what_the_world_computed() {
    let (dir, reports) = make_bag("roundtrip", WriterOptions::default(), 3);
    let bag = Bag::open(&dir).unwrap();
    let meta = bag.metadata.as_ref().unwrap();
    assert_eq!(meta.rosbag2_bagfile_information.version, 9);
    // 40 slots × (3 observations, 3 actions, the state) per episode, and its summary and commit.
    assert_eq!(meta.rosbag2_bagfile_information.message_count, 3 * 40 * 7 + 3 + 3);
    let ds = load_dataset(&bag, ReadMode::Strict, false).unwrap();
    assert_eq!(ds.episodes.len(), 3);
    assert_eq!(ds.transitions(), 120);
    assert_eq!((ds.num_uavs, ds.observation_len), (3, 35));
    assert!(
        ds.report.incomplete.is_empty() && ds.report.duplicate_states == 0 && ds.report.observations_from_state == 0
    );
    for (ep, report) in ds.episodes.iter().zip(&reports) {
        assert!((ep.episode_return() - report.episode_return).abs() < 1e-9);
        assert!(ep.done(39) && !ep.done(38));
        // The observation each actor acted on is the slice of the global state that holds it.
        let n = ds.observation_len;
        let start = ds.state_len - 3 * n;
        for t in 0..ep.len() {
            for uav in 0..3 {
                assert_eq!(ep.observations[uav][t], ep.global_states[t][start + uav * n..start + (uav + 1) * n]);
            }
        }
    }
    assert_eq!(ds.report.summaries.len(), 3);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn compressed_and_split_bags_read_back_the_same() {
    let (plain, _) = make_bag("plain", WriterOptions::default(), 2);
    let (packed, _) =
        make_bag("packed", WriterOptions { compress: true, split_bytes: Some(40_000), ..Default::default() }, 2);
    let a = Bag::open(&plain).unwrap().read_all(ReadMode::Strict).unwrap().0;
    let bag = Bag::open(&packed).unwrap();
    assert!(bag.files.len() > 1, "split into {} files", bag.files.len());
    let b = bag.read_all(ReadMode::Strict).unwrap().0;
    assert_eq!(a, b);
    std::fs::remove_dir_all(plain).unwrap();
    std::fs::remove_dir_all(packed).unwrap();
}

#[test]
fn a_cut_bag_reports_its_incomplete_episode() {
    let (dir, _) = make_bag("cut", WriterOptions { flush_every: 50, ..Default::default() }, 2);
    let file = dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()));
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() * 3 / 4]).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let bag = Bag::open(&dir).unwrap();
    assert!(matches!(load_dataset(&bag, ReadMode::Strict, false), Err(BagError::Corrupt { .. })));
    let (ds, read) = load_dataset_with_report(&bag, ReadMode::Salvage, false).unwrap();
    assert!(!read.is_complete());
    assert_eq!(ds.episodes.len(), 1, "the whole first episode is kept");
    assert_eq!(ds.report.incomplete.len(), 1, "{:?}", ds.report.incomplete);
    let kept = load_dataset(&bag, ReadMode::Salvage, true).unwrap();
    assert_eq!(kept.episodes.len(), 2);
    assert!(!kept.episodes[1].complete);
    println!("{}", read.describe());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_episodes_last_slot_holds_the_state_the_world_ended_it_in() {
    let dir = temp("final_state");
    let cfg = WorldConfig { horizon: 10, ..Default::default() };
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..3).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    record_in_process(&mut w, &mut world, &mut policies, 5, 0..1).unwrap();
    w.finish().unwrap();
    // The world after the episode's last step is where the episode ended.
    let ended_in = world.global_state();
    let ds = load_dataset(&Bag::open(&dir).unwrap(), ReadMode::Strict, false).unwrap();
    let e = &ds.episodes[0];
    assert_eq!(e.final_state.as_ref(), Some(&ended_in));
    assert_eq!((e.next_state(9), e.next_state(8)), (&ended_in[..], &e.global_states[9][..]));
    let _ = std::fs::remove_dir_all(&dir);
}
