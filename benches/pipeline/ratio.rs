//! Each round's latencies against the floors measured before and after it.

use crate::floor::Floor;
use crate::realtime::Ours;
use crate::stats::{median, Pct};
use crate::MONITORS;

/// Picks a quantile of a [`Pct`] (µs).
type Quantile = fn(&Pct) -> f64;
/// Picks the floor's hop that matches one of ours.
type FloorHop = fn(&Floor) -> Pct;

/// The ratio rows of one round: (name, ours, floor alone, floor with readers), µs.
fn ratio_rows(ours: &Ours, around: &[&Vec<Floor>]) -> Vec<(String, f64, f64, f64)> {
    // around[..][0]: the shape alone; [..][1]: with a reader per monitor. The floors before
    // and after the round pooled: their median.
    let floor =
        |i: usize, f: &dyn Fn(&Floor) -> f64| median(around.iter().map(|r| f(&r[i])).collect());
    let quantiles: [(&str, Quantile); 2] = [("p50", |p| p.p50), ("p99", |p| p.p99)];
    // A hop's p50 and p99 rows, the p50 one saying what it is compared with.
    let name = |hop: &str, q: &str, against: &str| match q {
        "p50" => format!("{hop} p50 ({against})"),
        _ => format!("{hop} {q}"),
    };
    let mut rows = Vec::new();
    let hops: [(&str, &str, &Pct, FloorHop); 3] = [
        (
            "target → command",
            "vs relay ping/0 → ping/1",
            &ours.decoupler,
            |f| f.relay[0].0,
        ),
        (
            "command → state",
            "the sync shift; vs drive ping/1 → ping/2",
            &ours.drive,
            |f| f.drive,
        ),
        (
            "state → estimate",
            "vs relay ping/2 → ping/3",
            &ours.estimate,
            |f| f.relay[1].0,
        ),
    ];
    for (hop, against, mine, of) in hops {
        for (q, at) in quantiles {
            rows.push((
                name(hop, q, against),
                at(mine),
                floor(0, &|f| at(&of(f))),
                floor(1, &|f| at(&of(f))),
            ));
        }
    }
    for ((q, at), mine) in quantiles.into_iter().zip([&ours.hop_p50, &ours.hop_p99]) {
        let watchers = |f: &Floor| median(f.watchers.iter().map(|w| at(&w.0)).collect());
        rows.push((
            name("monitor hop", q, "publish → monitor vs reader"),
            median(mine.clone()),
            f64::NAN,
            floor(1, &watchers),
        ));
    }
    rows
}

pub(crate) fn ratio(ours: &[Ours], floors: &[Vec<Floor>]) {
    let rounds: Vec<_> = ours
        .iter()
        .enumerate()
        .map(|(k, o)| ratio_rows(o, &[&floors[k], &floors[k + 1]]))
        .collect();
    let with = MONITORS + 1;
    for (k, rows) in rounds.iter().enumerate() {
        println!(
            "\n## Round {}: per-hop latency against the floors before and after it\n",
            k + 1
        );
        println!("| | ours µs | shape alone µs | ratio | shape + {with} readers µs | ratio |");
        println!("|---|---|---|---|---|---|");
        for (name, o, f0, f1) in rows {
            let alone = if f0.is_nan() {
                "– | –".to_string()
            } else {
                format!("{f0:.1} | {:.2}×", o / f0)
            };
            println!("| {name} | {o:.1} | {alone} | {f1:.1} | {:.2}× |", o / f1);
        }
    }
    println!("\n## Ratios against the shape with {with} readers, every round and their median\n");
    let heads: Vec<String> = (1..=rounds.len()).map(|k| format!("round {k}")).collect();
    println!("| | {} | median |", heads.join(" | "));
    println!("|---|{}---|", "---|".repeat(rounds.len()));
    for (i, (name, ..)) in rounds[0].iter().enumerate() {
        let each: Vec<f64> = rounds.iter().map(|r| r[i].1 / r[i].3).collect();
        let cells: Vec<String> = each.iter().map(|x| format!("{x:.2}×")).collect();
        println!(
            "| {name} | {} | **{:.2}×** |",
            cells.join(" | "),
            median(each)
        );
    }
}
