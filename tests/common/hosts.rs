//! Two hosts on one machine, for tests and benchmarks of what crosses a network: two Linux
//! network namespaces joined by a veth pair, each with a mount namespace of its own that has a
//! private tmpfs on `/dev/shm` and `/tmp`, so no shared memory and no run registry crosses
//! between them, while the processes of one host share theirs. Needs root; making them fails
//! loudly, saying why.

use std::collections::HashMap;
use std::io::BufRead;
use std::process::{Child, Command, Output, Stdio};

/// Two network namespaces joined by a veth pair, each with its mount namespace held by a
/// process; all removed when dropped.
pub struct Hosts {
    /// Host A's namespace.
    pub a: String,
    /// Host B's namespace.
    pub b: String,
    veth_a: String,
    /// Host A's address.
    pub addr_a: String,
    /// Each host's holder of its mount namespace, by network namespace.
    holders: HashMap<String, Child>,
}

/// Mounts a host's private `/dev/shm` and `/tmp`, says `ready` and holds them. The build's
/// directories stay visible where they are, even under `/tmp` (a checkout there): they are
/// bound back into the private `/tmp`, as a home shared by two hosts would be.
const HOLD: &str = r#"set -e
mount -t tmpfs tmpfs /dev/shm
i=0
for k in $CABLEARM_HOST_KEEP; do
    case "$k" in /tmp/*)
        mkdir -p /dev/shm/.keep$i && mount --bind "$k" /dev/shm/.keep$i
        i=$((i+1));;
    esac
done
mount -t tmpfs tmpfs /tmp
i=0
for k in $CABLEARM_HOST_KEEP; do
    case "$k" in /tmp/*)
        mkdir -p "$k" && mount --move /dev/shm/.keep$i "$k" && rmdir /dev/shm/.keep$i
        i=$((i+1));;
    esac
done
echo ready
exec sleep infinity"#;

/// Starts the holder of host `ns`'s mount namespace and waits until it is made.
fn hold(ns: &str) -> Child {
    let dir = |p: std::path::PathBuf| {
        p.parent()
            .map(|d| d.display().to_string())
            .unwrap_or_default()
    };
    let keep = [
        env!("CARGO_MANIFEST_DIR").to_string(),
        env!("CARGO_TARGET_TMPDIR").to_string(),
        dir(env!("CARGO_BIN_EXE_cablearm").into()),
        dir(std::env::current_exe().unwrap_or_default()),
    ]
    .join(" ");
    let mut child = Command::new("ip")
        .args([
            "netns",
            "exec",
            ns,
            "unshare",
            "--mount",
            "--propagation",
            "private",
        ])
        .args(["sh", "-c", HOLD])
        .env("CABLEARM_HOST_KEEP", keep)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start host {ns}'s mount namespace: {e}"));
    let mut line = String::new();
    let out = child.stdout.take().expect("piped");
    let _ = std::io::BufReader::new(out).read_line(&mut line);
    assert_eq!(
        line.trim(),
        "ready",
        "host {ns}'s private /dev/shm and /tmp could not be mounted (needs root, util-linux)"
    );
    child
}

fn ip(args: &[&str]) -> Output {
    Command::new("ip")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run `ip` (iproute2): {e}"))
}

fn must(args: &[&str]) {
    let out = ip(args);
    assert!(
        out.status.success(),
        "`ip {}` failed: {}; these tests make two hosts out of network namespaces and need \
         root (CAP_SYS_ADMIN, CAP_NET_ADMIN)",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

impl Hosts {
    /// Hosts `10.<k>.<j>.1` (A) and `.2` (B), named after this process and `tag`.
    pub fn new(tag: u8) -> Hosts {
        let id = std::process::id();
        let (a, b) = (format!("cab{id}{tag}a"), format!("cab{id}{tag}b"));
        let (veth_a, veth_b) = (format!("ca{id}{tag}"), format!("cb{id}{tag}"));
        let net = format!("10.{}.{}", 100 + tag, (id % 250) as u8);
        let mut hosts = Hosts {
            a: a.clone(),
            b: b.clone(),
            veth_a: veth_a.clone(),
            addr_a: format!("{net}.1"),
            holders: HashMap::new(),
        };
        must(&["netns", "add", &a]);
        must(&["netns", "add", &b]);
        must(&[
            "link", "add", &veth_a, "netns", &a, "type", "veth", "peer", "name", &veth_b, "netns",
            &b,
        ]);
        for (ns, dev, addr) in [(&a, &veth_a, 1), (&b, &veth_b, 2)] {
            must(&[
                "-n",
                ns,
                "addr",
                "add",
                &format!("{net}.{addr}/24"),
                "dev",
                dev,
            ]);
            must(&["-n", ns, "link", "set", dev, "up"]);
            must(&["-n", ns, "link", "set", "lo", "up"]);
        }
        for ns in [&a, &b] {
            hosts.holders.insert(ns.to_string(), hold(ns));
        }
        hosts
    }

    /// `cablearm args` on host `ns` ([`Hosts::on`]).
    pub fn cablearm(&self, ns: &str, args: &[&str]) -> Command {
        self.on(ns, env!("CARGO_BIN_EXE_cablearm"), args)
    }

    /// `program args` on host `ns`: in its network namespace and its mount namespace, with the
    /// private `/dev/shm` and `/tmp` every process of that host shares. What the bus keeps in
    /// `/tmp` (iceoryx2's files, the run registry) is each host's own. The process started is
    /// the program itself (`nsenter` execs it).
    pub fn on(&self, ns: &str, program: &str, args: &[&str]) -> Command {
        let holder = self.holders[ns].id().to_string();
        let mut c = Command::new("nsenter");
        c.args(["-t", &holder, "-m", "-n", "--", program])
            .args(args);
        c
    }

    /// `cablearm monitor --connect` on host B to host A's bridge ([`Hosts::endpoint`]), waiting
    /// for its run, headless, recording to `record` and leaving its summary in `summary`.
    pub fn remote_monitor(&self, record: &std::path::Path, summary: &std::path::Path) -> Command {
        let endpoint = self.endpoint();
        let (record, summary) = (record.display().to_string(), summary.display().to_string());
        let args = [
            "monitor",
            "--connect",
            &endpoint,
            "--wait",
            "--headless",
            "--record",
            &record,
            "--summary",
            &summary,
        ];
        self.cablearm(&self.b, &args)
    }

    /// The link between them down (`false`) or up.
    pub fn link(&self, up: bool) {
        must(&[
            "-n",
            &self.a,
            "link",
            "set",
            &self.veth_a,
            if up { "up" } else { "down" },
        ]);
    }

    /// Host A's bridge endpoint, port 7447.
    pub fn endpoint(&self) -> String {
        format!("tcp/{}:7447", self.addr_a)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for holder in self.holders.values_mut() {
            let _ = holder.kill();
            let _ = holder.wait();
        }
        // Removing a namespace removes its end of the veth pair, and with it the other.
        let _ = ip(&["netns", "del", &self.a]);
        let _ = ip(&["netns", "del", &self.b]);
    }
}
