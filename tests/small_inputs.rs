//! Small inputs that used to be accepted silently: a fixed-length array with extra
//! entries, a disturbance time with no disturbance, a truncated recording listed as fine.

mod common;

use common::{excite, ok, root, stderr, temp_dir};

#[test]
fn a_fixed_length_array_with_extra_entries_is_refused() {
    let dir = temp_dir("small", "efd");
    let paper = root().join("designs/paper.toml");
    let file = dir.join("d.toml");
    std::fs::write(
        &file,
        format!(
            "extends = {:?}\nname = \"efd3\"\n[system]\nefd_limits = [-5.0, 5.0, 7.0]\n",
            paper.display().to_string()
        ),
    )
    .unwrap();
    let o = excite(&[
        "run",
        file.to_str().unwrap(),
        "--case",
        "case1",
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("efd_limits") && e.contains("invalid length 3, expected exactly 2 values"),
        "{e}"
    );
    assert!(!dir.join("o").exists());
}

#[test]
fn a_disturbance_time_without_a_disturbance_is_refused() {
    let dir = temp_dir("small", "tfault");
    for flag in ["--t-fault", "--t-clear"] {
        let o = excite(&[
            "run",
            "designs/paper.toml",
            flag,
            "1",
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("{flag} 1: there is no disturbance to time")),
            "{}",
            stderr(&o)
        );
    }
    // With a fault, or with a case whose disturbances it moves, it is a time.
    ok(&[
        "run",
        "designs/paper.toml",
        "--fault",
        "bus:16",
        "--t-fault",
        "1",
        "--t-clear",
        "1.05",
        "--t-end",
        "2",
        "--no-rrd",
        "--out",
        dir.join("f").to_str().unwrap(),
    ]);
}

#[test]
fn a_truncated_recording_is_not_listed_as_fine() {
    let dir = temp_dir("small", "rrd");
    let out = dir.join("o");
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case1",
        "--t-end",
        "10.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    let rrd = out.join("recording.rrd");
    ok(&["view", rrd.to_str().unwrap(), "--list"]);
    let bytes = std::fs::read(&rrd).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = excite(&["view", cut.to_str().unwrap(), "--list"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the recording is incomplete"),
        "{}",
        stderr(&o)
    );
}
