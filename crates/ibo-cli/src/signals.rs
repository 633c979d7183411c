//! Ctrl-C, SIGTERM and SIGHUP end the objective commands with ibo.
//!
//! Each objective command runs in a process group of its own, so that ibo can end it with
//! everything it started; a terminal's Ctrl-C reaches only ibo's own group. Without a handler,
//! ibo died and the commands' background processes lived on.

/// Installs (once) handlers that kill every live objective command's process group and exit
/// with status 128 + the signal, as a shell reports a death by that signal. Every line already
/// printed stays printed (stdout is line-buffered).
#[cfg(unix)]
pub fn end_objective_commands_on_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: the action only loads atomics and calls kill(2) and _exit(2), which are
            // async-signal-safe.
            let registered = unsafe {
                signal_hook_registry::register(signal, move || {
                    ibo_core::external::kill_live_groups();
                    libc::_exit(128 + signal);
                })
            };
            if let Err(error) = registered {
                eprintln!("warning: cannot handle signal {signal} ({error}); on it, end the objective command yourself");
            }
        }
    });
}

/// Other platforms: nothing to install.
#[cfg(not(unix))]
pub fn end_objective_commands_on_signals() {}

/// Installs (once) handlers that print `hint` on stderr and exit with status 128 + the signal:
/// for a long command whose work so far is durable (`ibo experiment`), so that Ctrl-C says how
/// to go on. The text is leaked, so the handler only calls write(2) and _exit(2), which are
/// async-signal-safe.
#[cfg(unix)]
pub fn hint_on_signals(hint: String) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    let hint: &'static [u8] = Box::leak(hint.into_bytes().into_boxed_slice());
    ONCE.call_once(|| {
        for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: the action calls only write(2) and _exit(2) on a buffer that lives
            // forever.
            let registered = unsafe {
                signal_hook_registry::register(signal, move || {
                    libc::write(2, hint.as_ptr().cast(), hint.len());
                    libc::_exit(128 + signal);
                })
            };
            if let Err(error) = registered {
                eprintln!("warning: cannot handle signal {signal} ({error})");
            }
        }
    });
}

/// Other platforms: nothing to install.
#[cfg(not(unix))]
pub fn hint_on_signals(_hint: String) {}
