//! Real-time scheduling of a real-time run, read back from `/proc` of the real processes: the
//! control path under SCHED_FIFO at the scenario's priorities with its memory locked; the
//! recorder's reader at the normal priority while it keeps up and at its SCHED_FIFO priority
//! once held back, its memory locked; the file writer at the lowest normal priority while it
//! keeps up; a stated fallback where the system does not permit it; nothing asked for in
//! lockstep or with `--no-realtime`.

mod common;
use common::{cablearm, children_named, json, refused, SHORT};

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A thread's policy, real-time priority and nice value.
type Sched = (u32, u32, i64);
const SCHED_FIFO: u32 = 1;
const SCHED_OTHER: u32 = 0;

/// A fresh directory of the test's own, removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(tag: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("cablearm-rt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

/// Policy (without the reset-on-fork flag), real-time priority and nice value of thread `tid`
/// of process `pid` (`/proc/…/stat` fields 41, 40 and 19).
fn scheduling(pid: u32, tid: u32) -> Option<Sched> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/stat")).ok()?;
    let f: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    Some((
        f.get(38)?.parse::<u32>().ok()? & !0x4000_0000,
        f.get(37)?.parse().ok()?,
        f.get(16)?.parse().ok()?,
    ))
}

/// The threads of `pid` by name.
fn threads(pid: u32) -> Vec<(u32, String)> {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .map(|d| {
            d.filter_map(|e| {
                let tid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
                let name = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/comm")).ok()?;
                Some((tid, name.trim_end().to_string()))
            })
            .collect()
        })
        .unwrap_or_default()
}

/// Whether process `pid` has the wake-up latency file open: its hold on the processors' idle
/// states.
fn holds_cpu_latency(pid: u32) -> bool {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|fds| {
            fds.flatten().any(|fd| {
                std::fs::read_link(fd.path())
                    .is_ok_and(|t| t.as_os_str() == realtime::CPU_LATENCY_FILE)
            })
        })
        .unwrap_or(false)
}

/// The launcher's stderr up to and including its `scheduling:` line.
fn until_scheduling_line(child: &mut Child) -> String {
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut said = Vec::new();
    for line in std::io::BufRead::lines(stderr) {
        let line = line.unwrap();
        let done = line.contains("scheduling:");
        said.push(line);
        if done {
            break;
        }
    }
    said.join("\n")
}

/// Stops the launch with SIGINT and waits for it.
fn interrupt(child: Child) -> Output {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    finish(child)
}

/// Locked memory of `pid`, kB (`VmLck`).
fn locked_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmLck:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Whether this machine lets a thread of this test process take SCHED_FIFO at `priority`.
fn fifo_permitted(priority: i32) -> bool {
    std::thread::spawn(move || {
        let out = realtime::enter("probe", priority, false);
        realtime::leave(0);
        out.is_realtime()
    })
    .join()
    .unwrap()
}

/// Starts `cablearm launch` in real time on `scenario` (TOML) with `extra` flags; stderr piped.
/// Its files are in the directory returned, the recording as `run.mcap`.
fn launch(tag: &str, scenario: &str, extra: &[&str], restricted: bool) -> (Child, Scratch) {
    let dir = scratch(tag);
    let file = dir.0.join("scenario.toml");
    std::fs::write(&file, scenario).unwrap();
    let record = dir.0.join("run.mcap");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_cablearm"));
    cmd.args([
        "launch",
        "--run",
        &format!("rt-{tag}-{}", std::process::id()),
    ])
    .arg("--scenario")
    .arg(&file)
    .arg("--record")
    .arg(&record)
    .args(extra)
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    if restricted {
        // SAFETY: between fork and exec only async-signal-safe calls on plain integers.
        unsafe { cmd.pre_exec(restrict) };
    }
    (cmd.spawn().expect("launch"), dir)
}

/// What an unprivileged user has: no SCHED_FIFO (`RLIMIT_RTPRIO` 0) and a 64 KiB lock limit;
/// as root also without `CAP_SYS_NICE` and `CAP_IPC_LOCK`, dropped from the bounding set so
/// neither this process after exec nor any child has them.
fn restrict() -> std::io::Result<()> {
    const CAP_IPC_LOCK: libc::c_ulong = 14;
    const CAP_SYS_NICE: libc::c_ulong = 23;
    // SAFETY: system calls on plain integers and a valid pointer to a local.
    unsafe {
        let none = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        let small = libc::rlimit {
            rlim_cur: 64 << 10,
            rlim_max: 64 << 10,
        };
        if libc::setrlimit(libc::RLIMIT_RTPRIO, &none) != 0
            || libc::setrlimit(libc::RLIMIT_MEMLOCK, &small) != 0
        {
            return Err(std::io::Error::last_os_error());
        }
        if libc::geteuid() == 0 {
            for cap in [CAP_SYS_NICE, CAP_IPC_LOCK] {
                if libc::prctl(libc::PR_CAPBSET_DROP, cap, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
        }
    }
    Ok(())
}

fn finish(child: Child) -> Output {
    child.wait_with_output().expect("launch ends")
}

/// The mission of [`SHORT`] stretched to `seconds`, at real-time priority `priority`.
fn scenario(seconds: u32, priority: i32) -> String {
    format!(
        "{}\n[realtime]\npriority = {priority}\n",
        SHORT.replace("duration_s = 2", &format!("duration_s = {seconds}"))
    )
}

#[test]
fn a_real_time_run_runs_its_control_path_under_sched_fifo_and_all_with_memory_locked() {
    if !fifo_permitted(50) {
        eprintln!("SCHED_FIFO is not permitted here: the fallback test covers this machine");
        return;
    }
    let (mut child, _dir) = launch("granted", &scenario(60, 50), &[], false);
    let launcher = child.id();
    let want = [
        ("driver-sim", 50),
        ("decoupler", 45),
        ("planner", 40),
        ("monitor", 30),
    ];
    // Bounded only against hanging: the planner asks once it has checked the mission.
    let deadline = Instant::now() + Duration::from_secs(60);
    let seen = loop {
        let found: Vec<Option<(u32, Sched)>> = want
            .iter()
            .map(|(name, _)| {
                let pid = *children_named(launcher, name).first()?;
                Some((pid, scheduling(pid, pid)?))
            })
            .collect();
        // The recorder's reader may be raised at the moment it is read: a sample reached it
        // late (the next test makes it so).
        let settled = found.iter().zip(&want).all(|(f, (name, p))| {
            f.is_some_and(|(pid, s)| {
                (s.0 == SCHED_FIFO && s.1 == *p)
                    || (*name == "monitor" && s.0 == SCHED_OTHER && locked_kb(pid) > 0)
            })
        });
        if settled || Instant::now() > deadline {
            break found;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the launch ended early"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    for (f, (name, priority)) in seen.iter().zip(&want) {
        let (pid, (policy, prio, _)) = f.unwrap_or_else(|| panic!("no {name} found"));
        if !(*name == "monitor" && policy == SCHED_OTHER) {
            assert_eq!(
                (policy, prio),
                (SCHED_FIFO, *priority),
                "{name}: policy and priority"
            );
        }
        assert!(locked_kb(pid) > 0, "{name}: no memory locked");
    }
    // The recorder's file writer keeps up, so it runs at the lowest normal priority (raised to
    // SCHED_FIFO 1 only while behind: the monitor's unit tests).
    let monitor = seen[3].unwrap().0;
    let writer = threads(monitor)
        .into_iter()
        .find(|(_, n)| n == "mcap-writer")
        .expect("the writer thread");
    assert_eq!(
        scheduling(monitor, writer.0),
        Some((SCHED_OTHER, 0, 19)),
        "the writer thread"
    );
    // The launcher says what each process runs under once all run as they asked.
    let said = until_scheduling_line(&mut child);
    // The control path holds the processors out of their idle states; the recorder need not.
    for (f, (name, _)) in seen.iter().zip(&want) {
        let pid = f.unwrap().0;
        assert_eq!(
            holds_cpu_latency(pid),
            *name != "monitor",
            "{name}: the hold"
        );
    }
    assert_eq!(realtime::cpu_latency_bound(), Some(0), "the bound in force");
    let out = interrupt(child);
    assert!(
        said.ends_with(
            "  scheduling: SCHED_FIFO, driver-sim 50, decoupler 45, recorder 30 when late, \
             planner 40; \
             idle states off (driver-sim, decoupler, planner hold /dev/cpu_dma_latency at 0 µs)"
        ),
        "the launcher does not say what each process runs under: {said}"
    );
    assert!(!said.contains("not granted"), "{said}");
    assert!(
        out.status.code().is_some(),
        "the launcher did not end by itself: {:?}",
        out.status
    );
}

/// Polls the main thread of `pid` until it runs under `policy` (checked every millisecond, at
/// most `within`); returns whether it did and the priority seen.
fn until_policy(pid: u32, policy: u32, within: Duration) -> Option<u32> {
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        match scheduling(pid, pid) {
            Some((p, prio, _)) if p == policy => return Some(prio),
            Some(_) => std::thread::sleep(Duration::from_millis(1)),
            None => return None,
        }
    }
    None
}

#[test]
fn the_recorder_held_back_is_raised_to_its_priority_and_lowered_once_in_time_again() {
    if !fifo_permitted(50) {
        eprintln!("SCHED_FIFO is not permitted here: the fallback test covers this machine");
        return;
    }
    let (mut child, dir) = launch("late", &scenario(60, 50), &[], false);
    let said = until_scheduling_line(&mut child);
    assert!(said.contains("recorder 30 when late"), "{said}");
    let recorder = *children_named(child.id(), "monitor")
        .first()
        .expect("the recorder");
    // Bounds against hanging only: a reader in time stays at the normal priority, and one held
    // back finds its samples late as soon as it runs again.
    let bound = Duration::from_secs(30);
    assert_eq!(
        until_policy(recorder, SCHED_OTHER, bound),
        Some(0),
        "the recorder keeping up runs at the normal priority"
    );
    // Held off every core, as a busy machine would hold it: its samples wait for it.
    let pid = nix::unistd::Pid::from_raw(recorder as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT).unwrap();
    let raised = until_policy(recorder, SCHED_FIFO, bound);
    let lowered = until_policy(recorder, SCHED_OTHER, bound);
    let out = interrupt(child);
    assert_eq!(raised, Some(30), "the recorder held back: not raised");
    assert_eq!(lowered, Some(0), "the recorder in time again: not lowered");
    assert!(out.status.code().is_some(), "{:?}", out.status);
    // 30 ms held back is well inside the readers' buffers: nothing is lost.
    let record = dir.0.join("run.mcap");
    let v = json(&cablearm(&["analyze", "--json", record.to_str().unwrap()]));
    for s in v["streams"].as_array().unwrap() {
        assert_eq!(s["gaps"]["from_seq"], 0, "{}", s["topic"]);
        assert_eq!(s["gaps"]["recorder"], 0, "{}", s["topic"]);
    }
}

#[test]
fn with_cpus_awake_off_no_process_holds_the_idle_states() {
    if !fifo_permitted(50) {
        eprintln!("SCHED_FIFO is not permitted here: the fallback test covers this machine");
        return;
    }
    let sc = format!("{}cpus_awake = false\n", scenario(60, 50));
    let (mut child, _dir) = launch("awake-off", &sc, &[], false);
    let launcher = child.id();
    let said = until_scheduling_line(&mut child);
    // Read while the run lives: every process is up once the line is said.
    let holds: Vec<(&str, Vec<bool>)> = ["driver-sim", "decoupler", "planner", "monitor"]
        .into_iter()
        .map(|name| {
            let pids = children_named(launcher, name);
            (name, pids.into_iter().map(holds_cpu_latency).collect())
        })
        .collect();
    let out = interrupt(child);
    assert!(
        said.ends_with("recorder 30 when late, planner 40"),
        "the launcher speaks of idle states it was not asked to change: {said}"
    );
    for (name, held) in holds {
        assert_eq!(
            held,
            [false],
            "{name}: one process, not holding the idle states"
        );
    }
    assert!(out.status.code().is_some(), "{:?}", out.status);
}

#[test]
fn where_real_time_is_not_permitted_each_process_warns_once_and_the_run_completes() {
    // Refused real time leaves the run at the normal priority, where a stall of a shared host
    // could end it in a protective stop: the limits that take one are widened, as this test is
    // about the warnings and the run completing.
    let (child, dir) = launch("refused", &common::short_live(), &[], true);
    let record = dir.0.join("run.mcap");
    let out = finish(child);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    for who in ["driver-sim", "decoupler", "planner", "recorder"] {
        let warnings = stderr
            .lines()
            .filter(|l| l.contains(&format!("{who}: real time not granted")))
            .collect::<Vec<_>>();
        assert_eq!(warnings.len(), 1, "{who}: {stderr}");
        // The recorder, which would take real time only when late, locks no memory where it
        // may not take it.
        assert!(
            warnings[0].contains("not permitted")
                && (who == "recorder" || warnings[0].contains("memory not locked")),
            "{who}: the warning does not say why: {}",
            warnings[0]
        );
    }
    assert!(
        stderr.contains("scheduling: normal, real time not permitted here"),
        "{stderr}"
    );
    let analysis = json(&cablearm(&["analyze", "--json", record.to_str().unwrap()]));
    assert_eq!(analysis["complete"], true, "the recording is not whole");
    assert!(analysis["protective_stop"].is_null(), "{analysis}");
}

#[test]
fn lockstep_and_no_realtime_runs_ask_for_no_real_time() {
    // Where it is not permitted a request would be warned of: no warning means none was made.
    for (tag, extra, line) in [
        (
            "flag",
            &["--no-realtime"][..],
            Some("scheduling: normal (--no-realtime)"),
        ),
        ("lockstep", &["--lockstep"][..], None),
    ] {
        let (child, _dir) = launch(tag, SHORT, extra, true);
        let out = finish(child);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{tag}: {stderr}");
        assert!(!stderr.contains("real time not granted"), "{tag}: {stderr}");
        match line {
            Some(l) => assert!(stderr.contains(l), "{tag}: {stderr}"),
            None => assert!(!stderr.contains("scheduling:"), "{tag}: {stderr}"),
        }
    }
    let off = format!("{SHORT}\n[realtime]\nenabled = false\n");
    let (child, _dir) = launch("key", &off, &[], true);
    let out = finish(child);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("real time not granted"), "{stderr}");
    assert!(
        stderr.contains("scheduling: normal ([realtime] enabled = false)"),
        "{stderr}"
    );
}

#[test]
fn a_priority_out_of_range_is_refused_naming_the_key() {
    let dir = scratch("priority");
    for p in [0, 20, 99, 1000] {
        let file = dir.0.join(format!("p{p}.toml"));
        std::fs::write(&file, format!("[realtime]\npriority = {p}\n")).unwrap();
        refused(
            &["plan", "--scenario", file.to_str().unwrap()],
            &["realtime.priority", &p.to_string()],
        );
    }
    refused(
        &["monitor", "--run", "x", "--realtime", "99"],
        &["--realtime", "99"],
    );
}
