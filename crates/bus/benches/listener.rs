//! What a listener's wait costs with the event ids its service allows: iceoryx2's default
//! (ids up to 255) against the bus's [`bus::EVENT_ID_MAX`]. `cargo bench -p bus --bench
//! listener`; one process, so the shared memory stays in this core's caches (a reader woken
//! on another core pays more).

use criterion::{criterion_group, criterion_main, Criterion};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;

/// iceoryx2's default largest event id.
const DEFAULT_EVENT_ID_MAX: usize = 255;

fn prefix() -> String {
    format!("listenerbench_{}_", std::process::id())
}

fn config() -> Config {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix().as_bytes()).expect("prefix");
    let root = format!("{}/", bus::bus_root().display());
    config
        .global
        .set_root_path(&iceoryx2::prelude::Path::new(root.as_bytes()).expect("root"));
    config
}

fn benches(c: &mut Criterion) {
    let node = NodeBuilder::new()
        .config(&config())
        .create::<ipc::Service>()
        .expect("node");
    for max in [DEFAULT_EVENT_ID_MAX, bus::EVENT_ID_MAX] {
        let name = ServiceName::new(&format!("listener/{max}")).expect("name");
        let event = node
            .service_builder(&name)
            .event()
            .event_id_max_value(max)
            .open_or_create()
            .expect("event service");
        let listener = event.listener_builder().create().expect("listener");
        let notifier = event.notifier_builder().create().expect("notifier");
        c.bench_function(&format!("try_wait_empty_event_ids_to_{max}"), |b| {
            b.iter(|| listener.try_wait(|_| {}).expect("try_wait"))
        });
        c.bench_function(&format!("notify_and_try_wait_event_ids_to_{max}"), |b| {
            b.iter(|| {
                notifier.notify().expect("notify");
                listener.try_wait(|_| {}).expect("try_wait")
            })
        });
    }
    drop(node);
    // iceoryx2 leaves its node counter of the prefix in /dev/shm: this benchmark's only.
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix()) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

criterion_group!(listener, benches);
criterion_main!(listener);
