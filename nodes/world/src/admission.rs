//! Admission: whether this machine can hold a fleet, decided before any DDS entity exists.
//!
//! A fleet larger than the machine does not fail cleanly: with 100 actors on 2 cores, DDS discovery of
//! 101 participants kept both cores busy, the world's own endpoints took minutes to create (before its
//! start-up clock had started) and it finally died with "sending on a full channel"; with 60 actors the
//! episode flew but 290 of its 300 actions came too late. So the world refuses such a fleet up front, with
//! the limit it hits and the largest fleet that fits. The figures are measured (docs/benchmarks.md, "How
//! large a fleet one machine holds"); a machine that holds more can skip the check (`admission:=false`).

use std::fmt;

const MB: u64 = 1_000_000;

/// Resident size of one actor node (`VmRSS`, heuristic policy, libtorch linked): 130.6–134.3 MB across
/// the 50 and 60 actors of the measurement, rounded up.
pub const ACTOR_RSS_BYTES: u64 = 135 * MB;
/// Resident size of the world node apart from its model (25.9–26.4 MB with 50–60 UAVs), rounded up.
pub const WORLD_RSS_BYTES: u64 = 27 * MB;
/// Actors one core keeps within the default 1 s action deadline: 50 on 2 cores flew their episode with 0
/// fallbacks, 60 had 290 of 300 actions fall back. Scaled linearly with the cores (an assumption: only the
/// 2-core machine was measured).
pub const UAVS_PER_CORE: usize = 25;

/// What admission knows about the machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Machine {
    pub cores: usize,
    /// `MemAvailable` of /proc/meminfo.
    pub available_bytes: u64,
}

impl Machine {
    /// This machine: its usable cores and the memory the kernel says can be taken without swapping.
    pub fn this() -> Result<Machine, String> {
        let cores = std::thread::available_parallelism().map_err(|e| format!("counting the cores: {e}"))?.get();
        let meminfo = std::fs::read_to_string("/proc/meminfo").map_err(|e| format!("reading /proc/meminfo: {e}"))?;
        let available_kb = meminfo
            .lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .ok_or("/proc/meminfo has no MemAvailable line")?;
        Ok(Machine { cores, available_bytes: available_kb.saturating_mul(1000) })
    }
}

/// The fleet a world is asked to fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fleet {
    pub uavs: usize,
    /// The actors run on this machine too (`fleet.sh`, one computer); otherwise only the world counts.
    pub actors_here: bool,
    /// The world model's own allocation ([`isac::WorldConfig::estimated_bytes`]).
    pub model_bytes: u64,
}

/// Why a fleet was refused, and the largest that fits.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    Cores { uavs: usize, cores: usize, largest: usize },
    Memory { uavs: usize, need_bytes: u64, available_bytes: u64, largest: usize },
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let gb = |b: u64| b as f64 / 1e9;
        match *self {
            Refusal::Cores { uavs, cores, largest } => write!(
                f,
                "a fleet of {uavs} UAVs does not fit this machine: its {cores} cores keep at most {largest} \
                 actors within the action deadline ({UAVS_PER_CORE} per core, measured); the largest fleet \
                 that fits is {largest} UAVs (admission:=false tries anyway)"
            ),
            Refusal::Memory { uavs, need_bytes, available_bytes, largest } => write!(
                f,
                "a fleet of {uavs} UAVs does not fit this machine: it needs about {:.1} GB ({} MB per actor, \
                 measured, and the world) but {:.1} GB is available; the largest fleet that fits is {largest} \
                 UAVs (admission:=false tries anyway)",
                gb(need_bytes),
                ACTOR_RSS_BYTES / MB,
                gb(available_bytes)
            ),
        }
    }
}

/// Admits `fleet` on `machine`, or says which limit it passes. Memory is checked first: a fleet that
/// cannot be held at all is refused for that, whatever the cores.
pub fn admit(fleet: &Fleet, machine: &Machine) -> Result<(), Refusal> {
    let world = WORLD_RSS_BYTES.saturating_add(fleet.model_bytes);
    let per_uav = if fleet.actors_here { ACTOR_RSS_BYTES } else { 0 };
    let need_bytes = world.saturating_add(per_uav.saturating_mul(fleet.uavs as u64));
    if need_bytes > machine.available_bytes {
        let largest = match per_uav {
            0 => 0,
            _ => (machine.available_bytes.saturating_sub(world) / per_uav) as usize,
        };
        return Err(Refusal::Memory {
            uavs: fleet.uavs,
            need_bytes,
            available_bytes: machine.available_bytes,
            largest,
        });
    }
    let largest = UAVS_PER_CORE.saturating_mul(machine.cores);
    if fleet.actors_here && fleet.uavs > largest {
        return Err(Refusal::Cores { uavs: fleet.uavs, cores: machine.cores, largest });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_CORES: Machine = Machine { cores: 2, available_bytes: 24_000 * MB };

    fn fleet(uavs: usize, actors_here: bool) -> Fleet {
        Fleet { uavs, actors_here, model_bytes: MB }
    }

    #[test]
    fn a_fleet_of_fifty_fits_two_cores_and_a_hundred_is_refused_for_the_cores() {
        assert_eq!(admit(&fleet(50, true), &TWO_CORES), Ok(()));
        let refusal = admit(&fleet(100, true), &TWO_CORES).unwrap_err();
        assert_eq!(refusal, Refusal::Cores { uavs: 100, cores: 2, largest: 50 });
        let line = refusal.to_string();
        assert!(line.contains("2 cores") && line.contains("the largest fleet that fits is 50 UAVs"), "{line}");
        assert!(!line.contains('\n'));
    }

    #[test]
    fn memory_is_named_when_the_actors_do_not_fit_in_it() {
        let small = Machine { cores: 64, available_bytes: 2_000 * MB };
        // (2,000 − 27 − 1) MB / 135 MB = 14 actors.
        match admit(&fleet(20, true), &small).unwrap_err() {
            Refusal::Memory { largest, need_bytes, .. } => {
                assert_eq!(largest, 14);
                assert_eq!(need_bytes, 28 * MB + 20 * ACTOR_RSS_BYTES);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(admit(&fleet(14, true), &small), Ok(()));
    }

    #[test]
    fn a_world_whose_actors_fly_elsewhere_counts_only_itself() {
        assert_eq!(admit(&fleet(100, false), &TWO_CORES), Ok(()));
        let huge_model = Fleet { uavs: 100, actors_here: false, model_bytes: 30_000 * MB };
        assert!(matches!(admit(&huge_model, &TWO_CORES), Err(Refusal::Memory { largest: 0, .. })));
    }

    #[test]
    fn this_machine_reads_its_cores_and_memory() {
        let machine = Machine::this().unwrap();
        assert!(machine.cores >= 1 && machine.available_bytes > 0, "{machine:?}");
    }
}
