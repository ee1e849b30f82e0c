//! `pipeline.sh --preset smoke` end to end: TD3 → a log through the node graph → eight offline methods ×
//! two seeds → evaluation (random mobility with the support test, scale M = 3..8, the three road scenes at
//! M = 3 and 6) at the last checkpoints → a report with every method, the critic probe, the road table and
//! the road trajectory plot; run again, it redoes nothing.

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
    ];
    let run = |label: &str| {
        let log = dir.path().join(format!("{label}.log"));
        let mut cmd = Command::new(workspace_root().join("launch_scripts/pipeline.sh"));
        let file = std::fs::File::create(&log).unwrap();
        cmd.args(args).env("ROS_DOMAIN_ID", unique_domain().to_string()).stdout(file.try_clone().unwrap()).stderr(file);
        let mut child = ChildGuard::spawn("pipeline", &mut cmd).unwrap();
        let status = child.wait_for(Duration::from_secs(900)).unwrap();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(status.success(), "{label}: {text}");
        text
    };
    run("first");
    let report = std::fs::read_to_string(dir.path().join("results/REPORT.md")).unwrap();
    for method in
        ["STAR-CRDT", "CRDT", "DT", "BC", "TD3+BC", "CRR", "OMIGA", "OMAR", "TD3 (behavior)", "Heuristic (reference)"]
    {
        assert!(report.contains(&format!("| {method} | ")), "{method} missing from the report:\n{report}");
    }
    for section in [
        "## Random mobility, M = 3",
        "### STAR-CRDT against the strongest baseline",
        "## Support diagnostics",
        "## System scale",
        "## Training curves",
        "## Stage times",
        "## Zero-shot road-map deployment",
        "### M = 6",
        "| kotka_sparse | Ret ↑ |",
        "road trajectory",
        "## Critic probe",
        "### Paired, per seed",
        "| STAR-CRDT − TD3+BC |",
        "Spearman",
        "| star_crdt/seed1, run critic |",
    ] {
        assert!(report.contains(section), "{section} missing:\n{report}");
    }
    // The compute table comes from the stages' own records, so a resumed pipeline still shows it.
    for row in [
        "| 1 TD3 behavior controller | 1 run |",
        "| 2 frozen log (collect.sh) | 1 fleet over DDS |",
        "| 3 offline training, seed1 | 8 runs |",
        "| 3 offline training, seed2 | 8 runs |",
        "| 4 evaluation, random_m3 | 18 evaluations |",
        "| 4 evaluation, road scenes | 108 evaluations |",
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
    assert_eq!(evaluations, 12 * (8 * 2 + 2), "8 methods × 2 seeds + TD3 + heuristic per protocol");
    // The pre-registered rule: every method is evaluated at its last checkpoint.
    let star = std::fs::read_to_string(dir.path().join("results/eval/random_m3/star_crdt_seed1.json")).unwrap();
    assert!(star.contains("star_crdt/seed1/last.safetensors"), "{star}");

    // Resumed: every stage is found done.
    let second = run("second");
    for stage in [
        "1 TD3 behavior controller: already done",
        "2 frozen log (collect.sh): already done",
        "3 offline training: already done",
        "3b critic probe: already done",
        "4 evaluation: already done",
    ] {
        assert!(second.contains(stage), "{stage}:\n{second}");
    }
}
