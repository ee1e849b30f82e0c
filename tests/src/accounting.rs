//! Every message of a chaos run accounted for, each by its own evidence: the world's ledgers (what each
//! world start judged and published, written as it happened, so a SIGKILLed world's count survives), the
//! link emulator's record of every DDS sample it carried towards a host (delivered or dropped), the
//! impostor's own list of what it sent, and the bag. A message with no evidence of its fate is
//! unaccounted, and the run fails.

use crate::linkemu::SampleFates;
use crate::rtps::guid_hex;
use aeris_world::ledger::LedgerEntry;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::Instant;

/// How the messages of one kind ended: each fate with how many, in the order they are checked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Accounting {
    pub total: usize,
    pub fates: BTreeMap<&'static str, usize>,
    /// Messages with no evidence of any fate: each is a failure of the run.
    pub unaccounted: usize,
    /// Messages with two fates that exclude each other (judged by two worlds, recorded but in no ledger).
    pub contradictions: usize,
}

impl Accounting {
    fn add(&mut self, fate: &'static str) {
        self.total += 1;
        *self.fates.entry(fate).or_default() += 1;
    }

    /// Whether every message has exactly one fate: the rows add up to the total and none is missing.
    pub fn closes(&self) -> bool {
        self.unaccounted == 0 && self.contradictions == 0 && self.fates.values().sum::<usize>() == self.total
    }
}

/// One world start as its ledger tells it.
#[derive(Debug, Default)]
pub struct WorldStart {
    pub attempt: u64,
    /// The GUID (hex) of its `/world/state` writer.
    pub state_writer: String,
    /// (episode, slot, sequence number) of each state it published.
    pub states: Vec<(u64, u64, u64)>,
}

/// What the world starts' ledgers say: each action sample's verdicts (one per world that judged it), and
/// each start's states.
#[derive(Debug, Default)]
pub struct Ledgers {
    pub verdicts: HashMap<(String, i64), Vec<String>>,
    pub starts: Vec<WorldStart>,
}

impl Ledgers {
    /// From the ledger of each world start, in start order.
    pub fn new(per_start: &[Vec<LedgerEntry>]) -> Ledgers {
        let mut ledgers = Ledgers::default();
        for entries in per_start {
            for entry in entries {
                match entry {
                    LedgerEntry::Start { attempt, state_writer } => ledgers.starts.push(WorldStart {
                        attempt: *attempt,
                        state_writer: state_writer.clone(),
                        states: Vec::new(),
                    }),
                    LedgerEntry::Action { publisher, sequence, verdict, .. } => {
                        ledgers.verdicts.entry((publisher.clone(), *sequence)).or_default().push(verdict.clone())
                    }
                    LedgerEntry::State { episode, slot, sequence } => {
                        if let Some(start) = ledgers.starts.last_mut() {
                            start.states.push((*episode, *slot, *sequence));
                        }
                    }
                }
            }
        }
        ledgers
    }
}

/// The fates the link recorded towards one host, keyed as the ledgers key samples (gid hex, sequence).
pub type LinkFates = HashMap<(String, i64), crate::linkemu::SampleFate>;

/// The link's record towards one host as [`LinkFates`].
pub fn by_hex(fates: &SampleFates) -> LinkFates {
    fates.iter().map(|((guid, sn), fate)| ((guid_hex(guid), *sn), *fate)).collect()
}

/// What the evidence says of one sample.
enum Evidence {
    Fate(&'static str),
    Nothing,
    Contradiction,
}

impl Accounting {
    fn count(&mut self, evidence: Evidence) {
        match evidence {
            Evidence::Fate(fate) => self.add(fate),
            Evidence::Nothing => {
                self.total += 1;
                self.unaccounted += 1;
            }
            Evidence::Contradiction => {
                self.total += 1;
                self.contradictions += 1;
            }
        }
    }
}

/// When a world process ran: from its start to its kill or exit (`None`: still running).
pub type WorldsUp = [(Instant, Option<Instant>)];

fn world_up(worlds: &WorldsUp, at: Instant) -> bool {
    worlds.iter().any(|&(from, to)| from <= at && to.is_none_or(|to| at <= to))
}

/// The fate of one action sample sent towards the world's host, from the strongest evidence down.
fn action_fate(
    verdicts: Option<&Vec<String>>,
    link: Option<&crate::linkemu::SampleFate>,
    worlds: &WorldsUp,
) -> Evidence {
    if let Some(v) = verdicts {
        if v.len() > 1 {
            return Evidence::Contradiction;
        }
        return Evidence::Fate(match v[0].as_str() {
            "accepted" => "taken as the UAV's action",
            "repeat" => "judged: a repeat of the slot's action",
            "stale" => "judged: stale (an earlier slot)",
            "future" => "judged: rejected, a later slot",
            "impostor" => "judged: rejected, not the UAV's bound publisher",
            "wrong_uav" => "judged: rejected, wrong uav_id",
            "non_finite" => "judged: rejected, not finite",
            "malformed" => "judged: rejected, wrong length",
            "undecodable" => "judged: rejected, undecodable",
            _ => return Evidence::Contradiction,
        });
    }
    match link.map(|f| f.delivered) {
        Some(Some(at)) if world_up(worlds, at) => {
            Evidence::Fate("reached a running world that did not judge it (starting, killed or leaving)")
        }
        Some(Some(_)) => Evidence::Fate("arrived while no world was up"),
        Some(None) => Evidence::Fate("lost on the emulated link"),
        None => Evidence::Nothing,
    }
}

/// Every sample the impostors wrote: `sent` lists each impostor writer with the readers matched at each of
/// its samples; one not judged and never on the link must have been written while no world was matched
/// (fewer than `fleet_readers` readers: the world's and the recorder's).
pub fn impostor(
    sent: &[crate::rogue::Sent],
    ledgers: &Ledgers,
    (link, worlds): (&LinkFates, &WorldsUp),
    fleet_readers: usize,
) -> Accounting {
    let mut acc = Accounting::default();
    for (writer, readers) in sent.iter().flat_map(|s| &s.writers) {
        for (i, &matched) in readers.iter().enumerate() {
            let key = (writer.clone(), i as i64 + 1);
            acc.count(match action_fate(ledgers.verdicts.get(&key), link.get(&key), worlds) {
                Evidence::Nothing if matched < fleet_readers => {
                    Evidence::Fate("written while no world reader was matched")
                }
                evidence => evidence,
            });
        }
    }
    acc
}

/// Every action sample of the actors that a world judged or the link carried towards the world's host:
/// the actors' writers are those the ledgers name that are not an impostor's; a sequence number below a
/// writer's highest that neither knows is unaccounted (an actor writes only in answer to a world, so a
/// sample it wrote before its last seen one went towards a world).
pub fn actions(impostors: &BTreeSet<String>, ledgers: &Ledgers, (link, worlds): (&LinkFates, &WorldsUp)) -> Accounting {
    let mut highest: BTreeMap<&str, i64> = BTreeMap::new();
    for (writer, sn) in ledgers.verdicts.keys().filter(|(w, _)| !impostors.contains(w)) {
        let h = highest.entry(writer.as_str()).or_default();
        *h = (*h).max(*sn);
    }
    for (writer, sn) in link.keys() {
        if let Some(h) = highest.get_mut(writer.as_str()) {
            *h = (*h).max(*sn);
        }
    }
    let mut acc = Accounting::default();
    for (writer, &last) in &highest {
        for sn in 1..=last {
            let key = (writer.to_string(), sn);
            acc.count(action_fate(ledgers.verdicts.get(&key), link.get(&key), worlds));
        }
    }
    acc
}

/// Every state a world start published (its ledger) against the bag's states (attempt, episode, slot) and
/// the link's record towards the recorder's host. Only a world that was killed (every start but the last)
/// may have published a state the bag lacks; a recorded state that no ledger lists contradicts them.
pub fn states(ledgers: &Ledgers, recorded: &BTreeSet<(u64, u64, u64)>, link: &LinkFates) -> Accounting {
    let mut acc = Accounting::default();
    let mut published = BTreeSet::new();
    let last = ledgers.starts.len().saturating_sub(1);
    for (n, start) in ledgers.starts.iter().enumerate() {
        for &(episode, slot, sequence) in &start.states {
            published.insert((start.attempt, episode, slot));
            if recorded.contains(&(start.attempt, episode, slot)) {
                acc.add("recorded in the bag");
                continue;
            }
            // The last world exited after the recorder counted all it sent: its states are all in the bag.
            // A killed world's may be anywhere on the way (a stopped recorder's full socket drops what
            // the link delivered; only the killed writer would have resent it).
            acc.count(match link.get(&(start.state_writer.clone(), sequence as i64)) {
                _ if n == last => Evidence::Nothing,
                Some(f) if f.delivered.is_some() => {
                    Evidence::Fate("reached the recorder's host, its world killed before it was taken")
                }
                Some(_) => Evidence::Fate("lost on the emulated link, its world killed before resending"),
                None => Evidence::Fate("never left its world's host, the world killed first"),
            });
        }
    }
    acc.contradictions += recorded.difference(&published).count();
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linkemu::SampleFate;
    use std::time::Duration;

    fn guid(last: u8) -> crate::rtps::Guid {
        let mut g = [0u8; 16];
        g[15] = last;
        g
    }

    fn action(publisher: &crate::rtps::Guid, sequence: i64, verdict: &str) -> LedgerEntry {
        LedgerEntry::Action {
            uav: 0,
            publisher: guid_hex(publisher),
            sequence,
            episode: 0,
            slot: 0,
            verdict: verdict.into(),
        }
    }

    #[test]
    fn each_impostor_sample_gets_the_fate_its_evidence_shows_and_one_without_any_is_unaccounted() {
        let imp = guid(3);
        let start = LedgerEntry::Start { attempt: 1, state_writer: guid_hex(&guid(9)) };
        // Samples 1, 2 judged by the first world, 5 by the second; 3 dropped, 4 delivered to a dead world's
        // host; 6 written with no world matched; 7 on no evidence at all.
        let ledgers = Ledgers::new(&[
            vec![start.clone(), action(&imp, 1, "impostor"), action(&imp, 2, "undecodable")],
            vec![start, action(&imp, 5, "non_finite")],
        ]);
        // One world ran until t0 + 10 s, the next from t0 + 20 s on; sample 4 arrived in between, 7 later.
        let t0 = Instant::now();
        let at = |s| t0 + Duration::from_secs(s);
        let worlds = [(t0, Some(at(10))), (at(20), None)];
        let mut fates = SampleFates::new();
        fates.insert((imp, 3), SampleFate { delivered: None, dropped: true });
        fates.insert((imp, 4), SampleFate { delivered: Some(at(15)), dropped: false });
        let sent = crate::rogue::Sent { writers: vec![(guid_hex(&imp), vec![2, 2, 2, 2, 2, 1, 2])] };
        let acc = impostor(std::slice::from_ref(&sent), &ledgers, (&by_hex(&fates), &worlds), 2);
        assert_eq!((acc.total, acc.unaccounted, acc.contradictions), (7, 1, 0));
        assert_eq!(acc.fates["lost on the emulated link"], 1);
        assert_eq!(acc.fates["arrived while no world was up"], 1);
        assert_eq!(acc.fates["written while no world reader was matched"], 1);
        assert!(!acc.closes());
        // Evidence for sample 7 closes the account; a sample judged by two worlds contradicts it.
        fates.insert((imp, 7), SampleFate { delivered: Some(at(25)), dropped: true });
        let acc = impostor(std::slice::from_ref(&sent), &ledgers, (&by_hex(&fates), &worlds), 2);
        assert!(acc.closes(), "{acc:?}");
        assert_eq!(acc.fates["reached a running world that did not judge it (starting, killed or leaving)"], 1);
        let twice = Ledgers::new(&[vec![action(&imp, 1, "impostor"), action(&imp, 1, "impostor")]]);
        assert_eq!(impostor(&[sent], &twice, (&by_hex(&fates), &worlds), 2).contradictions, 1);
    }

    #[test]
    fn an_actor_sample_below_its_last_seen_one_with_no_evidence_is_unaccounted() {
        let actor = guid(4);
        let ledgers = Ledgers::new(&[vec![action(&actor, 1, "accepted"), action(&actor, 4, "stale")]]);
        let worlds = [(Instant::now(), None)];
        let mut fates = SampleFates::new();
        fates.insert((actor, 2), SampleFate { delivered: None, dropped: true });
        let acc = actions(&BTreeSet::new(), &ledgers, (&by_hex(&fates), &worlds));
        assert_eq!((acc.total, acc.unaccounted), (4, 1), "{acc:?}");
        fates.insert((actor, 3), SampleFate { delivered: Some(Instant::now()), dropped: false });
        assert!(actions(&BTreeSet::new(), &ledgers, (&by_hex(&fates), &worlds)).closes());
        // An impostor's writer is not an actor's.
        assert_eq!(actions(&[guid_hex(&actor)].into(), &ledgers, (&by_hex(&fates), &worlds)).total, 0);
    }

    #[test]
    fn a_state_missing_from_the_bag_is_accounted_for_only_by_a_killed_world_or_the_link() {
        let (w1, w2) = (guid(1), guid(2));
        let state = |slot, sequence| LedgerEntry::State { episode: 0, slot, sequence };
        let ledgers = Ledgers::new(&[
            vec![
                LedgerEntry::Start { attempt: 10, state_writer: guid_hex(&w1) },
                state(0, 1),
                state(1, 2),
                state(2, 3),
            ],
            vec![LedgerEntry::Start { attempt: 20, state_writer: guid_hex(&w2) }, state(0, 1), state(1, 2)],
        ]);
        let mut fates = SampleFates::new();
        fates.insert((w1, 2), SampleFate { delivered: None, dropped: true });
        let recorded: BTreeSet<_> = [(10, 0, 0), (20, 0, 0)].into();
        let acc = states(&ledgers, &recorded, &by_hex(&fates));
        // World 1's slot 1 was lost on the link, its slot 2 never left; the last world's slot 1 must be in
        // the bag (that world waited for the recorder before it left).
        assert_eq!((acc.total, acc.unaccounted, acc.contradictions), (5, 1, 0), "{acc:?}");
        let all: BTreeSet<_> = [(10, 0, 0), (20, 0, 0), (20, 0, 1)].into();
        assert!(states(&ledgers, &all, &by_hex(&fates)).closes());
        // A recorded state no ledger lists contradicts the ledgers.
        let extra: BTreeSet<_> = [(10, 0, 0), (20, 0, 0), (20, 0, 1), (30, 0, 0)].into();
        assert_eq!(states(&ledgers, &extra, &by_hex(&fates)).contradictions, 1);
    }
}
