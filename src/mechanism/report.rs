//! What `dexmap ik` and `dexmap fk` report of any mechanism, as data: each mechanism's
//! `report.rs` fills these in from its model, and the command line prints them
//! (`crate::cli::kinematics`) the same way for all, as text or JSON.

use crate::mechanism::common::ForwardSolutions;

/// `ik` at one platform position, as data: the text `dexmap ik` prints of it is made apart
/// ([`IkLines`], by the model's `ik_lines`), so that a caller that only wants the numbers (the
/// Python package, at many points) does not make it.
#[derive(Debug, Clone)]
pub struct IkReport {
    /// The mechanism's own values, by key: each limb's actuator value and joint angles, and
    /// whatever else it tells of the point.
    pub members: Vec<(&'static str, IkValue)>,
    /// The constraints each limb fails, by reason code (1-based: `ReasonSpec` index + 1).
    pub reasons: Vec<Vec<u8>>,
    /// Whether the reference pose can be assembled ([`crate::kernel::Model::assembled`]).
    pub assembled: bool,
    /// The point's test as the evaluators do it: Ok(1/κ), or the first failing reason's code.
    pub point: Result<f64, u8>,
}

impl IkReport {
    /// The numbers of member `key`, row-major (empty where there is no such member, or it is
    /// a text).
    pub fn numbers(&self, key: &str) -> &[f64] {
        match self.members.iter().find(|(k, _)| *k == key) {
            Some((_, IkValue::Numbers { values, .. })) => values,
            _ => &[],
        }
    }

    /// The text of member `key` (None where there is no such member, it says nothing, or it
    /// is numbers).
    pub fn text(&self, key: &str) -> Option<&'static str> {
        match self.members.iter().find(|(k, _)| *k == key) {
            Some((_, IkValue::Text(t))) => *t,
            _ => None,
        }
    }
}

/// What `dexmap ik` prints of a report besides the lines every mechanism shares.
#[derive(Debug, Clone, PartialEq)]
pub struct IkLines {
    /// Each limb's text after "limb i": its actuator value and joint angles.
    pub limbs: Vec<String>,
    /// Text lines after the limbs': (label, text).
    pub notes: Vec<(&'static str, String)>,
}

/// One of a mechanism's own `ik` values at a point.
#[derive(Debug, Clone, PartialEq)]
pub enum IkValue {
    /// Numbers of a fixed shape (3 per limb: `[3]`; 2 per limb: `[3, 2]`), in row-major order,
    /// NaN where a limb does not reach.
    Numbers {
        shape: &'static [usize],
        values: Vec<f64>,
    },
    /// A word, or None where there is nothing to say.
    Text(Option<&'static str>),
}

impl IkValue {
    /// As JSON: nested arrays of the shape, a number that is NaN, or a limb's numbers that are
    /// all NaN, as null (the limb does not reach); a text as a string or null.
    pub fn to_json(&self) -> serde_json::Value {
        fn nest(values: &[f64], shape: &[usize], top: bool) -> serde_json::Value {
            let Some((_, inner)) = shape.split_first() else {
                return serde_json::json!(values.first().filter(|v| !v.is_nan()));
            };
            if !top && values.iter().all(|v| v.is_nan()) {
                return serde_json::Value::Null;
            }
            let chunk = inner.iter().product::<usize>().max(1);
            serde_json::Value::Array(
                values
                    .chunks(chunk)
                    .map(|c| nest(c, inner, false))
                    .collect(),
            )
        }
        match self {
            IkValue::Numbers { shape, values } => nest(values, shape, true),
            IkValue::Text(t) => serde_json::json!(t),
        }
    }
}

/// `fk` of given actuator values.
#[derive(Debug, Clone)]
pub struct FkReport {
    /// The actuator values as given ...
    pub input: [f64; 3],
    /// ... their JSON key ("d", "angles_deg") ...
    pub input_key: &'static str,
    /// ... their text label ("d", "angles") and text ("[1, 2, 3]").
    pub input_label: &'static str,
    pub input_text: String,
    /// Every real solution, the working one first.
    pub solutions: ForwardSolutions,
    /// Whether the values are within the actuators' limits, under this JSON key
    /// ("within_stroke") ...
    pub within: (&'static str, bool),
    /// ... and the note printed when they are not.
    pub outside_note: String,
}
