//! The regions' texts: lengths and volumes in a unit, margins with their intervals.

use super::*;

/// Decimals that show a value to the digits an error of `err` supports: two significant digits
/// of the error (0.1 mm on a 3 mm error, none on a 30 mm one).
pub fn decimals_for(err: f64) -> usize {
    if !(err.is_finite() && err > 0.0) {
        return 4;
    }
    (1 - err.log10().floor() as i32).clamp(0, 6) as usize
}

/// "+3.2 mm (−5.7 .. +12.1)": a margin with its interval, to the digits the interval supports.
pub fn margin_text(m: f64, lo: f64, hi: f64, unit: &str) -> String {
    let d = decimals_for(0.5 * (hi - lo));
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    format!("{m:+.d$}{unit} ({lo:+.d$} .. {hi:+.d$})")
}

/// Text for a length with its unit ("182.3 mm").
pub fn length_text(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        return significant(v);
    }
    format!("{} {unit}", significant(v))
}

/// Text for a volume in the unit users think in: litres for mm and cm, the unit cubed otherwise.
pub fn volume_text(v: f64, unit: &str) -> String {
    match unit {
        "mm" => format!("{} L", significant(v * 1e-6)),
        "cm" => format!("{} L", significant(v * 1e-3)),
        "m" => format!("{} m³", significant(v)),
        // A design without a unit has bare numbers (not "³" alone).
        "" => significant(v),
        u => format!("{} {u}³", significant(v)),
    }
}

/// Four significant digits, without an exponent for ordinary sizes.
fn significant(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// One line describing a region: "Ø 182.3 mm × 250.0 mm (z -390.1 .. -140.1 mm), 6.525 L,
/// 1/κ mean 0.52 min 0.31".
pub fn region_text(shape: Shape, r: &Region, unit: &str) -> String {
    if r.voxels == 0 {
        return "none".into();
    }
    let w = match shape {
        Shape::Cylinder => format!("Ø {}", length_text(r.width, unit)),
        Shape::Box => format!("{0} × {0}", length_text(r.width, unit)),
    };
    format!(
        "{w} × {} (z {} .. {}), {}, 1/κ mean {:.4} min {:.4}",
        length_text(r.height, unit),
        significant(r.z_lo),
        significant(r.z_hi),
        volume_text(r.volume, unit),
        r.mean_inv_cond,
        r.min_inv_cond
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volumes_read_in_litres_for_millimetres() {
        assert_eq!(volume_text(6.5e6, "mm"), "6.500 L");
        assert_eq!(length_text(182.34, "mm"), "182.3 mm");
        assert_eq!(volume_text(30.5883, "units"), "30.59 units³");
        // Seen when tried as a new user: `unit = ""` printed "1.953e6 ³".
        assert_eq!(volume_text(30.5883, ""), "30.59");
        assert_eq!(length_text(182.3, ""), "182.3");
    }
}
