//! A soak run: a real fleet over DDS for a long time, with every process sampled from /proc, and the targets
//! an operator who leaves a fleet flying overnight checks. The world, M actors, a recorder (splitting its bag
//! or writing one file) and an `aeris-topic echo` subscriber run as separate processes; every `sample_s`
//! seconds each one's RSS and CPU time, the slots done (from the world's metrics lines) and the bag's size
//! are sampled, with the host's CPU time (busy and stolen by the hypervisor); at the end the world's per-slot
//! latencies and the bag's slot count are read. Windows are counted in slots, so the figures are ratios
//! within one run; the actors' CPU time per slot (the same inference every slot) and the host's steal say
//! whether the machine itself got slower.

use crate::stall::stat_fields;
use crate::{spawn_actors, spawn_node, spawn_recorder, spawn_world, ChildGuard, TempDir, ACTOR_RECORDED};
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct SoakConfig {
    pub uavs: usize,
    pub episodes: u64,
    pub horizon: usize,
    /// The recorder starts a new storage file every this many MB (`None`: one file for the whole run).
    pub split_mb: Option<u64>,
    /// Slots per window of the table.
    pub window_slots: u64,
    pub sample_s: f64,
    /// Where the bag, the logs, the samples and the plot go (a scratch folder if `None`).
    pub out: Option<PathBuf>,
    pub targets: SoakTargets,
}

/// The targets, checked at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoakTargets {
    /// RSS growth of any process after the warm-up, per 100k slots, relative to its RSS then.
    pub max_rss_growth_per_100k_slots: f64,
    /// The later half's p99 slot latency over the earlier half's after warm-up (each half's quietest
    /// window), over the machine's slowdown between those two windows.
    pub max_p99_ratio: f64,
}

impl SoakTargets {
    /// An hour or more: the targets an operator leaving a fleet overnight checks.
    pub const HOUR: Self = Self { max_rss_growth_per_100k_slots: 0.02, max_p99_ratio: 1.25 };
    /// Five minutes on a shared 2-core machine cannot judge those: over 100k slots RSS moved by −0.5% and
    /// +7.2% in two runs of the same code as the allocator took and returned pages, and one window's p99
    /// swung between 7.4 and 11.7 ms in one CI run as the host's steal went from 0.8% to 7.6%. These catch
    /// a leak of tens of bytes a slot and a tail latency that doubles, not the hour's 2% and 25%.
    pub const FIVE_MINUTES: Self = Self { max_rss_growth_per_100k_slots: 0.15, max_p99_ratio: 2.0 };
}

/// One sample of one process.
#[derive(Debug, Clone, Copy)]
struct ProcSample {
    rss_kb: u64,
    cpu_ticks: u64,
}

/// The host's CPU time over all cores (from /proc/stat), in ticks.
#[derive(Debug, Clone, Copy)]
struct HostCpu {
    total: u64,
    steal: u64,
}

#[derive(Debug, Clone)]
struct Sample {
    elapsed_s: f64,
    slots: u64,
    procs: Vec<Option<ProcSample>>,
    host: Option<HostCpu>,
    bag_bytes: u64,
}

/// A finished soak: what was sampled and what the targets say.
pub struct SoakReport {
    pub config: SoakConfig,
    names: Vec<String>,
    samples: Vec<Sample>,
    latencies_us: Vec<u64>,
    pub world_slots: u64,
    pub bag_slots: u64,
    pub fallbacks: u64,
    /// Log lines where a writer set a reliable reader aside as unresponsive (patched RustDDS): the fleet
    /// flies on, so without a fault injected such a line is the only sign of a reader that stopped
    /// acknowledging, the stall one CI run hit.
    pub readers_set_aside: Vec<String>,
    pub wall_s: f64,
    /// Slots before the steady state the targets are judged on: window 0 (start-up, discovery, the
    /// allocator's first pages). A recorder's first split ends no growth: its chunk indexes wait for the
    /// summary in a file, not in memory (patched mcap), so it is judged from window 1 on, split or not.
    pub warm_up_slots: u64,
    /// Per process: RSS growth per 100k slots after the warm-up window, relative to its RSS then.
    pub rss_growth: Vec<(String, f64)>,
    /// The windows the p99 target compares: the quietest (least p99) of the earlier half of the windows
    /// after warm-up, and of the later half. A drift raises every later window; a noisy neighbour, one or
    /// two of them, so the least of each half says which it was.
    pub early_window: u64,
    pub late_window: u64,
    pub p99_early_ms: f64,
    pub p99_late_ms: f64,
    /// The actors' CPU time per slot in the late window over the early one: how much slower the machine
    /// ran the same work (1 when it could not be measured).
    pub machine_slowdown: f64,
}

fn proc_sample(pid: u32) -> Option<ProcSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss_kb = status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.split_whitespace().next()?.parse().ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields = stat_fields(&stat);
    let cpu_ticks = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ProcSample { rss_kb, cpu_ticks })
}

fn host_cpu() -> Option<HostCpu> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    // `cpu  user nice system idle iowait irq softirq steal ...` (guest time is inside user already).
    let ticks: Vec<u64> =
        stat.lines().next()?.split_whitespace().skip(1).take(8).map(|v| v.parse().ok()).collect::<Option<_>>()?;
    Some(HostCpu { total: ticks.iter().sum(), steal: *ticks.get(7)? })
}

/// Bytes of the files in `dir`.
fn dir_usage(dir: &Path) -> u64 {
    let sizes: Vec<u64> = std::fs::read_dir(dir)
        .map_or_else(|_| Vec::new(), |e| e.flatten().filter_map(|e| e.metadata().ok()).map(|m| m.len()).collect());
    sizes.iter().sum()
}

/// The `p` quantile (ms) of unsorted latencies (µs).
fn percentile_of(values: &[u64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_unstable();
    crate::percentile_ms(&sorted, p)
}

/// Least-squares slope of `y` against `x`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// A soak fails when no episode ends for this long. An episode of a few hundred slots takes a second or
/// two; the world waits at most 30 s for its fleet at start and 10 s per slot for an action, so a stalled
/// fleet would otherwise crawl on for hours: a CI run spent its last 3,000 s so, one actor's every write
/// refused by a full reliable send window (docs/benchmarks.md, "A stalled soak").
const STALL: Duration = Duration::from_secs(120);

/// Runs the soak to the end of its episodes.
pub fn run(config: SoakConfig) -> Result<SoakReport> {
    let scratch = TempDir::new("soak")?;
    let out = config.out.clone().unwrap_or_else(|| scratch.path().to_path_buf());
    std::fs::create_dir_all(&out)?;
    let domain = crate::unique_domain();
    let m = config.uavs.to_string();
    let bag = out.join("bag");
    if bag.exists() {
        bail!("{} exists: a soak writes a new bag", bag.display());
    }
    let split = config.split_mb.map(|mb| mb.to_string());
    let mut recorder_args = vec!["--uavs", &m, "--compress"];
    if let Some(mb) = &split {
        recorder_args.extend(["--split-mb", mb]);
    }
    let mut recorder = spawn_recorder(domain, &bag, &recorder_args, &out.join("recorder.log"))?;
    let echo = spawn_node("echo", "aeris-topic", domain, &["echo", "/world/state"], Path::new("/dev/null"))?;
    let actors = spawn_actors(domain, 0..config.uavs, ACTOR_RECORDED, &out);
    let metrics = out.join("metrics.jsonl");
    let latency = out.join("latency_us.txt");
    let world_args: Vec<String> = ["--uavs", &m, "--episodes", &config.episodes.to_string()]
        .into_iter()
        .map(String::from)
        .chain(["--horizon".into(), config.horizon.to_string(), "--timeout-ms".into(), "10000".into()])
        .chain(["--metrics".into(), metrics.display().to_string(), "--ros-args".into(), "-p".into()])
        .chain([format!("latency_out:={}", latency.display()), "-p".into(), "wait_for_recorder:=true".into()])
        .collect();
    let started = Instant::now();
    let mut world = spawn_world(domain, &world_args, &out.join("world.log"))?;
    let mut names = vec!["world".to_string()];
    names.extend((0..config.uavs).map(|u| format!("actor{u}")));
    names.extend(["recorder".to_string(), "echo".to_string()]);
    let pids: Vec<u32> =
        [world.id()].into_iter().chain(actors.iter().map(ChildGuard::id)).chain([recorder.id(), echo.id()]).collect();
    let mut samples = Vec::new();
    let (mut last_lines, mut last_progress) = (0, Instant::now());
    let status = loop {
        let lines = std::fs::read_to_string(&metrics).map_or(0, |t| t.lines().count() as u64);
        let bag_bytes = dir_usage(&bag);
        samples.push(Sample {
            elapsed_s: started.elapsed().as_secs_f64(),
            slots: lines * config.horizon as u64,
            procs: pids.iter().map(|&p| proc_sample(p)).collect(),
            host: host_cpu(),
            bag_bytes,
        });
        if let Some(status) = world.try_wait()? {
            break status;
        }
        if lines > last_lines {
            (last_lines, last_progress) = (lines, Instant::now());
        } else if last_progress.elapsed() > STALL {
            bail!(
                "no episode ended for {STALL:?} after {lines}: the fleet stalled\n{}",
                crate::stall::report(&out, &pids, &names)
            );
        }
        std::thread::sleep(Duration::from_secs_f64(config.sample_s));
    };
    let wall_s = started.elapsed().as_secs_f64();
    if !status.success() {
        bail!("the world failed ({status}): see {}", out.join("world.log").display());
    }
    recorder.interrupt_and_wait(Duration::from_secs(120)).context("finishing the bag")?;
    drop(echo);
    drop(actors);
    let reports = crate::read_reports(&metrics)?;
    let fallbacks = reports.iter().map(|r| r.fallback_timeout + r.fallback_malformed + r.fallback_non_finite).sum();
    let latencies_us = crate::read_latencies_us(&latency)?;
    let readers_set_aside = names
        .iter()
        .flat_map(|name| {
            let text = std::fs::read_to_string(out.join(format!("{name}.log"))).unwrap_or_default();
            let lines = text.lines().filter(|l| l.contains(crate::READER_SET_ASIDE));
            lines.map(|l| format!("{name}: {l}")).collect::<Vec<_>>()
        })
        .collect();
    let bag_slots = crate::bag_slots(&bag)?;
    let world_slots = latencies_us.len() as u64;
    let mut report = SoakReport {
        config,
        names,
        samples,
        latencies_us,
        world_slots,
        bag_slots,
        fallbacks,
        readers_set_aside,
        wall_s,
        warm_up_slots: 0,
        rss_growth: Vec::new(),
        early_window: 0,
        late_window: 0,
        p99_early_ms: 0.0,
        p99_late_ms: 0.0,
        machine_slowdown: 1.0,
    };
    report.measure();
    if report.config.out.is_some() {
        std::fs::write(out.join("soak.md"), report.table())?;
        report.plot(&out.join("soak.png"))?;
    }
    Ok(report)
}

impl SoakReport {
    fn windows(&self) -> u64 {
        self.world_slots / self.config.window_slots
    }

    fn latencies_of(&self, window: u64) -> &[u64] {
        let w = self.config.window_slots as usize;
        let start = window as usize * w;
        &self.latencies_us[start.min(self.latencies_us.len())..((window as usize + 1) * w).min(self.latencies_us.len())]
    }

    /// The first window after the warm-up.
    fn first_steady_window(&self) -> u64 {
        self.warm_up_slots / self.config.window_slots
    }

    /// The growth and latency figures the targets are checked on, after the warm-up.
    fn measure(&mut self) {
        let w = self.config.window_slots;
        self.warm_up_slots = w;
        let warm = self.warm_up_slots;
        self.rss_growth = (0..self.names.len())
            .map(|i| {
                let points: Vec<(f64, f64)> = self
                    .samples
                    .iter()
                    .filter(|s| s.slots >= warm)
                    .filter_map(|s| Some((s.slots as f64, s.procs[i]?.rss_kb as f64)))
                    .collect();
                let base = points.first().map_or(f64::NAN, |p| p.1);
                let growth = if points.len() >= 3 { slope(&points) * 100_000.0 / base } else { f64::NAN };
                (self.names[i].clone(), growth)
            })
            .collect();
        let last = self.windows().saturating_sub(1);
        let first = self.first_steady_window().min(last);
        // Two halves of the steady windows; with an odd count the middle one is in neither.
        let steady = last - first + 1;
        let half = (steady / 2).max(1);
        (self.early_window, self.p99_early_ms) = self.quietest_window(first..=first + half - 1);
        (self.late_window, self.p99_late_ms) = self.quietest_window(last + 1 - half..=last);
        let cpu = |w| self.window_actor_cpu_ms(w);
        self.machine_slowdown = match (cpu(self.early_window), cpu(self.late_window)) {
            (Some(a), Some(b)) if a > 0.0 => b / a,
            _ => 1.0,
        };
    }

    /// The window of `windows` with the least p99 slot latency (the earliest of equals), and that p99.
    fn quietest_window(&self, windows: std::ops::RangeInclusive<u64>) -> (u64, f64) {
        let start = *windows.start();
        let p99 = |w| percentile_of(self.latencies_of(w), 0.99);
        // total_cmp puts an empty window's NaN after every number; min_by keeps the first of equals.
        windows.map(|w| (w, p99(w))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((start, f64::NAN))
    }

    /// The p99 ratio the target judges: the later half's quietest window over the earlier half's, divided
    /// by the machine's own slowdown when it ran the same work slower (a noisy neighbour is not the fleet's
    /// drift).
    pub fn p99_ratio_for_the_machine(&self) -> f64 {
        self.p99_late_ms / self.p99_early_ms / self.machine_slowdown.max(1.0)
    }

    /// The targets (the config's) that were missed, each in words; empty when all held.
    pub fn failures(&self) -> Vec<String> {
        let SoakTargets { max_rss_growth_per_100k_slots: rss_limit, max_p99_ratio } = self.config.targets;
        let mut failed = Vec::new();
        if self.windows() < self.first_steady_window() + 2 {
            failed.push(format!(
                "only {} windows of {} slots, {} of them warm-up: too short to judge",
                self.windows(),
                self.config.window_slots,
                self.first_steady_window()
            ));
        }
        for (name, growth) in &self.rss_growth {
            // NaN (too few samples) fails as well.
            let held = growth.abs() <= rss_limit;
            if !held {
                let (grows, limit) = (growth * 100.0, rss_limit * 100.0);
                failed.push(format!("{name}: RSS grows {grows:+.2}% per 100k slots (at most {limit}%)"));
            }
        }
        // NaN (no latencies) fails as well.
        let p99_held = self.p99_ratio_for_the_machine() <= max_p99_ratio;
        if !p99_held {
            failed.push(format!(
                "p99 slot latency {:.3} ms in the later half's quietest window ({}) against {:.3} ms in the \
                 earlier half's ({}) after warm-up (×{:.2} with the machine ×{:.2} slower; at most \
                 ×{max_p99_ratio})",
                self.p99_late_ms,
                self.late_window,
                self.p99_early_ms,
                self.early_window,
                self.p99_ratio_for_the_machine(),
                self.machine_slowdown
            ));
        }
        if self.fallbacks != 0 {
            failed.push(format!("{} slots fell back without any fault", self.fallbacks));
        }
        if let Some(first) = self.readers_set_aside.first() {
            let n = self.readers_set_aside.len();
            failed.push(format!("a reliable reader stopped acknowledging without any fault ({n} lines; {first})"));
        }
        if self.bag_slots != self.world_slots {
            failed.push(format!("the bag holds {} slots, the world stepped {}", self.bag_slots, self.world_slots));
        }
        failed
    }

    /// The sample before window `window` (or the first) and the window's last one.
    fn window_bounds(&self, window: u64) -> Option<(&Sample, &Sample)> {
        let w = self.config.window_slots;
        let before = self.samples.iter().rev().find(|s| s.slots / w < window).or(self.samples.first())?;
        let last = self.samples.iter().rfind(|s| s.slots / w == window)?;
        Some((before, last))
    }

    /// RSS (MB) of process `i` at the last sample of the window; CPU % over the window.
    fn window_procs(&self, window: u64, i: usize) -> (Option<f64>, Option<f64>) {
        let Some((first, last)) = self.window_bounds(window) else { return (None, None) };
        let rss = last.procs[i].map(|p| p.rss_kb as f64 / 1024.0);
        let cpu = match (first.procs[i], last.procs[i]) {
            (Some(a), Some(b)) if last.elapsed_s > first.elapsed_s => {
                Some((b.cpu_ticks - a.cpu_ticks) as f64 / 100.0 / (last.elapsed_s - first.elapsed_s) * 100.0)
            }
            _ => None,
        };
        (rss, cpu)
    }

    /// The host's stolen share of CPU time over the window (%).
    fn window_steal(&self, window: u64) -> Option<f64> {
        let (a, b) = self.window_bounds(window)?;
        let (a, b) = (a.host?, b.host?);
        let total = b.total.checked_sub(a.total).filter(|&t| t > 0)?;
        Some(b.steal.saturating_sub(a.steal) as f64 / total as f64 * 100.0)
    }

    /// The actors' mean CPU time per slot over the window (ms): the same inference every slot, so a
    /// change says the machine got slower or faster, not the fleet's code.
    fn window_actor_cpu_ms(&self, window: u64) -> Option<f64> {
        let (a, b) = self.window_bounds(window)?;
        let slots = b.slots.checked_sub(a.slots).filter(|&n| n > 0)?;
        let actors: Vec<u64> = (1..=self.config.uavs)
            .map(|i| Some(b.procs[i]?.cpu_ticks.saturating_sub(a.procs[i]?.cpu_ticks)))
            .collect::<Option<_>>()?;
        // Ticks are 10 ms.
        Some(actors.iter().sum::<u64>() as f64 * 10.0 / actors.len() as f64 / slots as f64)
    }

    /// The table: per window of slots, latency, bag size and each process's RSS and CPU; then the
    /// targets.
    pub fn table(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let split = c.split_mb.map_or("one file".to_string(), |mb| format!("--split-mb {mb}"));
        let _ = writeln!(s, "Soak: M = {}, {} episodes of {} slots, recorder --compress {split}, aeris-topic echo /world/state; {:.0} s wall\n", c.uavs, c.episodes, c.horizon, self.wall_s);
        let mut head = "| window (slots) | p50 ms | p99 ms | bag MB | host steal % | actor CPU ms/slot |".to_string();
        for n in &self.names {
            let _ = write!(head, " {n} MB / CPU % |");
        }
        let _ = writeln!(s, "{head}\n|{}", "---|".repeat(6 + self.names.len()));
        for w in 0..self.windows() {
            let lat = self.latencies_of(w);
            let bag = self.samples.iter().rfind(|x| x.slots / c.window_slots == w).map_or(0, |x| x.bag_bytes);
            let _ = write!(
                s,
                "| {}–{} | {:.3} | {:.3} | {:.1} |",
                w * c.window_slots,
                (w + 1) * c.window_slots,
                percentile_of(lat, 0.5),
                percentile_of(lat, 0.99),
                bag as f64 / 1e6
            );
            let or_dash = |v: Option<f64>, digits: usize| v.map_or("–".to_string(), |v| format!("{v:.digits$}"));
            let _ = write!(s, " {} | {} |", or_dash(self.window_steal(w), 1), or_dash(self.window_actor_cpu_ms(w), 3));
            for i in 0..self.names.len() {
                match self.window_procs(w, i) {
                    (Some(rss), Some(cpu)) => {
                        let _ = write!(s, " {rss:.1} / {cpu:.0} |");
                    }
                    (Some(rss), None) => {
                        let _ = write!(s, " {rss:.1} / – |");
                    }
                    _ => s.push_str(" – |"),
                }
            }
            s.push('\n');
        }
        let first = self.first_steady_window();
        let _ =
            writeln!(s, "\nWarm-up: the first {} slots (windows 0–{}). Targets:", self.warm_up_slots, first.max(1) - 1);
        let targets = c.targets;
        let rss_limit = targets.max_rss_growth_per_100k_slots * 100.0;
        for (name, g) in &self.rss_growth {
            let g = g * 100.0;
            let _ = writeln!(s, "- {name}: RSS growth after warm-up {g:+.3}% per 100k slots (at most {rss_limit}%)");
        }
        let (early, late) = (self.early_window, self.late_window);
        let steal = |w| self.window_steal(w).map_or("–".to_string(), |v| format!("{v:.1}%"));
        let _ = writeln!(
            s,
            "- machine: the actors' CPU time per slot (the same inference every slot), window {late} against \
             window {early}, ×{:.2}; host steal {} → {}",
            self.machine_slowdown,
            steal(early),
            steal(late)
        );
        let _ = writeln!(
            s,
            "- p99 slot latency, the quietest window of each half after warm-up: later (window {late}) {:.3} \
             ms, earlier (window {early}) {:.3} ms, ratio {:.3}; over the machine's slowdown (when above 1) \
             {:.3} (at most {})",
            self.p99_late_ms,
            self.p99_early_ms,
            self.p99_late_ms / self.p99_early_ms,
            self.p99_ratio_for_the_machine(),
            targets.max_p99_ratio
        );
        let _ = writeln!(s, "- fallbacks: {} (none allowed)", self.fallbacks);
        let set_aside = self.readers_set_aside.len();
        let _ = writeln!(s, "- reliable readers set aside as unresponsive: {set_aside} (none allowed)");
        let _ = writeln!(s, "- slots: world {}, bag {}", self.world_slots, self.bag_slots);
        let failed = self.failures();
        let _ = writeln!(
            s,
            "\n{}",
            if failed.is_empty() { "All targets held.".to_string() } else { format!("MISSED: {}", failed.join("; ")) }
        );
        s
    }

    /// RSS of every process and the p50/p99 slot latency per window, against slots done.
    pub fn plot(&self, path: &Path) -> Result<()> {
        use plotters::prelude::*;
        let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(450);
        let max_slots = self.world_slots.max(1) as f64;
        let max_rss = self
            .samples
            .iter()
            .flat_map(|s| s.procs.iter().flatten().map(|p| p.rss_kb as f64 / 1024.0))
            .fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(&top)
            .caption("RSS per process", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..max_slots, 0.0..max_rss * 1.1)?;
        chart.configure_mesh().x_desc("slots").y_desc("MB").draw()?;
        for (i, name) in self.names.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let line = self.samples.iter().filter_map(|s| Some((s.slots as f64, s.procs[i]?.rss_kb as f64 / 1024.0)));
            chart
                .draw_series(LineSeries::new(line, color))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        let per_window: Vec<(f64, f64, f64)> = (0..self.windows())
            .map(|w| {
                (
                    (w as f64 + 0.5) * self.config.window_slots as f64,
                    percentile_of(self.latencies_of(w), 0.5),
                    percentile_of(self.latencies_of(w), 0.99),
                )
            })
            .collect();
        let max_ms = per_window.iter().map(|w| w.2).fold(0.1, f64::max);
        let mut chart = ChartBuilder::on(&bottom)
            .caption("control-slot latency per window", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..max_slots, 0.0..max_ms * 1.1)?;
        chart.configure_mesh().x_desc("slots").y_desc("ms").draw()?;
        chart
            .draw_series(LineSeries::new(per_window.iter().map(|w| (w.0, w.1)), BLUE))?
            .label("p50")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], BLUE));
        chart
            .draw_series(LineSeries::new(per_window.iter().map(|w| (w.0, w.2)), RED))?
            .label("p99")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED));
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        root.present()?;
        Ok(())
    }
}

/// The least heap in use the world logged (`--log-level aeris_world:=debug`, one line per episode) in each
/// span of `episodes_per_span` episodes (episode `e` in span `e / episodes_per_span`), in KB, first span
/// first. A DDS writer frees the samples its readers acknowledged once a second, so the heap in use is a
/// saw-tooth over the samples in flight; its troughs are what the process keeps, and they rise only if
/// something is kept per episode. Spans are counted in episodes, so a run of N episodes always gives the
/// same number of spans; the caller paces the world so that each span lasts long enough to hold a cleaning.
pub fn heap_troughs_kb(world_log: &str, episodes_per_span: u64) -> Vec<u64> {
    let mut troughs: Vec<(u64, u64)> = Vec::new();
    for line in world_log.lines() {
        // "... DEBUG aeris_world: episode 12: heap in use 3384 KB, held 9000 KB"
        let Some((head, rest)) = line.split_once(": heap in use ") else { continue };
        let Some(kb) = rest.split(' ').next().and_then(|v| v.parse().ok()) else { continue };
        let Some(episode) = head.rsplit("episode ").next().and_then(|v| v.parse::<u64>().ok()) else { continue };
        let span = episode / episodes_per_span.max(1);
        match troughs.last_mut() {
            Some((s, least)) if *s == span => *least = (*least).min(kb),
            _ => troughs.push((span, kb)),
        }
    }
    troughs.into_iter().map(|(_, kb)| kb).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_heap_troughs_are_the_least_in_use_per_span_of_episodes() {
        let log = "2026-12-21T17:22:03.1Z DEBUG aeris_world: episode 0: heap in use 3384 KB, held 9000 KB
2026-12-21T17:22:03.9Z  INFO aeris_world: episode 0: return 1.00, comm 0.200, pass 1.000, fallbacks 0
2026-12-21T17:22:04.2Z DEBUG aeris_world: episode 1: heap in use 9967 KB, held 9999 KB
2026-12-21T17:22:05.0Z DEBUG aeris_world: episode 2: heap in use 3300 KB, held 9999 KB
2026-12-21T17:22:06.5Z DEBUG aeris_world: episode 3: heap in use 7000 KB, held 9999 KB
2026-12-21T17:22:07.5Z DEBUG aeris_world: episode 4: heap in use 4000 KB, held 9999 KB
";
        assert_eq!(heap_troughs_kb(log, 2), vec![3384, 3300, 4000]);
        assert_eq!(heap_troughs_kb(log, 1), vec![3384, 9967, 3300, 7000, 4000]);
        assert_eq!(heap_troughs_kb(log, 5), vec![3300]);
        assert_eq!(heap_troughs_kb("no heap lines\n", 2), Vec::<u64>::new());
    }

    /// A report of one world, one actor and a recorder over `windows` windows of 10k slots, sampled every
    /// 1k slots: every RSS is flat, the recorder splits its bag at 25k slots; the actor's CPU per slot is
    /// `actor_ms` per window; every window's latencies are `p99_ms`.
    fn report(windows: u64, actor_ms: &[f64], p99_ms: &[u64]) -> SoakReport {
        let w = 10_000;
        let mut actor_ticks = 0.0;
        let samples = (0..=windows * 10)
            .map(|k| {
                let slots = k * 1000;
                let window = (slots / w).min(windows - 1) as usize;
                if k > 0 {
                    actor_ticks += actor_ms[window] * 1000.0 / 10.0;
                }
                let procs = [50_000, 120_000, 40_000]
                    .map(|rss_kb| Some(ProcSample { rss_kb, cpu_ticks: actor_ticks as u64 }))
                    .to_vec();
                let host = Some(HostCpu { total: 1000 * k, steal: k });
                Sample { elapsed_s: k as f64, slots, procs, host, bag_bytes: 0 }
            })
            .collect();
        let latencies_us = (0..windows * w).map(|s| p99_ms[(s / w) as usize] * 1000).collect();
        let config = SoakConfig {
            uavs: 1,
            episodes: windows * 50,
            horizon: 200,
            split_mb: Some(1),
            window_slots: w,
            sample_s: 1.0,
            out: None,
            targets: SoakTargets::HOUR,
        };
        let mut r = SoakReport {
            config,
            names: vec!["world".into(), "actor0".into(), "recorder".into()],
            samples,
            latencies_us,
            world_slots: windows * w,
            bag_slots: windows * w,
            fallbacks: 0,
            readers_set_aside: Vec::new(),
            wall_s: 1.0,
            warm_up_slots: 0,
            rss_growth: Vec::new(),
            early_window: 0,
            late_window: 0,
            p99_early_ms: 0.0,
            p99_late_ms: 0.0,
            machine_slowdown: 1.0,
        };
        r.measure();
        r
    }

    #[test]
    fn a_recorder_that_grows_until_its_first_split_misses_the_target() {
        let mut r = report(6, &[0.2; 6], &[5; 6]);
        assert_eq!(r.warm_up_slots, 10_000);
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        // 200 B a slot until the split at 25k slots (an unpatched mcap's chunk indexes), flat after.
        for s in &mut r.samples {
            s.procs[2] = Some(ProcSample { rss_kb: 40_000 + 200 * s.slots.min(25_000) / 1000, cpu_ticks: 0 });
        }
        r.measure();
        assert!(r.failures().iter().any(|f| f.starts_with("recorder")), "{:?}", r.failures());
    }

    #[test]
    fn a_slower_machine_excuses_only_its_own_share_of_the_latency() {
        // The host ran the same inference 1.6 times slower in the last window, and p99 rose 1.6 times.
        let r = report(6, &[0.2, 0.2, 0.2, 0.2, 0.32, 0.32], &[5, 5, 5, 5, 8, 8]);
        assert!((r.machine_slowdown - 1.6).abs() < 1e-6, "{}", r.machine_slowdown);
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        // The same rise on a machine that did not slow is the fleet's own drift.
        let r = report(6, &[0.2; 6], &[5, 5, 5, 5, 8, 8]);
        assert!(r.failures().iter().any(|f| f.starts_with("p99")), "{:?}", r.failures());
        // A machine that got faster does not make the target stricter.
        let r = report(6, &[0.2, 0.2, 0.2, 0.2, 0.1, 0.1], &[5, 5, 5, 5, 6, 6]);
        assert!(r.failures().is_empty(), "{:?}", r.failures());
    }

    #[test]
    fn one_noisy_window_is_not_a_drift_but_a_later_half_that_is_slower_throughout_is() {
        // Warm-up ends at 10k slots: windows 1 to 3 are the earlier half, 5 to 7 the later.
        let r = report(8, &[0.2; 8], &[5, 5, 5, 5, 5, 5, 5, 11]);
        assert_eq!((r.early_window, r.late_window), (1, 5));
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        let r = report(8, &[0.2; 8], &[5, 5, 5, 5, 5, 8, 8, 8]);
        assert!(r.failures().iter().any(|f| f.starts_with("p99")), "{:?}", r.failures());
        // A noisy window in the earlier half does not raise the baseline a drift is judged against.
        let r = report(8, &[0.2; 8], &[5, 11, 5, 5, 5, 7, 7, 7]);
        assert_eq!((r.early_window, r.p99_early_ms), (2, 5.0));
        assert!(r.failures().iter().any(|f| f.starts_with("p99")), "{:?}", r.failures());
    }

    #[test]
    fn a_reader_set_aside_fails_a_soak_that_held_every_other_target() {
        let mut r = report(6, &[0.2; 6], &[5; 6]);
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        r.readers_set_aside.push("world: WARN reliable reader ... set aside as unresponsive".into());
        assert!(r.failures().iter().any(|f| f.starts_with("a reliable reader")), "{:?}", r.failures());
    }

    #[test]
    fn the_five_minute_targets_pass_a_tail_half_as_slow_again_and_miss_one_that_doubles() {
        let mut r = report(6, &[0.2; 6], &[5, 5, 5, 5, 8, 8]);
        r.config.targets = SoakTargets::FIVE_MINUTES;
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        let mut r = report(6, &[0.2; 6], &[5, 5, 5, 5, 11, 11]);
        r.config.targets = SoakTargets::FIVE_MINUTES;
        assert!(r.failures().iter().any(|f| f.starts_with("p99")), "{:?}", r.failures());
        assert!(r.table().contains("(at most 2)"), "{}", r.table());
    }
}
