//! The MATPOWER reader on the project's 39-bus case and on the syntax fixtures.

mod common;

use common::*;
use excite_grid::{BusType, Network};

#[test]
fn case39_tables_are_read_completely() {
    let net = case39();
    assert_eq!(net.name, "case39");
    assert_eq!(net.base_mva, 100.0);
    assert_eq!(net.buses.len(), 39);
    assert_eq!(net.gens.len(), 10);
    assert_eq!(net.branches.len(), 46);
    // Published totals of the case (shared data README): 6254.23 MW, 1387.1 MVAr.
    let pd: f64 = net.buses.iter().map(|b| b.pd).sum();
    let qd: f64 = net.buses.iter().map(|b| b.qd).sum();
    assert!((pd - 6254.23).abs() < 1e-9, "total load {pd} MW");
    assert!((qd - 1387.1).abs() < 1e-9, "total load {qd} MVAr");
    // Bus types: 31 slack, 30 and 32–39 PV, the rest PQ.
    for b in &net.buses {
        let want = match b.id {
            31 => BusType::Slack,
            30 | 32..=39 => BusType::Pv,
            _ => BusType::Pq,
        };
        assert_eq!(b.kind, want, "bus {}", b.id);
    }
    // Spot values of each table.
    let b39 = &net.buses[net.bus_index(39).unwrap()];
    assert_eq!(
        (b39.pd, b39.qd, b39.vm, b39.va_deg),
        (1104.0, 250.0, 1.03, -14.535256)
    );
    assert_eq!(b39.base_kv, 345.0);
    let g = &net.gens[1];
    assert_eq!(
        (g.bus, g.pg, g.qg, g.vg, g.in_service),
        (31, 677.871, 221.574, 0.982, true)
    );
    let k = net.branch_index(30, 2).unwrap(); // either orientation
    let br = &net.branches[k];
    assert_eq!(
        (br.from, br.to, br.r, br.x, br.b),
        (2, 30, 0.0, 0.0181, 0.0)
    );
    assert_eq!((br.ratio, br.angle_deg, br.in_service), (1.025, 0.0, true));
    // A ratio of 0 in the file is stored as 1.
    let br = &net.branches[net.branch_index(1, 2).unwrap()];
    assert_eq!((br.ratio, br.r, br.x, br.b), (1.0, 0.0035, 0.0411, 0.6987));
    assert_eq!(net.branch_index(1, 3), None);
    // Dense indices follow the file order.
    for (i, b) in net.buses.iter().enumerate() {
        assert_eq!(net.bus_index(b.id), Some(i));
    }
    assert_eq!(net.bus_index(40), None);
}

#[test]
fn syntax_fixture_values_are_read() {
    let net = Network::from_matpower_file(&fixture("four_bus.m")).unwrap();
    assert_eq!(net.name, "four_bus");
    assert_eq!(net.base_mva, 100.0);
    assert_eq!(net.buses.len(), 4);
    // Row ended by a newline, scientific notation 1.5e2 / 3.0E1.
    let b2 = &net.buses[1];
    assert_eq!(
        (b2.id, b2.kind, b2.pd, b2.qd),
        (2, BusType::Pq, 150.0, 30.0)
    );
    // Comma-separated row.
    let b3 = &net.buses[2];
    assert_eq!(
        (b3.id, b3.kind, b3.pd, b3.qd, b3.gs, b3.bs),
        (3, BusType::Pv, 50.0, 10.0, 2.0, 15.0)
    );
    // Row continued with `...` (the comment after it ignored).
    let b4 = &net.buses[3];
    assert_eq!(
        (b4.id, b4.pd, b4.qd, b4.bs, b4.vm, b4.va_deg, b4.base_kv),
        (4, 80.0, -20.0, -5.0, 1.0, 0.0, 115.0)
    );
    // 21-column generator rows with Inf in QMAX/QMIN; an out-of-service generator.
    assert_eq!(net.gens.len(), 3);
    assert_eq!(
        (net.gens[0].vg, net.gens[1].pg, net.gens[1].vg),
        (1.02, 120.0, 1.01)
    );
    assert!(!net.gens[2].in_service);
    // Branches with two extra columns; rows ended by a newline; a phase shifter.
    assert_eq!(net.branches.len(), 5);
    assert_eq!(net.branches[1].r, 0.02);
    let ps = &net.branches[2];
    assert_eq!(
        (ps.from, ps.to, ps.ratio, ps.angle_deg, ps.x),
        (1, 4, 0.98, -3.0, 0.05)
    );
    assert!(!net.branches[4].in_service);
}

#[test]
fn syntax_fixture_equals_its_plain_twin() {
    let rich = Network::from_matpower_file(&fixture("four_bus.m")).unwrap();
    let plain = Network::from_matpower_file(&fixture("four_bus_plain.m")).unwrap();
    assert_eq!(rich.base_mva, plain.base_mva);
    assert_eq!(rich.buses, plain.buses);
    assert_eq!(rich.branches, plain.branches);
    assert_eq!(rich.gens, plain.gens);
}

#[test]
fn reader_accepts_missing_version_crlf_and_no_function_line() {
    let text = "mpc.baseMVA = 100;\r\nmpc.bus = [1 3 0 0 0 0 1 1 0 230; 2 1 10 5 0 0 1 1 0 230];\r\n\
                mpc.gen = [1 0 0 0 0 1 100 1];\r\nmpc.branch = [1, 2, 0.01, 0.1, 0, 0, 0, 0, 0, 0, 1];\r\n";
    let net = Network::from_matpower_str(text, "inline.m").unwrap();
    assert_eq!(net.name, "inline");
    assert_eq!(net.buses.len(), 2);
    assert_eq!(net.buses[1].pd, 10.0);
    assert_eq!(net.branches[0].x, 0.1);
}

#[test]
fn edited_tables_are_still_indexed_correctly() {
    let mut net = case39();
    net.buses.swap(0, 38);
    // bus_index never returns a stale index, even before reindex().
    assert_eq!(net.bus_index(39), Some(0));
    assert_eq!(net.bus_index(1), Some(38));
    net.reindex();
    assert_eq!(net.bus_index(39), Some(0));
    net.validate().unwrap();
}
