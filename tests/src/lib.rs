//! Harness for tests that run the real binaries: they are built once per test process (release, as the
//! test command builds everything), every child has a deadline and is killed when its guard drops.

pub mod accounting;
pub mod chaos;
pub mod foxglove;
pub mod launch;
pub mod linkemu;
pub mod netns;
pub mod record;
pub mod rogue;
pub mod rtps;
pub mod soak;
pub mod stall;
use anyhow::{bail, Context, Result};
pub use record::{heuristic_bag, record_in_process};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the workspace").to_path_buf()
}

/// Path of a workspace binary, building all of them once (release profile) on first use.
pub fn binary(name: &str) -> PathBuf {
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        // The variables cargo sets for this test process would reach the build scripts that track them
        // (ring's reads CARGO_MANIFEST_DIR): every crate above ring would then be rebuilt here and again
        // by the next outer `cargo test`, about 3 minutes each way on 2 cores.
        for (key, _) in std::env::vars_os() {
            if key.to_str().is_some_and(set_by_cargo_for_this_test) {
                build.env_remove(key);
            }
        }
        let status = build
            .args(["build", "--release", "--bins", "--workspace"])
            .current_dir(workspace_root())
            .status()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if status.success() {
            Ok(())
        } else {
            Err(format!("cargo build failed: {status}"))
        }
    });
    if let Err(e) = built {
        panic!("{e}");
    }
    workspace_root().join("target/release").join(name)
}

/// The environment cargo gives a test process about its own package (not the user's cargo settings).
fn set_by_cargo_for_this_test(key: &str) -> bool {
    const PREFIXES: [&str; 3] = ["CARGO_PKG_", "CARGO_BIN_EXE_", "CARGO_MANIFEST_"];
    const NAMES: [&str; 5] =
        ["CARGO_CRATE_NAME", "CARGO_PRIMARY_PACKAGE", "CARGO_TARGET_TMPDIR", "CARGO_RUSTC_CURRENT_DIR", "OUT_DIR"];
    PREFIXES.iter().any(|p| key.starts_with(p)) || NAMES.contains(&key)
}

/// A child process that is killed (and reaped) when dropped, so a failing test leaves nothing behind.
pub struct ChildGuard {
    pub name: String,
    child: Option<Child>,
}

impl ChildGuard {
    /// Spawns `command` as the leader of its own process group, so that dropping the guard also ends
    /// what a script child started (a fleet's nodes), not only the script.
    pub fn spawn(name: &str, command: &mut Command) -> Result<Self> {
        use std::os::unix::process::CommandExt as _;
        let child = command.process_group(0).spawn().with_context(|| format!("spawning {name}"))?;
        Ok(ChildGuard { name: name.to_string(), child: Some(child) })
    }

    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// The child's exit status if it has exited (reaping it), `None` while it runs.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>> {
        let child = self.child.as_mut().context("child already reaped")?;
        let status = child.try_wait()?;
        if status.is_some() {
            self.child = None;
        }
        Ok(status)
    }

    /// Waits for the child to exit, failing (and killing it) after `deadline`.
    pub fn wait_for(&mut self, deadline: Duration) -> Result<ExitStatus> {
        match self.wait_until(deadline)? {
            Some(status) => Ok(status),
            None => {
                self.kill();
                bail!("{} did not finish within {:?}", self.name, deadline)
            }
        }
    }

    /// `wait_for`, but a child still running at `deadline` fails with what it and `others` were doing
    /// (`stall::report`: their threads' stacks and the end of each `<name>.log` in `logs`), taken before
    /// it is killed: a stall that CI hits once in many runs is then read from CI's log.
    pub fn wait_for_or_report(
        &mut self,
        deadline: Duration,
        logs: &Path,
        others: &[&ChildGuard],
    ) -> Result<ExitStatus> {
        if let Some(status) = self.wait_until(deadline)? {
            return Ok(status);
        }
        let fleet = std::iter::once(&*self).chain(others.iter().copied());
        let (pids, names): (Vec<u32>, Vec<String>) = fleet.map(|c| (c.id(), c.name.clone())).unzip();
        let report = stall::report(logs, &pids, &names);
        self.kill();
        bail!("{} did not finish within {deadline:?}; what the processes were doing:\n{report}", self.name)
    }

    /// The child's exit status once it exits, `None` if it still runs after `deadline`.
    fn wait_until(&mut self, deadline: Duration) -> Result<Option<ExitStatus>> {
        let start = Instant::now();
        let child = self.child.as_mut().context("child already reaped")?;
        while start.elapsed() <= deadline {
            if let Some(status) = child.try_wait()? {
                self.child = None;
                return Ok(Some(status));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(None)
    }

    /// Sends SIGINT (a node's clean shutdown) and waits for it to exit 0 within `deadline`.
    pub fn interrupt_and_wait(&mut self, deadline: Duration) -> Result<()> {
        let sent = Command::new("kill").args(["-INT", &self.id().to_string()]).status()?;
        anyhow::ensure!(sent.success(), "kill -INT {} ({}) failed", self.id(), self.name);
        let status = self.wait_for(deadline)?;
        anyhow::ensure!(status.success(), "{} exited with {status} after SIGINT", self.name);
        Ok(())
    }

    /// SIGKILLs the child's whole process group and reaps the child.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            // SAFETY: kill(2) with a negative pid signals the group the child leads; no memory is shared.
            unsafe { libc::kill(-(child.id() as libc::pid_t), libc::SIGKILL) };
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    pub fn child_mut(&mut self) -> Option<&mut Child> {
        self.child.as_mut()
    }

    /// Sends `sig` to the child alone (SIGSTOP, SIGCONT, ...); nothing once it has been reaped.
    pub fn signal(&self, sig: libc::c_int) {
        if let Some(child) = &self.child {
            // SAFETY: kill(2) on a child this process spawned and has not reaped; no memory is shared.
            unsafe { libc::kill(child.id() as libc::pid_t, sig) };
        }
    }
}

/// Waits until the file `log` holds `needle` (a node's log line), failing after `deadline`.
pub fn wait_for_line(log: &Path, needle: &str, deadline: Duration) -> Result<()> {
    let start = Instant::now();
    while !std::fs::read_to_string(log).unwrap_or_default().contains(needle) {
        if start.elapsed() > deadline {
            bail!("no `{needle}` in {} within {deadline:?}", log.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Runs a binary to completion with a deadline, returning its stdout; fails on a non-zero exit.
pub fn run_to_end(name: &str, args: &[&str], deadline: Duration) -> Result<String> {
    // One file per call: tests of one binary run in parallel, and may run the same program at once.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out_path = std::env::temp_dir().join(format!("aeris-{}-{}-{call}.out", name, std::process::id()));
    let out_file = std::fs::File::create(&out_path)?;
    let mut guard =
        ChildGuard::spawn(name, Command::new(binary(name)).args(args).stdout(out_file).stderr(Stdio::inherit()))?;
    let status = guard.wait_for(deadline)?;
    let stdout = std::fs::read_to_string(&out_path)?;
    let _ = std::fs::remove_file(&out_path);
    if !status.success() {
        bail!("{name} {args:?} exited with {status}\n{stdout}");
    }
    Ok(stdout)
}

/// A fresh scratch directory under the system temp dir, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(label: &str) -> Result<Self> {
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("aeris-{label}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)?;
        Ok(TempDir(dir))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Reads a JSON-lines metrics file as episode reports.
pub fn read_reports(path: &Path) -> Result<Vec<isac::EpisodeReport>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .map(|l| serde_json::from_str(l).with_context(|| format!("bad line in {}: {l}", path.display())))
        .collect()
}

/// The per-slot control latencies (µs) a world wrote with `-p latency_out:=PATH`, one per line.
pub fn read_latencies_us(path: &Path) -> Result<Vec<u64>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines().map(|l| l.parse().with_context(|| format!("bad line in {}: {l}", path.display()))).collect()
}

/// The `p` quantile (nearest rank) of `sorted_us`, latencies in µs sorted ascending, in ms; NaN if empty.
pub fn percentile_ms(sorted_us: &[u64], p: f64) -> f64 {
    let rank = ((sorted_us.len() as f64 - 1.0) * p).round() as usize;
    sorted_us.get(rank).map_or(f64::NAN, |&us| us as f64 / 1000.0)
}

/// A ROS domain id of its own for each fleet a test process starts, so parallel runs never cross.
pub fn unique_domain() -> u16 {
    static NEXT: std::sync::atomic::AtomicU16 = std::sync::atomic::AtomicU16::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    // Domains 100..=229, spread by process id so concurrent test binaries rarely meet.
    100 + ((std::process::id() as u16).wrapping_mul(7).wrapping_add(n * 13)) % 130
}

/// Fleet tests share two cores: run them one at a time within a test binary.
pub fn fleet_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Starts workspace binary `bin` on ROS domain `domain` with `args`, stdout and stderr into `log`.
pub fn spawn_node<S: AsRef<std::ffi::OsStr>>(
    name: &str,
    bin: &str,
    domain: u16,
    args: &[S],
    log: &Path,
) -> Result<ChildGuard> {
    let log = std::fs::File::create(log)?;
    let mut cmd = Command::new(binary(bin));
    cmd.args(args).env("ROS_DOMAIN_ID", domain.to_string()).stdout(log.try_clone()?).stderr(log);
    ChildGuard::spawn(name, &mut cmd)
}

/// Starts `/uavN/actor` on `domain`, logging to `log`.
pub fn spawn_actor(domain: u16, uav: usize, extra: &[&str], log: &Path) -> Result<ChildGuard> {
    let ns = format!("__ns:=/uav{uav}");
    let args: Vec<&str> = extra.iter().copied().chain(["--ros-args", "-r", &ns]).collect();
    spawn_node(&format!("actor{uav}"), "actor", domain, &args, log)
}

/// Actor arguments for a recorded fleet: act only once the world and the recorder matched the action writer.
pub const ACTOR_RECORDED: &[&str] = &["--ros-args", "-p", "wait_for_recorder:=true", "--"];

/// Starts the actors of `uavs`, each logging to `dir/actorN.log`.
pub fn spawn_actors(domain: u16, uavs: std::ops::Range<usize>, extra: &[&str], dir: &Path) -> Vec<ChildGuard> {
    uavs.map(|u| spawn_actor(domain, u, extra, &dir.join(format!("actor{u}.log"))).expect("actor starts")).collect()
}

/// Starts the world node on `domain` with `args`, logging to `log`.
pub fn spawn_world(domain: u16, args: &[String], log: &Path) -> Result<ChildGuard> {
    spawn_node("world", "world", domain, args, log)
}

/// What patched RustDDS logs when a writer sets a reliable reader aside as unresponsive (PATCHED.md).
pub const READER_SET_ASIDE: &str = "set aside as unresponsive";

/// The slots a bag holds: its `/world/state` messages, read strictly.
pub fn bag_slots(bag: &Path) -> Result<u64> {
    let mut slots = 0u64;
    let state = aeris_msgs::contract::STATE;
    aeris_bag::Bag::open(bag)?.for_each(aeris_bag::ReadMode::Strict, |msg| slots += u64::from(msg.topic == state))?;
    Ok(slots)
}

/// Starts a recorder writing the bag `out`, with `extra` flags, logging to `log`.
pub fn spawn_recorder(domain: u16, out: &Path, extra: &[&str], log: &Path) -> Result<ChildGuard> {
    let args: Vec<&std::ffi::OsStr> = [std::ffi::OsStr::new("--out"), out.as_os_str()]
        .into_iter()
        .chain(extra.iter().map(std::ffi::OsStr::new))
        .collect();
    spawn_node("recorder", "recorder", domain, &args, log)
}

/// The project's Python (with the test peers) from launch_scripts/setup.sh.
pub fn venv_python() -> PathBuf {
    workspace_root().join(".venv/bin/python")
}

/// The in-process reference: the same world, seed and policies, no DDS.
pub fn in_process(
    cfg: &isac::WorldConfig,
    seed: u64,
    episodes: u64,
    make: &dyn Fn(usize) -> Box<dyn isac::Policy>,
) -> Vec<isac::EpisodeReport> {
    let mut world = isac::World::new(cfg.clone()).expect("valid config");
    let mut policies: Vec<Box<dyn isac::Policy>> = (0..cfg.num_uavs).map(make).collect();
    isac::rollouts(&mut world, &mut policies, seed, 0..episodes).expect("rollout")
}

/// Every message of `bag`, read strictly, grouped by topic in the bag's order.
pub fn messages_by_topic(bag: &Path) -> std::collections::BTreeMap<String, Vec<Vec<u8>>> {
    let (msgs, report) = aeris_bag::Bag::open(bag).unwrap().read_all(aeris_bag::ReadMode::Strict).unwrap();
    assert!(report.is_complete(), "{}", report.describe());
    let mut out: std::collections::BTreeMap<String, Vec<Vec<u8>>> = Default::default();
    for m in msgs {
        out.entry(m.topic).or_default().push(m.data);
    }
    out
}

/// Plays `bag` with the player (`--delay-s 2`) on a fresh domain into a recorder of a 3-UAV fleet's topics
/// writing `dir/replayed`; the recorded bag, once the player finished and the recorder stopped.
pub fn play_into_recorder(bag: &Path, dir: &Path) -> PathBuf {
    let (domain, replayed) = (unique_domain(), dir.join("replayed"));
    let mut recorder = spawn_recorder(domain, &replayed, &["--uavs", "3"], &dir.join("rec.log")).unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let log = dir.join("player.log");
    let mut player = spawn_node("player", "player", domain, &[bag.to_str().unwrap(), "--delay-s", "2"], &log).unwrap();
    let played = player.wait_for(Duration::from_secs(120)).unwrap();
    assert!(played.success(), "{}", std::fs::read_to_string(&log).unwrap_or_default());
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    replayed
}
