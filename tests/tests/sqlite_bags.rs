//! Bags of rosbag2's sqlite3 storage (Humble's default), as PyPI rosbags converts a recorded MCAP bag:
//! plain, compressed per message, and the lone `.db3` file. Each gives the MCAP original's dataset, and so
//! do `trainer inspect`, `export` and `train` (byte-identical checkpoints), and the player replays the
//! sqlite3 bag's messages into a recorder byte for byte.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_bag::Storage;
use aeris_sitl::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Two in-process heuristic episodes of 20 slots (M = 3) as an MCAP bag.
fn recorded(dir: &Path) -> PathBuf {
    heuristic_bag(dir, "mcap", 2, 20, 13)
}

/// `rosbags-convert` of `src` into `dst` with sqlite3 storage and the extra `args`.
fn convert(src: &Path, dst: &Path, args: &[&str]) {
    let tool = workspace_root().join(".venv/bin/rosbags-convert");
    let out = Command::new(tool)
        .args(["--src", src.to_str().unwrap(), "--dst", dst.to_str().unwrap(), "--dst-storage", "sqlite3"])
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "rosbags-convert: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_sqlite3_bag_gives_the_dataset_of_its_mcap_original_wherever_bags_are_read() {
    let dir = TempDir::new("sqlite").unwrap();
    let mcap = recorded(dir.path());
    let (plain, compressed) = (dir.path().join("sqlite"), dir.path().join("sqlite_zstd"));
    convert(&mcap, &plain, &[]);
    convert(&mcap, &compressed, &["--compress", "zstd", "--compress-mode", "message"]);
    let lone = plain.join("sqlite.db3");
    let original = load_dataset(&Bag::open(&mcap).unwrap(), ReadMode::Strict, false).unwrap();
    assert_eq!(original.episodes.len(), 2);
    assert!(original.episodes.iter().all(|e| e.final_state.is_some()));
    for bag in [&plain, &compressed, &lone] {
        let opened = Bag::open(bag).unwrap();
        assert_eq!(opened.storage, Storage::Sqlite3, "{}", bag.display());
        assert!(
            messages_by_topic(bag) == messages_by_topic(&mcap),
            "{}: the same payloads in the same order",
            bag.display()
        );
        let ds = load_dataset(&opened, ReadMode::Strict, false).unwrap();
        assert_eq!(ds.episodes, original.episodes, "{}", bag.display());
        let said = run_to_end("trainer", &["inspect", bag.to_str().unwrap()], Duration::from_secs(60)).unwrap();
        assert!(said.contains(&format!("dataset digest: {}", original.digest())), "{said}");
    }
    let h5 = dir.path().join("log.h5");
    let export = ["export", "--bag", compressed.to_str().unwrap(), "--out", h5.to_str().unwrap()];
    let said = run_to_end("trainer", &export, Duration::from_secs(60)).unwrap();
    assert!(said.contains(&original.digest()), "{said}");

    // Training on either storage writes the same checkpoint, bit for bit.
    let cfg = dir.path().join("algo.yaml");
    std::fs::write(&cfg, "gradient_steps: 20\nvalidate_every: 10\ncheckpoint_every: 10\n").unwrap();
    let checkpoint = |bag: &Path, run: &str| {
        let out = dir.path().join(run);
        let args = ["train", "--algo", "bc", "--bag", bag.to_str().unwrap(), "--algo-config", cfg.to_str().unwrap()];
        let rest = ["--out", out.to_str().unwrap(), "--threads", "1", "--no-ros"];
        run_to_end("trainer", &[&args[..], &rest].concat(), Duration::from_secs(180)).unwrap();
        std::fs::read(out.join("best.safetensors")).unwrap()
    };
    assert!(checkpoint(&plain, "from_sqlite") == checkpoint(&mcap, "from_mcap"), "the same checkpoint");
}

#[test]
fn the_player_replays_a_sqlite3_bag_as_recorded() {
    let _lock = fleet_lock();
    let dir = TempDir::new("sqlite_play").unwrap();
    let mcap = recorded(dir.path());
    let sqlite = dir.path().join("sqlite");
    convert(&mcap, &sqlite, &[]);
    let replayed = play_into_recorder(&sqlite, dir.path());
    let (original, got) = (messages_by_topic(&mcap), messages_by_topic(&replayed));
    for (topic, messages) in &original {
        assert!(
            got.get(topic) == Some(messages),
            "{topic}: {} of {} messages, or other bytes",
            got.get(topic).map_or(0, Vec::len),
            messages.len()
        );
    }
}

#[test]
fn a_damaged_sqlite3_bag_is_an_error_naming_it_and_salvage_keeps_what_reads() {
    let dir = TempDir::new("sqlite_damaged").unwrap();
    let mcap = recorded(dir.path());
    let sqlite = dir.path().join("sqlite");
    convert(&mcap, &sqlite, &[]);
    let whole = std::fs::read(sqlite.join("sqlite.db3")).unwrap();
    let total: usize = messages_by_topic(&mcap).values().map(Vec::len).sum();
    for (label, bytes) in [
        ("cut", whole[..whole.len() / 2].to_vec()),
        ("zeroed", whole.iter().enumerate().map(|(i, &b)| if i > 8192 && i < 40_000 { 0 } else { b }).collect()),
        ("garbage", b"not a database at all, but long enough to look like one".repeat(100)),
    ] {
        let file = dir.path().join(format!("{label}.db3"));
        std::fs::write(&file, &bytes).unwrap();
        let bag = Bag::open(&file).unwrap();
        let strict = bag.read_all(ReadMode::Strict).map(|(m, _)| m.len());
        match &strict {
            Err(e) => assert!(e.to_string().contains(&format!("{label}.db3")), "{label}: {e}"),
            // A cut that SQLite reads whole is no damage; then it is all there.
            Ok(n) => assert_eq!(*n, total, "{label}: a clean read holds every message"),
        }
        let (messages, report) = bag.read_all(ReadMode::Salvage).unwrap();
        assert!(messages.len() <= total, "{label}");
        assert_eq!(report.is_complete(), strict.is_ok(), "{label}: {}", report.describe());
    }
}
