//! The guide's settings (`GuideConfig`) and its stiffness law.

use super::*;

/// Settings of a [`Guide`]; see the module docs for the law and the units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GuideConfig {
    /// Stiffness across the mean where the standard deviation is `sigma_ref`.
    pub k_ref: f64,
    /// Standard deviation at which the stiffness is `k_ref` (position units).
    pub sigma_ref: f64,
    /// Stiffness floor (force per position unit, `>= 0`).
    pub k_min: f64,
    /// Stiffness ceiling (`>= k_min`).
    pub k_max: f64,
    /// Floor on a standard deviation before dividing by it (`> 0`).
    pub sigma_floor: f64,
    /// Damping of the velocity across the mean (`>= 0`; force per velocity).
    pub damping: f64,
    /// Saturation of the force magnitude (`> 0`).
    pub f_max: f64,
    /// Rotational stiffness where the orientation standard deviation is `sigma_r_ref`.
    pub kr_ref: f64,
    /// Orientation standard deviation (radians) at which the stiffness is `kr_ref`.
    pub sigma_r_ref: f64,
    /// Rotational stiffness floor (`>= 0`).
    pub kr_min: f64,
    /// Rotational stiffness ceiling (`>= kr_min`).
    pub kr_max: f64,
    /// Floor on an orientation standard deviation (`> 0`, radians).
    pub sigma_r_floor: f64,
    /// Damping of the angular velocity (`>= 0`).
    pub damping_r: f64,
    /// Saturation of the torque magnitude (`> 0`).
    pub tau_max: f64,
    /// Half-width of the phase search window around the previous phase (`(0, 1]`).
    pub window: f64,
    /// Number of grid phases (`0` = `max(1001, 4 (T - 1) + 1)`; otherwise `>= 2`).
    pub grid: usize,
    /// Re-acquisition distance (`>= 0`, position units; `0` = off): when the
    /// device is farther than this from the closest point in the window and
    /// a point on the whole mean is less than half as far, the phase jumps
    /// there. Lets an operator who has cut across a loop of the mean pick
    /// it up ahead instead of being held at the loop; on the mean (distance
    /// below this) the phase never jumps, so a self-crossing path is still
    /// followed through its crossing.
    pub reacquire: f64,
    /// End capture distance (`>= 0`, position units; `0` = off): a device
    /// closer than this to the mean's end point is at phase 1, so the
    /// guide pulls it across the mean's final direction onto the end
    /// instead of holding it where a mean that hooks or winds near its end
    /// passes the device. For means whose start and other passes lie
    /// farther than this from their end. Left out of a written
    /// configuration when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub end_capture: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for GuideConfig {
    fn default() -> Self {
        GuideConfig {
            k_ref: 500.0,
            sigma_ref: 0.01,
            k_min: 10.0,
            k_max: 2000.0,
            sigma_floor: 1e-6,
            damping: 5.0,
            f_max: 10.0,
            kr_ref: 1.0,
            sigma_r_ref: 0.1,
            kr_min: 0.05,
            kr_max: 5.0,
            sigma_r_floor: 1e-6,
            damping_r: 0.05,
            tau_max: 1.0,
            window: 0.1,
            grid: 0,
            reacquire: 0.0,
            end_capture: 0.0,
        }
    }
}

impl GuideConfig {
    /// These settings with a task's re-acquisition and end-capture lengths
    /// ([`crate::task::Task::guide_lengths`]; the arm's are 0.03 m and 0.05 m).
    pub fn with_lengths(self, lengths: crate::task::GuideLengths) -> GuideConfig {
        GuideConfig {
            reacquire: lengths.reacquire,
            end_capture: lengths.end_capture,
            ..self
        }
    }

    /// Check every parameter (finite, signs, `min <= max`, window in `(0, 1]`).
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("k_ref", self.k_ref),
            ("sigma_ref", self.sigma_ref),
            ("sigma_floor", self.sigma_floor),
            ("f_max", self.f_max),
            ("kr_ref", self.kr_ref),
            ("sigma_r_ref", self.sigma_r_ref),
            ("sigma_r_floor", self.sigma_r_floor),
            ("tau_max", self.tau_max),
            ("window", self.window),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a positive finite number, got {v}"),
                ));
            }
        }
        let nonneg = [
            ("k_min", self.k_min),
            ("k_max", self.k_max),
            ("damping", self.damping),
            ("kr_min", self.kr_min),
            ("kr_max", self.kr_max),
            ("damping_r", self.damping_r),
            ("reacquire", self.reacquire),
            ("end_capture", self.end_capture),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        if self.k_min > self.k_max {
            return Err(Error::invalid(
                "k_min",
                format!("{} is above k_max {}", self.k_min, self.k_max),
            ));
        }
        if self.kr_min > self.kr_max {
            return Err(Error::invalid(
                "kr_min",
                format!("{} is above kr_max {}", self.kr_min, self.kr_max),
            ));
        }
        if self.window > 1.0 {
            return Err(Error::invalid(
                "window",
                format!(
                    "must be at most 1 (the whole phase range), got {}",
                    self.window
                ),
            ));
        }
        if self.grid == 1 {
            return Err(Error::invalid(
                "grid",
                "need at least 2 grid phases (or 0 for the default)",
            ));
        }
        Ok(())
    }

    /// Position stiffness for a standard deviation `sigma`.
    pub fn stiffness(&self, sigma: f64) -> f64 {
        (self.k_ref * self.sigma_ref / sigma.max(self.sigma_floor)).clamp(self.k_min, self.k_max)
    }

    /// Rotational stiffness for an orientation standard deviation `sigma`.
    pub fn rot_stiffness(&self, sigma: f64) -> f64 {
        (self.kr_ref * self.sigma_r_ref / sigma.max(self.sigma_r_floor))
            .clamp(self.kr_min, self.kr_max)
    }
}
