//! End to end, issue 11: the live viewer in a real browser. A real server
//! (its built-in arena: AI cars crash within seconds), the viewer joined to
//! it over QUIC, and headless Chromium on the viewer's page, opened before
//! the crash so the dent arrives as live range updates. After the crash the
//! server stops (the scene freezes), the page is screenshotted through the
//! DevTools protocol, and the PNG is checked: the picked (most damaged) car
//! is drawn, and the heat map shows its dent (hot colours around the dent,
//! cold blue on the rest of the car).
//!
//! A second test restarts the server under the viewer.
//!
//! Skips with a message when no Chromium is installed, unless
//! `CRUMPLE_REQUIRE_BROWSER=1` (set by `.ci/run`), which makes it fail.
//! `CRUMPLE_VIEWER_SCREENSHOT=FILE` keeps the screenshot (docs/viewer.png).

#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;

use crumple_client::view::{self, FeedConfig};
use crumple_tests::{pin_of, test_args};

/// The whole test's bound.
const BOUND: Duration = Duration::from_secs(60);
const WIDTH: u32 = 960;
const HEIGHT: u32 = 640;

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CRUMPLE_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Kills the browser we started when the test ends, however it ends.
struct Browser {
    child: Child,
    _profile: tempfile::TempDir,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts headless Chromium with a DevTools port; its browser endpoint.
/// A viewer of the server at `server` on an ephemeral loopback port, at the
/// CLI's default update rates.
async fn viewer_of(server: std::net::SocketAddr, pin: crumple_client::Pin) -> view::ViewHandle {
    view::start(
        "127.0.0.1:0".parse().unwrap(),
        FeedConfig {
            server,
            pin,
            token: String::new(),
            assets: None,
            pose_hz: view::feed::DEFAULT_POSE_HZ,
            mesh_hz: view::feed::DEFAULT_MESH_HZ,
        },
    )
    .await
    .unwrap()
}

fn launch(exe: &PathBuf) -> (Browser, String) {
    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--no-default-browser-check",
            "--disable-extensions",
            "--remote-debugging-port=0",
            &format!("--window-size={WIDTH},{HEIGHT}"),
            &format!("--user-data-dir={}", profile.path().display()),
            "about:blank",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if let Some(at) = line.find("ws://") {
                let _ = tx.send(line[at..].trim().to_owned());
            }
        }
    });
    let browser = Browser {
        child,
        _profile: profile,
    };
    let ws = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("chromium printed no DevTools endpoint within 20 s");
    (browser, ws)
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A DevTools protocol connection, one page session.
struct Cdp {
    ws: Ws,
    next: u64,
    session: Option<String>,
}

impl Cdp {
    async fn call(&mut self, method: &str, params: Value) -> Value {
        self.next += 1;
        let id = self.next;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        self.ws.send(Message::text(msg.to_string())).await.unwrap();
        loop {
            let m = self.ws.next().await.unwrap().unwrap();
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["id"] == json!(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
    }

    async fn eval(&mut self, expr: &str) -> Value {
        let r = self
            .call(
                "Runtime.evaluate",
                json!({ "expression": expr, "returnByValue": true }),
            )
            .await;
        r["result"]["value"].clone()
    }

    /// Polls `expr` until it is true (bounded).
    async fn wait_for(&mut self, expr: &str, within: Duration) {
        let deadline = Instant::now() + within;
        loop {
            if self.eval(expr).await == json!(true) {
                return;
            }
            let state = self
                .eval("JSON.stringify([crumpleView.ready, crumpleView.frames, crumpleView.messages, crumpleView.error])")
                .await;
            assert!(
                Instant::now() < deadline,
                "page never got to {expr} (ready, frames, messages, error: {state})"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
}

/// What the screenshot shows in the picked car's box and around its dent.
#[derive(Debug)]
struct Pixels {
    /// Pixels in the car's box that are not background or grid (saturated).
    car: usize,
    /// Car pixels coloured hot (red over blue): yellow to red.
    hot: usize,
    /// Car pixels coloured cold (blue dominant).
    cold: usize,
    /// Hot pixels within `DENT_RADIUS` of the dent's screen point.
    dent_hot: usize,
    /// Car pixels within `DENT_RADIUS` of the dent.
    dent_car: usize,
    /// Mean red minus blue over car pixels near the dent and elsewhere.
    dent_heat: f64,
    rest_heat: f64,
}

const DENT_RADIUS: f64 = 45.0;

fn analyse(png_bytes: &[u8], bx: [f64; 4], dent: [f64; 2]) -> Pixels {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (WIDTH, HEIGHT));
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{:?}", info.color_type);
    let mut p = Pixels {
        car: 0,
        hot: 0,
        cold: 0,
        dent_hot: 0,
        dent_car: 0,
        dent_heat: 0.0,
        rest_heat: 0.0,
    };
    let (mut dent_sum, mut rest_sum, mut rest_n) = (0.0, 0.0, 0usize);
    let x0 = bx[0].max(0.0) as u32;
    let y0 = bx[1].max(0.0) as u32;
    let x1 = (bx[2].min(f64::from(WIDTH - 1))) as u32;
    let y1 = (bx[3].min(f64::from(HEIGHT - 1))) as u32;
    for y in y0..=y1 {
        for x in x0..=x1 {
            let at = (y as usize * WIDTH as usize + x as usize) * channels;
            let [r, g, b] = [buf[at], buf[at + 1], buf[at + 2]].map(i32::from);
            let sat = r.max(g).max(b) - r.min(g).min(b);
            if sat < 40 {
                continue; // background, grid, or a greyed car
            }
            p.car += 1;
            let hot = r > b + 60;
            let cold = b > r + 40 && b > g;
            p.hot += usize::from(hot);
            p.cold += usize::from(cold);
            let near = (f64::from(x) - dent[0]).hypot(f64::from(y) - dent[1]) <= DENT_RADIUS;
            let heat = f64::from(r - b);
            if near {
                p.dent_car += 1;
                p.dent_hot += usize::from(hot);
                dent_sum += heat;
            } else {
                rest_sum += heat;
                rest_n += 1;
            }
        }
    }
    p.dent_heat = dent_sum / p.dent_car.max(1) as f64;
    p.rest_heat = rest_sum / rest_n.max(1) as f64;
    p
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_viewer_draws_the_dent_in_a_real_browser() {
    let Some(exe) = chromium() else {
        let required = std::env::var("CRUMPLE_REQUIRE_BROWSER").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "CRUMPLE_REQUIRE_BROWSER=1 but no chromium on PATH (apt-get install chromium)"
        );
        eprintln!(
            "SKIPPED e2e_viewer: no chromium on PATH (install chromium, or set CRUMPLE_CHROMIUM)"
        );
        return;
    };
    tokio::time::timeout(BOUND, run(exe)).await.unwrap();
}

async fn run(exe: PathBuf) {
    let t0 = Instant::now();
    let mut args = test_args();
    // The AI crashes for 5 s, then brakes; the cars come to rest.
    args.cars = 4;
    args.control_points = 60;
    args.ai_seconds = 5.0;
    args.seed = 3;
    let server = crumple_server::start(args).await.unwrap();
    let viewer = viewer_of(server.local_addr, pin_of(&server)).await;
    let hub = viewer.hub.clone();

    // The page, before the crash.
    let (_browser, endpoint) = launch(&exe);
    let (ws, _) = tokio_tungstenite::connect_async(endpoint.as_str())
        .await
        .unwrap();
    let mut cdp = Cdp {
        ws,
        next: 0,
        session: None,
    };
    let target = cdp
        .call("Target.createTarget", json!({ "url": "about:blank" }))
        .await;
    let attached = cdp
        .call(
            "Target.attachToTarget",
            json!({ "targetId": target["targetId"], "flatten": true }),
        )
        .await;
    cdp.session = Some(attached["sessionId"].as_str().unwrap().to_owned());
    cdp.call(
        "Emulation.setDeviceMetricsOverride",
        json!({ "width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": false }),
    )
    .await;
    let url = format!("{}?focus=damaged&hud=0", viewer.url());
    cdp.call("Page.navigate", json!({ "url": url })).await;
    cdp.wait_for(
        "window.crumpleView !== undefined && crumpleView.ready && crumpleView.frames > 0",
        Duration::from_secs(20),
    )
    .await;
    println!("page ready after {:.1} s", t0.elapsed().as_secs_f64());

    // Wait for a real dent (5 cm) and for the AI to stop and the cars to
    // settle, then stop the server: the scene freezes.
    let deadline = Instant::now() + Duration::from_secs(25);
    loop {
        let dented = hub.summary().iter().any(|c| c.max_disp_m >= 0.05);
        if dented && t0.elapsed() >= Duration::from_secs(8) {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "no car dented by 5 cm: {:?}",
            hub.summary()
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    server.shutdown().await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let summary = hub.summary();
    let stats = hub.stats();
    println!("scene: {summary:?}");
    println!("sent: {stats:?}");
    let worst = summary
        .iter()
        .max_by(|a, b| a.max_disp_m.total_cmp(&b.max_disp_m))
        .unwrap();

    // The page holds what the hub holds, and picked the most damaged car.
    cdp.wait_for(
        &format!(
            "crumpleView.picked === {} && Math.abs(crumpleView.probe().maxDisp - {}) < 2e-4",
            worst.car, worst.max_disp_m
        ),
        Duration::from_secs(10),
    )
    .await;
    // Two more frames after the last change.
    let f = cdp.eval("crumpleView.frames").await.as_u64().unwrap();
    cdp.eval("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        .await;
    let page = cdp
        .eval("JSON.stringify({probe: crumpleView.probe(), rangeVertices: crumpleView.rangeVertices, messages: crumpleView.messages, bytes: crumpleView.bytes, frames: crumpleView.frames, error: crumpleView.error})")
        .await;
    let page: Value = serde_json::from_str(page.as_str().unwrap()).unwrap();
    println!("page: {page}");
    assert_eq!(page["error"], Value::Null);
    assert!(page["frames"].as_u64().unwrap() >= f);
    // The dent reached the page as live range updates, not only in the
    // full state it got on connecting.
    assert!(
        page["rangeVertices"].as_u64().unwrap() >= worst.dented_vertices as u64,
        "range updates carried {} vertices, the worst car alone has {} dented",
        page["rangeVertices"],
        worst.dented_vertices
    );

    let shot = cdp
        .call("Page.captureScreenshot", json!({ "format": "png" }))
        .await;
    let png_bytes = base64::engine::general_purpose::STANDARD
        .decode(shot["data"].as_str().unwrap())
        .unwrap();
    if let Some(p) = std::env::var_os("CRUMPLE_VIEWER_SCREENSHOT") {
        std::fs::write(&p, &png_bytes).unwrap();
        println!("screenshot written to {}", PathBuf::from(p).display());
    }
    let probe = &page["probe"];
    let f64s = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let bx = f64s(&probe["box"]);
    let dent = f64s(&probe["dent"]);
    let px = analyse(&png_bytes, [bx[0], bx[1], bx[2], bx[3]], [dent[0], dent[1]]);
    let box_area = (bx[2] - bx[0]) * (bx[3] - bx[1]);
    println!(
        "pixels: {px:?}; car box {:.0}x{:.0} px at ({:.0}, {:.0}); dent at ({:.0}, {:.0}); {:.1} s",
        bx[2] - bx[0],
        bx[3] - bx[1],
        bx[0],
        bx[1],
        dent[0],
        dent[1],
        t0.elapsed().as_secs_f64()
    );
    // The car is drawn: it fills a good part of the frame and of its box.
    assert!(box_area > 40_000.0, "car box {box_area} px²");
    assert!(
        px.car as f64 > 0.3 * box_area,
        "{} car pixels in a box of {box_area:.0}",
        px.car
    );
    // The heat map shows the dent: hot pixels around it, cold on the rest.
    assert!(px.hot >= 300, "{} hot pixels", px.hot);
    assert!(px.cold >= 2_000, "{} cold pixels", px.cold);
    assert!(
        px.dent_hot * 4 >= px.dent_car,
        "{} of {} pixels around the dent are hot",
        px.dent_hot,
        px.dent_car
    );
    assert!(
        px.dent_heat > px.rest_heat + 100.0,
        "around the dent red-blue is {:.0}, elsewhere {:.0}",
        px.dent_heat,
        px.rest_heat
    );
    let _ = viewer.stop().await;
}

/// The viewer outlives a server restart: its spectator connects again,
/// the scene is emptied and filled with the new server's cars (here a
/// different number of them), and a page keeps being served throughout.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_viewer_follows_a_server_restart() {
    tokio::time::timeout(BOUND, async {
        let certs = tempfile::tempdir().unwrap();
        let mut args = test_args();
        args.cert_out = Some(certs.path().to_owned());
        args.cars = 3;
        let first = crumple_server::start(args.clone()).await.unwrap();
        let addr = first.local_addr;
        let viewer = viewer_of(addr, pin_of(&first)).await;
        let cars = |n: usize| {
            let hub = viewer.hub.clone();
            async move {
                let deadline = Instant::now() + Duration::from_secs(15);
                while hub.summary().len() != n {
                    assert!(Instant::now() < deadline, "{:?}", hub.summary());
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            }
        };
        cars(3).await;
        first.shutdown().await;
        // The same address and certificate, two cars.
        args.bind = addr;
        args.cars = 2;
        // (The first server's socket may take a moment to close.)
        let deadline = Instant::now() + Duration::from_secs(5);
        let second = loop {
            match crumple_server::start(args.clone()).await {
                Ok(s) => break s,
                Err(e) => {
                    assert!(Instant::now() < deadline, "restart: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        };
        cars(2).await;
        let page = tokio::net::TcpStream::connect(viewer.http_addr).await;
        assert!(page.is_ok());
        assert_eq!(viewer.stop().await.unwrap(), view::FeedEnd::Stopped);
        second.shutdown().await;
    })
    .await
    .unwrap();
}
