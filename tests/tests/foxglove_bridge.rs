//! The Foxglove bridge beside a real fleet over DDS, with Foxglove WebSocket clients as the app connects:
//! what a client decodes is what the fleet published (the recorder's bag and the world's metrics say
//! so), a client that connects after the fleet finished gets the latched topics (the street graph of a
//! road scene among them), and clients that send garbage, stall or vanish leave the fleet and the other
//! clients unaffected.

use aeris_bag::{Bag, ReadMode};
use aeris_msgs::{from_cdr, Marker, MarkerArray, RosMessage, WorldState};
use aeris_sitl::foxglove::{spawn_bridge, FoxgloveClient, MessageData};
use aeris_sitl::*;
use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(20);

/// The world's arguments; with a config, on its scene and waiting for the recorder.
fn world_args(episodes: u64, horizon: usize, metrics: &Path, config: Option<&Path>) -> Vec<String> {
    let mut args: Vec<String> = ["--uavs", "3", "--episodes", &episodes.to_string(), "--horizon", &horizon.to_string()]
        .into_iter()
        .chain(["--seed", "21", "--timeout-ms", "10000", "--metrics", metrics.to_str().unwrap()])
        .map(String::from)
        .collect();
    if let Some(config) = config {
        args.extend(["--config".to_string(), config.display().to_string()]);
        args.extend(["--ros-args", "-p", "wait_for_recorder:=true"].map(String::from));
    }
    args
}

/// A world config on the roads of a committed OpenStreetMap scene, and that scene's street graph.
fn road_world(dir: &Path, horizon: usize) -> (std::path::PathBuf, isac::roads::RoadGraph) {
    let scene = workspace_root().join("launch_scripts/scenes/kotka_corridor.yaml");
    let cfg = isac::WorldConfig {
        num_uavs: 3,
        horizon,
        mobility: isac::Mobility::Road,
        road_scene: Some(scene.clone()),
        ..Default::default()
    };
    let file = dir.join("world.yaml");
    std::fs::write(&file, serde_yaml::to_string(&cfg).unwrap()).unwrap();
    (file, isac::roads::RoadScene::from_yaml_file(&scene).unwrap().graph)
}

/// Reads message data from `client` until the world exited and nothing came for a second; what came and
/// whether the world succeeded.
fn read_until_world_ends(client: &mut FoxgloveClient, world: &mut ChildGuard) -> (Vec<MessageData>, bool) {
    let mut received = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(180);
    let mut exited: Option<bool> = None;
    let mut quiet_since: Option<Instant> = None;
    while Instant::now() < deadline {
        if let Some(data) = client.next(Duration::from_millis(100)).expect("the bridge keeps serving") {
            received.push(data);
            quiet_since = None;
            continue;
        }
        if exited.is_none() {
            exited = world.try_wait().expect("the world's status").map(|s| s.success());
        }
        if let Some(success) = exited {
            if quiet_since.get_or_insert_with(Instant::now).elapsed() >= Duration::from_secs(1) {
                return (received, success);
            }
        }
    }
    panic!("the world did not finish in 180 s");
}

/// The recorded payloads of `topic`, in order.
fn bag_payloads(bag: &Path, topic: &str) -> Vec<Vec<u8>> {
    let (messages, _) = Bag::open(bag).unwrap().read_all(ReadMode::Strict).unwrap();
    messages.into_iter().filter(|m| m.topic == topic).map(|m| m.data).collect()
}

#[test]
fn a_client_decodes_what_the_fleet_published_and_a_late_one_gets_the_latched_topics() {
    let _lock = fleet_lock();
    let dir = TempDir::new("bridge").unwrap();
    let domain = unique_domain();
    let bag = dir.path().join("bag");
    let recorder_log = dir.path().join("recorder.log");
    let mut recorder = spawn_recorder(domain, &bag, &["--uavs", "3", "--markers"], &recorder_log).unwrap();
    let (mut bridge, port) = spawn_bridge(domain, &["--uavs", "3"], &dir.path().join("bridge.log")).unwrap();
    let mut client = FoxgloveClient::connect(port, WAIT).unwrap();
    let state = client.channel_of("/world/state", WAIT).unwrap();
    let advertised = client.channels[&state].clone();
    assert_eq!((advertised.encoding.as_str(), advertised.schema_encoding.as_str()), ("cdr", "ros2msg"));
    assert_eq!(advertised.schema_name, WorldState::type_name());
    assert_eq!(advertised.schema, WorldState::SCHEMA_TEXT, "the schema the bag writer embeds");
    client.subscribe(1, state).unwrap();

    let (episodes, horizon) = (2, 60);
    let (config, streets) = road_world(dir.path(), horizon);
    let metrics = dir.path().join("metrics.jsonl");
    let _actors = spawn_actors(domain, 0..3, ACTOR_RECORDED, dir.path());
    let args = world_args(episodes, horizon, &metrics, Some(&config));
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    let (received, success) = read_until_world_ends(&mut client, &mut world);
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(success, "world failed: {log}");
    recorder.interrupt_and_wait(Duration::from_secs(30)).unwrap();

    assert!(received.iter().all(|m| m.subscription == 1));
    let states: Vec<WorldState> = received.iter().map(|m| from_cdr(&m.payload).expect("a WorldState")).collect();
    assert_eq!(states.len(), episodes as usize * horizon, "one state per slot");
    for (e, report) in read_reports(&metrics).unwrap().iter().enumerate() {
        let of_episode = states.iter().filter(|s| s.episode as usize == e);
        let slots: Vec<u32> = of_episode.clone().map(|s| s.slot).collect();
        assert_eq!(slots, (0..horizon as u32).collect::<Vec<_>>(), "episode {e}: every slot once, in order");
        let bridged_return: f64 = of_episode.map(|s| s.reward).sum();
        assert!((bridged_return - report.episode_return).abs() < 1e-9, "episode {e}: {bridged_return} vs {report:?}");
    }
    // The server time is the fleet's /clock (1 s a slot, sent after each slot), and the states' log times
    // are simulated times too, all but those bridged before the first /clock.
    let total_ns = episodes * horizon as u64 * 1_000_000_000;
    assert!(client.capabilities.iter().any(|c| c == "time"), "{:?}", client.capabilities);
    assert!(client.times.len() >= horizon, "a server time per slot: {} of them", client.times.len());
    assert!(client.times.windows(2).all(|w| w[0] <= w[1]), "{:?}", client.times);
    assert!(client.times.iter().all(|&t| t % 1_000_000_000 == 0 && t <= total_ns), "{:?}", client.times);
    let simulated = received.iter().filter(|m| m.log_time % 1_000_000_000 == 0 && m.log_time <= total_ns).count();
    assert!(simulated + 3 >= received.len(), "{simulated} of {} states carry simulated time", received.len());
    let payloads: Vec<Vec<u8>> = received.into_iter().map(|m| m.payload).collect();
    assert!(payloads == bag_payloads(&bag, "/world/state"), "the bridge's states are the recorder's, byte for byte");

    // The fleet is gone; a client that connects now still gets the last sample of every latched topic.
    let mut late = FoxgloveClient::connect(port, WAIT).unwrap();
    let latched = ["/world/episode", "/uav0/observation", "/uav2/observation", "/world/roads"];
    for (i, topic) in latched.iter().enumerate() {
        let channel = late.channel_of(topic, WAIT).unwrap();
        late.subscribe(10 + i as u32, channel).unwrap();
    }
    let mut got: HashMap<u32, Vec<Vec<u8>>> = HashMap::new();
    while let Some(m) = late.next(Duration::from_secs(3)).unwrap() {
        got.entry(m.subscription).or_default().push(m.payload);
    }
    for (i, topic) in latched.iter().enumerate() {
        let last = bag_payloads(&bag, topic).pop().expect("recorded");
        assert_eq!(got.get(&(10 + i as u32)), Some(&vec![last]), "{topic}: the last sample, once");
    }
    // The street graph was published once, and is the scene's: a segment per pair of polyline points.
    let roads = bag_payloads(&bag, "/world/roads");
    assert_eq!(roads.len(), 1, "the street graph once");
    let roads: MarkerArray = from_cdr(&roads[0]).unwrap();
    let [line_list] = &roads.markers[..] else { panic!("one marker: {:?}", roads.markers.len()) };
    assert_eq!((line_list.r#type, line_list.header.frame_id.as_str()), (Marker::LINE_LIST, "world"));
    let segments: usize = streets.edges().iter().map(|e| e.points.len() - 1).sum();
    assert_eq!(line_list.points.len(), 2 * segments);
    let first = &streets.edges()[0].points[0];
    assert_eq!((line_list.points[0].x, line_list.points[0].y), (first[0], first[1]));
    assert!(bridge.try_wait().unwrap().is_none(), "the bridge keeps serving after the fleet is gone");
}

#[test]
fn garbage_stalled_and_vanished_clients_leave_the_fleet_and_the_others_unaffected() {
    let _lock = fleet_lock();
    let dir = TempDir::new("bridge_bad").unwrap();
    let domain = unique_domain();
    let bridge_log = dir.path().join("bridge.log");
    let (mut bridge, port) = spawn_bridge(domain, &["--uavs", "3", "--backlog", "32"], &bridge_log).unwrap();
    let mut good = FoxgloveClient::connect(port, WAIT).unwrap();
    let state = good.channel_of("/world/state", WAIT).unwrap();
    good.subscribe(1, state).unwrap();

    let mut garbage = FoxgloveClient::connect(port, WAIT).unwrap();
    garbage.channel_of("/world/state", WAIT).unwrap();
    garbage.send(tungstenite::Message::text("{ this is not json")).unwrap();
    garbage.send(tungstenite::Message::binary(vec![0xff, 1, 2, 3])).unwrap();
    // A client that subscribes to everything and then never reads again fills its queue.
    let mut stalled = FoxgloveClient::connect(port, WAIT).unwrap();
    stalled.channel_of("/world/state", WAIT).unwrap();
    let all: Vec<u64> = stalled.channels.keys().copied().collect();
    for (i, channel) in all.iter().enumerate() {
        stalled.subscribe(i as u32, *channel).unwrap();
    }
    // A client that goes away without a close frame.
    let mut vanished = FoxgloveClient::connect(port, WAIT).unwrap();
    let channel = vanished.channel_of("/world/state", WAIT).unwrap();
    vanished.subscribe(1, channel).unwrap();
    drop(vanished);

    let horizon = 200;
    let metrics = dir.path().join("metrics.jsonl");
    let _actors = spawn_actors(domain, 0..3, &[], dir.path());
    let mut world =
        spawn_world(domain, &world_args(1, horizon, &metrics, None), &dir.path().join("world.log")).unwrap();
    let (received, success) = read_until_world_ends(&mut good, &mut world);
    assert!(success, "{}", std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default());
    let report = &read_reports(&metrics).unwrap()[0];
    let fallbacks = report.fallback_timeout + report.fallback_malformed + report.fallback_non_finite;
    assert_eq!(fallbacks, 0, "no slot fell back: {report:?}");
    assert_eq!(received.len(), horizon, "the good client got every slot");

    while garbage.next(Duration::from_millis(200)).unwrap().is_some() {}
    let errors: Vec<String> =
        garbage.statuses.iter().filter(|s| s["level"] == 2).map(|s| s["message"].to_string()).collect();
    assert_eq!(errors.len(), 2, "one error status per bad frame: {:?}", garbage.statuses);
    let log = std::fs::read_to_string(&bridge_log).unwrap();
    assert_eq!(log.matches("Invalid message from").count(), 2, "one log line per bad frame:\n{log}");
    assert!(bridge.try_wait().unwrap().is_none(), "the bridge survived:\n{log}");
    drop(stalled);
}

#[test]
fn a_port_in_use_is_one_clear_line() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = std::process::Command::new(binary("aeris-bridge"))
        .args(["--address", "127.0.0.1", "--port", &port])
        .env("ROS_DOMAIN_ID", unique_domain().to_string())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].contains(&format!("cannot serve on 127.0.0.1:{port}")), "{stderr}");
    assert!(lines[0].to_lowercase().contains("in use"), "{stderr}");
}

/// The `connectionGraph` capability: the app's topic graph names the nodes that publish and subscribe to
/// each topic and provide each service, and drops those of a node that is gone; and the `parameters`
/// capability: each node's parameters, read from its parameter services.
#[test]
fn the_connection_graph_names_each_topics_nodes_and_forgets_a_node_that_left() {
    let _lock = fleet_lock();
    let dir = TempDir::new("bridge_graph").unwrap();
    let domain = unique_domain();
    let (mut bridge, port) = spawn_bridge(domain, &[], &dir.path().join("bridge.log")).unwrap();
    let mut client = FoxgloveClient::connect(port, WAIT).unwrap();
    client.subscribe_connection_graph().unwrap();
    let mut actors = spawn_actors(domain, 0..2, &[], dir.path());
    let named = |ids: Option<&Vec<String>>, node: &str| ids.is_some_and(|ids| ids.iter().any(|id| id == node));
    let until = |client: &mut FoxgloveClient, what: &str, holds: &dyn Fn(&FoxgloveClient) -> bool| {
        let deadline = Instant::now() + Duration::from_secs(40);
        while !holds(client) {
            assert!(Instant::now() < deadline, "{what}: {:?}", client.graph);
            client.next(Duration::from_millis(100)).unwrap();
        }
    };
    until(&mut client, "both actors in the graph", &|c| {
        (0..2).all(|u| {
            let node = format!("/uav{u}/actor");
            named(c.graph.published.get(&format!("/uav{u}/action")), &node)
                && named(c.graph.subscribed.get(&format!("/uav{u}/observation")), &node)
                && named(c.graph.services.get(&format!("{node}/get_parameters")), &node)
        })
    });
    assert!(client.capabilities.iter().any(|c| c == "connectionGraph"), "{:?}", client.capabilities);
    println!("graph with both actors: {:?}", client.graph);
    // The `parameters` capability: every node's parameters, as foxglove_bridge names them.
    assert!(client.capabilities.iter().any(|c| c == "parameters"), "{:?}", client.capabilities);
    let deadline = Instant::now() + Duration::from_secs(40);
    while !(0..2).all(|u| client.parameters.contains_key(&format!("/uav{u}/actor.world.horizon"))) {
        assert!(Instant::now() < deadline, "parameters: {:?}", client.parameters.keys().collect::<Vec<_>>());
        client.get_all_parameters().unwrap();
        for _ in 0..5 {
            client.next(Duration::from_millis(100)).unwrap();
        }
    }
    assert_eq!(client.parameters["/uav0/actor.policy"], "heuristic", "{:?}", client.parameters);
    assert!(client.parameters["/uav1/actor.world.horizon"].is_u64(), "{:?}", client.parameters);
    // Actor 1 stops (Ctrl-C): its topics and services leave the graph, actor 0's stay.
    actors[1].interrupt_and_wait(Duration::from_secs(20)).unwrap();
    until(&mut client, "actor 1 gone", &|c| {
        // The bridge still subscribes to /uav1/action: the topic stays, without a publisher.
        c.graph.published.get("/uav1/action").is_none_or(Vec::is_empty)
            && !c.graph.subscribed.get("/uav1/observation").is_some_and(|ids| ids.iter().any(|id| id == "/uav1/actor"))
            && !c.graph.services.contains_key("/uav1/actor/get_parameters")
    });
    assert!(named(client.graph.published.get("/uav0/action"), "/uav0/actor"), "{:?}", client.graph);
    assert!(bridge.try_wait().unwrap().is_none(), "the bridge keeps serving");
}
