//! `trainer trajectory`: one representative rollout drawn top-down and in 3-D (the paper's Fig. 8).

use crate::plot::{trajectory_plot, Trajectory};
use crate::world_args::WorldArgs;
use anyhow::{Context, Result};
use isac::{World, WorldConfig};
use std::path::{Path, PathBuf};

/// Runs episode `episode` of run seed `seed` with `policy` on every UAV, writes the plot to `out` and the
/// per-slot positions next to it (`.csv`), and returns a one-line summary.
#[derive(clap::Args, Debug)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<()> {
    aeris_learn::set_threads(1);
    println!("{}", trajectory(&args.world.load()?, &args.policy, args.seed, args.episode, &args.out)?);
    Ok(())
}

fn trajectory(world_cfg: &WorldConfig, policy: &str, seed: u64, episode: u64, out: &Path) -> Result<String> {
    let m = world_cfg.num_uavs;
    let mut world = World::new(world_cfg.clone())?;
    let mut policies =
        (0..m).map(|_| aeris_learn::policy_from_spec(policy, world_cfg)).collect::<Result<Vec<_>, _>>()?;
    let roads: Vec<Vec<[f64; 2]>> =
        world.roads().map(|g| g.edges().iter().map(|e| e.points.clone()).collect()).unwrap_or_default();
    let mut t = Trajectory {
        area: (world_cfg.area_x, world_cfg.area_y),
        altitude: (world_cfg.altitude_min, world_cfg.altitude_max),
        roads,
        uavs: vec![Vec::new(); m],
        users: vec![Vec::new(); world_cfg.num_users()],
        targets: vec![Vec::new(); world_cfg.num_targets()],
    };
    let mut rows = vec!["slot,kind,index,x,y,z".to_string()];
    let mut record = |w: &World, t: &mut Trajectory| {
        let slot = w.slot();
        for (i, q) in w.uav_positions().iter().enumerate() {
            t.uavs[i].push([q.x, q.y, q.z]);
            rows.push(format!("{slot},uav,{i},{:.3},{:.3},{:.3}", q.x, q.y, q.z));
        }
        for (i, p) in w.user_positions().enumerate() {
            t.users[i].push(p);
            rows.push(format!("{slot},user,{i},{:.3},{:.3},0", p[0], p[1]));
        }
        for (i, p) in w.target_positions().enumerate() {
            t.targets[i].push(p);
            rows.push(format!("{slot},target,{i},{:.3},{:.3},0", p[0], p[1]));
        }
    };
    // The initial positions, then every slot's: the rollout resets the world to this same episode seed, so
    // resetting it here first shows the very start it will fly from.
    world.reset(isac::episode_seed(seed, episode));
    record(&world, &mut t);
    let reports =
        isac::rollouts_observed(&mut world, &mut policies, seed, episode..episode + 1, &mut |w, _| record(w, &mut t))?;
    let report = &reports[0];
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let scene = world_cfg
        .road_scene
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "random mobility".into());
    let policy_name = policy_label(policy);
    let title = format!(
        "{policy_name} on {scene}, M = {m}, episode {episode} (seed {seed}): return {:.1}, pass \
        {:.2}, coll. risk {:.3}",
        report.episode_return, report.sensing_pass_rate, report.collision_risk
    );
    trajectory_plot(out, &title, &t).with_context(|| format!("drawing {}", out.display()))?;
    let csv = out.with_extension("csv");
    std::fs::write(&csv, rows.join("\n") + "\n").with_context(|| format!("writing {}", csv.display()))?;
    Ok(format!("{title}\n-> {} and {}", out.display(), csv.display()))
}

/// `star_crdt seed1` for a run's `…/star_crdt/seed1/best.safetensors`, the file stem for other checkpoints.
fn policy_label(policy: &str) -> String {
    let path = Path::new(policy);
    let name = |p: Option<&Path>| p.and_then(|p| p.file_name()).map(|s| s.to_string_lossy().into_owned());
    match path.file_stem().map(|s| s.to_string_lossy().into_owned()) {
        Some(stem) if stem == "best" || stem == "last" => {
            let seed = path.parent();
            match (name(seed.and_then(|s| s.parent())), name(seed)) {
                (Some(algo), Some(seed)) => format!("{algo} {seed}"),
                _ => stem,
            }
        }
        Some(stem) => stem,
        None => policy.to_string(),
    }
}
