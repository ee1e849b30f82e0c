//! A process that is not part of the fleet, publishing on `/uav0/action`: garbage, or well-formed actions
//! trying to steer UAV 0 (the impostor tests, with DDS Security off and on).

use aeris_msgs::{Header, UavAction, UavObservation};
use aeris_ros::{qos, RosArgs, RosNode};
use futures::StreamExt;
use std::time::Duration;

/// A payload that is not a UavAction, sent under UavAction's type name: what a broken or hostile peer
/// can put on the wire.
#[derive(serde::Serialize, Debug)]
struct Garbage {
    junk: Vec<u8>,
}

/// What the rogue sends.
#[derive(Clone, Copy, PartialEq)]
pub enum Mode {
    /// Bad actions: NaN, wrong length, wrong uav_id, undecodable bytes.
    Garbage,
    /// Well-formed actions for UAV 0 (full speed along +x, +y, up) for slots `first..=last`: a process
    /// that is not part of the fleet trying to steer a UAV. Stopping a few slots before the horizon lets a
    /// test count every message: answers to the final slots can still be in flight when the world exits.
    ValidBetween { first: u32, last: u32 },
    /// Well-formed actions for UAV 0 for every slot of the first `horizon` of episode 0, over and over,
    /// without waiting for observations: for a participant that cannot even see the fleet (DDS Security).
    Blind { horizon: u32 },
}

/// What the rogue sent, per writer: its GUID (as the nodes print a gid) and, for each of its samples in
/// order (sequence numbers 1, 2, …), how many readers were matched when it was written.
#[derive(Debug, Clone, Default)]
pub struct Sent {
    pub writers: Vec<(String, Vec<usize>)>,
}

impl Sent {
    pub fn total(&self) -> usize {
        self.writers.iter().map(|(_, samples)| samples.len()).sum()
    }
}

/// Answers `/uav0/observation` as `mode` says until `stop` is set; returns how many messages it sent.
pub fn run(domain: u16, stop: std::sync::Arc<std::sync::atomic::AtomicBool>, mode: Mode) -> usize {
    run_as(domain, 0, stop, mode).total()
}

/// The same for UAV `uav`'s topics (the modes' "UAV 0" read as this one), saying what it sent per writer.
pub fn run_as(domain: u16, uav: u32, stop: std::sync::Arc<std::sync::atomic::AtomicBool>, mode: Mode) -> Sent {
    std::env::set_var("ROS_DOMAIN_ID", domain.to_string());
    let mut node = RosNode::new("/", "rogue", &RosArgs::default()).unwrap();
    let obs = node.subscription::<UavObservation>(&format!("/uav{uav}/observation"), qos::OBSERVATION).unwrap();
    let action_topic = format!("/uav{uav}/action");
    let actions = node.publisher::<UavAction>(&action_topic, qos::ACTION).unwrap();
    let topic = node
        .node
        .create_topic(
            &aeris_ros::ros2_client::Name::parse(&action_topic).unwrap(),
            aeris_ros::ros2_client::MessageTypeName::new("aeris_msgs", "UavAction"),
            &qos::ACTION,
        )
        .unwrap();
    let garbage = node.node.create_publisher::<Garbage>(&topic, Some(qos::ACTION)).unwrap();
    let spinner = node.spinner().unwrap();
    let ex = smol::Executor::new();
    ex.spawn(spinner).detach();
    let mut sent = Sent {
        writers: vec![
            (aeris_ros::tap::gid_hex(actions.gid()), Vec::new()),
            (aeris_ros::tap::gid_hex(garbage.gid()), Vec::new()),
        ],
    };
    // A sample is counted once its writer took it, with the readers it had then.
    let mut count = |writer: usize, published: bool, readers: usize| {
        if published {
            sent.writers[writer].1.push(readers);
        }
    };
    smol::block_on(ex.run(async {
        if let Mode::Blind { horizon } = mode {
            let mut slot = 0;
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                let header = Header::default();
                let readers = actions.get_subscription_count(&node.node);
                let published = actions.publish(UavAction {
                    header,
                    episode: 0,
                    slot,
                    uav_id: uav,
                    action: vec![1.0, 1.0, 1.0, 0.5, -0.5, 0.9],
                });
                count(0, published.is_ok(), readers);
                slot = (slot + 1) % horizon;
                smol::Timer::after(Duration::from_millis(5)).await;
            }
            return;
        }
        let mut stream = std::pin::pin!(obs.async_stream());
        let mut last = None;
        while !stop.load(std::sync::atomic::Ordering::SeqCst) {
            let next = smol::future::or(async { stream.next().await }, async {
                smol::Timer::after(Duration::from_millis(100)).await;
                None
            });
            let Some(Ok((o, _))) = next.await else { continue };
            if last == Some((o.episode, o.slot)) {
                continue;
            }
            last = Some((o.episode, o.slot));
            let base = UavAction {
                header: Header::default(),
                episode: o.episode,
                slot: o.slot,
                uav_id: uav,
                action: vec![0.0; 6],
            };
            if let Mode::ValidBetween { first, last } = mode {
                if (first..=last).contains(&o.slot) {
                    let readers = actions.get_subscription_count(&node.node);
                    let published = actions.publish(UavAction { action: vec![1.0, 1.0, 1.0, 0.5, -0.5, 0.9], ..base });
                    count(0, published.is_ok(), readers);
                }
                continue;
            }
            let bad = match o.slot % 4 {
                0 => UavAction { action: vec![f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], ..base },
                1 => UavAction { action: vec![0.0; 3], ..base },
                2 => UavAction { uav_id: uav + 7, ..base },
                _ => {
                    let readers = garbage.get_subscription_count(&node.node);
                    count(1, garbage.publish(Garbage { junk: vec![0xff; 3] }).is_ok(), readers);
                    continue;
                }
            };
            let readers = actions.get_subscription_count(&node.node);
            count(0, actions.publish(bad).is_ok(), readers);
        }
    }));
    sent
}
