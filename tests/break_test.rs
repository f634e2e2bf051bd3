//! The break test: the cases of the second break-test round, each run through the binary in a
//! folder of its own under a time limit, checked for its exit code and message, for no panic and
//! no NaN standing for a number, and for writing nothing outside its folder. Bounded: each case
//! has [`LIMIT`], the whole file runs in well under a minute once built. The pinned regression
//! tests with the details of each case live beside the code they guard (`tests/robustness.rs`,
//! `tests/workspace.rs`, `tests/gpu_cli.rs`); this file is the one list to run them all by.

use std::path::Path;
use std::time::Duration;

mod common;
use common::cli::dexmap;

/// How long one case may run.
const LIMIT: Duration = Duration::from_secs(60);

/// What a case must end with.
enum Expect {
    /// Exit 0, and a check of stdout.
    Ok(fn(&str) -> Result<(), String>),
    /// This exit code, with these words in stderr.
    Exit(i32, &'static [&'static str]),
}

struct Case {
    name: &'static str,
    /// Files the case needs in its folder, made before it runs.
    setup: fn(&Path),
    args: &'static [&'static str],
    expect: Expect,
}

fn nothing(_: &Path) {}

fn json(stdout: &str) -> Result<serde_json::Value, String> {
    serde_json::from_str(stdout).map_err(|e| format!("stdout is not JSON ({e})"))
}

/// The "silently wrong" case: an assembled design with a feasible home pose must get a
/// workspace, or be flagged under-resolved.
fn has_workspace_or_is_flagged(stdout: &str) -> Result<(), String> {
    let m = json(stdout)?;
    let volume = m["volume"].as_f64().ok_or("no volume")?;
    let flagged = m["under_resolved"].as_bool().ok_or("no under_resolved")?;
    if volume > 0.0 || flagged {
        Ok(())
    } else {
        Err(format!("V = {volume} and not under-resolved"))
    }
}

fn huge_grid(dir: &Path) {
    std::fs::write(
        dir.join("huge.toml"),
        "a = {from = 0.5, to = 4, step = 1e-4}\nb = {from = 0.5, to = 4, step = 1e-4}\n\
         l = {from = 1, to = 4, step = 1e-3}\n",
    )
    .unwrap();
}

fn a_file(dir: &Path) {
    std::fs::write(dir.join("afile"), "keep").unwrap();
}

fn a_fifo(dir: &Path) {
    let path = std::ffi::CString::new(dir.join("pipe.vti").to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path; mkfifo touches nothing else.
    assert_eq!(unsafe { libc::mkfifo(path.as_ptr(), 0o644) }, 0);
}

fn linked_lock(dir: &Path) {
    std::fs::write(dir.join("victim.txt"), "keep").unwrap();
    std::fs::create_dir(dir.join("lk")).unwrap();
    std::os::unix::fs::symlink("../victim.txt", dir.join("lk/.dexmap.lock")).unwrap();
}

const CASES: &[Case] = &[
    Case {
        name: "a special file is never replaced",
        setup: a_fifo,
        args: &[
            "export",
            "--backend",
            "cpu",
            "--res",
            "16",
            "--out",
            "pipe.vti",
            "--force",
        ],
        expect: Expect::Exit(2, &["pipe.vti", "not a regular file"]),
    },
    Case {
        name: "the root is never an output folder",
        setup: nothing,
        args: &["sweep", "--backend", "cpu", "--res", "8", "--out", "/"],
        expect: Expect::Exit(2, &["--out /"]),
    },
    Case {
        name: "a lock that is a link is never followed",
        setup: linked_lock,
        args: &["sweep", "--backend", "cpu", "--res", "8", "--out", "lk"],
        expect: Expect::Exit(1, &["lk/.dexmap.lock", "symbolic link"]),
    },
    Case {
        name: "a huge stroke still has a workspace",
        setup: nothing,
        args: &[
            "eval",
            "--backend",
            "cpu",
            "--json",
            "--a",
            "3",
            "--b",
            "2",
            "--l",
            "4",
            "--alpha",
            "75",
            "--stroke",
            "1e6",
            "--res",
            "32",
        ],
        expect: Expect::Ok(has_workspace_or_is_flagged),
    },
    Case {
        name: "a huge stroke at res 96 still has a workspace",
        setup: nothing,
        args: &[
            "eval",
            "--backend",
            "cpu",
            "--json",
            "--a",
            "3",
            "--b",
            "2",
            "--l",
            "4",
            "--alpha",
            "75",
            "--stroke",
            "1e5",
            "--res",
            "96",
        ],
        expect: Expect::Ok(has_workspace_or_is_flagged),
    },
    Case {
        name: "a long link is flagged, never empty",
        setup: nothing,
        args: &[
            "eval",
            "--backend",
            "cpu",
            "--json",
            "--a",
            "3",
            "--b",
            "2",
            "--l",
            "2e4",
            "--alpha",
            "75",
            "--stroke",
            "2",
            "--res",
            "32",
        ],
        expect: Expect::Ok(has_workspace_or_is_flagged),
    },
    Case {
        name: "an unbounded weight is refused",
        setup: nothing,
        args: &[
            "sweep",
            "--backend",
            "cpu",
            "--res",
            "8",
            "--out",
            "o",
            "--minimize",
            "1e308*a + 1e308*l",
        ],
        expect: Expect::Exit(2, &["1e308", "1e6"]),
    },
    Case {
        name: "an endless design file is refused",
        setup: nothing,
        args: &["eval", "--backend", "cpu", "--designs", "/dev/zero"],
        expect: Expect::Exit(2, &["/dev/zero", "device"]),
    },
    Case {
        name: "a huge grid is refused before counting, with its count",
        setup: huge_grid,
        args: &["sweep", "huge.toml", "--backend", "cpu", "--out", "h"],
        expect: Expect::Exit(2, &["29411480584008 combinations", "limit"]),
    },
    Case {
        name: "a folder that is not one is named",
        setup: nothing,
        args: &["sweep", "--backend", "cpu", "--res", "8", "--out", "/proc"],
        expect: Expect::Exit(1, &["/proc", "not a writable folder"]),
    },
    Case {
        name: "a file given as a folder is named",
        setup: a_file,
        args: &["sweep", "--backend", "cpu", "--res", "8", "--out", "afile"],
        expect: Expect::Exit(2, &["--out afile is a file, not a folder"]),
    },
    Case {
        name: "theta_min's error blames theta_min",
        setup: nothing,
        args: &[
            "eval",
            "rotary-delta",
            "--backend",
            "cpu",
            "--theta-min",
            "95",
        ],
        expect: Expect::Exit(2, &["theta_min = 95", "less than theta_max"]),
    },
    Case {
        name: "a device as a render folder is refused",
        setup: nothing,
        args: &["render", "--backend", "cpu", "--out", "/dev/null"],
        expect: Expect::Exit(2, &["/dev/null", "not a folder"]),
    },
    Case {
        name: "merge of a folder that is no sweep",
        setup: nothing,
        args: &["merge", "nothere", "--out", "m"],
        expect: Expect::Exit(2, &["nothere", "sweep.json"]),
    },
    Case {
        name: "a point that is not a number",
        setup: nothing,
        args: &["ik", "--p", "nan,0,0"],
        expect: Expect::Exit(2, &["nan", "finite"]),
    },
    Case {
        name: "a resolution out of range",
        setup: nothing,
        args: &["eval", "--backend", "cpu", "--res", "5000"],
        expect: Expect::Exit(2, &["--res", "8..=1024"]),
    },
];

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                stack.push(p.clone());
            }
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
        }
    }
    out.sort();
    out
}

#[test]
fn every_break_case_ends_as_it_should() {
    let mut failures = Vec::new();
    for case in CASES {
        let work = tempfile::tempdir().unwrap();
        let dir = work.path().join("case");
        std::fs::create_dir(&dir).unwrap();
        (case.setup)(&dir);
        let before = files_under(work.path());
        let out = dexmap()
            .current_dir(&dir)
            .args(case.args)
            .timeout(LIMIT)
            .output()
            .unwrap();
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        let mut fail =
            |why: String| failures.push(format!("{}: {why}\n  stderr: {stderr}", case.name));
        if stderr.contains("panicked") {
            fail("panicked".into());
        }
        if stdout.contains("NaN") || stdout.contains(": nan") {
            fail("printed NaN".into());
        }
        match (&case.expect, out.status.code()) {
            (Expect::Ok(check), Some(0)) => {
                if let Err(e) = check(&stdout) {
                    fail(e);
                }
            }
            (Expect::Exit(code, words), Some(c)) if c == *code => {
                for w in *words {
                    if !stderr.contains(w) {
                        fail(format!("stderr lacks {w:?}"));
                    }
                }
            }
            (_, code) => fail(format!("exit {code:?} (a time-out when None)")),
        }
        // A refused run writes nothing; none writes beside its folder.
        let after = files_under(work.path());
        let outside: Vec<_> = after.iter().filter(|f| !f.starts_with("case")).collect();
        if !outside.is_empty() {
            fail(format!("wrote outside its folder: {outside:?}"));
        }
        if matches!(case.expect, Expect::Exit(..)) && after != before {
            fail(format!("a refused run wrote {after:?} (had {before:?})"));
        }
        if case.name.starts_with("a lock that is a link") {
            let victim = std::fs::read_to_string(dir.join("victim.txt")).unwrap();
            if victim != "keep" {
                fail(format!("the link's target was changed to {victim:?}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
