//! The iceoryx2 plumbing: one [`Bus`] (node) per process, typed [`Publisher`]s and
//! [`Subscriber`]s per stream.

use core::cell::Cell;
use core::marker::PhantomData;
use core::time::Duration;
use std::sync::Arc;

use iceoryx2::config::Config;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::{NodeCreationFailure, NodeWaitFailure};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    ipc, CallbackProgression, FileName, Node, NodeBuilder, NodeName, Path, SemanticString,
};
use iceoryx2::service::service_name::ServiceName;

use crate::access::{
    counter_files, ensure_own_dir, euid, lock_path, owner_of, remove_own, secure_counter, Refusal,
    RunLock, LOCK_SUFFIX,
};
use crate::samples::{Sample, Stream, Time};
use crate::wait::{latch_stop, stop_latched};

/// The bus root of this user (the effective user id): where iceoryx2 keeps the metadata of
/// every run of this user (node and service files, event sockets) and where the run registry
/// ([`crate::runs`]) and each run's lock file live: `/dev/shm/cablearm-<uid>/` (in the temporary
/// directory where `/dev/shm` does not exist). Made mode 0711 and refused unless it is this
/// user's: other users cannot list, create or change anything in it. Each user has their own,
/// so every user can launch runs of their own. Shared memory itself always lives in `/dev/shm`.
pub fn bus_root() -> std::path::PathBuf {
    crate::access::bus_root_of(crate::access::euid())
}

/// Samples a late subscriber gets on connecting: the latest one.
pub const HISTORY: usize = 1;
/// Subscriber slots per stream: 8 for the process set and 8 more for monitors that attach later.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Publisher slots per stream: every process and every announcing monitor publishes
/// [`Stream::Status`], the launcher probes each stream, and a killed publisher holds its slot
/// until it is cleaned up.
pub const MAX_PUBLISHERS: usize = 16;
/// Nodes (processes, or buses in one process) that may open a stream at once.
pub const MAX_NODES: usize = 32;
/// Largest subscriber buffer a stream offers (samples): at 1 kHz, 128 ms of a stalled reader
/// or of a late writer catching up. The control path and the monitors ask for this.
pub const MAX_BUFFER: usize = 128;
/// Buffer of a [`Bus::subscriber`] (samples); when full the oldest sample is overwritten.
pub const DEFAULT_BUFFER: usize = 4;

/// Errors of the bus; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The run id or node name cannot be used.
    #[error("invalid {what} {value:?}: {reason}")]
    InvalidName {
        /// What was named (`run id`, `node name`).
        what: &'static str,
        /// The name given.
        value: String,
        /// Why it was refused.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot open the bus for run {run_id:?}: {reason}")]
    Node {
        /// The run id.
        run_id: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// The run named is another user's: only its owner may attach to it.
    #[error("run {run_id:?} belongs to {owner}; only its owner can attach")]
    NotOwner {
        /// The run id.
        run_id: String,
        /// Whose run it is.
        owner: crate::User,
    },
    /// A file or directory the run needs belongs to another user (who may have created it
    /// first, to take the run over): the bus is not opened.
    #[error(
        "cannot open the bus for run {run_id:?}: {} belongs to {owner}, not to this user",
        path.display()
    )]
    ForeignFile {
        /// The run id.
        run_id: String,
        /// The file or directory.
        path: std::path::PathBuf,
        /// Its owner.
        owner: crate::User,
    },
    /// A stream's service could not be opened or created (e.g. a type or settings mismatch).
    #[error("cannot open stream {stream}: {reason}")]
    Service {
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// A publisher, subscriber, notifier or listener could not be created (e.g. no slot left).
    #[error("cannot create a {port} on {stream}: {reason}")]
    Port {
        /// Which port (`publisher`, `subscriber`, `notifier`, `listener`).
        port: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// The sample type does not belong to the stream asked for.
    #[error("{type_name} travels on {expected}, not on {asked}")]
    WrongStream {
        /// The sample type.
        type_name: &'static str,
        /// Its stream.
        expected: Stream,
        /// The stream asked for.
        asked: Stream,
    },
    /// Sending, notifying or receiving failed.
    #[error("{op} on {stream} failed: {reason}")]
    Io {
        /// What failed (`loan`, `send`, `notify`, `receive`, `update connections`).
        op: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// Waiting failed (WaitSet creation, attachment or wait).
    #[error("wait failed: {0}")]
    Wait(String),
    /// A CDR payload could not be decoded.
    #[error("cannot decode CDR payload: {0}")]
    Decode(String),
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
fn run_config(prefix: &str) -> Result<Config, String> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| format!("prefix {prefix:?}: {e}"))?;
    let root = format!("{}/", bus_root().display());
    let path = Path::new(root.as_bytes()).map_err(|e| format!("root path {root}: {e}"))?;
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
fn refused(run_id: &str, path: &std::path::Path, refusal: Refusal) -> BusError {
    match refusal {
        Refusal::Foreign(owner) => BusError::ForeignFile {
            run_id: run_id.into(),
            path: path.to_path_buf(),
            owner,
        },
        Refusal::Other(reason) => BusError::Node {
            run_id: run_id.into(),
            reason: format!("{}: {reason}", path.display()),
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
fn create_node(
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
            reason: format!("{} stays locked by another process", lock_file.display()),
        }),
        Err(e) => Err(BusError::Node {
            run_id: run_id.into(),
            reason: format!("cannot lock {}: {e}", lock_file.display()),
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
            reason: failure.to_string(),
        });
    }
}

/// Removes the run's node counter (16 bytes iceoryx2 never removes) and its lock file once no
/// node of the run is left. Holds the run's lock exclusively, so no node of the run is being
/// created meanwhile, and removes only this user's files.
fn tidy_run(prefix: &str, config: &Config) {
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

/// One process's connection to the bus of a run: an iceoryx2 node with the run's prefix.
///
/// Ports ([`Publisher`], [`Subscriber`]) keep what they need alive and may outlive the `Bus`.
/// Once the last of them is dropped, the last node of a run also removes the run's last
/// leftover files (its node counter and lock file).
pub struct Bus {
    // Dropped in this order: the node, then (with the last port) the tidy-up.
    node: Node<ipc::Service>,
    tidy: Arc<Tidy>,
    run_id: String,
    cleaned: u64,
}

/// Tidies the run up ([`tidy_run`]) when dropped: shared by a [`Bus`] and its ports, so it runs
/// once the node is gone.
struct Tidy {
    prefix: String,
    config: Config,
}

impl Drop for Tidy {
    fn drop(&mut self) {
        tidy_run(&self.prefix, &self.config);
    }
}

impl core::fmt::Debug for Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bus")
            .field("run_id", &self.run_id)
            .field("node", &self.node.name().as_str())
            .finish()
    }
}

impl Bus {
    /// Removes what dead nodes of this run left (a child killed with SIGKILL), so a run that
    /// ends leaves nothing behind; how many were removed.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    /// Opens the bus of run `run_id` as node `node_name` (e.g. the process name).
    ///
    /// The node's config has `global.prefix` = [`run_prefix`]`(run_id)` and its root path on
    /// tmpfs ([`bus_root`]); no iceoryx2 config file is read. The run is this user's: a bus root
    /// or a node counter of the run that belongs to another user is refused
    /// ([`BusError::ForeignFile`]), and the node counter, which iceoryx2 creates writable by
    /// everyone, is made private (0600). Resources left by dead nodes of the same run (a
    /// `kill -9`ed process) are removed first ([`Bus::cleaned_dead_nodes`]); those of other,
    /// finished runs only by [`sweep_dead_runs`].
    /// It also installs iceoryx2's signal capture, so from here on SIGINT and SIGTERM no longer
    /// kill the process but end waits: see [`crate::stop_requested`]. (iceoryx2 captures the
    /// other non-fatal signals too: SIGQUIT, SIGTSTP, SIGUSR1, SIGABRT, SIGCONT, … are then only
    /// recorded, not acted on.)
    pub fn open(run_id: &str, node_name: &str) -> Result<Bus, BusError> {
        // iceoryx2 prints its own warnings to stderr, over a terminal view too, and warns of
        // passing states (a reader that meets a writer still setting up retries by itself):
        // errors only, unless `IOX2_LOG_LEVEL` asks for more.
        static LOG_LEVEL: std::sync::Once = std::sync::Once::new();
        LOG_LEVEL.call_once(|| {
            iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error)
        });
        // A run id names files and shared-memory segments: a safe character set only.
        if let Err(e) = crate::runs::validate_run_id(run_id) {
            return Err(BusError::InvalidName {
                what: "run id",
                value: run_id.into(),
                reason: e.to_string(),
            });
        }
        let name = NodeName::new(node_name).map_err(|e| BusError::InvalidName {
            what: "node name",
            value: node_name.into(),
            reason: e.to_string(),
        })?;
        let root = bus_root();
        ensure_own_dir(&root).map_err(|r| refused(run_id, &root, r))?;
        let prefix = run_prefix(run_id);
        let config = run_config(&prefix).map_err(|reason| BusError::InvalidName {
            what: "run id",
            value: run_id.into(),
            reason,
        })?;
        let node = create_node(run_id, &prefix, &config, Some(&name))?;
        let cleaned = node.try_cleanup_dead_nodes().cleanups;
        // The first signal query installs iceoryx2's SIGINT/SIGTERM capture (and consumes
        // nothing that matters: no signal can have been captured before it).
        if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
            latch_stop();
        }
        Ok(Bus {
            node,
            tidy: Arc::new(Tidy { prefix, config }),
            run_id: run_id.into(),
            cleaned,
        })
    }

    /// The run id this bus was opened with.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The node name this bus was opened with.
    pub fn node_name(&self) -> &str {
        self.node.name().as_str()
    }

    /// How many dead nodes of this run were cleaned up by the sweep at open.
    pub fn cleaned_dead_nodes(&self) -> u64 {
        self.cleaned
    }

    /// The iceoryx2 node, for what this crate does not wrap.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Sleeps for `d` unless SIGINT/SIGTERM arrives; returns false once a stop was requested
    /// (then at once, on every later call too).
    pub fn sleep(&self, d: Duration) -> bool {
        if stop_latched() {
            return false;
        }
        match self.node.wait(d) {
            Ok(()) => true,
            // Woken by some signal: was it a termination request?
            Err(NodeWaitFailure::Interrupt) => match self.node.wait(Duration::ZERO) {
                Err(NodeWaitFailure::TerminationRequest) => {
                    latch_stop();
                    false
                }
                _ => true,
            },
            Err(NodeWaitFailure::TerminationRequest) => {
                latch_stop();
                false
            }
        }
    }

    /// Whether SIGINT/SIGTERM has been received (checked now, and latched once seen).
    pub fn stop_requested(&self) -> bool {
        !self.sleep(Duration::ZERO)
    }

    /// A publisher of `T` on `stream` (which must be `T::STREAM`): opens or creates the stream's
    /// pub/sub and event services.
    pub fn publisher<T: Sample>(&self, stream: Stream) -> Result<Publisher<T>, BusError> {
        let (pubsub, event) = self.services::<T>(stream)?;
        let port = pubsub
            .publisher_builder()
            .create()
            .map_err(|e| port_err("publisher", stream, e))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", stream, e))?;
        let observer_notifier = self
            .event_service(stream, Readers::Observers)?
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", stream, e))?;
        Ok(Publisher {
            service: pubsub,
            port,
            notifier,
            observer_notifier,
            stream,
            next_seq: 0,
            _tidy: self.tidy.clone(),
        })
    }

    /// A subscriber of `T` on `stream` with a buffer of [`DEFAULT_BUFFER`] samples.
    pub fn subscriber<T: Sample>(&self, stream: Stream) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with_buffer(stream, DEFAULT_BUFFER)
    }

    /// A subscriber of `T` on `stream` with a buffer of `buffer` samples (1..=[`MAX_BUFFER`]),
    /// for the control path: a publish wakes these readers before any observer. When the
    /// buffer is full the oldest unread sample is overwritten (counted by
    /// [`Subscriber::gaps`]); the publisher never blocks.
    pub fn subscriber_with_buffer<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
    ) -> Result<Subscriber<T>, BusError> {
        self.reader(stream, buffer, Readers::Control)
    }

    /// Like [`Bus::subscriber_with_buffer`], for a reader that only watches (monitors, the
    /// recorder, the launcher's progress): a publish wakes it after every control-path reader,
    /// whenever either subscribed, so attaching one never delays the control path's wake-up.
    pub fn observer_with_buffer<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
    ) -> Result<Subscriber<T>, BusError> {
        self.reader(stream, buffer, Readers::Observers)
    }

    fn reader<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
        readers: Readers,
    ) -> Result<Subscriber<T>, BusError> {
        let (pubsub, control) = self.services::<T>(stream)?;
        let event = match readers {
            Readers::Control => control,
            Readers::Observers => self.event_service(stream, readers)?,
        };
        let port = pubsub
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| port_err("subscriber", stream, e))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", stream, e))?;
        Ok(Subscriber {
            port,
            listener,
            stream,
            last: Cell::new([None; TRACKED]),
            next_slot: Cell::new(0),
            received: Cell::new(0),
            gaps: Cell::new(0),
            errors: Cell::new(0),
            _t: PhantomData,
            _tidy: self.tidy.clone(),
        })
    }

    #[allow(clippy::type_complexity)]
    fn services<T: Sample>(
        &self,
        stream: Stream,
    ) -> Result<
        (
            iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
            iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        ),
        BusError,
    > {
        if T::STREAM != stream {
            return Err(BusError::WrongStream {
                type_name: core::any::type_name::<T>(),
                expected: T::STREAM,
                asked: stream,
            });
        }
        let name = ServiceName::new(stream.topic()).map_err(|e| BusError::Service {
            stream,
            reason: e.to_string(),
        })?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(HISTORY)
            .subscriber_max_buffer_size(MAX_BUFFER)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_publishers(MAX_PUBLISHERS)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| BusError::Service {
                stream,
                reason: e.to_string(),
            })?;
        Ok((pubsub, self.event_service(stream, Readers::Control)?))
    }

    /// The event service (notifiers and listeners) of `stream`'s control-path readers, or of
    /// its observers.
    fn event_service(
        &self,
        stream: Stream,
        readers: Readers,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        let name = match readers {
            Readers::Control => stream.topic().to_string(),
            Readers::Observers => format!("{}/observers", stream.topic()),
        };
        let name = ServiceName::new(&name).map_err(|e| BusError::Service {
            stream,
            reason: e.to_string(),
        })?;
        self.node
            .service_builder(&name)
            .event()
            .max_listeners(MAX_SUBSCRIBERS)
            .max_notifiers(MAX_PUBLISHERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| BusError::Service {
                stream,
                reason: format!("event service: {e}"),
            })
    }

    /// The node names of `stream`'s readers in the order a publish wakes them: the control
    /// path's, then the observers', each group in the order it subscribed (a slot freed by a
    /// reader that left is taken by the next one). `?` stands for a node whose details cannot
    /// be read.
    pub fn wake_order(&self, stream: Stream) -> Result<Vec<String>, BusError> {
        use iceoryx2::node::{NodeState, NodeView};
        use iceoryx2::service::port_factory::PortFactory as _;
        let mut ids = Vec::new();
        for readers in [Readers::Control, Readers::Observers] {
            self.event_service(stream, readers)?
                .dynamic_config()
                .list_listeners(|l| {
                    ids.push(l.node_id);
                    CallbackProgression::Continue
                });
        }
        let mut names = std::collections::HashMap::new();
        let listed = Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = &state {
                if let Some(d) = view.details() {
                    names.insert(*view.id(), d.name().as_str().to_string());
                }
            }
            CallbackProgression::Continue
        });
        listed.map_err(|e| BusError::Service {
            stream,
            reason: format!("cannot list the nodes: {e}"),
        })?;
        Ok(ids
            .iter()
            .map(|id| names.get(id).cloned().unwrap_or_else(|| "?".into()))
            .collect())
    }
}

fn port_err(port: &'static str, stream: Stream, e: impl core::fmt::Display) -> BusError {
    BusError::Port {
        port,
        stream,
        reason: e.to_string(),
    }
}

fn io_err(op: &'static str, stream: Stream, e: impl core::fmt::Display) -> BusError {
    BusError::Io {
        op,
        stream,
        reason: e.to_string(),
    }
}

/// Publishes `T` on its stream: numbers the samples, stamps the wall clock, sends and wakes the
/// subscribers' listeners.
///
/// Samples live in the publisher's shared memory: a subscriber that has not received (called
/// `try_recv`) since this publisher appeared loses its samples when the publisher is dropped.
/// A process that sends a last sample before exiting should give its readers time to take it.
pub struct Publisher<T: Sample> {
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    observer_notifier: Notifier<ipc::Service>,
    stream: Stream,
    next_seq: u64,
    /// Last: the run is tidied once the port is gone.
    _tidy: Arc<Tidy>,
}

/// Which of a stream's two wake-up groups a reader is in.
#[derive(Debug, Clone, Copy)]
enum Readers {
    Control,
    Observers,
}

impl<T: Sample> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("stream", &self.stream)
            .field("next_seq", &self.next_seq)
            .finish()
    }
}

impl<T: Sample> Publisher<T> {
    /// Loans a zeroed sample in shared memory, lets `fill` write it (everything but `seq` and
    /// `publish_time`, which are set afterwards), sends it and notifies the listeners.
    /// Returns the sample's `seq` (0, 1, 2, … on this publisher).
    pub fn publish(&mut self, fill: impl FnOnce(&mut T)) -> Result<u64, BusError> {
        let seq = self.next_seq;
        let stream = self.stream;
        let mut sample = self
            .port
            .loan_uninit()
            .map_err(|e| io_err("loan", stream, e))?
            .write_payload(T::zeroed());
        let payload = sample.payload_mut();
        fill(payload);
        payload.set_header(seq, Time::now());
        sample.send().map_err(|e| io_err("send", stream, e))?;
        self.next_seq += 1;
        self.notifier
            .notify()
            .map_err(|e| io_err("notify", stream, e))?;
        self.observer_notifier
            .notify()
            .map_err(|e| io_err("notify", stream, e))?;
        Ok(seq)
    }

    /// How many subscribers the stream has now (of every process of the run), so a process can
    /// wait for its readers before it starts sending.
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Sends a copy of `sample` with `seq` and `publish_time` set, then notifies; returns the seq.
    pub fn send(&mut self, sample: &T) -> Result<u64, BusError> {
        self.publish(|s| *s = *sample)
    }

    /// The `seq` the next sample will get (= samples sent so far).
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The stream published on.
    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// Connects subscribers that appeared since the last send and delivers them the history
    /// (the latest sample). Sending does this too; a publisher that sends rarely should call it
    /// periodically so late subscribers are served.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.port
            .update_connections()
            .map_err(|e| io_err("update connections", self.stream, e))
    }
}

/// Publishers whose last seq a subscriber remembers, for gap counting.
const TRACKED: usize = 8;

/// Receives `T` from its stream by copy, counting samples and the gaps in their `seq`.
///
/// Gaps are counted per publisher: after the first sample seen from a publisher, every `seq`
/// skipped is one lost sample (a full buffer overwrote it). A `seq` that goes back (a restarted
/// publisher) starts over without counting.
pub struct Subscriber<T: Sample> {
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    stream: Stream,
    last: Cell<[Option<(UniquePublisherId, u64)>; TRACKED]>,
    next_slot: Cell<usize>,
    received: Cell<u64>,
    gaps: Cell<u64>,
    errors: Cell<u64>,
    _t: PhantomData<T>,
    /// Last: the run is tidied once the port is gone.
    _tidy: Arc<Tidy>,
}

impl<T: Sample> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber")
            .field("stream", &self.stream)
            .field("received", &self.received.get())
            .field("gaps", &self.gaps.get())
            .finish()
    }
}

impl<T: Sample> Subscriber<T> {
    /// The oldest unread sample, copied out, or `None` if there is none. A receive error is
    /// counted in [`Subscriber::errors`] and reads as `None`; use [`Subscriber::recv`] to see it.
    pub fn try_recv(&self) -> Option<T> {
        match self.recv() {
            Ok(s) => s,
            Err(_) => {
                self.errors.set(self.errors.get() + 1);
                None
            }
        }
    }

    /// The oldest unread sample, copied out, `Ok(None)` if there is none.
    pub fn recv(&self) -> Result<Option<T>, BusError> {
        let Some(sample) = self
            .port
            .receive()
            .map_err(|e| io_err("receive", self.stream, e))?
        else {
            return Ok(None);
        };
        let value = *sample.payload();
        self.count(sample.origin(), value.seq());
        Ok(Some(value))
    }

    /// Reads everything unread and returns the newest sample, if any.
    pub fn latest(&self) -> Option<T> {
        let mut last = None;
        while let Some(s) = self.try_recv() {
            last = Some(s);
        }
        last
    }

    fn count(&self, origin: UniquePublisherId, seq: u64) {
        self.received.set(self.received.get() + 1);
        let mut last = self.last.get();
        if let Some(entry) = last.iter_mut().flatten().find(|(id, _)| *id == origin) {
            if seq > entry.1 {
                self.gaps.set(self.gaps.get() + (seq - entry.1 - 1));
            }
            entry.1 = seq;
        } else {
            let slot = self.next_slot.get();
            last[slot] = Some((origin, seq));
            self.next_slot.set((slot + 1) % TRACKED);
        }
        self.last.set(last);
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples lost so far (skipped `seq`s after the first sample of each publisher).
    pub fn gaps(&self) -> u64 {
        self.gaps.get()
    }

    /// Receive errors swallowed by [`Subscriber::try_recv`] so far.
    pub fn errors(&self) -> u64 {
        self.errors.get()
    }

    /// The stream subscribed to.
    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// The buffer size (samples).
    pub fn buffer_size(&self) -> usize {
        self.port.buffer_size()
    }

    /// The listener of the stream's event service, woken by every publish: attach it to an
    /// iceoryx2 `WaitSet` (or use [`crate::Waiter`]). After it fires, consume its notifications
    /// ([`Subscriber::clear_wakeups`]) or the WaitSet fires again at once.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Consumes the pending notifications of the listener without blocking; returns how many.
    pub fn clear_wakeups(&self) -> u64 {
        self.listener.try_wait(|_| {}).unwrap_or(0)
    }
}
