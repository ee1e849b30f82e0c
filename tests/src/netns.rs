//! Test hosts made of Linux network namespaces: each "host" is a namespace with one veth link to a switch
//! namespace holding a bridge (or a TAP on the userspace link emulator, which impairs what the kernel's
//! missing sch_netem would), so DDS discovery (multicast) and data cross real links, and nothing leaves the
//! namespaces the test made. Needs root (CI runs as root) and iproute2.

use anyhow::{bail, Context, Result};
use std::process::Command;

/// Runs `ip ARGS` (iproute2), failing with its error output.
pub(crate) fn ip(args: &[&str]) -> Result<()> {
    let out = Command::new("ip").args(args).output().context("running ip (iproute2)")?;
    if !out.status.success() {
        bail!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim());
    }
    Ok(())
}

/// A switch namespace and `hosts` host namespaces `PREFIX-h0..`, addresses 10.77.X.(i+1)/24; removed on drop.
pub struct TestNetwork {
    pub prefix: String,
    pub hosts: Vec<String>,
    pub addresses: Vec<String>,
}

impl TestNetwork {
    pub fn new(label: &str, hosts: usize) -> Result<Self> {
        // Short, unique names (interface names are limited to 15 characters).
        let id = std::process::id() % 10_000;
        let n = crate::unique_domain() % 200;
        let prefix = format!("a{label}{id}x{n}");
        let switch = format!("{prefix}-sw");
        let mut net = TestNetwork { prefix: prefix.clone(), hosts: Vec::new(), addresses: Vec::new() };
        ip(&["netns", "add", &switch])?;
        ip(&["-n", &switch, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &switch, "link", "set", "br0", "up"])?;
        for h in 0..hosts {
            let ns = format!("{prefix}-h{h}");
            ip(&["netns", "add", &ns])?;
            net.hosts.push(ns.clone());
            let (host_end, switch_end) = (format!("v{h}"), format!("p{h}"));
            ip(&[
                "link",
                "add",
                &host_end,
                "netns",
                &ns,
                "type",
                "veth",
                "peer",
                "name",
                &switch_end,
                "netns",
                &switch,
            ])?;
            ip(&["-n", &switch, "link", "set", &switch_end, "master", "br0"])?;
            ip(&["-n", &switch, "link", "set", &switch_end, "up"])?;
            let address = format!("10.77.{}.{}", n, h + 1);
            ip(&["-n", &ns, "addr", "add", &format!("{address}/24"), "dev", &host_end])?;
            ip(&["-n", &ns, "link", "set", &host_end, "up"])?;
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            // DDS discovery multicast goes out of the veth.
            ip(&["-n", &ns, "route", "add", "224.0.0.0/4", "dev", &host_end])?;
            net.addresses.push(address);
        }
        Ok(net)
    }

    /// The host end of host `h`'s link (inside its namespace).
    pub fn link(&self, h: usize) -> String {
        format!("v{h}")
    }

    /// Cuts host `h` off (its link down: no carrier on either end) or reconnects it.
    pub fn set_link(&self, h: usize, up: bool) -> Result<()> {
        ip(&["-n", &self.hosts[h], "link", "set", &self.link(h), if up { "up" } else { "down" }])
    }
}

impl Drop for TestNetwork {
    fn drop(&mut self) {
        for ns in self.hosts.iter().chain(std::iter::once(&format!("{}-sw", self.prefix))) {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

/// The links of a [`HostFleet`]: veth pairs to a kernel bridge (which can be cut), or TAPs switched by the userspace [`LinkEmulator`](crate::linkemu::LinkEmulator).
pub enum Links {
    Veth(TestNetwork),
    Emulated { emulator: crate::linkemu::LinkEmulator, hosts: crate::linkemu::Hosts },
}

impl Links {
    /// The network namespace of host `h`.
    pub fn namespace(&self, h: usize) -> &str {
        match self {
            Links::Veth(net) => &net.hosts[h],
            Links::Emulated { hosts, .. } => &hosts.names[h],
        }
    }
}

/// A fleet across test hosts: host 0 is the world's, host u + 1 runs `/uav{u}/actor`; logs in `dir`.
pub struct HostFleet {
    // Declared first so the actors stop before their namespaces go.
    pub actors: Vec<crate::ChildGuard>,
    pub links: Links,
    pub dir: crate::TempDir,
    domain: u16,
    actor_args: &'static [&'static str],
    /// Environment every process on the hosts gets (DDS Security's keystore, say).
    env: Vec<(String, String)>,
}

impl HostFleet {
    /// Makes `uavs + 1` hosts on veth links and starts one heuristic actor on each but the first.
    pub fn start(label: &str, uavs: usize, domain: u16) -> HostFleet {
        let net = TestNetwork::new(label, uavs + 1).expect("network namespaces (needs root and iproute2)");
        HostFleet::with_links(Links::Veth(net), label, uavs, domain, &[], Vec::new())
    }

    /// Makes `uavs + 1` hosts on the userspace link emulator (its random streams seeded with `seed`), with
    /// no impairment until the test sets one, and starts the actors. With `recorder`, one more host (index
    /// `uavs + 1`) for a recorder, and the actors wait for it (`wait_for_recorder`).
    pub fn start_emulated(label: &str, uavs: usize, domain: u16, seed: u64, recorder: bool) -> HostFleet {
        HostFleet::start_emulated_with_env(label, uavs, domain, seed, recorder, &[])
    }

    /// `start_emulated`, every process on the hosts (the actors now, the world later) with `env` set.
    pub fn start_emulated_with_env(
        label: &str,
        uavs: usize,
        domain: u16,
        seed: u64,
        recorder: bool,
        env: &[(&str, String)],
    ) -> HostFleet {
        let count = uavs + 1 + usize::from(recorder);
        let hosts = crate::linkemu::Hosts::new(label, count).expect("network namespaces (needs root)");
        let subnet = (crate::unique_domain() % 250) as u8;
        let emulator = crate::linkemu::LinkEmulator::start(&hosts.names, subnet, seed).expect("TAPs and the relay");
        for ns in &hosts.names {
            // DDS discovery multicast goes out of the TAP.
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", "tap0"]).expect("multicast route");
        }
        let actor_args = if recorder { crate::ACTOR_RECORDED } else { &[] };
        let env = env.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        HostFleet::with_links(Links::Emulated { emulator, hosts }, label, uavs, domain, actor_args, env)
    }

    fn with_links(
        links: Links,
        label: &str,
        uavs: usize,
        domain: u16,
        actor_args: &'static [&'static str],
        env: Vec<(String, String)>,
    ) -> HostFleet {
        let dir = crate::TempDir::new(&format!("multihost-{label}")).unwrap();
        let mut fleet = HostFleet { actors: Vec::new(), links, dir, domain, actor_args, env };
        fleet.actors = (0..uavs).map(|u| fleet.spawn_actor(u, &format!("actor{u}.log")).unwrap()).collect();
        fleet
    }

    /// Starts `/uav{u}/actor` on its host (a first start, or a restart after a kill), logging to `log` in
    /// the fleet's folder.
    pub fn spawn_actor(&self, u: usize, log: &str) -> anyhow::Result<crate::ChildGuard> {
        let log = std::fs::File::create(self.dir.path().join(log))?;
        let mut cmd = self.command(u + 1, &crate::binary("actor"));
        cmd.args(self.actor_args)
            .args(["--ros-args", "-r", &format!("__ns:=/uav{u}")])
            .env("ROS_DOMAIN_ID", self.domain.to_string())
            .stdout(log.try_clone()?)
            .stderr(log);
        crate::ChildGuard::spawn(&format!("actor{u}"), &mut cmd)
    }

    /// `ip netns exec HOST program` as a Command.
    pub fn command(&self, h: usize, program: &std::path::Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", self.links.namespace(h)]).arg(program).envs(self.env.iter().map(|(k, v)| (k, v)));
        c
    }

    /// The veth network (tests that cut links with `ip link` or shape them with tc).
    pub fn net(&self) -> &TestNetwork {
        match &self.links {
            Links::Veth(net) => net,
            Links::Emulated { .. } => panic!("this fleet runs on the link emulator, not veth links"),
        }
    }

    /// The link emulator (tests that impair links without netem).
    pub fn emulator(&self) -> &crate::linkemu::LinkEmulator {
        match &self.links {
            Links::Emulated { emulator, .. } => emulator,
            Links::Veth(_) => panic!("this fleet runs on veth links, not the link emulator"),
        }
    }

    /// Runs the world on host 0 with `args` (plus `--metrics`) to the end: its reports, wall seconds and
    /// log. Panics if the world fails, or with the stall report if it runs past 300 s.
    pub fn run_world(&self, domain: u16, args: &[String]) -> (Result<Vec<isac::EpisodeReport>>, f64, String) {
        let metrics = self.dir.path().join("metrics.jsonl");
        let log_path = self.dir.path().join("world.log");
        let log = std::fs::File::create(&log_path).unwrap();
        let mut cmd = self.command(0, &crate::binary("world"));
        cmd.args(["--metrics", metrics.to_str().unwrap()])
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        let started = std::time::Instant::now();
        let mut world = crate::ChildGuard::spawn("world", &mut cmd).unwrap();
        let actors: Vec<&crate::ChildGuard> = self.actors.iter().collect();
        let deadline = std::time::Duration::from_secs(300);
        let status = world.wait_for_or_report(deadline, self.dir.path(), &actors).unwrap_or_else(|e| panic!("{e}"));
        let seconds = started.elapsed().as_secs_f64();
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        assert!(status.success(), "{text}");
        (crate::read_reports(&metrics), seconds, text)
    }
}
