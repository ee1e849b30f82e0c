//! A soak run: a real fleet over DDS for a long time, with every process sampled from /proc, and the
//! targets an operator who leaves a fleet flying overnight checks. The world, M actors, a recorder that
//! splits its bag and an `aeris-topic echo` subscriber run as separate processes; every `sample_s` seconds
//! each one's RSS and CPU time, the slots done (from the world's metrics lines) and the bag's size are
//! sampled; at the end the world's per-slot latencies and the bag's slot count are read. Windows are
//! counted in slots, so the figures are ratios within one run, whatever else the machine is doing.

use crate::{spawn_actors, spawn_node, spawn_recorder, spawn_world, ChildGuard, TempDir, ACTOR_RECORDED};
use aeris_bag::{Bag, ReadMode};
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct SoakConfig {
    pub uavs: usize,
    pub episodes: u64,
    pub horizon: usize,
    /// The recorder starts a new storage file every this many MB.
    pub split_mb: u64,
    /// Slots per window of the table.
    pub window_slots: u64,
    pub sample_s: f64,
    /// Where the bag, the logs, the samples and the plot go (a scratch folder if `None`).
    pub out: Option<PathBuf>,
}

/// The targets, checked at the end.
pub const MAX_RSS_GROWTH_PER_100K_SLOTS: f64 = 0.02;
pub const MAX_P99_RATIO: f64 = 1.25;

/// One sample of one process.
#[derive(Debug, Clone, Copy)]
struct ProcSample {
    rss_kb: u64,
    cpu_ticks: u64,
}

#[derive(Debug, Clone)]
struct Sample {
    elapsed_s: f64,
    slots: u64,
    procs: Vec<Option<ProcSample>>,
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
    pub wall_s: f64,
    /// Per process: RSS growth per 100k slots after the warm-up window, relative to its RSS then.
    pub rss_growth: Vec<(String, f64)>,
    pub p99_first_ms: f64,
    pub p99_last_ms: f64,
}

fn proc_sample(pid: u32) -> Option<ProcSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss_kb = status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.split_whitespace().next()?.parse().ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesized command: state is field 3, utime 14 and stime 15.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let cpu_ticks = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ProcSample { rss_kb, cpu_ticks })
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map_or(0, |entries| entries.flatten().filter_map(|e| e.metadata().ok()).map(|m| m.len()).sum())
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
    let split = config.split_mb.to_string();
    let recorder_args = ["--uavs", &m, "--compress", "--split-mb", &split];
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
    let status = loop {
        let lines = std::fs::read_to_string(&metrics).map_or(0, |t| t.lines().count() as u64);
        samples.push(Sample {
            elapsed_s: started.elapsed().as_secs_f64(),
            slots: lines * config.horizon as u64,
            procs: pids.iter().map(|&p| proc_sample(p)).collect(),
            bag_bytes: dir_bytes(&bag),
        });
        if let Some(status) = world.try_wait()? {
            break status;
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
    let mut bag_slots = 0u64;
    Bag::open(&bag)?.for_each(ReadMode::Strict, |msg| bag_slots += u64::from(msg.topic == "/world/state"))?;
    let world_slots = latencies_us.len() as u64;
    let mut report = SoakReport {
        config,
        names,
        samples,
        latencies_us,
        world_slots,
        bag_slots,
        fallbacks,
        wall_s,
        rss_growth: Vec::new(),
        p99_first_ms: 0.0,
        p99_last_ms: 0.0,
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

    /// The growth and latency figures the targets are checked on: window 0 is the warm-up.
    fn measure(&mut self) {
        let warm = self.config.window_slots;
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
        self.p99_first_ms = percentile_of(self.latencies_of(1.min(last)), 0.99);
        self.p99_last_ms = percentile_of(self.latencies_of(last), 0.99);
    }

    /// The targets that were missed, each in words; empty when all held.
    pub fn failures(&self) -> Vec<String> {
        let mut failed = Vec::new();
        if self.windows() < 3 {
            failed.push(format!(
                "only {} windows of {} slots: too short to judge",
                self.windows(),
                self.config.window_slots
            ));
        }
        for (name, growth) in &self.rss_growth {
            // NaN (too few samples) fails as well.
            let held = growth.abs() <= MAX_RSS_GROWTH_PER_100K_SLOTS;
            if !held {
                failed.push(format!("{name}: RSS grows {:+.2}% per 100k slots (at most 2%)", growth * 100.0));
            }
        }
        let p99_held = self.p99_last_ms <= MAX_P99_RATIO * self.p99_first_ms;
        if !p99_held {
            failed.push(format!(
                "p99 slot latency {:.3} ms in the last window against {:.3} ms in the first after warm-up",
                self.p99_last_ms, self.p99_first_ms
            ));
        }
        if self.fallbacks != 0 {
            failed.push(format!("{} slots fell back without any fault", self.fallbacks));
        }
        if self.bag_slots != self.world_slots {
            failed.push(format!("the bag holds {} slots, the world stepped {}", self.bag_slots, self.world_slots));
        }
        failed
    }

    /// RSS (MB) of process `i` at the last sample of each window; CPU % over the window.
    fn window_procs(&self, window: u64, i: usize) -> (Option<f64>, Option<f64>) {
        let w = self.config.window_slots;
        let inside: Vec<&Sample> = self.samples.iter().filter(|s| s.slots / w == window).collect();
        let before = self.samples.iter().rev().find(|s| s.slots / w < window).or(self.samples.first());
        let (Some(first), Some(last)) = (before, inside.last()) else { return (None, None) };
        let rss = last.procs[i].map(|p| p.rss_kb as f64 / 1024.0);
        let cpu = match (first.procs[i], last.procs[i]) {
            (Some(a), Some(b)) if last.elapsed_s > first.elapsed_s => {
                Some((b.cpu_ticks - a.cpu_ticks) as f64 / 100.0 / (last.elapsed_s - first.elapsed_s) * 100.0)
            }
            _ => None,
        };
        (rss, cpu)
    }

    /// The table: per window of slots, latency, bag size and each process's RSS and CPU; then the
    /// targets.
    pub fn table(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(s, "Soak: M = {}, {} episodes of {} slots, recorder --compress --split-mb {}, aeris-topic echo /world/state; {:.0} s wall\n", c.uavs, c.episodes, c.horizon, c.split_mb, self.wall_s);
        let mut head = "| window (slots) | p50 ms | p99 ms | bag MB |".to_string();
        for n in &self.names {
            let _ = write!(head, " {n} MB / CPU % |");
        }
        let _ = writeln!(s, "{head}\n|{}", "---|".repeat(4 + self.names.len()));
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
        let _ = writeln!(s, "\nWindow 0 is the warm-up. Targets:");
        for (name, g) in &self.rss_growth {
            let _ = writeln!(s, "- {name}: RSS growth after warm-up {:+.3}% per 100k slots (at most 2%)", g * 100.0);
        }
        let _ = writeln!(
            s,
            "- p99 slot latency: last window {:.3} ms, first after warm-up {:.3} ms, ratio {:.3} (at most 1.25)",
            self.p99_last_ms,
            self.p99_first_ms,
            self.p99_last_ms / self.p99_first_ms
        );
        let _ = writeln!(s, "- fallbacks: {} (none allowed)", self.fallbacks);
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
