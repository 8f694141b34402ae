//! SIGINT and SIGTERM: the pending temporary outputs are removed (and their encoders killed)
//! and the process exits with 130 or 143, so that an interrupted render leaves neither a
//! truncated file under the final name nor a temporary beside it.

use talkinghead::pipeline::abandon_pending;

/// Blocks SIGINT and SIGTERM in every thread (call first in `main`, before any thread
/// starts) and waits for them in a thread of their own.
pub fn install() {
    // SAFETY: plain libc calls on a local, initialised signal set.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        set
    };
    let spawned = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || loop {
            let mut sig = 0;
            // SAFETY: `set` is initialised and `sig` is writable.
            if unsafe { libc::sigwait(&set, &mut sig) } == 0 {
                abandon_pending();
                // SAFETY: ends the process at once, without atexit handlers that could wait on
                // the render threads.
                unsafe { libc::_exit(128 + sig) };
            }
        });
    if spawned.is_err() {
        // Without the waiting thread the signals must keep their default action.
        // SAFETY: as above.
        unsafe {
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}
