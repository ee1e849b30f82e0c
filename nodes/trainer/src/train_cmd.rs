//! `trainer train`: one offline algorithm on a recorded bag, with a progress bar, `/trainer/progress` on
//! ROS 2, the training curve (CSV + PNG), the best (log-only validation) and last actor checkpoints, and
//! resumption of an interrupted run from its saved state.

use crate::config_cmd::offline_config;
use crate::plot::{line_plot, Series};
use crate::world_args::{ComputeArgs, LabelArgs, WorldArgs};
use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::{self, OfflineConfig, OfflineData, OfflineOutcome, Progress};
use aeris_msgs::contract::Topic;
use aeris_msgs::TrainerProgress;
use aeris_ros::ros2_client;
use aeris_ros::{qos, RosArgs, RosNode};
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world the log was flown in (STAR-CRDT's `slot_reward` ranker recomputes its rewards; the bag
    /// fixes the fleet size).
    #[command(flatten)]
    world: WorldArgs,
    #[arg(long = "algo", value_parser = PossibleValuesParser::new(offline::ALGORITHMS))]
    algorithm: String,
    /// The log: a bag folder or a lone .mcap file.
    #[arg(long)]
    bag: PathBuf,
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
    /// YAML (or JSON) file overriding any hyperparameter of the preset (OfflineConfig names).
    #[arg(long)]
    algo_config: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The run folder; an unfinished run there resumes.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    compute: ComputeArgs,
    /// The beam labels of the methods that train on them (STAR-CRDT with `teacher: labels`, bc_labels).
    #[command(flatten)]
    labels: LabelArgs,
    /// Read a damaged bag as far as it goes instead of refusing it.
    #[arg(long)]
    salvage: bool,
    #[arg(long)]
    keep_incomplete: bool,
    /// Do not publish /trainer/progress on ROS 2.
    #[arg(long)]
    no_ros: bool,
}

/// `/trainer/progress`: at most twice a second, and at every validation and at the end.
struct ProgressTopic {
    node: RosNode,
    publisher: ros2_client::Publisher<TrainerProgress>,
    last: Option<Instant>,
}

impl ProgressTopic {
    fn new(ros: &RosArgs) -> Result<Self> {
        let mut node = RosNode::new("/", "trainer", ros)?;
        let publisher =
            node.publisher::<TrainerProgress>(&Topic::TrainerProgress.relative_name(), qos::TRAINER_PROGRESS)?;
        let spinner = node.spinner()?;
        // Discovery runs on its own thread; the training loop only publishes.
        std::thread::spawn(move || smol::block_on(spinner));
        Ok(ProgressTopic { node, publisher, last: None })
    }

    fn publish(&mut self, algorithm: &str, run: &Path, p: &Progress, validated_now: bool) {
        let due = self.last.is_none_or(|t| t.elapsed() >= Duration::from_millis(500));
        if !(due || validated_now || p.done) {
            return;
        }
        self.last = Some(Instant::now());
        let msg = TrainerProgress {
            header: aeris_msgs::Header {
                stamp: aeris_msgs::Time::from_seconds(
                    std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .unwrap_or_default()
                        .as_secs_f64(),
                ),
                frame_id: String::new(),
            },
            algorithm: algorithm.into(),
            run: run.display().to_string(),
            step: p.step as u64,
            total_steps: p.total as u64,
            steps_per_second: p.steps_per_second,
            loss_names: p.losses.iter().map(|(n, _)| n.to_string()).collect(),
            loss_values: p.losses.iter().map(|(_, v)| *v).collect(),
            validation_score: p.validation_score.unwrap_or(f64::NAN),
            best_validation_score: p.best_validation_score.unwrap_or(f64::NAN),
            done: p.done,
        };
        if let Err(e) = self.publisher.publish(msg) {
            tracing::warn!("{}: publishing /trainer/progress failed: {e:?}", self.node.fully_qualified_name());
        }
    }
}

/// Says on stderr how many incomplete episodes the bag held, and whether the dataset `kept` them.
pub fn say_incomplete(dataset: &aeris_bag::Dataset, kept: bool) {
    if !dataset.report.incomplete.is_empty() {
        eprintln!(
            "trainer: {} incomplete episode(s) in the bag {}",
            dataset.report.incomplete.len(),
            if kept { "kept" } else { "dropped" }
        );
    }
}

pub fn load_data(bag: &Path, salvage: bool, keep_incomplete: bool, cfg: &OfflineConfig) -> Result<OfflineData> {
    let opened = Bag::open(bag).with_context(|| format!("opening bag {}", bag.display()))?;
    let dataset = load_dataset(&opened, ReadMode::salvaging(salvage), keep_incomplete)
        .with_context(|| format!("reading {}", bag.display()))?;
    say_incomplete(&dataset, keep_incomplete);
    OfflineData::new(&dataset, cfg.validation_fraction, cfg.seed)
        .with_context(|| format!("building the dataset of {}", bag.display()))
}

pub fn run(args: Args, ros: &RosArgs) -> Result<()> {
    let cfg = offline_config(&args.preset, args.algo_config.as_deref(), args.seed)?;
    let device = args.compute.apply();
    let Args { algorithm, bag, out, salvage, keep_incomplete, no_ros, labels, world, .. } = args;
    let (algorithm, bag, out) = (algorithm.as_str(), bag.as_path(), out.as_path());
    let mut data = load_data(bag, salvage, keep_incomplete, &cfg)?;
    data.world = world.for_bag(bag, data.num_uavs)?;
    if offline::needs_labels(algorithm, &cfg) {
        labels.labels(&data)?.attach_to(&mut data)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(
        out.join("config.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "algorithm": algorithm,
            "bag": bag,
            "config": aeris_learn::offline::algorithm_config(algorithm, &cfg)
        }))?,
    )?;
    let mut topic = match (!no_ros).then_some(ros) {
        Some(r) => match ProgressTopic::new(r) {
            Ok(t) => Some(t),
            Err(e) => {
                eprintln!("trainer: /trainer/progress not published ({e:#}); training goes on");
                None
            }
        },
        None => None,
    };
    let bar = ProgressBar::new(cfg.gradient_steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>9} {elapsed_precise} [{bar:25}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(algorithm.to_string());
    let mut last_validation = None;
    let outcome = offline::train(&data, algorithm, &cfg, out, device, &mut |p| {
        let validated_now = p.validation_score.is_some() && p.validation_score != last_validation;
        last_validation = p.validation_score;
        let pick = |names: &[&str]| {
            p.losses
                .iter()
                .filter(|(n, _)| names.contains(n))
                .map(|(n, v)| format!("{n} {v:.3}"))
                .collect::<Vec<_>>()
                .join(" | ")
        };
        let msg = format!(
            "{} | {:.1} steps/s | val {:.4}",
            pick(&["q_loss", "critic_loss", "td_loss", "actor_loss", "bc_mse", "action_mse", "q_mean"]),
            p.steps_per_second,
            p.validation_score.unwrap_or(f64::NAN)
        );
        if bar.is_hidden() && validated_now {
            // Not a terminal: one line per validation instead of the bar.
            eprintln!("{algorithm} step {}/{} | {msg}", p.step, p.total);
        }
        bar.set_position(p.step as u64);
        bar.set_message(msg);
        if let Some(t) = &mut topic {
            t.publish(algorithm, out, p, validated_now);
        }
    })?;
    bar.finish();
    write_curve(out, algorithm, &outcome)?;
    let summary = serde_json::json!({
        "algorithm": algorithm,
        "bag": bag,
        "best": outcome.best,
        "best_step": outcome.best_step,
        "best_validation_score": outcome.best_score,
        "last": outcome.last,
        "gradient_steps": cfg.gradient_steps,
        "seconds": outcome.seconds,
        "steps_per_second": cfg.gradient_steps as f64 / outcome.seconds.max(1e-9),
        "resumed_from": outcome.resumed_from,
        "train_episodes": data.train_episodes,
        "validation_episodes": data.validation_episodes,
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    println!(
        "{algorithm}: {} gradient steps ({} this run{}), {:.0} s; best validation score {:.4} at step {} → {}\nlast: \
            {}\ncurve: {}",
        cfg.gradient_steps,
        outcome.steps_run,
        match (outcome.resumed_from, outcome.steps_run) {
            (Some(s), _) => format!(", resumed from step {s}"),
            (None, 0) => ": the run was already finished".to_string(),
            _ => String::new(),
        },
        outcome.seconds,
        outcome.best_score,
        outcome.best_step,
        outcome.best.display(),
        outcome.last.display(),
        out.join("curve.png").display()
    );
    Ok(())
}

fn write_curve(out: &Path, algorithm: &str, outcome: &OfflineOutcome) -> Result<()> {
    let names: Vec<String> = outcome
        .curve
        .iter()
        .flat_map(|p| p.losses.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut csv = std::fs::File::create(out.join("curve.csv"))?;
    writeln!(csv, "step,seconds,validation_score,validation_action_mse,{}", names.join(","))?;
    for p in &outcome.curve {
        let losses: Vec<String> =
            names.iter().map(|n| p.losses.get(n).map_or(String::new(), |v| v.to_string())).collect();
        writeln!(
            csv,
            "{},{},{},{},{}",
            p.step,
            p.seconds,
            p.validation_score,
            p.validation_action_mse,
            losses.join(",")
        )?;
    }
    let series = [
        Series {
            name: "validation score (held-out log advantage)",
            points: outcome.curve.iter().map(|p| (p.step as f64, p.validation_score)).collect(),
        },
        Series {
            name: "validation action MSE to the log",
            points: outcome.curve.iter().map(|p| (p.step as f64, p.validation_action_mse)).collect(),
        },
    ];
    line_plot(
        &out.join("curve.png"),
        &format!("{algorithm}: offline training"),
        "gradient steps",
        "score / MSE",
        &series,
    )?;
    Ok(())
}
