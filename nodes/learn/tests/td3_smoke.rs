//! TD3 runs end to end on a tiny budget: checkpoints along training, a curve, and an actor that loads.

use aeris_learn::td3::{train, Td3Config, Td3Validation};
use aeris_learn::LearnedPolicy;
use isac::{Policy, WorldConfig};

#[test]
fn td3_smoke_run_writes_checkpoints_that_act() {
    let dir = std::env::temp_dir().join(format!("aeris-td3-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let world = WorldConfig { horizon: 50, ..Default::default() };
    let cfg = Td3Config {
        total_slots: 1_600,
        warmup_slots: 400,
        checkpoint_every: 400,
        parallel_episodes: 4,
        batch_size: 64,
        hidden: vec![64, 64],
        eval_episodes: 1,
        confirm_episodes: 2,
        updates_per_step: 2,
        ..Default::default()
    };
    let mut points = 0;
    let out = train(&world, &cfg, &dir, tch::Device::Cpu, &mut |_| points += 1).unwrap();
    assert_eq!(points, 400, "one progress call per batched step");
    assert_eq!(out.checkpoints.len(), 4);
    assert!(out.curve.iter().all(|p| p.eval_return.is_some_and(f64::is_finite) && p.critic_loss.is_finite()));
    assert!(out.curve.last().unwrap().gradient_steps > 500);
    let v = &out.validation;
    assert_eq!((v.selection.episodes, v.confirmation.episodes), ([0, 1], [1, 3]));
    let best_eval = out.curve.iter().filter_map(|p| p.eval_return).fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(v.selection.td3_return, best_eval);
    let best_slots = out.checkpoints.iter().find(|(_, p)| *p == out.best).map(|(s, _)| *s);
    assert_eq!(v.selection.checkpoint_slots, best_slots);
    assert!(v.confirmation.td3_return.is_finite() && v.confirmation.paired_half_width_95.is_finite());
    v.save(&dir).unwrap();
    assert_eq!(&Td3Validation::load(&dir).unwrap(), v);
    // A renamed field is an error that names the file, not a NaN in the report.
    let file = dir.join(Td3Validation::FILE);
    let text = std::fs::read_to_string(&file).unwrap().replace("td3_return", "td3_mean_return");
    std::fs::write(&file, text).unwrap();
    let err = Td3Validation::load(&dir).unwrap_err().to_string();
    assert!(err.contains("validation.json") && err.contains("td3_mean_return"), "{err}");
    let mut policy = LearnedPolicy::load(&out.best, 35).unwrap();
    let a = policy.act(&[0.1; 35]).unwrap();
    assert!(a.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_same_seed_and_threads_give_byte_identical_td3_checkpoints() {
    aeris_learn::set_threads(1);
    let (world, cfg) = tiny_run(480);
    // Two runs with the seed, then one with another seed (which must differ, or the test proves nothing).
    let runs: Vec<Vec<Vec<u8>>> = [cfg.seed, cfg.seed, cfg.seed + 1]
        .iter()
        .enumerate()
        .map(|(i, &seed)| {
            let dir = std::env::temp_dir().join(format!("aeris-td3-twice{i}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            let cfg = Td3Config { seed, ..cfg.clone() };
            let out = train(&world, &cfg, &dir, tch::Device::Cpu, &mut |_| {}).unwrap();
            let bytes = out.checkpoints.iter().map(|(_, path)| std::fs::read(path).unwrap()).collect();
            std::fs::remove_dir_all(dir).unwrap();
            bytes
        })
        .collect();
    assert_eq!(runs[0].len(), 3);
    assert!(runs[0] == runs[1], "two TD3 runs with one seed wrote different checkpoints");
    assert!(runs[0] != runs[2], "another seed wrote the same checkpoints");
}

#[test]
fn bad_td3_configs_are_clear_errors() {
    let world = WorldConfig::default();
    let dir = std::env::temp_dir().join(format!("aeris-td3-bad-{}", std::process::id()));
    for (cfg, key) in [
        (Td3Config { policy_delay: 0, ..Td3Config::preset("smoke").unwrap() }, "policy_delay"),
        (Td3Config { checkpoint_every: 0, ..Td3Config::preset("smoke").unwrap() }, "checkpoint_every"),
        (Td3Config { total_slots: 100, warmup_slots: 200, ..Td3Config::preset("smoke").unwrap() }, "total_slots"),
        (Td3Config { gamma: f64::NAN, ..Td3Config::preset("smoke").unwrap() }, "gamma"),
    ] {
        let err = train(&world, &cfg, &dir, tch::Device::Cpu, &mut |_| {}).err().expect("refused");
        assert!(err.to_string().contains(&format!("`{key}`")), "{err}");
    }
    assert!(Td3Config::preset("huge").is_err());
}

#[test]
fn an_interrupted_td3_run_resumes_from_its_last_checkpoint_and_a_finished_one_is_not_redone() {
    let (world, cfg) = tiny_run(640);
    // 50-slot episodes: none has ended at the first checkpoint (160 slots of four), whose curve row holds
    // a NaN training return that the saved state must carry (JSON has no NaN).
    let world = WorldConfig { horizon: 50, ..world };
    let (whole, cut) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let uninterrupted = train(&world, &cfg, whole.path(), tch::Device::Cpu, &mut |_| {}).unwrap();
    // A run that dies just after its second checkpoint, as a killed process would.
    let died = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        train(&world, &cfg, cut.path(), tch::Device::Cpu, &mut |p| assert!(p.slots < 324, "killed"))
    }));
    assert!(died.is_err());
    let mut calls = 0;
    let resumed = train(&world, &cfg, cut.path(), tch::Device::Cpu, &mut |_| calls += 1).unwrap();
    assert_eq!(resumed.resumed_from, Some(320));
    assert_eq!(calls, (640 - 320) / 4, "only the slots after the saved state are flown again");
    let slots = |o: &aeris_learn::td3::Td3Outcome| o.checkpoints.iter().map(|(s, _)| *s).collect::<Vec<_>>();
    assert_eq!(slots(&resumed), [160, 320, 480, 640]);
    assert_eq!(slots(&resumed), slots(&uninterrupted));
    // The saved part of the curve is kept; the counts go on where they stopped.
    let steps = |o: &aeris_learn::td3::Td3Outcome| o.curve.iter().map(|p| p.gradient_steps).collect::<Vec<_>>();
    assert_eq!(steps(&resumed), steps(&uninterrupted));
    assert!(resumed.curve.iter().all(|p| p.eval_return.is_some_and(f64::is_finite)));
    assert!(resumed.curve[0].train_return.is_nan() && resumed.curve[1].train_return.is_finite());
    // Finished: returned as it is, nothing flown.
    let mut again = 0;
    let finished = train(&world, &cfg, cut.path(), tch::Device::Cpu, &mut |_| again += 1).unwrap();
    assert_eq!((again, finished.resumed_from, &finished.best), (0, None, &resumed.best));
    // Another config in the folder is refused; a damaged state names its file.
    let other = Td3Config { batch_size: 16, ..cfg.clone() };
    let err = train(&world, &other, cut.path(), tch::Device::Cpu, &mut |_| {}).err().unwrap().to_string();
    assert!(err.contains("another world or config"), "{err}");
    std::fs::write(cut.path().join("state/td3_state.json"), "{ not json").unwrap();
    let err = train(&world, &cfg, cut.path(), tch::Device::Cpu, &mut |_| {}).err().unwrap().to_string();
    assert!(err.contains("td3_state.json"), "{err}");
}

/// A run of `total_slots` on 20-slot episodes, four at a time, a checkpoint every 160 slots.
fn tiny_run(total_slots: usize) -> (WorldConfig, Td3Config) {
    let cfg = Td3Config {
        total_slots,
        warmup_slots: 160,
        checkpoint_every: 160,
        parallel_episodes: 4,
        batch_size: 32,
        hidden: vec![32, 32],
        eval_episodes: 1,
        confirm_episodes: 1,
        ..Td3Config::preset("smoke").unwrap()
    };
    (WorldConfig { horizon: 20, ..Default::default() }, cfg)
}
