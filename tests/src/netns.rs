//! Test hosts made of Linux network namespaces: each "host" is a namespace with one veth link to a switch
//! namespace holding a bridge, so DDS discovery (multicast) and data cross real links that `tc netem` can
//! degrade, and nothing leaves the namespaces the test made. Needs root (CI runs as root) and iproute2.

use anyhow::{bail, Context, Result};
use std::process::Command;

fn ip(args: &[&str]) -> Result<()> {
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

    /// `ip netns exec HOST program args...` as a Command.
    pub fn command(&self, h: usize, program: &std::path::Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.hosts[h]]).arg(program);
        c
    }

    /// Runs `tc` inside host `h` (e.g. `qdisc add dev v1 root netem loss 10%`).
    pub fn tc(&self, h: usize, args: &[&str]) -> Result<()> {
        let out = Command::new("ip")
            .args(["netns", "exec", &self.hosts[h], "tc"])
            .args(args)
            .output()
            .context("running tc")?;
        if !out.status.success() {
            bail!("tc {} on {}: {}", args.join(" "), self.hosts[h], String::from_utf8_lossy(&out.stderr).trim());
        }
        Ok(())
    }
}

impl TestNetwork {
    /// `tc` in the switch namespace: on port `pH` it shapes traffic *toward* host H.
    pub fn tc_switch(&self, args: &[&str]) -> Result<()> {
        let switch = format!("{}-sw", self.prefix);
        let out =
            Command::new("ip").args(["netns", "exec", &switch, "tc"]).args(args).output().context("running tc")?;
        if !out.status.success() {
            bail!("tc {} on {switch}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim());
        }
        Ok(())
    }

    /// The same netem discipline on both directions of host `h`'s link (`netem` arguments, e.g. `loss 10%`).
    pub fn netem(&self, h: usize, netem: &[&str]) -> Result<()> {
        let (host, port) = (self.link(h), format!("p{h}"));
        let mut a = vec!["qdisc", "replace", "dev", host.as_str(), "root", "netem"];
        a.extend_from_slice(netem);
        self.tc(h, &a)?;
        let mut b = vec!["qdisc", "replace", "dev", port.as_str(), "root", "netem"];
        b.extend_from_slice(netem);
        self.tc_switch(&b)
    }

    /// Cuts host `h` off (its link down: no carrier on either end) or reconnects it.
    pub fn set_link(&self, h: usize, up: bool) -> Result<()> {
        ip(&["-n", &self.hosts[h], "link", "set", &self.link(h), if up { "up" } else { "down" }])
    }

    /// Removes the netem disciplines of host `h`'s link.
    pub fn clear(&self, h: usize) -> Result<()> {
        let (host, port) = (self.link(h), format!("p{h}"));
        self.tc(h, &["qdisc", "del", "dev", &host, "root"])?;
        self.tc_switch(&["qdisc", "del", "dev", &port, "root"])
    }
}

impl Drop for TestNetwork {
    fn drop(&mut self) {
        for ns in self.hosts.iter().chain(std::iter::once(&format!("{}-sw", self.prefix))) {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// A fleet across test hosts: host 0 is the world's, host u + 1 runs `/uav{u}/actor`; logs in `dir`.
pub struct HostFleet {
    pub net: TestNetwork,
    _actors: Vec<crate::ChildGuard>,
    pub dir: crate::TempDir,
}

impl HostFleet {
    /// Makes `uavs + 1` hosts and starts one heuristic actor on each but the first.
    pub fn start(label: &str, uavs: usize, domain: u16) -> HostFleet {
        let net = TestNetwork::new(label, uavs + 1).expect("network namespaces (needs root and iproute2)");
        let dir = crate::TempDir::new(&format!("multihost-{label}")).unwrap();
        let actors = (0..uavs)
            .map(|u| {
                let log = std::fs::File::create(dir.path().join(format!("actor{u}.log"))).unwrap();
                let mut cmd = net.command(u + 1, &crate::binary("actor"));
                cmd.args(["--ros-args", "-r", &format!("__ns:=/uav{u}")])
                    .env("ROS_DOMAIN_ID", domain.to_string())
                    .stdout(log.try_clone().unwrap())
                    .stderr(log);
                crate::ChildGuard::spawn(&format!("actor{u}"), &mut cmd).unwrap()
            })
            .collect();
        HostFleet { net, _actors: actors, dir }
    }

    /// Runs the world on host 0 with `args` (plus `--metrics`) to the end: its reports, wall seconds and
    /// log. Panics if the world fails.
    pub fn run_world(&self, domain: u16, args: &[String]) -> (Result<Vec<isac::EpisodeReport>>, f64, String) {
        let metrics = self.dir.path().join("metrics.jsonl");
        let log_path = self.dir.path().join("world.log");
        let log = std::fs::File::create(&log_path).unwrap();
        let mut cmd = self.net.command(0, &crate::binary("world"));
        cmd.args(["--metrics", metrics.to_str().unwrap()])
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        let started = std::time::Instant::now();
        let mut world = crate::ChildGuard::spawn("world", &mut cmd).unwrap();
        let status = world.wait_for(std::time::Duration::from_secs(300)).unwrap();
        let seconds = started.elapsed().as_secs_f64();
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        assert!(status.success(), "{text}");
        (crate::read_reports(&metrics), seconds, text)
    }
}
