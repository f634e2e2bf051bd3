//! Nothing lost, nothing silently wrong: regression tests for what a hostile new user found. Each
//! test is named for what it guards.

use assert_cmd::Command;
use std::path::Path;

fn dexmap() -> Command {
    let mut c = Command::cargo_bin("dexmap").unwrap();
    c.env_remove("CI");
    c
}

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    dexmap().current_dir(dir).args(args).output().unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `export --out mydata.csv --format vti` replaced a CSV without a word; now an existing file
/// needs `--force`.
#[test]
fn export_never_replaces_a_file_without_force() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("mydata.csv"), "precious\n").unwrap();
    let args = [
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--format",
        "vti",
        "--res",
        "16",
        "--out",
        "mydata.csv",
    ];
    let out = run_in(dir.path(), &args);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--force"), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("mydata.csv")).unwrap(),
        "precious\n"
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(run_in(dir.path(), &forced).status.success());
}

/// `render` replaced existing pictures silently.
#[test]
fn render_never_replaces_pictures_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "render",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--px",
        "32",
        "--slices",
        "1",
        "--outline",
        "none",
        "--out",
        "pics",
    ];
    assert!(run_in(dir.path(), &args).status.success());
    let again = run_in(dir.path(), &args);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("--force"));
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(run_in(dir.path(), &forced).status.success());
}

/// `sweep` replaced summary.json, sweep.json and the plots of a folder whose results.csv was gone.
#[test]
fn sweep_never_replaces_a_summary_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    let o = dexmap()
        .args(["sweep", "--backend", "cpu", "--res", "8", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("summary.json") && stderr(&o).contains("--force"));
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "{}"
    );
}

/// A design's `name` became a file name: `../escape/evil` wrote outside the folder and an empty
/// name wrote a hidden `.ply`.
#[test]
fn design_names_never_leave_the_folder_or_hide() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    for (name, expected) in [
        ("../escape/evil", "_escape_evil.ply"),
        ("", "design.ply"),
        ("/abs/x", "_abs_x.ply"),
    ] {
        let file = work.join("d.toml");
        std::fs::write(
            &file,
            format!("name = \"{name}\"\na = 6\nb = 4\nl = 8\nalpha = 75\nstroke = 2\n"),
        )
        .unwrap();
        let out = run_in(
            &work,
            &[
                "export",
                "d.toml",
                "--backend",
                "cpu",
                "--format",
                "ply",
                "--res",
                "16",
            ],
        );
        assert!(out.status.success(), "{name:?}: {}", stderr(&out));
        assert!(work.join(expected).exists(), "{name:?}: no {expected}");
    }
    assert!(
        !dir.path().join("escape").exists(),
        "a file was written outside the folder"
    );
    assert!(!work.join(".ply").exists());
}

/// On a full disk (here a file-size limit) a failed write left `x.vti.tmp` behind and named the
/// temporary in its error; now the temporary goes and the message names the user's file.
#[test]
fn a_full_disk_leaves_no_temporary_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    // SIGXFSZ ignored, so that the write fails with EFBIG instead of killing the process.
    let script = format!(
        "trap '' XFSZ; ulimit -f 16; exec '{}' export paper-max-volume --backend cpu --format vti --res 32 --out x.vti",
        bin.display()
    );
    let out = std::process::Command::new("bash")
        .current_dir(dir.path())
        .args(["-c", &script])
        .env_remove("CI")
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("x.vti") && !err.contains(".tmp"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with(".dexmap"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}
