//! Assists: what pushes on the device besides the operator (`Assist`, `GuideAssist`).

use super::*;

/// Something that pushes on the device besides the operator (a virtual guide).
pub trait Assist {
    /// Forget any state from an earlier trial.
    fn reset(&mut self);
    /// The wrench on the device in this state.
    fn wrench(&mut self, state: &DeviceState) -> Result<Wrench>;
}

/// A virtual guide ([`Guide`]) as an [`Assist`]: it is evaluated with the
/// device's pose, velocity and angular velocity and the phase it found at
/// the previous step.
#[derive(Debug, Clone)]
pub struct GuideAssist<'a> {
    pub(super) guide: &'a Guide,
    pub(super) prev_phase: Option<f64>,
    /// Guide evaluations so far.
    pub calls: u64,
}

impl<'a> GuideAssist<'a> {
    /// An assist around a guide.
    pub fn new(guide: &'a Guide) -> Self {
        GuideAssist {
            guide,
            prev_phase: None,
            calls: 0,
        }
    }
}

impl Assist for GuideAssist<'_> {
    fn reset(&mut self) {
        self.prev_phase = None;
    }

    fn wrench(&mut self, s: &DeviceState) -> Result<Wrench> {
        let q = s.pose.orientation.quaternion();
        let input = GuideInput {
            position: s.pose.position.into(),
            orientation: Some([q.w, q.i, q.j, q.k]),
            velocity: Some(s.velocity.into()),
            angular_velocity: Some(s.angular_velocity.into()),
            prev_phase: self.prev_phase,
        };
        let out = self.guide.eval(&input)?;
        self.prev_phase = Some(out.phase);
        self.calls += 1;
        Ok(Wrench {
            force: Vector3::from(out.force),
            torque: Vector3::from(out.torque),
        })
    }
}
