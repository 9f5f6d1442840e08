//! Design-file sections: parsing, conversion and the error for each bad input.
use excite_design::spec::{LqrSpec, MpcSpec, PlantSpec, SpecError, WeightSpec};
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Sections {
    plant: PlantSpec,
    mpc: MpcSpec,
    lqr: LqrSpec,
}

const PAPER: &str = r#"
[plant]
am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
bm = [[0.0], [0.0], [1.0]]
cm = [[1.0, 0.0, 0.0]]
[mpc]
p = [1.5]
n = [4]
tp = 4.0
q = "output"
r = [1.0]
[lqr]
q = "output"
r = [[1.0]]
"#;

fn parse(text: &str) -> Result<Sections, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

/// Validate all three sections like the design-file loader does.
fn validate(s: &Sections) -> Result<(), SpecError> {
    s.plant.validate()?;
    s.mpc.validate(&s.plant)?;
    s.lqr.validate(&s.plant)
}

/// PAPER with `old` replaced by `new` (which must occur exactly once).
fn edit(old: &str, new: &str) -> String {
    assert_eq!(PAPER.matches(old).count(), 1, "{old}");
    PAPER.replace(old, new)
}

fn spec_error(text: &str) -> SpecError {
    let s = parse(text).expect("parses");
    validate(&s).expect_err("must be rejected")
}

#[test]
fn paper_sections_convert() {
    let s = parse(PAPER).unwrap();
    validate(&s).unwrap();
    let model = s.plant.model().unwrap();
    assert_eq!(model, excite_design::LinearModel::triple_integrator());
    let d = s.mpc.design(&model).unwrap();
    assert_eq!(
        (d.p.clone(), d.n.clone(), d.tp, d.r.clone()),
        (vec![1.5], vec![4], 4.0, vec![1.0])
    );
    // Q = CᵀC on [ẋ1, ẋ2, ẋ3, y]: only the y entry.
    assert_eq!(d.q.sum(), 1.0);
    assert_eq!(d.q[(3, 3)], 1.0);
    let (q, r) = s.lqr.weights(&model).unwrap();
    assert_eq!(q[(0, 0)], 1.0);
    assert_eq!(q.sum(), 1.0);
    assert_eq!(r[(0, 0)], 1.0);
    assert_eq!(s.lqr.q, WeightSpec::Output);
}

#[test]
fn integer_literals_are_accepted_for_reals() {
    let s = parse(&edit("tp = 4.0", "tp = 4")).unwrap();
    assert_eq!(s.mpc.tp, 4.0);
}

#[test]
fn full_matrix_weights_and_q_scale() {
    let text = edit(
        "[lqr]\nq = \"output\"",
        "[lqr]\nq = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.5], [0.0, 0.5, 1.0]]",
    );
    let s = parse(&text).unwrap();
    validate(&s).unwrap();
    let model = s.plant.model().unwrap();
    assert_eq!(s.lqr.weights(&model).unwrap().0[(1, 2)], 0.5);
    let s = parse(&edit(
        "tp = 4.0\nq = \"output\"",
        "tp = 4.0\nq = \"output\"\nq_scale = 3.0",
    ))
    .unwrap();
    assert_eq!(s.mpc.design(&model).unwrap().q[(3, 3)], 3.0);
}

#[test]
fn semantic_errors_name_key_and_value() {
    let cases: Vec<(String, &str, &str, &str)> = vec![
        (
            edit("p = [1.5]", "p = [-1.5]"),
            "mpc.p[0]",
            "-1.5",
            "positive",
        ),
        (edit("p = [1.5]", "p = [0.0]"), "mpc.p[0]", "0", "positive"),
        (
            edit("n = [4]", "n = [0]"),
            "mpc.n[0]",
            "0",
            "Laguerre terms",
        ),
        (edit("tp = 4.0", "tp = 0.0"), "mpc.tp", "0", "horizon"),
        (edit("tp = 4.0", "tp = -2.5"), "mpc.tp", "-2.5", "horizon"),
        (edit("tp = 4.0", "tp = nan"), "mpc.tp", "NaN", "finite"),
        (
            edit("r = [1.0]", "r = [0.0]"),
            "mpc.r[0]",
            "0",
            "positive definite",
        ),
        (
            edit("r = [1.0]", "r = [1.0, 2.0]"),
            "mpc.r",
            "[1, 2]",
            "one entry per input",
        ),
        (
            edit("p = [1.5]", "p = [1.5, 2.0]"),
            "mpc.p",
            "[1.5, 2]",
            "1 input",
        ),
        (
            edit("q = \"output\"\nr = [1.0]", "q = [[1.0]]\nr = [1.0]"),
            "mpc.q",
            "[[1]]",
            "4×4",
        ),
        (
            edit(
                "q = \"output\"\nr = [1.0]",
                "q = \"output\"\nq_scale = -1.0\nr = [1.0]",
            ),
            "mpc.q_scale",
            "-1",
            "positive",
        ),
        (
            edit("r = [[1.0]]", "r = [[-1.0]]"),
            "lqr.r",
            "[[-1]]",
            "not positive definite",
        ),
        (
            edit("r = [[1.0]]", "r = [[1.0, 0.0], [0.0, 1.0]]"),
            "lqr.r",
            "[[1, 0], [0, 1]]",
            "1×1",
        ),
        (
            edit(
                "[lqr]\nq = \"output\"",
                "[lqr]\nq = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]",
            ),
            "lqr.q",
            "[[1, 0, 0], [0, -1, 0], [0, 0, 1]]",
            "not positive semidefinite",
        ),
        (
            edit(
                "[lqr]\nq = \"output\"",
                "[lqr]\nq = [[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            ),
            "lqr.q",
            "[[1, 0.2, 0], [0, 1, 0], [0, 0, 1]]",
            "not symmetric",
        ),
        (
            edit("[lqr]\nq = \"output\"", "[lqr]\nq = [[1.0]]\nq_scale = 2.0"),
            "lqr.q_scale",
            "2",
            "only to q = \"output\"",
        ),
        (
            edit("bm = [[0.0], [0.0], [1.0]]", "bm = [[0.0], [1.0]]"),
            "plant.bm",
            "[[0], [1]]",
            "expected 3",
        ),
        (
            edit("cm = [[1.0, 0.0, 0.0]]", "cm = [[1.0, 0.0]]"),
            "plant.cm",
            "[[1, 0]]",
            "expected 3",
        ),
        (
            edit(
                "am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],",
                "am = [[0.0, 1.0, 0.0], [0.0, 0.0],",
            ),
            "plant.am[1]",
            "[0, 0]",
            "row 1 has 2 entries",
        ),
        (
            edit("cm = [[1.0, 0.0, 0.0]]", "cm = [[1.0, inf, 0.0]]"),
            "plant.cm[0][1]",
            "inf",
            "finite",
        ),
        (
            edit("cm = [[1.0, 0.0, 0.0]]", "cm = []"),
            "plant.cm",
            "[]",
            "empty",
        ),
        (
            edit("bm = [[0.0], [0.0], [1.0]]", "bm = [[1.0], [0.0], [0.0]]"),
            "plant.bm",
            "[[1], [0], [0]]",
            "not stabilizable",
        ),
    ];
    for (text, key, value, reason) in cases {
        let e = spec_error(&text);
        assert_eq!(e.key, key, "{e}");
        assert_eq!(e.value, value, "{e}");
        assert!(e.reason.contains(reason), "{e}: expected “{reason}”");
    }
}

#[test]
fn syntax_errors_name_key_and_value() {
    // Unknown keys, missing keys and non-numeric values are refused by the parser.
    for (text, needles) in [
        (
            edit("tp = 4.0", "tp = 4.0\nhorizon = 3"),
            vec!["horizon", "unknown field"],
        ),
        (edit("tp = 4.0\n", ""), vec!["missing field", "tp"]),
        (
            edit("tp = 4.0", "tp = \"long\""),
            vec!["tp", "\"long\"", "invalid type"],
        ),
        (edit("p = [1.5]", "p = [\"fast\"]"), vec!["p", "\"fast\""]),
        (edit("n = [4]", "n = [-1]"), vec!["n", "-1"]),
        (edit("n = [4]", "n = [2.5]"), vec!["n", "2.5"]),
        (
            edit("q = \"output\"\nr = [1.0]", "q = \"outputs\"\nr = [1.0]"),
            vec!["\"outputs\"", "\"output\" or a matrix"],
        ),
        (
            edit("[lqr]\nq = \"output\"", "[lqr]\nq = 1.0"),
            vec!["q", "1.0", "\"output\" or a matrix"],
        ),
    ] {
        let msg = parse(&text).err().expect("must not parse");
        for n in needles {
            assert!(msg.contains(n), "“{n}” not in:\n{msg}");
        }
    }
}
