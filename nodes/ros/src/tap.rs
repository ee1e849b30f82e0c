//! What recording nodes (`recorder`, `trainer capture`) share: a reader of any contract topic whose samples
//! come out as CDR bytes with their times and publisher, and the tally of what was written that they
//! publish on `/recorder/status`, so a world node can stay until its last samples are in the bag.

use crate::{qos, RateLimitedLog, RosError, RosNode};
use aeris_msgs::contract::{Topic, TopicVisitor};
use aeris_msgs::{to_cdr, Header, RecorderStatus, RosMessage, Time};
use ros2_client::qos::History;
use ros2_client::{Gid, Publisher, QosProfile, Subscription};
use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A recording reader keeps a deep queue, so a burst is not overwritten before it is written.
const TAP_HISTORY: History = History::KeepLast { depth: 1000 };

/// A recording node reads volatile: a bag holds what was published while it recorded.
pub const TAP_QOS: QosProfile = qos::reliable_volatile().history(TAP_HISTORY);

/// A live viewer reads with the contract's durability (and a recording node's depth), so one started
/// after the world still gets the last sample of every latched topic.
pub const fn contract_tap_qos(topic: Topic) -> QosProfile {
    qos::profile(topic.qos()).history(TAP_HISTORY)
}

/// One sample as a bag stores it.
pub struct Sample {
    pub cdr: Vec<u8>,
    /// When this process received it (ns since the epoch; now if DDS did not say).
    pub received_ns: u64,
    /// The publisher's source timestamp (the receive time if it sent none).
    pub published_ns: u64,
    pub publisher: Gid,
}

/// A reader of one topic, whatever its message type.
pub trait Tap {
    fn topic(&self) -> &str;
    /// The next waiting sample; `Ok(None)` when none is waiting, `Err` naming the problem for one that
    /// could not be decoded (it is consumed).
    fn take(&self) -> Result<Option<Sample>, String>;
}

struct Typed<M: RosMessage + 'static> {
    name: String,
    sub: Subscription<M>,
}

impl<M: RosMessage + 'static> Tap for Typed<M> {
    fn topic(&self) -> &str {
        &self.name
    }

    fn take(&self) -> Result<Option<Sample>, String> {
        let Some((msg, info)) = self.sub.take().map_err(|e| format!("{}: undecodable sample: {e:?}", self.name))?
        else {
            return Ok(None);
        };
        let received_ns = info.received_timestamp().map_or_else(now_ns, |t| t.to_nanos().max(0) as u64);
        let published_ns = info.source_timestamp().map_or(received_ns, |t| t.to_nanos().max(0) as u64);
        let cdr = to_cdr(&msg).map_err(|e| format!("{}: re-encoding a sample: {e}", self.name))?;
        Ok(Some(Sample { cdr, received_ns, published_ns, publisher: info.publisher_gid() }))
    }
}

/// A reader of `topic` in `node`'s namespace with `qos` (a recording node's is [`TAP_QOS`]); its
/// [`Tap::topic`] is the fully qualified name.
pub fn tap(node: &mut RosNode, topic: Topic, qos: QosProfile) -> Result<Box<dyn Tap>, RosError> {
    struct Subscribe<'a>(&'a mut RosNode, QosProfile);
    impl TopicVisitor for Subscribe<'_> {
        type Output = Result<Box<dyn Tap>, RosError>;
        fn visit<M: RosMessage + 'static>(self, topic: Topic) -> Self::Output {
            let name = self.0.topic_name(topic);
            let sub = self.0.subscription::<M>(&name, self.1)?;
            Ok(Box::new(Typed::<M> { name, sub }))
        }
    }
    topic.visit(Subscribe(node, qos))
}

/// Takes every sample waiting on `tap` and hands it to `write`, then counts it in `tally`; a sample that
/// cannot be decoded is logged (rate-limited) and skipped. Returns how many were written.
pub fn drain<E>(
    tap: &dyn Tap,
    tally: &mut StatusTally,
    log: &mut RateLimitedLog,
    mut write: impl FnMut(&Sample) -> Result<(), E>,
) -> Result<usize, E> {
    let mut n = 0;
    loop {
        match tap.take() {
            Ok(Some(sample)) => {
                write(&sample)?;
                tally.count(tap.topic(), sample.publisher);
                n += 1;
            }
            Ok(None) => return Ok(n),
            Err(e) => log.warn(|| e),
        }
    }
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// A publisher's GID as `/recorder/status` writes it: its 16 bytes in hex.
pub fn gid_hex(gid: Gid) -> String {
    guid_hex(&gid.to_bytes16())
}

/// A DDS GUID's 16 bytes (prefix and entity id), or its 12-byte prefix, as lowercase hex digits, as
/// [`gid_hex`] writes them.
pub fn guid_hex(guid: &[u8]) -> String {
    guid.iter().map(|b| format!("{b:02x}")).collect()
}

/// Counts what a recording node wrote, per (topic, publisher), and publishes it on `/recorder/status`
/// when it changed, at most every `MIN_INTERVAL`.
pub struct StatusTally {
    publisher: Publisher<RecorderStatus>,
    /// The status topic's fully qualified name, for log lines.
    topic: String,
    bag: String,
    counts: BTreeMap<(String, String), u64>,
    changed: bool,
    last_sent: Option<Instant>,
}

impl StatusTally {
    const MIN_INTERVAL: Duration = Duration::from_millis(20);

    pub fn new(node: &mut RosNode, bag: &str) -> Result<Self, RosError> {
        let topic = node.topic_name(Topic::RecorderStatus);
        let publisher = node.publisher(&topic, qos::RECORDER_STATUS)?;
        let counts = BTreeMap::new();
        Ok(StatusTally { publisher, topic, bag: bag.to_string(), counts, changed: true, last_sent: None })
    }

    /// Lists `topic` as recorded before any of its samples arrived (an entry with no publisher and 0), so
    /// a world does not take a recorder that has heard nothing of a topic yet for one that skips it.
    pub fn recording(&mut self, topic: &str) {
        self.counts.entry((topic.to_string(), String::new())).or_default();
        self.changed = true;
    }

    pub fn count(&mut self, topic: &str, publisher: Gid) {
        *self.counts.entry((topic.to_string(), gid_hex(publisher))).or_default() += 1;
        self.changed = true;
    }

    /// Publishes the counts if they changed and the last status is old enough.
    pub fn tick(&mut self) {
        if self.changed && self.last_sent.is_none_or(|t| t.elapsed() >= Self::MIN_INTERVAL) {
            self.send(false);
        }
    }

    /// Publishes the final counts with `finished` set.
    pub fn finish(&mut self) {
        self.send(true);
    }

    fn send(&mut self, finished: bool) {
        let now = now_ns();
        let msg = RecorderStatus {
            header: Header {
                stamp: Time { sec: (now / 1_000_000_000) as i32, nanosec: (now % 1_000_000_000) as u32 },
                frame_id: String::new(),
            },
            bag: self.bag.clone(),
            topics: self.counts.keys().map(|(t, _)| t.clone()).collect(),
            publishers: self.counts.keys().map(|(_, p)| p.clone()).collect(),
            received: self.counts.values().copied().collect(),
            finished,
        };
        match self.publisher.publish(msg) {
            Ok(()) => {
                self.changed = false;
                self.last_sent = Some(Instant::now());
            }
            Err(e) => tracing::warn!("publishing {}: {e:?}", self.topic),
        }
    }
}
