//! The ROS tests' harness: a private roscore per test, the nodes (release
//! binaries, built by `scripts/test-all` before the tests) as child
//! processes, rospy peers on Debian's /usr/bin/python3.
//!
//! Hermetic: every ROS process gets its own `ROS_HOME` and `ROS_LOG_DIR`
//! in a temporary directory (two roscores creating `~/.ros` at once race in
//! roslaunch's `makedirs`), its own ports, and is ended by the pid this
//! harness started or read from its own launch's log, never by a name
//! (`scripts/hermetic` checks both around the whole suite).

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// One whole real-time system (world, vessel, commander) at a time in this
/// test binary: two of them on a 2-core machine beside other work starve
/// each other's control loops (setpoints late past PX4's 1 s failsafe,
/// tracking off by 0.2 m), which says nothing of the system. Each test
/// that runs one holds this for its length.
pub fn real_time_slot() -> std::sync::MutexGuard<'static, ()> {
    static SLOT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SLOT.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn require(prog: &str) {
    let found = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).any(|d| d.join(prog).is_file()))
        .unwrap_or(false);
    assert!(
        found || Path::new(prog).is_file(),
        "{prog} not found: this test needs Debian's ROS 1 (run scripts/test-all, which installs ros-core)"
    );
}

/// A command with the loopback ROS environment of `port`, writing its
/// ROS files (logs, roslaunch's pid files) under `dir` only.
pub fn command_on(port: u16, dir: &Path, prog: &str) -> Command {
    require(prog);
    let mut c = Command::new(prog);
    c.env("ROS_MASTER_URI", format!("http://127.0.0.1:{port}"))
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOSTNAME", "127.0.0.1")
        .env("ROS_HOME", dir)
        .env("ROS_LOG_DIR", dir.join("log"))
        .env_remove("ROS_NAMESPACE")
        // roslaunch's "started with pid" lines, read from its log while it
        // runs, must not wait in Python's buffer (a fresh machine has no
        // PYTHONUNBUFFERED; some shells set it).
        .env("PYTHONUNBUFFERED", "1");
    c
}

pub fn command(prog: &str) -> Command {
    require(prog);
    Command::new(prog)
}

/// Spawns `c` as the leader of a process group of its own, so that what it
/// starts (roscore's rosmaster, roslaunch's nodes) can be ended with it.
fn spawn_group(c: &mut Command) -> std::io::Result<Child> {
    c.process_group(0).spawn()
}

/// SIGINT to a group leader started by `spawn_group`, `grace` to exit, then
/// SIGKILL to whatever of its group is left: nothing it started outlives
/// the test, and nothing else is touched.
fn interrupt(c: &mut Child, grace: Duration) {
    let _ = Command::new("kill")
        .args(["-INT", &c.id().to_string()])
        .status();
    let t = Instant::now();
    while t.elapsed() < grace {
        if let Ok(Some(_)) = c.try_wait() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    kill_group(c.id());
    let _ = c.wait();
}

/// SIGKILL to what is left of the process group `leader` led.
fn kill_group(leader: u32) {
    let _ = Command::new("kill")
        .args(["-KILL", "--", &format!("-{leader}")])
        .stderr(Stdio::null())
        .status();
}

#[derive(Debug)]
pub struct Master {
    pub port: u16,
    pub dir: tempfile::TempDir,
    child: Child,
}

impl Master {
    /// A roscore on a free port; a port lost to a race with another test
    /// (roscore then exits) is given up for a fresh one, three times at most.
    pub fn start() -> Master {
        for _ in 0..2 {
            if let Some(m) = Master::try_start_on(free_port()) {
                return m;
            }
        }
        Master::start_on(free_port())
    }

    pub fn start_on(port: u16) -> Master {
        match Master::try_start_on(port) {
            Some(m) => m,
            None => panic!("roscore on port {port} did not come up"),
        }
    }

    /// Waits up to 60 s (a loaded 2-core machine), or until roscore exits.
    fn try_start_on(port: u16) -> Option<Master> {
        let dir = tempfile::tempdir().unwrap();
        let log = std::fs::File::create(dir.path().join("roscore.log")).unwrap();
        let child = spawn_group(
            command_on(port, dir.path(), "roscore")
                .args(["-p", &port.to_string()])
                .stdout(log.try_clone().unwrap())
                .stderr(log),
        )
        .expect("roscore starts");
        let mut m = Master { port, dir, child };
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(60) {
            let answers = m
                .command("rosparam")
                .args(["get", "/rosdistro"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if answers {
                return Some(m);
            }
            if m.child.try_wait().ok().flatten().is_some() {
                let text = std::fs::read_to_string(m.dir.path().join("roscore.log"));
                eprintln!(
                    "roscore on port {port} exited: {}",
                    text.unwrap_or_default()
                );
                return None;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        eprintln!("roscore on port {port} did not answer in 60 s");
        None
    }

    pub fn command(&self, prog: &str) -> Command {
        command_on(self.port, self.dir.path(), prog)
    }

    /// What a ROS tool printed, given at most 15 s (`rostopic echo -n 1`
    /// on a topic nobody publishes never returns: a test waiting on it
    /// hung for good); empty when it did not finish.
    pub fn output(&self, prog: &str, args: &[&str]) -> String {
        let out = tempfile::NamedTempFile::new().unwrap();
        let mut child = spawn_group(
            self.command(prog)
                .args(args)
                .stdout(out.reopen().unwrap())
                .stderr(Stdio::null()),
        )
        .unwrap();
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(15) {
            if let Ok(Some(_)) = child.try_wait() {
                return std::fs::read_to_string(out.path()).unwrap_or_default();
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        kill_group(child.id());
        let _ = child.wait();
        String::new()
    }

    pub fn wait_for(&self, timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
        let t = Instant::now();
        while t.elapsed() < timeout {
            if f() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        false
    }
}

impl Drop for Master {
    fn drop(&mut self) {
        interrupt(&mut self.child, Duration::from_secs(5));
        let log = std::fs::read_to_string(self.dir.path().join("roscore.log"));
        end_started(&log.unwrap_or_default(), self.dir.path());
    }
}

/// The newest modification time under `dir`.
fn newest(dir: &Path) -> std::time::SystemTime {
    let mut t = std::time::SystemTime::UNIX_EPOCH;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        let m = if p.is_dir() {
            newest(&p)
        } else {
            e.metadata().and_then(|m| m.modified()).unwrap_or(t)
        };
        t = t.max(m);
    }
    t
}

/// A node binary of this build (`target/<profile>/<name>`), refused when
/// missing or older than the sources it is built from.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let path = dir.join(name);
    let built = std::fs::metadata(&path)
        .and_then(|m| m.modified())
        .unwrap_or_else(|_| {
            panic!(
                "{} missing: build the nodes first (cargo build --release --bins; scripts/test-all does)",
                path.display()
            )
        });
    // The crates each binary is built from (the field stack never links
    // the simulator).
    let mut crates = vec![
        "hal",
        "config",
        "geodesy",
        "record",
        "team-mpc",
        "mission",
        "estimation",
        "drivers",
    ];
    if name.starts_with("sim_") || name == "tether-team" {
        crates.extend(["sim-backend", "runner", "sim-link"]);
    }
    if name == "tether-team" {
        crates.push("cli");
    }
    for src in crates.iter().map(|c| format!("{c}/src")) {
        assert!(
            newest(&repo_root().join(&src)) <= built,
            "{} is older than {src}: rebuild it (cargo build --release --bins)",
            path.display()
        );
    }
    path
}

#[derive(Debug)]
pub struct Node {
    child: Option<Child>,
    stderr_path: PathBuf,
    _dir: tempfile::TempDir,
}

impl Node {
    pub fn spawn(m: &Master, name: &str, args: &[&str]) -> Node {
        Node::spawn_on_port(m.port, name, args)
    }

    pub fn spawn_on_port(port: u16, name: &str, args: &[&str]) -> Node {
        let dir = tempfile::tempdir().unwrap();
        let stderr_path = dir.path().join("stderr.log");
        let child = spawn_group(
            command_on(port, dir.path(), bin(name).to_str().unwrap())
                .args(args)
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(&stderr_path).unwrap()),
        )
        .unwrap();
        Node {
            child: Some(child),
            stderr_path,
            _dir: dir,
        }
    }

    pub fn run_to_end(m: &Master, name: &str, args: &[&str], timeout: Duration) -> Output {
        let mut child = m
            .command(bin(name).to_str().unwrap())
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while t.elapsed() < timeout {
            if let Ok(Some(_)) = child.try_wait() {
                return child.wait_with_output().unwrap();
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = child.kill();
        let _ = child.wait();
        panic!("{name} did not exit within {timeout:?}");
    }

    pub fn is_running(&self) -> bool {
        self.child.as_ref().is_some_and(|_| true)
            && std::fs::metadata(&self.stderr_path).is_ok()
            && self.child_alive()
    }

    fn child_alive(&self) -> bool {
        // try_wait needs &mut; check /proc instead.
        self.child.as_ref().is_some_and(|c| {
            Path::new(&format!("/proc/{}/stat", c.id())).exists() && !zombie(c.id())
        })
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    /// SIGINT to the node (a user's Ctrl-C; systemd sends SIGTERM).
    pub fn interrupt(&self) {
        if let Some(c) = &self.child {
            let _ = Command::new("kill")
                .args(["-INT", &c.id().to_string()])
                .status();
        }
    }

    pub fn interrupt_and_wait(mut self) {
        if let Some(mut c) = self.child.take() {
            interrupt(&mut c, Duration::from_secs(5));
        }
    }
}

/// SIGKILL to every process a roslaunch or roscore log says it "started
/// with pid [PID]" that still runs with `ROS_HOME=home`: a roslaunch or
/// roscore killed before it stopped them (under load, or with its master
/// gone) leaves them behind, each in a session of its own. The
/// environment check keeps a reused pid safe.
fn end_started(log: &str, home: &Path) {
    let home = format!("ROS_HOME={}", home.display());
    for pid in pids_started(log, "") {
        let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        if env.split(|b| *b == 0).any(|v| v == home.as_bytes()) {
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
        }
    }
}

/// The pids of a roslaunch or roscore log's lines holding `what` that say
/// "started with pid [PID]", in order.
fn pids_started(log: &str, what: &str) -> Vec<u32> {
    log.lines()
        .filter(|l| l.contains(what))
        .filter_map(|l| l.split("started with pid [").nth(1))
        .filter_map(|rest| rest.split(']').next()?.parse::<u32>().ok())
        .collect()
}

/// The parent of `pid`, from /proc (the field after the command's name,
/// which may itself hold spaces and parentheses).
fn parent_pid(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = stat.rsplit_once(')')?.1;
    after.split_whitespace().nth(1)?.parse().ok()
}

fn zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split_whitespace().nth(2) == Some("Z"))
        .unwrap_or(true)
}

impl Drop for Node {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            interrupt(&mut c, Duration::from_secs(3));
        }
    }
}

/// Runs a rospy peer from tests/peers and parses its JSON line.
pub fn peer(m: &Master, script: &str, args: &[&str]) -> serde_json::Value {
    let py = "/usr/bin/python3";
    let path = repo_root().join("tests/peers").join(script);
    let o = m.command(py).arg(&path).args(args).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().rev().find(|l| l.starts_with('{')).unwrap_or_else(|| {
        panic!(
            "{script} printed no result (rospy missing? scripts/test-all installs it)\nstdout: {out}\nstderr: {}",
            String::from_utf8_lossy(&o.stderr)
        )
    });
    serde_json::from_str(line).unwrap()
}

/// The tether_team ROS package in a temp dir, with the test build's nodes.
#[derive(Debug)]
pub struct Package {
    dir: tempfile::TempDir,
}

impl Package {
    pub fn install() -> Package {
        let dir = tempfile::tempdir().unwrap();
        let src = repo_root().join("ros/tether_team");
        let dst = dir.path().join("tether_team");
        std::fs::create_dir_all(dst.join("launch")).unwrap();
        std::fs::create_dir_all(dst.join("bin")).unwrap();
        std::fs::copy(src.join("package.xml"), dst.join("package.xml")).unwrap();
        for e in std::fs::read_dir(src.join("launch")).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), dst.join("launch").join(e.file_name())).unwrap();
        }
        for n in ["usv_node", "commander_node", "sim_node"] {
            std::os::unix::fs::symlink(bin(n), dst.join("bin").join(n)).unwrap();
        }
        Package { dir }
    }

    pub fn command(&self, m: &Master, prog: &str) -> Command {
        let mut c = m.command(prog);
        c.env("ROS_PACKAGE_PATH", self.dir.path());
        c
    }

    /// The directory to put on ROS_PACKAGE_PATH.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Node {
    /// Waits for the node to exit by itself, with what it said on
    /// stderr; panics after `timeout`.
    pub fn wait(mut self, timeout: Duration) -> (std::process::ExitStatus, String) {
        let mut c = self.child.take().unwrap();
        let t = Instant::now();
        while t.elapsed() < timeout {
            if let Ok(Some(s)) = c.try_wait() {
                return (s, self.stderr());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = c.kill();
        let _ = c.wait();
        panic!("node did not exit within {timeout:?}: {}", self.stderr());
    }
}

/// A roslaunch run, its output in a file.
#[derive(Debug)]
pub struct Launch {
    child: Option<Child>,
    log: PathBuf,
    dir: tempfile::TempDir,
}

impl Launch {
    pub fn start(pkg: &Package, m: &Master, file: &str, args: &[String]) -> Launch {
        Launch::start_with_env(pkg, m, file, args, &[])
    }

    /// As [`Launch::start`], with `env` set for roslaunch and its nodes.
    pub fn start_with_env(
        pkg: &Package,
        m: &Master,
        file: &str,
        args: &[String],
        env: &[(String, String)],
    ) -> Launch {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("launch.log");
        let f = std::fs::File::create(&log).unwrap();
        let child = spawn_group(
            pkg.command(m, "roslaunch")
                .envs(env.iter().map(|(k, v)| (k, v)))
                .env("ROS_HOME", dir.path())
                .env("ROS_LOG_DIR", dir.path().join("log"))
                .args(["tether_team", file])
                .args(args)
                .stdout(f.try_clone().unwrap())
                .stderr(f),
        )
        .unwrap();
        Launch {
            child: Some(child),
            log,
            dir,
        }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The pid of the node `name` this launch started last, as its log
    /// says (`process[name-N]: started with pid [PID]`), checked to be a
    /// child of this launch's roslaunch.
    pub fn node_pid(&self, name: &str) -> Option<u32> {
        let launch = self.child.as_ref()?.id();
        let pid = self
            .started(&format!("process[{name}-"))
            .into_iter()
            .next_back()?;
        (parent_pid(pid) == Some(launch)).then_some(pid)
    }

    /// The pids of the log's lines holding `what` that say "started with
    /// pid [PID]", in order.
    fn started(&self, what: &str) -> Vec<u32> {
        pids_started(&self.log(), what)
    }

    /// SIGKILL to every node this launch started that is still running
    /// (roslaunch puts each node in a session of its own, so the group kill
    /// does not reach them).
    fn end_nodes(&self) {
        end_started(&self.log(), self.dir.path());
    }

    /// SIGKILL to the node `name` of this launch (found by `node_pid`).
    pub fn kill_node(&self, name: &str) -> bool {
        let Some(pid) = self.node_pid(name) else {
            return false;
        };
        Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status()
            .is_ok_and(|s| s.success())
    }

    /// Waits for the launch to end by itself; panics after `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let c = self.child.as_mut().unwrap();
        let t = Instant::now();
        while t.elapsed() < timeout {
            if let Ok(Some(s)) = c.try_wait() {
                // Anything of its group still there (a node that ignored
                // roslaunch's shutdown) goes with it.
                kill_group(c.id());
                self.child = None;
                return s;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        panic!("roslaunch did not end within {timeout:?}:\n{}", self.log());
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            interrupt(&mut c, Duration::from_secs(10));
        }
        self.end_nodes();
    }
}

/// A system clock that can be stepped for the nodes it is given to:
/// libfaketime (Debian's libfaketime) preloaded into each node through the
/// launch files' `launch_prefix`, CLOCK_REALTIME offset by what the file
/// says, re-read each second, CLOCK_MONOTONIC left alone as a stepped host
/// clock leaves it. roslaunch and the master stay on the true clock:
/// libfaketime with the monotonic clock excluded breaks Python 3.11's
/// `time.sleep` (EINVAL; libfaketime issue #426).
#[derive(Debug)]
pub struct SteppedClock {
    file: PathBuf,
}

impl SteppedClock {
    pub fn new(dir: &Path) -> SteppedClock {
        let file = dir.join("faketime");
        std::fs::write(&file, "+0\n").unwrap();
        SteppedClock { file }
    }

    /// The environment for roslaunch (its nodes inherit it).
    pub fn env(&self) -> Vec<(String, String)> {
        [
            ("FAKETIME_TIMESTAMP_FILE", self.file.display().to_string()),
            ("FAKETIME_CACHE_DURATION", "1".into()),
            ("FAKETIME_DONT_FAKE_MONOTONIC", "1".into()),
        ]
        .map(|(k, v)| (k.to_string(), v))
        .to_vec()
    }

    /// The launch argument that preloads libfaketime into each node.
    pub fn launch_arg(&self) -> String {
        let lib = [
            "/usr/lib/x86_64-linux-gnu",
            "/usr/lib/aarch64-linux-gnu",
            "/usr/lib",
        ]
        .iter()
        .map(|d| Path::new(d).join("faketime/libfaketime.so.1"))
        .find(|p| p.is_file())
        .expect("libfaketime.so.1 not found: run scripts/test-all, which installs libfaketime");
        format!("launch_prefix:=env LD_PRELOAD={}", lib.display())
    }

    /// Sets the clock `offset_s` from the true time (a step, seen within 1 s).
    pub fn set_offset(&self, offset_s: i32) {
        std::fs::write(&self.file, format!("{offset_s:+}\n")).unwrap();
    }
}

pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The messages on `topic` of an MCAP file.
pub fn mcap_messages(path: &Path, topic: &str) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| m.data.into_owned())
        .collect()
}

/// The texts of an MCAP file's `/tether_team/events` (std_msgs/String:
/// the text's length, then the text).
pub fn mcap_events(path: &Path) -> Vec<String> {
    mcap_messages(path, "/tether_team/events")
        .iter()
        .map(|b| String::from_utf8_lossy(b.get(4..).unwrap_or_default()).into_owned())
        .collect()
}

/// Seconds since the Unix epoch (the vehicle's records use it).
pub fn wall_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}
