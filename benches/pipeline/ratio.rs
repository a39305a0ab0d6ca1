//! Each round's latencies against the floors measured before and after it, with how quiet the
//! machine was: a round whose floor was disturbed is shown but not counted.

use crate::cpu::Sched;
use crate::floor::{reader_median, Floor};
use crate::quiet::Quiet;
use crate::realtime::Ours;
use crate::stats::{median, Pct};
use crate::MONITORS;

/// Picks a quantile of a [`Pct`] (µs).
type Quantile = fn(&Pct) -> f64;
/// Picks the floor's hop that matches one of ours.
type FloorHop = fn(&Floor) -> Pct;
/// One of our hops: its name, what it is compared with, ours, the floor's, the goals at p50
/// and p99.
type Hop<'a> = (&'a str, &'a str, &'a Pct, FloorHop, [Option<f64>; 2]);

/// A floor whose tail is more than this many times the quietest floor of the run (or a
/// measurement beside which the rest of the machine kept [`MAX_FOREIGN`] cores busy) makes
/// its rounds' ratios untrustworthy: they are flagged and left out of the medians.
const DISTURBED: f64 = 2.0;
/// Cores of other work beside a measurement past which it is flagged.
const MAX_FOREIGN: f64 = 0.3;

/// One ratio row of a round, µs: ours, the floor alone, the floor with readers, and the goal
/// for ours over the latter.
struct Row {
    name: String,
    ours: f64,
    alone: f64,
    with: f64,
    goal: Option<f64>,
}

/// The ratio rows of one round, against the floors around it (pooled: their median).
fn ratio_rows(ours: &Ours, around: &[&Vec<Floor>]) -> Vec<Row> {
    // around[..][0]: the shape alone; [..][1]: with a reader per monitor.
    let floor =
        |i: usize, f: &dyn Fn(&Floor) -> f64| median(around.iter().map(|r| f(&r[i])).collect());
    let quantiles: [(&str, Quantile); 2] = [("p50", |p| p.p50), ("p99", |p| p.p99)];
    // A hop's p50 and p99 rows, the p50 one saying what it is compared with.
    let name = |hop: &str, q: &str, against: &str| match q {
        "p50" => format!("{hop} p50 ({against})"),
        _ => format!("{hop} {q}"),
    };
    let mut rows = Vec::new();
    // The goals: the decoupler's hops 1.2× at p50 and 1.5× at p99, the monitors 1.5× at p99.
    let hops: [Hop; 3] = [
        (
            "target → command",
            "vs relay ping/0 → ping/1",
            &ours.decoupler,
            |f| f.relay[0].0,
            [Some(1.2), Some(1.5)],
        ),
        (
            "command → state",
            "the sync shift; vs drive ping/1 → ping/2",
            &ours.drive,
            |f| f.drive,
            [None, None],
        ),
        (
            "state → estimate",
            "vs relay ping/2 → ping/3",
            &ours.estimate,
            |f| f.relay[1].0,
            [Some(1.2), Some(1.5)],
        ),
    ];
    for (hop, against, mine, of, goals) in hops {
        for ((q, at), goal) in quantiles.into_iter().zip(goals) {
            rows.push(Row {
                name: name(hop, q, against),
                ours: at(mine),
                alone: floor(0, &|f| at(&of(f))),
                with: floor(1, &|f| at(&of(f))),
                goal,
            });
        }
    }
    let goals = [None, Some(1.5)];
    for (((q, at), mine), goal) in quantiles
        .into_iter()
        .zip([&ours.hop_p50, &ours.hop_p99])
        .zip(goals)
    {
        let watchers = |f: &Floor| reader_median(f, at);
        rows.push(Row {
            name: name("monitor hop", q, "publish → monitor vs reader"),
            ours: median(mine.clone()),
            alone: f64::NAN,
            with: floor(1, &watchers),
            goal,
        });
    }
    rows
}

/// A floor's tail with readers (µs): the relay's two hops' p99 and its readers' median p99.
fn tail(f: &[Floor]) -> [f64; 3] {
    let w = &f[1];
    [
        w.relay[0].0.p99,
        w.relay[1].0.p99,
        reader_median(w, |p| p.p99),
    ]
}

/// Why a round's ratios cannot be trusted, if they cannot: a floor around it whose tail is
/// more than [`DISTURBED`] times the quietest floor's, other work beside it, or a run that
/// ended in a protective stop.
fn disturbed(ours: &Ours, around: &[&Vec<Floor>], quietest: [f64; 3]) -> Option<String> {
    let mut why = Vec::new();
    for (k, f) in around.iter().enumerate() {
        let when = ["before", "after"][k];
        let worst = tail(f)
            .iter()
            .zip(quietest)
            .map(|(t, q)| t / q)
            .fold(0.0, f64::max);
        if worst > DISTURBED {
            why.push(format!(
                "the floor {when} it has a tail {worst:.1}× the quietest"
            ));
        }
        let other = f.iter().map(|m| m.quiet.foreign).fold(0.0, f64::max);
        if other > MAX_FOREIGN {
            why.push(format!(
                "{other:.2} cores of other work beside the floor {when} it"
            ));
        }
    }
    if let Some(stop) = &ours.stopped {
        why.push(format!("the run ended in a protective stop ({stop})"));
    }
    if ours.quiet.foreign > MAX_FOREIGN {
        why.push(format!(
            "{:.2} cores of other work beside it",
            ours.quiet.foreign
        ));
    }
    (!why.is_empty()).then(|| why.join("; "))
}

fn quiet_cell(q: &Quiet) -> String {
    format!("{:.2} / {:.2}", q.load, q.foreign)
}

pub(crate) fn ratio(ours: &[Ours], floors: &[Vec<Floor>]) {
    let quietest = floors
        .iter()
        .map(|f| tail(f))
        .fold([f64::INFINITY; 3], |a, t| {
            [a[0].min(t[0]), a[1].min(t[1]), a[2].min(t[2])]
        });
    let around = |k: usize| [&floors[k], &floors[k + 1]];
    let rounds: Vec<_> = (0..ours.len())
        .map(|k| ratio_rows(&ours[k], &around(k)))
        .collect();
    let flags: Vec<Option<String>> = (0..ours.len())
        .map(|k| disturbed(&ours[k], &around(k), quietest))
        .collect();
    let with = MONITORS + 1;
    for (k, rows) in rounds.iter().enumerate() {
        println!(
            "\n## Round {}: per-hop latency against the floors before and after it\n",
            k + 1
        );
        let [before, after] = around(k);
        println!(
            "Load average / other work (cores) at the floor before, the round, the floor after: \
             {}, {}, {}.{}\n",
            quiet_cell(&before[1].quiet),
            quiet_cell(&ours[k].quiet),
            quiet_cell(&after[1].quiet),
            flags[k]
                .as_ref()
                .map_or(String::new(), |why| format!(" **Disturbed**: {why}."))
        );
        println!("| | ours µs | shape alone µs | ratio | shape + {with} readers µs | ratio |");
        println!("|---|---|---|---|---|---|");
        for r in rows {
            let alone = if r.alone.is_nan() {
                "– | –".to_string()
            } else {
                format!("{:.1} | {:.2}×", r.alone, r.ours / r.alone)
            };
            println!(
                "| {} | {:.1} | {alone} | {:.1} | {:.2}× |",
                r.name,
                r.ours,
                r.with,
                r.ours / r.with
            );
        }
    }
    summary(&rounds, &flags, ours, floors, quietest);
    cpu_summary(ours, floors);
}

/// A row of [`cpu_summary`]: its name, which of our processes and which of the floor's (by
/// name).
type CpuRow<'a> = (&'a str, &'a dyn Fn(&str) -> bool, &'a dyn Fn(&str) -> bool);

/// On-CPU µs per run of our processes against the floor's in their places (with readers,
/// the floors around each round pooled): what each wake-up costs the processors beyond bare
/// iceoryx2's.
fn cpu_summary(ours: &[Ours], floors: &[Vec<Floor>]) {
    let on_cpu = |named: &mut dyn Iterator<Item = (&String, &Sched)>,
                  pick: &dyn Fn(&str) -> bool| {
        median(
            named
                .filter(|(n, _)| pick(n))
                .map(|(_, s)| s.per_run_us().0)
                .collect(),
        )
    };
    let ours_of = |o: &Ours, pick: &dyn Fn(&str) -> bool| on_cpu(&mut o.sched.iter(), pick);
    let floor_of = |k: usize, pick: &dyn Fn(&str) -> bool| {
        let mut named = floors[k..=k + 1]
            .iter()
            .flat_map(|f| f[1].sched.iter().map(|(n, s)| (n, s)));
        on_cpu(&mut named, pick)
    };
    println!(
        "\n## CPU per wake-up: on-CPU µs per run, ours against the floor's process in its place \
         (its µs in brackets)\n"
    );
    let heads: Vec<String> = (1..=ours.len()).map(|k| format!("round {k}")).collect();
    println!("| | {} |", heads.join(" | "));
    println!("|---|{}", "---|".repeat(ours.len()));
    let rows: [CpuRow; 4] = [
        ("planner vs origin", &|n| n == "planner", &|n| n == "origin"),
        ("decoupler vs relay", &|n| n == "decoupler", &|n| {
            n == "relay"
        }),
        ("recorder vs reader 1", &|n| n == "recorder", &|n| {
            n == "reader 1"
        }),
        (
            "monitors vs readers 2–4 (medians)",
            &|n| n.starts_with("monitor "),
            &|n| n.starts_with("reader ") && n != "reader 1",
        ),
    ];
    for (name, mine, theirs) in rows {
        let cells: Vec<String> = ours
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let (a, b) = (ours_of(o, mine), floor_of(k, theirs));
                format!("{a:.1} ({b:.1}) {:.2}×", a / b)
            })
            .collect();
        println!("| {name} | {} |", cells.join(" | "));
    }
}

/// The table of every round's ratios, each with the floor's own figure beside it, and the
/// median of the undisturbed rounds.
fn summary(
    rounds: &[Vec<Row>],
    flags: &[Option<String>],
    ours: &[Ours],
    floors: &[Vec<Floor>],
    quietest: [f64; 3],
) {
    let with = MONITORS + 1;
    let counted: Vec<usize> = (0..rounds.len()).filter(|&k| flags[k].is_none()).collect();
    // With every round disturbed, the median of them all, said so.
    let (counted, said) = match counted.is_empty() {
        true => (
            (0..rounds.len()).collect(),
            format!(
                "none of {}: every round was disturbed, so the median and the last column are of \
                 all of them",
                rounds.len()
            ),
        ),
        false => {
            let said = format!("{} of {}", counted.len(), rounds.len());
            (counted, said)
        }
    };
    println!(
        "\n## Ratios against the shape with {with} readers (the floor's own µs in brackets), \
         every round and the median of the rounds counted\n"
    );
    println!(
        "Quietest floor of the run, tail µs (relay hops' p99, readers' p99): {:.1}, {:.1}, {:.1}. \
         A round is left out of the median (its ratios in brackets) when a floor around it has a \
         tail more than {DISTURBED}× that, other work beside it used more than {MAX_FOREIGN} \
         cores, or the run ended in a protective stop. Counted: {said}.\n",
        quietest[0], quietest[1], quietest[2],
    );
    let heads: Vec<String> = (1..=rounds.len()).map(|k| format!("round {k}")).collect();
    println!("| | {} | median | goal | met |", heads.join(" | "));
    println!("|---|{}---|---|---|", "---|".repeat(rounds.len()));
    let quiet: Vec<String> = (0..rounds.len())
        .map(|k| {
            let f = |i: usize| quiet_cell(&floors[i][1].quiet);
            format!("{} ({} · {})", quiet_cell(&ours[k].quiet), f(k), f(k + 1))
        })
        .collect();
    println!(
        "| load average / other work, cores (floors before · after) | {} | | | |",
        quiet.join(" | ")
    );
    for (i, row) in rounds[0].iter().enumerate() {
        let each: Vec<f64> = rounds.iter().map(|r| r[i].ours / r[i].with).collect();
        let cells: Vec<String> = rounds
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let cell = format!("{:.2}× ({:.0})", each[k], r[i].with);
                match flags[k] {
                    Some(_) => format!("[{cell}]"),
                    None => cell,
                }
            })
            .collect();
        let m = median(counted.iter().map(|&k| each[k]).collect());
        let (goal, met) = match row.goal {
            Some(g) => {
                let met = counted.iter().filter(|&&k| each[k] <= g).count();
                (format!("≤ {g}×"), format!("{met}/{}", counted.len()))
            }
            None => (String::new(), String::new()),
        };
        println!(
            "| {} | {} | **{m:.2}×** | {goal} | {met} |",
            row.name,
            cells.join(" | ")
        );
    }
}
