//! [`MechanismKind`], the list of mechanisms, and the declarations of each
//! ([`MechanismSpec`], in its folder's `spec.rs`): what design files, flags, the sweep's grids and
//! the CSV are driven by. It depends on nothing of dexmap above the mechanisms' `spec.rs`, so that
//! `crate::design` can use it while the models (`crate::mechanism`) take designs.

use serde::Serialize;

// The shapes of the declarations, at the paths they have always had.
pub use super::tables::*;

/// Which mechanism a design is.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Default,
    Serialize,
    serde::Deserialize,
    PartialOrd,
    Ord,
    clap::ValueEnum,
)]
pub enum MechanismKind {
    /// The general 3-PUU translational parallel manipulator (the default).
    #[default]
    #[serde(rename = "3-puu")]
    #[value(name = "3-puu")]
    Puu3,
    /// The rotary delta (Clavel's Delta).
    #[serde(rename = "rotary-delta")]
    #[value(name = "rotary-delta")]
    RotaryDelta,
}

impl MechanismKind {
    pub const ALL: [MechanismKind; 2] = [MechanismKind::Puu3, MechanismKind::RotaryDelta];

    /// What the mechanism declares (its folder's `spec.rs`).
    pub const fn spec(self) -> &'static MechanismSpec {
        match self {
            MechanismKind::Puu3 => &super::puu3::spec::SPEC,
            MechanismKind::RotaryDelta => &super::rotary_delta::spec::SPEC,
        }
    }

    /// The name in design files and on the command line.
    pub fn key(self) -> &'static str {
        self.spec().key
    }

    /// The mechanism of a name ("3-puu", "rotary-delta").
    pub fn parse(name: &str) -> Option<MechanismKind> {
        MechanismKind::ALL.into_iter().find(|k| k.key() == name)
    }

    /// The names, for messages.
    pub fn names() -> String {
        MechanismKind::ALL.map(|k| k.key()).join(", ")
    }

    /// The parameter table, in the order of the CSV columns (the ratio parameters first).
    pub fn params(self) -> &'static [ParamSpec] {
        self.spec().params
    }

    /// The fail reasons, code = index + 1.
    pub fn reasons(self) -> &'static [ReasonSpec] {
        self.spec().reasons
    }

    /// The key of a fail code (1-based, as the models give them: `reasons()[code - 1]`).
    pub fn reason_key(self, code: u8) -> &'static str {
        self.reasons()[usize::from(code) - 1].key
    }

    /// Why a design whose constraints are not defined (`Mechanism::defined`: a 3-PUU) has an
    /// empty workspace: its reference pose cannot be assembled (one text for every report that
    /// says so).
    pub fn unassembled_reason(self) -> &'static str {
        self.spec().unassembled_reason
    }

    /// The key of the length the `ratios` parameters are multiples of (and V is reported per
    /// the cube of: `volume_per_stroke3`).
    pub fn reference_length(self) -> &'static str {
        self.spec().reference_length
    }

    /// The symbol of the reference length in labels ("Δd", "L").
    pub fn reference_symbol(self) -> &'static str {
        self.spec().reference_symbol
    }

    /// The column a sweep's "best per value" groups its designs by, and its label: the layout
    /// angle α for the 3-PUU, the forearm ratio ℓ/L for the rotary delta.
    pub fn group_column(self) -> (&'static str, &'static str) {
        self.spec().group_column
    }

    /// The design columns of a sweep's summary table: (header, CSV column, decimals).
    pub fn summary_columns(self) -> &'static [(&'static str, &'static str, usize)] {
        self.spec().summary_columns
    }

    /// The absolute values a ranking of compact designs lists: (label, CSV column).
    pub fn ranking_columns(self) -> &'static [(&'static str, &'static str)] {
        self.spec().ranking_columns
    }

    /// The preset a command uses for this mechanism when given no design.
    pub fn default_preset(self) -> &'static str {
        self.spec().presets[0].0
    }

    /// The index of a parameter in the table.
    pub fn param_index(self, key: &str) -> Option<usize> {
        self.params().iter().position(|p| p.key == key)
    }

    /// Checks between parameters that a table row cannot state alone; the message names the
    /// field and the allowed range. A failed check gives each field it can blame (theta_min or
    /// theta_max), so that the message names the one the user set.
    #[allow(clippy::type_complexity)]
    pub fn check_values(
        self,
        values: &[f64],
    ) -> Result<(), Vec<(&'static str, f64, &'static str)>> {
        let value = |key: &str| values[self.param_index(key).expect("a key of the table")];
        (self.spec().check_values)(&value)
    }
}

impl std::fmt::Display for MechanismKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What every mechanism's declarations must hold for the generic code built on them: `ALL`
    /// is in the variants' order, the reasons fit the count arrays and start with `no_ik` (`kernel::NO_IK`), the probe values
    /// pass every rule, the default grid has an axis per parameter, every preset is of this
    /// mechanism, the WGSL reads the constants it is given, and keys are unique.
    #[test]
    fn every_spec_is_consistent() {
        for (index, kind) in MechanismKind::ALL.into_iter().enumerate() {
            // The GPU evaluator's pipeline slots are indexed by `kind as usize`.
            assert_eq!(
                kind as usize, index,
                "{kind}: ALL out of the variants' order"
            );
            let spec = kind.spec();
            assert_eq!(spec.key, kind.key());
            assert!(spec.reasons.len() <= FAIL_SLOTS, "{kind}: too many reasons");
            assert_eq!(
                spec.reasons[usize::from(crate::kernel::NO_IK) - 1].key,
                "no_ik",
                "{kind}"
            );
            let probe: Vec<f64> = spec.params.iter().map(|p| p.probe).collect();
            for p in spec.params {
                assert!((p.ok)(p.probe), "{kind}: {}'s probe", p.key);
            }
            assert!(
                kind.check_values(&probe).is_ok(),
                "{kind}: the probes' rules"
            );
            assert_eq!(spec.default_grid.len(), spec.params.len(), "{kind}");
            assert!(kind.param_index(spec.reference_length).is_some(), "{kind}");
            assert!(!spec.presets.is_empty(), "{kind}: no preset");
            for (name, _) in spec.presets {
                let design = crate::design::preset(name).unwrap();
                assert_eq!(design.mechanism, kind, "preset {name}");
            }
            for (name, _) in spec.wgsl_constants {
                assert!(
                    spec.wgsl.contains(name),
                    "{kind}: {name} unused by its WGSL"
                );
            }
            let mut keys: Vec<&str> = spec.params.iter().map(|p| p.key).collect();
            keys.sort_unstable();
            keys.dedup();
            assert_eq!(keys.len(), spec.params.len(), "{kind}: a key twice");
        }
    }
}
