//! The paper's five per-episode metrics, accumulated slot by slot.

use crate::action::ActionStatus;
use crate::config::WorldConfig;
use crate::world::StepOutcome;
use serde::{Deserialize, Serialize};

/// One finished episode, as every runner (in-process, over DDS) reports it: one JSON line per episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReport {
    pub episode: u64,
    pub seed: u64,
    pub num_uavs: usize,
    pub slots: usize,
    /// J = Σ_t r_t.
    pub episode_return: f64,
    /// Comm: mean over slots of U_comm.
    pub comm_sum_rate: f64,
    /// Pass: passing / all target links.
    pub sensing_pass_rate: f64,
    /// Margin: mean normalized margin over target links.
    pub sensing_margin: f64,
    /// Coll. risk: mean over slots of N_col (lower is better).
    pub collision_risk: f64,
    /// Mean over slots of ζ N_vio + c_col N_col.
    pub isac_violation_cost: f64,
    pub fallback_timeout: u64,
    pub fallback_malformed: u64,
    pub fallback_non_finite: u64,
    pub stale_actions: u64,
    pub rejected_malformed: u64,
    pub rejected_non_finite: u64,
    /// Action messages from a publisher other than the one registered for that UAV, rejected (metrics
    /// JSON only: the EpisodeSummary message keeps its layout so recorded bags stay readable).
    #[serde(default)]
    pub rejected_impostor: u64,
}

/// Sums of one episode so far.
#[derive(Debug, Clone, Default)]
pub struct EpisodeAccumulator {
    slots: usize,
    return_sum: f64,
    rate_sum: f64,
    passes: usize,
    links: usize,
    margin_sum: f64,
    collisions: usize,
    violation_cost: f64,
    timeouts: u64,
    malformed: u64,
    non_finite: u64,
    stale: u64,
    rejected_malformed: u64,
    rejected_non_finite: u64,
    rejected_impostor: u64,
}

impl EpisodeAccumulator {
    /// Adds one slot; `status` may differ from `outcome.status` where the caller fell back before stepping.
    pub fn add(&mut self, cfg: &WorldConfig, outcome: &StepOutcome, status: &[ActionStatus]) {
        self.slots += 1;
        self.return_sum += outcome.reward;
        self.rate_sum += outcome.sum_rate;
        self.passes += outcome.sensing_passes;
        self.links += outcome.sensing_passes + outcome.sensing_violations;
        self.margin_sum += outcome.margin_sum;
        self.collisions += outcome.collision_pairs;
        self.violation_cost += outcome.violation_cost(cfg);
        for s in status {
            match s {
                ActionStatus::Accepted => {}
                ActionStatus::Timeout => self.timeouts += 1,
                ActionStatus::Malformed => self.malformed += 1,
                ActionStatus::NonFinite => self.non_finite += 1,
            }
        }
    }

    /// An action message for an earlier slot arrived and was dropped.
    pub fn count_stale(&mut self) {
        self.stale += 1;
    }

    /// An action message was rejected (the UAV may still send a valid one before the deadline).
    pub fn count_rejected(&mut self, why: ActionStatus) {
        match why {
            ActionStatus::NonFinite => self.rejected_non_finite += 1,
            _ => self.rejected_malformed += 1,
        }
    }

    /// An action message came from a publisher that is not the one registered for its UAV.
    pub fn count_impostor(&mut self) {
        self.rejected_impostor += 1;
    }

    pub fn finish(&self, episode: u64, seed: u64, num_uavs: usize) -> EpisodeReport {
        let per_slot = |x: f64| if self.slots == 0 { 0.0 } else { x / self.slots as f64 };
        let per_link = |x: f64| if self.links == 0 { 0.0 } else { x / self.links as f64 };
        EpisodeReport {
            episode,
            seed,
            num_uavs,
            slots: self.slots,
            episode_return: self.return_sum,
            comm_sum_rate: per_slot(self.rate_sum),
            sensing_pass_rate: per_link(self.passes as f64),
            sensing_margin: per_link(self.margin_sum),
            collision_risk: per_slot(self.collisions as f64),
            isac_violation_cost: per_slot(self.violation_cost),
            fallback_timeout: self.timeouts,
            fallback_malformed: self.malformed,
            fallback_non_finite: self.non_finite,
            stale_actions: self.stale,
            rejected_malformed: self.rejected_malformed,
            rejected_non_finite: self.rejected_non_finite,
            rejected_impostor: self.rejected_impostor,
        }
    }
}

/// Mean of each metric over episodes (the same sums as the table's mean row).
pub fn mean_report(reports: &[EpisodeReport]) -> Option<[f64; 6]> {
    let mut table = EpisodeTable::default();
    reports.iter().for_each(|r| table.add(r));
    table.mean()
}

fn metric_values(r: &EpisodeReport) -> [f64; 6] {
    [r.episode_return, r.comm_sum_rate, r.sensing_pass_rate, r.sensing_margin, r.collision_risk, r.isac_violation_cost]
}

/// A fixed-width table of episodes with a mean row, as the command-line runners print it.
pub fn format_table(reports: &[EpisodeReport]) -> String {
    let mut table = EpisodeTable::default();
    let mut s = table.header();
    for r in reports {
        s.push_str(&table.row(r));
    }
    s.push_str(&table.mean_row().unwrap_or_default());
    s
}

/// [`format_table`] one row at a time. It keeps the running sums only, so a world node that flies for hours
/// prints each episode as it ends instead of holding every report until it exits.
#[derive(Debug, Default, Clone)]
pub struct EpisodeTable {
    episodes: usize,
    num_uavs: usize,
    sums: [f64; 6],
}

impl EpisodeTable {
    pub fn header(&self) -> String {
        format!(
            "{:>7} {:>4} {:>10} {:>8} {:>7} {:>8} {:>10} {:>9} {:>9}\n",
            "episode", "M", "return", "comm", "pass", "margin", "coll.risk", "viol.cost", "fallbacks"
        )
    }

    /// The episode's row; the episode counts towards the mean.
    pub fn row(&mut self, r: &EpisodeReport) -> String {
        self.add(r);
        let fallbacks = r.fallback_timeout + r.fallback_malformed + r.fallback_non_finite;
        table_row(&r.episode.to_string(), r.num_uavs, metric_values(r), &fallbacks.to_string())
    }

    /// Counts the episode towards the mean without printing it.
    pub fn add(&mut self, r: &EpisodeReport) {
        if self.episodes == 0 {
            self.num_uavs = r.num_uavs;
        }
        self.episodes += 1;
        for (sum, v) in self.sums.iter_mut().zip(metric_values(r)) {
            *sum += v;
        }
    }

    /// The mean of each metric over the episodes so far; `None` before the first.
    pub fn mean(&self) -> Option<[f64; 6]> {
        let n = self.episodes as f64;
        (self.episodes > 0).then(|| self.sums.map(|sum| sum / n))
    }

    /// The mean row over the rows so far; `None` before the first.
    pub fn mean_row(&self) -> Option<String> {
        self.mean().map(|mean| table_row("mean", self.num_uavs, mean, ""))
    }
}

fn table_row(label: &str, m: usize, v: [f64; 6], fallbacks: &str) -> String {
    format!(
        "{:>7} {:>4} {:>10.2} {:>8.3} {:>7.3} {:>8.3} {:>10.3} {:>9.3} {:>9}\n",
        label, m, v[0], v[1], v[2], v[3], v[4], v[5], fallbacks
    )
}

impl EpisodeReport {
    /// The `/world/episode` message of this report.
    pub fn to_msg(&self, header: aeris_msgs::Header) -> aeris_msgs::EpisodeSummary {
        let n = |v: u64| v.min(u32::MAX as u64) as u32;
        aeris_msgs::EpisodeSummary {
            header,
            episode: n(self.episode),
            seed: self.seed,
            num_uavs: self.num_uavs as u32,
            slots: self.slots as u32,
            episode_return: self.episode_return,
            comm_sum_rate: self.comm_sum_rate,
            sensing_pass_rate: self.sensing_pass_rate,
            sensing_margin: self.sensing_margin,
            collision_risk: self.collision_risk,
            isac_violation_cost: self.isac_violation_cost,
            fallback_timeout: n(self.fallback_timeout),
            fallback_malformed: n(self.fallback_malformed),
            fallback_non_finite: n(self.fallback_non_finite),
            stale_actions: n(self.stale_actions),
            rejected_malformed: n(self.rejected_malformed),
            rejected_non_finite: n(self.rejected_non_finite),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(episode: u64, episode_return: f64, fallbacks: u64) -> EpisodeReport {
        let mut r = EpisodeAccumulator::default().finish(episode, 7, 3);
        r.episode_return = episode_return;
        r.comm_sum_rate = episode_return / 100.0;
        r.fallback_timeout = fallbacks;
        r
    }

    #[test]
    fn the_table_streamed_row_by_row_is_the_table_of_all_reports() {
        let reports: Vec<_> = (0..5).map(|e| report(e, 400.0 + 13.7 * e as f64, e % 2)).collect();
        let mut table = EpisodeTable::default();
        assert_eq!(table.mean_row(), None);
        let mut streamed = table.header();
        for r in &reports {
            streamed.push_str(&table.row(r));
        }
        streamed.push_str(&table.mean_row().expect("five rows"));
        assert_eq!(streamed, format_table(&reports));
        // 400 + 13.7 · (0 + 1 + 2 + 3 + 4) / 5 = 427.4; comm is return / 100.
        let mean = mean_report(&reports).expect("five reports");
        assert!((mean[0] - 427.4).abs() < 1e-9 && (mean[1] - 4.274).abs() < 1e-12, "mean {mean:?}");
        assert_eq!(mean_report(&[]), None);
        let last = streamed.lines().last().unwrap_or_default();
        assert!(last.starts_with("   mean    3") && last.contains("    427.40    4.274"), "mean row {last:?}");
        assert_eq!(streamed.lines().count(), 7);
    }
}
