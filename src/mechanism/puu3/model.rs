//! The 3-PUU as every evaluator and report takes it ([`Model`]), from its kinematics, box and
//! reports.

use crate::geometry::Vec3;
use crate::kernel::Model;
use crate::mechanism::puu3::{bounds, kinematics, kinematics::Puu3, report};
use crate::mechanism::report::{FkReport, IkLines, IkReport};
use crate::workspace::Aabb;

impl Model for Puu3 {
    fn assembled(&self) -> bool {
        self.home.is_some()
    }
    fn defined(&self) -> bool {
        self.home.is_some()
    }
    fn home(&self) -> Option<Vec3> {
        self.home
    }
    fn mirror_y(&self) -> bool {
        self.mirror_y
    }
    fn workspace_box(&self) -> Option<Aabb> {
        bounds::workspace_box(self)
    }
    fn evaluate_point(&self, p: &Vec3) -> Result<f64, u8> {
        kinematics::evaluate_point(self, p).map_err(|r| r as u8)
    }
    fn constraint_margins(&self, p: &Vec3) -> Vec<f64> {
        kinematics::constraint_margins(self, p)
            .into_iter()
            .flatten()
            .collect()
    }
    fn ik_report(&self, p: &Vec3) -> IkReport {
        report::ik_report(self, p)
    }
    fn ik_lines(&self, report: &IkReport) -> IkLines {
        report::ik_lines(report)
    }
    fn fk_report(&self, d: [f64; 3]) -> FkReport {
        report::fk_report(self, d)
    }
}
