//! `stpr`: plan robot paths that obey plain-language "don't do that" constraints.
//!
//! A thin binary over the `stpr` library: `cli` parses the flags into the library's
//! configuration types, runs the command and prints. The exit codes are listed in
//! `stpr --help` (and `stpr::outcome::EXIT_CODES`).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // Die quietly when the reader of our output goes away (`stpr plan ... | head`), as
    // Unix tools do, instead of panicking on a broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    cli::main()
}
