//! `trainer actor-probe`: how much a trained actor's predictions lean on its window's past actions
//! (`aeris_learn::offline::actor_probe`), on each run's own held-out log episodes.

use crate::probe_cmd::{split_for, Split};
use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::checkpoint::LearnedPolicy;
use aeris_learn::offline;
use aeris_learn::offline::actor_probe::{ActorProbe, ActorProbeRow};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<()> {
    aeris_learn::set_threads(args.threads);
    print!("{}", probe(&args.bag, &args.run, &args.checkpoint, args.slots, args.out.as_deref())?);
    Ok(())
}

fn probe(bag: &Path, runs: &[PathBuf], checkpoint: &str, slots: usize, out: Option<&Path>) -> Result<String> {
    if runs.is_empty() {
        anyhow::bail!("nothing to probe: give --run RUN (a `trainer train` folder)");
    }
    let opened = Bag::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let dataset = load_dataset(&opened, ReadMode::Salvage, false)?;
    let mut rows: Vec<ActorProbeRow> = Vec::new();
    let mut baselines = Vec::new();
    let mut cache: Option<Split<ActorProbe>> = None;
    for run in runs {
        let (algorithm, cfg) = offline::read_run(run)?;
        let Split { data, probe, .. } = split_for(&mut cache, &dataset, &cfg, |d| {
            let probe = ActorProbe::new(d, slots, cfg.seed);
            baselines = probe.baselines(d);
            Ok(probe)
        })?;
        let path = run.join(format!("{checkpoint}.safetensors"));
        let policy =
            LearnedPolicy::load(&path, data.observation_len).with_context(|| format!("loading {}", path.display()))?;
        let name = format!("{algorithm} ({})", run.display());
        rows.push(probe.score(&name, &policy, data));
    }
    let probe = &cache.as_ref().expect("at least one run").probe;
    let mut md = String::new();
    writeln!(
        md,
        "Actor probe on {}: {} held-out slots (each with an earlier slot), {checkpoint} checkpoints; mean \
        squared error per action value against the logged action.\n",
        bag.display(),
        probe.slots.len()
    )?;
    writeln!(
        md,
        "| actor | logged past actions | no past actions | own past actions | own, true return-to-go |\n\
         |---|---|---|---|---|"
    )?;
    for r in &rows {
        let (a, b, c, d) = (r.logged_history, r.no_action_history, r.own_history, r.own_history_true_return);
        writeln!(md, "| {} | {a:.4} | {b:.4} | {c:.4} | {d:.4} |", r.name)?;
    }
    for (name, e) in &baselines {
        writeln!(md, "| {name} | {e:.4} | | | |")?;
    }
    if let Some(path) = out {
        let json = serde_json::json!({ "slots": probe.slots.len(), "checkpoint": checkpoint, "actors": rows, "baselines": baselines });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(md)
}
