//! The built-in robots, embedded in the binary from `data/robots/`.

use super::chain::Chain;
use super::urdf::chain_from_urdf_str;
use crate::error::{Error, Result};

/// KUKA LBR iiwa 14 R820 URDF (see `data/README.md` for its source and licence).
pub const IIWA14_URDF: &str = include_str!("../../../../data/robots/kuka_iiwa14.urdf");
/// Franka Emika Panda URDF with hand (see `data/README.md`).
pub const PANDA_URDF: &str = include_str!("../../../../data/robots/franka_panda.urdf");

/// A robot shipped with the library.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuiltinRobot {
    /// KUKA LBR iiwa 14; default tip `lbr_iiwa_link_7` (the flange).
    Iiwa14,
    /// Franka Emika Panda; default tip `panda_link8` (the flange, fingers excluded).
    Panda,
}

impl BuiltinRobot {
    /// Every built-in robot.
    pub const ALL: [BuiltinRobot; 2] = [BuiltinRobot::Iiwa14, BuiltinRobot::Panda];

    /// The name used on the command line (`iiwa14`, `panda`).
    pub fn name(self) -> &'static str {
        match self {
            BuiltinRobot::Iiwa14 => "iiwa14",
            BuiltinRobot::Panda => "panda",
        }
    }

    /// Parse a command-line name.
    pub fn from_name(name: &str) -> Result<BuiltinRobot> {
        Self::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| {
                Error::invalid(
                    "--robot",
                    format!("unknown robot \"{name}\"; built-in robots: iiwa14, panda"),
                )
            })
    }

    /// The embedded URDF text.
    pub fn urdf(self) -> &'static str {
        match self {
            BuiltinRobot::Iiwa14 => IIWA14_URDF,
            BuiltinRobot::Panda => PANDA_URDF,
        }
    }

    /// The default tip link.
    pub fn default_tip(self) -> &'static str {
        match self {
            BuiltinRobot::Iiwa14 => "lbr_iiwa_link_7",
            BuiltinRobot::Panda => "panda_link8",
        }
    }

    /// The chain from the base to `tip` (default [`BuiltinRobot::default_tip`]).
    pub fn chain(self, tip: Option<&str>) -> Result<Chain> {
        chain_from_urdf_str(
            self.urdf(),
            Some(tip.unwrap_or(self.default_tip())),
            &format!("built-in robot {}", self.name()),
        )
    }
}

impl Chain {
    /// The built-in KUKA iiwa 14 from its base to the flange `lbr_iiwa_link_7`.
    pub fn iiwa14() -> Chain {
        BuiltinRobot::Iiwa14
            .chain(None)
            .expect("the embedded iiwa14 URDF is valid")
    }

    /// The built-in Franka Panda from its base to the flange `panda_link8`.
    pub fn panda() -> Chain {
        BuiltinRobot::Panda
            .chain(None)
            .expect("the embedded panda URDF is valid")
    }
}
