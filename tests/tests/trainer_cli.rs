//! `trainer train` as a user runs it: on the committed sample bag, watched over ROS 2 with
//! `aeris-topic echo /trainer/progress`, leaving the checkpoints and the curve; rerun, it does not redo a
//! finished run; bad input fails with a message that names the problem.

use aeris_sitl::*;
use std::process::Command;
use std::time::Duration;

fn sample_bag() -> String {
    workspace_root().join("bags/sample_heuristic_m3").display().to_string()
}

#[test]
fn train_on_a_bag_publishes_progress_and_leaves_checkpoints_and_curve() {
    let _lock = fleet_lock();
    let dir = TempDir::new("trainer").unwrap();
    let out = dir.path().join("run_dt");
    let domain = unique_domain();
    let echo_log = dir.path().join("echo.log");
    let mut echo = spawn_node(
        "echo",
        "aeris-topic",
        domain,
        &["echo", "/trainer/progress", "--count", "2", "--timeout-s", "60"],
        &echo_log,
    )
    .unwrap();
    // Give the echo's reader a moment to be discovered (the topic is volatile: early samples are not kept).
    std::thread::sleep(Duration::from_secs(2));
    let args = [
        "train",
        "--algo",
        "dt",
        "--bag",
        &sample_bag(),
        "--preset",
        "smoke",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "1",
    ];
    let log = dir.path().join("trainer.log");
    let mut trainer = spawn_node("trainer", "trainer", domain, &args, &log).unwrap();
    let status = trainer.wait_for(Duration::from_secs(120)).unwrap();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(status.success(), "{text}");
    assert!(text.contains("dt: 60 gradient steps (60 this run)"), "{text}");
    let echoed =
        echo.wait_for(Duration::from_secs(60)).map(|_| std::fs::read_to_string(&echo_log).unwrap_or_default()).unwrap();
    assert!(
        echoed.contains("algorithm: dt") && echoed.contains("total_steps: 60") && echoed.contains("loss_names:"),
        "{echoed}"
    );

    for file in [
        "best.safetensors",
        "best.json",
        "last.safetensors",
        "curve.csv",
        "curve.png",
        "summary.json",
        "state/run.json",
    ] {
        assert!(out.join(file).exists(), "{file} missing");
    }
    let csv = std::fs::read_to_string(out.join("curve.csv")).unwrap();
    assert!(csv.starts_with("step,seconds,validation_score,validation_action_mse,action_mse"), "{csv}");
    assert_eq!(csv.lines().count(), 1 + 3, "a row every 20 of 60 steps: {csv}");

    // A finished run is not redone.
    let again = run_to_end("trainer", &[&args[..], &["--no-ros"]].concat(), Duration::from_secs(60)).unwrap();
    assert!(again.contains("(0 this run: the run was already finished)"), "{again}");
}

fn fails_with(args: &[&str], expected: &str) {
    let out = Command::new(binary("trainer")).args(args).arg("--no-ros").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(expected), "expected `{expected}` in: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = TempDir::new("trainer-bad").unwrap();
    let out = dir.path().join("run");
    let out_s = out.to_str().unwrap();
    let bag = sample_bag();
    // A name that is not a method or preset is refused while parsing (clap's usage error, status 2), before
    // the bag is read or the run folder made.
    for (args, expected) in [
        (["--algo", "sac", "--preset", "smoke"], "invalid value 'sac' for '--algo <ALGORITHM>'"),
        (["--algo", "bc", "--preset", "huge"], "invalid value 'huge' for '--preset <PRESET>'"),
    ] {
        let result = Command::new(binary("trainer"))
            .arg("train")
            .args(args)
            .args(["--bag", &bag, "--out", out_s, "--no-ros"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(expected) && stderr.contains("possible values"), "expected `{expected}`: {stderr}");
        assert!(!out.exists(), "a refused run leaves no folder behind");
    }
    let cfg = dir.path().join("algo.yaml");
    std::fs::write(&cfg, "star_crdt:\n  lambda_qq: 0.3\n").unwrap();
    fails_with(
        &["train", "--algo", "bc", "--bag", &bag, "--algo-config", cfg.to_str().unwrap(), "--out", out_s],
        "unknown field `lambda_qq`",
    );
    std::fs::write(&cfg, "transformer:\n  d_model: 30\n  heads: 4\n").unwrap();
    fails_with(
        &["train", "--algo", "dt", "--bag", &bag, "--algo-config", cfg.to_str().unwrap(), "--out", out_s],
        "must be a multiple of transformer.heads",
    );
    // A bag cut in half: strict reading refuses it and says so.
    let cut = dir.path().join("cut.mcap");
    let whole = std::fs::read(workspace_root().join("bags/sample_heuristic_m3/sample_heuristic_m3_0.mcap")).unwrap();
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    fails_with(&["train", "--algo", "bc", "--bag", cut.to_str().unwrap(), "--out", out_s], "cut.mcap");
    // Salvaged, the half bag trains on what it holds, or says there is no complete episode.
    let salvaged = Command::new(binary("trainer"))
        .args(["train", "--algo", "bc", "--bag", cut.to_str().unwrap(), "--salvage", "--out", out_s, "--no-ros"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&salvaged.stderr);
    assert!(salvaged.status.success() || stderr.contains("no complete episode"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn each_input_error_is_one_line_that_names_the_problem_once() {
    let dir = TempDir::new("trainer-errors").unwrap();
    let missing = dir.path().join("no_such_bag");
    let not_a_bag = dir.path().join("file.h5");
    std::fs::write(&not_a_bag, b"\x89HDF\r\n\x1a\n not an MCAP file").unwrap();
    let into_missing_folder = dir.path().join("no_such_folder/out.h5");
    let path = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let bag = sample_bag();
    let train_out = path(&dir.path().join("run"));
    let strings = |args: &[&str]| args.iter().map(|a| a.to_string()).collect::<Vec<String>>();
    // (binary, arguments, what the line names, what it says), each once.
    let cases: Vec<(&str, Vec<String>, &str, &str)> = vec![
        ("trainer", vec!["inspect".into(), path(&missing)], "no_such_bag", "No such file or directory"),
        (
            "trainer",
            vec!["export".into(), "--bag".into(), path(&missing), "--out".into(), path(&not_a_bag)],
            "no_such_bag",
            "No such file",
        ),
        ("trainer", vec!["inspect".into(), path(&not_a_bag)], "neither a bag folder nor a storage file", "file.h5"),
        (
            "trainer",
            vec!["export".into(), "--bag".into(), bag.clone(), "--out".into(), path(&into_missing_folder)],
            "the folder",
            "no_such_folder does not exist",
        ),
        (
            "trainer",
            strings(&["export", "--bag", &bag, "--uavs", "4", "--out", &path(&not_a_bag)]),
            "--uavs 4, but",
            "was flown by 3 UAVs: give --uavs 3 or leave it out",
        ),
        (
            "trainer",
            strings(&[
                "train", "--bag", &bag, "--uavs", "4", "--algo", "bc", "--preset", "smoke", "--no-ros", "--out",
                &train_out,
            ]),
            "--uavs 4, but",
            "was flown by 3 UAVs",
        ),
        ("aeris-topic", strings(&["echo", "/no/such/topic"]), "/no/such/topic", "is not an AERIS topic"),
    ];
    for (program, args, names, says) in cases {
        let out = Command::new(binary(program))
            .args(&args)
            .env("ROS_DOMAIN_ID", unique_domain().to_string())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: one line, not {stderr}");
        assert!(lines[0].contains(names) && lines[0].contains(says), "{args:?}: {stderr}");
        assert_eq!(lines[0].matches(says).count(), 1, "{args:?}: the cause once: {stderr}");
        for internal in ["H5Fcreate", "o_flags", "Bad magic number", "panicked", "ERROR"] {
            assert!(!lines[0].contains(internal), "{args:?}: library internals: {stderr}");
        }
    }
}
