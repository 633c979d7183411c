//! Ctrl-C, SIGTERM and SIGHUP: `ibo optimize` ends the objective commands with ibo, and
//! `ibo experiment` says how to go on.
//!
//! Each objective command runs in a process group of its own, so that ibo can end it with
//! everything it started; a terminal's Ctrl-C reaches only ibo's own group. Without a handler,
//! ibo died and the commands' background processes lived on.

/// Registers `action(signal)` for SIGINT, SIGTERM and SIGHUP, warning on stderr (with
/// `otherwise`, what the user then has to do) for a signal that cannot be handled.
///
/// # Safety
/// `action` runs in a signal handler: it may call only async-signal-safe functions.
#[cfg(unix)]
unsafe fn on_signals(action: impl Fn(i32) + Clone + Send + Sync + 'static, otherwise: &str) {
    for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        let action = action.clone();
        // SAFETY: the caller vouches that `action` is async-signal-safe.
        let registered = unsafe { signal_hook_registry::register(signal, move || action(signal)) };
        if let Err(error) = registered {
            eprintln!("warning: cannot handle signal {signal} ({error}){otherwise}");
        }
    }
}

/// Installs (once) handlers that kill every live objective command's process group and exit
/// with status 128 + the signal, as a shell reports a death by that signal. Every line already
/// printed stays printed (stdout is line-buffered).
#[cfg(unix)]
pub fn end_objective_commands_on_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: the action only loads atomics and calls kill(2) and _exit(2), which are
        // async-signal-safe.
        unsafe {
            on_signals(
                |signal| {
                    ibo_core::external::kill_live_groups();
                    libc::_exit(128 + signal);
                },
                "; on it, end the objective command yourself",
            )
        }
    });
}

/// Installs (once) handlers that print `hint` on stderr and exit with status 128 + the signal:
/// for a long command whose work so far is durable (`ibo experiment`), so that Ctrl-C says how
/// to go on. The text is leaked, so that the handler needs nothing but write(2) and _exit(2).
#[cfg(unix)]
pub fn hint_on_signals(hint: String) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    let hint: &'static [u8] = Box::leak(hint.into_bytes().into_boxed_slice());
    ONCE.call_once(|| {
        // SAFETY: the action calls only write(2) and _exit(2), on a buffer that lives forever.
        unsafe {
            on_signals(
                move |signal| {
                    libc::write(2, hint.as_ptr().cast(), hint.len());
                    libc::_exit(128 + signal);
                },
                "",
            )
        }
    });
}

/// Other platforms: nothing to install.
#[cfg(not(unix))]
pub fn end_objective_commands_on_signals() {}

/// Other platforms: nothing to install.
#[cfg(not(unix))]
pub fn hint_on_signals(_hint: String) {}
