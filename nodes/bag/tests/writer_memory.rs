//! A bag writer that closes a chunk every few messages (the recorder's SIGKILL bound) keeps its heap
//! flat however long it records, with and without compression, and its finished file still carries
//! every chunk's index in the summary. The heap is counted by a global allocator, so the test reads
//! bytes, not time.

use aeris_bag::writer::{BagWriter, WriterOptions, RECORDER_FLUSH_EVERY};
use aeris_bag::{aeris_topic_spec, Bag, ReadMode};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::Duration;

struct Counting;

static LIVE: AtomicIsize = AtomicIsize::new(0);

// The default realloc goes through alloc and dealloc, so two counters see every byte.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// A 6-UAV fleet's topics, as the recorder registers them.
const TOPICS: [&str; 15] = [
    "/world/state",
    "/world/episode",
    "/world/commit",
    "/clock",
    "/uav0/observation",
    "/uav0/action",
    "/uav1/observation",
    "/uav1/action",
    "/uav2/observation",
    "/uav2/action",
    "/uav3/observation",
    "/uav3/action",
    "/uav4/observation",
    "/uav4/action",
    "/uav5/observation",
];

#[test]
fn a_writer_closing_a_chunk_every_fifty_messages_keeps_its_heap_flat_and_indexes_every_chunk() {
    const WARM_UP: usize = 100_000;
    const MEASURED: usize = 400_000;
    for compress in [false, true] {
        let dir = std::env::temp_dir().join(format!("aeris-writer-memory-{}-{compress}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let options = WriterOptions {
            compress,
            split_bytes: None,
            flush_every: RECORDER_FLUSH_EVERY,
            flush_interval: Duration::from_secs(3600),
        };
        let mut bag = BagWriter::create(&dir, options).unwrap();
        let ids: Vec<_> = TOPICS.iter().map(|t| bag.add_topic(aeris_topic_spec(t).unwrap()).unwrap()).collect();
        let payload = vec![7u8; 120];
        let mut live_after_warm_up = 0;
        for i in 0..WARM_UP + MEASURED {
            if i == WARM_UP {
                live_after_warm_up = LIVE.load(Ordering::Relaxed);
            }
            bag.write(ids[i % ids.len()], i as u64, i as u64, &payload).unwrap();
        }
        let growth = LIVE.load(Ordering::Relaxed) - live_after_warm_up;
        println!("compress {compress}: the heap grew by {growth} bytes over {MEASURED} messages");
        bag.finish().unwrap();
        let chunks = (WARM_UP + MEASURED) / RECORDER_FLUSH_EVERY;
        // A few buffers' worth at most: anything kept per chunk (8,000 chunks here) shows as megabytes.
        assert!(
            growth < 64 * 1024,
            "compress {compress}: the heap grew by {growth} bytes over {MEASURED} messages ({} per chunk)",
            growth / (MEASURED / RECORDER_FLUSH_EVERY) as isize
        );
        let file = dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()));
        let bytes = std::fs::read(&file).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a finished file has a summary");
        assert_eq!(summary.chunk_indexes.len(), chunks, "compress {compress}: one index per chunk in the summary");
        assert_eq!(summary.stats.as_ref().map(|s| s.chunk_count as usize), Some(chunks));
        let (messages, _) = Bag::open(&dir).unwrap().read_all(ReadMode::Strict).unwrap();
        assert_eq!(messages.len(), WARM_UP + MEASURED);
        assert!(
            std::fs::read_dir(&dir).unwrap().all(|e| {
                let name = e.unwrap().file_name().to_string_lossy().into_owned();
                name.ends_with(".mcap") || name == "metadata.yaml"
            }),
            "nothing but the bag's files is left in its folder"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
