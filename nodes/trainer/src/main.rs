//! `trainer`: the offline side of AERIS. `inspect` summarizes a recorded bag; `train` runs one offline
//! algorithm on a bag; `td3` trains the behavior controller online in-process; `evaluate` (alias `eval`)
//! runs any policy on held-out episodes in-process.

mod actor_probe_cmd;
mod capture_cmd;
mod inspect;
mod plot;
mod probe_cmd;
mod report;
mod risk_cmd;
mod support_cache;
mod td3_cmd;
mod train_cmd;
mod trajectory_cmd;

use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use clap::{Parser, Subcommand};
use isac::WorldConfig;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "trainer", version, about = "AERIS offline trainer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Debug)]
struct WorldArgs {
    /// World config YAML (docs/world-model.md defaults for what it leaves out).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Fleet size M.
    #[arg(long)]
    uavs: Option<usize>,
    /// Road scene file: users and targets walk its roads (mobility: road).
    #[arg(long)]
    roads: Option<PathBuf>,
}

impl WorldArgs {
    fn load(&self) -> Result<WorldConfig> {
        let mut cfg = match &self.config {
            Some(p) => WorldConfig::from_yaml_file(p)?,
            None => WorldConfig::default(),
        };
        if let Some(m) = self.uavs {
            cfg.num_uavs = m;
        }
        if let Some(scene) = &self.roads {
            cfg.mobility = isac::Mobility::Road;
            cfg.road_scene = Some(scene.clone());
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Topics and counts, episodes, transitions, return and metric statistics, gaps and duplicates.
    Inspect {
        /// A bag folder or a lone .mcap file.
        bag: PathBuf,
        /// Keep (and count) episodes cut short instead of dropping them.
        #[arg(long)]
        keep_incomplete: bool,
    },
    /// Train an offline algorithm on a recorded bag (best/last checkpoints, curve.csv, curve.png, resumable).
    Train {
        /// The world the log was flown in (STAR-CRDT's `slot_reward` ranker recomputes its rewards; the
        /// bag fixes the fleet size).
        #[command(flatten)]
        world: WorldArgs,
        #[arg(long = "algo", value_parser = PossibleValuesParser::new(aeris_learn::offline::ALGORITHMS))]
        algorithm: String,
        /// The log: a bag folder or a lone .mcap file.
        #[arg(long)]
        bag: PathBuf,
        #[arg(long, default_value = "smoke", value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
        preset: String,
        /// YAML (or JSON) file overriding any hyperparameter of the preset (OfflineConfig names).
        #[arg(long)]
        algo_config: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The run folder; an unfinished run there resumes.
        #[arg(long)]
        out: PathBuf,
        /// libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        #[arg(long)]
        cuda: bool,
        /// Read a damaged bag as far as it goes instead of refusing it.
        #[arg(long)]
        salvage: bool,
        #[arg(long)]
        keep_incomplete: bool,
        /// Do not publish /trainer/progress on ROS 2.
        #[arg(long)]
        no_ros: bool,
    },
    /// Build the dataset from live topics (a running fleet or a replayed bag) and save it as a bag.
    Capture {
        /// The bag folder to write.
        #[arg(long)]
        out: PathBuf,
        /// Fleet size M (which /uavN/observation topics to read).
        #[arg(long, default_value_t = 3)]
        uavs: usize,
        /// Stop after this many complete episodes (default: when the topics fall silent).
        #[arg(long)]
        episodes: Option<usize>,
        /// Stop after this long without a message.
        #[arg(long, default_value_t = 10.0)]
        idle_timeout_s: f64,
    },
    /// Can the critics rank one UAV's beam corrections? Held-out log slots, exact reward changes from the
    /// world model, Spearman / argmax precision / claimed vs realized gain / the uncertainty gate.
    CriticProbe {
        #[command(flatten)]
        world: WorldArgs,
        /// The log (a bag folder).
        #[arg(long)]
        bag: PathBuf,
        /// Training runs (`trainer train --out`) whose critics to probe, on each run's own held-out split.
        #[arg(long)]
        run: Vec<PathBuf>,
        /// Fit a fresh IQL critic on the log and probe it after each of these step counts.
        #[arg(long, value_delimiter = ',')]
        fit: Vec<usize>,
        /// With --fit: every ranker beside the IQL critic — a reward model r̂(s, a) + γV(s'), an ensemble of
        /// them (lower confidence bound), the world model's slot reward r(s', a) + γV(s') — fitted alike.
        #[arg(long)]
        rankers: bool,
        /// With --fit: the preset and config overlay of the fitted critics.
        #[arg(long, default_value = "cpu", value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
        preset: String,
        #[arg(long)]
        algo_config: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Held-out slots probed (each gives one case per UAV).
        #[arg(long, default_value_t = 256)]
        slots: usize,
        /// Beam variants per case (the first is δ = ρ = 0).
        #[arg(long, default_value_t = 8)]
        variants: usize,
        /// κ of the uncertainty gate ΔQ > κ·|Q₁ − Q₂|, one table each.
        #[arg(long, value_delimiter = ',', default_value = "0,1")]
        kappa: Vec<f64>,
        /// Also write the figures as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// Do trained actors lean on their window's past actions? Error against the logged action on held-out
    /// slots with logged, no, or the actor's own past actions in its window.
    ActorProbe {
        /// The log (a bag folder) the runs trained on.
        #[arg(long)]
        bag: PathBuf,
        /// Training runs (`trainer train --out`), each probed on its own held-out split.
        #[arg(long, required = true)]
        run: Vec<PathBuf>,
        /// Which checkpoint of each run: `last` or `best`.
        #[arg(long, default_value = "last", value_parser = ["last", "best"])]
        checkpoint: String,
        /// Held-out slots probed.
        #[arg(long, default_value_t = 1024)]
        slots: usize,
        /// Also write the figures as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// Print the hyperparameters of a preset (YAML), the starting point of an --algo-config file.
    Config {
        #[arg(long, default_value = "cpu", value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
        preset: String,
    },
    /// Train the TD3 behavior controller online, in-process (checkpoints, curve.csv, curve.png).
    Td3 {
        #[command(flatten)]
        world: WorldArgs,
        #[arg(long, default_value = "smoke", value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
        preset: String,
        /// YAML or JSON file with TD3 hyperparameters overriding the preset's (names as in docs/learning.md).
        #[arg(long)]
        td3_config: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Use CUDA when available.
        #[arg(long)]
        cuda: bool,
    },
    /// Online-risk diagnostic (paper Fig. 1a) of a `trainer td3` run: risk.csv, risk_*.png in the run.
    Risk {
        #[command(flatten)]
        world: WorldArgs,
        /// The `trainer td3 --out` folder.
        #[arg(long)]
        run: PathBuf,
        #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.2,0.3,0.5")]
        sigmas: Vec<f64>,
        #[arg(long, default_value_t = 5)]
        episodes: u64,
    },
    /// Run a policy on held-out episodes in-process, all episodes in lockstep with one network call per slot;
    /// print the metrics table, optionally write the JSON evaluation (per-episode metrics, support test) and
    /// JSON lines per episode.
    #[command(visible_alias = "eval")]
    Evaluate {
        #[command(flatten)]
        world: WorldArgs,
        /// `heuristic` or a checkpoint path.
        #[arg(long)]
        policy: String,
        #[arg(long, default_value_t = 50)]
        episodes: u64,
        /// Run seed of the episodes (default: the evaluation seed, disjoint from training and logs).
        #[arg(long, default_value_t = aeris_learn::seeds::EVALUATION_RUN_SEED)]
        seed: u64,
        /// Test the joint actions against this log's support (k-NN; same fleet size only).
        #[arg(long)]
        support_bag: Option<PathBuf>,
        #[arg(long, default_value_t = 5)]
        support_k: usize,
        /// Percentile of the log's own k-NN distances that bounds support.
        #[arg(long, default_value_t = 95.0)]
        support_percentile: f64,
        /// Slots per episode (default: the world config's).
        #[arg(long)]
        horizon: Option<usize>,
        /// Write the evaluation as JSON here (whole or not at all).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write one JSON line per episode here.
        #[arg(long)]
        metrics: Option<PathBuf>,
        /// libtorch threads (1 gives the actor nodes' numbers bit for bit; more only speeds up the support
        /// test's one-time threshold).
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// Write REPORT.md and its plots from a pipeline's results folder.
    Report {
        /// `results/<preset>`
        #[arg(long)]
        results: PathBuf,
        /// The training runs (`results/local/<preset>/runs`).
        #[arg(long)]
        runs: PathBuf,
        #[arg(long, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
        preset: String,
        /// The TD3 run folder (its training time goes into the stage table, its validation.json into the
        /// behavior-controller section).
        #[arg(long)]
        td3: Option<PathBuf>,
        /// The frozen log's bag (its recording time goes into the stage table).
        #[arg(long)]
        log: Option<PathBuf>,
    },
    /// Draw one rollout top-down and in 3-D (PNG, plus the positions as CSV beside it).
    Trajectory {
        #[command(flatten)]
        world: WorldArgs,
        /// `heuristic` or a checkpoint path.
        #[arg(long)]
        policy: String,
        /// Run seed (default: the evaluation seed) and the episode of that run to draw.
        #[arg(long, default_value_t = aeris_learn::seeds::EVALUATION_RUN_SEED)]
        seed: u64,
        #[arg(long, default_value_t = 0)]
        episode: u64,
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() {
    aeris_ros::init_logging();
    let parsed = aeris_ros::parse_command_line::<Cli>();
    let result = parsed.map_err(anyhow::Error::from).and_then(|(cli, ros)| run(cli, ros));
    if let Err(e) = result {
        eprintln!("trainer: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli, ros: aeris_ros::RosArgs) -> Result<()> {
    match cli.command {
        Command::Train {
            world,
            algorithm,
            bag,
            preset,
            algo_config,
            seed,
            out,
            threads,
            cuda,
            salvage,
            keep_incomplete,
            no_ros,
        } => {
            let overlay = algo_config
                .as_ref()
                .map(|p| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display())))
                .transpose()?;
            let mut config = aeris_learn::offline::OfflineConfig::preset_with_overlay(&preset, overlay.as_deref())
                .with_context(|| algo_config.as_ref().map_or("preset".into(), |p| p.display().to_string()))?;
            config.seed = seed;
            aeris_learn::set_threads(threads);
            let args = train_cmd::TrainArgs {
                world: world.load()?,
                algorithm: &algorithm,
                bag: &bag,
                config,
                out: &out,
                cuda,
                salvage,
                keep_incomplete,
                ros: (!no_ros).then_some(ros),
            };
            println!("{}", train_cmd::run(args)?);
        }
        Command::Capture { out, uavs, episodes, idle_timeout_s } => {
            println!("{}", capture_cmd::run(&out, uavs, episodes, idle_timeout_s, &ros)?)
        }
        Command::CriticProbe {
            world,
            bag,
            run,
            fit,
            rankers,
            preset,
            algo_config,
            seed,
            slots,
            variants,
            kappa,
            out,
            threads,
        } => {
            let overlay = algo_config
                .as_ref()
                .map(|p| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display())))
                .transpose()?;
            let mut config = aeris_learn::offline::OfflineConfig::preset_with_overlay(&preset, overlay.as_deref())?;
            config.seed = seed;
            aeris_learn::set_threads(threads);
            let world = world.load()?;
            let args = probe_cmd::ProbeArgs {
                bag: &bag,
                world: &world,
                runs: &run,
                fit: &fit,
                config,
                rankers,
                slots,
                variants,
                kappas: &kappa,
                out: out.as_deref(),
            };
            print!("{}", probe_cmd::run(args)?);
        }
        Command::ActorProbe { bag, run, checkpoint, slots, out, threads } => {
            aeris_learn::set_threads(threads);
            print!("{}", actor_probe_cmd::run(&bag, &run, &checkpoint, slots, out.as_deref())?);
        }
        Command::Config { preset } => {
            print!("{}", serde_yaml::to_string(&aeris_learn::offline::OfflineConfig::preset(&preset)?)?)
        }
        Command::Inspect { bag, keep_incomplete } => print!("{}", inspect::inspect(&bag, keep_incomplete)?),
        Command::Td3 { world, preset, td3_config, seed, out, threads, cuda } => {
            let world = world.load()?;
            let mut cfg = aeris_learn::td3::Td3Config::preset(&preset)?;
            if let Some(path) = td3_config {
                let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
                cfg = aeris_learn::overlay(&cfg, &text, &path.display().to_string())?;
                cfg.validate()?;
            }
            cfg.seed = seed;
            aeris_learn::set_threads(threads);
            println!("{}", td3_cmd::run(&world, &cfg, &out, cuda)?);
        }
        Command::Evaluate {
            world,
            policy,
            episodes,
            seed,
            support_bag,
            support_k,
            support_percentile,
            horizon,
            out,
            metrics,
            threads,
        } => {
            aeris_learn::set_threads(threads.max(1));
            let mut cfg = world.load()?;
            if let Some(t) = horizon {
                cfg.horizon = t;
                cfg.validate()?;
            }
            let support = match support_bag {
                Some(bag) => Some(support_cache::support(&bag, support_k, support_percentile)?),
                None => None,
            };
            let evaluation = aeris_learn::evaluation::evaluate(&cfg, &policy, episodes, seed, support.as_ref())?;
            if let Some(out) = &out {
                if let Some(dir) = out.parent() {
                    std::fs::create_dir_all(dir)?;
                }
                // Written whole or not at all, so a resumed pipeline never reads half a file.
                let tmp = out.with_extension("tmp");
                std::fs::write(&tmp, serde_json::to_string_pretty(&evaluation)?)?;
                std::fs::rename(&tmp, out)?;
            }
            if let Some(path) = &metrics {
                let lines = evaluation.episodes.iter().map(|r| serde_json::to_string(r).map(|s| s + "\n"));
                std::fs::write(path, lines.collect::<Result<String, _>>()?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            println!(
                "policy {policy}, M = {}, {} episodes, seed {seed}, {:.0} s",
                cfg.num_uavs, episodes, evaluation.seconds
            );
            print!("{}", isac::format_table(&evaluation.episodes));
            if let Some(s) = &evaluation.support {
                println!(
                    "joint-action OOD ratio {:.4} ({}-NN, threshold {:.4} = p{} of the log's own)",
                    s.ood_ratio, s.k, s.threshold, s.percentile
                );
            }
        }
        Command::Trajectory { world, policy, seed, episode, out } => {
            aeris_learn::set_threads(1);
            println!("{}", trajectory_cmd::run(&world.load()?, &policy, seed, episode, &out)?);
        }
        Command::Report { results, runs, preset, td3, log } => {
            let inputs = report::StageInputs { td3: td3.as_deref(), log: log.as_deref() };
            println!("{}", report::write(&results, &runs, &preset, inputs)?.display());
        }
        Command::Risk { world, run, sigmas, episodes } => {
            aeris_learn::set_threads(1);
            println!("{}", risk_cmd::run(&world.load()?, &run, &sigmas, episodes)?);
        }
    }
    Ok(())
}
