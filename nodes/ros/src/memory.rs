//! Giving freed heap back to the OS in nodes that run for hours.
//!
//! glibc's allocator keeps freed pages inside its arenas (one per thread that allocated, such as the DDS
//! receive threads) and returns them only from the top of the main heap; a node whose heap in use is flat
//! (heaptrack over a 400-episode fleet: the world's live heap stays within 8–16 MB) still holds pages it
//! no longer uses as samples of varying size come and go. `malloc_trim(0)` releases the free pages of every
//! arena: over a 120k-slot 6-UAV soak the world held 33–38 MB with it against 45–47 MB without. The world
//! calls it between episodes, never inside a control slot; the recorder and `aeris-topic echo` once a
//! second.

/// Returns the allocator's free pages to the OS (glibc's `malloc_trim`); a no-op elsewhere.
pub fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim takes the allocator's own locks and touches only memory the allocator owns.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// What the allocator hands out and what it holds from the OS, in bytes, summed over its arenas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeapUsage {
    /// Bytes in chunks the program holds (allocated and not freed).
    pub in_use: usize,
    /// Bytes the allocator took from the OS, free chunks included: what can outgrow `in_use`.
    pub held: usize,
}

/// The allocator's own account (glibc's `mallinfo2`), which tells a leak (`in_use` rising) from pages the
/// allocator keeps (`held` rising alone); `None` on other allocators.
pub fn heap_usage() -> Option<HeapUsage> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallinfo2 takes the allocator's locks and only reads its bookkeeping.
        let info = unsafe { libc::mallinfo2() };
        Some(HeapUsage { in_use: info.uordblks + info.hblkhd, held: info.arena + info.hblkhd })
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    None
}

/// Calls [`release_free_memory`] at most once per `every`, from a loop that ticks it.
pub struct ReleaseEvery {
    every: std::time::Duration,
    last: std::time::Instant,
}

impl ReleaseEvery {
    pub fn new(every: std::time::Duration) -> Self {
        ReleaseEvery { every, last: std::time::Instant::now() }
    }

    pub fn tick(&mut self) {
        if self.last.elapsed() >= self.every {
            release_free_memory();
            self.last = std::time::Instant::now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn the_heap_in_use_counts_an_allocation_until_it_is_freed() {
        // 64 MiB against a 16 MiB allowance for what the other tests' threads allocate meanwhile.
        const BLOCK: usize = 64 << 20;
        const SLACK: usize = 16 << 20;
        let before = heap_usage().expect("glibc");
        let block = vec![1u8; BLOCK];
        let during = heap_usage().expect("glibc");
        assert!(during.in_use + SLACK >= before.in_use + BLOCK, "{before:?} -> {during:?}");
        assert!(during.held >= during.in_use);
        drop(std::hint::black_box(block));
        let after = heap_usage().expect("glibc");
        assert!(after.in_use + BLOCK <= during.in_use + SLACK, "{during:?} -> {after:?}");
    }
}
