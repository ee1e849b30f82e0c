//! `trainer report`: REPORT.md and its plots from a pipeline's results folder — the paper's tables (best
//! and second best marked), STAR-CRDT's relative improvement over the strongest baseline per metric,
//! support diagnostics, system scale, training curves, stage times, commands and versions.
//!
//! Layout read: `RESULTS/eval/random_m3/<method>_seed<k>.json` (offline methods) and `<method>.json`
//! (TD3, heuristic), `RESULTS/eval/scale_m<M>/...`, `RESULTS/eval/road_<scene>_m<M>/...`,
//! `RESULTS/plots/road_trajectory.png` (drawn by the pipeline), `RESULTS/stage_times.tsv`, `RESULTS/commands.txt`,
//! `RESULTS/DISCUSSION.md` (hand-written, included when present), `RUNS/<method>/seed<k>/curve.csv`.
//!
//! `data` gathers what the report is made of; this module renders it (markdown tables and plots).

mod data;

use crate::plot::{bar_panels, line_panels, line_plot, scatter, Bar, Series};
use aeris_learn::evaluation::Evaluation;
use aeris_learn::plan::{display_name, is_reference, Protocol};
use aeris_learn::stats::t_interval;
use anyhow::Result;
pub use data::StageInputs;
use data::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A method's name and its (x, y) points.
type NamedLine = (String, Vec<(f64, f64)>);

fn fmt(e: &Estimate) -> String {
    if e.half_width.is_finite() {
        format!("{:.3} ± {:.3}", e.mean, e.half_width)
    } else {
        format!("{:.3}", e.mean)
    }
}

/// The paper-form table of one protocol; returns the markdown and the estimates by method and metric.
fn metric_table(evals: &BTreeMap<String, Vec<Evaluation>>) -> (String, BTreeMap<String, Vec<Estimate>>) {
    let est = estimates(evals);
    let marks = rank_marks(&est);
    let mut md = String::from(
        "| method | seeds | Ret ↑ | Comm ↑ | Pass ↑ | Margin ↑ | Coll. risk ↓ |\n|---|---|---|---|---|---|---|\n",
    );
    for &(method, name) in METHODS.iter() {
        let Some(row) = est.get(method) else { continue };
        let seeds = evals[method].len();
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(mi, e)| {
                let m = marks.get(&(mi, method.to_string())).copied().unwrap_or("");
                format!("{m}{}{m}", fmt(e))
            })
            .collect();
        let _ = writeln!(md, "| {name} | {seeds} | {} |", cells.join(" | "));
    }
    let seeds = evals
        .iter()
        .filter(|(k, _)| aeris_learn::offline::ALGORITHMS.contains(&k.as_str()))
        .map(|(_, v)| v.len())
        .max()
        .unwrap_or(0);
    if seeds >= 2 {
        md.push_str("\n**bold** best, _italic_ second best (the references are not ranked). ± is the 95% \
            t-interval over training seeds (each seed's mean over the evaluation episodes); for single policies (TD3, heuristic) it is over episodes.\n");
    } else {
        md.push_str("\n**bold** best, _italic_ second best (the references are not ranked). One training seed \
            so far: ± is the 95% t-interval over the evaluation episodes, which says nothing about the spread between training seeds.\n");
    }
    (md, est)
}

/// Best (`**`) and second best (`_`) per metric index among the compared methods (the references, the
/// heuristic and the beam optimizers, are not ranked).
fn rank_marks(est: &BTreeMap<String, Vec<Estimate>>) -> BTreeMap<(usize, String), &'static str> {
    let ranked: Vec<&str> =
        METHODS.iter().map(|(k, _)| *k).filter(|k| !is_reference(k) && est.contains_key(*k)).collect();
    let mut marks = BTreeMap::new();
    for (mi, metric) in METRICS.iter().enumerate() {
        let mut order = ranked.clone();
        order.sort_by(|a, b| {
            let (x, y) = (est[*a][mi].mean, est[*b][mi].mean);
            if metric.higher_is_better {
                y.total_cmp(&x)
            } else {
                x.total_cmp(&y)
            }
        });
        for (place, mark) in order.iter().zip(["**", "_"]) {
            marks.insert((mi, place.to_string()), mark);
        }
    }
    marks
}

/// The paper's Table II form for the road scenes at one fleet size: a row per scene and metric, a column
/// per method; and how often STAR-CRDT is best / top two.
fn road_table(scenes: &BTreeMap<String, BTreeMap<String, Vec<Evaluation>>>) -> String {
    let methods: Vec<(&str, &str)> = METHODS
        .iter()
        .copied()
        .filter(|(k, _)| !is_reference(k) && scenes.values().any(|p| p.contains_key(*k)))
        .collect();
    let mut md = format!(
        "| scene | metric | {} |\n|---|---|{}\n",
        methods.iter().map(|(_, n)| short(n)).collect::<Vec<_>>().join(" | "),
        "---|".repeat(methods.len())
    );
    let (mut rows, mut best, mut top_two, mut best_return) = (0, 0, 0, 0);
    for (scene, evals) in scenes {
        let est = estimates(evals);
        let marks = rank_marks(&est);
        for (mi, metric) in METRICS.iter().enumerate() {
            let cells: Vec<String> = methods
                .iter()
                .map(|(k, _)| match est.get(*k) {
                    Some(e) => {
                        let m = marks.get(&(mi, k.to_string())).copied().unwrap_or("");
                        format!("{m}{}{m}", fmt(&e[mi]))
                    }
                    None => "–".into(),
                })
                .collect();
            let arrow = if metric.higher_is_better { "↑" } else { "↓" };
            let _ = writeln!(md, "| {scene} | {} {arrow} | {} |", metric.name, cells.join(" | "));
            rows += 1;
            match marks.get(&(mi, "star_crdt".to_string())).copied() {
                Some("**") => {
                    best += 1;
                    top_two += 1;
                    best_return += usize::from(mi == 0);
                }
                Some("_") => top_two += 1,
                _ => {}
            }
        }
    }
    let _ = writeln!(
        md,
        "\nSTAR-CRDT: best return in {best_return} of {} scenes; best in {best} of {rows} metric \
        rows, top two in {top_two}.\n",
        scenes.len()
    );
    md
}

/// STAR-CRDT's own variants, paired against it but no baselines: the ablation with the paper's teacher
/// and BC on the same beam labels.
fn is_companion(method: &str) -> bool {
    matches!(method, "star_crdt" | "star_crdt_iql" | "bc_labels")
}

fn improvements(est: &BTreeMap<String, Vec<Estimate>>) -> String {
    let Some(star) = est.get("star_crdt") else { return "STAR-CRDT was not evaluated.\n".into() };
    let mut md = String::from(
        "| metric | STAR-CRDT | strongest baseline | its value | relative improvement | \
        intervals overlap |\n|---|---|---|---|---|---|\n",
    );
    for (mi, metric) in METRICS.iter().enumerate() {
        let baselines =
            METHODS.iter().map(|(k, _)| *k).filter(|k| !is_companion(k) && !is_reference(k) && est.contains_key(*k));
        let best = baselines.max_by(|a, b| {
            let (x, y) = (est[*a][mi].mean, est[*b][mi].mean);
            if metric.higher_is_better {
                x.total_cmp(&y)
            } else {
                y.total_cmp(&x)
            }
        });
        let Some(best) = best else { continue };
        let (s, b) = (star[mi], est[best][mi]);
        let difference = if metric.higher_is_better { s.mean - b.mean } else { b.mean - s.mean };
        // Relative to a baseline of (about) zero, as a collision risk of 0 is, the ratio means nothing.
        let gain = if b.mean.abs() < 1e-6 {
            format!("– (baseline 0; difference {difference:+.3})")
        } else {
            format!("{:+.1}%", 100.0 * difference / b.mean.abs())
        };
        let overlap = if s.half_width.is_finite() && b.half_width.is_finite() {
            if (s.mean - b.mean).abs() <= s.half_width + b.half_width {
                "yes"
            } else {
                "no"
            }
        } else {
            "–"
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {gain} | {overlap} |",
            metric.name,
            fmt(&s),
            display_name(best),
            fmt(&b)
        );
    }
    md.push_str(
        "\nRelative improvement: (STAR-CRDT − best baseline) / |best baseline| per metric, sign flipped for \
        Coll. risk (lower is better); the strongest baseline is the best other learned method on that metric, TD3 \
        included; STAR-CRDT's own companions (its IQL-critic ablation, BC on its beam labels) and the references \
        are no baselines.\n",
    );
    md
}

fn bars(evals: &BTreeMap<String, Vec<Evaluation>>, est: &BTreeMap<String, Vec<Estimate>>) -> Vec<(String, Vec<Bar>)> {
    METRICS
        .iter()
        .enumerate()
        .map(|(mi, m)| {
            let bars = METHODS
                .iter()
                .filter(|(k, _)| evals.contains_key(*k))
                .map(|(k, name)| Bar { label: short(name), mean: est[*k][mi].mean, half_width: est[*k][mi].half_width })
                .collect();
            (format!("{}{}", m.name, if m.higher_is_better { " ↑" } else { " ↓" }), bars)
        })
        .collect()
}

/// Where the STAR-CRDT row's teacher took a_i* from, from the first run's saved config: the reader must
/// know when it is the world model's slot reward (a ranker or the labels), which is not the paper's method.
fn star_crdt_teacher(runs: &Path) -> String {
    let first = std::fs::read_dir(runs.join("star_crdt")).ok().and_then(|dir| {
        let mut seeds: Vec<_> = dir.flatten().map(|e| e.path()).filter(|p| p.join("state").is_dir()).collect();
        seeds.sort();
        seeds.into_iter().next()
    });
    let Some(Ok((_, cfg))) = first.map(|run| aeris_learn::offline::read_run(&run)) else { return String::new() };
    let star = &cfg.star_crdt;
    if star.teacher == aeris_learn::offline::config::TeacherSource::Labels {
        return format!(
            "\nSTAR-CRDT's teacher takes a_i* from the log's beam labels: every slot's best beams for its logged \
            movement at its logged end-of-slot geometry, from the ISAC world model's exact slot reward (part of the \
            problem, not the paper's method), trusted as an exact ranker (τ_max {} → {}, {} the distance from the \
            logged beams). BC on beam labels reads the same labels; STAR-CRDT (IQL critic) is the paper's teacher.\n",
            star.tau_max_start,
            star.tau_max_end,
            if star.anchor_trust { "decaying with" } else { "not decaying with" }
        );
    }
    let ranker = star.ranker;
    let note = if ranker == aeris_learn::offline::ranker::RankerKind::SlotReward {
        ": the ISAC world model's exact slot reward at the logged end-of-slot geometry, part of the problem \
        but not the paper's method; STAR-CRDT (IQL critic) is the paper's ranker"
    } else {
        ""
    };
    format!("\nSTAR-CRDT's candidates are ranked by {}{note}.\n", ranker.label())
}

/// STAR-CRDT against `other`, seed by seed on the same evaluation episodes: per metric the mean paired
/// difference (STAR-CRDT − other; for a single-policy reference such as TD3, each STAR-CRDT seed against it)
/// with its 95% t-interval over seeds, and on how many seeds STAR-CRDT is better.
fn paired_comparison(evals: &BTreeMap<String, Vec<Evaluation>>, other: &str) -> Option<String> {
    let star = evals.get("star_crdt")?;
    let them = evals.get(other)?;
    let pairs: Vec<(&Evaluation, &Evaluation)> =
        if them.len() == 1 { star.iter().map(|s| (s, &them[0])).collect() } else { star.iter().zip(them).collect() };
    if pairs.is_empty() {
        return None;
    }
    let mut md = format!(
        "| STAR-CRDT − {} | mean difference ± 95% | seeds where STAR-CRDT is better |\n|---|---|---|\n",
        display_name(other)
    );
    for metric in &METRICS {
        let diffs: Vec<f64> =
            pairs.iter().map(|(a, b)| episode_mean(a, metric.of) - episode_mean(b, metric.of)).collect();
        let better = diffs.iter().filter(|d| if metric.higher_is_better { **d > 0.0 } else { **d < 0.0 }).count();
        let (mean, half) = t_interval(&diffs);
        let _ = writeln!(
            md,
            "| {} | {} | {better} of {} |",
            metric.name,
            fmt(&Estimate { mean, half_width: half }),
            diffs.len()
        );
    }
    Some(md)
}

/// The compute each stage took, summed from what the stage left behind, so that a resumed pipeline
/// (which finds work done and times nothing) still reports what the work cost.
fn compute_by_stage(results: &Path, timings: &[RunTiming], inputs: StageInputs) -> Result<String> {
    let mut rows = String::new();
    let td3_seconds = inputs.td3.and_then(|dir| {
        let text = std::fs::read_to_string(dir.join("curve.csv")).ok()?;
        let column = text.lines().next()?.split(',').position(|c| c == "seconds")?;
        text.lines().last()?.split(',').nth(column)?.parse::<f64>().ok()
    });
    if let Some(s) = td3_seconds {
        let _ = writeln!(rows, "| 1 TD3 behavior controller | 1 run | {s:.0} | training loop (its curve.csv) |");
    }
    let recorded = inputs.log.and_then(|bag| log_span_seconds(&bag.with_extension("run").join("recorder.log")));
    if let Some(s) = recorded {
        let _ =
            writeln!(rows, "| 2 frozen log (collect.sh) | 1 fleet over DDS | {s:.1} | recorder's first to last line |");
    }
    let mut by_seed: BTreeMap<&str, (usize, f64)> = BTreeMap::new();
    for run in timings {
        let cell = by_seed.entry(run.seed.as_str()).or_default();
        cell.0 += 1;
        cell.1 += run.seconds;
    }
    for (seed, (n, s)) in &by_seed {
        let _ = writeln!(rows, "| 3 offline training, {seed} | {n} runs | {s:.0} | sum of the runs' training loops |");
    }
    let mut by_protocol: BTreeMap<String, (usize, f64)> = BTreeMap::new();
    for (name, path) in eval_folders(results) {
        let group = match Protocol::parse(&name) {
            Some(Protocol::Scale(_)) => "scale".to_string(),
            Some(Protocol::Road { .. }) => "road scenes".to_string(),
            _ => name,
        };
        for evaluation in load_protocol(&path)?.values().flatten() {
            let cell = by_protocol.entry(group.clone()).or_default();
            cell.0 += 1;
            cell.1 += evaluation.seconds;
        }
    }
    for (group, (n, s)) in &by_protocol {
        let _ = writeln!(rows, "| 4 evaluation, {group} | {n} evaluations | {s:.0} | sum of the evaluations |");
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    Ok(format!(
        "Compute per stage, summed from the stages' own records (jobs that ran side by side on the 2 cores add up to \
            more than the wall clock):\n\n| stage | work | seconds | from |\n|---|---|---|---|\n{rows}\n"
    ))
}

/// The behavior controller against its pre-registered target, from what `trainer td3` left in its folder.
fn behavior_controller(td3: &Path) -> Result<String> {
    let v = aeris_learn::td3::Td3Validation::load(td3)?;
    let (selection, confirmation) = (&v.selection, &v.confirmation);
    let verdict = if selection.td3_return >= selection.heuristic_return { "met" } else { "**not met**" };
    Ok(format!(
        "## Behavior controller (TD3)\n\nPre-registered target: TD3's best validation return reaches the \
            heuristic's on the same validation episodes. Selection (episodes {}..{} of TD3's validation run seed, \
            checkpoint at {} slots): TD3 {:.2}, heuristic {:.2}, {verdict}. The pick itself biases that upward; \
            on episodes no checkpoint was picked on, {}.\n\n",
        selection.episodes[0],
        selection.episodes[1],
        selection.checkpoint_slots.map_or("?".into(), |s| s.to_string()),
        selection.td3_return,
        selection.heuristic_return,
        confirmation.summary(),
    ))
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// `results/<preset>`
    #[arg(long)]
    results: PathBuf,
    /// The training runs (`results/local/<preset>/runs`).
    #[arg(long)]
    runs: PathBuf,
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
    /// The TD3 run folder (its training time goes into the stage table, its validation.json into the
    /// behavior-controller section).
    #[arg(long)]
    td3: Option<PathBuf>,
    /// The frozen log's bag (its recording time goes into the stage table).
    #[arg(long)]
    log: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let inputs = StageInputs { td3: args.td3.as_deref(), log: args.log.as_deref() };
    println!("{}", write(&args.results, &args.runs, &args.preset, inputs)?.display());
    Ok(())
}

fn write(results: &Path, runs: &Path, preset: &str, inputs: StageInputs) -> Result<PathBuf> {
    let plots = results.join("plots");
    std::fs::create_dir_all(&plots)?;
    let timings = run_timings(runs);
    let mut md = format!(
        "# AERIS-rs results, `{preset}` preset\n\nGenerated by `trainer report` from `{}` (training runs in `{}`).\n\n",
        relative(results).display(),
        relative(runs).display()
    );
    md.push_str(&stage_times(results, &timings, inputs)?);
    if let Some(td3) = inputs.td3 {
        md.push_str(&behavior_controller(td3)?);
    }
    md.push_str(&random_mobility(results, runs, &plots)?);
    md.push_str(&beam_headroom(results));
    md.push_str(&training_times(&timings));
    md.push_str(&training_curves_section(runs, &plots)?);
    md.push_str(&critic_probe(results));
    md.push_str(&system_scale(results, &plots)?);
    md.push_str(&road_deployment(results)?);
    md.push_str(&provenance(results));
    let path = results.join("REPORT.md");
    std::fs::write(&path, md)?;
    Ok(path)
}

/// `path` relative to the working directory where it lies under it (a report names no machine's folders).
fn relative(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    std::env::current_dir()
        .ok()
        .and_then(|cwd| absolute.strip_prefix(cwd).ok().map(Path::to_path_buf))
        .unwrap_or_else(|| path.to_path_buf())
}

/// The log's beam headroom (`headroom_log.json`) and the share of it each method's runs capture on their
/// held-out log episodes (`headroom.json`), from `trainer headroom`.
fn beam_headroom(results: &Path) -> String {
    use crate::headroom_cmd::HeadroomReport;
    let read = |name: &str| -> Option<HeadroomReport> {
        serde_json::from_str(&std::fs::read_to_string(results.join(name)).ok()?).ok()
    };
    let mut md = String::from("## Beam headroom (log data only)\n\n");
    let Some(log) = read("headroom_log.json") else {
        md.push_str("No headroom_log.json (`trainer headroom --bag LOG`).\n\n");
        return md;
    };
    let _ = writeln!(
        md,
        "Beams move nothing, so with the log's movement replayed slot rewards add up exactly. Over the log's {} \
        episodes ({} of {} slots labelled; the world model's exact slot reward at each logged end-of-slot \
        geometry): logged beams {:.2} per episode; every UAV's best response to the others' logged beams {:.2} \
        ({} paired); after the joint polish (the beam labels) {:.2} ({} paired, {:+.1}%). Search: grid {} per \
        dimension, compass from {} halved {} times, {} polish rounds; {:.0} s to label the log.\n",
        log.episodes,
        log.labelled_slots,
        log.slots,
        log.logged_return,
        log.best_response_return,
        log.best_response_gain,
        log.label_return,
        log.headroom,
        100.0 * log.headroom.mean / log.logged_return.abs().max(1e-9),
        log.search.grid,
        log.search.refine_step,
        log.search.refine_halvings,
        log.search.polish_rounds,
        log.label_seconds
    );
    let Some(runs) = read("headroom.json") else {
        md.push_str("No headroom.json yet (the captured shares).\n\n");
        return md;
    };
    md.push_str(
        "Captured: Σ(policy − logged) / Σ(labels − logged) with the policy's beams at the log's states (its own \
        movement not flown), on the log episodes each run's training held out; ± 95% t over seeds.\n\n\
        | method | runs | captured share of the headroom | return gain over the logged beams |\n|---|---|---|---|\n",
    );
    let mut by_method: BTreeMap<String, Vec<&crate::headroom_cmd::PolicyHeadroom>> = BTreeMap::new();
    for p in &runs.policies {
        by_method.entry(aeris_learn::plan::parse_evaluation_stem(&p.name).0).or_default().push(p);
    }
    for &(method, name) in METHODS.iter() {
        let Some(rows) = by_method.get(method) else { continue };
        let (share, share_half) = t_interval(&rows.iter().map(|p| p.captured).collect::<Vec<_>>());
        let (gain, gain_half) = t_interval(&rows.iter().map(|p| p.policy_return - p.logged_return).collect::<Vec<_>>());
        let interval = |m: f64, h: f64, scale: f64| {
            if h.is_finite() {
                format!("{:.1} ± {:.1}", m * scale, h * scale)
            } else {
                format!("{:.1}", m * scale)
            }
        };
        let _ = writeln!(
            md,
            "| {name} | {} | {}% | {} |",
            rows.len(),
            interval(share, share_half, 100.0),
            interval(gain, gain_half, 1.0)
        );
    }
    md.push('\n');
    md
}

fn stage_times(results: &Path, timings: &[RunTiming], inputs: StageInputs) -> Result<String> {
    let mut md = String::from("## Stage times (this machine)\n\n");
    md.push_str(&compute_by_stage(results, timings, inputs)?);
    match std::fs::read_to_string(results.join("stage_times.tsv")) {
        Ok(text) => {
            md.push_str(
                "Pipeline calls, in order (wall clock of each stage in each call):\n\n| stage | seconds | \
                status |\n|---|---|---|\n",
            );
            for line in text.lines().filter(|l| !l.trim().is_empty()) {
                let cells: Vec<&str> = line.split('\t').collect();
                let _ = writeln!(md, "| {} |", cells.join(" | "));
            }
            md.push_str(
                "\nA stage a resumed pipeline found finished is listed with the time of the call that found \
                it so; earlier calls' lines stay above it.\n\n",
            );
        }
        Err(_) => md.push_str("No stage_times.tsv.\n\n"),
    }
    Ok(md)
}

/// The paper's main table (random mobility, M = 3), STAR-CRDT against the strongest baseline and paired
/// per seed, and the support diagnostics.
fn random_mobility(results: &Path, runs: &Path, plots: &Path) -> Result<String> {
    let mut md = String::new();
    let random = load_protocol(&results.join("eval").join(Protocol::Random.folder()))?;
    let _ = writeln!(md, "## Random mobility, M = 3\n");
    if random.is_empty() {
        md.push_str("Not evaluated yet.\n\n");
    } else {
        let episodes = random.values().next().and_then(|v| v.first()).map_or(0, |e| e.episodes.len());
        let _ = writeln!(
            md,
            "{episodes} held-out episodes per evaluation (run seed {:#X}, disjoint from the log's and TD3's).\n",
            aeris_learn::seeds::EVALUATION_RUN_SEED
        );
        let (table, est) = metric_table(&random);
        md.push_str(&table);
        md.push_str(&star_crdt_teacher(runs));
        let _ = writeln!(md, "\n### STAR-CRDT against the strongest baseline\n\n{}", improvements(&est));
        md.push_str("\n### Paired, per seed\n\n");
        for other in ["star_crdt_iql", "bc_labels", "crdt", "td3_bc", "td3", "td3_local_beams"] {
            if let Some(table) = paired_comparison(&random, other) {
                md.push_str(&table);
                md.push('\n');
            }
        }
        if let Some((rho, n)) = validation_score_vs_return(&random) {
            let _ = writeln!(
                md,
                "The log-only IQL score at each run's last validation against its mean return here: \
                Spearman {rho:.3} over {n} runs (the score is a diagnostic, not the checkpoint rule).\n"
            );
        }
        bar_panels(
            &plots.join("random_m3_metrics.png"),
            "Random mobility, M = 3 (mean, 95% interval)",
            &bars(&random, &est),
        )?;
        md.push_str("\n![five metrics](plots/random_m3_metrics.png)\n\n");
        md.push_str(&support_diagnostics(&random, plots)?);
    }
    Ok(md)
}

fn support_diagnostics(random: &BTreeMap<String, Vec<Evaluation>>, plots: &Path) -> Result<String> {
    let mut md = String::new();
    let _ = writeln!(md, "## Support diagnostics: joint-action OOD ratio and ISAC violation cost\n");
    let mut rows = String::from("| method | OOD ratio | ISAC violation cost |\n|---|---|---|\n");
    let mut points = Vec::new();
    let mut described = None;
    for &(method, name) in METHODS.iter() {
        let Some(evals) = random.get(method) else { continue };
        let with: Vec<&Evaluation> = evals.iter().filter(|e| e.support.is_some()).collect();
        if with.is_empty() {
            continue;
        }
        let ood = estimate(evals, &|e| e.support.as_ref().map_or(f64::NAN, |s| s.ood_ratio), &|_| f64::NAN);
        let cost = estimate(evals, &|e| episode_mean(e, |r| r.isac_violation_cost), &|r| r.isac_violation_cost);
        let _ = writeln!(rows, "| {name} | {} | {} |", fmt(&ood), fmt(&cost));
        points.push((short(name), ood.mean, cost.mean));
        described = described.or(with[0].support.clone());
    }
    if let Some(s) = described {
        let _ = writeln!(
            md,
            "A joint action is out of support when its distance to its {}-th nearest logged joint action exceeds \
                {:.4}, the {}th percentile of the same distance among the log's own {} joint actions (each against the others), so about {:.0}% of logged actions themselves test as OOD. Every applied joint action of the evaluation episodes is tested. The violation cost is the mean over slots of ζ·N_vio + c_col·N_col.\n",
            s.k, s.threshold, s.percentile, s.logged_actions, 100.0 - s.percentile
        );
        md.push_str(&rows);
        scatter(
            &plots.join("ood_vs_violation.png"),
            "Joint-action OOD ratio vs ISAC violation cost (M = 3)",
            "OOD ratio",
            "ISAC violation cost",
            &points,
        )?;
        md.push_str("\n![OOD vs violation](plots/ood_vs_violation.png)\n\n");
    } else {
        md.push_str("No support test in these evaluations.\n\n");
    }
    Ok(md)
}

/// Training time of every run (wall clock, from its summary.json).
fn training_times(timings: &[RunTiming]) -> String {
    let mut md = String::new();
    if !timings.is_empty() {
        md.push_str(
            "## Training time per run (this machine)\n\n| method | seed | seconds | steps/s |\n|---|---|---|---|\n",
        );
        for run in timings {
            let _ = writeln!(md, "| {} | {} | {:.0} | {:.2} |", run.name, run.seed, run.seconds, run.steps_per_second);
        }
        md.push_str("\nWall-clock seconds of the training loop of `trainer train` (validations included, the one-off \
            validation-critic fit not); runs that shared the machine with other work are slower than the step benchmark.\n\n");
    }
    md
}

fn training_curves_section(runs: &Path, plots: &Path) -> Result<String> {
    let mut md = String::new();
    let curves = training_curves(runs);
    if !curves.is_empty() {
        let series: Vec<Series> = curves.iter().map(|(n, p)| Series { name: n.as_str(), points: p.clone() }).collect();
        line_plot(
            &plots.join("training_curves.png"),
            "Offline training: log-only validation score (mean over seeds)",
            "gradient steps",
            "validation score",
            &series,
        )?;
        md.push_str("## Training curves\n\nThe log-only validation criterion (held-out log advantage, higher is \
            better); a diagnostic only: every method is evaluated at its last checkpoint, the pre-registered rule.\n\n![training curves](plots/training_curves.png)\n\n");
    }
    Ok(md)
}

/// Written by `trainer critic-probe` in the pipeline (stage 3b), from log data only.
fn critic_probe(results: &Path) -> String {
    let mut md = String::new();
    if let Ok(probe) = std::fs::read_to_string(results.join("critic_probe.md")) {
        md.push_str("## Critic probe: can the critics rank one UAV's beam corrections?\n\n");
        md.push_str("Held-out log slots of each run's own split; each UAV's beam dimensions (δ₁, δ₂, ρ) replaced by \
            variants whose exact reward change Δr the world model computes at the logged positions. Gains in reward units per slot; the gate is ΔQ > κ·|Q₁ − Q₂| at the pick.\n\n");
        md.push_str(&probe);
        md.push('\n');
    }
    md
}

/// The M = 3 actors deployed unchanged on larger fleets: the return table and one panel per metric.
fn system_scale(results: &Path, plots: &Path) -> Result<String> {
    let scale = load_scale(results)?;
    if scale.is_empty() {
        return Ok(String::new());
    }
    let ms: Vec<usize> = scale.keys().copied().collect();
    let episodes =
        scale.values().next().and_then(|p| p.values().next()).and_then(|v| v.first()).map_or(0, |e| e.episodes.len());
    let mut md = String::from("## System scale: the M = 3 actors deployed unchanged\n\n");
    let _ = writeln!(
        md,
        "{episodes} episodes per evaluation, 2 users and 1 target per UAV. Return (mean ± 95% interval):\n"
    );
    let columns: Vec<String> = ms.iter().map(|m| format!("M = {m}")).collect();
    let _ = writeln!(md, "| method | {} |\n|---|{}", columns.join(" | "), "---|".repeat(ms.len()));
    let (ret, of) = (METRICS[0].of, &METRICS[0].of);
    for (method, name) in METHODS.iter().filter(|(k, _)| scale.values().any(|p| p.contains_key(*k))) {
        let cell = |m: &usize| {
            scale[m].get(*method).map_or("–".into(), |e| fmt(&estimate(e, &|x| episode_mean(x, ret), of)))
        };
        let _ = writeln!(md, "| {name} | {} |", ms.iter().map(cell).collect::<Vec<_>>().join(" | "));
    }
    let panels: Vec<(String, Vec<NamedLine>)> = METRICS
        .iter()
        .map(|metric| {
            let lines = METHODS
                .iter()
                .filter(|(k, _)| scale.values().any(|p| p.contains_key(*k)))
                .map(|(k, name)| {
                    let point = |m: &usize| {
                        let evals = scale[m].get(*k)?;
                        Some((*m as f64, estimate(evals, &|x| episode_mean(x, metric.of), &metric.of).mean))
                    };
                    (short(name), ms.iter().filter_map(point).collect())
                })
                .collect();
            (format!("{}{}", metric.name, if metric.higher_is_better { " ↑" } else { " ↓" }), lines)
        })
        .collect();
    let owned: Vec<(String, Vec<Series>)> = panels
        .iter()
        .map(|(t, lines)| {
            (t.clone(), lines.iter().map(|(n, p)| Series { name: n.as_str(), points: p.clone() }).collect())
        })
        .collect();
    let title = "System scale (M = 3 actors, deployed unchanged)";
    line_panels(&plots.join("scale_metrics.png"), title, "UAVs M", &owned)?;
    md.push_str("\n![scale](plots/scale_metrics.png)\n\n");
    Ok(md)
}

/// A method's name for table columns and plot legends: without the role that the rows already say
/// ("(behavior)", "(reference)"), so still one name per method (the companions' names say what they are).
fn short(name: &str) -> String {
    name.trim_end_matches(" (behavior)").trim_end_matches(" (reference)").to_string()
}

/// The frozen M = 3 actors on the shipped OpenStreetMap scenes, and the pipeline's drawn rollout.
fn road_deployment(results: &Path) -> Result<String> {
    let roads = load_roads(results)?;
    let mut md = String::new();
    if !roads.is_empty() {
        let episodes = roads
            .values()
            .flat_map(|s| s.values())
            .flat_map(|p| p.values())
            .flat_map(|v| v.first())
            .map(|e| e.episodes.len())
            .next()
            .unwrap_or(0);
        let _ = writeln!(
            md,
            "## Zero-shot road-map deployment\n\nThe frozen M = 3 actors on the shipped OpenStreetMap scenes \
            (launch_scripts/scenes/: users and targets walk the roads, UAVs fly free), {episodes} episodes per \
            evaluation; no road data was used in training, tuning or checkpoint choice. Mean ± 95% interval as \
            above; **bold** best, _italic_ second best per row.\n"
        );
        for (m, scenes) in &roads {
            let _ = writeln!(md, "### M = {m}\n\n{}", road_table(scenes));
        }
    }
    if results.join("plots/road_trajectory.png").exists() {
        md.push_str(
            "### A representative rollout on a road scene\n\n![road trajectory](plots/road_trajectory.png)\n\n\
            Positions per slot: `plots/road_trajectory.csv`.\n\n",
        );
    }
    Ok(md)
}

/// The hand-written discussion, the pipeline's commands and the versions that produced the report.
fn provenance(results: &Path) -> String {
    let mut md = String::new();
    if let Ok(discussion) = std::fs::read_to_string(results.join("DISCUSSION.md")) {
        md.push_str(&discussion);
        md.push('\n');
    }
    let _ = writeln!(md, "## How this was produced\n");
    if let Ok(commands) = std::fs::read_to_string(results.join("commands.txt")) {
        let _ = writeln!(md, "```sh\n{}\n```\n", commands.trim());
    }
    let cpu = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|c| {
        let line = c.lines().find(|l| l.starts_with("model name"))?;
        Some(line.split(':').nth(1).unwrap_or("").trim().to_string())
    });
    let _ = writeln!(
        md,
        "Versions: aeris-rs {} (git {}), {}, tch 0.26.0 on libtorch 2.13.0 (PyPI torch==2.13.0), CPU: {}.",
        env!("CARGO_PKG_VERSION"),
        command_output("git", &["rev-parse", "--short", "HEAD"]),
        command_output("rustc", &["--version"]),
        cpu.unwrap_or_else(|| "unknown".into())
    );
    md
}
