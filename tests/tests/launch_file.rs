//! `launch_scripts/fleet.launch.yaml`, the ROS 2 launch file: every executable, parameter and file it
//! names exists for every fleet size it allows, and the fleet it describes flies (namespaced, recorded)
//! to the numbers of its in-process run.

use aeris_bag::reader::{Bag, ReadMode};
use aeris_sitl::launch::{LaunchFile, Process};
use aeris_sitl::*;
use std::collections::BTreeSet;
use std::time::Duration;

fn launch_file() -> LaunchFile {
    LaunchFile::read(&workspace_root().join("launch_scripts/fleet.launch.yaml")).unwrap()
}

/// The parameter names a node declares (as its parameter services list them).
fn declared<P: serde::Serialize>(settings: &P) -> BTreeSet<String> {
    aeris_ros::params::ros_parameters(settings).unwrap().into_iter().map(|p| p.name).collect()
}

/// The values after each `flag` in `argv`.
fn values_of<'a>(argv: &'a [String], flag: &str) -> Vec<&'a str> {
    argv.windows(2).filter(|w| w[0] == flag).map(|w| w[1].as_str()).collect()
}

#[test]
fn every_executable_parameter_and_file_the_launch_file_names_exists() {
    let file = launch_file();
    let world = declared(&aeris_world::WorldNodeParams::default());
    let actor = declared(&aeris_actor::ActorNodeParams::default());
    for uavs in 1..=6 {
        let n = uavs.to_string();
        let processes = file.processes(&[("uavs", &n), ("record", "true")]).unwrap();
        let names: Vec<&str> = processes.iter().map(|p| p.name.as_str()).collect();
        let actors: Vec<String> = (0..uavs).map(|u| format!("actor{u}")).collect();
        let expected: Vec<&str> = ["world", "recorder"].into_iter().chain(actors.iter().map(String::as_str)).collect();
        assert_eq!(names, expected, "uavs:={uavs}");
        for Process { name, argv, .. } in &processes {
            let exe = std::path::Path::new(&argv[0]);
            let bin = exe.file_name().unwrap().to_str().unwrap();
            assert_eq!(exe.canonicalize().unwrap(), binary(bin).canonicalize().unwrap(), "{name}");
            for f in values_of(argv, "--params-file") {
                assert!(std::path::Path::new(f).is_file(), "{name}: params file {f}");
            }
            let known = match bin {
                "world" => &world,
                "actor" => &actor,
                _ => continue,
            };
            for p in values_of(argv, "-p") {
                let (param, _) = p.split_once(":=").unwrap();
                assert!(known.contains(param), "{name}: `{param}` is not a parameter of {bin}");
            }
            let ns = values_of(argv, "-r").into_iter().find_map(|r| r.strip_prefix("__ns:=")).unwrap();
            let expected = if bin == "actor" { format!("/{}", name.replace("actor", "uav")) } else { "/".into() };
            assert_eq!(ns, expected, "{name}");
        }
    }
    assert!(file.processes(&[("uavz", "3")]).is_err(), "a misspelt argument is an error");
    assert!(file.processes(&[("record", "false")]).unwrap().iter().all(|p| p.name != "recorder"));
}

#[test]
fn the_launch_file_flies_its_fleet() {
    let _lock = fleet_lock();
    let dir = TempDir::new("launch").unwrap();
    let (metrics, bag) = (dir.path().join("metrics.jsonl"), dir.path().join("bag"));
    let overrides = [
        ("uavs", "3"),
        ("episodes", "2"),
        ("horizon", "40"),
        ("seed", "4"),
        ("namespace", "/launched"),
        ("record", "true"),
        ("metrics", metrics.to_str().unwrap()),
        ("bag", bag.to_str().unwrap()),
    ];
    let processes = launch_file().processes(&overrides).unwrap();
    let domain = unique_domain();
    let mut children: Vec<(Process, ChildGuard)> = processes
        .into_iter()
        .map(|p| {
            let log = dir.path().join(format!("{}.log", p.name));
            let child = spawn_node(&p.name, &p.argv[0], domain, &p.argv[1..], &log).unwrap();
            (p, child)
        })
        .collect();
    let (_, world) = children.iter_mut().find(|(p, _)| p.ends_launch).expect("the world ends the launch");
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = |name: &str| std::fs::read_to_string(dir.path().join(format!("{name}.log"))).unwrap_or_default();
    assert!(status.success(), "{}", log("world"));
    let (_, recorder) = children.iter_mut().find(|(p, _)| p.name == "recorder").unwrap();
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();

    let cfg = isac::WorldConfig { horizon: 40, ..Default::default() };
    let reports = read_reports(&metrics).unwrap();
    assert_eq!(reports, in_process(&cfg, 4, 2, &|_| Box::new(isac::HeuristicPolicy::new(&cfg))));
    let (messages, report) = Bag::open(&bag).unwrap().read_all(ReadMode::Strict).unwrap();
    assert!(report.is_complete(), "{}", report.describe());
    let topics: BTreeSet<String> = messages.into_iter().map(|m| m.topic).collect();
    assert_eq!(topics.len(), aeris_msgs::contract::Topic::fleet(3).len(), "every fleet topic: {topics:?}");
    assert!(topics.iter().all(|t| t.starts_with("/launched/")), "{topics:?}");
}
