//! The rotary delta as every evaluator and report takes it ([`Model`]), from its kinematics,
//! box and reports.

use crate::geometry::Vec3;
use crate::kernel::Model;
use crate::mechanism::report::{FkReport, IkLines, IkReport};
use crate::mechanism::rotary_delta::kinematics::{self as delta, RotaryDelta};
use crate::mechanism::rotary_delta::{bounds, report};
use crate::workspace::Aabb;

impl Model for RotaryDelta {
    fn assembled(&self) -> bool {
        self.reference.is_some()
    }
    fn defined(&self) -> bool {
        true
    }
    fn home(&self) -> Option<Vec3> {
        self.home
    }
    // Always: limb 1 lies in the plane y = 0 and limbs 2 and 3 mirror each other.
    fn mirror_y(&self) -> bool {
        true
    }
    fn workspace_box(&self) -> Option<Aabb> {
        bounds::workspace_box(self)
    }
    fn evaluate_point(&self, p: &Vec3) -> Result<f64, u8> {
        delta::evaluate_point(self, p)
    }
    fn constraint_margins(&self, p: &Vec3) -> Vec<f64> {
        delta::all_margins(self, p)
    }
    fn ik_report(&self, p: &Vec3) -> IkReport {
        report::ik_report(self, p)
    }
    fn ik_lines(&self, report: &IkReport) -> IkLines {
        report::ik_lines(report)
    }
    fn fk_report(&self, angles: [f64; 3]) -> FkReport {
        report::fk_report(self, angles)
    }
}
