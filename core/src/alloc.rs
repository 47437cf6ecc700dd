//! The C allocator's settings for frame-sized buffers.
//!
//! glibc serves an allocation above its mmap threshold (128 KiB, raised at run time only up to
//! the size of the largest such block freed so far) with a fresh `mmap`, and returns it to the
//! kernel on free; every frame the renderer draws then pays a page fault per 4 KiB page it
//! touches. A 1280 × 768 raw frame is an 8.8 MB framebuffer (colour, 1/z and ids): drawing one
//! took 12.6 ms with the default settings and 6.3 ms with blocks up to 64 MiB kept in the heap
//! (`clf bench --suite render`, AMD EPYC, 2026-12-18; docs/speed.md). The binaries call
//! [`keep_frame_buffers`] first thing.
//!
//! The price: freed blocks below the threshold stay mapped, so a process keeps the peak of
//! what it allocated in them (frames, libtorch's CPU tensors) until 256 MiB lie free at the
//! top of a heap. For clf's jobs that peak is what they need anyway.

/// Blocks below this come from the heap and stay mapped when freed (bytes).
pub const MMAP_THRESHOLD: usize = 64 << 20;

/// Tells glibc to serve blocks below [`MMAP_THRESHOLD`] from the heap and to trim the heap
/// only when 4 × that is free at its top. A no-op where the C library is not glibc.
pub fn keep_frame_buffers() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before any thread is spawned.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int);
        libc::mallopt(libc::M_TRIM_THRESHOLD, (4 * MMAP_THRESHOLD) as libc::c_int);
    }
}
