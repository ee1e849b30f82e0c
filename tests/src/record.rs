//! In-process episodes logged into a bag with the very messages the world node would publish: the
//! reference bags of the tests and benchmarks, made without DDS.

use aeris_bag::{topic_spec, BagWriter, TopicId};
use aeris_msgs::contract::Topic;
use aeris_msgs::{to_cdr, UavAction};

/// Runs `episodes` in-process episodes (seeded like the world node) and logs them into `writer` with the
/// very messages the world node would publish.
/// Times are the simulation stamps (ns).
pub fn record_in_process(
    writer: &mut BagWriter,
    world: &mut isac::World,
    policies: &mut [Box<dyn isac::Policy>],
    run_seed: u64,
    episodes: std::ops::Range<u64>,
) -> Result<Vec<isac::EpisodeReport>, Box<dyn std::error::Error>> {
    let m = world.num_uavs();
    // In-process recording is of a fleet in the root namespace.
    let spec = |topic: Topic| topic_spec(topic, &topic.name());
    let obs_topics: Vec<TopicId> =
        (0..m).map(|u| writer.add_topic(spec(Topic::Observation(u)))).collect::<Result<_, _>>()?;
    let act_topics: Vec<TopicId> =
        (0..m).map(|u| writer.add_topic(spec(Topic::Action(u)))).collect::<Result<_, _>>()?;
    let state_topic = writer.add_topic(spec(Topic::State))?;
    let episode_topic = writer.add_topic(spec(Topic::Episode))?;
    let commit_topic = writer.add_topic(spec(Topic::Commit))?;
    // One attempt: nothing fails in-process.
    const ATTEMPT: u64 = 1;
    let mut reports = Vec::new();
    for episode in episodes {
        let mut run = isac::EpisodeRun::start(world, run_seed, episode);
        for p in policies.iter_mut() {
            p.reset();
        }
        while !run.is_done() {
            let mut joint = Vec::with_capacity(m);
            for (uav, p) in policies.iter_mut().enumerate() {
                let obs = aeris_world::messages::observation_message(run.world(), uav, episode);
                let t = obs.header.stamp.as_nanos() as u64;
                writer.write(obs_topics[uav], t, t, &to_cdr(&obs)?)?;
                let action = p.act(&obs.features)?;
                let msg = UavAction {
                    header: obs.header.clone(),
                    episode: obs.episode,
                    slot: obs.slot,
                    uav_id: uav as u32,
                    action: action.to_vec(),
                };
                writer.write(act_topics[uav], t, t, &to_cdr(&msg)?)?;
                joint.push(action);
            }
            let global_state = run.world().global_state();
            let (world, outcome) = run.step(&joint, None)?;
            let state =
                aeris_world::messages::state_message(world, (episode, ATTEMPT), global_state, outcome, &outcome.status);
            let t = state.header.stamp.as_nanos() as u64;
            writer.write(state_topic, t, t, &to_cdr(&state)?)?;
        }
        let report = run.finish();
        let header = aeris_world::messages::stamp(world.config(), episode + 1, 0);
        let t = header.stamp.as_nanos() as u64;
        writer.write(episode_topic, t, t, &to_cdr(&report.to_msg(header))?)?;
        let commit = aeris_world::messages::commit_message(world.config(), &report, ATTEMPT);
        writer.write(commit_topic, t, t, &to_cdr(&commit)?)?;
        reports.push(report);
    }
    Ok(reports)
}

/// A bag at `dir/name` of `episodes` in-process episodes of `horizon` slots flown by the heuristic 3-UAV
/// fleet (run seed `seed`), with today's messages: the fixture of tests that need a bag of today's layout.
pub fn heuristic_bag(
    dir: &std::path::Path,
    name: &str,
    episodes: u64,
    horizon: usize,
    seed: u64,
) -> std::path::PathBuf {
    let bag = dir.join(name);
    let cfg = isac::WorldConfig { horizon, ..Default::default() };
    let mut world = isac::World::new(cfg.clone()).expect("the default world");
    let mut policies: Vec<Box<dyn isac::Policy>> =
        (0..3).map(|_| Box::new(isac::HeuristicPolicy::new(&cfg)) as Box<dyn isac::Policy>).collect();
    let mut writer = aeris_bag::BagWriter::create(&bag, aeris_bag::WriterOptions::default()).expect("a bag folder");
    record_in_process(&mut writer, &mut world, &mut policies, seed, 0..episodes).expect("in-process episodes");
    writer.finish().expect("the bag finished");
    bag
}
