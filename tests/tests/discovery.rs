//! Discovery under a crowd: one participant keeps adding endpoints to a topic that dozens of remote
//! endpoints share while other participants join and leave. Each new local endpoint makes RustDDS's
//! discovery thread send one notification per matching remote endpoint to the participant's event loop
//! (a 32-slot channel), and each new remote participant makes it queue one that the event loop can only
//! handle under the DiscoveryDB read lock. Unpatched, the discovery thread held that read lock while it
//! sent; with the application thread waiting for the write lock (its next endpoint), the event loop
//! could not take the read lock to drain the channel, and all three waited for good (a soak's actor
//! stalled at start-up that way; nodes/third_party/rustdds/patches/0007).

use aeris_ros::ros2_client::dds::rustdds::{self, policy, DomainParticipant, QosPolicies, QosPolicyBuilder, TopicKind};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

#[derive(Serialize, Deserialize)]
struct Ping {
    n: u32,
}

const TOPIC: &str = "discovery_crowd";
/// Participants present from the start, each with this many writers and readers on the topic.
const CROWD: usize = 6;
const ENDPOINTS_EACH: usize = 6;
/// Writer-and-reader pairs the observed participant adds, one after the other.
const ROUNDS: u32 = 80;
/// Far beyond what one endpoint takes to create on a loaded 2-core machine (milliseconds).
const STUCK_AFTER: Duration = Duration::from_secs(30);

fn qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) })
        .history(policy::History::KeepLast { depth: 1 })
        .build()
}

/// A participant with `pairs` writers and readers on the topic, kept alive together.
struct Member {
    _writers: Vec<rustdds::no_key::DataWriter<Ping>>,
    _readers: Vec<rustdds::no_key::DataReader<Ping>>,
    _participant: DomainParticipant,
}

fn member(domain: u16, pairs: usize) -> Member {
    let participant = DomainParticipant::new(domain).expect("participant");
    let topic = participant.create_topic(TOPIC.into(), "Ping".into(), &qos(), TopicKind::NoKey).expect("topic");
    let publisher = participant.create_publisher(&qos()).expect("publisher");
    let subscriber = participant.create_subscriber(&qos()).expect("subscriber");
    let writers = (0..pairs).map(|_| publisher.create_datawriter_no_key_cdr(&topic, None).expect("writer"));
    let readers = (0..pairs).map(|_| subscriber.create_datareader_no_key_cdr(&topic, None).expect("reader"));
    Member { _writers: writers.collect(), _readers: readers.collect(), _participant: participant }
}

#[test]
fn endpoints_created_while_participants_come_and_go_are_all_created() {
    let domain = aeris_sitl::unique_domain();
    let crowd: Vec<Member> = (0..CROWD).map(|_| member(domain, ENDPOINTS_EACH)).collect();
    let stop = Arc::new(AtomicBool::new(false));
    // Newcomers make the observed participant's discovery queue ParticipantUpdated notifications.
    let churn = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut recent = std::collections::VecDeque::new();
            while !stop.load(Ordering::SeqCst) {
                recent.push_back(member(domain, 2));
                if recent.len() > 4 {
                    recent.pop_front();
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let (progress, rounds_done) = mpsc::channel();
    // Detached: if it deadlocks, the thread stays stuck and the test fails on the timeout below.
    std::thread::spawn(move || {
        let participant = DomainParticipant::new(domain).expect("participant");
        let topic = participant.create_topic(TOPIC.into(), "Ping".into(), &qos(), TopicKind::NoKey).expect("topic");
        let publisher = participant.create_publisher(&qos()).expect("publisher");
        let subscriber = participant.create_subscriber(&qos()).expect("subscriber");
        let mut held = Vec::new();
        for round in 0..ROUNDS {
            let writer = publisher.create_datawriter_no_key_cdr::<Ping>(&topic, None).expect("writer");
            let reader = subscriber.create_datareader_no_key_cdr::<Ping>(&topic, None).expect("reader");
            held.push((writer, reader));
            if progress.send(round).is_err() {
                return;
            }
        }
    });
    let mut done = 0;
    while done < ROUNDS {
        match rounds_done.recv_timeout(STUCK_AFTER) {
            Ok(_) => done += 1,
            Err(e) => {
                stop.store(true, Ordering::SeqCst);
                panic!(
                    "{done} of {ROUNDS} writer-and-reader pairs created, then none for {STUCK_AFTER:?} ({e}): \
                     the participant's discovery, event loop and application thread wait on each other"
                );
            }
        }
    }
    stop.store(true, Ordering::SeqCst);
    churn.join().expect("churn thread");
    drop(crowd);
}
