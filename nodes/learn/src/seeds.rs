//! The run seeds of the experiment protocol, in one place. Every simulator episode of a stage is
//! `isac::episode_seed(run_seed, e)`, so two stages share an episode only if they share a run seed (or the
//! 64-bit hash collides, which `protocol_episodes` lets a test rule out for the paper's counts). The
//! offline training seeds (`trainer train --seed`) seed libtorch and the log's hold-out split only: offline
//! training never draws a simulator episode.

/// TD3's own training episodes (`trainer td3 --seed`, default 1).
pub const TD3_TRAINING_RUN_SEED: u64 = 1;
/// The episodes TD3 picks its best checkpoint on (the first `eval_episodes`), confirms the pick on (the
/// next `confirm_episodes`), and the heuristic is compared on.
pub const TD3_VALIDATION_RUN_SEED: u64 = 0x7D3_0A11;
/// The frozen log's episodes (`collect.sh --seed`, default 101).
pub const LOG_RUN_SEED: u64 = 101;
/// The held-out evaluation episodes of every protocol (random, scale, roads), run once at the end.
pub const EVALUATION_RUN_SEED: u64 = 0xE7A1;

/// Run seeds that a TD3 training run must not use: they belong to another stage.
pub const RESERVED_RUN_SEEDS: [(&str, u64); 3] =
    [("TD3 validation", TD3_VALIDATION_RUN_SEED), ("log", LOG_RUN_SEED), ("evaluation", EVALUATION_RUN_SEED)];

/// One stage's simulator episodes: a name, its run seed and how many episodes it draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageEpisodes {
    pub stage: &'static str,
    pub run_seed: u64,
    pub episodes: u64,
}

/// The episodes every stage of the protocol draws at the largest sizes in use (paper preset: TD3 1M slots
/// of 200, 1,000 log episodes, 50 evaluation episodes per protocol), for the disjointness test.
pub fn protocol_episodes(td3_training_episodes: u64, td3_validation_episodes: u64) -> Vec<StageEpisodes> {
    vec![
        StageEpisodes { stage: "TD3 training", run_seed: TD3_TRAINING_RUN_SEED, episodes: td3_training_episodes },
        StageEpisodes { stage: "TD3 validation", run_seed: TD3_VALIDATION_RUN_SEED, episodes: td3_validation_episodes },
        StageEpisodes { stage: "log", run_seed: LOG_RUN_SEED, episodes: 1_000 },
        StageEpisodes { stage: "evaluation", run_seed: EVALUATION_RUN_SEED, episodes: 50 },
    ]
}
