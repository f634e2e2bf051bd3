//! Designs of any mechanism (`crate::mechanism`): the values of its parameter table, their
//! validation, and the three ways to give them: TOML files, presets shipped in `assets/designs/`,
//! and command-line values.

use crate::mechanism::params::{MechanismKind, ParamKind, ParamSpec};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use toml::Spanned;

/// Presets compiled into the binary (each mechanism's `MechanismSpec::presets`), so that
/// `dexmap eval paper-max-volume` works from any folder: (name, TOML text).
fn presets() -> impl Iterator<Item = &'static (&'static str, &'static str)> {
    MechanismKind::ALL.iter().flat_map(|k| k.spec().presets)
}

// The bounds of every length, beside the parameter tables that check them.
pub use crate::mechanism::params::{fixed, is_length, show_number, MAX_LENGTH, MIN_LENGTH};

/// The preset used when a command is given no design at all.
pub const DEFAULT_PRESET: &str = MechanismKind::Puu3.spec().presets[0].0;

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
    /// A parameter that the design's mechanism does not have.
    #[error("`{field}`{location} is not a parameter of the {mechanism} (its parameters: {known}); set `mechanism` to use another")]
    Foreign {
        field: String,
        mechanism: MechanismKind,
        location: String,
        known: String,
    },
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
    /// The unit is no text dexmap can print after every length and in file headers: empty, too
    /// long, or with a control character (a newline broke the text table's layout).
    #[error("unit = {value:?} is not usable: unit must be {rule}")]
    Unit { value: String, rule: String },
    /// A row of a design table (`eval --designs`, a Python design or column) is wrong; `at`
    /// names the row ("d.csv line 3", "designs row 2").
    #[error("{at}: {message}")]
    Row { at: String, message: String },
}

/// A validated design: its mechanism and the values of that mechanism's parameter table
/// (`crate::mechanism::ParamSpec`), lengths absolute (in the user's unit), angles in degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// A label for tables and file names.
    pub name: String,
    /// The length unit of the lengths, for axis labels ("mm"; "units" when not given).
    pub unit: String,
    pub mechanism: MechanismKind,
    /// One value per row of the mechanism's parameter table, in its order.
    pub values: Vec<f64>,
}

impl Serialize for Design {
    /// name, unit, mechanism, then each parameter under its column name.
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let params = self.mechanism.params();
        let mut map = serializer.serialize_map(Some(3 + params.len()))?;
        map.serialize_entry("name", &self.name)?;
        map.serialize_entry("unit", &self.unit)?;
        map.serialize_entry("mechanism", &self.mechanism)?;
        for (p, v) in params.iter().zip(&self.values) {
            map.serialize_entry(p.column, v)?;
        }
        map.end()
    }
}

/// Design values before validation: what a file or the command line gave.
#[derive(Debug, Clone, Default)]
pub struct DesignInput {
    pub name: Option<String>,
    pub unit: Option<String>,
    /// The mechanism and where it was named (the 3-PUU when not given).
    pub mechanism: Option<(MechanismKind, String)>,
    /// Parameter values by key (`a`, `alpha`, `base`, ...).
    pub values: BTreeMap<String, Located>,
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

/// The keys of a design file besides the parameters.
const FILE_KEYS: [&str; 6] = [
    "name",
    "unit",
    "mechanism",
    "ratios",
    "require",
    "min_inv_cond",
];

/// Reads the `require` and `min_inv_cond` keys of a file; errors name `origin`, with the line
/// and column when `positions` (not in a text generated from a Python dict).
pub fn file_regions(
    text: &str,
    origin: &str,
    positions: bool,
    require: Option<Spanned<String>>,
    min_inv_cond: Option<Spanned<f64>>,
) -> Result<FileRegions, crate::regions::RegionError> {
    let at = |span: std::ops::Range<usize>| {
        if positions {
            let (line, column) = line_column(text, span.start);
            format!(" (line {line}, column {column} of {origin})")
        } else {
            format!(" (in {origin})")
        }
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
        let toml_error = |message: String| DesignError::Toml {
            path: origin.to_string(),
            message,
        };
        // One parse: each key's value with where it stands in the text.
        let table: BTreeMap<String, Spanned<toml::Value>> =
            toml::from_str(text).map_err(|e| toml_error(e.to_string().trim_end().to_string()))?;
        let at = |key: &str| {
            let start = table.get(key).map_or(0, |v| v.span().start);
            let (line, column) = line_column(text, start);
            format!(" (line {line}, column {column} of {origin})")
        };
        let string = |key: &str| -> Result<Option<String>, DesignError> {
            match table.get(key).map(Spanned::get_ref) {
                None => Ok(None),
                Some(toml::Value::String(s)) => Ok(Some(s.clone())),
                Some(_) => Err(toml_error(format!("`{key}`{} must be a string", at(key)))),
            }
        };
        let mechanism = match string("mechanism")? {
            None => None,
            Some(name) => Some((
                MechanismKind::parse(&name).ok_or_else(|| {
                    toml_error(format!(
                        "mechanism = \"{name}\"{} is unknown: it must be one of {}",
                        at("mechanism"),
                        MechanismKind::names()
                    ))
                })?,
                at("mechanism"),
            )),
        };
        let kind = mechanism.as_ref().map_or(MechanismKind::default(), |m| m.0);
        let ratios = match table.get("ratios").map(Spanned::get_ref) {
            None => false,
            Some(toml::Value::Boolean(b)) => *b,
            Some(_) => {
                return Err(toml_error(format!(
                    "`ratios`{} must be true or false",
                    at("ratios")
                )))
            }
        };
        let mut values = BTreeMap::new();
        for (key, value) in &table {
            if FILE_KEYS.contains(&key.as_str()) {
                continue;
            }
            let Some(spec) = kind.params().iter().find(|p| p.key == key) else {
                let known: Vec<&str> = kind
                    .params()
                    .iter()
                    .map(|p| p.key)
                    .chain(FILE_KEYS)
                    .collect();
                return Err(toml_error(format!(
                    "unknown key `{key}`{} for the {kind} (known: {})",
                    at(key),
                    known.join(", ")
                )));
            };
            let number = match value.get_ref() {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                _ => {
                    return Err(toml_error(format!("`{key}`{} must be a number", at(key))));
                }
            };
            values.insert(
                key.clone(),
                Located {
                    value: number,
                    location: at(key),
                    ratio: ratios && spec.ratio,
                },
            );
        }
        let require = table
            .get("require")
            .map(|v| -> Result<Spanned<String>, DesignError> {
                match v.get_ref() {
                    toml::Value::String(s) => Ok(Spanned::new(v.span(), s.clone())),
                    _ => Err(toml_error(format!(
                        "`require`{} must be a string",
                        at("require")
                    ))),
                }
            })
            .transpose()?;
        let min_inv_cond = table
            .get("min_inv_cond")
            .map(|v| -> Result<Spanned<f64>, DesignError> {
                match v.get_ref() {
                    toml::Value::Float(f) => Ok(Spanned::new(v.span(), *f)),
                    toml::Value::Integer(i) => Ok(Spanned::new(v.span(), *i as f64)),
                    _ => Err(toml_error(format!(
                        "`min_inv_cond`{} must be a number",
                        at("min_inv_cond")
                    ))),
                }
            })
            .transpose()?;
        Ok(Self {
            name: string("name")?,
            unit: string("unit")?,
            mechanism,
            values,
            regions: file_regions(text, origin, true, require, min_inv_cond)?,
            origin: Some(origin.to_string()),
        })
    }

    /// Reads a preset by name or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Self, DesignError> {
        if let Some((_, text)) = presets().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, &format!("preset {name_or_path}"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(DesignError::Unknown(name_or_path.to_string()));
        }
        let text = crate::read_capped(path, crate::TOML_CAP).map_err(|cause| DesignError::Io {
            path: name_or_path.to_string(),
            cause,
        })?;
        let mut input = Self::from_toml(&text, name_or_path)?;
        if input.name.is_none() {
            input.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        Ok(input)
    }

    /// Values given in `other` replace those of `self` (command-line flags over a file). A
    /// different mechanism in `other` starts from its values alone.
    pub fn overridden_by(mut self, other: DesignInput) -> Self {
        if let Some((kind, _)) = &other.mechanism {
            if self.kind() != *kind {
                self.values.clear();
            }
            self.mechanism = other.mechanism;
        }
        if other.name.is_some() {
            self.name = other.name;
        }
        if other.unit.is_some() {
            self.unit = other.unit;
        }
        self.values.extend(other.values);
        self.regions.require = other.regions.require.or(self.regions.require);
        self.regions.min_inv_cond = other.regions.min_inv_cond.or(self.regions.min_inv_cond);
        self
    }

    /// The mechanism named, or the 3-PUU.
    pub fn kind(&self) -> MechanismKind {
        self.mechanism
            .as_ref()
            .map_or(MechanismKind::default(), |m| m.0)
    }

    /// The first value that is not a finite number, as [`validate`](Self::validate) reports it
    /// (the key, its parameter's range, where it was given), whatever the mechanism: a bad value
    /// is the error to report before any value the input leaves missing.
    pub fn check_finite(&self) -> Result<(), DesignError> {
        for (key, v) in &self.values {
            let spec = MechanismKind::ALL
                .iter()
                .flat_map(|k| k.params())
                .find(|p| p.key == key);
            if let (false, Some(spec)) = (v.value.is_finite(), spec) {
                return Err(DesignError::OutOfRange {
                    field: spec.key,
                    value: v.value,
                    range: spec.range,
                    location: v.location.clone(),
                });
            }
        }
        Ok(())
    }

    /// Validates every field and converts ratios to absolute lengths.
    pub fn validate(&self) -> Result<Design, DesignError> {
        let kind = self.kind();
        let params = kind.params();
        let required: Vec<String> = params
            .iter()
            .filter(|p| p.default.is_none())
            .map(|p| format!("--{}", p.key.replace('_', "-")))
            .collect();
        let hint = |field: &str| match &self.origin {
            Some(origin) => {
                format!(
                    "{origin} has no `{field}`: add `{field} = ...` to it, or pass --{}",
                    field.replace('_', "-")
                )
            }
            None => format!(
                "give a preset or design file, or all of {}",
                required.join(" ")
            ),
        };
        for (key, v) in &self.values {
            if kind.param_index(key).is_none() {
                return Err(DesignError::Foreign {
                    field: key.clone(),
                    mechanism: kind,
                    location: v.location.clone(),
                    known: params.iter().map(|p| p.key).collect::<Vec<_>>().join(", "),
                });
            }
        }
        let get = |spec: &ParamSpec| -> Result<Located, DesignError> {
            match (self.values.get(spec.key), spec.default) {
                (Some(v), _) => Ok(v.clone()),
                (None, Some(d)) => Ok(Located::plain(d)),
                (None, None) => Err(DesignError::Missing {
                    field: spec.key,
                    location: String::new(),
                    hint: hint(spec.key),
                }),
            }
        };
        let reference_key = kind.reference_length();
        let reference_spec = &params[kind.param_index(reference_key).expect("in the table")];
        let reference = get(reference_spec)?;
        check(
            &reference,
            reference_spec.key,
            reference_spec.range,
            reference_spec.ok,
        )?;
        let mut values = Vec::with_capacity(params.len());
        for spec in params {
            let v = get(spec)?;
            // A length given as a ratio is named "a/stroke" in messages and multiplied by the
            // reference length.
            let ratio = v.ratio && spec.ratio;
            let name: &'static str = if ratio { spec.ratio_name } else { spec.key };
            check(&v, name, spec.range, spec.ok)?;
            let value = if ratio {
                v.value * reference.value
            } else {
                v.value
            };
            // Absolute lengths (after a ratio is multiplied out) within a range where voxel
            // volumes neither overflow nor underflow: V/Δd³ is then the same at every scale.
            if spec.kind == ParamKind::Length {
                let min = if (spec.ok)(0.0) { 0.0 } else { MIN_LENGTH };
                if !(value.is_finite() && value >= min && value <= MAX_LENGTH) {
                    return Err(DesignError::OutOfRange {
                        field: spec.key,
                        value,
                        range: absolute_range(spec.key, min > 0.0),
                        location: v.location.clone(),
                    });
                }
            }
            values.push(value);
        }
        if let Err(blamed) = kind.check_values(&values) {
            // Blame the field a flag set, else one a file set, else the first.
            let set_at = |key: &str| self.values.get(key).map(|v| v.location.as_str());
            let (field, value, range) = *blamed
                .iter()
                .find(|(k, ..)| set_at(k).is_some_and(|l| l.starts_with(" (--")))
                .or_else(|| {
                    blamed
                        .iter()
                        .find(|(k, ..)| set_at(k).is_some_and(|l| !l.is_empty()))
                })
                .unwrap_or(&blamed[0]);
            return Err(DesignError::OutOfRange {
                field,
                value,
                range,
                location: self
                    .values
                    .get(field)
                    .map_or(String::new(), |v| v.location.clone()),
            });
        }
        // A name may be anything (escaped where printed, made safe where a file is named after
        // it); a unit is printed after every length, in labels and file headers as it is.
        if let Some(unit) = &self.unit {
            check_unit(unit)?;
        }
        Ok(Design {
            name: self.name.clone().unwrap_or_else(|| "custom".to_string()),
            unit: self.unit.clone().unwrap_or_else(default_unit),
            mechanism: kind,
            values,
        })
    }
}

/// The keys a row of a design table may have (`eval --designs`, a design of the Python
/// package): the design's own, then every mechanism's parameters, each once.
pub fn row_keys() -> Vec<&'static str> {
    let mut keys = vec!["name", "unit", "mechanism", "ratios"];
    for p in MechanismKind::ALL.iter().flat_map(|k| k.params()) {
        if !keys.contains(&p.key) {
            keys.push(p.key);
        }
    }
    keys
}

/// A key given twice in a row (`alpha` and `alpha_deg` count as one), as the message to give:
/// a second value would replace the first without a word.
pub fn repeated_key(fields: &[(String, String)]) -> Option<String> {
    let base_key = |k: &str| k.strip_suffix("_deg").unwrap_or(k).to_string();
    fields.iter().enumerate().find_map(|(i, (k, _))| {
        fields[..i]
            .iter()
            .any(|(o, _)| base_key(o) == base_key(k))
            .then(|| format!("key `{k}` is given twice: give each key once"))
    })
}

/// The design of one row of a design table: its (key, text) pairs over `base`, each length a
/// multiple of the stroke where the row's `ratios` (else `ratios`) says so; a key ending in
/// `_deg` is the key without it. An empty value gives no value. Errors name the row by `at`
/// ("d.csv line 3"); `fill` says what could give a missing parameter ("a design or --l"), so
/// that each front end speaks of its own inputs. A row without a name is named `default_name`.
pub fn design_of_row(
    fields: &[(String, String)],
    base: &DesignInput,
    ratios: bool,
    at: &str,
    default_name: &str,
    fill: &dyn Fn(&str) -> String,
) -> Result<Design, DesignError> {
    let keys = row_keys();
    let bad = |message: String| DesignError::Row {
        at: at.to_string(),
        message,
    };
    let base_key = |k: &str| k.strip_suffix("_deg").unwrap_or(k).to_string();
    if let Some(message) = repeated_key(fields) {
        return Err(bad(message));
    }
    let mut input = DesignInput::default();
    // Anything but a plain truth value is refused: read as false, it would leave every length
    // of the row off by the factor Δd without a word. An empty value (or none) takes `ratios`.
    let ratios = match fields.iter().find(|(k, _)| k == "ratios") {
        None => ratios,
        Some((_, v)) => match v.to_ascii_lowercase().as_str() {
            "true" | "1" => true,
            "false" | "0" => false,
            "" => ratios,
            _ => {
                return Err(bad(format!(
                    "ratios = '{v}' must be true or false (or 1 or 0; empty takes --ratios)"
                )))
            }
        },
    };
    for (key, value) in fields {
        let key = key.strip_suffix("_deg").unwrap_or(key);
        if !keys.contains(&key) {
            return Err(bad(format!(
                "unknown key `{key}` (known: {})",
                keys.join(", ")
            )));
        }
        match key {
            "name" => input.name = Some(value.clone()),
            "unit" => input.unit = Some(value.clone()),
            "ratios" => {}
            "mechanism" => {
                let kind = MechanismKind::parse(value).ok_or_else(|| {
                    bad(format!(
                        "mechanism = '{value}' is unknown: it must be one of {}",
                        MechanismKind::names()
                    ))
                })?;
                input.mechanism = Some((kind, format!(" ({at})")));
            }
            // An empty value gives none (a table of several mechanisms' designs leaves the
            // others' columns empty).
            _ if value.is_empty() => {}
            _ => {
                let number = value
                    .parse::<f64>()
                    .map_err(|_| bad(format!("{key} = '{value}' is not a number")))?;
                input.values.insert(
                    key.to_string(),
                    Located {
                        value: number,
                        location: format!(" ({at})"),
                        ratio: ratios,
                    },
                );
            }
        }
    }
    if input.name.is_none() {
        input.name = Some(default_name.to_string());
    }
    let design = base
        .clone()
        .overridden_by(input)
        .validate()
        .map_err(|e| match e {
            // Name the row: the design's own hint would speak of flags and files.
            DesignError::Missing { field, .. } => {
                let empty = fields
                    .iter()
                    .any(|(k, v)| base_key(k) == field && v.is_empty());
                bad(format!(
                    "missing {field}: {} and the design given has none (give it in the row, or {} to fill it in)",
                    if empty {
                        "its cell is empty"
                    } else {
                        "the row has no such key"
                    },
                    fill(field)
                ))
            }
            other => other,
        })?;
    Ok(design)
}

/// The message range of an absolute length.
fn absolute_range(key: &str, positive: bool) -> &'static str {
    match (key, positive) {
        ("a" | "l", true) => "an absolute length with 1e-9 <= a, l <= 1e9",
        ("b", false) => "an absolute length with 0 <= b <= 1e9",
        (_, true) => "an absolute length with 1e-9 <= it <= 1e9",
        (_, false) => "an absolute length with 0 <= it <= 1e9",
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

/// The most characters of a design's unit.
pub const MAX_UNIT: usize = 32;

/// A unit: 1 to [`MAX_UNIT`] characters, none a control character (a newline, a tab); a design's
/// and a sweep grid's.
pub fn check_unit(unit: &str) -> Result<(), DesignError> {
    let n = unit.chars().count();
    if (1..=MAX_UNIT).contains(&n) && !unit.chars().any(char::is_control) {
        return Ok(());
    }
    Err(DesignError::Unit {
        value: unit.to_string(),
        rule: format!(
            "1 to {MAX_UNIT} characters, none of them a control character (a newline, a tab)"
        ),
    })
}

fn default_unit() -> String {
    "units".to_string()
}

/// Names of the presets shipped with dexmap.
pub fn preset_names() -> Vec<&'static str> {
    presets().map(|(n, _)| *n).collect()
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
        let mut values = BTreeMap::new();
        for (key, value, ratio) in [
            ("a", a_ratio, true),
            ("b", b_ratio, true),
            ("l", l_ratio, true),
            ("alpha", alpha_deg, false),
            ("theta", theta_deg, false),
            ("stroke", stroke, false),
            ("cone", cone_deg, false),
        ] {
            values.insert(key.to_string(), Located::length(value, ratio));
        }
        DesignInput {
            name: Some(name.to_string()),
            values,
            ..DesignInput::default()
        }
        .validate()
    }

    /// A rotary delta from absolute values (MODEL: R, r, L, ℓ, θ_min, θ_max, η; angles in
    /// degrees), validated.
    #[allow(clippy::too_many_arguments)]
    pub fn rotary_delta(
        name: &str,
        base: f64,
        platform: f64,
        arm: f64,
        forearm: f64,
        theta_min: f64,
        theta_max: f64,
        ball: f64,
    ) -> Result<Design, DesignError> {
        let values = [
            ("base", base),
            ("platform", platform),
            ("arm", arm),
            ("forearm", forearm),
            ("theta_min", theta_min),
            ("theta_max", theta_max),
            ("ball", ball),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), Located::plain(v)))
        .collect();
        DesignInput {
            name: Some(name.to_string()),
            mechanism: Some((MechanismKind::RotaryDelta, String::new())),
            values,
            ..DesignInput::default()
        }
        .validate()
    }

    /// The value of the parameter `key` of the design's mechanism.
    ///
    /// # Panics
    /// When the mechanism has no such parameter (keys are the tables' constants).
    pub fn value(&self, key: &str) -> f64 {
        match self.mechanism.param_index(key) {
            Some(i) => self.values[i],
            None => panic!("the {} has no parameter {key}", self.mechanism),
        }
    }

    /// Sets the parameter `key` (unchecked: for tests and searches that validate after).
    pub fn set(&mut self, key: &str, value: f64) {
        match self.mechanism.param_index(key) {
            Some(i) => self.values[i] = value,
            None => panic!("the {} has no parameter {key}", self.mechanism),
        }
    }

    /// A length parameter over the mechanism's reference length (a/Δd for the 3-PUU).
    pub fn ratio(&self, key: &str) -> f64 {
        self.value(key) / self.value(self.mechanism.reference_length())
    }

    pub fn a_ratio(&self) -> f64 {
        self.ratio("a")
    }
    pub fn b_ratio(&self) -> f64 {
        self.ratio("b")
    }
    pub fn l_ratio(&self) -> f64 {
        self.ratio("l")
    }

    /// The design as the input that validates back to it (for searches that change values).
    pub fn to_input(&self) -> DesignInput {
        DesignInput {
            name: Some(self.name.clone()),
            unit: Some(self.unit.clone()),
            mechanism: Some((self.mechanism, String::new())),
            values: self
                .mechanism
                .params()
                .iter()
                .zip(&self.values)
                .map(|(p, &v)| (p.key.to_string(), Located::plain(v)))
                .collect(),
            ..DesignInput::default()
        }
    }
}

impl fmt::Display for Design {
    /// "name: a=6 b=4 ... cone=20° (a/Δd=3.0000 ...)"; other mechanisms name themselves.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let params = self.mechanism.params();
        write!(f, "{}", self.name)?;
        if self.mechanism != MechanismKind::Puu3 {
            write!(f, " ({})", self.mechanism)?;
        }
        write!(f, ":")?;
        for (p, v) in params.iter().zip(&self.values) {
            let degree = if p.kind == ParamKind::Angle { "°" } else { "" };
            write!(f, " {}={v}{degree}", p.key)?;
        }
        let symbol = self.mechanism.reference_symbol();
        let ratios: Vec<String> = params
            .iter()
            .filter(|p| p.ratio)
            .map(|p| format!("{}/{symbol}={:.4}", p.key, self.ratio(p.key)))
            .collect();
        write!(f, " ({})", ratios.join(" "))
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
            ["a", "b", "l", "alpha", "stroke"].map(|k| d.value(k)),
            [6.0, 4.0, 8.0, 75.0, 2.0]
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
    fn a_row_error_names_the_row_field_value_and_range() {
        let fields = |pairs: &[(&str, &str)]| -> Vec<(String, String)> {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let base = DesignInput::load("paper-max-volume").unwrap();
        let fill = |f: &str| format!("--{f}");
        let err = design_of_row(
            &fields(&[("a", "-1")]),
            &base,
            false,
            "t.csv line 4",
            "r",
            &fill,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("a = -1 (t.csv line 4) is out of range"),
            "{err}"
        );
        let err = design_of_row(
            &fields(&[("alpha", "1"), ("alpha_deg", "2")]),
            &base,
            false,
            "row 2",
            "r",
            &fill,
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            "row 2: key `alpha_deg` is given twice: give each key once"
        );
        let err = design_of_row(
            &fields(&[("a", "3")]),
            &DesignInput::default(),
            false,
            "row 0",
            "r",
            &fill,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with("row 0: missing stroke: the row has no such key"),
            "{err}"
        );
        assert!(err.contains("or --stroke to fill it in"), "{err}");
        let ok = design_of_row(
            &fields(&[("a", "3"), ("ratios", "1")]),
            &base,
            false,
            "row 0",
            "r7",
            &fill,
        )
        .unwrap();
        assert_eq!((ok.name.as_str(), ok.value("a")), ("r7", 6.0));
    }

    #[test]
    fn cone_must_be_between_0_and_90() {
        let d = Design::from_ratios("x", 1.0, 0.5, 2.0, 45.0, 0.0, 2.0, 90.0);
        assert!(d.unwrap_err().to_string().contains("cone"));
    }
}
