//! The memory estimate that guards every entry point against oversized configs, against what a world really
//! allocates (counted by this test binary's global allocator), and the refusals it drives.

use isac::{BatchedWorld, World, WorldConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// One measurement at a time: the counters are process-wide.
static MEASURE: Mutex<()> = Mutex::new(());

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(live, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::SeqCst);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Peak bytes above the starting level while a world of `cfg` is built and stepped through a few slots.
fn measured_peak(cfg: &WorldConfig) -> usize {
    let _one = MEASURE.lock().unwrap_or_else(|e| e.into_inner());
    let base = LIVE.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let mut world = World::new(cfg.clone()).unwrap();
    let actions = vec![[0.2f32, -0.1, 0.3, 0.0, 0.1, 0.5]; cfg.num_uavs];
    for _ in 0..3 {
        world.step(&actions).unwrap();
        let _ = world.global_state();
    }
    drop(world);
    PEAK.load(Ordering::SeqCst) - base
}

#[test]
fn the_estimate_follows_what_a_world_allocates() {
    let sizes = [
        WorldConfig { num_uavs: 3, ..Default::default() },
        WorldConfig { num_uavs: 20, num_users: Some(2000), num_targets: Some(200), ..Default::default() },
        WorldConfig { num_uavs: 40, num_users: Some(4000), antennas: 32, ..Default::default() },
    ];
    for cfg in sizes {
        let (estimate, _) = cfg.estimated_bytes();
        let peak = measured_peak(&cfg);
        let ratio = estimate as f64 / peak as f64;
        let (m, k, l, n) = (cfg.num_uavs, cfg.num_users(), cfg.num_targets(), cfg.antennas);
        println!("M {m} K {k} L {l} N {n}: estimate {estimate} B, measured peak {peak} B, ratio {ratio:.2}");
        // Large worlds are what the limit is for: there the estimate must be close and not below the truth
        // by more than a little; a tiny world is dominated by fixed costs the estimate leaves out.
        if peak > 10 << 20 {
            assert!((0.8..2.0).contains(&ratio), "estimate {estimate} vs peak {peak}");
        }
    }
}

#[test]
fn oversized_configs_are_refused_naming_the_size_and_allocate_nothing() {
    let cases = [
        ("num_uavs: 100000\n", "`num_uavs`"),
        ("num_users: 300000000\n", "`num_users`"),
        ("num_uavs: 3\nnum_targets: 300000000\n", "`num_targets`"),
        ("antennas: 100000000\n", "`antennas`"),
    ];
    for (yaml, key) in cases {
        let err = WorldConfig::from_yaml_str(yaml).err().unwrap_or_else(|| panic!("{yaml} accepted")).to_string();
        assert!(err.contains(key) && err.contains("memory_limit_mb = 4096"), "{yaml}: {err}");
    }
    // World::new refuses too (a config built in code skips the YAML reader), before allocating.
    {
        let cfg = WorldConfig { num_uavs: 100_000, ..Default::default() };
        let _one = MEASURE.lock().unwrap_or_else(|e| e.into_inner());
        let base = LIVE.load(Ordering::SeqCst);
        PEAK.store(base, Ordering::SeqCst);
        assert!(World::new(cfg).is_err());
        assert!(PEAK.load(Ordering::SeqCst) - base < 1 << 20, "the refusal allocated");
    }
    // Raising the limit admits what it covers.
    let big = WorldConfig { num_uavs: 300, memory_limit_mb: 4096.0, ..Default::default() };
    assert!(big.validate().is_ok(), "M = 300 fits 4 GiB");
    let tight = WorldConfig { memory_limit_mb: 0.001, ..big.clone() };
    assert!(tight.validate().unwrap_err().to_string().contains("`num_uavs`"));
    assert!(WorldConfig::from_yaml_str("memory_limit_mb: -1\n").unwrap_err().to_string().contains("memory_limit_mb"));
}

#[test]
fn a_batch_of_worlds_is_bounded_as_a_whole() {
    // Its worlds would show in another test's measurement.
    let _one = MEASURE.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = WorldConfig { num_uavs: 20, num_users: Some(2000), memory_limit_mb: 64.0, ..Default::default() };
    let (one, _) = cfg.estimated_bytes();
    assert!(one < 64 << 20);
    let fits = (64u128 << 20) / one;
    assert!(BatchedWorld::new(cfg.clone(), fits as usize).is_ok());
    let err = BatchedWorld::new(cfg, fits as usize + 1).err().expect("over the limit").to_string();
    assert!(err.contains("memory_limit_mb") && err.contains("worlds"), "{err}");
}
