//! Colours and line styles: one colour per run label (controller), the same in every
//! plot, so the controllers of a case can be told apart wherever they are overlaid. The
//! first label of a well-known family (`avr`, `lqr`, `mpc`, `cmpc`; the family is the
//! label's leading letters: `mpc` for `mpc-exact`) gets the family colour, every other label the next palette
//! colour.

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// Colour of the well-known controllers.
pub fn known_controller_color(name: &str) -> Option<Rgb> {
    match name {
        "avr" => Some([127, 127, 127]),
        "lqr" => Some([31, 119, 180]),
        "mpc" => Some([44, 160, 44]),
        "cmpc" => Some([255, 127, 14]),
        _ => None,
    }
}

/// Colours for the other labels, in order of first appearance.
const PALETTE: [Rgb; 5] = [
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
];

/// The `k`-th palette colour (cyclic).
pub fn palette(k: usize) -> Rgb {
    PALETTE[k % PALETTE.len()]
}

/// Field-voltage limit lines.
pub const LIMIT_COLOR: Rgb = [178, 34, 34];
/// Width of signal lines \[UI points\].
pub const SIGNAL_WIDTH: f32 = 1.5;
/// Width of the limit lines \[UI points\].
pub const LIMIT_WIDTH: f32 = 1.0;
/// Colour of the MPC design in the design panel.
pub const MPC_COLOR: Rgb = [44, 160, 44];
/// Colour of the LQR design in the design panel.
pub const LQR_COLOR: Rgb = [31, 119, 180];
/// Axes of the pole plot.
pub const AXES_COLOR: Rgb = [160, 160, 160];
/// Colours of the Laguerre functions l1, l2, ….
pub const LAGUERRE: [Rgb; 6] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
];
