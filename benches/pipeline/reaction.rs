//! The launcher's reaction to a killed child.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{children, gone};
use crate::{temp_dir, CABLEARM};

pub(crate) fn reaction() {
    println!("\n## The launcher's reaction to kill -9 of a child (real time)\n");
    println!("| killed | first other child stopped and reaped ms | launcher exited ms |");
    println!("|---|---|---|");
    for victim in ["planner", "decoupler", "driver-sim", "monitor"] {
        let dir = temp_dir(&format!("kill-{victim}"));
        let mut launch = Command::new(CABLEARM)
            .arg("launch")
            .arg("--record")
            .arg(dir.join("run.mcap"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("launch");
        let t0 = Instant::now();
        let mut kids = Vec::new();
        // All four by name (a child caught between fork and exec still has the launcher's).
        let names = ["planner", "decoupler", "driver-sim", "monitor"];
        while !names.iter().all(|n| kids.iter().any(|(_, k)| k == n)) {
            if let Some(status) = launch.try_wait().expect("wait") {
                panic!("the launch ended ({status}) before the whole set ran");
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the set did not start"
            );
            std::thread::sleep(Duration::from_millis(5));
            kids = children(launch.id());
        }
        // Let the mission run a little.
        std::thread::sleep(Duration::from_secs(2));
        let (pid, _) = kids
            .iter()
            .find(|(_, n)| n == victim)
            .cloned()
            .expect("victim");
        let others: Vec<u32> = kids
            .iter()
            .filter(|(_, n)| n != victim)
            .map(|(p, _)| *p)
            .collect();
        let killed = Instant::now();
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid as i32),
            nix::sys::signal::Signal::SIGKILL,
        )
        .expect("kill");
        let mut first = None;
        let exited = loop {
            if first.is_none() && others.iter().any(|p| gone(*p)) {
                first = Some(killed.elapsed());
            }
            if let Some(status) = launch.try_wait().expect("wait") {
                assert!(!status.success(), "the launcher exited 0 after a kill");
                break killed.elapsed();
            }
            std::thread::sleep(Duration::from_micros(500));
        };
        let first = first.unwrap_or(exited);
        println!(
            "| {victim} | {:.1} | {:.1} |",
            first.as_secs_f64() * 1e3,
            exited.as_secs_f64() * 1e3
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
