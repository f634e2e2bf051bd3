//! The binary as the tests run it, and the checks of its runs they share: exit codes, stderr,
//! and JSON on stdout.

use assert_cmd::Command;
use serde_json::Value;
use std::process::Output;

/// `dexmap` with `CI` removed from its environment, so that no test picks a GPU (or refuses a
/// missing one) through the environment the suite runs in.
pub fn dexmap() -> Command {
    let mut c = Command::cargo_bin("dexmap").unwrap();
    c.env_remove("CI");
    c
}

/// `dexmap` for the tests of the GPU through the binary: `CI` is kept (under `CI=true` a missing
/// adapter is an error, never a fallback), and `XDG_RUNTIME_DIR` is set, without which Mesa's
/// software adapters complain on stderr.
pub fn dexmap_for_gpu() -> Command {
    let mut c = Command::cargo_bin("dexmap").unwrap();
    c.env("XDG_RUNTIME_DIR", std::env::temp_dir());
    c
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts that a run exited 0 (its stderr in the message otherwise).
#[track_caller]
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        stderr_of(out)
    );
}

/// Asserts that a run exited with `code`, without a panic, with every one of `needles` in its
/// stderr; returns the stderr.
#[track_caller]
pub fn assert_exit(out: &Output, code: i32, needles: &[&str]) -> String {
    let err = stderr_of(out);
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for needle in needles {
        assert!(err.contains(needle), "no {needle:?} in: {err}");
    }
    err
}

/// Runs `cmd` and asserts it exits 0; its output.
#[track_caller]
pub fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: exit {:?}: {}",
        out.status.code(),
        stderr_of(&out)
    );
    out
}

/// Runs `cmd` and asserts it exits with `code`, without a panic, with every one of `needles` in
/// its stderr; returns the stderr.
#[track_caller]
pub fn exits(cmd: &mut Command, code: i32, needles: &[&str]) -> String {
    let out = cmd.output().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(code), "{cmd:?}: {err}");
    assert!(!err.contains("panicked"), "{cmd:?} panicked: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{cmd:?}: no {needle:?} in: {err}");
    }
    err
}

/// Runs `cmd`, expects exit 0, and parses its stdout as JSON, which holds no NaN.
#[track_caller]
pub fn json_from(cmd: &mut Command) -> Value {
    let out = run_ok(cmd);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(!stdout.contains("NaN"), "{stdout}");
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

/// `dexmap ARGS` (`CI` removed): exit 0, and its stdout as JSON.
#[track_caller]
pub fn json_of(args: &[&str]) -> Value {
    json_from(dexmap().args(args))
}

/// `dexmap eval --backend cpu --json ARGS`: exit 0, and its stdout as JSON.
#[track_caller]
pub fn eval_json(args: &[&str]) -> Value {
    json_from(
        dexmap()
            .args(["eval", "--backend", "cpu", "--json"])
            .args(args),
    )
}

/// `dexmap ARGS` (`CI` removed): exit 0, and its stdout.
#[track_caller]
pub fn stdout_of(args: &[&str]) -> String {
    String::from_utf8_lossy(&run_ok(dexmap().args(args)).stdout).into_owned()
}

/// `dexmap ARGS` is refused as input: exit code 2 without a panic, nothing on stdout; its
/// stderr.
#[track_caller]
pub fn input_error(args: &[&str]) -> String {
    let out = dexmap().args(args).output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2), "dexmap {args:?}: {stderr}");
    assert!(
        !stderr.contains("panicked"),
        "dexmap {args:?} panicked: {stderr}"
    );
    assert!(out.stdout.is_empty(), "dexmap {args:?} printed to stdout");
    stderr
}

/// Paths (like "mixed.0.5") of every null or non-finite number in a JSON value.
pub fn nulls(v: &Value, path: &str, out: &mut Vec<String>) {
    match v {
        Value::Null => out.push(path.to_string()),
        Value::Number(n) if !n.as_f64().is_some_and(f64::is_finite) => out.push(path.to_string()),
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                nulls(x, &format!("{path}[{i}]"), out);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                nulls(x, &format!("{path}.{k}"), out);
            }
        }
        _ => {}
    }
}
