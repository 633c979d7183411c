//! An objective function run as an external command that speaks JSON lines.
//!
//! [`ExternalObjective::spawn`] (`ibo optimize --objective-cmd CMD`) starts `sh -c CMD` once, with piped stdin and stdout. For
//! each evaluation `ibo` writes one request line, a JSON object such as
//! `{"x": [0.5, 1.25], "iteration": 3}` (`x` in user units, length = number of parameters; more
//! fields may appear, so read it as an object and ignore what you do not know), and reads one
//! answer line back: `{"y": <finite number>}` or `{"error": "message"}`. Logs belong on stderr,
//! which `ibo` passes through to its own stderr and whose last lines it quotes in error messages.
//! Closing the command's stdin asks it to exit; it gets about 2 s before it is killed.
//!
//! A minimal objective in Python:
//!
//! ```python
//! import json, sys
//! for line in sys.stdin:
//!     x = json.loads(line)["x"]
//!     print(json.dumps({"y": sum(v * v for v in x)}), flush=True)
//! ```
//!
//! The command runs in its own process group so that a timeout can kill it together with any
//! processes it started; in exchange, Ctrl-C in the terminal reaches only `ibo`, and the command
//! sees end of file on its stdin instead.

use std::collections::VecDeque;
use std::fmt;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use crate::objective::{EvalContext, Objective, ObjectiveError};
use serde_json::{Map, Value};

/// The longest answer line read, in bytes: a command that writes more without a newline is
/// stopped with an error instead of growing this process's memory.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// How many of the command's last stderr lines are kept for error messages.
const STDERR_TAIL_LINES: usize = 10;
/// Longest stderr or answer line quoted in an error message, in characters.
const QUOTE_CHARS: usize = 300;
/// How long the command may take to exit after its stdin is closed.
const EXIT_GRACE: Duration = Duration::from_secs(2);

/// What an extra answer line may have done before it was seen: without an echoed iteration,
/// an extra line that comes late is indistinguishable from the next answer.
const MISPAIRED: &str = "if the extra line answers an earlier request, an earlier answer may \
    have been recorded for the wrong point: echo \"iteration\" in every answer and ibo checks \
    each answer against its request";
/// How long to wait for an exit status once the command has closed its stdout.
const EXIT_STATUS_WAIT: Duration = Duration::from_secs(1);

/// Why an evaluation by the external command failed.
///
/// [`Reported`](ExternalError::Reported) and [`NonFinite`](ExternalError::NonFinite) concern one
/// point only: the command answered in step and can evaluate the next point. Every other variant
/// ends the command (see [`ends_objective`](ExternalError::ends_objective)); later calls to
/// [`ExternalObjective::evaluate`] return the same error again without talking to it.
#[derive(Debug, Clone)]
pub enum ExternalError {
    /// The command closed its stdout (normally: exited) before answering. `status` is `None` if
    /// it closed stdout but was still running a second later (it has then been killed).
    /// `stderr_tail` holds its last stderr lines, oldest first.
    Exited {
        /// Its exit status, if it exited.
        status: Option<ExitStatus>,
        /// Its last stderr lines, oldest first.
        stderr_tail: Vec<String>,
    },
    /// No answer line within the timeout, in seconds. The command has been killed.
    Timeout {
        /// The timeout.
        seconds: f64,
    },
    /// The answer `line` is not a valid answer, for `reason`. The command has been killed, since
    /// its later lines could no longer be matched to requests.
    Garbage {
        /// The line as read.
        line: String,
        /// Why it is not an answer.
        reason: String,
    },
    /// The command answered `{"error": message}` for this point.
    Reported(String),
    /// The command answered a value that is not a finite number (NaN, +-infinity).
    NonFinite(f64),
    /// Writing the request or reading the answer failed at the operating-system level.
    Io(String),
    /// The command could not be started, or a setting of [`ExternalObjective::spawn`] is
    /// invalid; the message says which.
    Start(String),
    /// After its input was closed, the command ended unsuccessfully (`status`) or did not exit
    /// within the grace period (`status` is `None`; it was killed).
    Close {
        /// The command.
        command: String,
        /// Its exit status, if it exited.
        status: Option<ExitStatus>,
        /// Its last stderr lines, oldest first.
        stderr_tail: Vec<String>,
    },
}

impl ExternalError {
    /// Whether this error leaves the objective unusable (every variant except `Reported` and
    /// `NonFinite`).
    pub fn ends_objective(&self) -> bool {
        !matches!(self, ExternalError::Reported(_) | ExternalError::NonFinite(_))
    }
}

const ANSWER_FORMAT: &str =
    "it must print exactly one line per request, {\"y\": <finite number>} or \
     {\"error\": \"message\"}, and send any other output to stderr";

impl fmt::Display for ExternalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExternalError::Exited { status, stderr_tail } => {
                match status {
                    Some(status) => write!(
                        f,
                        "the objective command ended ({status}) before answering the request"
                    )?,
                    None => write!(
                        f,
                        "the objective command closed its stdout before answering the request \
                         (it was killed)"
                    )?,
                }
                if status.and_then(|s| s.code()) == Some(127) {
                    write!(
                        f,
                        "; exit status 127 usually means the shell could not find the program, \
                         so check the command and PATH"
                    )?;
                } else {
                    write!(
                        f,
                        "; make it keep reading requests from stdin until end of file, and \
                         check its stderr for the cause"
                    )?;
                }
                if stderr_tail.is_empty() {
                    write!(f, " (it wrote nothing to stderr)")
                } else {
                    write!(f, "; its last stderr lines were:")?;
                    for line in stderr_tail {
                        write!(f, "\n    {line}")?;
                    }
                    Ok(())
                }
            }
            ExternalError::Timeout { seconds } => write!(
                f,
                "the objective command did not answer within {seconds} s and was stopped; raise \
                 its timeout (`ibo optimize --objective-timeout`), or check that it flushes stdout after each answer line \
                 (in Python: print(..., flush=True))"
            ),
            ExternalError::Garbage { line, reason } => write!(
                f,
                "the objective command answered '{}', which is not a valid answer ({reason}); \
                 {ANSWER_FORMAT}",
                quote(line)
            ),
            ExternalError::Reported(message) => write!(
                f,
                "the objective command could not evaluate this point: {message}; fix the \
                 objective, or narrow the bounds to points it can evaluate"
            ),
            ExternalError::NonFinite(value) => write!(
                f,
                "the objective command answered y = {value}, which is not a finite number; \
                 answer a finite value, or {{\"error\": \"message\"}} for a point it cannot \
                 evaluate"
            ),
            ExternalError::Io(message) => write!(
                f,
                "could not exchange a request with the objective command: {message}; check that \
                 it keeps running and reads one request line at a time from stdin"
            ),
            ExternalError::Start(message) => f.write_str(message),
            ExternalError::Close { command, status: Some(status), stderr_tail } => write!(
                f,
                "the objective command `{command}` ended with {status} after its input was \
                 closed; its last stderr lines were:\n    {}",
                stderr_tail.join("\n    ")
            ),
            ExternalError::Close { command, status: None, .. } => write!(
                f,
                "the objective command `{command}` did not exit within {} s after its input was \
                 closed and was killed; make it exit when stdin reaches end of file",
                EXIT_GRACE.as_secs()
            ),
        }
    }
}

impl std::error::Error for ExternalError {}

/// Shortens `text` to [`QUOTE_CHARS`] characters for an error message.
fn quote(text: &str) -> String {
    let text = text.trim_end();
    if text.chars().count() <= QUOTE_CHARS {
        text.to_string()
    } else {
        let head: String = text.chars().take(QUOTE_CHARS).collect();
        format!("{head}...")
    }
}

/// One line from the command's stdout, or the read error that ended the stream.
type StdoutLine = std::result::Result<String, String>;

/// A running external objective command (see the module docs for the protocol).
pub struct ExternalObjective {
    command: String,
    timeout: Duration,
    child: Child,
    /// `None` once closed.
    stdin: Option<ChildStdin>,
    /// Answer lines from the stdout reader thread; disconnected at end of file.
    answers: Receiver<StdoutLine>,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
    /// Set once the objective is unusable; returned by every later `evaluate`.
    failure: Option<ExternalError>,
    /// Whether the child has been waited for (after which its pid must not be signalled).
    reaped: bool,
}

impl ExternalObjective {
    /// Starts `sh -c command`. `timeout` bounds the wait for each answer line and must be > 0.
    ///
    /// Starting succeeds even if the shell cannot find the program; that shows at the first
    /// [`evaluate`](Self::evaluate) as [`ExternalError::Exited`] with status 127.
    pub fn spawn(command: &str, timeout: Duration) -> Result<Self, ExternalError> {
        let start = |message: &str| ExternalError::Start(message.to_string());
        if command.trim().is_empty() {
            return Err(start("the objective command is empty; give a shell command to run"));
        }
        if timeout.is_zero() {
            return Err(start("the objective's timeout must be positive, e.g. 30 seconds"));
        }
        let mut shell = Command::new("sh");
        shell.arg("-c").arg(command).stdin(Stdio::piped()).stdout(Stdio::piped());
        shell.stderr(Stdio::piped());
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            shell.process_group(0);
        }
        let mut child = shell.spawn().map_err(|error| {
            ExternalError::Start(format!(
                "could not start the objective command `sh -c {command}` ({error}); check that \
                 sh is on PATH"
            ))
        })?;
        track_group(child.id());
        let (Some(stdin), Some(stdout), Some(stderr)) =
            (child.stdin.take(), child.stdout.take(), child.stderr.take())
        else {
            untrack_group(child.id());
            let _ = child.kill();
            let _ = child.wait();
            return Err(start("the objective command started without the requested pipes"));
        };

        let (sender, answers) = mpsc::channel();
        thread::Builder::new()
            .name("objective-stdout".into())
            .spawn(move || read_stdout(stdout, sender))
            .map_err(|_| start("could not start the thread that reads the objective's stdout"))?;
        let stderr_tail = Arc::new(Mutex::new(VecDeque::with_capacity(STDERR_TAIL_LINES)));
        let tail = Arc::clone(&stderr_tail);
        let stderr_thread = thread::Builder::new()
            .name("objective-stderr".into())
            .spawn(move || read_stderr(stderr, tail))
            .map_err(|_| start("could not start the thread that reads the objective's stderr"))?;

        Ok(Self {
            command: command.to_string(),
            timeout,
            child,
            stdin: Some(stdin),
            answers,
            stderr_tail,
            stderr_thread: Some(stderr_thread),
            failure: None,
            reaped: false,
        })
    }

    /// The process id of the shell, which leads the command's process group (until the
    /// command has been waited for).
    pub(crate) fn group(&self) -> Option<u32> {
        (!self.reaped).then(|| self.child.id())
    }

    /// Whether [`evaluate`](Self::evaluate) can still reach the command.
    #[cfg(test)]
    fn is_usable(&self) -> bool {
        self.failure.is_none() && self.stdin.is_some()
    }

    /// Evaluates the objective at `x` (user units, one value per parameter).
    ///
    /// Writes `{"x": x, ..extra}` as one line (`x` overrides an `"x"` in `extra`) and waits up to
    /// the timeout for one answer line. Returns `y`, a finite number.
    ///
    /// # Errors
    /// See [`ExternalError`]. After an error for which
    /// [`ends_objective`](ExternalError::ends_objective) is true, the command has been stopped
    /// and every later call returns that same error.
    pub fn evaluate(
        &mut self,
        x: &[f64],
        extra: &Map<String, Value>,
    ) -> Result<f64, ExternalError> {
        if let Some(failure) = &self.failure {
            return Err(failure.clone());
        }
        let result = self.exchange(x, extra);
        if let Err(error) = &result {
            if error.ends_objective() {
                self.stop();
                self.failure = Some(error.clone());
            }
        }
        result
    }

    /// Closes the command's stdin and waits up to 2 s for it to exit.
    ///
    /// # Errors
    /// If it exits unsuccessfully, or does not exit in time (it is then killed). Closing an
    /// objective that already failed with an error that ended it returns `Ok(())`, since that
    /// error was already reported.
    pub fn close(mut self) -> Result<(), ExternalError> {
        self.finish_command()
    }

    fn finish_command(&mut self) -> Result<(), ExternalError> {
        if self.reaped {
            return Ok(());
        }
        match self.shutdown() {
            Some(status) if status.success() => Ok(()),
            Some(status) => {
                self.wait_for_stderr();
                let stderr_tail = self.stderr_tail();
                Err(ExternalError::Close {
                    command: self.command.clone(),
                    status: Some(status),
                    stderr_tail,
                })
            }
            None => Err(ExternalError::Close {
                command: self.command.clone(),
                status: None,
                stderr_tail: self.stderr_tail(),
            }),
        }
    }

    /// The last stderr lines of the command (up to 10, oldest first).
    pub fn stderr_tail(&self) -> Vec<String> {
        match self.stderr_tail.lock() {
            Ok(tail) => tail.iter().cloned().collect(),
            Err(poisoned) => poisoned.into_inner().iter().cloned().collect(),
        }
    }

    /// One request/answer exchange, without bookkeeping.
    fn exchange(&mut self, x: &[f64], extra: &Map<String, Value>) -> Result<f64, ExternalError> {
        // A line that arrived before the request can only be a stray one; reading it as the
        // answer would attribute it to the wrong point.
        match self.answers.try_recv() {
            Ok(Ok(line)) => {
                return Err(ExternalError::Garbage {
                    line,
                    reason: format!(
                        "it arrived before the request, as an extra line after an earlier \
                         answer; {MISPAIRED}"
                    ),
                })
            }
            Ok(Err(message)) => return Err(ExternalError::Io(message)),
            Err(TryRecvError::Disconnected) => return Err(self.exited()),
            Err(TryRecvError::Empty) => {}
        }

        let mut request = extra.clone();
        request.insert("x".into(), Value::from(x.to_vec()));
        let mut line = Value::Object(request).to_string();
        line.push('\n');
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(ExternalError::Io("the objective was already closed".into()));
        };
        if let Err(error) = stdin.write_all(line.as_bytes()).and_then(|()| stdin.flush()) {
            if error.kind() == std::io::ErrorKind::BrokenPipe {
                return Err(self.exited());
            }
            return Err(ExternalError::Io(format!("writing the request failed: {error}")));
        }

        let answer = match self.answers.recv_timeout(self.timeout) {
            Ok(Ok(answer)) => answer,
            Ok(Err(message)) if message == LONG_LINE => {
                return Err(ExternalError::Garbage {
                    line: String::new(),
                    reason: format!(
                        "the answer is longer than {MAX_LINE_BYTES} bytes without a newline"
                    ),
                })
            }
            Ok(Err(message)) => return Err(ExternalError::Io(message)),
            Err(RecvTimeoutError::Timeout) => {
                return Err(ExternalError::Timeout { seconds: self.timeout.as_secs_f64() })
            }
            Err(RecvTimeoutError::Disconnected) => return Err(self.exited()),
        };
        let y = parse_answer(&answer, extra.get("iteration"))?;
        // A second line right behind the answer would be taken as the next answer: an
        // unsolicited line is an error now, not an evaluation later.
        thread::sleep(Duration::from_millis(1));
        match self.answers.try_recv() {
            Ok(Ok(line)) => Err(ExternalError::Garbage {
                line,
                reason: format!(
                    "it came after the answer, unasked for: one request, one answer line; \
                     {MISPAIRED}"
                ),
            }),
            _ => Ok(y),
        }
    }

    /// The error for a command whose stdout ended: waits briefly for its exit status (killing
    /// it if it is still running) and collects its stderr tail.
    fn exited(&mut self) -> ExternalError {
        let status = self.wait_with_grace(EXIT_STATUS_WAIT);
        if status.is_none() {
            self.kill();
        }
        self.wait_for_stderr();
        ExternalError::Exited { status, stderr_tail: self.stderr_tail() }
    }

    /// Closes stdin, waits up to [`EXIT_GRACE`] and kills the command if it is still running.
    /// Returns its exit status if it exited by itself.
    fn shutdown(&mut self) -> Option<ExitStatus> {
        self.stdin = None;
        if self.reaped {
            return None;
        }
        let status = self.wait_with_grace(EXIT_GRACE);
        if status.is_none() {
            self.kill();
        } else {
            // The shell exited; what it started in the background (its process group) ends
            // with the run too.
            kill_group(self.child.id());
        }
        status
    }

    /// Stops the command at once (after a failure that ends the objective).
    fn stop(&mut self) {
        self.stdin = None;
        if !self.reaped {
            self.kill();
        }
    }

    /// Polls for the exit status for up to `grace`; reaps the child if it exited.
    fn wait_with_grace(&mut self, grace: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    self.reaped = true;
                    untrack_group(self.child.id());
                    return Some(status);
                }
                Ok(None) if Instant::now() < deadline => thread::sleep(Duration::from_millis(10)),
                _ => return None,
            }
        }
    }

    /// Kills the command's whole process group (the shell and whatever it started), then reaps
    /// the shell. Only called while the shell is not yet reaped, so its pid is still ours.
    fn kill(&mut self) {
        kill_group(self.child.id());
        // Untracked before the shell is reaped: once reaped, its pid (the group's id) may be
        // reused, and a signal handler must not kill that.
        untrack_group(self.child.id());
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.reaped = true;
    }

    /// Gives the stderr thread up to 0.5 s to read what the (exited) command wrote last.
    fn wait_for_stderr(&mut self) {
        let deadline = Instant::now() + Duration::from_millis(500);
        if let Some(handle) = &self.stderr_thread {
            while !handle.is_finished() && Instant::now() < deadline {
                thread::sleep(Duration::from_millis(5));
            }
            if handle.is_finished() {
                if let Some(handle) = self.stderr_thread.take() {
                    let _ = handle.join();
                }
            }
        }
    }
}

/// The request carries `"iteration"`, the 1-based evaluation number (`context.episode + 1`).
/// [`ExternalError::Reported`] and [`ExternalError::NonFinite`] are errors of the point; every
/// other error is fatal.
impl Objective for ExternalObjective {
    fn evaluate(&mut self, x: &[f64], context: &EvalContext) -> Result<f64, ObjectiveError> {
        let mut extra = Map::new();
        extra.insert("iteration".into(), Value::from(context.episode + 1));
        ExternalObjective::evaluate(self, x, &extra).map_err(|error| {
            if error.ends_objective() {
                ObjectiveError::fatal(error)
            } else {
                ObjectiveError::point(error)
            }
        })
    }

    fn describe(&self) -> String {
        "the objective command".into()
    }

    /// [`ExternalObjective::close`]: closes stdin and checks the exit status.
    fn finish(&mut self) -> Result<(), ObjectiveError> {
        self.finish_command().map_err(ObjectiveError::fatal)
    }
}

impl Drop for ExternalObjective {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The process groups of the objective commands not yet reaped (0: a free slot), for
/// [`kill_live_groups`]. Commands beyond the slots are not tracked.
static LIVE_GROUPS: [AtomicU32; TRACKED_GROUPS] = [const { AtomicU32::new(0) }; TRACKED_GROUPS];

/// Objective commands alive at once that [`kill_live_groups`] can reach.
const TRACKED_GROUPS: usize = 1024;

fn track_group(id: u32) {
    for slot in &LIVE_GROUPS {
        if slot.compare_exchange(0, id, Ordering::SeqCst, Ordering::SeqCst).is_ok() {
            return;
        }
    }
}

fn untrack_group(id: u32) {
    for slot in &LIVE_GROUPS {
        let _ = slot.compare_exchange(id, 0, Ordering::SeqCst, Ordering::SeqCst);
    }
}

/// Kills the process group of every objective command this process started and has not yet
/// reaped. Async-signal-safe (atomic loads and `kill(2)`): a program's handler of SIGINT or
/// SIGTERM calls it before it exits, since the commands run in process groups of their own,
/// which a terminal's Ctrl-C does not reach.
pub fn kill_live_groups() {
    for slot in &LIVE_GROUPS {
        let id = slot.load(Ordering::SeqCst);
        if id != 0 {
            kill_group(id);
        }
    }
}

/// Sends SIGKILL to the process group `id` (the shell leads its own group, see `spawn`, whose
/// id is its pid; the id is not reused while any member lives).
pub(crate) fn kill_group(id: u32) {
    #[cfg(unix)]
    {
        let group = i32::try_from(id).ok().and_then(rustix::process::Pid::from_raw);
        if let Some(group) = group {
            let _ = rustix::process::kill_process_group(group, rustix::process::Signal::KILL);
        }
    }
    #[cfg(not(unix))]
    let _ = id;
}

/// Sends every stdout line (without its line ending) until end of file or a read error.
fn read_stdout(stdout: impl Read, sender: mpsc::Sender<StdoutLine>) {
    let mut reader = BufReader::new(stdout);
    let mut buffer = Vec::new();
    loop {
        buffer.clear();
        let limit = (MAX_LINE_BYTES + 1) as u64;
        match (&mut reader).take(limit).read_until(b'\n', &mut buffer) {
            Ok(0) => return,
            Ok(_) if !buffer.ends_with(b"\n") && buffer.len() > MAX_LINE_BYTES => {
                let _ = sender.send(Err(LONG_LINE.to_string()));
                return;
            }
            Ok(_) => {
                let line =
                    String::from_utf8_lossy(&buffer).trim_end_matches(['\n', '\r']).to_string();
                if sender.send(Ok(line)).is_err() {
                    return;
                }
            }
            Err(error) => {
                let _ = sender.send(Err(format!("reading the answer failed: {error}")));
                return;
            }
        }
    }
}

/// The reader's message for a line over [`MAX_LINE_BYTES`].
const LONG_LINE: &str = "LONG_LINE";

/// Passes stderr through to ours, line by line, keeping the last [`STDERR_TAIL_LINES`].
fn read_stderr(stderr: impl Read, tail: Arc<Mutex<VecDeque<String>>>) {
    let mut reader = BufReader::new(stderr);
    let mut buffer = Vec::new();
    loop {
        buffer.clear();
        match reader.read_until(b'\n', &mut buffer) {
            Ok(0) | Err(_) => return,
            Ok(_) => {
                let line =
                    String::from_utf8_lossy(&buffer).trim_end_matches(['\n', '\r']).to_string();
                eprintln!("{line}");
                let mut tail = match tail.lock() {
                    Ok(tail) => tail,
                    Err(poisoned) => poisoned.into_inner(),
                };
                if tail.len() == STDERR_TAIL_LINES {
                    tail.pop_front();
                }
                tail.push_back(quote(&line));
            }
        }
    }
}

/// Parses one answer line: `{"y": <finite number>}` or `{"error": <message>}`. An answer may
/// echo the request's `"iteration"`, and must match it when it does.
fn parse_answer(line: &str, iteration: Option<&Value>) -> Result<f64, ExternalError> {
    let garbage = |reason: String| ExternalError::Garbage { line: line.to_string(), reason };
    let value: Value = match serde_json::from_str(line) {
        Ok(value) => value,
        Err(error) => {
            // Python's json.dumps writes NaN and Infinity, which are not JSON; name them.
            if let Some(non_finite) = non_finite_y(line) {
                return Err(ExternalError::NonFinite(non_finite));
            }
            return Err(garbage(format!("not JSON: {error}")));
        }
    };
    let Value::Object(answer) = value else {
        return Err(garbage(format!("a JSON {}, not an object", json_kind(&value))));
    };
    if let (Some(echoed), Some(asked)) = (answer.get("iteration"), iteration) {
        if echoed != asked {
            return Err(garbage(format!(
                "it echoes iteration {echoed} to the request of iteration {asked}; answers \
                 must come in the order of the requests"
            )));
        }
    }
    if let Some(message) = answer.get("error") {
        return Err(ExternalError::Reported(match message {
            Value::String(text) => text.clone(),
            other => other.to_string(),
        }));
    }
    match answer.get("y") {
        Some(Value::Number(number)) => match number.as_f64() {
            Some(y) if y.is_finite() => Ok(y),
            Some(y) => Err(ExternalError::NonFinite(y)),
            None => Err(garbage(format!("y = {number} is not representable as a 64-bit float"))),
        },
        Some(other) => Err(garbage(format!("\"y\" is a JSON {}, not a number", json_kind(other)))),
        None => Err(garbage("the object has neither \"y\" nor \"error\"".into())),
    }
}

/// If `line` is an object whose `"y"` is one of the non-JSON tokens `NaN`, `Infinity`,
/// `-Infinity`, that value.
fn non_finite_y(line: &str) -> Option<f64> {
    let tokens = [("-Infinity", f64::NEG_INFINITY), ("Infinity", f64::INFINITY), ("NaN", f64::NAN)];
    let mut patched = line.to_string();
    for (index, (token, _)) in tokens.iter().enumerate() {
        patched = patched.replace(token, &format!("\"__ibo_non_finite_{index}__\""));
    }
    let Ok(Value::Object(answer)) = serde_json::from_str::<Value>(&patched) else {
        return None;
    };
    let Some(Value::String(y)) = answer.get("y") else {
        return None;
    };
    tokens
        .iter()
        .enumerate()
        .find(|(index, _)| *y == format!("__ibo_non_finite_{index}__"))
        .map(|(_, (_, value))| *value)
}

fn json_kind(value: &Value) -> &'static str {
    match value {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A scratch directory for this test's scripts, removed on drop.
    struct ScriptDir(PathBuf);

    impl ScriptDir {
        fn new(test: &str) -> Self {
            let dir =
                std::env::temp_dir().join(format!("ibo-external-{test}-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("create a temp dir for test scripts");
            Self(dir)
        }

        /// Writes `source` as a Python script and returns the command that runs it.
        fn python(&self, name: &str, source: &str) -> String {
            let path = self.0.join(name);
            std::fs::write(&path, source).expect("write a test script");
            format!("python3 '{}'", path.display())
        }
    }

    impl Drop for ScriptDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn spawn(command: &str, timeout_seconds: f64) -> ExternalObjective {
        match ExternalObjective::spawn(command, Duration::from_secs_f64(timeout_seconds)) {
            Ok(objective) => objective,
            Err(error) => panic!("spawning {command}: {error:#}"),
        }
    }

    /// Reads requests, answers sum(x_i^2) + offset (offset from an optional request field).
    const SUM_OF_SQUARES: &str = r#"
import json, sys
for line in sys.stdin:
    request = json.loads(line)
    y = sum(v * v for v in request["x"]) + request.get("offset", 0)
    print(json.dumps({"y": y}), flush=True)
"#;

    #[test]
    fn good_objective_answers_every_point() {
        let dir = ScriptDir::new("good");
        let mut objective = spawn(&dir.python("good.py", SUM_OF_SQUARES), 5.0);
        let none = Map::new();
        // Expected values: sum of squares by hand.
        for (x, expected) in [
            (vec![0.0, 0.0], 0.0),
            (vec![1.0, 2.0], 5.0),
            (vec![-1.5, 0.5, 3.0], 11.5),
            (vec![0.1], 0.010000000000000002),
        ] {
            match objective.evaluate(&x, &none) {
                Ok(y) => {
                    assert!((y - expected).abs() < 1e-12, "f({x:?}) = {y}, expected {expected}")
                }
                Err(error) => panic!("f({x:?}) failed: {error}"),
            }
        }
        let mut extra = Map::new();
        extra.insert("offset".into(), Value::from(10));
        extra.insert("x".into(), Value::from("overridden"));
        match objective.evaluate(&[1.0, 1.0], &extra) {
            Ok(y) => assert!((y - 12.0).abs() < 1e-12, "with offset 10: {y}"),
            Err(error) => panic!("evaluate with extra fields failed: {error}"),
        }
        assert!(objective.is_usable());
        if let Err(error) = objective.close() {
            panic!("closing a well-behaved objective failed: {error:#}");
        }
    }

    #[test]
    fn reported_error_keeps_objective_usable() {
        let dir = ScriptDir::new("reported");
        let script = r#"
import json, sys
for line in sys.stdin:
    x = json.loads(line)["x"]
    if x[0] < 0:
        print(json.dumps({"error": "simulation diverged"}), flush=True)
    else:
        print(json.dumps({"y": x[0]}), flush=True)
"#;
        let mut objective = spawn(&dir.python("reported.py", script), 5.0);
        let none = Map::new();
        match objective.evaluate(&[-1.0], &none) {
            Err(ExternalError::Reported(message)) => assert_eq!(message, "simulation diverged"),
            other => panic!("expected Reported, got {other:?}"),
        }
        match objective.evaluate(&[2.5], &none) {
            Ok(y) => assert!((y - 2.5).abs() < 1e-12),
            other => panic!("expected 2.5 after a reported error, got {other:?}"),
        }
    }

    #[test]
    fn exit_before_answering_is_reported_with_stderr() {
        let dir = ScriptDir::new("exits");
        let script = r#"
import sys
sys.stdin.readline()
print("giving up: no licence", file=sys.stderr, flush=True)
sys.exit(3)
"#;
        let mut objective = spawn(&dir.python("exits.py", script), 5.0);
        let none = Map::new();
        match objective.evaluate(&[1.0], &none) {
            Err(ExternalError::Exited { status: Some(status), stderr_tail }) => {
                assert_eq!(status.code(), Some(3));
                assert_eq!(stderr_tail, vec!["giving up: no licence".to_string()]);
            }
            other => panic!("expected Exited with status 3, got {other:?}"),
        }
        assert!(!objective.is_usable());
        assert!(matches!(objective.evaluate(&[1.0], &none), Err(ExternalError::Exited { .. })));
        assert!(objective.close().is_ok(), "close after a reported exit is not a second error");
    }

    #[test]
    fn missing_program_exits_with_127() {
        let mut objective = spawn("ibo-no-such-program-for-tests", 5.0);
        match objective.evaluate(&[1.0], &Map::new()) {
            Err(error @ ExternalError::Exited { status: Some(status), .. }) => {
                assert_eq!(status.code(), Some(127));
                assert!(error.to_string().contains("PATH"), "{error}");
            }
            other => panic!("expected Exited with status 127, got {other:?}"),
        }
    }

    #[test]
    fn hanging_objective_times_out_and_stays_failed() {
        let dir = ScriptDir::new("hangs");
        let script = r#"
import sys, time
sys.stdin.readline()
time.sleep(60)
"#;
        let mut objective = spawn(&dir.python("hangs.py", script), 1.0);
        let none = Map::new();
        let started = Instant::now();
        match objective.evaluate(&[1.0], &none) {
            Err(error @ ExternalError::Timeout { .. }) => {
                assert!(error.to_string().contains("--objective-timeout"), "{error}");
                if let ExternalError::Timeout { seconds } = error {
                    assert!((seconds - 1.0).abs() < 1e-12);
                }
            }
            other => panic!("expected Timeout, got {other:?}"),
        }
        // The second call must not wait again, nor see anything from the killed command.
        match objective.evaluate(&[2.0], &none) {
            Err(ExternalError::Timeout { .. }) => {}
            other => panic!("expected the stored Timeout, got {other:?}"),
        }
        let elapsed = started.elapsed();
        assert!(elapsed < Duration::from_secs(3), "took {elapsed:?}");
    }

    #[test]
    fn garbage_answers_are_rejected() {
        let dir = ScriptDir::new("garbage");
        let cases = [
            ("text.py", r#"print("loading model...")"#, "not JSON"),
            ("string.py", r#"print('{"y": "3.5"}')"#, "string"),
            ("null.py", r#"print('{"y": null}')"#, "null"),
            ("array.py", r#"print('[1.5]')"#, "array"),
            ("nokey.py", r#"print('{"value": 1.5}')"#, "neither"),
            ("overflow.py", r#"print('{"y": 1e400}')"#, "not JSON"),
        ];
        for (name, answer, reason_part) in cases {
            let source = format!(
                "import sys\nfor line in sys.stdin:\n    {answer}\n    sys.stdout.flush()\n"
            );
            let mut objective = spawn(&dir.python(name, &source), 5.0);
            match objective.evaluate(&[1.0], &Map::new()) {
                Err(ExternalError::Garbage { reason, .. }) => {
                    assert!(reason.contains(reason_part), "{name}: reason '{reason}'")
                }
                other => panic!("{name}: expected Garbage, got {other:?}"),
            }
            assert!(!objective.is_usable(), "{name}: garbage must end the objective");
        }
    }

    #[test]
    fn non_finite_answers_are_rejected() {
        let dir = ScriptDir::new("nonfinite");
        // Python's json.dumps writes the non-JSON tokens NaN, Infinity and -Infinity.
        let script = r#"
import json, sys
for line in sys.stdin:
    x = json.loads(line)["x"]
    y = [float("nan"), float("inf"), -float("inf"), 7.0][int(x[0])]
    print(json.dumps({"y": y}), flush=True)
"#;
        let mut objective = spawn(&dir.python("nonfinite.py", script), 5.0);
        let none = Map::new();
        match objective.evaluate(&[0.0], &none) {
            Err(ExternalError::NonFinite(y)) => assert!(y.is_nan()),
            other => panic!("expected NonFinite(NaN), got {other:?}"),
        }
        match objective.evaluate(&[1.0], &none) {
            Err(ExternalError::NonFinite(y)) => assert!(y.is_infinite() && y > 0.0),
            other => panic!("expected NonFinite(inf), got {other:?}"),
        }
        match objective.evaluate(&[2.0], &none) {
            Err(ExternalError::NonFinite(y)) => assert!(y.is_infinite() && y < 0.0),
            other => panic!("expected NonFinite(-inf), got {other:?}"),
        }
        // The protocol stayed in step, so the next point is evaluated normally.
        match objective.evaluate(&[3.0], &none) {
            Ok(y) => assert!((y - 7.0).abs() < 1e-12),
            other => panic!("expected 7 after non-finite answers, got {other:?}"),
        }
    }

    #[test]
    fn close_reports_an_objective_that_ignores_end_of_input() {
        let dir = ScriptDir::new("stubborn");
        let script = "import time\ntime.sleep(60)\n";
        let objective = spawn(&dir.python("stubborn.py", script), 5.0);
        let started = Instant::now();
        match objective.close() {
            Err(error) => assert!(error.to_string().contains("did not exit"), "{error}"),
            Ok(()) => panic!("closing a command that ignores stdin should report it"),
        }
        assert!(started.elapsed() < Duration::from_secs(4));
    }

    #[test]
    fn spawn_rejects_bad_settings() {
        assert!(ExternalObjective::spawn("  ", Duration::from_secs(1)).is_err());
        assert!(ExternalObjective::spawn("cat", Duration::ZERO).is_err());
    }

    #[test]
    fn parse_answer_cases() {
        // Each expected value is the literal in the answer line.
        assert!(matches!(parse_answer(r#"{"y": -2.5}"#, None), Ok(y) if (y + 2.5).abs() < 1e-15));
        assert!(
            matches!(parse_answer(r#"{"y": 3, "note": "ok"}"#, None), Ok(y) if (y - 3.0).abs() < 1e-15)
        );
        assert!(
            matches!(parse_answer(r#"{"error": 42}"#, None), Err(ExternalError::Reported(m)) if m == "42")
        );
        assert!(matches!(parse_answer("", None), Err(ExternalError::Garbage { .. })));
        assert!(matches!(
            parse_answer(r#"{"y": "NaN"}"#, None),
            Err(ExternalError::Garbage { .. })
        ));
    }

    /// A command that writes without a newline is stopped once the line passes the limit,
    /// instead of growing memory without bound.
    #[test]
    fn an_endless_line_is_stopped_at_the_limit() {
        let mut objective = spawn("while true; do printf 'xxxxxxxxxxxxxxxx'; done", 20.0);
        let error = objective.evaluate(&[0.5], &Map::new()).unwrap_err();
        assert!(error.to_string().contains("longer than 1048576 bytes"), "{error}");
        assert!(error.ends_objective());
    }

    /// An objective that prints two lines per request is stopped at the first extra line,
    /// with the first point's answer taken and nothing paired with the wrong point.
    #[test]
    fn an_unsolicited_line_is_an_error_at_once() {
        let dir = ScriptDir::new("two-lines");
        let twice = "import json, sys\nfor line in sys.stdin:\n    print(json.dumps({'y': 1}))\n    print(json.dumps({'y': 2}), flush=True)\n";
        let mut objective = spawn(&dir.python("twice.py", twice), 5.0);
        let error = objective.evaluate(&[0.5], &Map::new()).unwrap_err();
        assert!(error.to_string().contains("unasked for"), "{error}");
    }

    /// An answer may echo `iteration`; an answer that echoes another one is refused.
    #[test]
    fn an_echoed_iteration_must_match() {
        let asked = Value::from(3);
        assert!(parse_answer(r#"{"y": 1.5, "iteration": 3}"#, Some(&asked)).is_ok());
        let error = parse_answer(r#"{"y": 1.5, "iteration": 2}"#, Some(&asked)).unwrap_err();
        assert!(error.to_string().contains("echoes iteration 2"), "{error}");
    }

    /// What the command started in the background ends with the run: its process group is
    /// killed when the objective is closed, also after the shell itself exited.
    #[test]
    fn the_whole_process_group_ends_with_the_run() {
        let dir = ScriptDir::new("grandchild");
        let pid_file = dir.0.join("grandchild.pid");
        let command = format!(
            "sleep 300 & echo $! > '{}'; python3 -c \"import sys, json\nfor l in sys.stdin: print(json.dumps({{'y': 1}}), flush=True)\"",
            pid_file.display()
        );
        let mut objective = spawn(&command, 5.0);
        objective.evaluate(&[0.5], &Map::new()).unwrap();
        let pid: i32 = std::fs::read_to_string(&pid_file).unwrap().trim().parse().unwrap();
        objective.close().unwrap();
        let alive = |pid: i32| {
            std::path::Path::new(&format!("/proc/{pid}")).exists()
                && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
                    .unwrap_or_default()
                    .contains(") Z ")
        };
        let deadline = Instant::now() + Duration::from_secs(5);
        while alive(pid) && Instant::now() < deadline {
            thread::sleep(Duration::from_millis(20));
        }
        assert!(!alive(pid), "the background sleep {pid} outlived the run");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]
        /// Fuzzing the JSON-lines reader: any answer text, with or without an iteration to
        /// match, is parsed without a panic, and only a finite `y` is ever accepted.
        #[test]
        fn any_answer_line_parses_without_panic(line in ".{0,200}", iteration in proptest::option::of(0u64..100)) {
            let asked = iteration.map(Value::from);
            if let Ok(y) = parse_answer(&line, asked.as_ref()) {
                proptest::prop_assert!(y.is_finite());
            }
        }

        /// Any bytes on the command's stdout become lines no longer than the limit, or one
        /// error, without a panic.
        #[test]
        fn any_stdout_bytes_are_read_without_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..2000)) {
            let (sender, receiver) = mpsc::channel();
            read_stdout(std::io::Cursor::new(bytes), sender);
            for line in receiver.try_iter().flatten() {
                proptest::prop_assert!(line.len() <= 3 * MAX_LINE_BYTES);
            }
        }
    }
}
