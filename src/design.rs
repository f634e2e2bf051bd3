//! Design parameters of a general 3-PUU translational parallel manipulator (docs/model.md §1), their
//! validation, and the three ways to give them: TOML files, presets shipped in `assets/designs/`, and
//! command-line values.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use toml::Spanned;

/// Presets compiled into the binary, so that `dexmap eval paper-max-volume` works from any folder.
const PRESETS: &[(&str, &str)] = &[
    (
        "paper-max-volume",
        include_str!("../assets/designs/paper-max-volume.toml"),
    ),
    (
        "paper-max-sur",
        include_str!("../assets/designs/paper-max-sur.toml"),
    ),
    (
        "linear-delta",
        include_str!("../assets/designs/linear-delta.toml"),
    ),
];

/// Absolute lengths dexmap accepts (a, l and the stroke; b may also be 0).
pub const MIN_LENGTH: f64 = 1e-9;
pub const MAX_LENGTH: f64 = 1e9;

/// The preset used when a command is given no design at all.
pub const DEFAULT_PRESET: &str = "paper-max-volume";

/// Errors met while reading or validating a design.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// A parameter is outside its allowed range (or not a finite number).
    #[error("{field} = {shown}{location} is out of range: {field} must be {range}", shown = show_number(*value))]
    OutOfRange {
        field: &'static str,
        value: f64,
        range: &'static str,
        location: String,
    },
    /// A parameter needed to build the design was not given.
    #[error("missing {field}{location}: {hint}")]
    Missing {
        field: &'static str,
        location: String,
        hint: String,
    },
    /// A usable-region key of the file is wrong (the message names it, with line and column).
    #[error(transparent)]
    Region(#[from] crate::regions::RegionError),
    /// The TOML text could not be parsed (the message names line and column).
    #[error("{path}: {message}")]
    Toml { path: String, message: String },
    /// A design file could not be read.
    #[error("cannot read design file {path}: {cause}")]
    Io {
        path: String,
        /// The system error, in the message (not a separate source, which would print it twice).
        cause: std::io::Error,
    },
    /// The name is neither a preset nor an existing file.
    #[error("unknown design '{0}': not a preset ({presets}) and not a file", presets = preset_names().join(", "))]
    Unknown(String),
}

/// A validated design. Lengths are absolute (in the user's unit); angles are in degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// A label for tables and file names.
    pub name: String,
    /// The length unit of a, b, l and the stroke, for axis labels ("mm"; "units" when not given).
    #[serde(default = "default_unit")]
    pub unit: String,
    /// Radius of the circle through the rail points A_i on the base plane.
    pub a: f64,
    /// Radius of the circle through the platform points B_i.
    pub b: f64,
    /// Link length C_i B_i.
    pub l: f64,
    /// Actuator layout angle α from the base plane to the rails, degrees.
    pub alpha_deg: f64,
    /// Twist angle θ between PB_i and OA_i, degrees.
    pub theta_deg: f64,
    /// Actuator stroke Δd; slider travel is d_i ∈ [-Δd/2, Δd/2].
    pub stroke: f64,
    /// Cone-angle limit η of every U joint on each of its axes, degrees.
    pub cone_deg: f64,
}

/// Design values before validation: what a file or the command line gave.
#[derive(Debug, Clone, Default)]
pub struct DesignInput {
    pub name: Option<String>,
    pub unit: Option<String>,
    pub a: Option<Located>,
    pub b: Option<Located>,
    pub l: Option<Located>,
    pub alpha: Option<Located>,
    pub theta: Option<Located>,
    pub stroke: Option<Located>,
    pub cone: Option<Located>,
    /// The file the values came from, for messages ("missing l in d.toml").
    pub origin: Option<String>,
    /// Usable-region settings a file may carry (`require = "cylinder=D,H"`, `min_inv_cond`).
    pub regions: FileRegions,
}

/// The usable-region keys of a design or grid file, validated when read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileRegions {
    pub require: Option<crate::regions::Requirement>,
    pub min_inv_cond: Option<f64>,
}

/// A number together with where it came from ("line 3, column 5 of x.toml"), for error messages,
/// and, for a length, whether it is a multiple of the stroke. Each value carries its own scale, so
/// that `--ratios` applies to the flags that come with it and a file's `ratios` to that file.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    pub value: f64,
    pub location: String,
    pub ratio: bool,
}

impl Located {
    /// An absolute value (or an angle) given without a location.
    pub fn plain(value: f64) -> Self {
        Self {
            value,
            location: String::new(),
            ratio: false,
        }
    }
    /// A length given as a multiple of the stroke when `ratio`.
    pub fn length(value: f64, ratio: bool) -> Self {
        Self {
            ratio,
            ..Self::plain(value)
        }
    }
}

/// The TOML layout of a design file; every key is optional so that a file can be completed or
/// overridden from the command line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignFile {
    name: Option<String>,
    unit: Option<String>,
    #[serde(default)]
    ratios: bool,
    a: Option<Spanned<f64>>,
    b: Option<Spanned<f64>>,
    l: Option<Spanned<f64>>,
    alpha: Option<Spanned<f64>>,
    theta: Option<Spanned<f64>>,
    stroke: Option<Spanned<f64>>,
    cone: Option<Spanned<f64>>,
    require: Option<Spanned<String>>,
    min_inv_cond: Option<Spanned<f64>>,
}

/// Reads the `require` and `min_inv_cond` keys of a file; errors name the line and column.
pub fn file_regions(
    text: &str,
    origin: &str,
    require: Option<Spanned<String>>,
    min_inv_cond: Option<Spanned<f64>>,
) -> Result<FileRegions, crate::regions::RegionError> {
    let at = |span: std::ops::Range<usize>| {
        let (line, column) = line_column(text, span.start);
        format!(" (line {line}, column {column} of {origin})")
    };
    Ok(FileRegions {
        require: require
            .map(|r| crate::regions::Requirement::parse(r.get_ref(), &at(r.span())))
            .transpose()?,
        min_inv_cond: min_inv_cond
            .map(|k| crate::regions::check_min_inv_cond(*k.get_ref(), &at(k.span())))
            .transpose()?,
    })
}

/// A number for a message: plain where that is short, with an exponent where plain would print
/// hundreds of digits (1e300).
pub fn show_number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-6..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Line and column (1-based) of a byte offset in `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, column)
}

impl DesignInput {
    /// Parses the TOML text of a design file; `origin` names the file in messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, DesignError> {
        let file: DesignFile = toml::from_str(text).map_err(|e| DesignError::Toml {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let locate = |v: Option<Spanned<f64>>, ratio: bool| {
            v.map(|s| {
                let (line, column) = line_column(text, s.span().start);
                Located {
                    value: *s.get_ref(),
                    location: format!(" (line {line}, column {column} of {origin})"),
                    ratio,
                }
            })
        };
        Ok(Self {
            name: file.name,
            unit: file.unit,
            a: locate(file.a, file.ratios),
            b: locate(file.b, file.ratios),
            l: locate(file.l, file.ratios),
            alpha: locate(file.alpha, false),
            theta: locate(file.theta, false),
            stroke: locate(file.stroke, false),
            cone: locate(file.cone, false),
            regions: file_regions(text, origin, file.require, file.min_inv_cond)?,
            origin: Some(origin.to_string()),
        })
    }

    /// Reads a preset by name or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Self, DesignError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, &format!("preset {name_or_path}"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(DesignError::Unknown(name_or_path.to_string()));
        }
        let text = std::fs::read_to_string(path).map_err(|cause| DesignError::Io {
            path: name_or_path.to_string(),
            cause,
        })?;
        let mut input = Self::from_toml(&text, name_or_path)?;
        if input.name.is_none() {
            input.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        Ok(input)
    }

    /// Values given in `other` replace those of `self` (command-line flags over a file).
    pub fn overridden_by(mut self, other: DesignInput) -> Self {
        macro_rules! take {
            ($($f:ident),*) => { $( if other.$f.is_some() { self.$f = other.$f; } )* };
        }
        take!(name, unit, a, b, l, alpha, theta, stroke, cone);
        self.regions.require = other.regions.require.or(self.regions.require);
        self.regions.min_inv_cond = other.regions.min_inv_cond.or(self.regions.min_inv_cond);
        self
    }

    /// Validates every field and converts ratios to absolute lengths.
    pub fn validate(&self) -> Result<Design, DesignError> {
        let hint = |field: &str| match &self.origin {
            Some(origin) => {
                format!("{origin} has no `{field}`: add `{field} = ...` to it, or pass --{field}")
            }
            None => "give a preset or design file, or all of --a --b --l --alpha --stroke".into(),
        };
        let need = |v: &Option<Located>, field: &'static str| -> Result<Located, DesignError> {
            v.clone().ok_or_else(|| DesignError::Missing {
                field,
                location: String::new(),
                hint: hint(field),
            })
        };
        let stroke = need(&self.stroke, "stroke")?;
        check(
            &stroke,
            "stroke",
            "a finite number, 1e-9 <= stroke <= 1e9",
            |v| (MIN_LENGTH..=MAX_LENGTH).contains(&v),
        )?;
        // A length given as a ratio is named "a/stroke" in messages and multiplied by the stroke.
        let length = |v: &Option<Located>,
                      names: (&'static str, &'static str),
                      range: &'static str,
                      ok: fn(f64) -> bool|
         -> Result<f64, DesignError> {
            let name = |l: &Located| if l.ratio { names.1 } else { names.0 };
            let l = v.clone().ok_or_else(|| DesignError::Missing {
                field: names.0,
                location: String::new(),
                hint: hint(names.0),
            })?;
            check(&l, name(&l), range, ok)?;
            Ok(if l.ratio {
                l.value * stroke.value
            } else {
                l.value
            })
        };
        let a = length(&self.a, ("a", "a/stroke"), "a finite number > 0", |v| {
            v > 0.0
        })?;
        let b = length(&self.b, ("b", "b/stroke"), "a finite number >= 0", |v| {
            v >= 0.0
        })?;
        let l = length(&self.l, ("l", "l/stroke"), "a finite number > 0", |v| {
            v > 0.0
        })?;
        let alpha = need(&self.alpha, "alpha")?;
        check(
            &alpha,
            "alpha",
            "a finite angle in degrees, -180 <= alpha <= 180",
            |v| (-180.0..=180.0).contains(&v),
        )?;
        let theta = self.theta.clone().unwrap_or(Located::plain(0.0));
        check(
            &theta,
            "theta",
            "a finite angle in degrees, -180 <= theta <= 180",
            |v| (-180.0..=180.0).contains(&v),
        )?;
        let cone = self.cone.clone().unwrap_or(Located::plain(20.0));
        check(
            &cone,
            "cone",
            "a finite angle in degrees, 0 < cone < 90",
            |v| v > 0.0 && v < 90.0,
        )?;
        let design = Design {
            name: self.name.clone().unwrap_or_else(|| "custom".to_string()),
            unit: self.unit.clone().unwrap_or_else(default_unit),
            a,
            b,
            l,
            alpha_deg: alpha.value,
            theta_deg: theta.value,
            stroke: stroke.value,
            cone_deg: cone.value,
        };
        // Absolute lengths (after a ratio is multiplied out) within a range where voxel volumes
        // neither overflow nor underflow: V/Δd³ is then the same at every scale.
        for (field, v, min) in [
            ("a", design.a, MIN_LENGTH),
            ("b", design.b, 0.0),
            ("l", design.l, MIN_LENGTH),
        ] {
            if !(v.is_finite() && v >= min && v <= MAX_LENGTH) {
                return Err(DesignError::OutOfRange {
                    field,
                    value: v,
                    range: if min > 0.0 {
                        "an absolute length with 1e-9 <= a, l <= 1e9"
                    } else {
                        "an absolute length with 0 <= b <= 1e9"
                    },
                    location: String::new(),
                });
            }
        }
        Ok(design)
    }
}

fn check(
    v: &Located,
    field: &'static str,
    range: &'static str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), DesignError> {
    if v.value.is_finite() && ok(v.value) {
        Ok(())
    } else {
        Err(DesignError::OutOfRange {
            field,
            value: v.value,
            range,
            location: v.location.clone(),
        })
    }
}

fn default_unit() -> String {
    "units".to_string()
}

/// Names of the presets shipped with dexmap.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// A preset by name, validated.
pub fn preset(name: &str) -> Result<Design, DesignError> {
    DesignInput::load(name)?.validate()
}

impl Design {
    /// Builds a design from lengths given as multiples of the stroke (docs/model.md §1).
    #[allow(clippy::too_many_arguments)]
    pub fn from_ratios(
        name: &str,
        a_ratio: f64,
        b_ratio: f64,
        l_ratio: f64,
        alpha_deg: f64,
        theta_deg: f64,
        stroke: f64,
        cone_deg: f64,
    ) -> Result<Design, DesignError> {
        DesignInput {
            name: Some(name.to_string()),
            unit: None,
            a: Some(Located::length(a_ratio, true)),
            b: Some(Located::length(b_ratio, true)),
            l: Some(Located::length(l_ratio, true)),
            alpha: Some(Located::plain(alpha_deg)),
            theta: Some(Located::plain(theta_deg)),
            stroke: Some(Located::plain(stroke)),
            cone: Some(Located::plain(cone_deg)),
            regions: FileRegions::default(),
            origin: None,
        }
        .validate()
    }

    pub fn a_ratio(&self) -> f64 {
        self.a / self.stroke
    }
    pub fn b_ratio(&self) -> f64 {
        self.b / self.stroke
    }
    pub fn l_ratio(&self) -> f64 {
        self.l / self.stroke
    }
}

impl fmt::Display for Design {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: a={} b={} l={} alpha={}° theta={}° stroke={} cone={}° (a/Δd={:.4} b/Δd={:.4} l/Δd={:.4})",
            self.name,
            self.a,
            self.b,
            self.l,
            self.alpha_deg,
            self.theta_deg,
            self.stroke,
            self.cone_deg,
            self.a_ratio(),
            self.b_ratio(),
            self.l_ratio()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate() {
        for name in preset_names() {
            preset(name).unwrap();
        }
        let d = preset("paper-max-volume").unwrap();
        assert_eq!(
            (d.a, d.b, d.l, d.alpha_deg, d.stroke),
            (6.0, 4.0, 8.0, 75.0, 2.0)
        );
    }

    #[test]
    fn toml_value_error_names_field_line_and_range() {
        let text = "stroke = 2\na = 1\nb = 0.5\nl = -3\nalpha = 45\n";
        let err = DesignInput::from_toml(text, "x.toml")
            .unwrap()
            .validate()
            .unwrap_err()
            .to_string();
        assert!(err.contains("l = -3"), "{err}");
        assert!(err.contains("line 4, column 5"), "{err}");
        assert!(err.contains("> 0"), "{err}");
    }

    #[test]
    fn toml_syntax_error_names_line_and_column() {
        let err = DesignInput::from_toml("a = 1\nb = = 2\n", "y.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2"), "{err}");
        assert!(err.contains("column"), "{err}");
    }

    #[test]
    fn unknown_key_is_refused() {
        let err = DesignInput::from_toml("aa = 1\n", "z.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("aa"), "{err}");
    }

    #[test]
    fn cone_must_be_between_0_and_90() {
        let d = Design::from_ratios("x", 1.0, 0.5, 2.0, 45.0, 0.0, 2.0, 90.0);
        assert!(d.unwrap_err().to_string().contains("cone"));
    }
}
