//! Hostile input, class by class, through the real binary: every refusal is exit code 2 and one
//! line naming the key or flag, never a panic, an abort, a hang or an allocation the machine
//! cannot make. (Scenario files and rates of `plan` are also in `plan_cli.rs`.)

mod common;

use common::{cablearm, refused};
use std::path::PathBuf;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-hostile-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Rates: out of range, too small to be a control rate, or not a whole number of nanoseconds a
/// period; for planning and for launching alike.
#[test]
fn rates_that_no_control_loop_can_have_are_refused() {
    for cmd in [&["plan"][..], &["launch", "--lockstep"][..]] {
        for rate in ["1e9", "1e-9", "20000", "0.5"] {
            let args = [cmd, &["--rate", rate]].concat();
            refused(&args, &["--rate", "from 1 to 10000"]);
        }
        // 3 Hz is a period of 333333333.333 ns: the stamps could not be exact.
        let args = [cmd, &["--rate", "3"]].concat();
        refused(&args, &["--rate 3", "whole number of nanoseconds"]);
    }
}

/// Durations: a segment of a day, or of 1e15 s, is refused naming its key; a mission whose ticks
/// would not fit in memory is refused naming the rate and the limit, before any is held.
#[test]
fn missions_too_long_to_hold_are_refused_up_front() {
    let dir = temp_dir("long");
    for (name, text, needles) in [
        (
            "circle.toml",
            "[mission]\ncircle_s = 1e12\n",
            &["mission.circle_s", "3600"][..],
        ),
        (
            "segment.toml",
            "[[mission.segments]]\nkind = \"line\"\nto_mm = [1990, 0, 100]\nduration_s = 1e15\n",
            &["mission.segments[0].duration_s", "3600"][..],
        ),
        (
            "ticks.toml",
            "[[mission.segments]]\nkind = \"line\"\nto_mm = [1990, 0, 100]\nduration_s = 3000\n",
            &["3000001 ticks", "1000000", "--rate"][..],
        ),
    ] {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        refused(&["plan", "--scenario", file.to_str().unwrap()], needles);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Run ids name files and shared-memory segments: only letters, digits, '-' and '_'.
#[test]
fn run_ids_outside_the_safe_set_are_refused() {
    for id in ["../../x", "a/b", "", "x y", "ü"] {
        refused(&["launch", "--run", id], &["--run"]);
        refused(&["monitor", "--run", id, "--headless"], &["--run"]);
    }
    let long = "r".repeat(65);
    refused(&["monitor", "--run", &long], &["--run", "64"]);
}

/// A monitor named to a run that is not there says so, names the active runs, and does not
/// attach to nothing.
#[test]
fn a_monitor_of_a_run_that_is_not_active_says_so() {
    refused(
        &["monitor", "--run", "no-such-run", "--headless"],
        &["\"no-such-run\" is not active", "--wait"],
    );
}

/// Outputs: an output is renamed over its path only when that is a regular file; a device node
/// or a named pipe is refused and left as it was. The nodes are the test's own (a broken check
/// must not replace the machine's `/dev/null`): a named pipe always, a character device with
/// `/dev/null`'s numbers where `mknod` is permitted (as root).
#[test]
fn an_output_onto_a_device_is_refused_and_the_device_left_alone() {
    use std::os::unix::fs::FileTypeExt;
    let dir = temp_dir("device");
    let input = common::record_short(&dir, "device");
    let made = |args: &[&str]| {
        std::process::Command::new(args[0])
            .args(&args[1..])
            .status()
            .is_ok_and(|s| s.success())
    };
    let fifo = dir.join("pipe.mcap");
    assert!(made(&["mkfifo", fifo.to_str().unwrap()]), "mkfifo");
    let dev = dir.join("null.mcap");
    let mut nodes = vec![(fifo, "a named pipe")];
    if made(&["mknod", dev.to_str().unwrap(), "c", "1", "3"]) {
        nodes.push((dev, "a character device"));
    }
    for (node, kind) in &nodes {
        let path = node.to_str().unwrap();
        refused(
            &["recover", input.to_str().unwrap(), path],
            &[path, kind, "not a regular file"],
        );
        let t = std::fs::symlink_metadata(node).unwrap().file_type();
        assert!(t.is_fifo() || t.is_char_device(), "{path} was replaced");
    }
    // A directory, and a symbolic link (renaming over it would replace the link).
    refused(
        &["recover", input.to_str().unwrap(), dir.to_str().unwrap()],
        &["a directory"],
    );
    let other = dir.join("other.mcap");
    std::fs::write(&other, b"someone else's").unwrap();
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(&other, &link).unwrap();
    refused(
        &["recover", input.to_str().unwrap(), link.to_str().unwrap()],
        &["a symbolic link"],
    );
    assert_eq!(std::fs::read(&other).unwrap(), b"someone else's");
    // A regular file is replaced.
    let out = dir.join("fixed.mcap");
    std::fs::write(&out, b"old").unwrap();
    let r = cablearm(&["recover", input.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(std::fs::metadata(&out).unwrap().len() > 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Files: a device that never ends, a directory, bytes that are not text, a file that is not
/// there; for every subcommand that reads a file, by its flag.
#[test]
fn input_files_that_are_not_what_they_claim_are_refused() {
    let dir = temp_dir("files");
    let binary = dir.join("binary.toml");
    std::fs::write(&binary, [0xff_u8, 0xfe, 0x00, 0x80]).unwrap();
    let missing = dir.join("missing.toml");
    let d = dir.to_str().unwrap();
    let angles = ["--angles-deg", &common::list(&[0.0; 20])].map(str::to_string);
    for (bad, needle) in [
        ("/dev/zero", "more than 1048576 bytes"),
        (d, "directory"),
        (binary.to_str().unwrap(), "not UTF-8"),
        (missing.to_str().unwrap(), "No such file"),
    ] {
        let kin: Vec<&str> = ["kin", &angles[0], &angles[1], "--params", bad].to_vec();
        refused(&kin, &["--params", needle]);
        refused(&["plan", "--scenario", bad], &["--scenario", needle]);
        refused(&["launch", "--scenario", bad], &["--scenario", needle]);
        refused(
            &["monitor", "--headless", "--scenario", bad],
            &["--scenario", needle],
        );
        let meta = format!("notes={bad}");
        refused(
            &["monitor", "--headless", "--meta-file", &meta],
            &["--meta-file", needle],
        );
    }
    // Recordings: what is not an MCAP file is refused by what reads one.
    for bad in ["/dev/zero", binary.to_str().unwrap()] {
        refused(&["analyze", bad], &[bad, "not an MCAP file"]);
        let out = dir.join("out.mcap");
        refused(
            &["recover", bad, out.to_str().unwrap()],
            &[bad, "not an MCAP file"],
        );
        assert!(!out.exists(), "recover left an output for {bad}");
    }
    refused(&["analyze", d], &[d]);
    std::fs::remove_dir_all(&dir).unwrap();
}
