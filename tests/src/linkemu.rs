//! A userspace lossy link between test hosts, for kernels without `sch_netem` (this one): each host
//! namespace gets a TAP interface, and one relay in the test process opens every TAP (entering the host's
//! namespace for it) and switches Ethernet frames between them — a learning switch that floods broadcast,
//! multicast (DDS discovery) and unknown destinations — applying per-host, per-direction impairments:
//! independent or Gilbert–Elliott burst loss, fixed delay plus jitter (in order or reordering), duplication,
//! a bandwidth cap with a queue limit, and blackouts. Every random draw comes from a seeded stream per
//! (host, direction), so a failing run can be replayed; counters per (host, direction) say what happened.
//! Needs root, iproute2 and /dev/net/tun.

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BinaryHeap, HashMap};
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Gilbert–Elliott two-state loss: a good state losing `loss_good`, a bad one losing `loss_bad`, switching
/// with `p_good_to_bad` and `p_bad_to_good` per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Burst {
    pub p_good_to_bad: f64,
    pub p_bad_to_good: f64,
    pub loss_good: f64,
    pub loss_bad: f64,
}

/// What one direction of one host's link does to the frames crossing it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Impairment {
    /// Independent loss probability per frame (ignored when `burst` is set).
    pub loss: f64,
    pub burst: Option<Burst>,
    pub delay: Duration,
    /// Standard deviation of a normal jitter added to `delay` (clamped at zero).
    pub jitter: Duration,
    /// Let jitter reorder frames; otherwise a frame never leaves before the one ahead of it.
    pub reorder: bool,
    /// Probability that a frame is delivered twice.
    pub duplicate: f64,
    /// Bits per second; frames queue behind each other at this rate.
    pub rate_bps: Option<f64>,
    /// Frames waiting for the rate cap beyond this many are dropped (0 = no limit).
    pub queue_limit: usize,
    /// Windows after `LinkEmulator::start` during which every frame is dropped.
    pub blackouts: Vec<(Duration, Duration)>,
}

/// Counters of one direction of one host's link.
#[derive(Debug, Default)]
pub struct Counters {
    pub frames_in: AtomicU64,
    pub dropped: AtomicU64,
    pub delayed: AtomicU64,
    pub duplicated: AtomicU64,
}

/// A snapshot of [`Counters`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Count {
    pub frames_in: u64,
    pub dropped: u64,
    pub delayed: u64,
    pub duplicated: u64,
}

impl Counters {
    fn snapshot(&self) -> Count {
        Count {
            frames_in: self.frames_in.load(Ordering::SeqCst),
            dropped: self.dropped.load(Ordering::SeqCst),
            delayed: self.delayed.load(Ordering::SeqCst),
            duplicated: self.duplicated.load(Ordering::SeqCst),
        }
    }
}

/// One direction's impairment, its random stream and its state.
struct Direction {
    impairment: Impairment,
    rng: ChaCha8Rng,
    bad: bool,
    last_due: Instant,
    busy_until: Instant,
    queued: usize,
    /// When the impairment was set: blackout windows count from here.
    set_at: Instant,
}

impl Direction {
    fn new(seed: u64, now: Instant) -> Self {
        Direction {
            impairment: Impairment::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            bad: false,
            last_due: now,
            busy_until: now,
            queued: 0,
            set_at: now,
        }
    }

    /// The times at which copies of a frame of `len` bytes leave this direction (none: dropped).
    fn schedule(&mut self, len: usize, now: Instant, counters: &Counters) -> Vec<Instant> {
        counters.frames_in.fetch_add(1, Ordering::SeqCst);
        let imp = &self.impairment;
        let since = now.saturating_duration_since(self.set_at);
        let lost = if imp.blackouts.iter().any(|(from, to)| since >= *from && since < *to) {
            true
        } else if let Some(b) = imp.burst {
            let flip = if self.bad { b.p_bad_to_good } else { b.p_good_to_bad };
            if self.rng.random::<f64>() < flip {
                self.bad = !self.bad;
            }
            self.rng.random::<f64>() < if self.bad { b.loss_bad } else { b.loss_good }
        } else {
            imp.loss > 0.0 && self.rng.random::<f64>() < imp.loss
        };
        if lost {
            counters.dropped.fetch_add(1, Ordering::SeqCst);
            return Vec::new();
        }
        let mut start = now;
        if let Some(rate) = imp.rate_bps {
            if imp.queue_limit > 0 && self.busy_until > now && self.queued >= imp.queue_limit {
                counters.dropped.fetch_add(1, Ordering::SeqCst);
                return Vec::new();
            }
            self.queued = if self.busy_until > now { self.queued + 1 } else { 1 };
            start = self.busy_until.max(now) + Duration::from_secs_f64(len as f64 * 8.0 / rate);
            self.busy_until = start;
        }
        let jitter = if imp.jitter.is_zero() {
            0.0
        } else {
            let z: f64 = self.rng.sample(rand_distr::StandardNormal);
            z * imp.jitter.as_secs_f64()
        };
        let wait = (imp.delay.as_secs_f64() + jitter).max(0.0);
        let mut due = start + Duration::from_secs_f64(wait);
        if !imp.reorder {
            due = due.max(self.last_due);
        }
        self.last_due = due;
        if due > now {
            counters.delayed.fetch_add(1, Ordering::SeqCst);
        }
        let mut out = vec![due];
        if imp.duplicate > 0.0 && self.rng.random::<f64>() < imp.duplicate {
            counters.duplicated.fetch_add(1, Ordering::SeqCst);
            out.push(due);
        }
        out
    }
}

struct Pending {
    due: Instant,
    seq: u64,
    frame: Vec<u8>,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.due, self.seq) == (other.due, other.seq)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    // A max-heap popping the earliest due time first.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (other.due, other.seq).cmp(&(self.due, self.seq))
    }
}

/// Frames waiting to be written into one host's TAP.
#[derive(Default)]
struct Outbox {
    heap: Mutex<BinaryHeap<Pending>>,
    ready: Condvar,
}

/// What the link did with the frames that carried one DDS sample towards one host.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SampleFate {
    /// When the first copy reached the host, if one did.
    pub delivered: Option<Instant>,
    /// At least one copy was dropped on the way (a reliable writer may have resent it).
    pub dropped: bool,
}

/// The fate of every user-data sample sent towards each host, per (writer, sequence number).
pub type SampleFates = HashMap<(crate::rtps::Guid, i64), SampleFate>;

struct Port {
    egress: Mutex<Direction>,
    ingress: Mutex<Direction>,
    egress_counters: Counters,
    ingress_counters: Counters,
    outbox: Outbox,
    /// Filled only after [`LinkEmulator::track_samples`].
    fates: Mutex<SampleFates>,
}

/// The relay: a TAP in each host namespace, switched and impaired here. Stops (and removes its TAPs) on drop.
pub struct LinkEmulator {
    ports: Arc<Vec<Port>>,
    stop: Arc<AtomicBool>,
    tracking: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
    pub addresses: Vec<String>,
}

/// Runs `f` on a thread that has entered network namespace `ns` (sockets and devices it makes stay there).
pub fn in_netns<T: Send + 'static>(ns: &str, f: impl FnOnce() -> T + Send + 'static) -> Result<T> {
    let path = format!("/var/run/netns/{ns}");
    std::thread::spawn(move || -> Result<T> {
        let file = std::fs::File::open(&path).with_context(|| format!("opening {path}"))?;
        // SAFETY: setns only switches this thread's network namespace to the one `file` names.
        if unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) } != 0 {
            bail!("setns into {path}: {}", std::io::Error::last_os_error());
        }
        Ok(f())
    })
    .join()
    .map_err(|_| anyhow::anyhow!("the thread in {ns} panicked"))?
}

/// Notes that the frame carrying `samples` reached `port` (at `delivered`) or was dropped on the way.
fn record_fates(port: &Port, samples: &[(crate::rtps::Guid, i64)], delivered: Option<Instant>) {
    if samples.is_empty() {
        return;
    }
    let mut fates = port.fates.lock().unwrap_or_else(|e| e.into_inner());
    for &sample in samples {
        let fate = fates.entry(sample).or_default();
        fate.delivered = match (fate.delivered, delivered) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        fate.dropped |= delivered.is_none();
    }
}

/// `ip -n NS ARGS`.
fn ip(ns: &str, args: &[&str]) -> Result<()> {
    crate::netns::ip(&[&["-n", ns], args].concat())
}

impl LinkEmulator {
    /// Opens `tap0` in every namespace of `hosts` with address `10.78.<subnet>.<i+1>/24`, and starts the relay
    /// with no impairment; `seed` seeds every direction's random stream.
    pub fn start(hosts: &[String], subnet: u8, seed: u64) -> Result<LinkEmulator> {
        let now = Instant::now();
        let mut taps = Vec::new();
        let mut addresses = Vec::new();
        for (i, ns) in hosts.iter().enumerate() {
            let tap = in_netns(ns, || {
                let mut cfg = tun::Configuration::default();
                cfg.tun_name("tap0").layer(tun::Layer::L2).up();
                tun::create(&cfg)
            })?
            .with_context(|| format!("creating tap0 in {ns}"))?;
            let address = format!("10.78.{subnet}.{}", i + 1);
            ip(ns, &["addr", "add", &format!("{address}/24"), "dev", "tap0"])?;
            ip(ns, &["link", "set", "tap0", "up"])?;
            ip(ns, &["link", "set", "lo", "up"])?;
            taps.push(tap);
            addresses.push(address);
        }
        let ports: Arc<Vec<Port>> = Arc::new(
            (0..hosts.len() as u64)
                .map(|i| Port {
                    egress: Mutex::new(Direction::new(seed ^ (2 * i + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15), now)),
                    ingress: Mutex::new(Direction::new(seed ^ (2 * i + 2).wrapping_mul(0x9E37_79B9_7F4A_7C15), now)),
                    egress_counters: Counters::default(),
                    ingress_counters: Counters::default(),
                    outbox: Outbox::default(),
                    fates: Mutex::default(),
                })
                .collect(),
        );
        let stop = Arc::new(AtomicBool::new(false));
        let tracking = Arc::new(AtomicBool::new(false));
        let table: Arc<Mutex<HashMap<[u8; 6], usize>>> = Arc::default();
        let seq = Arc::new(AtomicU64::new(0));
        let mut threads = Vec::new();
        for (i, tap) in taps.into_iter().enumerate() {
            let (mut reader, mut writer) = tap.split();
            let (ports_r, stop_r, table_r, seq_r) = (ports.clone(), stop.clone(), table.clone(), seq.clone());
            let tracking_r = tracking.clone();
            threads.push(std::thread::spawn(move || {
                let mut buf = vec![0u8; 65_536];
                while !stop_r.load(Ordering::SeqCst) {
                    let Ok(n) = reader.read(&mut buf) else { break };
                    if n < 14 {
                        continue;
                    }
                    let frame = &buf[..n];
                    let (dst, src): ([u8; 6], [u8; 6]) =
                        (frame[..6].try_into().unwrap(), frame[6..12].try_into().unwrap());
                    let now = Instant::now();
                    let targets: Vec<usize> = {
                        let mut t = table_r.lock().unwrap_or_else(|e| e.into_inner());
                        t.insert(src, i);
                        match t.get(&dst) {
                            Some(&p) if dst[0] & 1 == 0 => vec![p],
                            _ => (0..ports_r.len()).filter(|&p| p != i).collect(),
                        }
                    };
                    let out_times = {
                        let mut e = ports_r[i].egress.lock().unwrap_or_else(|e| e.into_inner());
                        e.schedule(n, now, &ports_r[i].egress_counters)
                    };
                    let samples =
                        if tracking_r.load(Ordering::Relaxed) { crate::rtps::samples(frame) } else { Vec::new() };
                    for &p in &targets {
                        if out_times.is_empty() {
                            record_fates(&ports_r[p], &samples, None);
                        }
                        for &leave in &out_times {
                            let arrive = {
                                let mut d = ports_r[p].ingress.lock().unwrap_or_else(|e| e.into_inner());
                                d.schedule(n, leave, &ports_r[p].ingress_counters)
                            };
                            record_fates(&ports_r[p], &samples, arrive.first().copied());
                            let outbox = &ports_r[p].outbox;
                            let mut heap = outbox.heap.lock().unwrap_or_else(|e| e.into_inner());
                            for due in arrive {
                                heap.push(Pending {
                                    due,
                                    seq: seq_r.fetch_add(1, Ordering::SeqCst),
                                    frame: frame.to_vec(),
                                });
                            }
                            outbox.ready.notify_one();
                        }
                    }
                }
            }));
            let (ports_w, stop_w) = (ports.clone(), stop.clone());
            threads.push(std::thread::spawn(move || {
                let outbox = &ports_w[i].outbox;
                let mut heap = outbox.heap.lock().unwrap_or_else(|e| e.into_inner());
                while !stop_w.load(Ordering::SeqCst) {
                    let now = Instant::now();
                    match heap.peek().map(|p| p.due) {
                        Some(due) if due <= now => {
                            let p = heap.pop().expect("peeked");
                            drop(heap);
                            let _ = writer.write(&p.frame);
                            heap = outbox.heap.lock().unwrap_or_else(|e| e.into_inner());
                        }
                        Some(due) => {
                            heap = outbox.ready.wait_timeout(heap, due - now).unwrap_or_else(|e| e.into_inner()).0
                        }
                        None => {
                            heap = outbox
                                .ready
                                .wait_timeout(heap, Duration::from_millis(50))
                                .unwrap_or_else(|e| e.into_inner())
                                .0
                        }
                    }
                }
            }));
        }
        Ok(LinkEmulator { ports, stop, tracking, threads, addresses })
    }

    /// Sets what frames leaving host `h` (egress) or reaching it (ingress) go through, from now on;
    /// blackout windows count from this call.
    pub fn set(&self, h: usize, egress: Option<Impairment>, ingress: Option<Impairment>) {
        for (imp, dir) in [(egress, &self.ports[h].egress), (ingress, &self.ports[h].ingress)] {
            if let Some(imp) = imp {
                let mut d = dir.lock().unwrap_or_else(|e| e.into_inner());
                d.impairment = imp;
                d.set_at = Instant::now();
            }
        }
    }

    /// From now on, reads the DDS samples of every frame and keeps, per host, what became of each sample
    /// sent towards it ([`LinkEmulator::sample_fates`]); a few tens of bytes per sample and host.
    pub fn track_samples(&self) {
        self.tracking.store(true, Ordering::SeqCst);
    }

    /// What the link did with each sample sent towards host `h` since [`LinkEmulator::track_samples`].
    pub fn sample_fates(&self, h: usize) -> SampleFates {
        self.ports[h].fates.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Counters of host `h`'s (egress, ingress).
    pub fn counters(&self, h: usize) -> (Count, Count) {
        (self.ports[h].egress_counters.snapshot(), self.ports[h].ingress_counters.snapshot())
    }
}

impl Drop for LinkEmulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for p in self.ports.iter() {
            p.outbox.ready.notify_all();
        }
        // The readers block in read(); their TAPs go with the namespaces, which ends them. Do not join.
        self.threads.clear();
    }
}

/// Bare host namespaces `PREFIX-e0..` (loopback only until a [`LinkEmulator`] gives each a TAP); removed on
/// drop, which also ends the relay's readers.
pub struct Hosts {
    pub names: Vec<String>,
}

impl Hosts {
    pub fn new(label: &str, hosts: usize) -> Result<Hosts> {
        let prefix = format!("e{label}{}x{}", std::process::id() % 10_000, crate::unique_domain() % 200);
        let mut made = Hosts { names: Vec::new() };
        for h in 0..hosts {
            let name = format!("{prefix}-e{h}");
            crate::netns::ip(&["netns", "add", &name])?;
            made.names.push(name);
        }
        Ok(made)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for name in &self.names {
            let _ = crate::netns::ip(&["netns", "del", name]);
        }
    }
}
