//! The lockstep's decisions for one control slot, without DDS: which action message counts for which UAV,
//! which is dropped and why, and what each UAV flies when the slot closes. The world node feeds it every
//! action message it receives for the slot; the unit tests below feed it every kind of message.

use aeris_msgs::UavAction;
use isac::{resolve_action, Action, ActionStatus, EpisodeAccumulator, FALLBACK_ACTION};

/// Which publisher speaks for each UAV. Without DDS Security anyone on the domain can publish on
/// `/uavN/action`; binding each UAV to the first publisher whose valid action was taken keeps a second
/// process from steering it (trust on first use), while a restarted actor (a new publisher after the
/// registered one went silent) can take over.
pub struct PublisherRegistry<G> {
    registered: Vec<Option<G>>,
    silent_slots: Vec<u32>,
    rebind_after_slots: u32,
}

impl<G: PartialEq + Copy> PublisherRegistry<G> {
    pub fn new(uavs: usize, rebind_after_slots: u32) -> Self {
        PublisherRegistry { registered: vec![None; uavs], silent_slots: vec![0; uavs], rebind_after_slots }
    }

    /// Whether `publisher` may speak for `uav`: none is bound yet, it is the bound one, or the bound one
    /// has been silent for `rebind_after_slots` slots.
    fn admits(&self, uav: usize, publisher: G) -> bool {
        match self.registered[uav] {
            None => true,
            Some(r) => r == publisher || self.silent_slots[uav] >= self.rebind_after_slots,
        }
    }

    /// Binds `uav` to `publisher` (after its valid action was taken); returns the publisher it replaced.
    fn register(&mut self, uav: usize, publisher: G) -> Option<G> {
        let previous = self.registered[uav].replace(publisher);
        previous.filter(|p| *p != publisher)
    }

    fn end_slot(&mut self, chosen: &[Option<Action>]) {
        for (silent, c) in self.silent_slots.iter_mut().zip(chosen) {
            *silent = if c.is_some() { 0 } else { silent.saturating_add(1) };
        }
    }
}

/// What became of one action message.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict<G> {
    /// Taken as the UAV's action for this slot; `replaced` is the publisher it took over from, if any.
    Accepted { replaced: Option<G> },
    /// Another message for a UAV whose action this slot already has (an answer to a re-sent observation).
    Repeat,
    /// For an earlier slot: dropped.
    Stale,
    /// For a later slot than the world is at: rejected.
    Future { episode: u64, slot: u64 },
    /// From a publisher that is not the one bound to this UAV: rejected.
    Impostor,
    /// Its `uav_id` is not the UAV whose topic it came on: rejected.
    WrongUav { claimed: u32 },
    /// Undecodable, the wrong length or not finite: rejected (the UAV may still send a valid one).
    Rejected(ActionStatus),
}

impl<G> Verdict<G> {
    /// The verdict's name in the world's ledger.
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Accepted { .. } => "accepted",
            Verdict::Repeat => "repeat",
            Verdict::Stale => "stale",
            Verdict::Future { .. } => "future",
            Verdict::Impostor => "impostor",
            Verdict::WrongUav { .. } => "wrong_uav",
            Verdict::Rejected(ActionStatus::NonFinite) => "non_finite",
            Verdict::Rejected(_) => "malformed",
        }
    }

    /// Adds this verdict to the episode's counts of dropped and rejected messages.
    pub fn count_into(&self, acc: &mut EpisodeAccumulator) {
        match self {
            Verdict::Accepted { .. } | Verdict::Repeat => {}
            Verdict::Stale => acc.count_stale(),
            Verdict::Impostor => acc.count_impostor(),
            Verdict::Future { .. } | Verdict::WrongUav { .. } => acc.count_rejected(ActionStatus::Malformed),
            Verdict::Rejected(why) => acc.count_rejected(*why),
        }
    }
}

/// The joint action a slot closes with, and why each UAV flies what it flies.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedSlot {
    /// One action per UAV: the accepted one, or the fallback.
    pub joint: Vec<Action>,
    /// Accepted, or the reason for the fallback: the last rejection, else the timeout.
    pub status: Vec<ActionStatus>,
}

/// Collects the actions of slot `slot` of episode `episode`.
pub struct SlotCollector<'r, G> {
    episode: u64,
    slot: u64,
    chosen: Vec<Option<Action>>,
    reason: Vec<ActionStatus>,
    registry: &'r mut PublisherRegistry<G>,
}

impl<'r, G: PartialEq + Copy> SlotCollector<'r, G> {
    pub fn new(registry: &'r mut PublisherRegistry<G>, episode: u64, slot: u64) -> Self {
        let m = registry.registered.len();
        SlotCollector { episode, slot, chosen: vec![None; m], reason: vec![ActionStatus::Timeout; m], registry }
    }

    /// Judges a message that arrived on UAV `uav`'s action topic from `publisher`.
    pub fn offer(&mut self, uav: usize, publisher: G, msg: &UavAction) -> Verdict<G> {
        if !self.registry.admits(uav, publisher) {
            return Verdict::Impostor;
        }
        let (episode, slot) = (u64::from(msg.episode), u64::from(msg.slot));
        if (episode, slot) < (self.episode, self.slot) {
            return Verdict::Stale;
        }
        if (episode, slot) > (self.episode, self.slot) {
            return Verdict::Future { episode, slot };
        }
        if self.chosen[uav].is_some() {
            return Verdict::Repeat;
        }
        if msg.uav_id as usize != uav {
            self.reason[uav] = ActionStatus::Malformed;
            return Verdict::WrongUav { claimed: msg.uav_id };
        }
        match resolve_action(&msg.action) {
            (action, ActionStatus::Accepted) => {
                self.chosen[uav] = Some(action);
                Verdict::Accepted { replaced: self.registry.register(uav, publisher) }
            }
            (_, why) => {
                self.reason[uav] = why;
                Verdict::Rejected(why)
            }
        }
    }

    /// A message on UAV `uav`'s action topic that did not decode.
    pub fn offer_undecodable(&mut self, uav: usize) -> Verdict<G> {
        self.reason[uav] = ActionStatus::Malformed;
        Verdict::Rejected(ActionStatus::Malformed)
    }

    /// The UAVs whose action this slot does not have yet.
    pub fn missing(&self) -> impl Iterator<Item = usize> + '_ {
        self.chosen.iter().enumerate().filter(|(_, c)| c.is_none()).map(|(uav, _)| uav)
    }

    pub fn is_complete(&self) -> bool {
        self.chosen.iter().all(Option::is_some)
    }

    /// Ends the slot (at the deadline or once complete): every UAV without an accepted action gets the
    /// fallback, and the registry learns who was silent.
    pub fn close(self) -> ClosedSlot {
        self.registry.end_slot(&self.chosen);
        let status =
            self.chosen.iter().zip(&self.reason).map(|(c, r)| if c.is_some() { ActionStatus::Accepted } else { *r });
        ClosedSlot {
            status: status.collect(),
            joint: self.chosen.iter().map(|c| c.unwrap_or(FALLBACK_ACTION)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: Action = [0.5, -0.5, 0.0, 0.1, 0.2, 2.0];

    fn msg(episode: u32, slot: u32, uav: u32, action: &[f32]) -> UavAction {
        UavAction { episode, slot, uav_id: uav, action: action.to_vec(), ..Default::default() }
    }

    #[test]
    fn a_valid_action_is_taken_clamped_and_a_silent_uav_times_out() {
        let mut registry = PublisherRegistry::new(2, 3);
        let mut slot = SlotCollector::new(&mut registry, 4, 7);
        assert_eq!(slot.offer(0, 'a', &msg(4, 7, 0, &GOOD)), Verdict::Accepted { replaced: None });
        assert_eq!(slot.missing().collect::<Vec<_>>(), [1]);
        assert!(!slot.is_complete());
        let closed = slot.close();
        assert_eq!(closed.joint, [[0.5, -0.5, 0.0, 0.1, 0.2, 1.0], FALLBACK_ACTION]);
        assert_eq!(closed.status, [ActionStatus::Accepted, ActionStatus::Timeout]);
    }

    #[test]
    fn messages_for_other_slots_are_stale_or_from_the_future() {
        let mut registry = PublisherRegistry::new(1, 3);
        let mut slot = SlotCollector::new(&mut registry, 4, 7);
        // A late answer to the previous slot, the previous episode's last slot, and a later slot.
        assert_eq!(slot.offer(0, 'a', &msg(4, 6, 0, &GOOD)), Verdict::Stale);
        assert_eq!(slot.offer(0, 'a', &msg(3, 199, 0, &GOOD)), Verdict::Stale);
        assert_eq!(slot.offer(0, 'a', &msg(4, 8, 0, &GOOD)), Verdict::Future { episode: 4, slot: 8 });
        assert_eq!(slot.offer(0, 'a', &msg(5, 0, 0, &GOOD)), Verdict::Future { episode: 5, slot: 0 });
        // None of them decides the slot, nor sets a fallback reason.
        assert_eq!(slot.close().status, [ActionStatus::Timeout]);
    }

    #[test]
    fn an_answer_after_the_slot_closed_is_stale_in_the_next() {
        let mut registry = PublisherRegistry::new(1, 3);
        assert_eq!(SlotCollector::new(&mut registry, 0, 0).close().status, [ActionStatus::Timeout]);
        let mut next = SlotCollector::new(&mut registry, 0, 1);
        assert_eq!(next.offer(0, 'a', &msg(0, 0, 0, &GOOD)), Verdict::Stale);
        assert_eq!(next.offer(0, 'a', &msg(0, 1, 0, &GOOD)), Verdict::Accepted { replaced: None });
    }

    #[test]
    fn the_first_valid_action_stands_and_repeats_change_nothing() {
        let mut registry = PublisherRegistry::new(1, 3);
        let mut slot = SlotCollector::new(&mut registry, 0, 0);
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &GOOD)), Verdict::Accepted { replaced: None });
        assert!(slot.is_complete());
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &[0.0; 6])), Verdict::Repeat);
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &[f32::NAN; 6])), Verdict::Repeat);
        assert_eq!(slot.close().joint[0], [0.5, -0.5, 0.0, 0.1, 0.2, 1.0]);
    }

    #[test]
    fn non_finite_wrong_length_wrong_uav_and_undecodable_are_rejected_with_their_reason() {
        let mut registry = PublisherRegistry::new(4, 3);
        let mut slot = SlotCollector::new(&mut registry, 0, 0);
        let nan = [0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &nan)), Verdict::Rejected(ActionStatus::NonFinite));
        assert_eq!(slot.offer(1, 'b', &msg(0, 0, 1, &[0.0; 5])), Verdict::Rejected(ActionStatus::Malformed));
        assert_eq!(slot.offer(2, 'c', &msg(0, 0, 3, &GOOD)), Verdict::WrongUav { claimed: 3 });
        assert_eq!(slot.offer_undecodable(3), Verdict::Rejected(ActionStatus::Malformed));
        let closed = slot.close();
        assert_eq!(closed.joint, [FALLBACK_ACTION; 4]);
        use ActionStatus::*;
        assert_eq!(closed.status, [NonFinite, Malformed, Malformed, Malformed]);
    }

    #[test]
    fn a_valid_action_after_a_rejected_one_still_counts() {
        let mut registry = PublisherRegistry::new(1, 3);
        let mut slot = SlotCollector::new(&mut registry, 0, 0);
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &[f32::INFINITY; 6])), Verdict::Rejected(ActionStatus::NonFinite));
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &GOOD)), Verdict::Accepted { replaced: None });
        assert_eq!(slot.close().status, [ActionStatus::Accepted]);
    }

    #[test]
    fn an_impostor_is_refused_until_the_bound_publisher_falls_silent_then_rebinds() {
        let mut registry = PublisherRegistry::new(2, 3);
        let mut slot = SlotCollector::new(&mut registry, 0, 0);
        assert_eq!(slot.offer(0, 'a', &msg(0, 0, 0, &GOOD)), Verdict::Accepted { replaced: None });
        assert_eq!(
            slot.offer(1, 'a', &msg(0, 0, 1, &GOOD)),
            Verdict::Accepted { replaced: None },
            "UAVs are bound separately"
        );
        slot.close();
        // 'b' is refused while 'a' answers, and after two silent slots of 'a'; the third lets it in.
        for t in 1..=3 {
            let mut slot = SlotCollector::new(&mut registry, 0, t);
            assert_eq!(slot.offer(0, 'b', &msg(0, t as u32, 0, &GOOD)), Verdict::Impostor, "slot {t}");
            assert_eq!(slot.close().status[0], ActionStatus::Timeout);
        }
        let mut slot = SlotCollector::new(&mut registry, 0, 4);
        assert_eq!(slot.offer(0, 'b', &msg(0, 4, 0, &GOOD)), Verdict::Accepted { replaced: Some('a') });
        slot.close();
        let mut slot = SlotCollector::new(&mut registry, 0, 5);
        assert_eq!(slot.offer(0, 'a', &msg(0, 5, 0, &GOOD)), Verdict::Impostor, "the old publisher is now refused");
        // An impostor is judged before anything else: its stale message is not counted as stale.
        assert_eq!(slot.offer(0, 'a', &msg(0, 1, 0, &GOOD)), Verdict::Impostor);
    }

    #[test]
    fn verdicts_count_into_the_episode_report() {
        let mut acc = EpisodeAccumulator::default();
        let verdicts: [Verdict<char>; 8] = [
            Verdict::Accepted { replaced: None },
            Verdict::Repeat,
            Verdict::Stale,
            Verdict::Stale,
            Verdict::Impostor,
            Verdict::Future { episode: 1, slot: 0 },
            Verdict::WrongUav { claimed: 9 },
            Verdict::Rejected(ActionStatus::NonFinite),
        ];
        for v in &verdicts {
            v.count_into(&mut acc);
        }
        let report = acc.finish(0, 0, 1);
        assert_eq!(
            (report.stale_actions, report.rejected_impostor, report.rejected_malformed, report.rejected_non_finite),
            (2, 1, 2, 1)
        );
    }
}
