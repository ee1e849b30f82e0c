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
