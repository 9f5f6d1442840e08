//! Every numerical failure of a design names the key and the value behind it: Ω of the
//! Laguerre MPC (mpc.p, mpc.n, mpc.tp), the Riccati equation of the LQR (lqr.r against
//! lqr.q), an initial state that is not an equilibrium (the parameter that spoils it).

use std::path::{Path, PathBuf};

use excite_study::design_file::DesignFile;
use excite_study::{Study, gains};

fn designs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs")
}

/// A design extending paper.toml with `extra`, in a fresh folder.
fn variant(name: &str, extra: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("excite-numfail-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let paper = designs().join("paper.toml").canonicalize().unwrap();
    let file = dir.join("d.toml");
    std::fs::write(
        &file,
        format!(
            "extends = {:?}\nname = \"numfail\"\n{extra}",
            paper.display().to_string()
        ),
    )
    .unwrap();
    (dir, file)
}

fn gain_error(file: &Path) -> String {
    let f = DesignFile::load(file).unwrap();
    gains::compute(&f).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn omega_failure_names_the_laguerre_keys() {
    let (_, file) = variant("omega", "[mpc]\np = [1e300]\n");
    let e = gain_error(&file);
    for needle in [
        "[mpc] p = [1e300]",
        "n = [4]",
        "tp = 4",
        "p·tp = [4e300]",
        "Ω",
    ] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn riccati_failure_names_the_weight_scaling() {
    for (r, ratio) in [("1e-300", "1e-300"), ("1e300", "1e300")] {
        let (_, file) = variant(&format!("r{r}"), &format!("[lqr]\nr = [[{r}]]\n"));
        let e = gain_error(&file);
        assert!(e.contains(&format!("[lqr] r = [[{r}]]")), "{e}");
        assert!(e.contains(&format!("max |R| / max |Q| = {ratio}")), "{e}");
        assert!(e.contains("(Am, Bm) is stabilizable"), "{e}");
    }
}

#[test]
fn a_broken_equilibrium_names_the_parameter() {
    let (dir, _) = variant("ka", "");
    let table = std::fs::read_to_string(designs().join("ieee39/machines.csv")).unwrap();
    let edited = table.replace(
        "G5,34,26.0,0.0,0.6700,0.1320,0.6200,0.1660,5.40,0.44,40.0,",
        "G5,34,26.0,0.0,0.6700,0.1320,0.6200,0.1660,5.40,0.44,1e12,",
    );
    assert_ne!(edited, table);
    std::fs::write(dir.join("machines.csv"), edited).unwrap();
    let file = dir.join("d.toml");
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str(&format!(
        "[system]\nmachines = {:?}\n",
        dir.join("machines.csv").display().to_string()
    ));
    std::fs::write(&file, text).unwrap();
    // In the table, KA = 1e12 is outside any regulator's range: refused by the reader,
    // with its line and column.
    let e = Study::load(DesignFile::load(&file).unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("column `KA` = \"1e12\""), "{e}");
    // Set on the data directly (as a perturbation or a program would), it breaks the
    // equilibrium by rounding, and the residual's message names the parameter.
    let mut study =
        Study::load(DesignFile::load(&variant("ka-direct", "").1).unwrap(), None).unwrap();
    let g5 = study
        .system
        .machines
        .machines
        .iter_mut()
        .find(|m| m.name == "G5")
        .unwrap();
    let Some(p) = g5
        .devices
        .iter_mut()
        .find_map(excite_sim::device::DeviceData::type2_mut)
    else {
        panic!("G5 has a Type-II exciter");
    };
    p.k_a = 1e12;
    let sc = study.scenario(Some("case1"), &Default::default()).unwrap();
    let e = study.simulation(&sc).unwrap_err().to_string();
    assert!(e.contains("d(G5.efd)/dt"), "{e}");
    assert!(e.contains("the exciter of G5 has KA = 1e12"), "{e}");
    assert!(e.contains("KA·ε = 2.2e-4"), "{e}");
}
