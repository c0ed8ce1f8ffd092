//! The `crumple-server` binary as an operator runs it: failed starts say
//! why on stderr whatever `--log` says, log formats, the persistent
//! certificate, and the config file with its precedence (flag > variable >
//! file). Each run is bounded (`--max-ticks`, and a kill after 30 s).

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the server binary with a clean environment plus `env`.
fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crumple-server"));
    cmd.args(args)
        .env_clear()
        .envs(std::env::var_os("PATH").map(|p| ("PATH", p)))
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if t0.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("crumple-server {args:?} did not stop");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A short run: one car, few points, a handful of ticks.
const SHORT: [&str; 6] = ["--cars", "1", "--control-points", "16", "--max-ticks", "3"];

fn short(extra: &[&str]) -> Vec<String> {
    SHORT.iter().chain(extra).map(|s| (*s).to_owned()).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn listening(o: &Output) -> serde_json::Value {
    let out = String::from_utf8_lossy(&o.stdout);
    let first = out.lines().next().unwrap_or_default();
    serde_json::from_str(first).unwrap_or_else(|e| panic!("{first:?}: {e}\n{}", stderr(o)))
}

#[test]
fn bin_open_public_bind_is_refused_and_says_why_even_with_log_off() {
    let a = short(&["--log", "off", "--bind", "0.0.0.0:0"]);
    let o = run(&strs(&a), &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("cannot start") && e.contains("without a token secret"),
        "{e}"
    );
    // --open starts it (and the warning says it is open).
    let a = short(&["--bind", "0.0.0.0:0", "--open"]);
    let o = run(&strs(&a), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("open server"), "{}", stderr(&o));
    // An empty secret is an error, not a server that refuses everyone.
    let a = short(&["--log", "off"]);
    let o = run(&strs(&a), &[("CRUMPLE_TOKEN_SECRET", "")]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("empty token secret"), "{}", stderr(&o));
}

#[test]
fn bin_invalid_log_filter_is_an_error() {
    let a = short(&["--log", "garbage"]);
    let o = run(&strs(&a), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("garbage"), "{}", stderr(&o));
}

#[test]
fn bin_json_logs_are_json_and_text_logs_have_no_ansi_when_piped() {
    let a = short(&["--bind", "127.0.0.1:0", "--log-format", "json"]);
    let o = run(&strs(&a), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = stderr(&o);
    let lines: Vec<&str> = e.lines().filter(|l| !l.is_empty()).collect();
    assert!(!lines.is_empty());
    for l in lines {
        let v: serde_json::Value =
            serde_json::from_str(l).unwrap_or_else(|err| panic!("{l:?}: {err}"));
        assert!(v.get("level").is_some() && v.get("fields").is_some(), "{l}");
    }
    let a = short(&["--bind", "127.0.0.1:0"]);
    let o = run(&strs(&a), &[]);
    let e = stderr(&o);
    assert!(e.contains("ticking"), "{e}");
    assert!(!e.contains('\u{1b}'), "ANSI codes in piped logs: {e:?}");
}

#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(p).unwrap().permissions().mode() & 0o777
}

#[test]
fn bin_cert_out_keeps_the_fingerprint_across_restarts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tls");
    let a = short(&["--bind", "127.0.0.1:0", "--cert-out", out.to_str().unwrap()]);
    let first = listening(&run(&strs(&a), &[]));
    let second = listening(&run(&strs(&a), &[]));
    let fp = first["cert_sha256"].as_str().unwrap();
    assert_eq!(fp.len(), 64);
    assert_eq!(second["cert_sha256"].as_str(), Some(fp));
    let pinned = std::fs::read_to_string(out.join("cert.sha256")).unwrap();
    assert_eq!(pinned.trim(), fp);
    #[cfg(unix)]
    assert_eq!(mode(&out.join("key.pem")), 0o600);
}

#[test]
fn bin_config_file_is_overridden_by_variables_and_flags() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("crumple.toml");
    std::fs::write(
        &cfg,
        "bind = \"0.0.0.0:0\"\ncars = 1\ncontrol-points = 16\nmax_ticks = 3\nlog = \"warn\"\n",
    )
    .unwrap();
    let c = cfg.to_str().unwrap();
    // The file alone: a public bind without a secret is refused.
    let o = run(&["--config", c], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("0.0.0.0"), "{}", stderr(&o));
    // A variable beats the file.
    let o = run(&["--config", c], &[("CRUMPLE_BIND", "127.0.0.1:0")]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(listening(&o)["listening"]
        .as_str()
        .unwrap()
        .starts_with("127.0.0.1:"));
    // The file's `log = "warn"` holds: no info lines.
    assert!(!stderr(&o).contains("ticking"), "{}", stderr(&o));
    // A flag beats the variable.
    let o = run(
        &["--config", c, "--bind", "127.0.0.1:0"],
        &[("CRUMPLE_BIND", "0.0.0.0:0")],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The config file named by CRUMPLE_CONFIG; an unknown key is an error.
    std::fs::write(&cfg, "max-tick = 3\n").unwrap();
    let o = run(&[], &[("CRUMPLE_CONFIG", c)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("unknown key \"max-tick\""),
        "{}",
        stderr(&o)
    );
}
