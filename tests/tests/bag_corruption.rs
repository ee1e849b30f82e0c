//! Corrupt input never panics or aborts: truncations, byte flips and zeroed blocks over 1,000+ seeded
//! mutations of a real bag, each read in strict and salvage mode.

use aeris_bag::*;
use aeris_sitl::record_in_process;
use isac::{HeuristicPolicy, Policy, World, WorldConfig};
use rand::{Rng, SeedableRng};

fn sample(compress: bool) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("aeris-fuzz-src-{compress}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = WorldConfig { horizon: 30, ..Default::default() };
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..3).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
    let mut w = BagWriter::create(&dir, WriterOptions { compress, flush_every: 100, ..Default::default() }).unwrap();
    record_in_process(&mut w, &mut world, &mut policies, 1, 0..1).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()))).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
    bytes
}

fn mutate(rng: &mut rand_chacha::ChaCha8Rng, original: &[u8]) -> Vec<u8> {
    let mut b = original.to_vec();
    match rng.random_range(0..4) {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        2 => {
            let start = rng.random_range(0..b.len());
            let end = (start + rng.random_range(1..512)).min(b.len());
            b[start..end].fill(0);
        }
        _ => {
            // Forge a huge length somewhere: what crashes naive readers.
            let i = rng.random_range(0..b.len().saturating_sub(8));
            b[i..i + 8].copy_from_slice(&u64::MAX.to_le_bytes()[..8]);
        }
    }
    b
}

#[test]
fn a_thousand_mutated_bags_never_panic() {
    let dir = std::env::temp_dir().join(format!("aeris-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let (mut errors, mut salvaged, mut intact) = (0, 0, 0);
    for compress in [false, true] {
        let original = sample(compress);
        let full = {
            let p = dir.join("orig.mcap");
            std::fs::write(&p, &original).unwrap();
            Bag::open(&p).unwrap().read_all(ReadMode::Strict).unwrap().1.messages()
        };
        for i in 0..600 {
            let path = dir.join(format!("m{compress}{i}.mcap"));
            std::fs::write(&path, mutate(&mut rng, &original)).unwrap();
            let bag = Bag::open(&path).unwrap();
            match bag.read_all(ReadMode::Strict) {
                Ok(_) => intact += 1,
                Err(e) => {
                    assert!(!e.to_string().is_empty());
                    errors += 1;
                }
            }
            let (msgs, report) = bag.read_all(ReadMode::Salvage).unwrap();
            assert_eq!(msgs.len(), report.messages());
            assert!(report.messages() <= full + 1);
            if !report.is_complete() {
                salvaged += 1;
                assert!(report.describe().contains("stopped at byte"));
            }
            let _ = load_dataset(&bag, ReadMode::Salvage, true);
            std::fs::remove_file(path).unwrap();
        }
    }
    println!("1200 mutated bags: {intact} read clean, {errors} strict errors, {salvaged} salvaged with a report");
    assert!(errors > 300, "mutations were mostly detected");
    std::fs::remove_dir_all(dir).unwrap();
}
