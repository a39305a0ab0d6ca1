//! Two hosts on one machine, for tests and benchmarks of what crosses a network: two Linux
//! network namespaces joined by a veth pair, every process started in a mount namespace of its
//! own with a private tmpfs on `/dev/shm` and `/tmp`, so no shared memory and no run registry
//! crosses between them. Needs root; making them fails loudly, saying why.

use std::process::{Command, Output};

/// Two network namespaces joined by a veth pair, removed when dropped.
pub struct Hosts {
    /// Host A's namespace.
    pub a: String,
    /// Host B's namespace.
    pub b: String,
    veth_a: String,
    /// Host A's address.
    pub addr_a: String,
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
        let hosts = Hosts {
            a: a.clone(),
            b: b.clone(),
            veth_a: veth_a.clone(),
            addr_a: format!("{net}.1"),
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
        hosts
    }

    /// `cablearm args` on host `ns` ([`Hosts::on`]).
    pub fn cablearm(&self, ns: &str, args: &[&str]) -> Command {
        self.on(ns, env!("CARGO_BIN_EXE_cablearm"), args)
    }

    /// `program args` on host `ns`, with a private `/dev/shm` and `/tmp`; the process started
    /// is the program itself (each wrapper execs the next). The build's directories stay
    /// visible where they are, even under `/tmp` (a checkout there): they are bound back into
    /// the private `/tmp`, as a home shared by two hosts would be. What the bus keeps in `/tmp`
    /// (iceoryx2's files, the run registry) is each host's own.
    pub fn on(&self, ns: &str, program: &str, args: &[&str]) -> Command {
        let program_dir = std::path::Path::new(program)
            .parent()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        let keep = [
            env!("CARGO_MANIFEST_DIR"),
            env!("CARGO_TARGET_TMPDIR"),
            program_dir.as_str(),
        ]
        .join(" ");
        let script = r#"set -e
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
exec "$@""#;
        let mut c = Command::new("ip");
        c.args([
            "netns",
            "exec",
            ns,
            "unshare",
            "--mount",
            "--propagation",
            "private",
        ])
        .args(["sh", "-c", script, "sh", program])
        .args(args)
        .env("CABLEARM_HOST_KEEP", keep);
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
        // Removing a namespace removes its end of the veth pair, and with it the other.
        let _ = ip(&["netns", "del", &self.a]);
        let _ = ip(&["netns", "del", &self.b]);
    }
}
