//! kill -9 at scale: a random process of a real-time run, at a random moment, many times.
//!
//! `cargo bench --bench chaos` (`CABLEARM_CHAOS_KILLS`, default 120; `CABLEARM_CHAOS_SEED` repeats
//! a run). Each round launches the default mission in real time with its recording and one extra
//! `cablearm monitor --record` attached, waits until both files hold messages, sleeps a random
//! 0–4 s, and kills one of: the planner, the decoupler, the drives, the launcher's recorder, the
//! launcher itself, the extra monitor (in turn, so each is hit as often). Then it measures:
//!
//! - the reaction: from the kill until the launcher has exited with every child reaped (a child
//!   killed), or until every child has exited (the launcher killed: its children stop on their
//!   parent-death signal, and whoever adopts them reaps them); the extra monitor's death is no
//!   concern of the set's, which runs on;
//! - what is left: processes of the run, and files of the run (its bus prefix or its id in the
//!   names under `/dev/shm`), right after, and after what the next launch does first (the sweep
//!   of dead runs, the registry's pruning);
//! - what the recording lost before the kill: the recording that lost its writer is recovered
//!   (`cablearm recover`), the others must be complete; the loss is the kill's wall time minus
//!   the last message's receive time;
//! - that the next launch starts: each round is the next launch of the one before, and a last
//!   short lockstep launch ends the benchmark.
//!
//! It prints a Markdown table per victim for BENCHMARKS.md.

mod common;
use common::{children, env_or, load_average, machine, wall_ns};

use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");
const VICTIMS: [&str; 6] = [
    "planner",
    "decoupler",
    "driver-sim",
    "monitor",
    "launcher",
    "extra monitor",
];
const SET: [&str; 4] = ["planner", "decoupler", "driver-sim", "monitor"];
const KILLS: usize = 120;

fn kill9(pid: u32) {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGKILL,
    );
}

fn interrupt(pid: u32) {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGINT,
    );
}

/// Messages mcap's own reader yields before it stops (the chunks closed so far).
fn in_closed_chunks(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap_or_default();
    if bytes.is_empty() {
        return 0;
    }
    mcap::io::MessageReader::new_with_options(
        &bytes[..],
        mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true),
    )
    .map_while(Result::ok)
    .count()
}

/// Whether process `pid` has exited: gone, or a zombie. A killed launcher's children are
/// reaped by whoever adopts them (init, in a container a process of its own), which may take
/// its time; that they have stopped is what counts.
fn exited(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z')),
    }
}

/// Waits (bounded) until `ok`; whether it came.
fn until(limit: Duration, mut ok: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while !ok() {
        if t0.elapsed() > limit {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    true
}

/// Files whose names carry the run (its bus prefix or its id), anywhere under `/dev/shm`.
fn files_of(run: &str) -> Vec<PathBuf> {
    let prefix = bus::run_prefix(run);
    let mut out = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    while let Some(d) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(p);
            } else if name.contains(&prefix) || name == run {
                out.push(p);
            }
        }
    }
    out
}

/// The last receive time in a recording that closed cleanly (`None` if it did not), or after
/// `cablearm recover` of one whose writer was killed; with whether it had to be recovered.
fn last_log_time(path: &Path, recover: bool) -> Result<(u64, bool), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let closed = mcap::Summary::read(&bytes).ok().flatten().is_some();
    let (bytes, recovered) = if closed {
        (bytes, false)
    } else if recover {
        let out = path.with_extension("recovered.mcap");
        let r = Command::new(CABLEARM)
            .args(["recover"])
            .arg(path)
            .arg(&out)
            .output()
            .map_err(|e| e.to_string())?;
        if !r.status.success() {
            return Err(format!(
                "recover failed: {}",
                String::from_utf8_lossy(&r.stderr).trim()
            ));
        }
        (std::fs::read(&out).map_err(|e| e.to_string())?, true)
    } else {
        return Err(format!("{} was not closed", path.display()));
    };
    let last = mcap::MessageStream::new(&bytes)
        .map_err(|e| e.to_string())?
        .map(|m| m.map(|m| m.log_time))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("the file does not read: {e}"))?
        .into_iter()
        .max()
        .unwrap_or(0);
    Ok((last, recovered))
}

#[derive(Default)]
struct Outcome {
    kills: usize,
    reaction_ms: Vec<f64>,
    loss_ms: Vec<f64>,
    recovered: usize,
    left_after: usize,
    left_after_sweep: usize,
    /// What was left right after, the run's prefix and id written as `<prefix>` and `<run>`.
    left_names: std::collections::BTreeSet<String>,
    failures: Vec<String>,
}

fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * p).round() as usize]
}

/// A round's set, running: the launcher, its four children and the extra monitor.
struct Set {
    launch: Child,
    /// The launcher's process id.
    lp: u32,
    /// The launcher's children, with the subcommand each runs.
    kids: Vec<(u32, String)>,
    extra: Child,
}

/// One round: launch, attach, wait, kill `victim`, judge.
fn round(i: usize, victim: &str, after: Duration, out: &mut Outcome) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("cablearm-chaos-{}-{i}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let run = format!("chaos-{}-{i}", std::process::id());
    let record = dir.join("run.mcap");
    let extra_record = dir.join("extra.mcap");
    let mut set = start(&run, &record, &extra_record)?;
    std::thread::sleep(after);
    let pid_of = |name: &str| set.kids.iter().find(|(_, k)| k == name).map(|(p, _)| *p);
    let target = match victim {
        "launcher" => set.lp,
        "extra monitor" => set.extra.id(),
        name => pid_of(name).ok_or_else(|| format!("no {name}"))?,
    };
    let mut pids: Vec<u32> = set.kids.iter().map(|(p, _)| *p).collect();
    pids.push(set.lp);
    let wall_kill = wall_ns();
    let t_kill = Instant::now();
    kill9(target);
    react(i, victim, &mut set, t_kill, out)?;
    if victim != "extra monitor" {
        interrupt(set.extra.id());
        let _ = set.extra.wait();
    }
    pids.push(set.extra.id());
    count_left(i, &run, &pids, out);
    // The recording that lost its writer is recovered; the others closed.
    let (file, killed_writer) = match victim {
        "monitor" => (&record, true),
        "extra monitor" => (&extra_record, true),
        _ => (&record, false),
    };
    let (last, recovered) = last_log_time(file, killed_writer)?;
    if killed_writer || victim == "launcher" {
        out.loss_ms
            .push(wall_kill.saturating_sub(last) as f64 * 1e-6);
    }
    out.recovered += usize::from(recovered);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// Launches run `run` recording to `record`, attaches the extra monitor recording to
/// `extra_record` once the whole set runs, and waits until both files hold messages.
fn start(run: &str, record: &Path, extra_record: &Path) -> Result<Set, String> {
    let mut launch = Command::new(CABLEARM)
        .args(["launch", "--run", run, "--record"])
        .arg(record)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let lp = launch.id();
    let started = until(Duration::from_secs(60), || {
        let kids = children(lp);
        SET.iter().all(|n| kids.iter().any(|(_, k)| k == n))
    });
    if !started {
        kill9(lp);
        let _ = launch.wait();
        return Err("the set did not start (the next launch after a kill)".into());
    }
    let kids = children(lp);
    let extra: Child = Command::new(CABLEARM)
        .args(["monitor", "--run", run, "--headless", "--record"])
        .arg(extra_record)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let recording = until(Duration::from_secs(30), || {
        in_closed_chunks(record) > 0 && in_closed_chunks(extra_record) > 0
    });
    if !recording {
        return Err("the recordings never had messages".into());
    }
    Ok(Set {
        launch,
        lp,
        kids,
        extra,
    })
}

/// Waits for the set's reaction to the kill of `victim` at `t_kill` and notes it: the
/// launcher's exit, or, the launcher killed, its children's; the extra monitor killed, the set
/// runs on and is stopped.
fn react(
    i: usize,
    victim: &str,
    set: &mut Set,
    t_kill: Instant,
    out: &mut Outcome,
) -> Result<(), String> {
    let bound = Duration::from_secs(10);
    match victim {
        "launcher" => {
            let _ = set.launch.wait();
            let all = until(bound, || set.kids.iter().all(|(p, _)| exited(*p)));
            if !all {
                out.failures
                    .push(format!("round {i}: children outlived the launcher"));
            }
            out.reaction_ms.push(t_kill.elapsed().as_secs_f64() * 1e3);
        }
        "extra monitor" => {
            let _ = set.extra.wait();
            // The set runs on: stop it.
            interrupt(set.lp);
            let _ = set.launch.wait();
        }
        _ => {
            let mut exited = false;
            let t = Instant::now();
            while t.elapsed() < bound {
                if set.launch.try_wait().map_err(|e| e.to_string())?.is_some() {
                    exited = true;
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            out.reaction_ms.push(t_kill.elapsed().as_secs_f64() * 1e3);
            if !exited {
                kill9(set.lp);
                let _ = set.launch.wait();
                out.failures
                    .push(format!("round {i}: the launcher did not exit in 10 s"));
            }
        }
    }
    Ok(())
}

/// Counts what the round left of run `run`: processes of `pids` still there, and its files
/// right after and after what the next launch does first (the sweep, the registry's pruning).
fn count_left(i: usize, run: &str, pids: &[u32], out: &mut Outcome) {
    until(Duration::from_secs(5), || pids.iter().all(|p| exited(*p)));
    let alive = pids.iter().filter(|p| !exited(**p)).count();
    let left = files_of(run);
    out.left_after += alive + left.len();
    let prefix = bus::run_prefix(run);
    for p in &left {
        let name = p.display().to_string();
        out.left_names
            .insert(name.replace(&prefix, "<prefix>").replace(run, "<run>"));
    }
    if alive > 0 {
        out.left_names.insert(format!("{alive} processes"));
    }
    // What the next launch does before anything else.
    let _ = bus::sweep_dead_runs();
    let _ = bus::runs::active_runs();
    let still = files_of(run);
    out.left_after_sweep += still.len();
    if !still.is_empty() {
        out.failures.push(format!("round {i}: left {still:?}"));
    }
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let kills: usize = env_or("CABLEARM_CHAOS_KILLS", KILLS);
    let seed: u64 = env_or("CABLEARM_CHAOS_SEED", wall_ns());
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    println!("# kill -9 at scale, {}", machine());
    println!(
        "\n{kills} kills, seed {seed}, load average at the start {}\n",
        load_average()
    );
    let mut outcomes: BTreeMap<&str, Outcome> = BTreeMap::new();
    let t0 = Instant::now();
    for i in 0..kills {
        let victim = VICTIMS[i % VICTIMS.len()];
        let after = Duration::from_millis(rng.random_range(0..4000));
        let o = outcomes.entry(victim).or_default();
        o.kills += 1;
        if let Err(e) = round(i, victim, after, o) {
            o.failures.push(format!("round {i}: {e}"));
        }
        eprintln!(
            "round {i}: {victim} killed {} ms in ({:.0} s so far)",
            after.as_millis(),
            t0.elapsed().as_secs_f64()
        );
    }
    let last = last_launch();
    print_table(&outcomes);
    print_summary(&outcomes, &last);
}

/// A short lockstep launch after all the kills, which must need no cleanup.
fn last_launch() -> std::process::Output {
    let dir = std::env::temp_dir().join(format!("cablearm-chaos-{}-last", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scenario = dir.join("short.toml");
    // 2 s along a 3° arc, as the default mission lifts off.
    std::fs::write(
        &scenario,
        "[[mission.segments]]\nkind = \"arc\"\nvia_mm = [1999.726, 14.808, 14.808]\nto_mm = [1998.904, 29.606, 29.606]\nduration_s = 2\n",
    )
    .expect("scenario");
    let last = Command::new(CABLEARM)
        .args(["launch", "--lockstep", "--scenario"])
        .arg(&scenario)
        .arg("--record")
        .arg(dir.join("last.mcap"))
        .output()
        .expect("launch");
    let _ = std::fs::remove_dir_all(&dir);
    last
}

/// The table of BENCHMARKS.md: a row per victim.
fn print_table(outcomes: &BTreeMap<&str, Outcome>) {
    println!("| killed | kills | reaction p50 ms | p99 ms | max ms | loss before the kill, p99 ms | max ms | recovered | left right after | left after the next launch's sweep | failures |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let fmt = |x: f64| {
        if x.is_nan() {
            "–".to_string()
        } else {
            format!("{x:.0}")
        }
    };
    for v in VICTIMS {
        let Some(o) = outcomes.get(v) else { continue };
        println!(
            "| {v} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            o.kills,
            fmt(percentile(&o.reaction_ms, 0.5)),
            fmt(percentile(&o.reaction_ms, 0.99)),
            fmt(percentile(&o.reaction_ms, 1.0)),
            fmt(percentile(&o.loss_ms, 0.99)),
            fmt(percentile(&o.loss_ms, 1.0)),
            o.recovered,
            o.left_after,
            o.left_after_sweep,
            o.failures.len()
        );
    }
}

/// All kills against the goals, how the launch after them went, then what each victim's
/// rounds left and their failures.
fn print_summary(outcomes: &BTreeMap<&str, Outcome>, last: &std::process::Output) {
    let mut all_reaction = Vec::new();
    let mut all_loss = Vec::new();
    for v in VICTIMS {
        let Some(o) = outcomes.get(v) else { continue };
        all_reaction.extend(&o.reaction_ms);
        all_loss.extend(&o.loss_ms);
    }
    println!(
        "\nAll kills: reaction p99 {:.0} ms, max {:.0} ms (goal 200); loss p99 {:.0} ms, max {:.0} ms (goal 1000). The launch after them all: {}.",
        percentile(&all_reaction, 0.99),
        percentile(&all_reaction, 1.0),
        percentile(&all_loss, 0.99),
        percentile(&all_loss, 1.0),
        if last.status.success() {
            "clean".to_string()
        } else {
            format!("FAILED: {}", String::from_utf8_lossy(&last.stderr).trim())
        }
    );
    for (v, o) in outcomes {
        if !o.left_names.is_empty() {
            let names: Vec<&str> = o.left_names.iter().map(String::as_str).collect();
            println!("- {v}: left right after: {}", names.join(", "));
        }
        for f in &o.failures {
            println!("- {v}: {f}");
        }
    }
}
