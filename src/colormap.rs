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

/// Feasible points below a 1/κ floor (`--min-inv-cond k`) are hatched, off the colour scale:
/// diagonal stripes of [`BELOW_FLOOR_STRIPE`] on [`BELOW_FLOOR_GROUND`], each
/// [`HATCH_PERIOD`] / 2 pixels wide. Neither grey is a viridis colour, the neutral grey or a
/// reason colour.
pub const BELOW_FLOOR_STRIPE: [u8; 3] = [112, 112, 112];
pub const BELOW_FLOOR_GROUND: [u8; 3] = [244, 244, 244];
/// Pixels along a row (or column) of one stripe and one gap of the hatch.
pub const HATCH_PERIOD: u32 = 8;
/// The contour at the floor: feasible pixels on either side of 1/κ = k next to one on the other
/// side (two pixels thick, so that it survives resizing).
pub const FLOOR_CONTOUR: [u8; 3] = [255, 255, 255];

/// The hatch colour of image pixel (x, y) (y from the top): stripe where ⌊(x + y) / (period/2)⌋
/// is even. The colour bar draws its part below the floor with the same pattern.
pub fn hatch(x: u32, y: u32) -> [u8; 3] {
    if ((x + y) / (HATCH_PERIOD / 2)).is_multiple_of(2) {
        BELOW_FLOOR_STRIPE
    } else {
        BELOW_FLOOR_GROUND
    }
}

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
/// 1..=FAIL_SLOTS (NEUTRAL past its last), then the floor's colours (BELOW_FLOOR_STRIPE,
/// BELOW_FLOOR_GROUND, FLOOR_CONTOUR, from index [`FLOOR_ENTRIES`]), each packed as
/// r | g << 8 | b << 16 | 255 << 24.
pub fn palette(kind: MechanismKind) -> Vec<u32> {
    let pack =
        |c: [u8; 3]| u32::from(c[0]) | u32::from(c[1]) << 8 | u32::from(c[2]) << 16 | 255 << 24;
    let mut p: Vec<u32> = (0..256)
        .map(|i| pack(viridis(f64::from(i) / 255.0)))
        .collect();
    p.push(pack(NEUTRAL));
    p.extend((1..=crate::mechanism::FAIL_SLOTS as u8).map(|code| pack(reason_color(kind, code))));
    p.extend([BELOW_FLOOR_STRIPE, BELOW_FLOOR_GROUND, FLOOR_CONTOUR].map(pack));
    p
}

/// Index of the first floor colour in [`palette`] (`NEUTRAL + FAIL_SLOTS + 1` in the shader).
pub const FLOOR_ENTRIES: usize = 256 + 1 + crate::mechanism::FAIL_SLOTS;

/// The 1/κ values the colour bar spans: lo maps to the first palette entry, hi to the last (and
/// values beyond to them). Kept in f32, as the shader has them, so that both backends quantise
/// alike. With a floor k > 0, feasible points of 1/κ < k are hatched instead (see [`hatch`]),
/// with a contour at k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorRange {
    pub lo: f32,
    pub hi: f32,
    /// The 1/κ floor (`--min-inv-cond`); 0 for none.
    pub floor: f32,
}

impl ColorRange {
    /// The fixed 0..1 scale.
    pub const FULL: ColorRange = ColorRange {
        lo: 0.0,
        hi: 1.0,
        floor: 0.0,
    };

    /// The same scale with feasible points below `k` drawn apart.
    pub fn with_floor(self, k: f64) -> ColorRange {
        ColorRange {
            floor: k as f32,
            ..self
        }
    }

    /// Whether a feasible 1/κ is below the floor (drawn hatched, off the scale).
    pub fn below_floor(&self, v: f32) -> bool {
        v < self.floor
    }

    /// A range around the values seen (min, max), padded by 2 % of its span (at least 0.005
    /// either way, so that a nearly uniform 1/κ still shows as a range), within 0..1.
    pub fn around(min: f64, max: f64) -> ColorRange {
        let pad = (0.02 * (max - min)).max(0.005);
        ColorRange {
            lo: (min - pad).max(0.0) as f32,
            hi: (max + pad).min(1.0) as f32,
            floor: 0.0,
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

/// RGB pixels of a 2-D field (dims[2] == 1), rows from +y (top) to -y, as `colorize.wgsl` writes:
/// feasible points on the colour scale, or, below the range's floor, hatched; the contour at the
/// floor (a feasible point with a 4-neighbour on the other side of k) over both.
pub fn colorize(field: &Field, kind: MechanismKind, mode: ColorMode, range: ColorRange) -> Vec<u8> {
    let pal = palette(kind);
    let [nx, ny, _] = field.dims;
    // -1 unreachable, 0 feasible at or above the floor, 1 below it.
    let side = |i: u32, j: u32| {
        let s = field.index(i, j, 0);
        if field.reason[s] != 0 {
            -1
        } else {
            i32::from(range.below_floor(field.inv_cond[s]))
        }
    };
    let mut out = vec![0u8; (nx * ny * 3) as usize];
    for j in 0..ny {
        for i in 0..nx {
            let s = field.index(i, j, 0);
            let (x, y) = (i, ny - 1 - j);
            let here = side(i, j);
            let contour = here >= 0
                && range.floor > 0.0
                && [(-1, 0), (1, 0), (0, -1), (0, 1)].iter().any(|&(di, dj)| {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    (0..i64::from(nx)).contains(&a)
                        && (0..i64::from(ny)).contains(&b)
                        && side(a as u32, b as u32) == 1 - here
                });
            let entry = if here < 0 {
                if mode == ColorMode::Reason {
                    256 + usize::from(field.reason[s])
                } else {
                    256
                }
            } else if contour {
                FLOOR_ENTRIES + 2
            } else if here == 1 {
                FLOOR_ENTRIES + usize::from(hatch(x, y) == BELOW_FLOOR_GROUND)
            } else {
                range.entry(field.inv_cond[s])
            };
            let px = pal[entry];
            let o = ((y * nx + x) * 3) as usize;
            out[o..o + 3].copy_from_slice(&px.to_le_bytes()[..3]);
        }
    }
    out
}
