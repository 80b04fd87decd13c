//! A child process (a simulated copter, a pymavlink autopilot, an rtl_tcp server, foxhunt itself)
//! whose stdout lines arrive on a channel, killed when dropped: what the CLI tests that talk to a peer
//! share (`#[path = "support/peer.rs"] mod peer;`). Each test file uses a part of it.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::Duration;

/// Ends a hang only: every wait returns as soon as its line comes, and nothing is timed by it.
const HANG: Duration = Duration::from_secs(60);

pub struct Peer {
    pub child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Peer {
    /// Starts `command` with its stdout read line by line and its stderr to `stderr` (inherited to see
    /// it in a failing test's output, piped for `finish`, or null).
    pub fn spawn(mut command: Command, stderr: Stdio) -> Peer {
        let mut child = command.stdout(Stdio::piped()).stderr(stderr).spawn().expect("starts");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    return;
                }
            }
        });
        Peer { child, lines, seen: Vec::new() }
    }

    /// The first line containing `needle`; panics with everything seen if it never comes.
    pub fn wait_for(&mut self, needle: &str) -> String {
        loop {
            let Ok(line) = self.lines.recv_timeout(HANG) else {
                panic!("never printed {needle:?}:\n{}", self.seen.join("\n"));
            };
            self.seen.push(line.clone());
            if line.contains(needle) {
                return line;
            }
        }
    }

    /// The next line within `timeout`, kept with the others; `None` if none came.
    pub fn next_line(&mut self, timeout: Duration) -> Option<String> {
        let line = self.lines.recv_timeout(timeout).ok()?;
        self.seen.push(line.clone());
        Some(line)
    }

    /// Everything printed so far.
    pub fn drain(&mut self) -> Vec<String> {
        self.seen.extend(self.lines.try_iter());
        self.seen.clone()
    }

    /// Waits for the process to exit; its status, everything it printed, and its stderr (when piped).
    pub fn finish(mut self) -> (ExitStatus, String, String) {
        let status = self.child.wait().expect("waits");
        // The reader thread ends with the process: take what it still had.
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.seen.push(line);
        }
        let mut stderr = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            std::io::Read::read_to_string(&mut e, &mut stderr).expect("stderr");
        }
        (status, self.seen.join("\n"), stderr)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
