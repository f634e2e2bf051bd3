//! Backend choice through the real binary: `--backend auto|gpu|cpu`, `WGPU_BACKEND`,
//! `WGPU_ADAPTER_NAME`, `dexmap info`, and the GL backend giving the same answers as Vulkan.

use serde_json::Value;

mod common;
use common::cli::{dexmap_for_gpu, exits, json_from, run_ok};

fn has_adapter() -> bool {
    let out = dexmap_for_gpu().args(["info", "--json"]).output().unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let found = !v["chosen"].is_null();
    if !found && std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true but `dexmap info` finds no adapter: {}", v["error"]);
    }
    if !found {
        eprintln!("no GPU adapter: GPU CLI tests not run on this machine");
    }
    found
}

/// `bench --backend gpu --res 32 --runs 1 --json` with `extra_env`: the exit code, the JSON
/// (None when stdout is not JSON) and stderr.
fn bench_json(extra_env: &[(&str, &str)]) -> (Option<i32>, Option<Value>, String) {
    let mut c = dexmap_for_gpu();
    for (k, v) in extra_env {
        c.env(k, v);
    }
    let out = c
        .args([
            "bench",
            "--backend",
            "gpu",
            "--res",
            "32",
            "--runs",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    (
        out.status.code(),
        serde_json::from_slice(&out.stdout).ok(),
        err,
    )
}

fn eval_json(extra_env: &[(&str, &str)], args: &[&str]) -> Value {
    json_from(
        dexmap_for_gpu()
            .envs(extra_env.iter().copied())
            .args(["eval", "--json", "--res", "48"])
            .args(args),
    )
}

#[test]
fn info_lists_adapters_and_limits() {
    if !has_adapter() {
        return;
    }
    let out = dexmap_for_gpu().args(["info", "--json"]).output().unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(!v["adapters"].as_array().unwrap().is_empty());
    assert!(
        v["chosen"]["max_storage_buffer_binding_size"]
            .as_u64()
            .unwrap()
            > 0
    );
    let text = dexmap_for_gpu().arg("info").output().unwrap();
    assert!(String::from_utf8_lossy(&text.stdout).contains("chosen"));
}

#[test]
fn gpu_backend_is_named_and_agrees_with_cpu() {
    if !has_adapter() {
        return;
    }
    let g = eval_json(&[], &["--backend", "gpu"]);
    let c = eval_json(&[], &["--backend", "cpu"]);
    assert!(
        g["backend"].as_str().unwrap().starts_with("gpu: "),
        "{}",
        g["backend"]
    );
    assert!(c["backend"].as_str().unwrap().starts_with("cpu"));
    let (gv, cv) = (g["volume"].as_f64().unwrap(), c["volume"].as_f64().unwrap());
    assert!((gv - cv).abs() <= 2e-3 * cv, "{gv} vs {cv}");
}

/// `auto` takes a hardware adapter; a software one (lavapipe) only when WGPU_ADAPTER_NAME names
/// it, since the CPU path is faster on the same cores.
#[test]
fn auto_prefers_hardware_and_skips_software_adapters() {
    if !has_adapter() {
        return;
    }
    let info = dexmap_for_gpu().args(["info", "--json"]).output().unwrap();
    let info: Value = serde_json::from_slice(&info.stdout).unwrap();
    let software = info["chosen"]["device_type"] == "Cpu";
    let out = dexmap_for_gpu()
        .args(["eval", "--json", "--res", "16", "--backend", "auto"])
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let backend = v["backend"].as_str().unwrap();
    // `info` says what auto takes (seen when tried as a new user: it named lavapipe "chosen"
    // while auto ran on the CPU).
    assert_eq!(info["auto"], if software { "cpu" } else { "gpu" });
    if software {
        assert!(backend.starts_with("cpu"), "{backend}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("software adapter"));
        let name = info["chosen"]["name"].as_str().unwrap();
        let forced = eval_json(&[("WGPU_ADAPTER_NAME", name)], &["--backend", "auto"]);
        assert!(forced["backend"].as_str().unwrap().starts_with("gpu: "));
    } else {
        assert!(backend.starts_with("gpu: "), "{backend}");
    }
}

#[test]
fn gl_backend_agrees_with_vulkan() {
    if !has_adapter() {
        return;
    }
    let vk = eval_json(&[("WGPU_BACKEND", "vulkan")], &["--backend", "gpu"]);
    let gl = eval_json(&[("WGPU_BACKEND", "gl")], &["--backend", "gpu"]);
    assert!(
        gl["backend"].as_str().unwrap().contains("(Gl)"),
        "{}",
        gl["backend"]
    );
    assert!(
        vk["backend"].as_str().unwrap().contains("(Vulkan)"),
        "{}",
        vk["backend"]
    );
    let (a, b) = (
        vk["volume"].as_f64().unwrap(),
        gl["volume"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 2e-3 * a, "{a} vs {b}");
    let (a, b) = (vk["gdi"].as_f64().unwrap(), gl["gdi"].as_f64().unwrap());
    assert!((a - b).abs() <= 1e-4, "{a} vs {b}");
}

#[test]
fn adapter_name_filter_is_honoured() {
    if !has_adapter() {
        return;
    }
    exits(
        dexmap_for_gpu()
            .env("WGPU_ADAPTER_NAME", "no-such-adapter-xyz")
            .args(["eval", "--backend", "gpu"]),
        1,
        &["WGPU_ADAPTER_NAME=no-such-adapter-xyz"],
    );
}

/// With no adapter at all (a backend this OS does not have), `gpu` is an error, `auto` falls back
/// to the CPU with one line on stderr, and `auto` under CI=true is an error.
#[test]
fn missing_adapter_gpu_errors_auto_falls_back() {
    let no_gpu = [("WGPU_BACKEND", "metal")];
    exits(
        dexmap_for_gpu().envs(no_gpu).env_remove("CI").args([
            "eval",
            "--backend",
            "gpu",
            "--res",
            "16",
        ]),
        1,
        &["no adapter"],
    );

    let out = run_ok(dexmap_for_gpu().envs(no_gpu).env_remove("CI").args([
        "eval",
        "--backend",
        "auto",
        "--res",
        "16",
        "--json",
    ]));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.lines().filter(|l| l.contains("using the CPU")).count(),
        1,
        "{err}"
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["backend"].as_str().unwrap().starts_with("cpu"));

    exits(
        dexmap_for_gpu().envs(no_gpu).env("CI", "true").args([
            "eval",
            "--backend",
            "auto",
            "--res",
            "16",
        ]),
        1,
        &[],
    );
}

/// A GPU that does not finish in time is an error with a message (exit 1), not a hang or a panic.
#[test]
fn gpu_timeout_is_an_error_not_a_hang() {
    if !has_adapter() {
        return;
    }
    // Enough work that no adapter finishes it between submit and poll: 10⁷ voxels on a software
    // adapter, 10⁹ on a hardware one.
    let info = dexmap_for_gpu().args(["info", "--json"]).output().unwrap();
    let info: Value = serde_json::from_slice(&info.stdout).unwrap();
    let res = if info["chosen"]["device_type"] == "Cpu" {
        "256"
    } else {
        "1024"
    };
    exits(
        dexmap_for_gpu()
            .env("DEXMAP_GPU_TIMEOUT", "0")
            .args(["eval", "--backend", "gpu", "--res", res])
            .timeout(std::time::Duration::from_secs(120)),
        1,
        &["did not finish", "within 0 s"],
    );
}

/// Regression (issue: stuck or unbounded): `DEXMAP_GPU_TIMEOUT` did not cover the driver's shader
/// compile (a GL compile ran 171 s under a 5 s timeout). The compile is now waited for on a
/// thread of its own, up to the timeout, and running past it is an error that says so.
#[test]
fn gpu_timeout_covers_the_shader_compile() {
    if !has_adapter() {
        return;
    }
    exits(
        dexmap_for_gpu()
            .env("DEXMAP_GPU_TIMEOUT", "0")
            .args(["eval", "--backend", "gpu", "--res", "16"])
            .timeout(std::time::Duration::from_secs(120)),
        1,
        &[
            "did not finish compiling",
            "within 0 s",
            "DEXMAP_GPU_TIMEOUT",
        ],
    );
}

/// Regression: bad `DEXMAP_GPU_TIMEOUT` values were ignored without a word; now they are refused
/// (exit 2, naming the variable), and small ones are honoured rather than rounded to whole seconds.
#[test]
fn gpu_timeout_values_are_checked_and_small_ones_honoured() {
    if !has_adapter() {
        return;
    }
    for bad in ["abc", "-1", "nan", "", "inf", "1e9"] {
        exits(
            dexmap_for_gpu().env("DEXMAP_GPU_TIMEOUT", bad).args([
                "eval",
                "--backend",
                "gpu",
                "--res",
                "16",
            ]),
            2,
            &["DEXMAP_GPU_TIMEOUT"],
        );
    }
    exits(
        dexmap_for_gpu()
            .env("DEXMAP_GPU_TIMEOUT", "0.001")
            .args(["eval", "--backend", "gpu", "--res", "256"])
            .timeout(std::time::Duration::from_secs(120)),
        1,
        &["within 0.001 s"],
    );
}

/// Each of `values` for the setting `name` makes a GPU eval exit 2 with a message naming it.
fn refuses_bad_values(name: &str, values: &[&str]) {
    for bad in values {
        exits(
            dexmap_for_gpu()
                .env(name, bad)
                .args(["eval", "--backend", "gpu", "--res", "16"]),
            2,
            &[name],
        );
    }
}

/// Seen: `dexmap info` took any value of the GPU settings (exit 0), and showed the adapter's
/// default kernel shape where `DEXMAP_VOXELS_PER_THREAD` or `DEXMAP_SUBGROUPS` set another. It
/// refuses them as `eval` does (exit 2, naming the variable; no adapter needed to refuse), and
/// shows the shape they set.
#[test]
fn info_checks_the_gpu_settings_and_shows_the_shape_they_set() {
    for (name, bad) in [
        ("WGPU_BACKEND", "foo"),
        ("DEXMAP_VOXELS_PER_THREAD", "abc"),
        ("DEXMAP_SUBGROUPS", "7"),
        ("DEXMAP_GPU_TIMEOUT", "-1"),
    ] {
        for json in [false, true] {
            let mut cmd = dexmap_for_gpu();
            cmd.env(name, bad).arg("info");
            if json {
                cmd.arg("--json");
            }
            exits(&mut cmd, 2, &[name]);
        }
    }
    if !has_adapter() {
        return;
    }
    let info = |env: &[(&str, &str)]| {
        let mut cmd = dexmap_for_gpu();
        cmd.envs(env.iter().copied()).args(["info", "--json"]);
        let v = json_from(&mut cmd);
        v["chosen"].clone()
    };
    assert_eq!(
        info(&[("DEXMAP_VOXELS_PER_THREAD", "8")])["voxels_per_thread"],
        8
    );
    assert_eq!(
        info(&[("DEXMAP_VOXELS_PER_THREAD", "3")])["voxels_per_thread"],
        3
    );
    assert_eq!(info(&[("DEXMAP_SUBGROUPS", "0")])["subgroups"], false);
}

/// `DEXMAP_VOXELS_PER_THREAD` sets the reduce kernel's shape (reported by `bench --json`, with
/// the same figures); a value outside 1..=64 is refused, naming the variable (exit 2).
#[test]
fn voxels_per_thread_setting_is_checked_and_honoured() {
    if !has_adapter() {
        return;
    }
    refuses_bad_values(
        "DEXMAP_VOXELS_PER_THREAD",
        &["0", "65", "128", "abc", "", "-8", "8.5"],
    );
    let run = |vpt: &str| {
        let (code, v, err) = bench_json(&[("DEXMAP_VOXELS_PER_THREAD", vpt)]);
        assert_eq!(code, Some(0), "{err}");
        let v = v.unwrap();
        assert_eq!(v["voxels_per_thread"], vpt.parse::<u32>().unwrap());
        v["total_voxels"].clone()
    };
    assert_eq!(run("8"), run("64"));
}

/// `DEXMAP_SUBGROUPS` picks how the reduce kernel adds its sums (reported by `bench --json` and
/// `bench`), with the same counts either way (`eval --json`: feasible voxels and fail counts); a
/// value other than 0 or 1 is refused, naming the variable (exit 2), and 1 where the adapter has
/// no subgroups too. CI's lavapipe offers subgroup operations, so both are run there.
#[test]
fn subgroups_setting_is_checked_and_honoured() {
    if !has_adapter() {
        return;
    }
    refuses_bad_values("DEXMAP_SUBGROUPS", &["2", "yes", "", "-1"]);
    let run = |setting: &str| bench_json(&[("DEXMAP_SUBGROUPS", setting)]);
    let (code, tree, err) = run("0");
    assert_eq!(code, Some(0), "{err}");
    let tree = tree.unwrap();
    assert_eq!(tree["sums"], "tree");
    // The text output names the kernel's shape too.
    let text = dexmap_for_gpu()
        .env("DEXMAP_SUBGROUPS", "0")
        .args(["bench", "--backend", "gpu", "--res", "16", "--runs", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.lines()
            .any(|l| l.starts_with("kernel") && l.ends_with("voxels a thread, sums by tree")),
        "{text}"
    );
    let info: Value = serde_json::from_slice(
        &dexmap_for_gpu()
            .args(["info", "--json"])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    let offered = info["chosen"]["subgroups"] == true;
    let software = info["chosen"]["device_type"] == "Cpu";
    assert!(
        offered || !software || std::env::var("CI").as_deref() != Ok("true"),
        "CI's software adapter should offer subgroup operations"
    );
    let (code, subgroups, err) = run("1");
    if offered {
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(subgroups.unwrap()["sums"], "subgroups");
        // The counts are integer sums: the same whichever way they are added.
        let counts = |setting: &str| {
            let v = eval_json(
                &[("DEXMAP_SUBGROUPS", setting)],
                &["paper-max-sur", "--backend", "gpu"],
            );
            assert!(v["feasible_voxels"].as_u64().unwrap() > 1000, "{v}");
            (v["feasible_voxels"].clone(), v["fail_counts"].clone())
        };
        assert_eq!(counts("0"), counts("1"));
    } else {
        // Asked for what the adapter lacks: refused, naming the setting.
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("DEXMAP_SUBGROUPS=1"), "{err}");
    }
}

/// Regression: with DEXMAP_GPU_TIMEOUT=1 a job of 8.6 s failed only after 11.1 s, because the
/// device waited for its work on the way out. The error now comes at the timeout: a res-512 job
/// (about 10 s on lavapipe, more than 0.2 s on any GPU) with 0.2 s ends within a few seconds.
#[test]
fn gpu_timeout_ends_the_run_at_the_timeout() {
    if !has_adapter() {
        return;
    }
    let start = std::time::Instant::now();
    let out = dexmap_for_gpu()
        .env("DEXMAP_GPU_TIMEOUT", "0.2")
        .args(["eval", "--backend", "gpu", "--res", "512"])
        .timeout(std::time::Duration::from_secs(120))
        .output()
        .unwrap();
    let took = start.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        // A card fast enough to finish in 0.2 s: nothing to check.
        return;
    }
    assert!(err.contains("within 0.2 s"), "{err}");
    assert!(
        took < 4.0,
        "the run ended {took:.1} s after it started, past a 0.2 s timeout"
    );
}

/// Seen when tried as a new user: under the default `--backend auto`, a bad `WGPU_BACKEND`,
/// `DEXMAP_GPU_TIMEOUT`, `DEXMAP_SUBGROUPS` or `DEXMAP_VOXELS_PER_THREAD` was taken silently
/// (auto fell back to the CPU, or took the adapter, with the value ignored). Each is refused
/// before any adapter is sought, naming the variable (exit 2), whatever adapters the machine
/// has; `--backend cpu` reads none of them.
#[test]
fn auto_refuses_bad_gpu_settings_too() {
    for (name, bad) in [
        ("WGPU_BACKEND", "foo"),
        ("DEXMAP_GPU_TIMEOUT", "abc"),
        ("DEXMAP_SUBGROUPS", "7"),
        ("DEXMAP_VOXELS_PER_THREAD", "999"),
    ] {
        exits(
            dexmap_for_gpu()
                .env(name, bad)
                .args(["eval", "--res", "16"]),
            2,
            &[name],
        );
        run_ok(
            dexmap_for_gpu()
                .env(name, bad)
                .args(["eval", "--res", "16", "--backend", "cpu"]),
        );
    }
}
