//! Declared ROS 2 parameters: a running world and actor answer the standard parameter services from another
//! participant (`aeris-topic param list|get`, which calls `list_parameters` / `get_parameters` as `ros2 param`
//! does) with the settings they resolved at start; `aeris-topic node list` names both nodes.

use aeris_sitl::*;
use std::process::Command;

fn aeris_topic(domain: u16, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(binary("aeris-topic"))
        .args(args)
        .args(["--wait-s", "30"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn a_running_world_and_actor_answer_the_parameter_services() {
    let _lock = fleet_lock();
    let dir = TempDir::new("params").unwrap();
    let domain = unique_domain();
    let _actor = spawn_actor(domain, 0, &["--policy", "heuristic"], &dir.path().join("actor0.log")).unwrap();
    // 300 slots at 10 slots/s: the world is up for the whole test, and killed when it ends.
    let args: Vec<String> = ["--uavs", "1", "--episodes", "1", "--horizon", "300", "--real-time-factor", "10"]
        .map(String::from)
        .into_iter()
        .chain(["--ros-args", "-p", "world.reward.collision:=7.5"].map(String::from))
        .collect();
    let _world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    // Started at once: the nodes' rosout records live 10 s (ros2-client's lifespan), the world logs as it
    // starts, and the reader gets the latest one of each node when it matches.
    let (rosout_yaml, rosout_log) = (dir.path().join("rosout.yaml"), dir.path().join("rosout.log"));
    let mut echo = Command::new(binary("aeris-topic"));
    echo.args(["echo", "/rosout", "--once", "--timeout-s", "60"]).env("ROS_DOMAIN_ID", domain.to_string());
    echo.stdout(std::fs::File::create(&rosout_yaml).unwrap()).stderr(std::fs::File::create(&rosout_log).unwrap());
    let mut rosout = ChildGuard::spawn("rosout echo", &mut echo).unwrap();

    let (ok, names, err) = aeris_topic(domain, &["param", "list", "/world"]);
    assert!(ok, "{err}");
    let names: Vec<&str> = names.lines().map(str::trim).collect();
    for expected in ["action_timeout_ms", "seed", "world.num_uavs", "world.reward.collision", "linger_s"] {
        assert!(names.contains(&expected), "/world lists no `{expected}`: {names:?}");
    }
    let get = |node: &str, name: &str| {
        let (ok, out, err) = aeris_topic(domain, &["param", "get", node, name]);
        assert!(ok, "{node} {name}: {err}");
        out.trim().to_string()
    };
    assert_eq!(get("/world", "world.num_uavs"), "Integer value is: 1");
    assert_eq!(get("/world", "world.reward.collision"), "Double value is: 7.5", "the -p override, as resolved");
    assert_eq!(get("/world", "real_time_factor"), "Double value is: 10.0", "as ros2 param get prints a double");

    let (ok, names, err) = aeris_topic(domain, &["param", "list", "/uav0/actor"]);
    assert!(ok, "{err}");
    assert!(names.lines().any(|l| l.trim() == "policy") && names.lines().any(|l| l.trim() == "world.horizon"));
    assert_eq!(get("/uav0/actor", "policy"), "String value is: heuristic");

    // `aeris-topic node list`, like `ros2 node list`, from the participants' ros_discovery_info. A new
    // participant learns of an old one from its quick SPDP reply; if that datagram is lost (a loaded CI
    // machine once listed only /world within 3 s), only the next periodic announcement (RustDDS: every
    // 10 s) tells it, so a short listing is asked again, up to three times.
    let list_nodes = || {
        let out = Command::new(binary("aeris-topic"))
            .args(["node", "list", "--wait-s", "4"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).lines().map(String::from).collect::<Vec<_>>()
    };
    let mut nodes = list_nodes();
    for _ in 0..2 {
        if nodes != ["/uav0/actor", "/world"] {
            nodes = list_nodes();
        }
    }
    assert_eq!(nodes, ["/uav0/actor", "/world"], "node list");

    // `/rosout`, as `ros2 topic echo /rosout` reads it: a node's log record (the writers are
    // transient-local, so the latest one arrives on matching) as rcl_interfaces/msg/Log YAML.
    let status = rosout.wait_for(std::time::Duration::from_secs(90)).unwrap();
    let (stdout, stderr) = (std::fs::read_to_string(&rosout_yaml).unwrap(), std::fs::read_to_string(&rosout_log));
    assert!(status.success(), "{stderr:?}");
    let record = stdout.strip_suffix("---\n").unwrap_or_else(|| panic!("one YAML document: {stdout}"));
    let record: serde_yaml::Value = serde_yaml::from_str(record).unwrap();
    let fields: Vec<&str> = record.as_mapping().unwrap().keys().filter_map(|k| k.as_str()).collect();
    assert_eq!(fields, ["stamp", "level", "name", "msg", "file", "function", "line"], "{stdout}");
    assert!(["world", "uav0.actor"].contains(&record["name"].as_str().unwrap()), "{stdout}");

    // A node that is not there is a clear error, not a hang.
    let out = Command::new(binary("aeris-topic"))
        .args(["param", "list", "/nobody", "--wait-s", "1"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("node `/nobody` answers no list_parameters service within 1s"), "{stderr}");
}

/// `aeris-topic echo ARGS` on `domain` with its output into `out`, running.
fn echo_into(domain: u16, args: &[&str], out: &std::path::Path) -> ChildGuard {
    let mut echo = Command::new(binary("aeris-topic"));
    echo.arg("echo").args(args).env("ROS_DOMAIN_ID", domain.to_string()).stdout(std::fs::File::create(out).unwrap());
    ChildGuard::spawn("echo", &mut echo).unwrap()
}

/// The one YAML document an `echo --once` wrote to `out`, and the text.
fn one_document(out: &std::path::Path) -> (serde_yaml::Value, String) {
    let text = std::fs::read_to_string(out).unwrap();
    let document = text.trim_end().strip_suffix("---").expect("one document and its ---");
    (serde_yaml::from_str(document).unwrap(), text)
}

/// `aeris-topic echo /parameter_events` prints a node's parameter change as `ros2 topic echo` does, with
/// rcl_interfaces' field names (`type`, `double_value`, ...), learned from a ros2-client node that sets one.
#[test]
fn echo_of_parameter_events_prints_a_change_with_ros2s_field_names() {
    use aeris_ros::ros2_client::{Context, ContextOptions, NodeName, NodeOptions, ParameterValue};
    let domain = unique_domain();
    let dir = TempDir::new("parameter-events").unwrap();
    let out = dir.path().join("echo.yaml");
    let mut echo = echo_into(domain, &["/parameter_events", "--once"], &out);
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    let options = NodeOptions::new().enable_rosout(false).declare_parameter("gain", ParameterValue::Double(1.0));
    let source = context.new_node(NodeName::new("/", "param_source").unwrap(), options).unwrap();
    // Volatile: a change published before the echo matched is not seen, so it is set again until it is.
    let started = std::time::Instant::now();
    let mut gain = 2.5;
    while echo.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < std::time::Duration::from_secs(30), "the echo saw no parameter event");
        source.set_parameter("gain", ParameterValue::Double(gain)).unwrap();
        gain += 1.0;
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let (event, text) = one_document(&out);
    let fields: Vec<&str> = event.as_mapping().unwrap().keys().filter_map(|k| k.as_str()).collect();
    assert_eq!(fields, ["stamp", "node", "new_parameters", "changed_parameters", "deleted_parameters"], "{text}");
    assert_eq!(event["node"].as_str(), Some("/param_source"), "{text}");
    let changed = &event["changed_parameters"][0];
    assert_eq!(changed["name"].as_str(), Some("gain"), "{text}");
    // rcl_interfaces/msg/ParameterType: 3 is PARAMETER_DOUBLE.
    assert_eq!(changed["value"]["type"].as_u64(), Some(3), "{text}");
    let value = changed["value"]["double_value"].as_f64().unwrap();
    assert!(value >= 2.5 && value.fract() == 0.5, "{text}");
    assert!(changed["value"]["integer_array_value"].is_sequence(), "{text}");
}

/// A topic of no AERIS name (a remapped or replayed one) is echoed with the type the graph advertises for
/// it, as ros2 learns a topic's type from discovery; a type aeris-topic cannot decode is named in one line.
#[test]
fn echo_learns_the_type_of_a_topic_of_any_name_from_discovery() {
    use aeris_msgs::{EpisodeCommit, RosMessage};
    use aeris_ros::ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};
    let domain = unique_domain();
    let dir = TempDir::new("echo-discovered").unwrap();
    let out = dir.path().join("echo.yaml");
    let mut echo = echo_into(domain, &["/replayed/commits", "--once", "--wait-s", "30"], &out);
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    let mut node = context.new_node(NodeName::new("/", "commit_source").unwrap(), NodeOptions::new()).unwrap();
    let qos = aeris_ros::qos::reliable_volatile();
    let type_name = MessageTypeName::new(EpisodeCommit::PACKAGE, EpisodeCommit::NAME);
    let topic = node.create_topic(&Name::new("/replayed", "commits").unwrap(), type_name, &qos).unwrap();
    let publisher = node.create_publisher::<EpisodeCommit>(&topic, None).unwrap();
    let commit = EpisodeCommit { episode: 7, attempt: 42, slots: 200, episode_return: 512.5, ..Default::default() };
    let started = std::time::Instant::now();
    while echo.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < std::time::Duration::from_secs(60), "the echo printed nothing");
        publisher.publish(commit.clone()).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let (echoed, text) = one_document(&out);
    assert_eq!((echoed["episode"].as_u64(), echoed["attempt"].as_u64()), (Some(7), Some(42)), "{text}");
    assert_eq!(echoed["episode_return"].as_f64(), Some(512.5), "{text}");

    // A type it has no definition of: one line naming the topic and its type.
    let other = MessageTypeName::new("geometry_msgs", "Twist");
    let twist_topic = node.create_topic(&Name::new("/", "cmd_vel").unwrap(), other, &qos).unwrap();
    let _twist = node.create_publisher::<aeris_msgs::Vector3>(&twist_topic, None).unwrap();
    let (ok, _, stderr) = aeris_topic(domain, &["echo", "/cmd_vel", "--once"]);
    assert!(!ok && stderr.contains("`/cmd_vel` carries geometry_msgs/msg/Twist"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
}
