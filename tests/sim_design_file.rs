//! The simulation sections of the paper's design file load into typed values.

use std::path::Path;

use excite_study::design_file::{DesignFile, DisturbanceSpec, IntegratorSpec};
use excite_study::sim::MachineKind;

#[test]
fn paper_design_has_the_three_cases() {
    let f = DesignFile::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/designs/paper.toml"
    )))
    .unwrap();
    let s = &f.spec;
    assert_eq!(s.system.slack_bus, Some(39));
    assert_eq!(s.system.machine_model, MachineKind::TwoAxis);
    assert_eq!(s.system.efd_limits, [-5.0, 5.0]);
    assert_eq!(s.simulation.t_end, 20.0);
    assert_eq!(s.simulation.output_dt, 0.01);
    assert_eq!(s.simulation.integrator, IntegratorSpec::Dopri5);
    let names: Vec<&str> = s.case.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["case1", "case2", "case3"]);
    for c in &s.case {
        assert_eq!(c.monitored_lines, vec![[15, 16]]);
        assert_eq!(c.disturbance.len(), 1);
        assert_eq!(c.disturbance[0].times(), (10.0, Some(10.12)));
    }
    assert_eq!(
        s.case[0].disturbance[0],
        DisturbanceSpec::BusFault {
            bus: 32,
            t_on: 10.0,
            t_off: Some(10.12),
            z: None
        }
    );
    assert_eq!(
        s.case[1].disturbance[0],
        DisturbanceSpec::LineFault {
            line: [16, 19],
            fraction: 0.5,
            t_on: 10.0,
            t_off: Some(10.12),
            z: None
        }
    );
    assert_eq!(
        s.case[2].disturbance[0],
        DisturbanceSpec::BranchOpen {
            line: [15, 16],
            t_on: 10.0,
            t_off: Some(10.12)
        }
    );
}
