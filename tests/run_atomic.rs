//! `excite run` replaces its output folder atomically: an interrupted run (a real SIGINT
//! into the running process) leaves the earlier result byte for byte, and a folder that
//! is not a run's is refused before any work.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{excite, ok, root, stderr, temp_dir};

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            for (k, v) in snapshot(&p) {
                out.insert(format!("{}/{k}", e.file_name().to_string_lossy()), v);
            }
        } else {
            out.insert(
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            );
        }
    }
    out
}

/// A long run (`ieee39-controls` case 3 with cmpc for 1000 s, plus `extra`), sent a real
/// SIGINT 1.5 s into its integration; its exit status (within 10 s of the signal).
fn interrupted_long_run(extra: &[&str]) -> std::process::ExitStatus {
    let mut args = vec![
        "run",
        "designs/ieee39-controls.toml",
        "--case",
        "case3",
        "--controller",
        "cmpc",
        "--t-end",
        "1000",
    ];
    args.extend_from_slice(extra);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_excite"));
    cmd.args(&args)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    // SIGINT at its default disposition in the child, as a terminal's Ctrl-C finds it:
    // a test harness started in the background by a non-interactive shell inherits it
    // ignored, and the run would then go on to its end.
    // SAFETY: async-signal-safe call between fork and exec.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the long run ended before the signal"
    );
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let started = Instant::now();
    let status = child.wait().unwrap();
    assert!(started.elapsed() < Duration::from_secs(10));
    status
}

#[test]
fn an_interrupted_run_leaves_the_earlier_result_intact() {
    let dir = temp_dir("run-atomic", "sigint");
    let out = dir.join("run");
    let out_s = out.to_str().unwrap();
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case3",
        "--t-end",
        "11",
        "--out",
        out_s,
    ]);
    let before = snapshot(&out);
    assert!(before.contains_key("summary.json") && before.contains_key("trajectory.csv"));
    assert!(before.contains_key("recording.rrd"), "{:?}", before.keys());

    // A long run into the same folder, interrupted while it integrates.
    let status = interrupted_long_run(&["--out", out_s]);
    assert!(!status.success(), "{status:?}");
    // The earlier run, byte for byte, and nothing else in the folder.
    assert_eq!(snapshot(&out), before);
    // A leftover staging folder of the killed process is removed by the next run.
    let stale = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(".run.staging-"))
            .count()
    };
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case3",
        "--t-end",
        "10.5",
        "--out",
        out_s,
        "--no-rrd",
    ]);
    assert_eq!(stale(&dir), 0);
    let after = snapshot(&out);
    assert_ne!(after, before);
    // One run per folder: the recording of the earlier run does not outlive it.
    assert!(!after.contains_key("recording.rrd"), "{:?}", after.keys());
}

#[test]
fn a_folder_that_is_not_a_run_is_refused_before_any_work() {
    let dir = temp_dir("run-atomic", "foreign");
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let o = excite(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is not a run's output folder"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
}

/// A recording written to an explicit `--rrd` path (outside the run's folder) is written
/// beside it and renamed at the end: a real SIGINT into the run leaves the earlier
/// recording byte for byte, and no temporary file once the next run has finished.
#[test]
fn an_interrupted_run_leaves_an_earlier_explicit_recording_intact() {
    let dir = temp_dir("run-atomic", "rrd");
    let rrd = dir.join("rec.rrd");
    let rrd_s = rrd.to_str().unwrap();
    let out = |k: &str| dir.join(k).to_str().unwrap().to_string();
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case3",
        "--t-end",
        "10.5",
        "--out",
        &out("a"),
        "--rrd",
        rrd_s,
    ]);
    let before = std::fs::read(&rrd).unwrap();
    let status = interrupted_long_run(&["--out", &out("b"), "--rrd", rrd_s]);
    assert!(!status.success(), "{status:?}");
    assert_eq!(std::fs::read(&rrd).unwrap(), before);
    // The next run replaces it whole, and removes the hidden file the killed run left.
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case3",
        "--t-end",
        "10.2",
        "--out",
        &out("c"),
        "--rrd",
        rrd_s,
    ]);
    assert_ne!(std::fs::read(&rrd).unwrap(), before);
    let own_tmp = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(".rec.rrd.tmp-"))
        .count();
    assert_eq!(own_tmp, 0, "temporary recordings left");
}
