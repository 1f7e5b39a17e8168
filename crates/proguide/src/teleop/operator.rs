//! The operator model's settings: perception, timing, arm and motor noise.

use super::*;

/// How the operator perceives the scene (module docs, item 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Perception {
    /// Line of sight in the world frame (normalized on use).
    pub view_dir: [f64; 3],
    /// Standard deviation of a landmark's perceived depth (along the line of sight), m.
    pub depth_sd: f64,
    /// Standard deviation of a landmark's perceived position across the line of sight, per direction, m.
    pub lateral_sd: f64,
    /// Standard deviation of a landmark's perceived orientation, per axis, rad.
    pub orientation_sd: f64,
    /// Standard deviation of the slowly varying noise on the seen position, per axis, m.
    pub noise_sd: f64,
    /// Standard deviation of the noise on the seen orientation, per axis, rad.
    pub noise_orientation_sd: f64,
    /// Time constant of that noise, s.
    pub noise_tau: f64,
}

impl Perception {
    /// Draw the perception error of one landmark with scale `s` (module
    /// docs, item 1): six normal draws, depth, two lateral offsets, three
    /// rotation components.
    pub fn landmark_error(&self, s: f64, rng: &mut Rng) -> LandmarkError {
        let view = Vector3::from(self.view_dir).normalize();
        let helper = if view.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u1 = view.cross(&helper).normalize();
        let u2 = view.cross(&u1);
        let mut z = [0.0; 6];
        fill_normal(rng, &mut z);
        let depth = s * self.depth_sd * z[0];
        let shift =
            view * depth + u1 * (s * self.lateral_sd * z[1]) + u2 * (s * self.lateral_sd * z[2]);
        let k = s * self.orientation_sd;
        LandmarkError {
            shift: shift.into(),
            depth,
            rotation: [k * z[3], k * z[4], k * z[5]],
        }
    }
}

impl Default for Perception {
    fn default() -> Self {
        Perception {
            view_dir: [1.0, 0.0, 0.0],
            depth_sd: 0.045,
            lateral_sd: 0.005,
            orientation_sd: 0.10,
            noise_sd: 0.002,
            noise_orientation_sd: 0.01,
            noise_tau: 0.5,
        }
    }
}

/// When and how fast the operator moves (module docs, item 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Timing {
    /// Mean visual reaction delay, s.
    pub reaction_delay: f64,
    /// Its standard deviation between trials, s.
    pub reaction_delay_sd: f64,
    /// Average speed of a translation submovement, m/s.
    pub speed: f64,
    /// Average angular speed of a rotation submovement, rad/s.
    pub turn_rate: f64,
    /// Shortest submovement, s.
    pub min_duration: f64,
    /// Standard deviation of the log of the per-trial pace factor.
    pub pace_sd: f64,
    /// Smallest overlap of consecutive submovements (fraction of the earlier one).
    pub overlap_min: f64,
    /// Largest overlap.
    pub overlap_max: f64,
    /// When the operator replans ([`Intent::replan`]), the movement under
    /// way is stopped: its velocity decays with this time constant, s.
    pub brake_tau: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            reaction_delay: 0.2,
            reaction_delay_sd: 0.03,
            speed: 0.25,
            turn_rate: 1.6,
            min_duration: 0.4,
            pace_sd: 0.15,
            overlap_min: 0.1,
            overlap_max: 0.4,
            brake_tau: 0.1,
        }
    }
}

/// The operator's arm: impedance, feed-forward, visual correction and
/// yielding (module docs, items 3 and 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Arm {
    /// Translational stiffness `K`, N/m.
    pub stiffness: f64,
    /// Translational damping `B`, N s/m.
    pub damping: f64,
    /// Rotational stiffness `K_r`, N m/rad.
    pub rot_stiffness: f64,
    /// Rotational damping `B_r`, N m s/rad.
    pub rot_damping: f64,
    /// Gain `g` of the visual correction, 1/s.
    pub correction_gain: f64,
    /// Leak time constant `tau_leak` of the visual correction, s.
    pub correction_leak: f64,
    /// Fraction `f` of the device's dynamics the operator feeds forward.
    pub feedforward: f64,
    /// Rate `y` (1/s) at which the operator yields to a force it feels
    /// from an assist: its intended path moves along the felt force by
    /// `y F / K` per second (`y tau / K_r` for a torque). 0: it never yields.
    pub yield_rate: f64,
    /// Time constant `tau_y` (s) with which that offset relaxes back to the
    /// operator's own plan (a steady force `F` moves the path by
    /// `y tau_y F / K`).
    pub yield_leak: f64,
}

impl Default for Arm {
    fn default() -> Self {
        Arm {
            stiffness: 200.0,
            damping: 20.0,
            rot_stiffness: 1.0,
            rot_damping: 0.05,
            correction_gain: 2.0,
            correction_leak: 1.0,
            feedforward: 1.0,
            yield_rate: 1.0,
            yield_leak: 1.0,
        }
    }
}

/// Motor noise and tremor (module docs, item 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MotorNoise {
    /// Standard deviation of the signal-dependent noise as a fraction of `|F|` (and `|tau|`).
    pub signal_dependent: f64,
    /// Standard deviation of the force noise floor, per axis, N.
    pub floor: f64,
    /// Standard deviation of the torque noise floor, per axis, N m.
    pub rot_floor: f64,
    /// Corner frequency of the noise, Hz.
    pub bandwidth: f64,
    /// Tremor amplitude, per axis, N.
    pub tremor: f64,
    /// Tremor amplitude, per axis, N m.
    pub rot_tremor: f64,
    /// Tremor frequency, Hz.
    pub tremor_hz: f64,
}

impl Default for MotorNoise {
    fn default() -> Self {
        MotorNoise {
            signal_dependent: 0.1,
            floor: 0.1,
            rot_floor: 0.002,
            bandwidth: 3.0,
            tremor: 0.05,
            rot_tremor: 0.001,
            tremor_hz: 9.0,
        }
    }
}

/// The simulated operator's parameters (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct OperatorModel {
    /// Perception errors.
    pub perception: Perception,
    /// Timing of the plan.
    pub timing: Timing,
    /// Arm impedance and visual correction.
    pub arm: Arm,
    /// Motor noise.
    pub motor: MotorNoise,
}
