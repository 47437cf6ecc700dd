//! SIGINT / SIGTERM for the commands that move an arm or run long: the first signal asks the
//! running loop to stop at its next step (it stops the arm, writes what it has and exits
//! non-zero); a second one exits at once (130), for a loop that does not answer.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Installs the handler (once per process; later calls do nothing).
pub fn install() -> crate::Result<()> {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    let mut result = Ok(());
    INSTALLED.call_once(|| {
        result = ctrlc::set_handler(|| {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                eprintln!("\nclf: second interrupt: exiting now");
                std::process::exit(130);
            }
            eprintln!("\nclf: interrupted: stopping at the next step (again to exit at once)");
        })
        .map_err(|e| {
            crate::Error::Robot(format!("cannot install the SIGINT/SIGTERM handler: {e}"))
        });
    });
    result
}

/// Whether SIGINT or SIGTERM arrived (or [`request`] was called).
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// Asks the running loop to stop, as a signal would (tests, embedding applications).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Forgets a request (before the next run in the same process).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}
