//! Malformed cases: every error names the file, the line and the field, and says what is
//! wrong. The template is a valid 3-bus case; each test changes one thing.

mod common;

use common::*;
use excite_grid::{GridError, Network, PowerFlowOptions, solve_power_flow};

/// Line numbers: 1 function, 2 version, 3 baseMVA, 4 `mpc.bus = [`, 5–7 buses 1–3,
/// 8 `];`, 9 `mpc.gen = [`, 10–11 generators, 12 `];`, 13 `mpc.branch = [`,
/// 14–15 branches 1-2 and 2-3, 16 `];`.
const TEMPLATE: &str = "function mpc = tiny
mpc.version = '2';
mpc.baseMVA = 100;
mpc.bus = [
	1	3	0	0	0	0	1	1	0	230	1	1.1	0.9;
	2	2	0	0	0	0	1	1	0	230	1	1.1	0.9;
	3	1	90	30	0	0	1	1	0	230	1	1.1	0.9;
];
mpc.gen = [
	1	0	0	99	-99	1.00	100	1	200	0;
	2	50	0	99	-99	1.01	100	1	200	0;
];
mpc.branch = [
	1	2	0.01	0.10	0.02	0	0	0	0	0	1	-360	360;
	2	3	0.01	0.10	0.02	0	0	0	0	0	1	-360	360;
];
";

/// The template with line `line` (1-based) replaced by `text`.
fn with_line(line: usize, text: &str) -> String {
    let mut lines: Vec<&str> = TEMPLATE.lines().collect();
    lines[line - 1] = text;
    lines.join("\n")
}

fn parse_err(text: &str) -> GridError {
    Network::from_matpower_str(text, "tiny.m").expect_err("the case must be rejected")
}

fn pf_err(text: &str) -> GridError {
    let net = Network::from_matpower_str(text, "tiny.m").expect("the case parses");
    solve_power_flow(&net, &PowerFlowOptions::default()).expect_err("the power flow must fail")
}

/// Assert the message contains every piece.
fn says(e: &GridError, pieces: &[&str]) {
    let msg = e.to_string();
    for p in pieces {
        assert!(msg.contains(p), "message `{msg}` lacks `{p}`");
    }
}

#[test]
fn template_is_valid() {
    let net = Network::from_matpower_str(TEMPLATE, "tiny.m").unwrap();
    let pf = solve_power_flow(&net, &PowerFlowOptions::default()).unwrap();
    assert!(pf.converged);
}

#[test]
fn malformed_row() {
    let e = parse_err(&with_line(6, "\t2\t2\t0\t0\t0\t0\t1\t1\t0\t230\t1\t1.1;"));
    says(
        &e,
        &["tiny.m:6: mpc.bus: malformed row: 12 columns, but the row at line 5 has 13"],
    );
    let e = parse_err(&with_line(5, "\t1\t3\t0\t0\t0\t0\t1\t1\t0;"));
    says(
        &e,
        &[
            "tiny.m:5: mpc.bus: malformed row: 9 columns, at least 10 are required (BUS_I … BASE_KV)",
        ],
    );
    let e = parse_err(&with_line(14, "\t1\t2\t0.01\t0.10\t0.02\t0\t0\t0\t0\t0;"));
    says(&e, &["tiny.m:14: mpc.branch: malformed row: 10 columns"]);
}

#[test]
fn branch_and_generator_to_unknown_bus() {
    let e = parse_err(&with_line(
        15,
        "\t2\t9\t0.01\t0.10\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;",
    ));
    assert!(
        matches!(
            e,
            GridError::UnknownBus {
                line: 15,
                bus: 9,
                ..
            }
        ),
        "{e:?}"
    );
    says(
        &e,
        &["tiny.m:15: mpc.branch column 2 (T_BUS): bus 9 is not in mpc.bus"],
    );
    let e = parse_err(&with_line(11, "\t4\t50\t0\t99\t-99\t1.01\t100\t1\t200\t0;"));
    says(
        &e,
        &["tiny.m:11: mpc.gen column 1 (GEN_BUS): bus 4 is not in mpc.bus"],
    );
}

#[test]
fn no_slack_bus() {
    let e = pf_err(&with_line(
        5,
        "\t1\t2\t0\t0\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    assert!(matches!(e, GridError::NoSlack { .. }));
    says(&e, &["tiny.m: no slack bus: no bus of type 3"]);
}

#[test]
fn two_slack_buses_when_the_file_is_taken_as_is() {
    let text = with_line(6, "\t2\t3\t0\t0\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;");
    let e = pf_err(&text);
    assert!(
        matches!(
            e,
            GridError::TwoSlacks {
                line: 6,
                first: 1,
                second: 2,
                ..
            }
        ),
        "{e:?}"
    );
    says(
        &e,
        &["tiny.m:6: mpc.bus column 2 (BUS_TYPE): bus 2 is a second slack bus (bus 1"],
    );
    // With a slack override the file is not taken as is: both become PV except the slack.
    let net = Network::from_matpower_str(&text, "tiny.m").unwrap();
    let o = PowerFlowOptions {
        slack: Some(2),
        ..PowerFlowOptions::default()
    };
    assert!(solve_power_flow(&net, &o).is_ok());
}

#[test]
fn zero_or_unphysical_impedance() {
    let e = parse_err(&with_line(
        14,
        "\t1\t2\t0\t0\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;",
    ));
    assert!(
        matches!(
            e,
            GridError::InvalidBranch {
                line: 14,
                from: 1,
                to: 2,
                ..
            }
        ),
        "{e:?}"
    );
    says(
        &e,
        &["tiny.m:14: branch 1-2: mpc.branch column 4 (BR_X): zero series impedance"],
    );
    let e = parse_err(&with_line(
        14,
        "\t1\t2\t-0.2\t0.1\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;",
    ));
    says(
        &e,
        &[
            "tiny.m:14: branch 1-2: mpc.branch column 3 (BR_R): negative resistance -0.2 pu \
           larger in magnitude than the reactance 0.1 pu",
        ],
    );
    // An equivalent's negative resistance, smaller than its reactance, is taken.
    let text = with_line(14, "\t1\t2\t-0.01\t0.1\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;");
    let net = Network::from_matpower_str(&text, "tiny.m").unwrap();
    assert!(
        solve_power_flow(&net, &PowerFlowOptions::default())
            .unwrap()
            .converged
    );
    let e = parse_err(&with_line(
        14,
        "\t1\t2\t0.01\tInf\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;",
    ));
    says(
        &e,
        &["tiny.m:14: branch 1-2: mpc.branch column 4 (BR_X): must be finite, got inf"],
    );
    let e = parse_err(&with_line(
        14,
        "\t1\t2\t0.01\t0.1\t0.02\t0\t0\t0\t-1\t0\t1\t-360\t360;",
    ));
    says(
        &e,
        &["mpc.branch column 9 (TAP): tap ratio must be positive"],
    );
    let e = parse_err(&with_line(
        14,
        "\t1\t1\t0.01\t0.1\t0.02\t0\t0\t0\t0\t0\t1\t-360\t360;",
    ));
    says(
        &e,
        &[
            "tiny.m:14: branch 1-1: mpc.branch column 2 (T_BUS): a branch must join two different buses",
        ],
    );
}

#[test]
fn non_numeric_field() {
    let e = parse_err(&with_line(
        7,
        "\t3\t1\t9o\t30\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    assert!(
        matches!(&e, GridError::Parse { line: 7, field, .. } if field == "mpc.bus column 3 (PD)"),
        "{e:?}"
    );
    says(
        &e,
        &["tiny.m:7: mpc.bus column 3 (PD): `9o` is not a number"],
    );
    // Even in a column the power flow does not use (VMAX).
    let e = parse_err(&with_line(
        7,
        "\t3\t1\t90\t30\t0\t0\t1\t1\t0\t230\t1\tx\t0.9;",
    ));
    says(
        &e,
        &["tiny.m:7: mpc.bus column 12 (VMAX): `x` is not a number"],
    );
    let e = parse_err(&with_line(3, "mpc.baseMVA = hundred;"));
    says(&e, &["tiny.m:3: mpc.baseMVA: `hundred` is not a number"]);
    let e = parse_err(&with_line(
        7,
        "\t3\t1\t90\t'30'\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    says(
        &e,
        &["tiny.m:7: mpc.bus: unexpected text '30' in a numeric matrix"],
    );
}

#[test]
fn empty_and_incomplete_files() {
    says(&parse_err(""), &["tiny.m: mpc: empty file"]);
    says(
        &parse_err("% only a comment\n\n"),
        &["tiny.m: mpc: empty file"],
    );
    let no_branch: String = TEMPLATE.lines().take(12).collect::<Vec<_>>().join("\n");
    says(&parse_err(&no_branch), &["tiny.m: mpc.branch: missing"]);
    let open: String = TEMPLATE.lines().take(15).collect::<Vec<_>>().join("\n");
    says(
        &parse_err(&open),
        &["tiny.m:13: mpc.branch: unterminated matrix"],
    );
    let e = Network::from_matpower_file(&fixture("no_such_case.m")).unwrap_err();
    assert!(matches!(e, GridError::Io { .. }));
    says(&e, &["no_such_case.m: cannot read case file"]);
}

#[test]
fn bad_integers_types_and_statuses() {
    let e = parse_err(&with_line(
        7,
        "\t3.5\t1\t90\t30\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    says(
        &e,
        &["tiny.m:7: mpc.bus column 1 (BUS_I): bus number must be a positive integer, got 3.5"],
    );
    let e = parse_err(&with_line(
        7,
        "\t3\t5\t90\t30\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    says(
        &e,
        &[
            "tiny.m:7: mpc.bus column 2 (BUS_TYPE): bus 3: type must be 1 (PQ), 2 (PV) or 3 (slack), got 5",
        ],
    );
    let e = parse_err(&with_line(
        7,
        "\t3\t4\t90\t30\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    says(&e, &["bus 3: type 4 (isolated bus) is not supported"]);
    let e = parse_err(&with_line(11, "\t2\t50\t0\t99\t-99\t1.01\t100\t2\t200\t0;"));
    says(
        &e,
        &[
            "tiny.m:11: mpc.gen column 8 (GEN_STATUS): status must be 1 (in service) or 0 (out of service), got 2",
        ],
    );
    let e = parse_err(&with_line(
        7,
        "\t2\t1\t90\t30\t0\t0\t1\t1\t0\t230\t1\t1.1\t0.9;",
    ));
    says(
        &e,
        &["tiny.m:7: mpc.bus column 1 (BUS_I): duplicate bus number 2 (first defined at line 6)"],
    );
    let e = parse_err(&with_line(
        7,
        "\t3\t1\t90\t30\t0\t0\t1\t0\t0\t230\t1\t1.1\t0.9;",
    ));
    says(
        &e,
        &["tiny.m:7: mpc.bus column 8 (VM): bus 3: must be a positive voltage, got 0"],
    );
    let e = parse_err(&with_line(11, "\t2\t50\t0\t99\t-99\t0\t100\t1\t200\t0;"));
    says(
        &e,
        &[
            "tiny.m:11: generator at bus 2: mpc.gen column 6 (VG): voltage set-point must be positive",
        ],
    );
    let e = parse_err(&with_line(3, "mpc.baseMVA = 0;"));
    says(
        &e,
        &["tiny.m:3: mpc.baseMVA: must be a positive number, got 0"],
    );
}

#[test]
fn unsupported_syntax_and_versions() {
    let e = parse_err(&with_line(2, "mpc.version = '1';"));
    says(
        &e,
        &["tiny.m:2: mpc.version: case format version '1' is not supported"],
    );
    let e = parse_err(&format!("{TEMPLATE}mpc.bus(3, 3) = 95;\n"));
    says(
        &e,
        &["tiny.m:17: statement: unsupported statement starting with `mpc.bus(3`"],
    );
    let e = parse_err(&with_line(3, "mpc.baseMVA = 100 * 2;"));
    says(
        &e,
        &["tiny.m:3: mpc.baseMVA: unexpected `*` after the value"],
    );
    let e = parse_err(&format!("{TEMPLATE}mpc.bus = [];\n"));
    says(
        &e,
        &["tiny.m:17: mpc.bus: assigned twice (first at line 4)"],
    );
    let e = parse_err(&with_line(2, "mpc.version = '2;"));
    says(&e, &["tiny.m:2: string: unterminated string literal"]);
}

#[test]
fn conflicting_voltage_set_points_on_one_bus() {
    let text = TEMPLATE.replace(
        "\t2\t50\t0\t99\t-99\t1.01\t100\t1\t200\t0;",
        "\t2\t50\t0\t99\t-99\t1.01\t100\t1\t200\t0;\n\t2\t10\t0\t99\t-99\t1.02\t100\t1\t200\t0;",
    );
    let e = pf_err(&text);
    says(
        &e,
        &[
            "tiny.m:12: generator at bus 2: mpc.gen column 6 (VG): voltage set-point 1.02 differs from 1.01",
        ],
    );
}

#[test]
fn slack_override_errors() {
    let net = Network::from_matpower_str(TEMPLATE, "tiny.m").unwrap();
    let run = |slack| {
        solve_power_flow(
            &net,
            &PowerFlowOptions {
                slack: Some(slack),
                ..PowerFlowOptions::default()
            },
        )
        .unwrap_err()
    };
    says(
        &run(8),
        &["slack bus override: bus 8 is not in network `tiny`"],
    );
    says(
        &run(3),
        &["invalid slack bus = 3: the bus has no in-service generator"],
    );
}

#[test]
fn fixtures_report_file_line_and_field() {
    let cases = [
        (
            "bad_row.m",
            "bad_row.m:8: mpc.bus: malformed row: 9 columns, but the row at line 6 has 13",
        ),
        (
            "bad_unknown_bus.m",
            "bad_unknown_bus.m:18: mpc.branch column 2 (T_BUS): bus 7 is not in mpc.bus",
        ),
        (
            "bad_zero_impedance.m",
            "bad_zero_impedance.m:20: branch 3-4: mpc.branch column 4 (BR_X): zero series impedance",
        ),
        (
            "bad_nonnumeric.m",
            "bad_nonnumeric.m:9: mpc.bus column 6 (BS): `abc` is not a number",
        ),
        ("bad_empty.m", "bad_empty.m: mpc: empty file"),
    ];
    for (file, want) in cases {
        let e = Network::from_matpower_file(&fixture(file)).unwrap_err();
        says(&e, &[want]);
    }
    let pf = |file: &str| {
        let net = Network::from_matpower_file(&fixture(file)).unwrap();
        solve_power_flow(&net, &PowerFlowOptions::default()).unwrap_err()
    };
    says(&pf("bad_no_slack.m"), &["bad_no_slack.m: no slack bus"]);
    says(
        &pf("bad_two_slacks.m"),
        &["bad_two_slacks.m:8: mpc.bus column 2 (BUS_TYPE): bus 3 is a second slack bus (bus 1"],
    );
}

/// A UTF-8 byte-order mark at the start of a case file is skipped: the same network.
#[test]
fn a_byte_order_mark_is_skipped() {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/wscc9/wscc9.m");
    let text = std::fs::read_to_string(path).unwrap();
    let plain = excite_grid::Network::from_matpower_str(&text, "wscc9.m").unwrap();
    let bom =
        excite_grid::Network::from_matpower_str(&format!("\u{feff}{text}"), "wscc9.m").unwrap();
    assert_eq!(plain, bom);
}
