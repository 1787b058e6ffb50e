//! `bench`: the mecbench command line. Everything is in [`mecbench::cli`]: it parses flags, calls
//! the library, and maps every error to a message and an exit code (see [`mecbench::exit`]).

fn main() {
    restore_sigpipe();
    std::process::exit(mecbench::cli::main());
}

/// Gives SIGPIPE back its default action, so that `bench validate suite.yaml | head` ends quietly
/// when the reader closes the pipe (as `cat` or `grep` do) instead of panicking in `println!`.
/// Rust's runtime ignores SIGPIPE before `main`, which turns a closed pipe into an error on
/// every later write to stdout.
#[cfg(unix)]
fn restore_sigpipe() {
    // SAFETY: called first thing in `main`, before any other thread exists; `signal` with
    // SIG_DFL installs no handler code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_sigpipe() {}
