//! `serverload`: what one server tick costs with many clients, by phase:
//! the world step, and the replication of every client (one real sans-IO
//! [`crumple_shared::session::ServerSession`] per client over a simulated
//! link in virtual time: its inbound acks, the tick's delta and transform
//! coding under the budget, the datagrams handed over), for 8, 32 and 64
//! cars × 8, 32 and 64 clients (`--quick`: 8 and 64). The cars charge their walls as in
//! `bandwidth` (reversing 8 m after each impact), so at any tick some are
//! crashing and some are driving.
//!
//! The tick's share of the budget is the replication's time plus the
//! world's best time over the runs with as many cars: the world does not
//! depend on the clients, so those runs step the same world (checked: their
//! end states' digests agree), and the machine's noise is in the spread of
//! those times, not in the cost.
//!
//! What it does not measure: the clients' own work (other machines; it runs
//! here, untimed, to acknowledge), QUIC's encryption and sockets (the
//! server's driver, `crumple-server`), and the accept path (each client
//! joins before the timed ticks).

use std::sync::Arc;
use std::time::Instant;

use crumple_shared::session::{SessionParams, SharedDeltaStats, SharedDeltas};
use crumple_shared::world::CarModel;
use serde_json::{json, Value};

use crate::link::Link;
use crate::output::{f, round, Csv};
use crate::wall_row::{self, Chargers};
use crate::{car, progress, LabError, RunOptions};

/// The tick budget at 60 Hz, ms.
const BUDGET_MS: f64 = 1000.0 / 60.0;
const CONTROL_POINTS: u32 = 60;
/// Ticks before timing starts: every client joined, the cars at their
/// walls (the first impacts come about 2 s after the start).
const WARM_TICKS: u64 = 120;
/// Datagram loss of every link, each way, in the lossy run.
const LOSSY: f64 = 0.05;

/// The columns of `serverload.csv`, in order.
pub const COLUMNS: [&str; 10] = [
    "cars",
    "clients",
    "deforming_cars",
    "world_ms",
    "sessions_ms",
    "session_us_per_client",
    "tick_ms",
    "tick_max_ms",
    "tick_budget_fraction",
    "shared_delta_fraction",
];

/// Mean figures of one configuration over its timed ticks.
struct Load {
    cars: u32,
    clients: u32,
    /// Cars in contact and deforming, mean per timed tick.
    deforming_cars: f64,
    world_ms: f64,
    sessions_ms: f64,
    tick_max_ms: f64,
    /// The world's state digest after the last tick.
    world_digest: u64,
    /// Of the damage deltas the sessions asked for, the fraction handed
    /// out already encoded (another client had the same baseline).
    shared_fraction: f64,
}

impl Load {
    fn tick_ms(&self) -> f64 {
        self.world_ms + self.sessions_ms
    }
}

/// One configuration: `cars` × `clients` over links losing `loss` of their
/// datagrams; `share`: the sessions share one delta cache, as the server's
/// do (else each has its own, the baseline of the same run).
#[derive(Clone, Copy)]
struct Config {
    cars: u32,
    clients: u32,
    loss: f64,
    share: bool,
}

fn measure(model: &Arc<CarModel>, cfg: Config, ticks: u64) -> Result<Load, LabError> {
    let Config {
        cars,
        clients,
        loss,
        share,
    } = cfg;
    let mut world = wall_row::build(model, cars)?;
    let mut chargers = Chargers::new(cars, 8.0, true);
    let mut links: Vec<Link> = (0..clients)
        .map(|i| Link::new(i, SessionParams::default(), loss))
        .collect();
    let n = if share { 1 } else { clients as usize };
    let mut caches: Vec<SharedDeltas> = std::iter::repeat_with(SharedDeltas::new).take(n).collect();
    let counts = |caches: &[SharedDeltas]| {
        caches
            .iter()
            .fold(SharedDeltaStats::default(), |sum, c| sum + c.stats())
    };
    let (mut world_s, mut sessions_s, mut max_s) = (0.0, 0.0, 0.0f64);
    let mut deforming = 0u64;
    let mut timed_from = SharedDeltaStats::default();
    for tick in 0..WARM_TICKS + ticks {
        let now_ms = tick * 1000 / 60;
        let inputs = chargers.inputs(&world)?;
        if tick == WARM_TICKS {
            timed_from = counts(&caches);
        }
        let t0 = Instant::now();
        let stats = world.step(&inputs);
        let t1 = Instant::now();
        for (k, link) in links.iter_mut().enumerate() {
            link.serve(&world, &mut caches[k % n], now_ms);
        }
        let t2 = Instant::now();
        for link in &mut links {
            link.receive(now_ms);
        }
        if tick >= WARM_TICKS {
            world_s += (t1 - t0).as_secs_f64();
            sessions_s += (t2 - t1).as_secs_f64();
            max_s = max_s.max((t2 - t0).as_secs_f64());
            deforming += u64::from(stats.deforming_cars);
        }
    }
    let per_tick_ms = |s: f64| s * 1000.0 / ticks as f64;
    Ok(Load {
        cars,
        clients,
        deforming_cars: deforming as f64 / ticks as f64,
        world_ms: per_tick_ms(world_s),
        sessions_ms: per_tick_ms(sessions_s),
        tick_max_ms: max_s * 1000.0,
        world_digest: world.state_digest().0,
        shared_fraction: (counts(&caches) - timed_from).shared_fraction(),
    })
}

/// Runs the experiment.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    crate::output::ensure_dir(&opts.out)?;
    let car = car::load_run(opts)?;
    let model = Arc::new(CarModel::new(&car.mesh, CONTROL_POINTS, 1270.0)?);
    let (counts, ticks): (&[u32], u64) = if opts.quick {
        (&[8, 64], 30)
    } else {
        (&[8, 32, 64], 300)
    };
    let pb = progress::bar((counts.len() * counts.len() + 2) as u64, "serverload");
    let mut loads = Vec::new();
    for &cars in counts {
        for &clients in counts {
            let cfg = Config {
                cars,
                clients,
                loss: 0.0,
                share: true,
            };
            loads.push(measure(&model, cfg, ticks)?);
            pb.inc(1);
        }
    }
    let largest = loads
        .last()
        .ok_or_else(|| LabError::Empty("serverload: no configuration ran".into()))?;
    let largest_cfg = Config {
        cars: largest.cars,
        clients: largest.clients,
        loss: 0.0,
        share: true,
    };
    // The largest again with every session encoding its own deltas (what
    // sharing saves, in the same run), and with every link losing its own
    // datagrams (the clients' baselines drift apart, fewer are shared).
    let unshared = measure(
        &model,
        Config {
            share: false,
            ..largest_cfg
        },
        ticks,
    )?;
    pb.inc(1);
    let lossy = measure(
        &model,
        Config {
            loss: LOSSY,
            ..largest_cfg
        },
        ticks,
    )?;
    pb.inc(1);
    pb.finish_and_clear();
    // The world's work depends on the cars alone (the links never feed back
    // into it): every run of 64 cars steps the same world, tick for tick,
    // so the best of their world times is its cost on this machine, the
    // others having met a busier host (on the 2-core machines these are run
    // on, the same world took 5.6 to 8.9 ms a tick from one run to the next).
    let same: Vec<&Load> = (loads.iter().chain([&unshared, &lossy]))
        .filter(|l| l.cars == largest.cars)
        .collect();
    if same.iter().any(|l| l.world_digest != largest.world_digest) {
        return Err(LabError::Inconsistent(format!(
            "serverload: the {}-car worlds ended in different states",
            largest.cars
        )));
    }
    let world_runs: Vec<f64> = same.iter().map(|l| l.world_ms).collect();
    let world_best = world_runs.iter().copied().fold(f64::INFINITY, f64::min);
    let fraction = |l: &Load| (world_best + l.sessions_ms) / BUDGET_MS;
    let mut csv = Csv::new(&COLUMNS);
    for l in &loads {
        csv.row(&[
            l.cars.to_string(),
            l.clients.to_string(),
            f(l.deforming_cars),
            f(l.world_ms),
            f(l.sessions_ms),
            f(l.sessions_ms * 1000.0 / f64::from(l.clients)),
            f(l.tick_ms()),
            f(l.tick_max_ms),
            f(l.tick_ms() / BUDGET_MS),
            f(l.shared_fraction),
        ]);
    }
    csv.write(&opts.out, "serverload.csv")?;
    Ok(json!({
        "experiment": "serverload",
        "mesh": car.name,
        "quick": opts.quick,
        "control_points": CONTROL_POINTS,
        "timed_ticks": ticks,
        "budget_ms": round(BUDGET_MS, 3),
        "tick_budget_fraction_64_cars_64_clients": round(fraction(largest), 3),
        "world_ms_64_cars": round(world_best, 3),
        "world_ms_64_cars_runs": world_runs.iter().map(|&w| round(w, 3)).collect::<Vec<_>>(),
        "deforming_cars_64_cars": round(largest.deforming_cars, 2),
        "sessions_ms_64_cars_64_clients": round(largest.sessions_ms, 3),
        "session_us_per_client_64_cars": round(largest.sessions_ms * 1000.0 / f64::from(largest.clients), 1),
        "shared_delta_fraction_64_cars_64_clients": round(largest.shared_fraction, 3),
        "sessions_ms_64_cars_64_clients_unshared": round(unshared.sessions_ms, 3),
        "sharing_speedup_sessions_64_cars_64_clients": round(unshared.sessions_ms / largest.sessions_ms, 2),
        "lossy_link_loss": LOSSY,
        "tick_budget_fraction_64_cars_64_clients_lossy": round(fraction(&lossy), 3),
        "sessions_ms_64_cars_64_clients_lossy": round(lossy.sessions_ms, 3),
        "shared_delta_fraction_64_cars_64_clients_lossy": round(lossy.shared_fraction, 3),
        "runs": loads.iter().map(|l| json!({
            "cars": l.cars,
            "clients": l.clients,
            "deforming_cars": round(l.deforming_cars, 2),
            "world_ms": round(l.world_ms, 3),
            "sessions_ms": round(l.sessions_ms, 3),
            "session_us_per_client": round(l.sessions_ms * 1000.0 / f64::from(l.clients), 1),
            "tick_ms": round(l.tick_ms(), 3),
            "tick_max_ms": round(l.tick_max_ms, 3),
            "tick_budget_fraction": round(l.tick_ms() / BUDGET_MS, 3),
            "shared_delta_fraction": round(l.shared_fraction, 3),
        })).collect::<Vec<_>>(),
    }))
}
