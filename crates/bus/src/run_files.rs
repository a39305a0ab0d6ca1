//! What a run is on this user's bus root: its file prefix and iceoryx2 config, node creation
//! under the run's lock, and the tidy-up and sweep of what its nodes (or dead runs) left.

use iceoryx2::config::Config;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::{
    ipc, CallbackProgression, FileName, Node, NodeBuilder, NodeName, Path, SemanticString,
};

use crate::access::{
    counter_files, euid, lock_path, owner_of, remove_own, secure_counter, Refusal, RunLock,
    LOCK_SUFFIX,
};
use crate::error::{context, Cause};
use crate::BusError;

/// The bus root of this user (the effective user id): where iceoryx2 keeps the metadata of
/// every run of this user (node and service files, event sockets) and where the run registry
/// ([`crate::runs`]) and each run's lock file live: `/dev/shm/cablearm-<uid>/` (in the temporary
/// directory where `/dev/shm` does not exist). Made mode 0711 and refused unless it is this
/// user's: other users cannot list, create or change anything in it. Each user has their own,
/// so every user can launch runs of their own. Shared memory itself always lives in `/dev/shm`.
pub fn bus_root() -> std::path::PathBuf {
    crate::access::bus_root_of(crate::access::euid())
}

/// The iceoryx2 file prefix of this user's run `run_id`: `ca`, the effective user id, `_`, the
/// run id's first 20 characters with anything but `[A-Za-z0-9_-]` replaced by `_`, `_`, 8 hex
/// digits of a hash of the whole run id, `_`. Different run ids give different prefixes (up to
/// the hash), so runs never meet; the same run id of two users too, so each user's run files in
/// `/dev/shm` are apart from every other user's. (Before the user id was part of it, prefixes
/// began `ca_`: what an older build sweeps, this one neither sweeps nor is swept by.)
pub fn run_prefix(run_id: &str) -> String {
    let clean: String = run_id
        .chars()
        .take(20)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    // FNV-1a, 64 bit: stable across builds and platforms.
    let hash = run_id.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    format!(
        "{}{clean}_{:08x}_",
        user_prefix(),
        hash as u32 ^ (hash >> 32) as u32
    )
}

/// How every prefix of this user's runs begins: `ca<uid>_`.
fn user_prefix() -> String {
    format!("ca{}_", euid())
}

/// The iceoryx2 config of the run with file prefix `prefix`: iceoryx2's defaults (no config
/// file is read) with that prefix and the root path [`bus_root`]. Dead nodes are swept
/// explicitly after creation, to count them.
pub(crate) fn run_config(prefix: &str) -> Result<Config, Cause> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| context(format!("prefix {prefix:?}"), e))?;
    let root = format!("{}/", bus_root().display());
    let path = Path::new(root.as_bytes()).map_err(|e| context(format!("root path {root}"), e))?;
    config.global.set_root_path(&path);
    config.global.node.cleanup_dead_nodes_on_creation = false;
    Ok(config)
}

/// Whether no node (alive, dead or unreadable) of the run with this config exists.
fn run_is_empty(config: &Config) -> bool {
    let mut any = false;
    let listed = Node::<ipc::Service>::list(config, |_| {
        any = true;
        CallbackProgression::Stop
    });
    listed.is_ok() && !any
}

/// Whether this user's run `run_id` is live: its launcher has registered it
/// ([`crate::runs::active_runs`]), or a live process has a node on its bus (processes started
/// by hand, without a launcher).
pub fn run_is_live(run_id: &str) -> bool {
    if crate::runs::validate_run_id(run_id).is_err() {
        return false;
    }
    if crate::runs::active_runs().iter().any(|r| r == run_id) {
        return true;
    }
    let Ok(config) = run_config(&run_prefix(run_id)) else {
        return false;
    };
    let mut alive = false;
    let _ = Node::<ipc::Service>::list(&config, |state| {
        if matches!(state, iceoryx2::node::NodeState::Alive(_)) {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    alive
}

/// The error for a bus file or directory at `path` that cannot be used.
pub(crate) fn refused(run_id: &str, path: &std::path::Path, refusal: Refusal) -> BusError {
    match refusal {
        Refusal::Foreign(owner) => BusError::ForeignFile {
            run_id: run_id.into(),
            path: path.to_path_buf(),
            owner,
        },
        Refusal::Other(why) => BusError::Node {
            run_id: run_id.into(),
            source: context(path.display().to_string(), why),
        },
    }
}

/// Checks the run's node counter (see [`crate::access::counter_files`]) and makes it private.
fn secure_counters(run_id: &str, prefix: &str) -> Result<(), BusError> {
    for path in counter_files(prefix) {
        secure_counter(&path).map_err(|r| refused(run_id, &path, r))?;
    }
    Ok(())
}

/// Creates a node of the run with prefix `prefix`, holding the run's lock shared meanwhile (so
/// [`tidy_run`] cannot take the run for empty while the node is not yet listed), then checks
/// the run's node counter is ours and makes it private. A counter that no longer reads
/// (someone wrote into it while it was still open to all) is removed, under the exclusive
/// lock, and the creation tried once more: node ids hold the process id and the creation time
/// besides the counter, so a counter that starts again from 0 gives no id twice.
pub(crate) fn create_node(
    run_id: &str,
    prefix: &str,
    config: &Config,
    name: Option<&NodeName>,
) -> Result<Node<ipc::Service>, BusError> {
    let lock_file = lock_path(&bus_root(), prefix);
    let lock = |taken: std::io::Result<Option<RunLock>>| match taken {
        Ok(Some(lock)) => Ok(lock),
        Ok(None) => Err(BusError::Node {
            run_id: run_id.into(),
            source: format!("{} stays locked by another process", lock_file.display()).into(),
        }),
        Err(e) => Err(BusError::Node {
            run_id: run_id.into(),
            source: context(format!("cannot lock {}", lock_file.display()), e),
        }),
    };
    let mut repaired = false;
    loop {
        let shared = lock(RunLock::shared(&lock_file))?;
        let mut builder = NodeBuilder::new().config(config);
        if let Some(name) = name {
            builder = builder.name(name);
        }
        let created = builder.create::<ipc::Service>();
        let failure = match created {
            Ok(node) => {
                let secured = secure_counters(run_id, prefix);
                drop(shared);
                if let Err(e) = secured {
                    drop(node);
                    tidy_run(prefix, config);
                    return Err(e);
                }
                return Ok(node);
            }
            Err(e) => e,
        };
        // Whose counter failed us? Another user's is refused, ours repaired once.
        let foreign = counter_files(prefix).into_iter().find_map(|path| {
            let uid = owner_of(&path).filter(|&uid| uid != euid())?;
            Some(refused(
                run_id,
                &path,
                Refusal::Foreign(crate::User::from_uid(uid)),
            ))
        });
        drop(shared);
        if let Some(e) = foreign {
            tidy_run(prefix, config);
            return Err(e);
        }
        if failure == NodeCreationFailure::UnableToGenerateUniqueNodeId && !repaired {
            repaired = true;
            let exclusive = lock(RunLock::exclusive(&lock_file))?;
            for path in counter_files(prefix) {
                remove_own(&path);
            }
            drop(exclusive);
            continue;
        }
        tidy_run(prefix, config);
        return Err(BusError::Node {
            run_id: run_id.into(),
            source: failure.into(),
        });
    }
}

/// Removes the run's node counter (16 bytes iceoryx2 never removes) and its lock file once no
/// node of the run is left. Holds the run's lock exclusively, so no node of the run is being
/// created meanwhile, and removes only this user's files.
pub(crate) fn tidy_run(prefix: &str, config: &Config) {
    let lock_file = lock_path(&bus_root(), prefix);
    // Held for long (a creating process stopped with SIGSTOP): left to a later tidy-up.
    let Ok(Some(lock)) = RunLock::exclusive(&lock_file) else {
        return;
    };
    if run_is_empty(config) {
        for path in counter_files(prefix) {
            remove_own(&path);
        }
        lock.remove_file();
    }
}

/// What [`sweep_dead_runs`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sweep {
    /// Runs (file prefixes) looked at.
    pub runs: usize,
    /// Dead nodes whose resources were removed.
    pub dead_nodes: u64,
}

/// Removes what dead processes of any run of this user left behind (a run whose processes were
/// all `kill -9`ed is never opened again, so nothing else would). Best effort: looks for this
/// user's prefixes (`ca<uid>_…`) among the node files and lock files in [`bus_root`], sweeps each
/// run's dead nodes, and removes a run's last leftovers once it has no node. Live runs are not
/// disturbed, nor other users' runs.
pub fn sweep_dead_runs() -> Sweep {
    let mut prefixes = std::collections::BTreeSet::new();
    let root = bus_root();
    for name in dir_names(&root.join("nodes")) {
        // "<prefix><node id digits>.node_monitor"
        if let Some(stem) = name.strip_suffix(".node_monitor") {
            if let Some((head, id)) = stem.rsplit_once('_') {
                if !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()) {
                    prefixes.insert(format!("{head}_"));
                }
            }
        }
    }
    for name in dir_names(&root) {
        // "<prefix>run.lock": a run whose node counter may be left (its lock file is made
        // before the counter and removed after it).
        if let Some(prefix) = name.strip_suffix(LOCK_SUFFIX) {
            prefixes.insert(prefix.to_string());
        }
    }
    let mut sweep = Sweep::default();
    for prefix in prefixes {
        if !prefix.starts_with(&user_prefix()) || !prefix.ends_with('_') {
            continue;
        }
        let Ok(config) = run_config(&prefix) else {
            continue;
        };
        sweep.runs += 1;
        if !run_is_empty(&config) {
            if let Ok(node) = create_node("", &prefix, &config, None) {
                sweep.dead_nodes += node.try_cleanup_dead_nodes().cleanups;
            }
        }
        tidy_run(&prefix, &config);
    }
    sweep
}

fn dir_names(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok()?.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// Tidies the run up ([`tidy_run`]) when dropped: shared by a [`crate::Bus`] and its ports, so
/// it runs once the node is gone.
pub(crate) struct Tidy {
    pub(crate) prefix: String,
    pub(crate) config: Config,
}

impl Drop for Tidy {
    fn drop(&mut self) {
        tidy_run(&self.prefix, &self.config);
    }
}
