//! PSS/E RAW and DYR readers: the shipped cases' stored power-flow solutions, closed-form
//! transformer and ZIP-load cases written as RAW text, the DYR schemas against the files'
//! records, the unsupported-model error and substitutions, and the error messages.

use std::path::PathBuf;

use excite_grid::psse::{RawCase, Substitutions, check_models, parse_dyr, read_dyr};
use excite_grid::{BusType, Complex64, GridError, PowerFlowOptions, solve_power_flow};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/psse")
        .join(name)
}

/// Largest |V − V_stored| (complex, pu) over the buses, angles relative to the slack.
fn worst_stored_voltage_error(case: &RawCase) -> (f64, u32) {
    let net = &case.network;
    let pf = solve_power_flow(net, &PowerFlowOptions::default()).expect("power flow");
    let s = net
        .buses
        .iter()
        .position(|b| b.kind == BusType::Slack)
        .unwrap();
    let mut worst = (0.0, 0);
    for (i, b) in net.buses.iter().enumerate() {
        let ours = Complex64::from_polar(pf.vm[i], pf.va[i] - pf.va[s]);
        let stored = Complex64::from_polar(b.vm, (b.va_deg - net.buses[s].va_deg).to_radians());
        let d = (ours - stored).norm();
        if d > worst.0 {
            worst = (d, b.id);
        }
    }
    worst
}

/// The four ANDES cases hold solved power flows (VM to 5 decimals, VA to 4): excite's
/// Newton reproduces every bus voltage to 1e-4 pu (measured: 1.5e-5 to 4.0e-5 pu, the
/// largest a 2.4e-3° angle at Kundur's bus 8: PSS/E's own mismatch tolerance).
#[test]
fn andes_cases_reproduce_their_stored_solutions() {
    for (file, buses, branches, gens) in [
        ("andes/kundur.raw", 10, 15, 4),
        ("andes/ieee14.raw", 14, 20, 5),
        ("andes/npcc.raw", 140, 233, 48),
        ("andes/wecc.raw", 179, 263, 29),
    ] {
        let case = RawCase::from_file(&data(file)).unwrap();
        let net = &case.network;
        assert_eq!(case.version, 32, "{file}");
        assert_eq!(
            (net.buses.len(), net.branches.len(), net.gens.len()),
            (buses, branches, gens),
            "{file}"
        );
        assert_eq!(case.machines.len(), gens);
        let (err, bus) = worst_stored_voltage_error(&case);
        eprintln!("{file}: |ΔV| max {err:.2e} pu at bus {bus}");
        assert!(err < 1e-4, "{file}: |ΔV| = {err:e} pu at bus {bus}");
    }
}

/// IEEE 14: the machines at buses 2, 3, 6 and 8 are at QT in the stored
/// solution; they are PQ buses at that output, noted, and the stored voltages follow.
#[test]
fn ieee14_machines_at_their_limit_become_pq_buses() {
    let case = RawCase::from_file(&data("andes/ieee14.raw")).unwrap();
    let pq: Vec<u32> = case
        .network
        .buses
        .iter()
        .filter(|b| [2, 3, 6, 8].contains(&b.id) && b.kind == BusType::Pq)
        .map(|b| b.id)
        .collect();
    assert_eq!(pq, vec![2, 3, 6, 8]);
    assert_eq!(case.notes.len(), 4);
    assert!(case.notes[2].contains("bus 6") && case.notes[2].contains("QT = 10"));
    // Without the switch bus 6 would be held at VS = 1.03 instead of the stored 0.99871.
    let b6 = case.network.buses.iter().find(|b| b.id == 6).unwrap();
    assert!((b6.vm - 0.99871).abs() < 1e-12);
}

/// Machine names and machine data from the generator records.
#[test]
fn kundur_machines_are_named_by_bus_and_id() {
    let case = RawCase::from_file(&data("andes/kundur.raw")).unwrap();
    let names: Vec<&str> = case.machines.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["G1-1", "G2-1", "G3-1", "G4-1"]);
    assert!(case.machines.iter().all(|m| m.mbase == 900.0));
    // Skipped: the area, zone and owner sections, each named with its lines.
    let sections: Vec<&str> = case.skipped.iter().map(|s| s.section).collect();
    assert_eq!(sections, ["AREA", "ZONE", "OWNER"]);
}

/// A RAW case from parts: the system-wide line, buses, loads, generators, branches and
/// transformers (version 33 sections; the others empty).
fn raw(buses: &str, loads: &str, gens: &str, branches: &str, transformers: &str) -> String {
    let mut s = String::from("0, 100.00, 33, 0, 1, 60.00 / test\nTEST CASE\nSECOND LINE\n");
    for sec in [buses, loads, "", gens, branches, transformers] {
        s.push_str(sec);
        s.push_str("0 / END\n");
    }
    for _ in 0..12 {
        s.push_str("0 /\n");
    }
    s.push_str("Q\n");
    s
}

const SLACK: &str = "1,'SLACK', 230.0, 3, 1, 1, 1, 1.0, 0.0\n";
const GEN1: &str = "1,'1', 0.0, 0.0, 999.0, -999.0, 1.0, 0, 100.0, 0.0, 0.25, 0.0, 0.0, 1.0, 1\n";

/// A two-winding transformer with off-nominal ratios at both ends feeding a
/// constant-power load: through the ideal ratios the internal voltages are V_I/t1 and
/// V_J/t2 and the load's power passes unchanged, so u = V_J/t2 solves the two-bus
/// equation u⁴ + (2Qx − (1/t1)²)u² + x²(P² + Q²) = 0 with the sending voltage 1/t1.
#[test]
fn two_winding_ratios_match_the_ideal_transformer_closed_form() {
    let (t1, t2, x, p, q): (f64, f64, f64, f64, f64) = (1.05, 0.97, 0.1, 0.6, 0.2);
    let buses = format!("{SLACK}2,'LOAD', 115.0, 1, 1, 1, 1, 1.0, 0.0\n");
    let loads = format!(
        "2,'1', 1, 1, 1, {}, {}, 0, 0, 0, 0, 1, 1\n",
        p * 100.0,
        q * 100.0
    );
    let tr = format!(
        "1, 2, 0, '1', 1, 1, 1, 0.0, 0.0, 2, 'T1', 1, 1, 1.0\n0.0, {x}, 100.0\n{t1}, 0.0, 0.0, 100, 100, 100, 0, 0, 1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0\n{t2}, 0.0\n"
    );
    let case = RawCase::from_str(&raw(&buses, &loads, GEN1, "", &tr), "t.raw").unwrap();
    let pf = solve_power_flow(
        &case.network,
        &PowerFlowOptions {
            tolerance: 1e-13,
            ..PowerFlowOptions::default()
        },
    )
    .unwrap();
    let u1 = 1.0 / t1;
    let a = u1 * u1 - 2.0 * q * x;
    let u = ((a + (a * a - 4.0 * x * x * (p * p + q * q)).sqrt()) / 2.0).sqrt();
    let th = -(p * x / (u1 * u)).asin();
    assert!(
        (pf.vm[1] - t2 * u).abs() < 1e-12,
        "{} vs {}",
        pf.vm[1],
        t2 * u
    );
    assert!((pf.va[1] - th).abs() < 1e-12);
}

/// A three-winding transformer is a star: branch impedances from the pair impedances,
/// the star bus numbered after the largest bus, started at VMSTAR/ANSTAR; CZ = 2 pair
/// impedances rescaled from the winding base (50 MVA) to the system base (100 MVA).
#[test]
fn three_winding_transformer_is_a_star_with_an_internal_bus() {
    let buses =
        format!("{SLACK}2,'B2', 115.0, 1, 1, 1, 1, 1.0, 0.0\n7,'B7', 13.8, 1, 1, 1, 1, 1.0, 0.0\n");
    let loads = "2,'1', 1, 1, 1, 50.0, 10.0, 0, 0, 0, 0, 1, 1\n7,'1', 1, 1, 1, 20.0, 5.0, 0, 0, 0, 0, 1, 1\n";
    let w = |t: f64, ang: f64| {
        format!("{t}, 0.0, {ang}, 100, 100, 100, 0, 0, 1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0\n")
    };
    let tr = format!(
        "1, 2, 7, '1', 1, 2, 1, 0.001, -0.02, 2, 'T3', 1, 1, 1.0\n0.002, 0.05, 50.0, 0.004, 0.08, 50.0, 0.003, 0.06, 50.0, 0.99, -3.0\n{}{}{}",
        w(1.02, 0.0),
        w(0.98, 5.0),
        w(1.0, 0.0)
    );
    let case = RawCase::from_str(&raw(&buses, loads, GEN1, "", &tr), "t3.raw").unwrap();
    let net = &case.network;
    assert_eq!(case.star_buses.len(), 1);
    let star = case.star_buses[0].id;
    assert_eq!(star, 8); // largest bus number 7, plus 1
    let sb = net.buses.iter().find(|b| b.id == star).unwrap();
    assert_eq!((sb.vm, sb.va_deg), (0.99, -3.0));
    // Magnetizing admittance (CM = 1, pu on the system base) at the star bus.
    assert!((sb.gs - 0.1).abs() < 1e-12 && (sb.bs + 2.0).abs() < 1e-12);
    // Pair impedances on 100 MVA: twice the 50-MVA values.
    let (z12, z23, z31) = (
        Complex64::new(0.004, 0.10),
        Complex64::new(0.008, 0.16),
        Complex64::new(0.006, 0.12),
    );
    let expect = [
        (1, (z12 + z31 - z23) / 2.0, 1.02, 0.0),
        (2, (z12 + z23 - z31) / 2.0, 0.98, 5.0),
        (7, (z23 + z31 - z12) / 2.0, 1.0, 0.0),
    ];
    assert_eq!(net.branches.len(), 3);
    for (br, (from, z, t, ang)) in net.branches.iter().zip(expect) {
        assert_eq!((br.from, br.to), (from, star));
        assert!((br.r - z.re).abs() < 1e-15 && (br.x - z.im).abs() < 1e-15);
        assert_eq!((br.ratio, br.angle_deg), (t, ang));
    }
    let pf = solve_power_flow(net, &PowerFlowOptions::default()).unwrap();
    assert!(pf.max_mismatch < 1e-10);
}

/// PSS/E load components and shunts land in the ZIP fields with excite's signs.
#[test]
fn zip_loads_and_shunts_are_converted_with_their_signs() {
    let buses = format!("{SLACK}2,'B2', 115.0, 1, 1, 1, 1, 1.0, 0.0\n");
    // Two loads at bus 2 (summed) and one out of service (skipped, listed).
    let loads = "2,'1', 1, 1, 1, 10.0, 4.0, 20.0, 3.0, 5.0, -7.0, 1, 1\n\
                 2,'2', 1, 1, 1, 1.0, 1.0, 0, 0, 0, 0, 1, 1\n\
                 2,'3', 0, 1, 1, 99.0, 99.0, 0, 0, 0, 0, 1, 1\n";
    let mut text = raw(
        &buses,
        loads,
        GEN1,
        "1, 2, '1', 0.01, 0.1, 0.02, 0, 0, 0, 0.0, 0.05, 0.0, -0.03, 1\n",
        "",
    );
    // A fixed shunt: the third section.
    text = text.replacen(
        "0 / END\n0 / END\n",
        "0 / END\n2, '1', 1, 2.0, 30.0\n0 / END\n",
        1,
    );
    let case = RawCase::from_str(&text, "zip.raw").unwrap();
    let b = &case.network.buses[1];
    assert_eq!((b.pd, b.qd, b.pi, b.qi), (11.0, 5.0, 20.0, 3.0));
    // gs = YP + GL; bs = YQ (negative: inductive) + BL + the line's BJ (−0.03 pu · 100).
    assert!((b.gs - 7.0).abs() < 1e-12, "gs {}", b.gs);
    assert!((b.bs - (-7.0 + 30.0 - 3.0)).abs() < 1e-12, "bs {}", b.bs);
    // The line's BI (0.05 pu) at bus 1.
    assert!((case.network.buses[0].bs - 5.0).abs() < 1e-12);
    assert_eq!(case.skipped.len(), 1);
    assert!(
        case.skipped[0]
            .reason
            .contains("load 3 at bus 2: out of service")
    );
    assert_eq!(case.skipped[0].line, 9);
}

fn err_text(r: Result<RawCase, GridError>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(_) => panic!("expected an error"),
    }
}

#[test]
fn raw_errors_name_file_line_field_and_value() {
    let buses = format!("{SLACK}2,'B2', 115.0, 1, 1, 1, 1, 1.0x, 0.0\n");
    let e = err_text(RawCase::from_str(&raw(&buses, "", GEN1, "", ""), "bad.raw"));
    assert_eq!(
        e,
        "bad.raw:5: BUS DATA field 8 (VM): \"1.0x\" is not a finite number (record \
         `2,'B2', 115.0, 1, 1, 1, 1, 1.0x, 0.0`)"
    );
    let v = raw(SLACK, "", GEN1, "", "").replacen("33,", "34,", 1);
    let e = err_text(RawCase::from_str(&v, "v34.raw"));
    assert!(
        e.starts_with(
            "v34.raw:1: CASE IDENTIFICATION DATA field 3 (REV): RAW version 34 is not supported"
        ),
        "{e}"
    );
    let tr = "1, 2, 0, '1', 4, 1, 1, 0, 0, 2, 'T', 1, 1, 1.0\n0.0, 0.1, 100.0\n1.0, 0.0, 0.0\n1.0, 0.0\n";
    let buses = format!("{SLACK}2,'B2', 115.0, 1, 1, 1, 1, 1.0, 0.0\n");
    let e = err_text(RawCase::from_str(&raw(&buses, "", GEN1, "", tr), "cw.raw"));
    assert_eq!(
        e,
        "cw.raw:12: TRANSFORMER DATA field 5 (CW): code 4 is not one of 1–3"
    );
    let e = err_text(RawCase::from_str(
        &raw(
            SLACK,
            "",
            "5,'1', 0, 0, 9, -9, 1.0, 0, 100, 0, 0.2, 0, 0, 1, 1\n",
            "",
            "",
        ),
        "g.raw",
    ));
    assert_eq!(
        e,
        "g.raw:8: GENERATOR DATA field 1 (I): bus 5 is not in the BUS DATA"
    );
    // Data past the last section is refused, not dropped.
    let extra = raw(SLACK, "", GEN1, "", "").replacen("Q\n", "0 /\n0 /\n0 /\n0 /\n1, 2, 3\nQ\n", 1);
    let e = err_text(RawCase::from_str(&extra, "extra.raw"));
    assert!(
        e.starts_with(
            "extra.raw:28: RAW sections: data after the last section (INDUCTION MACHINE DATA)"
        ),
        "{e}"
    );
    // Equipment excite does not model: refused with the section and its lines.
    let dc = raw(SLACK, "", GEN1, "", "").replacen(
        "0 /\n",
        "0 /\n1, 1, 100, 500, 1, 1, 1\n2, 3\n4, 5\n",
        1,
    );
    let e = err_text(RawCase::from_str(&dc, "dc.raw"));
    assert!(
        e.starts_with(
            "dc.raw:13: TWO-TERMINAL DC DATA: 3 line(s) of TWO-TERMINAL DC data (lines 13–15)"
        ),
        "{e}"
    );
}

/// The DYR schemas match every record of the four ANDES files (a wrong count would be
/// an error naming the model), and values carry their PSS/E names.
#[test]
fn dyr_files_parse_with_their_schemas() {
    let k = read_dyr(&data("andes/kundur_full.dyr")).unwrap();
    assert_eq!(k.len(), 13);
    let g1 = &k[0];
    assert_eq!(
        (g1.model.as_str(), g1.bus, g1.id.as_str(), g1.line),
        ("GENROU", Some(1), "1", 1)
    );
    assert_eq!(g1.machine(), "G1-1");
    assert_eq!(
        (
            g1.param("T'do"),
            g1.param("H"),
            g1.param("Xd"),
            g1.param("X''d"),
            g1.param("S(1.2)")
        ),
        (Some(8.0), Some(6.5), Some(1.8), Some(0.25), Some(0.0))
    );
    let exdc2 = &k[1];
    assert_eq!((exdc2.model.as_str(), exdc2.line), ("EXDC2", 4)); // 'EXDC2 ' trimmed
    assert_eq!(
        (
            exdc2.param("KA"),
            exdc2.param("VRMIN"),
            exdc2.param("SE(E2)")
        ),
        (Some(20.0), Some(-4.16), Some(1.0))
    );
    // ANDES's own event record (not PSS/E data) is kept, keyed by its text.
    let toggle = k.last().unwrap();
    assert_eq!(
        (toggle.model.as_str(), toggle.bus, toggle.key.as_str()),
        ("TOGGLE", None, "Line")
    );
    for (file, n) in [
        ("andes/ieee14.dyr", 20),
        ("andes/npcc_full.dyr", 101),
        ("andes/wecc_full.dyr", 116),
    ] {
        assert_eq!(read_dyr(&data(file)).unwrap().len(), n, "{file}");
    }
}

#[test]
fn unsupported_models_are_listed_in_one_error_and_substitutions_warn_per_record() {
    let recs = read_dyr(&data("andes/ieee14.dyr")).unwrap();
    let supported = ["GENROU", "EXST1", "TGOV1", "IEEEG1", "IEEEST", "ST2CUT"];
    let e = check_models(&recs, &supported, &Substitutions::default(), "ieee14.dyr").unwrap_err();
    assert_eq!(
        e.to_string(),
        "ieee14.dyr: DYR models: unsupported dynamic model(s): ESST3A (4 records, lines 9, \
         39, 52, 62); TOGGLE (2 records, lines 69, 70); excite supports GENROU, EXST1, TGOV1, \
         IEEEG1, IEEEST, ST2CUT; substitute them (FROM=TO) or drop them (FROM=none)"
    );
    let subs = Substitutions::parse("esst3a=EXST1x").unwrap_err();
    assert!(
        subs.to_string()
            .contains("EXST1X is not a model excite knows")
    );
    // ESST3A's parameters do not carry over to EXST1, which has no typical values.
    assert!(Substitutions::parse("ESST3A=EXST1").is_err());
    let subs = Substitutions::parse("ESST3A=SEXS, TOGGLE=none").unwrap();
    let (kept, warnings) = check_models(
        &recs,
        &[
            "GENROU", "EXST1", "TGOV1", "IEEEG1", "IEEEST", "ST2CUT", "SEXS",
        ],
        &subs,
        "ieee14.dyr",
    )
    .unwrap();
    assert_eq!(kept.len(), 18);
    assert_eq!(warnings.len(), 6);
    assert!(warnings[0].starts_with("ieee14.dyr:9: ESST3A of machine G1-1 replaced by SEXS (typical values, not its values: TA/TB = 0.1, TB = 10"), "{}", warnings[0]);
    assert!(
        warnings[5].starts_with("ieee14.dyr:70: TOGGLE of machine Line-"),
        "{}",
        warnings[5]
    );
    let sexs = kept.iter().find(|r| r.model == "SEXS").unwrap();
    assert_eq!(
        (sexs.bus, sexs.line, sexs.param("K")),
        (Some(1), 9, Some(100.0))
    );
    // Same layout: the values carry over.
    let g = parse_dyr(
        "3 'GENROE' 1 8 0.03 0.4 0.05 6.5 0 1.8 1.7 0.3 0.55 0.25 0.06 0.1 0.3 /\n",
        "g.dyr",
    )
    .unwrap();
    let (kept, w) = check_models(
        &g,
        &["GENROU"],
        &Substitutions::parse("GENROE=GENROU").unwrap(),
        "g.dyr",
    )
    .unwrap();
    assert_eq!(
        (kept[0].model.as_str(), kept[0].param("S(1.2)")),
        ("GENROU", Some(0.3))
    );
    assert!(w[0].contains("keeping its values"));
}

#[test]
fn dyr_records_continue_over_lines_and_errors_name_the_record() {
    let text = "// a comment line\n 1 'GENCLS' 'G1' 3.5\n   0.0 / trailing comment\n@! header\n2,'TGOV1',1,0.05,0.5,1,0,3,10,0/\n";
    let r = parse_dyr(text, "c.dyr").unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!(
        (
            r[0].line,
            r[0].id.as_str(),
            r[0].param("H"),
            r[0].param("D")
        ),
        (2, "G1", Some(3.5), Some(0.0))
    );
    assert_eq!((r[1].line, r[1].param("T3")), (5, Some(10.0)));
    let e = parse_dyr("1 'GENCLS' 1 3.5 0.0\n", "u.dyr")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "u.dyr:1: record end: the record starting here (`1 'GENCLS' 1 3.5 0.0`) has no terminating `/`"
    );
    let e = parse_dyr("\n1 'GENCLS' 1 3.5 /\n", "n.dyr")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "n.dyr:2: GENCLS values: DYR record `1 'GENCLS' 1 3.5 /`: GENCLS has 2 values (H, D), the record gives 1"
    );
    let e = parse_dyr("1 'TGOV1' 1 0.05 x 1 0 3 10 0 /\n", "x.dyr")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "x.dyr:1: TGOV1 value 2 (T1): DYR record `1 'TGOV1' 1 0.05 x 1 0 3 10 0 /`: \"x\" is not a finite number"
    );
}

/// The NREL-Sienna PowerSystemsTestData cases (no licence stated, so not shipped):
/// run with `EXCITE_PSSE_EXTRA=/path/to/dir` holding `11BUS_KUNDUR.raw`, `14bus.raw`,
/// `240busWECC_2018_PSS32_fixed_shunts.raw` and `ACTIVSg2000.RAW`.
#[test]
#[ignore = "needs EXCITE_PSSE_EXTRA (unshipped third-party cases)"]
fn sienna_cases_reproduce_their_stored_solutions() {
    let dir = PathBuf::from(std::env::var("EXCITE_PSSE_EXTRA").expect("EXCITE_PSSE_EXTRA"));
    for file in [
        "11BUS_KUNDUR.raw",
        "14bus.raw",
        "240busWECC_2018_PSS32_fixed_shunts.raw",
        "ACTIVSg2000.RAW",
    ] {
        let case = RawCase::from_file(&dir.join(file)).unwrap();
        let (err, bus) = worst_stored_voltage_error(&case);
        eprintln!(
            "{file}: {} buses, |ΔV| max {err:.2e} pu at bus {bus}",
            case.network.buses.len()
        );
        assert!(err < 1e-4, "{file}: |ΔV| = {err:e} pu at bus {bus}");
    }
}

/// ANDES's power flow (tests/reference/andes/<case>_pf.csv, run_andes.py) holds every PV
/// bus at VS: excite's `network_at_set_points` is the same network, and its Newton
/// solution agrees with ANDES's (ANDES stops at a mismatch of 1e-6 pu) to 1e-5 pu.
#[test]
fn set_point_network_matches_andes_power_flow() {
    for case_name in ["kundur", "ieee14"] {
        let case = RawCase::from_file(&data(&format!("andes/{case_name}.raw"))).unwrap();
        let net = case.network_at_set_points();
        let pf = solve_power_flow(&net, &PowerFlowOptions::default()).unwrap();
        let csv = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/reference/andes")
            .join(format!("{case_name}_pf.csv"));
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut n = 0;
        let mut worst: f64 = 0.0;
        for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let bus: u32 = f[0].parse().unwrap();
            let (vm, va): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
            let i = net.bus_index(bus).unwrap();
            let d =
                (Complex64::from_polar(pf.vm[i], pf.va[i]) - Complex64::from_polar(vm, va)).norm();
            worst = worst.max(d);
            n += 1;
        }
        assert_eq!(n, net.buses.len());
        eprintln!("{case_name}: |V − V_ANDES| max {worst:.2e} pu");
        assert!(worst < 1e-5, "{case_name}: {worst:e}");
    }
    // IEEE 14 at its set points is another operating point than the stored one.
    let case = RawCase::from_file(&data("andes/ieee14.raw")).unwrap();
    let i6 = case.network.bus_index(6).unwrap();
    let at_vs = case.network_at_set_points();
    assert_eq!(
        (at_vs.buses[i6].kind, at_vs.gens[3].vg),
        (BusType::Pv, 1.03)
    );
    assert_eq!(case.network.buses[i6].kind, BusType::Pq);
}

/// CW = 2 (ratios in kV), CZ = 3 (load loss in W, |Z| on the winding base) and CM = 2
/// (no-load loss in W, exciting current on the winding base), by hand:
/// t1 = 236.9/230, t2 = 117.3/115; r = 20 000 W/(10⁶·50 MVA) = 4e-4, x = √(0.05² − r²) on
/// 50 MVA, both ×100/50 and ×t2² (the impedance seen from J); G = 1000 W/(10⁶·100 MVA),
/// |Y| = 0.01·50/100, B = −√(|Y|² − G²), at bus I.
#[test]
fn transformer_codes_convert_to_the_system_base() {
    let buses = format!("{SLACK}2,'LOAD', 115.0, 1, 1, 1, 1, 1.0, 0.0\n");
    let tr = "1, 2, 0, '1', 2, 3, 2, 1000.0, 0.01, 2, 'T', 1, 1, 1.0\n20000.0, 0.05, 50.0\n\
              236.9, 230.0, -2.5, 100, 100, 100, 0, 0, 1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0\n117.3, 115.0\n";
    let case = RawCase::from_str(&raw(&buses, "", GEN1, "", tr), "codes.raw").unwrap();
    let br = &case.network.branches[0];
    let (t1, t2) = (236.9 / 230.0, 117.3 / 115.0);
    let r: f64 = 20_000.0 / (1e6 * 50.0);
    let x = (0.05f64 * 0.05 - r * r).sqrt();
    assert!((br.ratio - t1 / t2).abs() < 1e-15 && br.angle_deg == -2.5);
    assert!((br.r - 2.0 * r * t2 * t2).abs() < 1e-15, "{}", br.r);
    assert!((br.x - 2.0 * x * t2 * t2).abs() < 1e-15, "{}", br.x);
    let g = 1000.0 / (1e6 * 100.0);
    let y: f64 = 0.01 * 50.0 / 100.0;
    let b1 = &case.network.buses[0];
    assert!(
        (b1.gs - g * 100.0).abs() < 1e-13 && (b1.bs + (y * y - g * g).sqrt() * 100.0).abs() < 1e-13
    );
    // CZ = 2 with a winding nominal voltage other than the bus base is refused.
    let tr2 = tr
        .replacen("1, 2, 0, '1', 2, 3, 2", "1, 2, 0, '1', 2, 2, 2", 1)
        .replacen("117.3, 115.0", "117.3, 110.0", 1);
    let e = err_text(RawCase::from_str(
        &raw(&buses, "", GEN1, "", &tr2),
        "cz.raw",
    ));
    assert!(e.starts_with("cz.raw:15: TRANSFORMER DATA line 4 field 2 (NOMV2): CZ = 2 with a winding nominal voltage 110 kV"), "{e}");
}
