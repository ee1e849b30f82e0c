//! `trainer export` writes the offline dataset as D4RL-style HDF5: h5py (PyPI) reads the file back, and
//! every array equals the dataset the trainer builds from the same bag, value for value.

use aeris_bag::dataset::load_dataset;
use aeris_bag::{Bag, ReadMode};
use aeris_sitl::*;
use serde_json::Value;
use std::process::Command;
use std::time::Duration;

/// One dataset as h5py read it: dtype, shape and the values in row-major order.
fn array<'a>(file: &'a Value, path: &str) -> (&'a str, Vec<usize>, Vec<f64>) {
    let d = &file["datasets"][path];
    assert!(
        d.is_object(),
        "the file has no dataset {path}: {:?}",
        file["datasets"].as_object().map(|o| o.keys().collect::<Vec<_>>())
    );
    let shape = d["shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
    let values =
        d["values"].as_array().unwrap().iter().map(|v| v.as_f64().or(v.as_bool().map(f64::from)).unwrap()).collect();
    (d["dtype"].as_str().unwrap(), shape, values)
}

#[test]
fn an_exported_bag_reads_back_in_h5py_as_the_trainers_dataset() {
    let dir = TempDir::new("export").unwrap();
    let bag = workspace_root().join("bags/sample_heuristic_m3");
    let out = dir.path().join("log.h5");
    let said = run_to_end(
        "trainer",
        &["export", "--bag", bag.to_str().unwrap(), "--out", out.to_str().unwrap(), "--uavs", "3"],
        Duration::from_secs(120),
    )
    .unwrap();
    let ds = load_dataset(&Bag::open(&bag).unwrap(), ReadMode::Strict, false).unwrap();
    assert!(said.contains(&ds.digest()), "{said}");
    let peer =
        Command::new(venv_python()).arg(workspace_root().join("tests/python/h5py_peer.py")).arg(&out).output().unwrap();
    assert!(peer.status.success(), "{}", String::from_utf8_lossy(&peer.stderr));
    let file: Value = serde_json::from_slice(&peer.stdout).unwrap();

    let (n, m) = (ds.transitions(), ds.num_uavs);
    let slots = || ds.episodes.iter().flat_map(|e| (0..e.len()).map(move |t| (e, t)));
    let expect = |path: &str, dtype: &str, shape: &[usize], values: Vec<f64>| {
        let (got_dtype, got_shape, got) = array(&file, path);
        assert_eq!((got_dtype, got_shape.as_slice()), (dtype, shape), "{path}");
        assert!(got == values, "{path}: values differ from the trainer's dataset");
    };
    let f32s = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
    expect(
        "observations",
        "float32",
        &[n, ds.state_len],
        slots().flat_map(|(e, t)| f32s(&e.global_states[t])).collect(),
    );
    expect(
        "next_observations",
        "float32",
        &[n, ds.state_len],
        slots().flat_map(|(e, t)| f32s(e.next_state(t))).collect(),
    );
    expect("actions", "float32", &[n, m * 6], slots().flat_map(|(e, t)| f32s(&e.joint_actions[t])).collect());
    expect("rewards", "float32", &[n], slots().map(|(e, t)| e.rewards[t] as f32 as f64).collect());
    expect("terminals", "bool", &[n], vec![0.0; n]);
    expect("timeouts", "bool", &[n], slots().map(|(e, t)| f64::from(e.done(t))).collect());
    // The sample bag predates final states: its last slots' next observations are not logged.
    expect(
        "infos/next_observation_logged",
        "bool",
        &[n],
        slots().map(|(e, t)| f64::from(e.has_next_state(t))).collect(),
    );
    expect("infos/episode", "uint32", &[n], slots().map(|(e, _)| e.episode as f64).collect());
    expect("infos/slot", "uint32", &[n], slots().map(|(_, t)| t as f64).collect());
    let local = slots().flat_map(|(e, t)| e.observations.iter().flat_map(move |o| f32s(&o[t]))).collect();
    expect("infos/local_observations", "float32", &[n, m, ds.observation_len], local);
    expect("infos/local_rewards", "float64", &[n, m], slots().flat_map(|(e, t)| e.local_rewards[t].clone()).collect());
    let status = slots().flat_map(|(e, t)| e.action_status[t].iter().map(|&s| s as f64)).collect();
    expect("infos/action_status", "uint8", &[n, m], status);
    let episodes = ds.episodes.len();
    let summary = |e: &aeris_bag::Episode| ds.report.summaries.iter().find(|s| s.episode == e.episode).unwrap();
    expect("infos/episodes/episode", "uint32", &[episodes], ds.episodes.iter().map(|e| e.episode as f64).collect());
    let returns = ds.episodes.iter().map(|e| summary(e).episode_return).collect();
    expect("infos/episodes/episode_return", "float64", &[episodes], returns);
    let pass = ds.episodes.iter().map(|e| summary(e).sensing_pass_rate).collect();
    expect("infos/episodes/sensing_pass_rate", "float64", &[episodes], pass);
    // The log's returns are the sums of its rewards (rounded to f32 each), and one episode ends per timeout.
    let (_, _, rewards) = array(&file, "rewards");
    let logged: f64 = ds.episodes.iter().map(|e| e.episode_return()).sum();
    let magnitude: f64 = rewards.iter().map(|r| r.abs()).sum();
    assert!((rewards.iter().sum::<f64>() - logged).abs() <= 1e-6 * magnitude.max(1.0));
    assert_eq!(array(&file, "timeouts").2.iter().sum::<f64>() as usize, episodes);

    let attrs = &file["attrs"];
    assert_eq!(attrs["num_uavs"], 3);
    assert_eq!(attrs["state_len"], ds.state_len);
    assert_eq!(attrs["dataset_digest"], ds.digest());
    let cfg: isac::WorldConfig = serde_yaml::from_str(attrs["world_config"].as_str().unwrap()).unwrap();
    assert_eq!(cfg.num_uavs, 3);
}

#[test]
fn exporting_with_the_wrong_fleet_size_names_both() {
    let dir = TempDir::new("export_bad").unwrap();
    let bag = workspace_root().join("bags/sample_heuristic_m3");
    let out = dir.path().join("log.h5");
    let args = ["export", "--bag", bag.to_str().unwrap(), "--out", out.to_str().unwrap(), "--uavs", "4"];
    let output = Command::new(binary("trainer")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--uavs 4") && stderr.contains("flown by 3"), "{stderr}");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn a_bag_cut_by_a_crash_exports_its_complete_episodes_with_salvage() {
    let dir = TempDir::new("export_cut").unwrap();
    let sample = workspace_root().join("bags/sample_heuristic_m3");
    let file = std::fs::read_dir(&sample)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let bytes = std::fs::read(&file).unwrap();
    // Two thirds of the file, as a recorder killed mid-run leaves it (no summary, no metadata.yaml).
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = dir.path().join("log.h5");
    let args = ["export", "--bag", cut.to_str().unwrap(), "--out", out.to_str().unwrap(), "--uavs", "3"];
    let strict = Command::new(binary("trainer")).args(args).output().unwrap();
    assert_eq!(strict.status.code(), Some(1), "a cut bag is refused without --salvage");
    assert!(!out.exists(), "nothing written");
    let said = run_to_end("trainer", &[&args[..], &["--salvage"]].concat(), Duration::from_secs(120)).unwrap();
    let ds = load_dataset(&Bag::open(&cut).unwrap(), ReadMode::Salvage, false).unwrap();
    assert!(!ds.episodes.is_empty() && ds.episodes.len() < 3, "{} complete episodes in the cut", ds.episodes.len());
    let expected = format!("{} transitions of {} episodes", ds.transitions(), ds.episodes.len());
    assert!(said.contains(&expected) && said.contains(&ds.digest()), "{said}");
}

#[test]
fn a_minari_export_opens_in_minari_with_the_logs_episodes_lengths_and_returns() {
    let dir = TempDir::new("export_minari").unwrap();
    let bag = heuristic_bag(dir.path(), "bag", 3, 12, 9);
    let root = dir.path().join("datasets");
    let out = root.join("aeris/heuristic-m3-v0");
    let args = ["export", "--format", "minari", "--bag", bag.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let said = Command::new(binary("trainer")).args(args).env("MINARI_DATASETS_PATH", &root).output().unwrap();
    assert!(said.status.success(), "{}", String::from_utf8_lossy(&said.stderr));
    let peer = Command::new(venv_python())
        .arg(workspace_root().join("tests/python/minari_peer.py"))
        .arg("aeris/heuristic-m3-v0")
        .env("MINARI_DATASETS_PATH", &root)
        .output()
        .unwrap();
    assert!(peer.status.success(), "{}", String::from_utf8_lossy(&peer.stderr));
    let read: Value = serde_json::from_slice(&peer.stdout).unwrap();

    let ds = load_dataset(&Bag::open(&bag).unwrap(), ReadMode::Strict, false).unwrap();
    assert_eq!(read["dataset_id"], "aeris/heuristic-m3-v0");
    assert_eq!((read["total_episodes"].as_u64(), read["total_steps"].as_u64()), (Some(3), Some(36)));
    assert_eq!(read["observation_shape"], serde_json::json!([ds.state_len]));
    assert_eq!((read["action_low"].as_f64(), read["action_high"].as_f64()), (Some(-1.0), Some(1.0)));
    let episodes = read["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), ds.episodes.len());
    let f64s = |v: &[f32]| serde_json::json!(v.iter().map(|&x| x as f64).collect::<Vec<_>>());
    for (got, e) in episodes.iter().zip(&ds.episodes) {
        let t = e.len();
        assert_eq!(got["length"].as_u64(), Some(t as u64));
        assert_eq!(got["rewards"], serde_json::json!(e.rewards), "the log's float64 rewards, bit for bit");
        // numpy sums pairwise, the dataset in order: equal up to rounding.
        let sum = got["return"].as_f64().unwrap();
        assert!((sum - e.episode_return()).abs() <= 1e-12 * e.episode_return().abs().max(1.0), "{sum}");
        assert_eq!(got["rewards_dtype"], "float64");
        assert_eq!(
            (&got["observations_shape"], &got["observations_dtype"]),
            (&serde_json::json!([t + 1, ds.state_len]), &serde_json::json!("float32"))
        );
        assert_eq!(got["actions_shape"], serde_json::json!([t, 18]));
        assert_eq!(got["local_observations_shape"], serde_json::json!([t + 1, 3, ds.observation_len]));
        let truncated: Vec<bool> = (0..t).map(|slot| slot + 1 == t).collect();
        assert_eq!(
            (&got["terminations"], &got["truncations"]),
            (&serde_json::json!(vec![false; t]), &serde_json::json!(truncated))
        );
        assert_eq!(got["first_observation"], f64s(&e.global_states[0]));
        // The T + 1-th observation is the state the episode ends in, not a copy of the last slot's.
        let end = e.final_state.as_ref().expect("today's world publishes it");
        assert_eq!(got["last_observation"], f64s(end));
        assert_ne!(end, &e.global_states[t - 1]);
    }
    // Minari does not overwrite a dataset, and neither does export.
    let again = Command::new(binary("trainer")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("not empty"), "{stderr}");
}

#[test]
fn a_bag_without_final_states_is_refused_as_minari_and_says_why() {
    let dir = TempDir::new("export_minari_old").unwrap();
    let bag = workspace_root().join("bags/sample_heuristic_m3");
    let out = dir.path().join("sample-v0");
    let args = ["export", "--format", "minari", "--bag", bag.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let output = Command::new(binary("trainer")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("lack the state they end in") && stderr.contains("--format d4rl"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(!out.exists(), "nothing written");
}
