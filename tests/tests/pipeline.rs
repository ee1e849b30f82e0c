//! `pipeline.sh --preset smoke` end to end: TD3 → a log through the node graph → eight offline methods ×
//! two seeds → evaluation (random mobility with the support test, scale M = 3..8, the three road scenes at
//! M = 3 and 6) at the last checkpoints → a report with every method, the critic probe, the road table and
//! the road trajectory plot; run again, it redoes nothing. Then the same protocol as job files: Slurm arrays
//! that name every job once, and GNU parallel with 2 jobs at a time reporting the sequential run's tables.

use aeris_sitl::*;
use std::process::Command;
use std::time::Duration;

#[test]
fn smoke_pipeline_runs_end_to_end_and_reports_every_method() {
    let _lock = fleet_lock();
    let _ = binary("trainer"); // builds every binary once
    let dir = TempDir::new("pipeline").unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    let args = [
        "--preset",
        "smoke",
        "--results",
        &p("results"),
        "--runs",
        &p("runs"),
        "--log",
        &p("log"),
        "--td3",
        &p("td3"),
        "--no-build",
        "--parallel",
        "1",
    ];
    let run = |label: &str| run_logged(dir.path(), label, workspace_root().join("launch_scripts/pipeline.sh"), &args);
    run("first");
    let report = std::fs::read_to_string(dir.path().join("results/REPORT.md")).unwrap();
    for method in [
        "STAR-CRDT",
        "STAR-CRDT (IQL critic)",
        "CRDT",
        "DT",
        "BC",
        "BC on beam labels",
        "TD3+BC",
        "CRR",
        "OMIGA",
        "OMAR",
        "TD3 (behavior)",
        "TD3 + local beam optimizer (reference)",
        "Heuristic + local beam optimizer (reference)",
        "TD3 + global-state beam oracle (reference)",
        "Heuristic (reference)",
    ] {
        assert!(report.contains(&format!("| {method} | ")), "{method} missing from the report:\n{report}");
    }
    for section in [
        "## Random mobility, M = 3",
        "### STAR-CRDT against the strongest baseline",
        "## Support diagnostics",
        "## System scale",
        "## Training curves",
        "## Stage times",
        "## Behavior controller (TD3)",
        "Selection (episodes 0..2 of TD3's validation run seed",
        "on episodes no checkpoint was picked on, validation episodes 2..4: TD3 ",
        "## Zero-shot road-map deployment",
        "### M = 6",
        "| kotka_sparse | Ret ↑ |",
        "road trajectory",
        "## Critic probe",
        "### Paired, per seed",
        "| STAR-CRDT − TD3+BC |",
        "| STAR-CRDT − STAR-CRDT (IQL critic) |",
        "STAR-CRDT's teacher takes a_i* from the log's beam labels",
        "| STAR-CRDT − BC on beam labels |",
        "## Beam headroom (log data only)",
        "| method | runs | captured share of the headroom |",
        "Spearman",
        "| star_crdt/seed1, run critic |",
    ] {
        assert!(report.contains(section), "{section} missing:\n{report}");
    }
    // The compute table comes from the stages' own records, so a resumed pipeline still shows it.
    for row in [
        "| 1 TD3 behavior controller | 1 run |",
        "| 2 frozen log (collect.sh) | 1 fleet over DDS |",
        "| 3 offline training, seed1 | 10 runs |",
        "| 3 offline training, seed2 | 10 runs |",
        "| 4 evaluation, random_m3 | 25 evaluations |",
        "| 4 evaluation, road scenes | 132 evaluations |",
    ] {
        assert!(report.contains(row), "{row} missing:\n{report}");
    }
    for plot in ["random_m3_metrics", "ood_vs_violation", "training_curves", "scale_metrics", "road_trajectory"] {
        assert!(dir.path().join(format!("results/plots/{plot}.png")).exists(), "{plot}.png");
    }
    let protocols: Vec<String> = ["random_m3", "scale_m3", "scale_m4", "scale_m5", "scale_m6", "scale_m8"]
        .iter()
        .map(|s| s.to_string())
        .chain(
            ["helsinki_grid", "kotka_corridor", "kotka_sparse"]
                .iter()
                .flat_map(|s| [format!("road_{s}_m3"), format!("road_{s}_m6")]),
        )
        .collect();
    let evaluations = protocols
        .iter()
        .map(|d| {
            std::fs::read_dir(dir.path().join("results/eval").join(d))
                .unwrap()
                .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "json"))
                .count()
        })
        .sum::<usize>();
    assert_eq!(
        evaluations,
        12 * (10 * 2 + 2) + 3,
        "10 methods × 2 seeds + TD3 + heuristic per protocol, and the 3 beam references on random_m3"
    );
    // The pre-registered rule: every method is evaluated at its last checkpoint.
    let star = std::fs::read_to_string(dir.path().join("results/eval/random_m3/star_crdt_seed1.json")).unwrap();
    assert!(star.contains("star_crdt/seed1/last.safetensors"), "{star}");

    // Resumed: every stage is found done.
    let second = run("second");
    for stage in [
        "1 TD3 behavior controller: already done",
        "2 frozen logs (collect.sh): already done",
        "2c beam labels and the log's headroom: already done",
        "3 offline training: already done",
        "4 evaluation: already done",
        "4b captured beam headroom: already done",
        "5 critic probe and road trajectory: already done",
    ] {
        assert!(second.contains(stage), "{stage}:\n{second}");
    }

    // The same protocol as job files: first as Slurm arrays (checked, not submitted: no cluster here), then
    // run stage by stage through GNU parallel with 2 jobs at a time into fresh folders.
    let p2 = |s: &str| dir.path().join("jobs_run").join(s).display().to_string();
    let (results2, runs2, log2, td3_2) = (p2("results"), p2("runs"), p2("log"), p2("td3"));
    let base =
        ["--preset", "smoke", "--results", &results2, "--runs", &runs2, "--log", &log2, "--td3", &td3_2, "--no-build"];
    let pipeline = workspace_root().join("launch_scripts/pipeline.sh");
    let slurm = dir.path().join("slurm");
    run_logged(dir.path(), "slurm", pipeline.clone(), &[&base[..], &["--slurm", slurm.to_str().unwrap()]].concat());
    let mut job_lines = Vec::new();
    for entry in std::fs::read_dir(&slurm).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|x| x == "sbatch") {
            let check = Command::new("bash").arg("-n").arg(&path).status().unwrap();
            assert!(check.success(), "{} does not parse", path.display());
            let text = std::fs::read_to_string(&path).unwrap();
            let jobs = std::fs::read_to_string(path.with_extension("jobs")).unwrap();
            let count = jobs.lines().filter(|l| !l.is_empty()).count();
            assert!(text.contains(&format!("#SBATCH --array=1-{count}\n")), "{}: array of {count}", path.display());
            job_lines.extend(jobs.lines().map(str::to_string));
        }
    }
    let unique: std::collections::BTreeSet<&String> = job_lines.iter().collect();
    // TD3, the log, its beam labels, 10 methods × 2 seeds of training, 12 settings × (20 runs, TD3, the
    // heuristic) + 3 beam references of evaluation, the captured headroom, the probe, the trajectory and
    // the report.
    let expected = 1 + 1 + 1 + 10 * 2 + (12 * (10 * 2 + 2) + 3) + 1 + 2 + 1;
    assert_eq!((job_lines.len(), unique.len()), (expected, job_lines.len()), "every job once");
    assert!(std::fs::read_to_string(slurm.join("submit.sh")).unwrap().contains("--dependency=afterok:"));

    let jobs = dir.path().join("jobs");
    run_logged(dir.path(), "jobs", pipeline, &[&base[..], &["--jobs", jobs.to_str().unwrap()]].concat());
    run_logged(dir.path(), "parallel", jobs.join("run.sh"), &["-j", "2"]);
    // Stage by stage, so a difference names where the two runs parted.
    let first = dir.path();
    let second = dir.path().join("jobs_run");
    let same_bytes = |rel: &str| std::fs::read(first.join(rel)).ok() == std::fs::read(second.join(rel)).ok();
    assert!(same_bytes("td3/td3_best.safetensors"), "stage 1: the TD3 checkpoints differ");
    assert!(same_bytes("log.run/metrics.jsonl"), "stage 2: the log fleets' episode metrics differ");
    let digest = |log: &std::path::Path| {
        let out = Command::new(binary("trainer")).arg("inspect").arg(log).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        text.lines().find(|l| l.starts_with("dataset digest")).map(str::to_string).unwrap_or(text)
    };
    let (digest1, digest2) = (digest(&first.join("log")), digest(&second.join("log")));
    assert_eq!(digest1, digest2, "stage 2: the same flights were recorded into different datasets");
    let runs: Vec<String> = aeris_learn::offline::ALGORITHMS
        .iter()
        .flat_map(|a| [1, 2].map(|s| format!("runs/{a}/seed{s}/last.safetensors")))
        .collect();
    let differing_runs: Vec<&String> = runs.iter().filter(|r| !same_bytes(r)).collect();
    assert!(differing_runs.is_empty(), "stage 3: trained from the same log, these runs differ: {differing_runs:?}");
    let sequential = report_tables(&std::fs::read_to_string(dir.path().join("results/REPORT.md")).unwrap());
    // The second run's folders are the first's under jobs_run/.
    let parallel = std::fs::read_to_string(dir.path().join("jobs_run/results/REPORT.md")).unwrap();
    let parallel = report_tables(&parallel.replace("jobs_run/", ""));
    assert!(sequential.len() > 100, "tables found: {}", sequential.len());
    let differing: Vec<_> = sequential.iter().zip(&parallel).filter(|(a, b)| a != b).take(5).collect();
    assert!(
        sequential.len() == parallel.len() && differing.is_empty(),
        "the job files with parallel -j 2 must report what the sequential run did: {} vs {} rows, first differing \
         {differing:#?}",
        sequential.len(),
        parallel.len()
    );
}

/// Runs `program ARGS` to success within 15 minutes, its output in DIR/LABEL.log, and returns that output.
fn run_logged(dir: &std::path::Path, label: &str, program: std::path::PathBuf, args: &[&str]) -> String {
    let log = dir.join(format!("{label}.log"));
    let file = std::fs::File::create(&log).unwrap();
    let mut cmd = Command::new(program);
    cmd.args(args).env("ROS_DOMAIN_ID", unique_domain().to_string()).stdout(file.try_clone().unwrap()).stderr(file);
    let mut child = ChildGuard::spawn(label, &mut cmd).unwrap();
    let status = child.wait_for(Duration::from_secs(900)).unwrap();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(status.success(), "{label}: {text}");
    text
}

/// The report's table rows outside the sections that time this machine (stage times, training time).
fn report_tables(report: &str) -> Vec<String> {
    let mut rows = Vec::new();
    let mut timed = false;
    for line in report.lines() {
        if line.starts_with("## ") {
            timed = line.contains("(this machine)");
        }
        if !timed && line.starts_with('|') {
            rows.push(line.to_string());
        }
    }
    rows
}
