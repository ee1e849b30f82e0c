//! What the report is made of, gathered from a results folder and a runs folder: the evaluations of each
//! protocol, estimates with intervals over seeds, validation scores, training curves and run timings. No
//! formatting here; `super` renders it.

use aeris_learn::evaluation::Evaluation;
use aeris_learn::plan::{parse_evaluation_stem, Protocol};
use aeris_learn::stats::t_interval;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Report order and names: the offline algorithms, then the two references (`aeris_learn::plan`).
/// STAR-CRDT ranks with the preset's ranker (cpu: the world model's slot reward, not the paper's
/// method); its ablation with the paper's IQL critic is its own row and no baseline.
pub(super) static METHODS: std::sync::LazyLock<Vec<(&str, &str)>> =
    std::sync::LazyLock::new(aeris_learn::plan::reported_methods);

pub(super) struct Metric {
    pub(super) name: &'static str,
    pub(super) higher_is_better: bool,
    pub(super) of: fn(&isac::EpisodeReport) -> f64,
}

pub(super) const METRICS: [Metric; 5] = [
    Metric { name: "Ret", higher_is_better: true, of: |r| r.episode_return },
    Metric { name: "Comm", higher_is_better: true, of: |r| r.comm_sum_rate },
    Metric { name: "Pass", higher_is_better: true, of: |r| r.sensing_pass_rate },
    Metric { name: "Margin", higher_is_better: true, of: |r| r.sensing_margin },
    Metric { name: "Coll. risk", higher_is_better: false, of: |r| r.collision_risk },
];

/// Mean and 95% half-width: over seeds (each seed's episode mean) when there are two or more, else over
/// the episodes of the single evaluation.
#[derive(Debug, Clone, Copy)]
pub(super) struct Estimate {
    pub(super) mean: f64,
    pub(super) half_width: f64,
}

pub(super) fn estimate(
    evals: &[Evaluation],
    of: &dyn Fn(&Evaluation) -> f64,
    per_episode: &dyn Fn(&isac::EpisodeReport) -> f64,
) -> Estimate {
    if evals.len() >= 2 {
        let (mean, half_width) = t_interval(&evals.iter().map(of).collect::<Vec<_>>());
        Estimate { mean, half_width }
    } else {
        let values: Vec<f64> = evals.iter().flat_map(|e| e.episodes.iter().map(per_episode)).collect();
        if values.iter().any(|v| !v.is_finite()) {
            // A whole-evaluation figure (the OOD ratio) of a single run: no interval.
            return Estimate { mean: evals.first().map_or(f64::NAN, of), half_width: f64::NAN };
        }
        let (mean, half_width) = t_interval(&values);
        Estimate { mean, half_width }
    }
}

pub(super) fn episode_mean(e: &Evaluation, f: fn(&isac::EpisodeReport) -> f64) -> f64 {
    e.episodes.iter().map(f).sum::<f64>() / e.episodes.len().max(1) as f64
}

/// `<method>_seed<k>.json` / `<method>.json` of one protocol folder.
pub(super) fn load_protocol(dir: &Path) -> Result<BTreeMap<String, Vec<Evaluation>>> {
    let mut out: BTreeMap<String, Vec<(u64, Evaluation)>> = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(BTreeMap::new()) };
    for entry in entries {
        let path = entry?.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        let (method, seed) = parse_evaluation_stem(stem);
        let eval: Evaluation = serde_json::from_str(&std::fs::read_to_string(&path)?)
            .with_context(|| format!("reading {}", path.display()))?;
        out.entry(method).or_default().push((seed.unwrap_or(0), eval));
    }
    Ok(out
        .into_iter()
        .map(|(m, mut v)| {
            v.sort_by_key(|(s, _)| *s);
            (m, v.into_iter().map(|(_, e)| e).collect())
        })
        .collect())
}

/// Estimates by method and metric of one protocol.
pub(super) fn estimates(evals: &BTreeMap<String, Vec<Evaluation>>) -> BTreeMap<String, Vec<Estimate>> {
    METHODS
        .iter()
        .filter_map(|(method, _)| {
            let e = evals.get(*method)?;
            Some((method.to_string(), METRICS.iter().map(|m| estimate(e, &|x| episode_mean(x, m.of), &m.of)).collect()))
        })
        .collect()
}

/// Mean validation score per step over the seeds of each method's runs.
/// (step, log-only validation score) of every row of a run folder's curve.csv (none if it has none).
pub(super) fn validation_scores(run: &Path) -> Vec<(u64, f64)> {
    let Ok(text) = std::fs::read_to_string(run.join("curve.csv")) else { return Vec::new() };
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let mut cells = line.split(',');
            let (step, _, score) = (cells.next()?, cells.next(), cells.next()?);
            Some((step.parse().ok()?, score.parse().ok()?))
        })
        .collect()
}

pub(super) fn training_curves(runs: &Path) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut out = Vec::new();
    for (method, name) in METHODS.iter().filter(|(k, _)| aeris_learn::offline::ALGORITHMS.contains(k)) {
        let mut by_step: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        let Ok(seeds) = std::fs::read_dir(runs.join(method)) else { continue };
        for seed in seeds.flatten() {
            for (step, score) in validation_scores(&seed.path()) {
                by_step.entry(step).or_default().push(score);
            }
        }
        if !by_step.is_empty() {
            out.push((
                name.to_string(),
                by_step.into_iter().map(|(s, v)| (s as f64, v.iter().sum::<f64>() / v.len() as f64)).collect(),
            ));
        }
    }
    out
}

/// Spearman rank correlation, over every trained run, between the log-only IQL score at its last
/// validation and its mean evaluation return: does the diagnostic say anything about the true return?
pub(super) fn validation_score_vs_return(evals: &BTreeMap<String, Vec<Evaluation>>) -> Option<(f64, usize)> {
    let (mut scores, mut returns) = (Vec::new(), Vec::new());
    for method in aeris_learn::offline::ALGORITHMS {
        for eval in evals.get(method).into_iter().flatten() {
            // The evaluated checkpoint sits in its run folder, beside curve.csv.
            let Some(run) = Path::new(&eval.policy).parent() else { continue };
            let Some(&(_, score)) = validation_scores(run).last() else { continue };
            scores.push(score);
            returns.push(episode_mean(eval, METRICS[0].of));
        }
    }
    (scores.len() >= 3).then(|| (aeris_learn::offline::probe::spearman(&scores, &returns), scores.len()))
}

pub(super) fn command_output(program: &str, args: &[&str]) -> String {
    std::process::Command::new(program)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(|| "unknown".into(), |o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// One training run's wall clock, from its summary.json.
pub(super) struct RunTiming {
    pub(super) name: &'static str,
    pub(super) seed: String,
    pub(super) seconds: f64,
    pub(super) steps_per_second: f64,
}

/// Every offline run's timing, in report order and by seed folder within a method.
pub(super) fn run_timings(runs: &Path) -> Vec<RunTiming> {
    let mut out = Vec::new();
    for (method, name) in METHODS.iter().filter(|(k, _)| aeris_learn::offline::ALGORITHMS.contains(k)) {
        let Ok(seeds) = std::fs::read_dir(runs.join(method)) else { continue };
        let mut cells: Vec<RunTiming> = seeds
            .flatten()
            .filter_map(|d| {
                let v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(d.path().join("summary.json")).ok()?).ok()?;
                Some(RunTiming {
                    name,
                    seed: d.file_name().to_string_lossy().to_string(),
                    seconds: v["seconds"].as_f64()?,
                    steps_per_second: v["steps_per_second"].as_f64()?,
                })
            })
            .collect();
        cells.sort_by(|a, b| a.seed.cmp(&b.seed));
        out.extend(cells);
    }
    out
}

/// Where the first two stages left their records: the TD3 run folder and the frozen log's bag.
#[derive(Debug, Default, Clone, Copy)]
pub struct StageInputs<'a> {
    pub td3: Option<&'a Path>,
    pub log: Option<&'a Path>,
}

/// Seconds between the first and the last timestamped line of a tracing log (RFC 3339 first field).
pub(super) fn log_span_seconds(path: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(path).ok()?;
    let stamps: Vec<_> =
        text.lines().filter_map(|l| chrono::DateTime::parse_from_rfc3339(l.split_whitespace().next()?).ok()).collect();
    let (first, last) = (stamps.first()?, stamps.last()?);
    Some((*last - *first).num_microseconds()? as f64 * 1e-6)
}

/// Evaluations of the scale protocols, `RESULTS/eval/scale_m<M>`, by M.
pub(super) fn load_scale(results: &Path) -> Result<BTreeMap<usize, BTreeMap<String, Vec<Evaluation>>>> {
    let mut scale = BTreeMap::new();
    for (name, path) in eval_folders(results) {
        if let Some(Protocol::Scale(m)) = Protocol::parse(&name) {
            scale.insert(m, load_protocol(&path)?);
        }
    }
    Ok(scale)
}

/// Evaluations on road scenes, `RESULTS/eval/road_<scene>_m<M>`, by M and scene.
pub(super) type RoadEvaluations = BTreeMap<usize, BTreeMap<String, BTreeMap<String, Vec<Evaluation>>>>;

pub(super) fn load_roads(results: &Path) -> Result<RoadEvaluations> {
    let mut roads = RoadEvaluations::new();
    for (name, path) in eval_folders(results) {
        if let Some(Protocol::Road { scene, uavs }) = Protocol::parse(&name) {
            roads.entry(uavs).or_default().insert(scene, load_protocol(&path)?);
        }
    }
    Ok(roads)
}

/// The protocol folders under `RESULTS/eval`, by name.
pub(super) fn eval_folders(results: &Path) -> Vec<(String, std::path::PathBuf)> {
    let Ok(entries) = std::fs::read_dir(results.join("eval")) else { return Vec::new() };
    entries.flatten().map(|e| (e.file_name().to_string_lossy().to_string(), e.path())).collect()
}
