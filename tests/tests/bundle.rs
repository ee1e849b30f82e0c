//! `launch_scripts/bundle.sh`: the relocatable actor bundle, unpacked from its tarball into an empty folder
//! outside the checkout and run without LD_LIBRARY_PATH, flies a fleet with the bundled world exactly as
//! the embedded checkpoint does in-process.

use aeris_sitl::*;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Starts `program` of the unpacked bundle on `domain` with nothing of the checkout in its environment.
fn spawn_bundled(name: &str, program: &Path, args: &[&str], cwd: &Path, domain: u16) -> ChildGuard {
    let log = std::fs::File::create(cwd.join(format!("{name}.log"))).unwrap();
    let mut cmd = Command::new(program);
    cmd.args(args).current_dir(cwd).env_remove("LD_LIBRARY_PATH").env_remove("LIBTORCH");
    cmd.env("ROS_DOMAIN_ID", domain.to_string()).stdout(log.try_clone().unwrap()).stderr(log);
    ChildGuard::spawn(name, &mut cmd).unwrap()
}

#[test]
fn the_unpacked_bundle_flies_a_fleet_outside_the_checkout() {
    let _lock = fleet_lock();
    binary("actor");
    let dir = TempDir::new("bundle").unwrap();
    let staging = dir.path().join("staging");
    std::fs::create_dir(&staging).unwrap();
    let packed = Command::new(workspace_root().join("launch_scripts/bundle.sh"))
        .args(["--out", staging.join("aeris").to_str().unwrap(), "--with", "world", "--tar", "--no-build"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&packed.stdout);
    assert!(packed.status.success(), "{said}{}", String::from_utf8_lossy(&packed.stderr));
    println!("{said}");
    assert!(said.contains("bundle: ") && said.contains("tarball: "), "{said}");

    let unpacked = dir.path().join("elsewhere");
    std::fs::create_dir(&unpacked).unwrap();
    let tarball = staging.join("aeris.tar.gz");
    let untar = Command::new("tar").arg("-xzf").arg(&tarball).arg("-C").arg(&unpacked).status().unwrap();
    assert!(untar.success());
    std::fs::remove_dir_all(&staging).unwrap();
    let bundle = unpacked.join("aeris");
    // No library may resolve into the checkout.
    let ldd = Command::new("ldd").arg(bundle.join("bin/actor")).env_remove("LD_LIBRARY_PATH").output().unwrap();
    let ldd = String::from_utf8_lossy(&ldd.stdout);
    let root = workspace_root().display().to_string();
    assert!(!ldd.contains("not found") && !ldd.contains(&root), "{ldd}");
    assert!(ldd.contains(&format!("{}/bin/../lib/libtorch_cpu.so", bundle.display())), "{ldd}");

    let domain = unique_domain();
    let params = bundle.join("share/fleet.yaml");
    let params = params.to_str().unwrap();
    let _actors: Vec<ChildGuard> = (0..3)
        .map(|u| {
            let ns = format!("__ns:=/uav{u}");
            // The actors' world settings as the world's (the params file's horizon is the default 200).
            let args = ["--ros-args", "-r", &ns, "--params-file", params, "-p", "world.horizon:=40"];
            spawn_bundled(&format!("actor{u}"), &bundle.join("run-actor.sh"), &args, &unpacked, domain)
        })
        .collect();
    let metrics = unpacked.join("metrics.jsonl");
    let world_args =
        ["--episodes", "1", "--horizon", "40", "--seed", "3", "--metrics", metrics.to_str().unwrap(), "--ros-args"];
    let world_args = [&world_args[..], &["--params-file", params]].concat();
    let mut world = spawn_bundled("world", &bundle.join("bin/world"), &world_args, &unpacked, domain);
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(unpacked.join("world.log")).unwrap_or_default();
    assert!(status.success(), "{log}");

    let checkpoint = workspace_root().join("launch_scripts/models/star_crdt_m3_cpu.safetensors");
    aeris_learn::set_threads(1);
    let cfg = isac::WorldConfig { horizon: 40, ..Default::default() };
    // One actor network call per UAV and slot, as each actor node makes (the batched evaluator may differ
    // in the last bits).
    let reference = in_process(&cfg, 3, 1, &|_| Box::new(aeris_learn::LearnedPolicy::load(&checkpoint, 35).unwrap()));
    assert_eq!(read_reports(&metrics).unwrap(), reference, "{log}");
}
