//! The FBL laws are derived for the first-order Type-II exciter and constant Pm on the
//! machines they control: every other configuration is refused with an error naming the
//! machine and what it has; device configurations the plant cannot take are refused at
//! initialisation.

mod fbl_support;

use excite_control::fbl::{FblCore, FblSettings, LieSource};
use excite_sim::device::DeviceData;
use excite_sim::device::dc1a::Dc1aParams;
use excite_sim::device::pss1a::{Pss1aParams, PssInput};
use excite_sim::device::tgov1::Tgov1Params;
use excite_sim::{MachineKind, PlantModel, PowerSystem, SimError};
use fbl_support::ieee39;

/// The benchmark's DC1A of G1 (ieee39_controls.csv).
fn dc1a() -> DeviceData {
    DeviceData::Dc1a(Dc1aParams {
        t_r: 0.0,
        k_a: 10.1,
        t_a: 0.02,
        t_b: 0.0,
        t_c: 0.0,
        k_e: 1.0,
        t_e: 0.95,
        k_f: 0.23,
        t_f: 1.3,
        vr_min: -9.9,
        vr_max: 9.9,
        e1: 3.0,
        se1: 0.03,
        e2: 4.0,
        se2: 0.85,
    })
}

fn tgov1() -> DeviceData {
    DeviceData::Tgov1(Tgov1Params {
        r: 0.05 * 100.0 / 843.7,
        t1: 0.05,
        t2: 1.0,
        t3: 2.1,
        dt: 0.0,
        v_min: 0.0,
        v_max: 10.0,
    })
}

fn pss1a() -> DeviceData {
    DeviceData::Pss1a(Pss1aParams {
        input: PssInput::Speed,
        k: 20.0,
        t_w: 10.0,
        t1: 0.2,
        t2: 0.05,
        t3: 0.2,
        t4: 0.05,
        vs_min: -0.1,
        vs_max: 0.1,
    })
}

/// The 39-bus plant with machine G3 changed by `edit`.
fn plant_with(
    kind: MachineKind,
    edit: impl FnOnce(&mut excite_sim::MachineData),
) -> Result<PlantModel, SimError> {
    let base = ieee39();
    let mut table = base.machines.clone();
    edit(&mut table.machines[2]);
    let options = excite_sim::ModelOptions {
        kind,
        ..base.options
    };
    let sys = PowerSystem::new(base.network.clone(), table, Some(39), options)?;
    let phase = sys.phase(&[], &[])?;
    PlantModel::initialize(
        &sys.machines.machines,
        &sys.options,
        vec![phase],
        &sys.terminal_points(),
    )
    .map(|(m, _)| m)
}

fn refusal(model: &PlantModel) -> String {
    FblCore::new(model, &FblSettings::new(&["G3", "G4"], LieSource::Paper))
        .map(|_| ())
        .expect_err("the FBL core must refuse")
        .to_string()
}

#[test]
fn a_controlled_machine_with_a_dc1a_exciter_is_refused() {
    let m = plant_with(MachineKind::TwoAxis, |g3| {
        g3.devices.clear();
        g3.devices.push(dc1a());
    })
    .unwrap();
    let e = refusal(&m);
    assert!(
        e.contains("G3") && e.contains("DC1A exciter") && e.contains("first-order Type-II"),
        "{e}"
    );
}

#[test]
fn a_controlled_machine_with_a_governor_is_refused() {
    let m = plant_with(MachineKind::TwoAxis, |g3| g3.devices.push(tgov1())).unwrap();
    let e = refusal(&m);
    assert!(
        e.contains("G3") && e.contains("TGOV1 governor") && e.contains("constant mechanical power"),
        "{e}"
    );
}

#[test]
fn a_controlled_machine_with_a_stabilizer_is_refused() {
    let m = plant_with(MachineKind::TwoAxis, |g3| g3.devices.push(pss1a())).unwrap();
    let e = refusal(&m);
    assert!(e.contains("G3") && e.contains("PSS1A stabilizer"), "{e}");
}

#[test]
fn a_controlled_machine_without_exciter_is_refused() {
    let m = plant_with(MachineKind::TwoAxis, |g3| g3.devices.clear()).unwrap();
    let e = refusal(&m);
    assert!(e.contains("G3") && e.contains("no exciter"), "{e}");
}

#[test]
fn a_classical_machine_is_refused_by_the_law_and_cannot_take_an_exciter() {
    let m = plant_with(MachineKind::Classical, |_| ()).unwrap();
    let e = refusal(&m);
    assert!(
        e.contains("G3") && e.contains("no exciter (or no field winding)"),
        "{e}"
    );
    let e = plant_with(MachineKind::Classical, |g3| {
        g3.devices.clear();
        g3.devices.push(dc1a());
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("G3") && e.contains("DC1A") && e.contains("no field winding"),
        "{e}"
    );
}

#[test]
fn two_exciters_or_two_governors_on_one_machine_are_refused() {
    let e = plant_with(MachineKind::TwoAxis, |g3| g3.devices.push(dc1a()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("G3") && e.contains("already has an exciter (TYPE2); one exciter per machine"),
        "{e}"
    );
    let e = plant_with(MachineKind::TwoAxis, |g3| {
        g3.devices.push(tgov1());
        g3.devices.push(tgov1());
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("G3") && e.contains("already has a governor (TGOV1)"),
        "{e}"
    );
}

#[test]
fn devices_initialise_to_an_exact_equilibrium_on_the_controlled_machines_plant() {
    // The same devices on an uncontrolled machine (G5): every derivative below 1e-9 is
    // checked by PlantModel::initialize itself; the state names follow G<k>.<state>.
    let base = ieee39();
    let mut table = base.machines.clone();
    table.machines[4].devices = vec![dc1a(), tgov1()];
    table.machines[2].devices = vec![pss1a()];
    let sys = PowerSystem::new(base.network.clone(), table, Some(39), base.options).unwrap();
    let phase = sys.phase(&[], &[]).unwrap();
    let (m, x0) = PlantModel::initialize(
        &sys.machines.machines,
        &sys.options,
        vec![phase],
        &sys.terminal_points(),
    )
    .unwrap();
    let names: Vec<&str> = (0..m.n_states()).map(|k| m.layout().name(k)).collect();
    for s in [
        "G3.xw", "G3.x1", "G3.x2", "G5.vr", "G5.efd", "G5.xf", "G5.pv", "G5.xl",
    ] {
        assert!(names.contains(&s), "{s} in {names:?}");
    }
    let mut dx = vec![0.0; x0.len()];
    m.rhs_generic(&x0, &vec![0.0; m.n_machines()], &mut dx);
    let worst = dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
    assert!(worst < 1e-9, "max |dx/dt| = {worst:e}");
}

/// The laws read the exciter's constants through `Device::first_order_field`: the exact
/// Lie derivatives refuse a DC1A machine naming its exciter and the equation they need.
#[test]
fn the_exact_lie_derivatives_name_an_exciter_that_is_not_first_order() {
    let m = plant_with(MachineKind::TwoAxis, |g3| {
        g3.devices.clear();
        g3.devices.push(dc1a());
    })
    .unwrap();
    let g3 = m.machine_index("G3").unwrap();
    assert!(m.first_order_field(g3).is_none());
    let e = m
        .require_first_order_field(g3, "fbl")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("G3's exciter is a DC1A")
            && e.contains("TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt)"),
        "{e}"
    );
    let g4 = m.machine_index("G4").unwrap();
    let f = m.first_order_field(g4).expect("G4 keeps its TYPE2");
    assert!(f.k_a > 0.0 && f.t_a > 0.0 && f.efd_min < f.efd_max);
}
