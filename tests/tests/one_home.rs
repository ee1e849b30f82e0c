//! One home for every value: the shell executors take the method list, seeds, protocols and the
//! security permissions from the binaries (`trainer plan`, `aeris-topic enclaves`). These tests fail
//! where a script and the Rust side disagree, or where a script restates a value the binaries own.

use aeris_learn::offline::ALGORITHMS;
use aeris_learn::plan::{ExperimentPlan, DEPLOYED_METHOD};
use aeris_learn::seeds::{EVALUATION_RUN_SEED, LOG_RUN_SEED, TD3_TRAINING_RUN_SEED, TD3_VALIDATION_RUN_SEED};
use aeris_msgs::contract::Publisher;
use aeris_sitl::*;
use std::collections::BTreeSet;
use std::process::Command;

/// The value of `--flag VALUE` in a job line.
fn flag<'a>(line: &'a str, flag: &str) -> Option<&'a str> {
    let mut words = line.split_whitespace();
    words.by_ref().find(|w| *w == flag)?;
    words.next()
}

#[test]
fn pipeline_jobs_train_and_evaluate_exactly_the_trainers_plan() {
    binary("trainer");
    let dir = TempDir::new("one-home-plan").unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let (results, runs, log, td3, jobs) = (path("results"), path("runs"), path("log"), path("td3"), path("jobs"));
    let out = Command::new(workspace_root().join("launch_scripts/pipeline.sh"))
        .args(["--preset", "smoke", "--results", &results, "--runs", &runs, "--log", &log, "--td3", &td3])
        .args(["--no-build", "--jobs", &jobs])
        .output()
        .unwrap();
    assert!(out.status.success(), "pipeline.sh --jobs: {}", String::from_utf8_lossy(&out.stderr));
    let plan = ExperimentPlan::preset("smoke").unwrap();
    let read = |file: &str| std::fs::read_to_string(dir.path().join("jobs").join(file)).unwrap();

    let trained: BTreeSet<(String, u64)> = read("3-train.jobs")
        .lines()
        .map(|l| (flag(l, "--algo").unwrap().to_string(), flag(l, "--seed").unwrap().parse().unwrap()))
        .collect();
    let planned: BTreeSet<(String, u64)> =
        ALGORITHMS.iter().flat_map(|a| plan.seeds.iter().map(|s| (a.to_string(), *s))).collect();
    assert_eq!(trained, planned);

    let evaluated: BTreeSet<String> = read("4-evaluate.jobs")
        .lines()
        .filter_map(|l| Some(l.split("/eval/").nth(1)?.split('/').next()?.to_string()))
        .collect();
    let protocols: BTreeSet<String> = plan.protocols().iter().map(|(p, _)| p.folder()).collect();
    assert_eq!(evaluated, protocols);

    let td3_job = read("1-td3.jobs");
    assert_eq!(flag(&td3_job, "--seed"), Some(TD3_TRAINING_RUN_SEED.to_string().as_str()), "{td3_job}");
    let trajectory = read("5-probe.jobs");
    assert!(trajectory.contains(&format!("/{DEPLOYED_METHOD}/seed{}/", plan.seeds[0])), "{trajectory}");
}

#[test]
fn security_permissions_are_the_contracts_publishers() {
    binary("aeris-topic");
    let dir = TempDir::new("one-home-security").unwrap();
    let keystore = dir.path().join("keystore");
    let out = Command::new(workspace_root().join("launch_scripts/security.sh"))
        .args(["--keystore", keystore.to_str().unwrap(), "--uavs", "2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "security.sh: {}", String::from_utf8_lossy(&out.stderr));
    let graph = ["ros_discovery_info", "rt/rosout", "rt/parameter_events", "rq/*", "rr/*"];
    for node in Publisher::fleet(2) {
        let file = keystore.join("enclaves").join(node.enclave().trim_start_matches('/')).join("permissions.xml");
        let xml = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let publish = xml.split("<publish>").nth(1).and_then(|p| p.split("</publish>").next()).unwrap_or_default();
        let topics: BTreeSet<&str> = publish
            .split("<topic>")
            .skip(1)
            .filter_map(|t| t.split("</topic>").next())
            .filter(|t| !graph.contains(t))
            .collect();
        let contract = node.dds_topics(2);
        assert_eq!(topics, contract.iter().map(String::as_str).collect(), "{}", node.enclave());
    }
}

/// Shell words outside comments: what a script says as code.
fn code_words(script: &str) -> BTreeSet<String> {
    script
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .flat_map(|l| l.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).map(str::to_string))
        .collect()
}

#[test]
fn no_launch_script_restates_a_method_or_a_run_seed() {
    let seeds = [LOG_RUN_SEED, EVALUATION_RUN_SEED, TD3_VALIDATION_RUN_SEED];
    let owned: Vec<String> = ALGORITHMS
        .iter()
        .map(|a| a.to_string())
        .chain(seeds.iter().flat_map(|s| [s.to_string(), format!("0x{s:X}"), format!("0x{s:x}")]))
        .collect();
    let scripts = std::fs::read_dir(workspace_root().join("launch_scripts")).unwrap();
    let mut checked = 0;
    for entry in scripts.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "sh")) {
        let words = code_words(&std::fs::read_to_string(entry.path()).unwrap());
        let restated: Vec<&String> = owned.iter().filter(|v| words.contains(*v)).collect();
        assert!(restated.is_empty(), "{} restates {restated:?}: read it from `trainer plan`", entry.path().display());
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} scripts found");
}
