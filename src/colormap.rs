//! Colouring fields for images: the palette (viridis for 1/κ, a neutral grey and one colour per
//! fail reason) and the CPU twin of `shaders/colorize.wgsl`.

use crate::cpu::Field;
use crate::mechanism::MechanismKind;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};

/// How unreachable points are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorMode {
    /// Feasible points by 1/κ, unreachable ones in one neutral grey.
    Dexterity,
    /// Feasible points by 1/κ, unreachable ones by the constraint that fails.
    Reason,
}

/// The neutral colour of unreachable points.
pub const NEUTRAL: [u8; 3] = [215, 215, 215];

/// The colour of fail code `code` (1-based) of a mechanism (its `ReasonSpec`s: distinct from
/// viridis and from each other), or NEUTRAL for a code it does not have.
pub fn reason_color(kind: MechanismKind, code: u8) -> [u8; 3] {
    kind.reasons()
        .get(usize::from(code).wrapping_sub(1))
        .map_or(NEUTRAL, |r| r.colour)
}

/// Viridis at a value in [0, 1].
pub fn viridis(v: f64) -> [u8; 3] {
    let c = ViridisRGB.get_color(v.clamp(0.0, 1.0) as f32);
    [c.0, c.1, c.2]
}

/// The palette uploaded to the GPU: 256 viridis entries, NEUTRAL, then the mechanism's reasons
/// 1..=FAIL_SLOTS (NEUTRAL past its last), each packed as r | g << 8 | b << 16 | 255 << 24.
pub fn palette(kind: MechanismKind) -> Vec<u32> {
    let pack =
        |c: [u8; 3]| u32::from(c[0]) | u32::from(c[1]) << 8 | u32::from(c[2]) << 16 | 255 << 24;
    let mut p: Vec<u32> = (0..256)
        .map(|i| pack(viridis(f64::from(i) / 255.0)))
        .collect();
    p.push(pack(NEUTRAL));
    p.extend((1..=crate::mechanism::FAIL_SLOTS as u8).map(|code| pack(reason_color(kind, code))));
    p
}

/// The 1/κ values the colour bar spans: lo maps to the first palette entry, hi to the last (and
/// values beyond to them). Kept in f32, as the shader has them, so that both backends quantise
/// alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorRange {
    pub lo: f32,
    pub hi: f32,
}

impl ColorRange {
    /// The fixed 0..1 scale.
    pub const FULL: ColorRange = ColorRange { lo: 0.0, hi: 1.0 };

    /// A range around the values seen (min, max), padded by 2 % of its span (at least 0.005
    /// either way, so that a nearly uniform 1/κ still shows as a range), within 0..1.
    pub fn around(min: f64, max: f64) -> ColorRange {
        let pad = (0.02 * (max - min)).max(0.005);
        ColorRange {
            lo: (min - pad).max(0.0) as f32,
            hi: (max + pad).min(1.0) as f32,
        }
    }

    /// 255 / (hi − lo): what the shader multiplies by.
    pub fn scale(&self) -> f32 {
        255.0 / (self.hi - self.lo)
    }

    /// The palette entry of a 1/κ: u32(clamp((v − lo)·scale + 0.5, 0, 255)), as in the shader.
    pub fn entry(&self, v: f32) -> usize {
        ((v - self.lo) * self.scale() + 0.5).clamp(0.0, 255.0) as usize
    }
}

/// RGB pixels of a 2-D field (dims[2] == 1), rows from +y (top) to -y, as `colorize.wgsl` writes.
pub fn colorize(field: &Field, kind: MechanismKind, mode: ColorMode, range: ColorRange) -> Vec<u8> {
    let pal = palette(kind);
    let [nx, ny, _] = field.dims;
    let mut out = vec![0u8; (nx * ny * 3) as usize];
    for j in 0..ny {
        for i in 0..nx {
            let s = field.index(i, j, 0);
            let entry = if field.reason[s] == 0 {
                range.entry(field.inv_cond[s])
            } else if mode == ColorMode::Reason {
                256 + usize::from(field.reason[s])
            } else {
                256
            };
            let px = pal[entry];
            let o = (((ny - 1 - j) * nx + i) * 3) as usize;
            out[o..o + 3].copy_from_slice(&px.to_le_bytes()[..3]);
        }
    }
    out
}
