//! Runs each example program against a real server on 127.0.0.1 (started
//! in this process; `custom-car` starts its own) and checks what it
//! printed. Every run is bounded in time and killed past it.

#![allow(clippy::unwrap_used)]

use std::io::Read;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crumple_server::{ServerArgs, ServerHandle};

/// What a finished example printed.
struct Ran {
    status: ExitStatus,
    lines: Vec<Value>,
    stderr: String,
}

impl Ran {
    /// The first line with `key`.
    fn find(&self, key: &str) -> Option<&Value> {
        self.lines.iter().find_map(|l| l.get(key))
    }
}

/// Runs `bin` with `args`, killed after `limit`.
async fn run(bin: &str, args: &[String], limit: Duration) -> Ran {
    let mut child = Command::new(bin)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let reader = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let out = reader(Box::new(child.stdout.take().unwrap()));
    let err = reader(Box::new(child.stderr.take().unwrap()));
    let until = Instant::now() + limit;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{bin} ran past {limit:?}; stderr: {}", err.join().unwrap());
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let stdout = out.join().unwrap();
    let lines = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{bin}: {e}: {l}")))
        .collect();
    Ran {
        status,
        lines,
        stderr: err.join().unwrap(),
    }
}

async fn server(cars: u32, ai_seconds: f64) -> ServerHandle {
    let mut a = ServerArgs::loopback();
    a.cars = cars;
    a.control_points = 24;
    a.ai_seconds = ai_seconds;
    a.metrics_every_s = 3600;
    crumple_server::start(a).await.unwrap()
}

fn flags(s: &ServerHandle) -> Vec<String> {
    vec![
        "--server".into(),
        s.local_addr.to_string(),
        "--cert-sha256".into(),
        s.cert_sha256.clone(),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn game_loop_drives_and_renders_interpolated_transforms() {
    let s = server(3, 3.0).await;
    let mut args = flags(&s);
    args.extend(["--seconds".into(), "3".into()]);
    let ran = run(
        env!("CARGO_BIN_EXE_game-loop"),
        &args,
        Duration::from_secs(30),
    )
    .await;
    assert!(ran.status.success(), "{}", ran.stderr);
    let sum = ran.find("summary").unwrap();
    println!("{sum}");
    assert_eq!(sum["frames"], 180);
    assert_eq!(sum["car"], 0);
    assert_eq!(sum["cars"], 3);
    assert_eq!(sum["left_cleanly"], true);
    // A keyframe's damage event per car at least.
    assert!(sum["damage_events"].as_u64().unwrap() >= 3);
    // Three cars a frame once the first transforms are in, nearly all
    // between two snapshots (the rest at the start, or brief
    // extrapolation over a late datagram).
    let poses = sum["poses"].as_u64().unwrap();
    let interpolated = sum["kinds"]["interpolated"].as_u64().unwrap_or(0);
    assert!(poses > 3 * 150, "{poses} poses");
    assert!(interpolated * 10 >= poses * 8, "{interpolated} of {poses}");
    assert!(sum["own_car_moved_m"].as_f64().unwrap() > 2.0, "{sum}");
    let frames = ran
        .lines
        .iter()
        .filter(|l| l.get("frame").is_some())
        .count();
    assert!(frames >= 5);
    assert!(ran
        .lines
        .iter()
        .any(|l| l["event"] == "welcome" && l["car"] == 0));
    s.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn custom_car_client_mesh_equals_the_servers() {
    let ran = run(
        env!("CARGO_BIN_EXE_custom-car"),
        &["--seconds".into(), "2".into()],
        Duration::from_secs(40),
    )
    .await;
    assert!(ran.status.success(), "{}", ran.stderr);
    let sum = ran.find("summary").unwrap();
    println!("{sum}");
    assert_eq!(sum["all_equal"], true);
    assert_eq!(sum["settled"], true);
    assert_eq!(sum["car"], 0);
    assert!(
        sum["dented_after_s"].as_f64().is_some(),
        "never hit the wall"
    );
    let cars: Vec<&Value> = ran
        .lines
        .iter()
        .filter(|l| l.get("equal").is_some())
        .collect();
    assert_eq!(cars.len(), 2);
    // The comparison is of a dented van, not only of the rest mesh.
    assert!(
        cars[0]["damaged_points"].as_u64().unwrap() > 0,
        "{}",
        cars[0]
    );
    for c in cars {
        assert_eq!(c["asset"], "box-van");
        assert_eq!(c["equal"], true);
        assert_eq!(c["mesh_digest"], c["server_mesh_digest"]);
        assert!(c["vertices"].as_u64().unwrap() > 0);
    }
    assert!(ran
        .lines
        .iter()
        .any(|l| l["event"] == "spawned" && l["asset"] == "box-van"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn driving_bot_reaches_its_target_and_stops() {
    let s = server(1, 0.0).await;
    let mut args = flags(&s);
    args.extend([
        "--target".into(),
        "14,16".into(),
        "--limit".into(),
        "25".into(),
    ]);
    let ran = run(
        env!("CARGO_BIN_EXE_driving-bot"),
        &args,
        Duration::from_secs(40),
    )
    .await;
    assert!(
        ran.status.success(),
        "{}\n{:?}",
        ran.stderr,
        ran.lines.last()
    );
    let arrived = ran.find("arrived").unwrap();
    println!("{arrived}");
    assert!(arrived["dist_m"].as_f64().unwrap() <= 3.0);
    // It starts at (22, 0) facing +Z: 18 m away, with a turn to make.
    assert!(arrived["travelled_m"].as_f64().unwrap() > 10.0);
    s.shutdown().await;
}
